"""Camera drivers: mono8 conversion rules, folder replay, OpenCV VideoCapture, GenICam on a fake;
the live cameras' background reader on stand-ins for the device whose reads the test paces."""

import importlib.util
import signal
import threading
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from bt_grasp.config import RealConfig
from bt_grasp.drivers.mock import ManualClock
from bt_grasp.drivers.real.camera import FolderCamera, HarvestersCamera, OpenCVCamera, make_camera, to_mono8
from bt_grasp.drivers.testing.camera_standins import WAIT_S, Feed, LiveCapture, PacedAcquirer
from bt_grasp.errors import DriverError

JPEG_ATOL = 4  # grey levels: MJPG is lossy, flat frames stay within a few levels
READ_TIMEOUT_S = 0.2  # the live cameras' timeout_s in the reader tests (they grab only when ready)


def _reader_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name.startswith("camera reader")]


# ----------------------------------------------------------------- conversion rules
def test_to_mono8_keeps_mono8_and_scales_16_bit_to_full_range():
    m = np.arange(12, dtype=np.uint8).reshape(3, 4)
    assert to_mono8(m) is not None and np.array_equal(to_mono8(m), m)
    w = np.array([[0, 32768, 65535]], dtype=np.uint16)
    assert to_mono8(w).tolist() == [[0, 128, 255]]
    twelve = np.array([[0, 2048, 4095]], dtype=np.uint16)  # Mono12 in 16-bit words
    assert to_mono8(twelve, bit_depth=12).tolist() == [[0, 128, 255]]


def test_to_mono8_converts_colour_by_luminance_and_squeezes_one_channel():
    bgr = np.zeros((2, 2, 3), np.uint8)
    bgr[..., 2] = 200  # pure red in OpenCV's BGR order
    assert to_mono8(bgr)[0, 0] == round(0.299 * 200)
    bgra = np.dstack([bgr, np.full((2, 2), 255, np.uint8)])
    assert np.array_equal(to_mono8(bgra), to_mono8(bgr))
    one = np.full((2, 3, 1), 7, np.uint8)
    assert to_mono8(one).shape == (2, 3)


def test_to_mono8_refuses_what_it_cannot_convert():
    with pytest.raises(DriverError, match="float32"):
        to_mono8(np.zeros((2, 2), np.float32))
    with pytest.raises(DriverError, match="shape"):
        to_mono8(np.zeros((2, 2, 2), np.uint8))


# ----------------------------------------------------------------- folder replay
def _write_folder(tmp_path):
    cv2.imwrite(str(tmp_path / "b_002.png"), np.full((4, 6), 20, np.uint8))
    cv2.imwrite(str(tmp_path / "a_001.png"), np.full((4, 6), 10, np.uint8))
    colour = np.zeros((4, 6, 3), np.uint8)
    colour[..., 1] = 100  # green
    cv2.imwrite(str(tmp_path / "c_003.png"), colour)
    cv2.imwrite(str(tmp_path / "d_004.png"), np.full((4, 6), 65535, np.uint16))
    (tmp_path / "notes.txt").write_text("not an image")
    return tmp_path


def test_folder_replay_hands_out_sorted_files_as_mono8_frames(tmp_path):
    clock = ManualClock()
    cam = FolderCamera(_write_folder(tmp_path), clock=clock)
    cam.connect()
    assert [p.name for p in cam.files] == ["a_001.png", "b_002.png", "c_003.png", "d_004.png"]
    values, seqs = [], []
    for _ in range(4):
        f = cam.grab()
        clock.sleep(0.1)
        assert f.image.dtype == np.uint8 and f.image.shape == (4, 6)
        values.append(int(f.image[0, 0]))
        seqs.append((f.seq, round(f.stamp_s, 6)))
    assert values == [10, 20, round(0.587 * 100), 255]
    assert seqs == [(1, 0.0), (2, 0.1), (3, 0.2), (4, 0.3)]
    assert cam.grab() is None and cam.last_error == "end of the image folder"


