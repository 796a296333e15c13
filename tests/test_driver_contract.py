"""One contract per driver Protocol, run over every implementation: mock, real-on-fake, sim.

Each implementation comes with a small harness: how to let time pass in its cell (``advance``),
how to inject a fault mid-motion, and the tolerances its physics allows. The sim parameters
skip only while bt_grasp.drivers.sim.cell does not exist (pytest.importorskip).

Waiting is always a bounded loop on a condition (MAX_STEPS of STEP_S cell time, or WAIT_S
wall time for the threaded real-on-fake drivers); nothing asserts how long anything took.
"""

import dataclasses
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
import pytest

from bt_grasp.config import CellConfig, GripperConfig, RealConfig
from bt_grasp.config.robot import GRIPPER_MAX_FORCE_N
from bt_grasp.datatypes import JointTrajectory
from bt_grasp.drivers.protocols import (
    PADS,
    TAXELS_PER_PAD,
    Arm,
    Camera,
    Clock,
    Conveyor,
    Gripper,
    MotionStatus,
)
from bt_grasp.drivers.real import gripper_protocol as gp
from bt_grasp.drivers.real.camera import FolderCamera, OpenCVCamera, WallClock
from bt_grasp.drivers.real.franka import FrankyArm, PandaPyArm
from bt_grasp.drivers.real.gripper_emulator import GripperEmulator
from bt_grasp.drivers.real.serial_gripper import SerialGripper
from bt_grasp.drivers.testing import ManualClock, MockArm, MockCamera, MockConveyor, MockGripper
from bt_grasp.drivers.testing.camera_standins import WAIT_S as FEED_WAIT_S
from bt_grasp.drivers.testing.camera_standins import Feed, LiveCapture
from bt_grasp.drivers.testing.fake_franka import FakeFranky, FakePandaPy
from bt_grasp.errors import DriverError

os.environ.setdefault("MUJOCO_GL", "osmesa")

STEP_S = 0.01  # cell time per step of a wait loop
MAX_STEPS = 1000  # 10 s of cell time: far beyond every motion below
WAIT_S = 5.0  # wall-time bound for the drivers whose device runs on the wall clock
DELTA_Q_RAD = np.array([0.15, -0.1, 0.1, 0.15, -0.1, 0.1, 0.2])
MOTION_S = 0.6
STILL_ATOL_RAD = 5e-3  # a stopped arm (a servo settling in the sim) drifts less than this


def smooth_trajectory(
    q0: np.ndarray, q1: np.ndarray, duration_s: float = MOTION_S, dt_s: float = 0.002
) -> JointTrajectory:
    """A rest-to-rest cosine blend (continuous velocity, zero at both ends)."""
    n = int(round(duration_s / dt_s)) + 1
    t = np.arange(n) * dt_s
    s = 0.5 - 0.5 * np.cos(np.pi * t / duration_s)
    ds = 0.5 * np.pi / duration_s * np.sin(np.pi * t / duration_s)
    dd = 0.5 * (np.pi / duration_s) ** 2 * np.cos(np.pi * t / duration_s)
    d = (q1 - q0)[None, :]
    return JointTrajectory(
        t_s=t,
        q_rad=q0[None, :] + s[:, None] * d,
        dq_rad_s=ds[:, None] * d,
        ddq_rad_s2=dd[:, None] * d,
        dt_s=dt_s,
    )


def _sim_cell(cfg: CellConfig | None = None):
    cell_mod = pytest.importorskip("bt_grasp.drivers.sim.cell")
    sim = cell_mod.SimCell(cfg if cfg is not None else CellConfig())
    sim.connect()
    return sim


# =========================================================================== harnesses
@dataclass
class Harness:
    """One implementation in its cell."""

    driver: Any
    advance: Callable[[float], None]  # let cell time pass (physics, a fake's clock, wall time)
    inject_fault: Callable[[], None] | None = None  # a fault now (during a motion)
    goal_atol: float = 1e-9  # how close a finished motion ends to its goal (rad or m)
    threaded: bool = False  # the device runs in another thread: waits also take wall time
    extra: dict = field(default_factory=dict)
    cleanup: Callable[[], None] = lambda: None


def run_until(h: Harness, predicate: Callable[[], bool]) -> bool:
    deadline = time.monotonic() + WAIT_S
    for _ in range(MAX_STEPS):
        if predicate():
            return True
        h.advance(STEP_S)
        if h.threaded:
            time.sleep(0.001)  # let the device's thread see the new time
            if time.monotonic() > deadline:
                break
    return predicate()


