"""Camera drivers of the real cell: image-folder replay, OpenCV VideoCapture, GenICam (harvesters).

All three hand out mono8 :class:`Frame` objects through :func:`to_mono8`, whose rules are:

* 2-D uint8: as it is;
* 2-D uint16 (Mono10/12/16 and 16-bit PNGs): scaled by ``255 / max_value`` of its bit depth
  (``bit_depth`` argument, default 16) and rounded, so the full range maps to 0..255;
* 3 channels (OpenCV's BGR order) or 4 (BGRA): OpenCV's luminance conversion
  (0.299 R + 0.587 G + 0.114 B);
* one-channel 3-D (H x W x 1): squeezed;
* anything else (float images, other channel counts): refused with a DriverError naming it.

``grab()`` never blocks longer than one bounded wait (``camera_timeout_s`` for a live camera;
one VideoCapture read of a video file; one file read) and returns None for a frame that did not
come. ``ready()`` says whether it would not wait at all. A live camera (GenICam, an OpenCV device
index or stream URL) is read by a background thread that keeps only the newest result
(:mod:`.frame_reader`): a grab takes the frame that came since the last one at once, or waits
for the next; the frame is stamped when it arrived. Files are read when grabbed (always ready).
"""

from __future__ import annotations

import importlib
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from bt_grasp.config import RealConfig
from bt_grasp.drivers.protocols import Frame
from bt_grasp.drivers.real.frame_reader import FrameReader
from bt_grasp.errors import DriverError

IMAGE_SUFFIXES = (".png", ".pgm", ".tif", ".tiff", ".bmp", ".jpg", ".jpeg")


def to_mono8(image: np.ndarray, bit_depth: int = 16) -> np.ndarray:
    """Convert a camera or file image to 2-D uint8 by the rules in the module docstring."""
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.ndim == 3 and img.shape[2] in (3, 4) and img.dtype in (np.uint8, np.uint16):
        code = cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
        img = cv2.cvtColor(img, code)
    if img.ndim != 2:
        raise DriverError(f"camera: cannot make a mono8 frame from an image of shape {img.shape}")
    if img.dtype == np.uint8:
        return np.ascontiguousarray(img)
    if img.dtype == np.uint16:
        if not 8 < bit_depth <= 16:
            raise DriverError(f"camera: bit depth {bit_depth} of a 16-bit image must be 9..16")
        scaled = np.rint(img.astype(np.float64) * (255.0 / ((1 << bit_depth) - 1)))
        return np.clip(scaled, 0, 255).astype(np.uint8)
    raise DriverError(f"camera: cannot make a mono8 frame from {img.dtype} pixels")


class WallClock:
    """The real cell's Clock: monotonic wall time; ``sleep`` really sleeps."""

    def now_s(self) -> float:
        return time.monotonic()

    def sleep(self, duration_s: float) -> None:
        if duration_s > 0:
            time.sleep(duration_s)


class _CameraBase:
    def __init__(self, clock: Any = None) -> None:
        self.clock = clock if clock is not None else WallClock()
        self._seq = 0
        self.dropped = 0  # frames that did not come (grab returned None)
        self.last_error: str | None = None  # why the last frame did not come

    def _frame(self, image: np.ndarray, stamp_s: float | None = None) -> Frame:
        self._seq += 1
        stamp = self.clock.now_s() if stamp_s is None else stamp_s
        return Frame(image=image, stamp_s=stamp, seq=self._seq)

    def _drop(self, why: str) -> None:
        self.dropped += 1
        self.last_error = why


