"""The simulated cell: the arm follows trajectories, the gripper grasps and lifts every object
with pressure on its taxels (none when empty), the belt moves objects, faults fire as set."""

import math

import numpy as np
import pytest

from bt_grasp.config import CellConfig, FaultConfig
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
from bt_grasp.drivers.sim.cell import OBJECT_NAMES, SimCell, SimError
from bt_grasp.drivers.sim.faults import FaultInjector
from bt_grasp.drivers.sim.objects import OBJECTS
from bt_grasp.errors import DriverError
from bt_grasp.kinematics import IKSolver
from bt_grasp.robot_model import load_panda_arm

TICK_S = 0.01
POS_ATOL_M = 1e-3
TRACKING_ATOL_RAD = 5e-3  # during a motion at the default speed scaling
LIFT_MIN_M = 0.1  # the object's base above the belt after the lift
SQUEEZE_RTOL = 0.06  # pad force vs the close force (the finger in the ring's hole also leans on its frame)


def quintic(q0, q1, duration_s, dt_s=0.001) -> JointTrajectory:
    """A rest-to-rest joint trajectory (min-jerk profile): test input for the arm."""
    n = max(2, int(math.ceil(duration_s / dt_s)) + 1)
    t = np.arange(n) * dt_s
    s = t / t[-1]
    p = 10 * s**3 - 15 * s**4 + 6 * s**5
    dp = (30 * s**2 - 60 * s**3 + 30 * s**4) / t[-1]
    ddp = (60 * s - 180 * s**2 + 120 * s**3) / t[-1] ** 2
    dq = np.asarray(q1) - np.asarray(q0)
    return JointTrajectory(
        t_s=t, q_rad=q0 + p[:, None] * dq, dq_rad_s=dp[:, None] * dq, ddq_rad_s2=ddp[:, None] * dq, dt_s=dt_s
    )


def run_until_done(poll, clock, timeout_s=20.0):
    t = 0.0
    status = poll()
    while status is MotionStatus.RUNNING and t < timeout_s:
        clock.sleep(TICK_S)
        t += TICK_S
        status = poll()
    return status


def move(cell, q_goal, speed_rad_s=1.0):
    q0 = cell.arm.state().q_rad
    duration = max(0.3, 1.9 * float(np.max(np.abs(np.asarray(q_goal) - q0))) / speed_rad_s)
    cell.arm.start(quintic(q0, q_goal, duration))
    return run_until_done(cell.arm.poll, cell.clock)


@pytest.fixture(scope="module")
def ik():
    cfg = CellConfig()
    return IKSolver(load_panda_arm(), cfg.kinematics)


@pytest.fixture
def cell():
    c = SimCell(CellConfig(), seed=0)
    c.connect()
    yield c
    c.disconnect()


def faulty_cell(**faults) -> SimCell:
    c = SimCell(CellConfig(faults=FaultConfig(**faults)), seed=3)
    c.connect()
    return c


def grasp_pose(truth):
    """A top-down grasp (x, y, yaw) across each object's narrow side (by hand, not the planner)."""
    th = truth.yaw_rad
    if truth.name == "u_shape":  # across the base bar, one finger in the notch
        off = OBJECTS["u_shape"].geoms[0].pos[1]
        return truth.x_m - off * math.sin(th), truth.y_m + off * math.cos(th), th
    if truth.name == "o_shape":  # across the ring, one finger in the hole
        off = OBJECTS["o_shape"].geoms[0].pos[0]
        return truth.x_m + off * math.cos(th), truth.y_m + off * math.sin(th), th + math.pi / 2
    return truth.x_m, truth.y_m, th  # boxes, banana: narrow along the object's y; balls: any