# ----------------------------------------------------------------- arms
def _arm_mock() -> Harness:
    clock = ManualClock()
    arm = MockArm(clock=clock)
    return Harness(arm, clock.advance, lambda: arm.inject_fault("reflex: injected"))


def _arm_panda_py() -> Harness:
    clock = ManualClock()
    lib = FakePandaPy(clock)
    arm = PandaPyArm(RealConfig(), module=lib)
    arm.connect()

    def advance(dt: float) -> None:
        # The fake's time jumps while the driver streams from its own thread: wait (bounded)
        # for the stream to catch up, so that a loaded machine cannot fake a tracking error.
        clock.advance(dt)
        ctrl = lib.robots[0]._ctrl
        deadline = time.monotonic() + WAIT_S
        while (
            ctrl is not None
            and arm._stream is not None
            and arm._stream.is_alive()
            and ctrl._set_at_s < clock.now_s()
            and time.monotonic() < deadline
        ):
            time.sleep(0.0005)

    return Harness(
        arm,
        advance,
        lambda: lib.robots[0].inject_reflex(),
        goal_atol=RealConfig().goal_tolerance_rad,
        threaded=True,
        cleanup=arm.disconnect,
    )


def _arm_franky() -> Harness:
    clock = ManualClock()
    lib = FakeFranky(clock)
    arm = FrankyArm(RealConfig(), module=lib)
    arm.connect()
    return Harness(
        arm,
        clock.advance,
        lambda: lib.robots[0].inject_reflex(),
        goal_atol=RealConfig().goal_tolerance_rad,
        cleanup=arm.disconnect,
    )


def _arm_sim() -> Harness:
    sim = _sim_cell()

    def reflex() -> None:
        # The sim draws arm_reflex per start(): a fault config of 1 for the next motion.
        sim.faults.cfg = dataclasses.replace(sim.faults.cfg, arm_reflex=1.0)

    h = Harness(
        sim.arm,
        sim.clock.sleep,
        None,
        goal_atol=sim.cfg.sim.arm_settle_tolerance_rad,
        extra={"sim": sim, "reflex_on_start": reflex},
        cleanup=sim.disconnect,
    )
    return h


ARMS = {"mock": _arm_mock, "panda_py-on-fake": _arm_panda_py, "franky-on-fake": _arm_franky, "sim": _arm_sim}


@pytest.fixture(params=list(ARMS))
def arm_h(request):
    h = ARMS[request.param]()
    yield h
    h.cleanup()


def _start_faulting_motion(h: Harness, traj: JointTrajectory) -> None:
    """Start a motion that faults part-way, by whatever means the implementation has."""
    if "reflex_on_start" in h.extra:
        h.extra["reflex_on_start"]()
        h.driver.start(traj)
        return
    h.driver.start(traj)
    assert run_until(h, lambda: not np.allclose(h.driver.state().q_rad, traj.q_rad[0], atol=1e-4))
    h.inject_fault()


def test_arm_follows_the_protocol_and_reports_shapes(arm_h):
    arm = arm_h.driver
    assert isinstance(arm, Arm)
    s = arm.state()
    assert s.q_rad.shape == (7,) and s.dq_rad_s.shape == (7,)
    assert np.all(np.isfinite(s.q_rad)) and s.fault is None and not s.moving
    assert arm.poll() is MotionStatus.IDLE


def test_arm_reaches_the_goal_then_stays_succeeded(arm_h):
    arm = arm_h.driver
    q0 = arm.state().q_rad
    traj = smooth_trajectory(q0, q0 + DELTA_Q_RAD)
    arm.start(traj)
    assert arm.poll() is MotionStatus.RUNNING and arm.state().moving
    assert run_until(arm_h, lambda: arm.poll() is not MotionStatus.RUNNING)
    assert arm.poll() is MotionStatus.SUCCEEDED
    assert arm.poll() is MotionStatus.SUCCEEDED
    s = arm.state()
    assert s.fault is None
    assert np.max(np.abs(s.q_rad - traj.q_rad[-1])) <= arm_h.goal_atol