class _LiveCamera(_CameraBase):
    """A camera whose read blocks until its next frame: read by a :class:`FrameReader` thread
    between ``_start_reader()`` (in ``connect()``) and ``_stop_reader()`` (in ``disconnect()``).

    ``_read_once()`` is one device read: a mono8 image, a string (why no frame came: a dropped
    frame) or a DriverError (a device error)."""

    def __init__(self, clock: Any = None, timeout_s: float = 0.5) -> None:
        super().__init__(clock)
        self.timeout_s = timeout_s
        self._reader: FrameReader | None = None

    def _read_once(self) -> np.ndarray | str:
        raise NotImplementedError

    def _hand_out(self, result: np.ndarray | str, stamp_s: float) -> Frame | None:
        if isinstance(result, str):
            self._drop(result)
            return None
        return self._frame(result, stamp_s)

    def _start_reader(self, name: str) -> None:
        self._reader = FrameReader(self._read_once, self.clock, self.timeout_s, name)
        self._reader.start()

    def _stop_reader(self) -> None:
        reader, self._reader = self._reader, None
        if reader is not None:
            reader.stop()

    def ready(self) -> bool:
        """A frame (or a drop, or a device error) has come since the last grab; True when there
        is no reader (not connected: a grab raises at once; a file: read when grabbed)."""
        return self._reader is None or self._reader.ready()

    def _grab_live(self) -> Frame | None:
        """The reader's newest result, at once when ready(), else within ``timeout_s``."""
        assert self._reader is not None, "connect() starts the reader"
        reading = self._reader.take()
        return self._hand_out(reading.result, reading.stamp_s)


# --------------------------------------------------------------------------- folder replay
class FolderCamera(_CameraBase):
    """Replays the images of a folder in sorted file-name order, one per ``grab()``.

    After the last image ``grab()`` returns None, or starts again when ``loop``. A file that
    cannot be read is a dropped frame (None, counted in ``dropped``), not an error.
    """

    def __init__(
        self, folder: str | Path, loop: bool = False, clock: Any = None, bit_depth: int = 16
    ) -> None:
        super().__init__(clock)
        self.folder = Path(folder)
        self.loop = loop
        self.bit_depth = bit_depth
        self.files: list[Path] = []
        self._next = 0

    def connect(self) -> None:
        if not self.folder.is_dir():
            raise DriverError(f"camera: image folder {self.folder} does not exist")
        self.files = sorted(
            p for p in self.folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES
        )
        if not self.files:
            raise DriverError(f"camera: no images ({', '.join(IMAGE_SUFFIXES)}) in {self.folder}")
        self._next = 0

    def ready(self) -> bool:
        """Always: a file is read when grabbed, without waiting for a frame."""
        return True

    def grab(self) -> Frame | None:
        if not self.files:
            raise DriverError("camera: not connected (call connect() first)")
        if self._next >= len(self.files):
            if not self.loop:
                self._drop("end of the image folder")
                return None
            self._next = 0
        path = self.files[self._next]
        self._next += 1
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            self._drop(f"cannot read {path.name}")
            return None
        try:
            return self._frame(to_mono8(img, self.bit_depth))
        except DriverError as exc:
            self._drop(f"{path.name}: {exc}")
            return None

    def disconnect(self) -> None:
        self.files = []


# --------------------------------------------------------------------------- OpenCV
class OpenCVCamera(_LiveCamera):
    """An OpenCV ``VideoCapture`` source: a device index (``"0"``), a video file or a URL.

    A live source (a device index or a URL, ``"://"``; ``live`` overrides the guess) is read by
    the background reader, a grab waiting at most ``timeout_s`` for a frame; a video file is
    read when grabbed, frame after frame. ``capture_factory`` builds the capture (default
    ``cv2.VideoCapture``; tests inject one).
    """

    def __init__(
        self,
        source: str | int,
        clock: Any = None,
        capture_factory: Callable[[Any], Any] = cv2.VideoCapture,
        timeout_s: float = 0.5,
        live: bool | None = None,
    ) -> None:
        super().__init__(clock, timeout_s)
        self.source: str | int = int(source) if str(source).isdigit() else source
        self.live = live if live is not None else isinstance(self.source, int) or "://" in str(self.source)
        self._factory = capture_factory
        self._cap: Any = None

    def connect(self) -> None:
        cap = self._factory(self.source)
        if cap is None or not cap.isOpened():
            raise DriverError(f"camera: OpenCV cannot open {self.source!r}")
        if isinstance(self.source, int):
            # A live device: keep only the newest frame, so grab() is not served stale ones.
            cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
        self._cap = cap
        if self.live:
            self._start_reader(f"camera reader {self.source!r}")

    def _read_once(self) -> np.ndarray | str:
        try:
            ok, img = self._cap.read()
        except cv2.error as exc:
            raise DriverError(f"camera: VideoCapture read failed ({exc})") from None
        if not ok or img is None:
            return "no frame from VideoCapture (end of the video or a device timeout)"
        try:
            return to_mono8(img)
        except DriverError as exc:
            return str(exc)

    def grab(self) -> Frame | None:
        if self._cap is None:
            raise DriverError("camera: not connected (call connect() first)")
        if self._reader is not None:
            return self._grab_live()
        return self._hand_out(self._read_once(), self.clock.now_s())

    def disconnect(self) -> None:
        self._stop_reader()  # before the release: the capture is the reader's until it stops
        if self._cap is not None:
            self._cap.release()
            self._cap = None