def pick(cell, ik, truth, lift=True):
    cfg = cell.cfg
    x, y, yaw = grasp_pose(truth)
    yaw = (yaw + math.pi / 2) % math.pi - math.pi / 2
    z = cfg.kinematics.belt_height_m + cfg.kinematics.grasp_height_m
    above = ik.solve(x, y, z + cfg.kinematics.approach_height_m, yaw, cell.arm.state().q_rad)
    at = ik.solve(x, y, z, yaw, above.q_rad)
    assert above.ok and at.ok
    assert move(cell, above.q_rad) is MotionStatus.SUCCEEDED
    assert move(cell, at.q_rad, speed_rad_s=0.3) is MotionStatus.SUCCEEDED
    cell.gripper.close(cfg.gripper.close_force_n)
    assert run_until_done(cell.gripper.poll, cell.clock) is MotionStatus.SUCCEEDED
    closed = cell.gripper.state()
    if lift:
        move(cell, above.q_rad, speed_rad_s=0.3)
        cell.clock.sleep(0.3)
    return closed, at


def test_sim_drivers_follow_the_protocols(cell):
    assert isinstance(cell.camera, Camera) and isinstance(cell.arm, Arm)
    assert isinstance(cell.gripper, Gripper) and isinstance(cell.conveyor, Conveyor)
    assert isinstance(cell.clock, Clock)
    c = cell.as_cell()
    assert c.extras["sim"] is cell and c.conveyor is cell.conveyor


def test_sim_tcp_is_the_ik_tcp(cell, ik):
    q = np.asarray(cell.cfg.motion.home_q_rad)
    p, rot = cell.tcp_pose()
    np.testing.assert_allclose(p, ik.fk_pose(q).translation, atol=1e-9)
    np.testing.assert_allclose(rot, ik.fk_pose(q).rotation, atol=1e-9)
    # An IK configuration for a grasp on the belt puts the sim's TCP at the IK's pose.
    res = ik.solve(0.3, 0.45, 0.1, 0.4, q)
    assert res.ok
    assert move(cell, res.q_rad) is MotionStatus.SUCCEEDED
    p, rot = cell.tcp_pose()
    np.testing.assert_allclose(p, [0.3, 0.45, 0.1], atol=POS_ATOL_M)
    assert math.atan2(rot[1, 0], rot[0, 0]) == pytest.approx(0.4, abs=2e-3)


def test_clock_sleep_steps_the_physics(cell):
    t0 = cell.clock.now_s()
    for _ in range(10):
        cell.clock.sleep(0.005)  # not a whole number of 2 ms steps: the rest carries over
    assert cell.clock.now_s() - t0 == pytest.approx(0.05, abs=cell.cfg.sim.timestep_s)
    with pytest.raises(ValueError):
        cell.clock.sleep(-1.0)


def test_arm_tracks_a_trajectory_and_succeeds_when_settled(cell):
    q0 = cell.arm.state().q_rad
    q1 = q0 + np.array([0.4, -0.2, 0.3, 0.3, -0.4, 0.3, 0.5])
    traj = quintic(q0, q1, 1.5)
    cell.arm.start(traj)
    worst, t = 0.0, 0.0
    while t < traj.duration_s - 1e-9:
        assert cell.arm.poll() is MotionStatus.RUNNING
        cell.clock.sleep(TICK_S)
        t += TICK_S
        worst = max(worst, float(np.max(np.abs(cell.arm.state().q_rad - traj.sample(t)))))
    assert worst < TRACKING_ATOL_RAD
    assert run_until_done(cell.arm.poll, cell.clock) is MotionStatus.SUCCEEDED
    np.testing.assert_allclose(cell.arm.state().q_rad, q1, atol=cell.cfg.sim.arm_settle_tolerance_rad)
    assert cell.arm.poll() is MotionStatus.SUCCEEDED  # the outcome stays until the next start


def test_arm_stop_holds_where_it_is(cell):
    q0 = cell.arm.state().q_rad
    cell.arm.start(quintic(q0, q0 + 0.5, 2.0))
    cell.clock.sleep(0.8)
    cell.arm.stop()
    assert cell.arm.poll() is MotionStatus.IDLE
    q_stop = cell.arm.state().q_rad
    cell.clock.sleep(1.0)
    np.testing.assert_allclose(cell.arm.state().q_rad, q_stop, atol=1e-3)
    assert not cell.arm.state().moving
    cell.arm.stop()  # safe again