def test_folder_replay_loops_when_asked_and_drops_unreadable_files(tmp_path):
    cv2.imwrite(str(tmp_path / "1.png"), np.full((2, 2), 5, np.uint8))
    (tmp_path / "2.png").write_bytes(b"this is not a PNG")
    cam = FolderCamera(tmp_path, loop=True)
    cam.connect()
    got = [cam.grab() for _ in range(4)]
    assert [None if f is None else int(f.image[0, 0]) for f in got] == [5, None, 5, None]
    assert cam.dropped == 2 and "2.png" in cam.last_error


def test_folder_replay_refuses_missing_or_empty_folders(tmp_path):
    with pytest.raises(DriverError, match="does not exist"):
        FolderCamera(tmp_path / "nope").connect()
    with pytest.raises(DriverError, match="no images"):
        FolderCamera(tmp_path).connect()
    with pytest.raises(DriverError, match="not connected"):
        FolderCamera(tmp_path).grab()


# ----------------------------------------------------------------- OpenCV VideoCapture
def test_videocapture_reads_a_video_file_as_mono8_frames(tmp_path):
    path = tmp_path / "belt.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (64, 48))
    if not writer.isOpened():
        pytest.skip("this OpenCV build has no MJPG writer")
    levels = [30, 90, 150, 210]
    for v in levels:
        writer.write(np.full((48, 64, 3), v, np.uint8))
    writer.release()
    cam = OpenCVCamera(str(path), clock=ManualClock())
    cam.connect()
    frames = [cam.grab() for _ in range(len(levels))]
    if frames[0] is None:
        pytest.skip("this OpenCV build cannot decode MJPG")
    for f, v in zip(frames, levels):
        assert f.image.dtype == np.uint8 and f.image.shape == (48, 64)
        assert abs(float(f.image.mean()) - v) <= JPEG_ATOL
    assert cam.grab() is None and cam.dropped == 1
    cam.disconnect()


def test_videocapture_refuses_a_source_it_cannot_open(tmp_path):
    with pytest.raises(DriverError, match="cannot open"):
        OpenCVCamera(str(tmp_path / "missing.avi")).connect()


def _live(feed: Feed, clock=None, timeout_s: float = READ_TIMEOUT_S):
    caps: list[LiveCapture] = []
    factory = lambda s: caps.append(LiveCapture(s, feed)) or caps[-1]  # noqa: E731
    return OpenCVCamera("0", clock=clock, capture_factory=factory, timeout_s=timeout_s), caps


def _bgr(level: int) -> np.ndarray:
    return np.full((2, 3, 3), level, np.uint8)


def test_the_live_capture_stand_in_offers_only_what_videocapture_has():
    names = {n for n in dir(LiveCapture("0", Feed())) if not n.startswith("_")}
    assert names <= set(dir(cv2.VideoCapture))


def test_videocapture_device_index_asks_for_the_newest_frame_only():
    feed = Feed(_bgr(0))
    cam, caps = _live(feed, timeout_s=WAIT_S)
    cam.connect()
    assert caps[0]._source == 0 and caps[0]._props == {cv2.CAP_PROP_BUFFERSIZE: 1}
    assert cam.grab().image.shape == (2, 3)
    feed.close()
    cam.disconnect()


def test_a_live_camera_hands_out_the_newest_frame_at_once_stamped_when_it_came():
    clock, feed = ManualClock(), Feed()
    cam, _ = _live(feed, clock)
    cam.connect()
    assert not cam.ready()  # nothing has come yet
    clock.advance(1.0)
    feed.deliver(_bgr(10))
    feed.wait_reads(2)
    clock.advance(1.0)
    feed.deliver(_bgr(20))
    feed.wait_reads(3)
    clock.advance(1.0)
    assert cam.ready()
    f = cam.grab()
    assert (int(f.image[0, 0]), f.stamp_s, f.seq) == (20, 2.0, 1)  # the newest, when it came
    assert not cam.ready()  # the older one was replaced, not queued
    assert cam.dropped == 0
    feed.close()
    cam.disconnect()


def test_a_live_camera_with_no_frame_waiting_waits_for_the_next_one_bounded():
    feed = Feed()
    cam, _ = _live(feed)
    cam.connect()
    assert cam.grab() is None  # none came within timeout_s: a dropped frame
    assert cam.dropped == 1 and cam.last_error == f"no frame within {READ_TIMEOUT_S} s"
    feed.close()
    cam.disconnect()