# --------------------------------------------------------------------------- GenICam
GENICAM_EXTRA = "bt-grasp[genicam]"


def genicam_errors() -> tuple[type[BaseException], ...]:
    """The exceptions harvesters lets through from genicam (``genicam.gentl.*Exception``,
    ``genicam.genapi.*Exception``: not ValueErrors), plus the ValueError/IndexError harvesters
    raises itself for a bad device selector."""
    import sys

    found: set[type[BaseException]] = {ValueError, IndexError}
    for mod in ("genicam.gentl", "genicam.genapi"):
        m = sys.modules.get(mod)
        if m is None:
            try:
                m = importlib.import_module(mod)
            except ImportError:
                continue
        found |= {
            v
            for v in (getattr(m, n) for n in dir(m) if n.endswith("Exception"))
            if isinstance(v, type) and issubclass(v, BaseException)
        }
    return tuple(found)


# Unpacked monochrome pixel formats: bits per pixel in a 16-bit word. Packed ones (Mono10p,
# Mono12Packed) are refused: the camera is set to Mono8 where it offers it.
MONO_BITS = {"Mono8": 8, "Mono10": 10, "Mono12": 12, "Mono14": 14, "Mono16": 16}


def _import_harvesters() -> Any:
    try:
        return importlib.import_module("harvesters.core")
    except ImportError as exc:
        raise DriverError(
            f"camera: GenICam cameras need harvesters ({exc.msg}); install the "
            f"optional extra: pip install '{GENICAM_EXTRA}'"
        ) from None