def test_arm_stop_halts_at_once_and_is_idempotent(arm_h):
    arm = arm_h.driver
    arm.stop()  # idle: a no-op
    assert arm.poll() is MotionStatus.IDLE
    q0 = arm.state().q_rad
    traj = smooth_trajectory(q0, q0 + DELTA_Q_RAD)
    arm.start(traj)
    assert run_until(arm_h, lambda: np.max(np.abs(arm.state().q_rad - q0)) > 0.02)
    arm.stop()
    arm.stop()
    assert arm.poll() is MotionStatus.IDLE
    for _ in range(50):  # let the arm come to rest where it stopped
        arm_h.advance(STEP_S)
    q_stop = arm.state().q_rad
    for _ in range(50):
        arm_h.advance(STEP_S)
    assert arm.poll() is MotionStatus.IDLE
    assert np.max(np.abs(arm.state().q_rad - q_stop)) < STILL_ATOL_RAD
    assert np.max(np.abs(arm.state().q_rad - traj.q_rad[-1])) > 0.01  # it did not go on


def test_arm_refuses_a_trajectory_that_does_not_start_here_or_overlaps(arm_h):
    arm = arm_h.driver
    q0 = arm.state().q_rad
    with pytest.raises(DriverError):
        arm.start(smooth_trajectory(q0 + 0.3, q0))
    arm.start(smooth_trajectory(q0, q0 + DELTA_Q_RAD))
    with pytest.raises(DriverError):
        arm.start(smooth_trajectory(q0, q0 + DELTA_Q_RAD))
    arm.stop()