def test_a_live_camera_reports_a_drop_as_none_and_counts_it():
    feed = Feed(None)
    cam, _ = _live(feed)
    cam.connect()
    feed.wait_reads(2)
    assert cam.ready() and cam.grab() is None
    assert cam.dropped == 1 and "no frame from VideoCapture" in cam.last_error
    feed.deliver(_bgr(30))
    feed.wait_reads(3)
    assert cam.ready() and int(cam.grab().image[0, 0]) == 30
    assert cam.dropped == 1
    feed.close()
    cam.disconnect()


def test_a_device_error_in_the_reader_is_a_driver_error_on_every_next_grab(monkeypatch):
    escaped = []
    monkeypatch.setattr(threading, "excepthook", escaped.append)
    feed = Feed(cv2.error("device lost"))
    cam, _ = _live(feed)
    cam.connect()
    feed.wait_reads(1)
    feed.reader.join(WAIT_S)  # the error ended it
    assert not feed.reader.is_alive() and cam.ready()  # the grab raises at once
    for _ in range(2):  # never lost: not once, then silence
        with pytest.raises(DriverError, match="VideoCapture read failed.*device lost"):
            cam.grab()
    assert escaped == []  # no traceback from the thread
    cam.disconnect()


def test_a_live_camera_reader_stops_on_disconnect_and_the_capture_is_released_after():
    feed = Feed(_bgr(5))
    cam, caps = _live(feed)
    cam.connect()
    feed.wait_reads(2)
    reader = feed.reader
    assert reader is not None and reader.name.startswith("camera reader")
    feed.close()
    cam.disconnect()
    assert not reader.is_alive() and _reader_threads() == [] and caps[0]._released
    reads = feed.reads
    with pytest.raises(DriverError, match="not connected"):
        cam.grab()
    assert cam.ready() and feed.reads == reads  # nothing reads the device any more


def test_a_video_file_is_read_when_grabbed_without_a_reader(tmp_path):
    cam = OpenCVCamera(str(tmp_path / "belt.avi"), capture_factory=lambda s: LiveCapture(s, Feed(_bgr(1))))
    cam.connect()
    assert _reader_threads() == [] and cam.ready()
    assert int(cam.grab().image[0, 0]) == 1
    cam.disconnect()


# ----------------------------------------------------------------- GenICam (fake harvesters)
class _FakeBuffer:
    """Mirrors harvesters.core.Buffer: a context manager with payload.components[0]."""

    def __init__(self, image):
        fmt = "Mono8" if image.dtype == np.uint8 else "Mono12"
        comp = SimpleNamespace(
            data=image.reshape(-1), height=image.shape[0], width=image.shape[1], data_format=fmt
        )
        self.payload = SimpleNamespace(components=[comp])
        self.queued = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.queued = True


class _FakeHarvestersCore:
    """Stands for harvesters.core: Harvester().add_file/update/device_info_list/create/reset,
    ImageAcquirer.remote_device.node_map/start/try_fetch/stop/destroy."""

    def __init__(self, frames, devices=("SN1",)):
        core = self
        self.feed = Feed(*frames)  # a fetch waits for the test: a frame, or None (a timeout)
        self.devices = list(devices)
        self.log = []

        class Acquirer:
            def __init__(self):
                self.remote_device = SimpleNamespace(
                    node_map=SimpleNamespace(
                        PixelFormat=SimpleNamespace(value="Mono12", symbolics=("Mono8", "Mono12"))
                    )
                )

            def start(self):
                core.log.append("start")

            def try_fetch(self, timeout):
                core.log.append(("try_fetch", timeout))
                item = core.feed.next()
                return None if item is None or item is Feed.CLOSED else _FakeBuffer(item)

            def stop(self):
                core.log.append("stop")

            def destroy(self):
                core.log.append("destroy")

        class Harvester:
            def __init__(self):
                self.device_info_list = []

            def add_file(self, path):
                core.log.append(("add_file", path))

            def update(self):
                self.device_info_list = [SimpleNamespace(serial_number=s) for s in core.devices]

            def create(self, key):
                core.log.append(("create", key))
                core.acquirer = Acquirer()
                return core.acquirer

            def reset(self):
                core.log.append("reset")

        self.Harvester = Harvester


