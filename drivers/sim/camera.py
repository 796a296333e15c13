"""The simulated camera: the fixed top-down mono camera, full 1936 x 1216 mono8 frames."""

from __future__ import annotations

import atexit
import math

import mujoco
import numpy as np

from bt_grasp.datatypes import Frame
from bt_grasp.drivers.sim.lens import DistortedView, LensDistortion
from bt_grasp.drivers.sim.world import SimWorld

# Luma weights of ITU-R 601 (what OpenCV's RGB -> grey uses): the camera is monochrome.
LUMA = np.array([0.299, 0.587, 0.114], dtype=np.float32)


class SimCamera:
    """Renders the belt's ROI into a full mono8 frame, with seeded Gaussian sensor noise.

    Frames come at ``sim.camera_fps`` (default 30), as a free-running camera exposes them: a
    grab waits, in the cell's clock, for the next frame not yet delivered (the physics runs
    meanwhile), and the frame's ``stamp_s`` is when it came. So 15 frames of the consistency
    check take half a second of cell time at 30 frames a second, as they would on a real cell.
    ``camera_fps = 0``: a frame whenever asked, no wait.

    A frame exposed since the last one delivered and not yet taken is waiting, as in a real
    camera that keeps its newest frame (a real cell's background reader, a NewestOnly stream):
    a grab then returns it at once, rendered at that moment (its picture and ``stamp_s`` are of
    the grab, at most a tick after the exposure at the tree's rate), and ``ready()`` says so.
    Only when none is waiting does a grab wait for the next exposure. The look-ahead grabs only
    when ``ready()``, so the tree goes on ticking at its own rate between frames.

    The injected fault ``camera_drop`` (drawn per grab): no frame, or an all-black one.
    """

    def __init__(self, world: SimWorld) -> None:
        self._world = world
        self._renderer: mujoco.Renderer | None = None
        self._lens_view: DistortedView | None = None
        self._seq = 0
        self._frame_k = -1  # the index of the last frame delivered (frame k is at k / fps)
        self._noise_rng = np.random.default_rng([world.seed, 2000])
        world.attach(reset=self._reset)

    def _reset(self) -> None:
        """The sensor noise starts again from the world's seed (a reset world is a new run)."""
        self._noise_rng = np.random.default_rng([self._world.seed, 2000])
        self._seq = 0
        self._frame_k = -1

    def connect(self) -> None:
        self._world.connect()

    def disconnect(self) -> None:
        self.close_renderer()

    def close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def lens(self) -> LensDistortion:
        """The lens (sim.lens_k1, lens_k2) about the camera's optical axis, the centre of the
        ROI, with the pinhole's own normalisation: a belt length over the camera height."""
        w = self._world
        geo = w.scene.camera
        _, _, width, height = geo.roi_px
        fx = w.cfg.sim.effects
        return LensDistortion(
            fx.lens_k1,
            fx.lens_k2,
            ((width - 1) / 2.0, (height - 1) / 2.0),
            (geo.height_m / geo.sx_m_px, geo.height_m / geo.sy_m_px),
        )

    def render_roi(self) -> np.ndarray:
        """The ROI as the sensor sees it (mono8, rows already mirrored, through the lens when
        its distortion is on: docs/realistic_cell.md#lens-distortion), without noise."""
        w = self._world
        w.require()
        if self._renderer is None:
            _, _, width, height = w.scene.camera.roi_px
            self._renderer = w.new_renderer(width, height)
            # OSMesa contexts must be freed before the interpreter tears mujoco down.
            atexit.register(self.close_renderer)
        rgb = w.render_camera(self._renderer)
        mono = (rgb[::-1].astype(np.float32) @ LUMA).astype(np.uint8)
        if not w.cfg.sim.effects.distortion:
            return mono
        if self._lens_view is None:
            self._lens_view = DistortedView(self.lens(), mono.shape[1], mono.shape[0])
        return self._lens_view.apply(mono)

    def _newest_exposed(self, fps: float) -> int:
        """The index of the newest frame exposed by now (frame k at k / fps)."""
        return math.floor(self._world.time_s() * fps + 1e-9)

    def ready(self) -> bool:
        """Whether a frame has been exposed since the last one delivered (a state read: the
        cell as of the last command): a grab now returns it at once."""
        fps = self._world.cfg.sim.camera_fps
        return fps <= 0 or self._newest_exposed(fps) > self._frame_k

    def _wait_for_frame(self) -> None:
        """Take the newest frame exposed since the last one delivered, or else let the cell run
        until the next one is exposed."""
        w = self._world
        fps = w.cfg.sim.camera_fps
        if fps <= 0:
            return
        newest = self._newest_exposed(fps)
        if newest > self._frame_k:
            self._frame_k = newest
            return
        # None is waiting (the newest exposed is the last delivered): the next one.
        now = w.time_s()
        k = self._frame_k + 1
        dt = w.timestep_s()
        # Up to the first physics step at or after the exposure (frame k at k / fps).
        n = math.ceil((k / fps - now) / dt - 1e-9)
        if n > 0:
            w.step(n)
        self._frame_k = k

    def grab(self) -> Frame | None:
        compute = self._world.compute
        compute.catch_up()
        # Waiting for the exposure, rendering and the noise are the simulator's work, not the
        # software's: a real camera's frame arrives made (a compute charge leaves it out).
        with compute.simulating:
            return self._grab()

    def _grab(self) -> Frame | None:
        w = self._world
        pc = w.cfg.perception
        self._wait_for_frame()
        stamp = w.time_s()
        frame = np.zeros((pc.frame_height_px, pc.frame_width_px), dtype=np.uint8)
        if w.faults.draw("camera_drop"):
            if w.faults.rng("camera_drop").random() < 0.5:
                return None
            self._seq += 1
            return Frame(image=frame, stamp_s=stamp, seq=self._seq)
        roi = self.render_roi()
        std = w.cfg.sim.camera_noise_std
        if std > 0:
            noisy = roi.astype(np.float32)
            noisy += self._noise_rng.standard_normal(roi.shape, dtype=np.float32) * std
            roi = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
        u0, v0, width, height = w.scene.camera.roi_px
        frame[v0 : v0 + height, u0 : u0 + width] = roi
        self._seq += 1
        return Frame(image=frame, stamp_s=stamp, seq=self._seq)