def test_arm_refuses_a_trajectory_with_a_non_finite_sample_and_stays_still(arm_h):
    """A NaN set point would drive a simulated servo (or a real joint) anywhere: refused at
    the driver's boundary, before anything moves."""
    arm = arm_h.driver
    q0 = arm.state().q_rad
    good = smooth_trajectory(q0, q0 + DELTA_Q_RAD)
    for name, value in (("q_rad", math.nan), ("dq_rad_s", math.inf), ("t_s", math.nan)):
        a = getattr(good, name).copy()
        a[len(a) // 2] = value
        with pytest.raises(DriverError, match=name):
            arm.start(dataclasses.replace(good, **{name: a}))
        assert arm.poll() is not MotionStatus.RUNNING
    arm_h.advance(STEP_S)
    assert np.max(np.abs(arm.state().q_rad - q0)) < STILL_ATOL_RAD


def test_arm_fault_is_visible_fails_the_motion_and_recover_clears_it(arm_h):
    arm = arm_h.driver
    q0 = arm.state().q_rad
    traj = smooth_trajectory(q0, q0 + DELTA_Q_RAD)
    _start_faulting_motion(arm_h, traj)
    assert run_until(arm_h, lambda: arm.poll() is not MotionStatus.RUNNING)
    assert arm.poll() is MotionStatus.FAILED
    s = arm.state()
    assert isinstance(s.fault, str) and s.fault
    for _ in range(100):  # never turns into a success
        arm_h.advance(STEP_S)
    assert arm.poll() is MotionStatus.FAILED
    arm.stop()
    assert arm.poll() is MotionStatus.FAILED  # stop does not clear a fault
    if "sim" in arm_h.extra:
        sim = arm_h.extra["sim"]
        sim.faults.cfg = dataclasses.replace(sim.faults.cfg, arm_reflex=0.0)
    q_f = arm.state().q_rad
    arm.start(smooth_trajectory(q_f, q_f + 0.05))  # a faulted arm does not move
    assert arm.poll() is MotionStatus.FAILED
    assert arm.recover() is True
    assert arm.poll() is MotionStatus.IDLE and arm.state().fault is None
    for _ in range(20):
        arm_h.advance(STEP_S)
    q_r = arm.state().q_rad
    arm.start(smooth_trajectory(q_r, q_r + 0.05))
    assert run_until(arm_h, lambda: arm.poll() is not MotionStatus.RUNNING)
    assert arm.poll() is MotionStatus.SUCCEEDED


# ----------------------------------------------------------------- grippers
MAX_OPENING_M = GripperConfig().max_opening_m
CONTACT_N = GripperConfig().contact_threshold_n
EMPTY_CLOSE_WIDTH_M = 0.02  # closing on nothing stops here (fingers not pressing each other)


def _gripper_mock() -> Harness:
    clock = ManualClock()
    g = MockGripper(clock=clock, polls_to_finish=3, default_contact=False)
    return Harness(g, clock.advance, lambda: g.inject_fault("fault: injected"))


def _gripper_serial() -> Harness:
    emu = GripperEmulator(speed_m_s=0.5).start()
    # Short timings, but a command gets 6 x 0.1 s before it counts as lost and the board 2 s
    # before it counts as silent: far beyond the delays of a loaded machine.
    cfg = RealConfig(
        serial_read_timeout_s=0.005,
        reply_timeout_s=0.1,
        command_retries=5,
        taxel_stream_period_s=0.005,
        stale_timeout_s=2.0,
    )
    g = SerialGripper(cfg, GripperConfig(), port=emu.port)
    g.connect()

    def cleanup() -> None:
        g.disconnect()
        emu.stop()

    def wall(dt: float) -> None:
        time.sleep(dt / 5)  # a wall-clock device: waits are bounded by WAIT_S

    return Harness(
        g,
        wall,
        lambda: emu.set_fault(gp.FaultCode.MOTOR_OVERCURRENT),
        goal_atol=2 * gp.WIDTH_UNIT_M,
        threaded=True,
        cleanup=cleanup,
        extra={"emulator": emu},
    )


def _gripper_sim() -> Harness:
    sim = _sim_cell()
    return Harness(sim.gripper, sim.clock.sleep, None, goal_atol=2e-3, cleanup=sim.disconnect)


GRIPPERS = {"mock": _gripper_mock, "serial-on-emulator": _gripper_serial, "sim": _gripper_sim}


@pytest.fixture(params=list(GRIPPERS))
def gripper_h(request):
    h = GRIPPERS[request.param]()
    yield h
    h.cleanup()


def _finish(h: Harness) -> MotionStatus:
    g = h.driver
    assert run_until(h, lambda: g.poll() is not MotionStatus.RUNNING)
    return g.poll()


def test_gripper_state_has_a_width_and_two_pads_of_seven_taxels(gripper_h):
    g = gripper_h.driver
    assert isinstance(g, Gripper)
    s = g.state()
    assert s.taxels_n.shape == (PADS, TAXELS_PER_PAD) and (PADS, TAXELS_PER_PAD) == (2, 7)
    assert math.isfinite(s.width_m) and 0.0 <= s.width_m <= MAX_OPENING_M + gripper_h.goal_atol
    assert s.fault is None and g.poll() is MotionStatus.IDLE
    assert s.pad_forces_n().shape == (2,)


def test_gripper_opens_fully_and_closes_on_nothing_without_pressure(gripper_h):
    g = gripper_h.driver
    g.open()
    assert g.poll() in (MotionStatus.RUNNING, MotionStatus.SUCCEEDED)
    assert _finish(gripper_h) is MotionStatus.SUCCEEDED
    assert abs(g.state().width_m - MAX_OPENING_M) <= gripper_h.goal_atol
    g.close(force_n=10.0, width_m=EMPTY_CLOSE_WIDTH_M)
    assert _finish(gripper_h) is MotionStatus.SUCCEEDED
    assert run_until(gripper_h, lambda: abs(g.state().width_m - EMPTY_CLOSE_WIDTH_M) <= gripper_h.goal_atol)
    s = g.state()
    assert s.fault is None and not s.moving
    assert np.all(s.pad_forces_n() < CONTACT_N)  # nothing between the fingers


def test_gripper_stop_holds_and_is_idempotent(gripper_h):
    g = gripper_h.driver
    g.stop()
    assert g.poll() is MotionStatus.IDLE
    g.close(force_n=10.0, width_m=EMPTY_CLOSE_WIDTH_M)
    g.stop()
    g.stop()
    assert g.poll() is MotionStatus.IDLE
    for _ in range(20):
        gripper_h.advance(STEP_S)
    w = g.state().width_m
    for _ in range(20):
        gripper_h.advance(STEP_S)
    assert g.poll() is MotionStatus.IDLE
    assert abs(g.state().width_m - w) <= max(gripper_h.goal_atol, 1e-4)
    assert w > EMPTY_CLOSE_WIDTH_M + 0.005  # it did not go on to the goal


def test_gripper_refuses_bad_commands_and_overlapping_motions(gripper_h):
    g = gripper_h.driver
    with pytest.raises(DriverError):
        g.close(force_n=0.0)
    g.close(force_n=10.0, width_m=EMPTY_CLOSE_WIDTH_M)
    if g.poll() is MotionStatus.RUNNING:
        with pytest.raises(DriverError):
            g.open()
    g.stop()


# The gripper's rating (bt_grasp.config.robot: the board's u16 force in mN).
OVER_RATED_FORCE_N = GRIPPER_MAX_FORCE_N + 1.0


def test_gripper_refuses_a_force_or_width_that_is_not_finite_or_beyond_its_rating(gripper_h):
    """close(force_n=nan) is a DriverError naming the value, as are infinities, a force above
    the gripper's rating and a NaN width; nothing moves."""
    g = gripper_h.driver
    width = g.state().width_m
    for force_n, shown in (
        (math.nan, "nan"),
        (math.inf, "inf"),
        (-math.inf, "-inf"),
        (OVER_RATED_FORCE_N, "66"),
    ):
        with pytest.raises(DriverError, match=f"close force {shown}"):
            g.close(force_n=force_n)
    with pytest.raises(DriverError, match="close width nan"):
        g.close(force_n=10.0, width_m=math.nan)
    with pytest.raises(DriverError, match="open width nan"):
        g.open(width_m=math.nan)
    with pytest.raises(DriverError, match="not a number"):
        g.close(force_n="hard")  # type: ignore[arg-type]
    assert g.poll() is not MotionStatus.RUNNING
    assert g.state().width_m == pytest.approx(width, abs=max(gripper_h.goal_atol, 1e-4))
    g.close(force_n=GRIPPER_MAX_FORCE_N, width_m=EMPTY_CLOSE_WIDTH_M)  # the rating itself is allowed
    g.stop()


def test_gripper_fault_fails_the_motion_until_the_next_open(gripper_h):
    if gripper_h.inject_fault is None:
        pytest.skip(
            "this implementation has no gripper fault that fails a motion "
            "(the sim's gripper faults are no-close and taxel dropout)"
        )
    g = gripper_h.driver
    g.close(force_n=10.0, width_m=EMPTY_CLOSE_WIDTH_M)
    gripper_h.inject_fault()
    assert run_until(gripper_h, lambda: g.poll() is MotionStatus.FAILED)
    assert isinstance(g.state().fault, str) and g.state().fault
    g.stop()
    assert g.poll() is MotionStatus.FAILED
    if isinstance(g, MockGripper):
        g.clear_fault()
    g.open()
    assert _finish(gripper_h) is MotionStatus.SUCCEEDED
    assert g.state().fault is None


# ----------------------------------------------------------------- cameras
def _camera_mock(tmp_path) -> Harness:
    img = (np.arange(40 * 60) % 251).astype(np.uint8).reshape(40, 60)
    return Harness(MockCamera([img, None, img], clock=ManualClock()), lambda dt: None)


def _camera_folder(tmp_path) -> Harness:
    for i in range(3):
        cv2.imwrite(str(tmp_path / f"f{i}.png"), np.full((40, 60), 40 * i, np.uint8))
    return Harness(FolderCamera(tmp_path), lambda dt: None)


def _camera_opencv(tmp_path) -> Harness:
    path = tmp_path / "v.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (64, 48))
    if not w.isOpened():
        pytest.skip("no MJPG writer in this OpenCV build")
    for v in (20, 60, 100):
        w.write(np.full((48, 64, 3), v, np.uint8))
    w.release()
    return Harness(OpenCVCamera(str(path)), lambda dt: None)


class _StreamEndsOnDisconnect(OpenCVCamera):
    """The live camera of the harness below: its stand-in's stream ends when it disconnects
    (the read under way returns at once instead of waiting for a frame that never comes)."""

    def __init__(self, feed: Feed) -> None:
        super().__init__(0, capture_factory=lambda s: LiveCapture(s, feed), timeout_s=FEED_WAIT_S)
        self.feed = feed

    def disconnect(self) -> None:
        self.feed.close()
        super().disconnect()


def _camera_opencv_live(tmp_path) -> Harness:
    # A live device on a stand-in whose frames come when the harness lets time pass: one before
    # the first grab, one each advance (the background reader has read it when advance returns).
    feed = Feed(np.full((48, 64, 3), 20, np.uint8))
    cam = _StreamEndsOnDisconnect(feed)

    def advance(dt: float) -> None:
        reads = feed.reads
        feed.deliver(np.full((48, 64, 3), 60, np.uint8))
        feed.wait_reads(reads + 1)

    return Harness(cam, advance, threaded=True, extra={"paced": True, "settle": lambda: feed.wait_reads(2)})


def _camera_sim(tmp_path) -> Harness:
    sim = _sim_cell()
    return Harness(
        sim.camera, sim.clock.sleep, extra={"paced": True, "clock": sim.clock}, cleanup=sim.disconnect
    )


CAMERAS = {
    "mock": _camera_mock,
    "folder": _camera_folder,
    "opencv": _camera_opencv,
    "opencv-live-on-standin": _camera_opencv_live,
    "sim": _camera_sim,
}


@pytest.fixture(params=list(CAMERAS))
def camera_h(request, tmp_path):
    h = CAMERAS[request.param](tmp_path)
    yield h
    h.cleanup()


def test_camera_frames_are_mono8_with_rising_seq_and_time(camera_h):
    cam = camera_h.driver
    assert isinstance(cam, Camera)
    cam.connect()
    frames = []
    for _ in range(3):
        f = cam.grab()
        camera_h.advance(0.05)
        if f is not None:  # None is a dropped frame, allowed by the Protocol
            frames.append(f)
    assert frames
    for f in frames:
        assert f.image.ndim == 2 and f.image.dtype == np.uint8
    assert [f.seq for f in frames] == sorted(set(f.seq for f in frames))
    assert [f.stamp_s for f in frames] == sorted(f.stamp_s for f in frames)
    cam.disconnect()


FRAME_S = 0.05  # cell time that brings a paced camera its next frame (30 fps in the sim)


def test_camera_ready_says_when_a_grab_returns_at_once(camera_h):
    """ready() is a bool and never waits; once a frame has come it is True and the grab then
    takes no cell time; a camera with a frame rate (the sim, a live device) is not ready again
    until its next frame has come."""
    cam = camera_h.driver
    cam.connect()
    camera_h.extra.get("settle", lambda: None)()
    clock = camera_h.extra.get("clock")
    for _ in range(2):
        assert cam.ready() is True
        t = clock.now_s() if clock is not None else None
        cam.grab()
        if clock is not None:
            assert clock.now_s() == t  # the grab let no cell time pass
        if camera_h.extra.get("paced"):
            assert cam.ready() is False
        camera_h.advance(FRAME_S)
    cam.disconnect()


# ----------------------------------------------------------------- conveyors
def _conveyor_mock() -> Harness:
    return Harness(MockConveyor(polls_to_finish=3), lambda dt: None)


def _conveyor_sim() -> Harness:
    sim = _sim_cell()
    return Harness(sim.conveyor, sim.clock.sleep, cleanup=sim.disconnect)


CONVEYORS = {"mock": _conveyor_mock, "sim": _conveyor_sim}


@pytest.fixture(params=list(CONVEYORS))
def conveyor_h(request):
    h = CONVEYORS[request.param]()
    yield h
    h.cleanup()


def test_conveyor_refuses_a_distance_that_is_not_finite(conveyor_h):
    c = conveyor_h.driver
    for distance_m in (math.nan, math.inf, 1e9):
        with pytest.raises(DriverError, match="belt advance"):
            c.advance(distance_m)
    assert c.poll() is not MotionStatus.RUNNING


def test_conveyor_advances_then_succeeds_and_stops_on_request(conveyor_h):
    c = conveyor_h.driver
    assert isinstance(c, Conveyor)
    c.advance(0.05)
    assert c.poll() is MotionStatus.RUNNING
    assert run_until(conveyor_h, lambda: c.poll() is not MotionStatus.RUNNING)
    assert c.poll() is MotionStatus.SUCCEEDED
    assert c.position_m == pytest.approx(0.05)
    c.advance(0.5)
    c.stop()
    c.stop()
    assert c.poll() is MotionStatus.IDLE


# ----------------------------------------------------------------- clocks
def _clock_manual():
    return ManualClock(), 1e-12


def _clock_wall():
    return WallClock(), 0.0


def _clock_sim():
    sim = _sim_cell()
    return sim.clock, sim.cfg.sim.timestep_s


CLOCKS = {"manual": _clock_manual, "wall": _clock_wall, "sim": _clock_sim}


@pytest.mark.parametrize("name", list(CLOCKS))
def test_clock_sleep_moves_time_forward_by_the_duration(name):
    clock, step = CLOCKS[name]()
    assert isinstance(clock, Clock)
    t0 = clock.now_s()
    clock.sleep(0.02)
    t1 = clock.now_s()
    assert t1 >= t0 + 0.02 - step  # the sim rounds to whole physics steps
    if not isinstance(clock, WallClock):
        assert t1 == pytest.approx(t0 + 0.02, abs=step + 1e-9)