def test_genicam_camera_sets_mono8_and_fetches_with_a_timeout(tmp_path):
    cti = tmp_path / "producer.cti"
    cti.write_bytes(b"")
    core = _FakeHarvestersCore([np.full((3, 5), 77, np.uint8)])
    cam = HarvestersCamera(str(cti), serial_number="SN1", timeout_s=0.25, module=core)
    cam.connect()
    assert core.acquirer.remote_device.node_map.PixelFormat.value == "Mono8"
    assert ("create", {"serial_number": "SN1"}) in core.log
    core.feed.wait_reads(2)  # the reader fetched the frame
    f = cam.grab()
    assert f.image.shape == (3, 5) and f.image.dtype == np.uint8 and f.image[0, 0] == 77
    core.feed.deliver(None)
    core.feed.wait_reads(3)
    assert cam.grab() is None and "0.25 s" in cam.last_error  # timeout: a dropped frame
    assert ("try_fetch", 0.25) in core.log
    core.feed.close()
    cam.disconnect()
    assert core.log[-3:] == ["stop", "destroy", "reset"]


def test_genicam_camera_refuses_missing_producer_or_device(tmp_path):
    core = _FakeHarvestersCore([], devices=())
    with pytest.raises(DriverError, match="not found"):
        HarvestersCamera(str(tmp_path / "x.cti"), module=core).connect()
    cti = tmp_path / "p.cti"
    cti.write_bytes(b"")
    with pytest.raises(DriverError, match="no GenICam device"):
        HarvestersCamera(str(cti), module=core).connect()


@pytest.mark.skipif(
    importlib.util.find_spec("harvesters") is not None,
    reason="harvesters is installed: the missing-extra message cannot show",
)
def test_genicam_without_harvesters_names_the_extra(tmp_path):
    with pytest.raises(DriverError, match=r"bt-grasp\[genicam\]"):
        HarvestersCamera(str(tmp_path / "p.cti")).connect()


# ----------------------------------------------------------------- from the config
def test_make_camera_follows_the_config(tmp_path):
    assert isinstance(make_camera(RealConfig(camera_source=str(tmp_path))), FolderCamera)
    assert isinstance(make_camera(RealConfig(camera_kind="opencv", camera_source="0")), OpenCVCamera)
    assert isinstance(make_camera(RealConfig(camera_kind="genicam", camera_source="a.cti")), HarvestersCamera)
    with pytest.raises(DriverError, match="camera_source is empty"):
        make_camera(RealConfig())


# ----------------------------------------------------------------- the real harvesters
def _viky_cti() -> str:
    """genicam's wheel ships a GenTL producer with virtual cameras (viky.cti): the real
    harvesters and the real genicam then run end to end, with no camera."""
    import importlib.util
    from pathlib import Path

    if importlib.util.find_spec("harvesters") is None:
        pytest.skip("harvesters is not installed: `pip install -e '.[test]'` brings it (CI has it)")
    import genicam

    cti = Path(genicam.__file__).parent / "viky.cti"
    if not cti.is_file():
        pytest.skip("this genicam build ships no viky.cti producer")
    return str(cti)


def test_real_harvesters_camera_grabs_mono8_frames_from_a_virtual_genicam_device():
    cam = HarvestersCamera(_viky_cti(), timeout_s=2.0)
    before = signal.getsignal(signal.SIGINT)
    cam.connect()
    try:
        # harvesters' ImageAcquirer installs a SIGINT handler that swallows Ctrl-C (it only
        # destroys the acquirer): the run's handler, which stops the arm, must stay.
        assert signal.getsignal(signal.SIGINT) is before
        frame = cam.grab()
        assert frame is not None and frame.image.dtype == np.uint8 and frame.image.ndim == 2
        assert cam.pixel_format == "Mono8"  # switched from the device's RGBa8 default
        assert frame.image.shape == (400, 400)
    finally:
        cam.disconnect()