class HarvestersCamera(_LiveCamera):
    """A GenICam camera through harvesters and a GenTL producer (.cti file).

    harvesters is imported in ``connect()`` (the optional extra ``bt-grasp[genicam]``); tests
    pass a stand-in for ``harvesters.core`` as ``module``, or the real one with ``acquirer_factory``
    replacing the ``ImageAcquirer`` (``Harvester.create``). The camera is set to Mono8 when it
    offers it; otherwise Mono10/12/14/16 frames are scaled from their own bit depth by
    :func:`to_mono8`. The stream keeps only the newest frame (``StreamBufferHandlingMode =
    NewestOnly``) where the producer offers it, so ``grab()`` is never served a stale one.
    genicam's errors are DriverErrors; a fetch that times out is a dropped frame. The fetches
    (``try_fetch(timeout=timeout_s)``) run in the background reader from ``connect()`` to
    ``disconnect()``.
    """

    def __init__(
        self,
        cti_path: str,
        serial_number: str = "",
        timeout_s: float = 0.5,
        clock: Any = None,
        module: Any = None,
        acquirer_factory: Callable[[Any, Any], Any] | None = None,
    ) -> None:
        super().__init__(clock, timeout_s)
        self.cti_path = cti_path
        self.serial_number = serial_number
        self._module = module
        self._acquirer_factory = acquirer_factory
        self._h: Any = None
        self._ia: Any = None
        self._errors: tuple[type[BaseException], ...] = ()
        self.newest_only = False  # the stream keeps only the newest frame
        self.pixel_format = ""

    def connect(self) -> None:
        core = self._module if self._module is not None else _import_harvesters()
        if not Path(self.cti_path).is_file():
            raise DriverError(f"camera: GenTL producer {self.cti_path!r} not found")
        errors = self._errors = genicam_errors()
        h = core.Harvester()
        which = self.serial_number or "#0"
        try:
            h.add_file(self.cti_path)
            h.update()
            if not h.device_info_list:
                raise DriverError(f"camera: no GenICam device found through {self.cti_path}")
            selector = {"serial_number": self.serial_number} if self.serial_number else 0
            # harvesters' ImageAcquirer takes SIGINT over (its handler destroys the acquirer
            # and swallows the Ctrl-C): the run's own handler, which stops the arm, comes back.
            sigint = signal.getsignal(signal.SIGINT)
            try:
                ia = (self._acquirer_factory or (lambda hv, sel: hv.create(sel)))(h, selector)
            finally:
                if threading.current_thread() is threading.main_thread() and sigint is not None:
                    signal.signal(signal.SIGINT, sigint)
            node_map = ia.remote_device.node_map
            pixel_format = getattr(node_map, "PixelFormat", None)
            if pixel_format is not None and "Mono8" in getattr(pixel_format, "symbolics", ()):
                pixel_format.value = "Mono8"
            self.newest_only = _set_newest_only(ia)
            ia.start()
        except errors as exc:
            h.reset()
            raise DriverError(
                f"camera: cannot open GenICam camera {which} ({type(exc).__name__}: {exc})"
            ) from None
        except DriverError:
            h.reset()
            raise
        self._h, self._ia = h, ia
        self._start_reader(f"camera reader {which}")

    def grab(self) -> Frame | None:
        if self._ia is None:
            raise DriverError("camera: not connected (call connect() first)")
        return self._grab_live()

    def _read_once(self) -> np.ndarray | str:
        """One fetch (the reader's): a mono8 image, or why there is none."""
        try:
            buffer = self._ia.try_fetch(timeout=self.timeout_s)  # None on timeout
            if buffer is None:
                return f"no frame within {self.timeout_s} s"
            with buffer:  # the buffer goes back to the acquirer's queue on exit
                component = buffer.payload.components[0]
                fmt = str(component.data_format)
                data = np.asarray(component.data).reshape(component.height, component.width)
                image = data.copy()
        except self._errors as exc:
            if type(exc).__name__ == "TimeoutException":
                return f"no frame within {self.timeout_s} s ({exc})"
            raise DriverError(f"camera: GenICam fetch failed ({type(exc).__name__}: {exc})") from None
        self.pixel_format = fmt
        bits = MONO_BITS.get(fmt)
        if bits is None:
            return f"pixel format {fmt} is not an unpacked monochrome format ({', '.join(MONO_BITS)})"
        try:
            return to_mono8(image, bits if bits > 8 else 16)
        except DriverError as exc:
            return str(exc)

    def disconnect(self) -> None:
        self._stop_reader()  # before the acquirer stops: its fetches are the reader's until then
        if self._ia is not None:
            self._ia.stop()
            self._ia.destroy()
            self._ia = None
        if self._h is not None:
            self._h.reset()
            self._h = None


def _set_newest_only(ia: Any) -> bool:
    """StreamBufferHandlingMode = NewestOnly on the first data stream, where offered."""
    streams = getattr(ia, "data_streams", None) or []
    node = getattr(streams[0].node_map, "StreamBufferHandlingMode", None) if streams else None
    if node is None or "NewestOnly" not in getattr(node, "symbolics", ()):
        return False
    node.value = "NewestOnly"
    return True


def make_camera(cfg: RealConfig, clock: Any = None) -> FolderCamera | OpenCVCamera | HarvestersCamera:
    """The camera named by ``[real] camera_kind`` / ``camera_source`` (not connected yet)."""
    if not cfg.camera_source:
        raise DriverError(
            f"camera: real.camera_source is empty (a folder, a device index or "
            f"video, or a .cti file for camera_kind '{cfg.camera_kind}')"
        )
    if cfg.camera_kind == "folder":
        return FolderCamera(cfg.camera_source, loop=cfg.camera_loop, clock=clock)
    if cfg.camera_kind == "opencv":
        return OpenCVCamera(cfg.camera_source, clock=clock, timeout_s=cfg.camera_timeout_s)
    return HarvestersCamera(cfg.camera_source, cfg.camera_device, cfg.camera_timeout_s, clock=clock)