def test_arm_refuses_a_trajectory_that_starts_elsewhere(cell):
    q0 = cell.arm.state().q_rad
    with pytest.raises(DriverError, match="rad from the current"):
        cell.arm.start(quintic(q0 + 0.3, q0, 1.0))
    cell.arm.start(quintic(q0, q0 + 0.1, 1.0))
    with pytest.raises(DriverError, match="running"):
        cell.arm.start(quintic(q0, q0 + 0.1, 1.0))


def test_gripper_matches_the_thesis_gripper(cell):
    m = cell.model
    import mujoco

    # Each pad: 7 taxels side by side, 41 x 30.5 mm in all.
    for k in range(PADS):
        ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"pad_{k}_{i}") for i in range(TAXELS_PER_PAD)]
        x = [cell.model.geom_pos[i][0] for i in ids]
        span = (x[-1] + m.geom_size[ids[-1]][0]) - (x[0] - m.geom_size[ids[0]][0])
        assert span == pytest.approx(0.041) and np.all(np.diff(x) > 0)
        # Capsules: radius, then the half length of the straight part (the height less the caps).
        assert all(2 * (m.geom_size[i][1] + m.geom_size[i][0]) == pytest.approx(0.0305) for i in ids)
    assert cell.gripper.state().width_m >= 0.117  # 100 px, the planner's widest grasp
    assert cell.gripper.state().taxels_n.shape == (PADS, TAXELS_PER_PAD)
    # At yaw 0 the fingers close along the base y axis: the pads sit at +-y of the TCP.
    tcp, _ = cell.tcp_pose()
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"pad_{k}_3") for k in range(PADS)]
    offsets = cell.data.geom_xpos[ids] - tcp  # the middle taxels
    assert np.all(np.abs(offsets[:, 0]) < 1e-6) and np.all(np.abs(offsets[:, 2]) < 1e-6)
    assert offsets[0, 1] == pytest.approx(-offsets[1, 1])
    assert abs(offsets[0, 1]) > 0.05