class _FailingAcquirer:
    """The real ImageAcquirer with its fetch failing the way genicam fails (a stand-in for the
    one object that talks to the camera: only ImageAcquirer's names)."""

    def __init__(self, ia, exc) -> None:
        self._ia, self._exc = ia, exc
        self.remote_device, self.data_streams = ia.remote_device, ia.data_streams
        self._fetched = threading.Event()
        self._reader: threading.Thread | None = None  # the thread that fetches

    def start(self) -> None:
        self._ia.start()

    def try_fetch(self, timeout: float = 0.0):
        self._reader = threading.current_thread()
        self._fetched.set()
        raise self._exc

    def stop(self) -> None:
        self._ia.stop()

    def destroy(self) -> None:
        self._ia.destroy()


def test_genicam_errors_are_driver_errors_and_a_fetch_timeout_is_a_dropped_frame():
    from harvesters.core import ImageAcquirer

    cti = _viky_cti()
    import genicam.gentl as gentl

    assert {n for n in dir(_FailingAcquirer) if not n.startswith("_")} <= set(dir(ImageAcquirer))
    for exc, dropped in (
        (gentl.TimeoutException("timeout"), True),
        (gentl.IoException("device lost"), False),
    ):
        acquirers = []

        def failing(h, sel, e=exc):
            acquirers.append(_FailingAcquirer(h.create(sel), e))
            return acquirers[-1]

        cam = HarvestersCamera(cti, timeout_s=0.5, acquirer_factory=failing)
        cam.connect()
        try:
            if dropped:
                assert cam.grab() is None and "no frame within" in cam.last_error
            else:
                assert acquirers[0]._fetched.wait(WAIT_S)
                acquirers[0]._reader.join(WAIT_S)  # the error ended it
                assert cam.ready()
                with pytest.raises(DriverError, match="IoException"):
                    cam.grab()
        finally:
            cam.disconnect()
    cam = HarvestersCamera(cti, serial_number="no-such-camera")
    with pytest.raises(DriverError, match="cannot open GenICam camera no-such-camera"):
        cam.connect()


def test_the_real_harvesters_camera_reads_in_the_background_newest_frame_drop_error_and_stop():
    from harvesters.core import ImageAcquirer

    cti = _viky_cti()
    import genicam.gentl as gentl

    assert {n for n in dir(PacedAcquirer) if not n.startswith("_")} <= set(dir(ImageAcquirer))
    clock, feed = ManualClock(), Feed()
    cam = HarvestersCamera(
        cti,
        timeout_s=READ_TIMEOUT_S,
        clock=clock,
        acquirer_factory=lambda h, sel: PacedAcquirer(h.create(sel), feed),
    )
    cam.connect()
    try:
        assert not cam.ready()
        clock.advance(1.0)
        feed.deliver("frame")
        feed.wait_reads(2)
        clock.advance(1.0)
        feed.deliver("frame")
        feed.wait_reads(3)
        assert cam.ready()
        f = cam.grab()
        assert f.image.shape == (400, 400) and f.image.dtype == np.uint8 and f.stamp_s == 2.0
        assert not cam.ready()  # two came, the newest was handed out
        feed.deliver(None)  # a fetch that times out
        feed.wait_reads(4)
        assert cam.ready() and cam.grab() is None and "no frame within" in cam.last_error
        assert cam.dropped == 1
        feed.deliver(gentl.IoException("device lost"))  # to the fetch under way
        reader = feed.reader
        reader.join(WAIT_S)
        assert not reader.is_alive() and cam.ready()
        with pytest.raises(DriverError, match="IoException"):
            cam.grab()
    finally:
        cam.disconnect()
    assert _reader_threads() == []


def test_mono10_and_mono12_are_scaled_from_their_own_bit_depth():
    for bits in (10, 12):
        full = (1 << bits) - 1
        img = np.array([[0, full // 2, full]], dtype=np.uint16)
        np.testing.assert_array_equal(to_mono8(img, bits), [[0, 127, 255]])
    # Read as 16 bit, the brightest Mono12 pixel would come out at 1/16 of white.
    assert to_mono8(np.array([[4095]], dtype=np.uint16), 16)[0, 0] == 16