def test_empty_close_reaches_the_width_and_reads_no_pressure(cell):
    cell.gripper.close(cell.cfg.gripper.close_force_n)
    assert cell.gripper.poll() is MotionStatus.RUNNING
    assert run_until_done(cell.gripper.poll, cell.clock) is MotionStatus.SUCCEEDED
    state = cell.gripper.state()
    assert state.width_m < 0.002
    assert np.all(state.taxels_n == 0.0)
    cell.gripper.open()
    assert run_until_done(cell.gripper.poll, cell.clock) is MotionStatus.SUCCEEDED
    assert cell.gripper.state().width_m == pytest.approx(cell.cfg.gripper.max_opening_m, abs=1e-3)
    with pytest.raises(DriverError):
        cell.gripper.close(0.0)


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_a_closed_top_down_grasp_lifts_each_object(cell, ik, name):
    truth = cell.spawn([(name, 3)], seed=11)[0]
    closed, _ = pick(cell, ik, truth)
    threshold = cell.cfg.gripper.contact_threshold_n
    assert np.all(closed.pad_forces_n() > threshold), closed.pad_forces_n()
    # The taxels measure the squeeze: each pad's sum is the force-limited close force.
    np.testing.assert_allclose(closed.pad_forces_n(), cell.cfg.gripper.close_force_n, rtol=SQUEEZE_RTOL)
    # Where: a ball presses on the middle of each pad, a flat face on every taxel.
    if OBJECTS[name].rolls:
        assert np.all(np.argmax(closed.taxels_n, axis=1) == TAXELS_PER_PAD // 2)
        outer = closed.taxels_n[:, [0, -1]].sum(axis=1)
        assert np.all(outer < 0.05 * closed.pad_forces_n())  # a foam ball spreads a little
    if name in ("sponge", "wood_block"):
        assert np.all(closed.taxels_n > 0.0)
    assert 0.01 < closed.width_m < 0.11  # stopped on the object
    lifted = cell.ground_truth()[0]
    assert lifted.held and not lifted.on_belt
    assert lifted.z_m > cell.cfg.kinematics.belt_height_m + LIFT_MIN_M
    assert np.all(cell.gripper.state().pad_forces_n() > threshold)
    cell.gripper.open()
    run_until_done(cell.gripper.poll, cell.clock)
    cell.clock.sleep(0.5)
    assert np.all(cell.gripper.state().taxels_n == 0.0)
    assert not cell.ground_truth()[0].held


def test_conveyor_moves_objects_along_x(cell):
    before = cell.spawn([("wood_block", 4), ("sponge", 3)], seed=2)
    cell.conveyor.advance(0.1)
    assert cell.conveyor.poll() is MotionStatus.RUNNING
    assert run_until_done(cell.conveyor.poll, cell.clock) is MotionStatus.SUCCEEDED
    after = {t.name: t for t in cell.ground_truth()}
    for b in before:
        a = after[b.name]
        assert a.x_m - b.x_m == pytest.approx(0.1, abs=POS_ATOL_M)
        assert a.y_m == pytest.approx(b.y_m, abs=POS_ATOL_M)
        assert a.on_belt


def footprint_points(t, n=15):
    """Points filling an object's footprint bounding box, in the base frame."""
    hx, hy = OBJECTS[t.name].half_extent_m
    g = np.stack(np.meshgrid(np.linspace(-hx, hx, n), np.linspace(-hy, hy, n)), -1).reshape(-1, 2)
    c, s = math.cos(t.yaw_rad), math.sin(t.yaw_rad)
    return g @ np.array([[c, s], [-s, c]]) + [t.x_m, t.y_m]


def inside(points, t):
    hx, hy = OBJECTS[t.name].half_extent_m
    c, s = math.cos(t.yaw_rad), math.sin(t.yaw_rad)
    local = (points - [t.x_m, t.y_m]) @ np.array([[c, -s], [s, c]])
    return (np.abs(local[:, 0]) <= hx) & (np.abs(local[:, 1]) <= hy)


def test_spawn_places_by_area_seeded_and_apart(cell):
    areas = cell.cfg.sim.area_x_ranges_m
    a = cell.spawn([("tennis_ball", 1), ("banana", 1), ("o_shape", 2), ("metal_can", 4)], seed=7)
    for t, area in zip(a, (1, 1, 2, 4)):
        assert t.area == area and t.on_belt and areas[area - 1][0] <= t.x_m <= areas[area - 1][1]
        assert cell.cfg.sim.belt_y_range_m[0] < t.y_m < cell.cfg.sim.belt_y_range_m[1]
    # Apart: no two footprints (bounding boxes at their yaw) share a point.
    pts = [footprint_points(t) for t in a]
    for i in range(len(a)):
        for j in range(i + 1, len(a)):
            assert not (inside(pts[i], a[j]).any() or inside(pts[j], a[i]).any())
    cell.clear_objects()
    assert cell.ground_truth() == []
    b = cell.spawn([("tennis_ball", 1), ("banana", 1), ("o_shape", 2), ("metal_can", 4)], seed=7)
    np.testing.assert_allclose([(t.x_m, t.y_m) for t in b], [(t.x_m, t.y_m) for t in a], atol=1e-4)


def test_spawn_refuses_unknown_objects_and_areas(cell):
    with pytest.raises(SimError, match="valid: sponge, wood_block"):
        cell.spawn([("apple", 1)])
    with pytest.raises(SimError, match=r"valid: 1, 2, 3, 4"):
        cell.spawn([("sponge", 5)])
    with pytest.raises(SimError, match="at most 2"):
        cell.spawn([("sponge", 1), ("sponge", 2), ("sponge", 3)])
    with pytest.raises(SimError, match="no free spot for .* in area 4"):
        cell.spawn([("sponge", 1)] + [("banana", 4)] * 2 + [("u_shape", 4)] * 2 + [("o_shape", 4)] * 2)
    assert cell.ground_truth() == []  # all or nothing


# --------------------------------------------------------------------------- faults
def test_fault_draws_follow_their_probability_and_seed():
    cfg = FaultConfig(camera_drop=0.3, slip=0.05)
    a, b = FaultInjector(cfg, seed=5), FaultInjector(cfg, seed=5)
    n = 4000
    fired = [a.draw("camera_drop") for _ in range(n)]
    assert [b.draw("camera_drop") for _ in range(n)] == fired  # seeded
    sigma = math.sqrt(n * 0.3 * 0.7)
    assert abs(sum(fired) - 0.3 * n) < 4 * sigma
    assert a.counts.fired["camera_drop"] == sum(fired) and a.counts.drawn["camera_drop"] == n
    assert not any(a.draw("arm_reflex") for _ in range(100))  # probability 0 never fires
    # One stream per fault: drawing another fault does not shift this one's sequence.
    c = FaultInjector(cfg, seed=5)
    for _ in range(50):
        c.draw("slip")
    assert [c.draw("camera_drop") for _ in range(n)] == fired


def test_camera_drop_gives_no_frame_or_a_black_one_at_the_set_rate():
    c = faulty_cell(camera_drop=0.5)
    c.spawn([("sponge", 3)], seed=1)
    frames = [c.camera.grab() for _ in range(40)]
    dropped = [f for f in frames if f is None]
    black = [f for f in frames if f is not None and f.image.max() == 0]
    good = [f for f in frames if f is not None and f.image.max() > 0]
    assert dropped and black and good
    assert len(dropped) + len(black) == c.faults.counts.fired["camera_drop"]
    assert abs(c.faults.counts.fired["camera_drop"] - 20) < 4 * math.sqrt(10)
    c.disconnect()


def test_gripper_no_close_completes_without_moving(ik):
    c = faulty_cell(gripper_no_close=1.0)
    truth = c.spawn([("wood_block", 3)], seed=1)[0]
    closed, _ = pick(c, ik, truth, lift=False)
    assert closed.width_m == pytest.approx(c.cfg.gripper.max_opening_m, abs=1e-3)
    assert np.all(closed.taxels_n == 0.0)
    assert closed.fault is None  # only the taxels can tell
    c.disconnect()


def test_taxel_dropout_reads_zeros_or_noise(ik):
    c = faulty_cell(taxel_dropout=1.0)
    truth = c.spawn([("wood_block", 3)], seed=1)[0]
    closed, _ = pick(c, ik, truth, lift=False)
    assert closed.width_m < 0.06  # the fingers did close on the block
    forces = closed.pad_forces_n()
    real = c.world.taxels_n().sum(axis=1)  # what the pads really carry
    assert np.all(real > c.cfg.gripper.contact_threshold_n)
    assert not np.allclose(forces, real)
    c.disconnect()


def test_arm_reflex_stops_the_motion_until_recover():
    c = faulty_cell(arm_reflex=1.0)
    q0 = c.arm.state().q_rad
    traj = quintic(q0, q0 + 0.4, 1.0)
    c.arm.start(traj)
    status = run_until_done(c.arm.poll, c.clock)
    assert status is MotionStatus.FAILED
    state = c.arm.state()
    assert state.fault and state.fault.startswith("reflex")
    assert np.max(np.abs(state.q_rad - traj.q_rad[-1])) > 0.05  # it stopped mid-way
    c.arm.start(quintic(state.q_rad, state.q_rad, 0.5))
    assert c.arm.poll() is MotionStatus.FAILED  # a faulted arm does not move
    assert c.arm.recover() is True
    assert c.arm.state().fault is None and c.arm.poll() is MotionStatus.IDLE
    c.disconnect()


def test_slip_drops_the_object_during_transport(ik):
    c = faulty_cell(slip=1.0)
    truth = c.spawn([("wood_block", 3)], seed=1)[0]
    closed, _ = pick(c, ik, truth)
    assert np.all(closed.pad_forces_n() > c.cfg.gripper.contact_threshold_n)
    c.clock.sleep(0.5)
    after = c.ground_truth()[0]
    assert not after.held and after.z_m < c.cfg.kinematics.belt_height_m + 0.05
    assert np.all(c.gripper.state().pad_forces_n() < c.cfg.gripper.contact_threshold_n)
    c.disconnect()


def test_an_open_after_a_grasp_starts_from_where_the_fingers_hold_the_object(cell, ik):
    # A gripper's firmware plans the move from the width it measures: the fingers part from the
    # object at once and are open 3 cm wider after 3 cm / speed, not after the set point (inside
    # the object since the close) has ramped out to the object's surface first.
    truth = cell.spawn([("wood_block", 3)], seed=11)[0]
    closed, _ = pick(cell, ik, truth, lift=False)
    g, sim = cell.cfg.gripper, cell.cfg.sim
    t0 = cell.clock.now_s()
    cell.gripper.open(closed.width_m + 0.03)
    cell.clock.sleep(0.05)
    assert float(np.max(cell.gripper.state().pad_forces_n())) < g.contact_threshold_n  # let go
    run_until_done(cell.gripper.poll, cell.clock)
    took = cell.clock.now_s() - t0
    travel_s = 0.03 / sim.finger_speed_m_s
    # (From the set point at zero width it took another width / speed: 0.84 s for this block.)
    assert took < travel_s + sim.finger_settle_s + 0.1
    assert cell.gripper.state().width_m == pytest.approx(closed.width_m + 0.03, abs=1e-3)


def test_a_released_object_lands_in_the_bin(cell, ik):
    truth = cell.spawn([("tennis_ball", 2)], seed=4)[0]
    pick(cell, ik, truth)
    px, py, pz = cell.cfg.tree.place_position_m
    over_bin = ik.solve(px, py, pz, 0.0, cell.arm.state().q_rad)
    assert over_bin.ok
    assert move(cell, over_bin.q_rad) is MotionStatus.SUCCEEDED
    assert cell.ground_truth()[0].held  # carried all the way
    cell.gripper.open()
    run_until_done(cell.gripper.poll, cell.clock)
    cell.clock.sleep(1.0)
    placed = cell.ground_truth()[0]
    assert placed.in_bin and not placed.held and not placed.on_belt and placed.area is None


RATE_TRIALS = 40


def within_binomial(k: int, n: int, p: float, sigmas: float = 4.0) -> bool:
    return abs(k - n * p) <= sigmas * math.sqrt(n * p * (1 - p))


def test_gripper_no_close_happens_at_the_set_rate():
    c = faulty_cell(gripper_no_close=0.5)
    stayed_open = 0
    for _ in range(RATE_TRIALS):
        c.gripper.close(c.cfg.gripper.close_force_n)
        assert run_until_done(c.gripper.poll, c.clock) is MotionStatus.SUCCEEDED
        stayed_open += c.gripper.state().width_m > c.cfg.gripper.max_opening_m / 2
        c.gripper.open()
        run_until_done(c.gripper.poll, c.clock)
    assert stayed_open == c.faults.counts.fired["gripper_no_close"]
    assert within_binomial(stayed_open, RATE_TRIALS, 0.5)
    c.disconnect()


def test_arm_reflex_happens_at_the_set_rate():
    c = faulty_cell(arm_reflex=0.25)
    failed = 0
    for k in range(RATE_TRIALS):
        q0 = c.arm.state().q_rad
        c.arm.start(quintic(q0, q0 + (0.05 if k % 2 == 0 else -0.05), 0.3))
        if run_until_done(c.arm.poll, c.clock) is MotionStatus.FAILED:
            failed += 1
            assert c.arm.recover()
    assert failed == c.faults.counts.fired["arm_reflex"]
    assert within_binomial(failed, RATE_TRIALS, 0.25)
    c.disconnect()


def test_the_camera_delivers_frames_at_its_rate_in_cell_time(cell):
    # A free-running 30 fps camera: each grab waits for the next frame not yet delivered,
    # frame k exposed at k / 30 s (to the 2 ms physics step).
    fps, step = cell.cfg.sim.camera_fps, cell.model.opt.timestep
    assert fps == 30.0
    stamps = [cell.camera.grab().stamp_s for _ in range(15)]
    gaps = np.diff(stamps)
    assert np.all(gaps > 1 / fps - step) and np.all(gaps < 1 / fps + step)
    assert stamps[-1] - stamps[0] == pytest.approx(14 / fps, abs=step)  # the check's 15 frames
    # After a pause a frame is waiting, as in a camera that keeps its newest: the grab hands
    # it out at once (drawn then, not an older picture), and the one after waits for the next.
    cell.clock.sleep(0.1)
    t = cell.clock.now_s()
    assert cell.camera.grab().stamp_s == t
    assert 0.0 < cell.camera.grab().stamp_s - t < 1 / fps + step


def test_the_camera_is_ready_once_a_frame_is_exposed_and_a_grab_then_does_not_wait(cell):
    # The look-ahead's way: ready() at each tick, a grab only when it says a frame has come.
    fps, tick = cell.cfg.sim.camera_fps, cell.cfg.tree.tick_period_s
    cell.camera.grab()
    assert cell.camera.ready() is False  # the next frame is a frame interval away
    for _ in range(math.ceil(1 / (fps * tick)) + 1):  # ticks: at most a frame interval's
        if cell.camera.ready():
            break
        cell.clock.sleep(tick)
    t = cell.clock.now_s()
    assert cell.camera.ready() and t - math.floor(t * fps + 1e-9) / fps < tick  # exposed this tick
    frame = cell.camera.grab()
    assert frame.stamp_s == cell.clock.now_s() == t  # taken at once, as a reader holds it
    assert cell.camera.ready() is False


def test_a_camera_without_a_rate_delivers_at_once():
    c = SimCell(CellConfig().with_section("sim", camera_fps=0.0), seed=0)
    c.connect()
    try:
        t = c.clock.now_s()
        assert [c.camera.grab().stamp_s for _ in range(3)] == [t, t, t]
    finally:
        c.disconnect()


@pytest.mark.parametrize("together", [True, False])
def test_a_close_is_judged_still_by_its_opening_not_by_each_finger(cell, monkeypatch, together):
    # The outstretched arm's last vibration moves both fingers along their slides together:
    # each finger's coordinate (its distance from the TCP plane) changes, one up and one down,
    # the opening does not. The close on nothing still ends, as a width encoder judges it;
    # the same speeds opening and closing the fingers are a close still going on.
    v = 2.5e-3  # m/s: above a finger's 2 mm/s, the opening's rate twice that when not together
    world = cell.gripper._world
    real = world.finger_dq
    monkeypatch.setattr(world, "finger_dq", lambda: real() + (np.array([v, -v]) if together else v))
    cell.gripper.close(cell.cfg.gripper.close_force_n)
    status = run_until_done(cell.gripper.poll, cell.clock)
    assert status is (MotionStatus.SUCCEEDED if together else MotionStatus.FAILED)
    if not together:
        assert "timeout" in cell.gripper.state().fault


def test_a_close_on_an_object_ends_on_contact_and_holds_the_grip_force(cell, ik):
    # The close ends once both pads read contact with the fingers still, long before the set
    # point would have ramped through the object to zero width; the servo then holds the force.
    truth = cell.spawn([("wood_block", 3)], seed=11)[0]
    closed, _ = pick(cell, ik, truth, lift=False)
    g = cell.cfg.gripper
    np.testing.assert_allclose(closed.pad_forces_n(), g.close_force_n, rtol=SQUEEZE_RTOL)
    ramp_s = closed.width_m / cell.cfg.sim.finger_speed_m_s  # the set point's way from there to 0
    cell.gripper.open(closed.width_m + 0.02)
    run_until_done(cell.gripper.poll, cell.clock)
    t0 = cell.clock.now_s()
    cell.gripper.close(g.close_force_n)
    run_until_done(cell.gripper.poll, cell.clock)
    took = cell.clock.now_s() - t0
    # From 1 cm each side: 0.2 s to the object (0.1 m/s for both fingers together), then the
    # contact's settle time, where ramping the set point on to zero width would take another
    # width / speed.
    reach_s = 0.02 / cell.cfg.sim.finger_speed_m_s
    assert took < reach_s + 0.5 * ramp_s
    np.testing.assert_allclose(cell.gripper.state().pad_forces_n(), g.close_force_n, rtol=SQUEEZE_RTOL)
