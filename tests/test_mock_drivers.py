"""The scriptable mocks do what their scripts say, deterministically, and record every call."""

import numpy as np
import pytest

from bt_grasp.datatypes import JointTrajectory
from bt_grasp.drivers.protocols import MotionStatus
from bt_grasp.drivers.testing import (
    Q_READY_RAD,
    CloseOutcome,
    ManualClock,
    MockArm,
    MockCamera,
    MockConveyor,
    MockGripper,
    contact_taxels,
    mock_cell,
)
from bt_grasp.errors import DriverError

Q_ATOL_RAD = 1e-9
DT_S = 0.01


def linear_trajectory(q0, q1, duration_s: float, dt_s: float = DT_S) -> JointTrajectory:
    n = int(round(duration_s / dt_s)) + 1
    t = np.arange(n) * dt_s
    a = (t / t[-1])[:, None]
    q = (1 - a) * np.asarray(q0)[None, :] + a * np.asarray(q1)[None, :]
    dq = np.gradient(q, dt_s, axis=0)
    return JointTrajectory(t_s=t, q_rad=q, dq_rad_s=dq, ddq_rad_s2=np.zeros_like(q), dt_s=dt_s)


Q0 = np.array(Q_READY_RAD)
Q1 = Q0 + np.array([0.2, -0.1, 0.1, 0.3, 0.0, -0.2, 0.1])


# ----------------------------------------------------------------- clock
def test_manual_clock_moves_only_when_told_and_records_sleeps():
    clock = ManualClock(start_s=1.0)
    assert clock.now_s() == 1.0
    clock.sleep(0.25)
    clock.advance(0.5)
    assert clock.now_s() == pytest.approx(1.75)
    assert clock.calls == [("sleep", (0.25,)), ("advance", (0.5,))]
    with pytest.raises(ValueError, match="back in time"):
        clock.sleep(-0.1)


# ----------------------------------------------------------------- camera
def test_mock_camera_hands_out_queued_frames_and_none_for_drops():
    clock = ManualClock()
    a = np.full((4, 6), 10, np.uint8)
    b = np.full((4, 6), 20, np.uint8)
    cam = MockCamera([a, None, b], clock=clock)
    cam.connect()
    f1 = cam.grab()
    clock.sleep(0.1)
    dropped = cam.grab()
    f2 = cam.grab()
    assert f1.image[0, 0] == 10 and f1.seq == 1 and f1.stamp_s == 0.0
    assert dropped is None
    assert f2.image[0, 0] == 20 and f2.seq == 2 and f2.stamp_s == pytest.approx(0.1)
    assert cam.grab() is None  # queue exhausted
    assert cam.call_names() == ["connect", "grab", "grab", "grab", "grab"]


def test_mock_camera_repeats_last_frame_when_asked():
    img = np.zeros((3, 3), np.uint8)
    cam = MockCamera([img], repeat_last=True)
    seqs = [cam.grab().seq for _ in range(3)]
    assert seqs == [1, 2, 3]


def test_mock_camera_ready_follows_its_script_then_its_default_and_never_blocks_a_grab():
    img = np.zeros((3, 3), np.uint8)
    cam = MockCamera([img], ready=False)
    cam.ready_results([True, False])
    assert [cam.ready(), cam.ready(), cam.ready()] == [True, False, False]
    cam.default_ready = True
    assert cam.ready() is True
    assert cam.grab() is not None  # a grab hands out the queue whatever ready() said
    assert cam.called("ready") == [()] * 4 and cam.call_names() == ["grab"]


def test_mock_camera_refuses_non_mono8_frames():
    with pytest.raises(ValueError, match="2-D uint8"):
        MockCamera([np.zeros((3, 3, 3), np.uint8)])
    with pytest.raises(ValueError, match="2-D uint8"):
        MockCamera([np.zeros((3, 3), np.float32)])


# ----------------------------------------------------------------- arm
def test_mock_arm_follows_trajectory_in_clock_time():
    clock = ManualClock()
    arm = MockArm(clock=clock)
    traj = linear_trajectory(Q0, Q1, 1.0)
    arm.start(traj)
    assert arm.poll() is MotionStatus.RUNNING
    clock.sleep(0.5)
    s = arm.state()
    np.testing.assert_allclose(s.q_rad, 0.5 * (Q0 + Q1), atol=1e-6)
    assert s.moving and s.fault is None
    np.testing.assert_allclose(s.dq_rad_s, Q1 - Q0, atol=1e-6)  # 1 s linear motion
    clock.sleep(0.5)
    assert arm.poll() is MotionStatus.SUCCEEDED
    assert arm.poll() is MotionStatus.SUCCEEDED  # sticks until the next start
    s = arm.state()
    np.testing.assert_allclose(s.q_rad, Q1, atol=Q_ATOL_RAD)
    assert not s.moving and np.all(s.dq_rad_s == 0)
    assert arm.trajectories == [traj]


def test_mock_arm_poll_mode_completes_after_n_polls():
    arm = MockArm(polls_to_finish=3)
    arm.start(linear_trajectory(Q0, Q1, 0.3))
    assert [arm.poll() for _ in range(3)] == [
        MotionStatus.RUNNING,
        MotionStatus.RUNNING,
        MotionStatus.SUCCEEDED,
    ]
    np.testing.assert_allclose(arm.state().q_rad, Q1, atol=Q_ATOL_RAD)


def test_mock_arm_scripted_fault_stops_mid_motion_until_recover():
    clock = ManualClock()
    arm = MockArm(clock=clock)
    arm.fail_next("reflex: cartesian_reflex", after_s=0.4)
    arm.start(linear_trajectory(Q0, Q1, 1.0))
    clock.sleep(0.2)
    assert arm.poll() is MotionStatus.RUNNING
    clock.sleep(0.3)
    assert arm.poll() is MotionStatus.FAILED
    s = arm.state()
    assert s.fault == "reflex: cartesian_reflex" and not s.moving
    q_fault = s.q_rad
    assert 0.0 < np.linalg.norm(q_fault - Q0) < np.linalg.norm(Q1 - Q0)  # stopped in between
    clock.sleep(1.0)
    np.testing.assert_allclose(arm.state().q_rad, q_fault)  # stays where it stopped
    arm.stop()
    assert arm.poll() is MotionStatus.FAILED  # stop does not clear a fault
    # a faulted arm does not move: starting polls FAILED
    arm.start(linear_trajectory(q_fault, Q1, 0.5))
    assert arm.poll() is MotionStatus.FAILED
    assert arm.recover() is True
    assert arm.poll() is MotionStatus.IDLE and arm.state().fault is None
    arm.start(linear_trajectory(q_fault, Q1, 0.5))  # the script was used up: this one succeeds
    clock.sleep(0.5)
    assert arm.poll() is MotionStatus.SUCCEEDED


def test_mock_arm_fail_next_by_polls_and_recover_script():
    arm = MockArm(polls_to_finish=5)
    arm.fail_next("reflex", after_polls=2)
    arm.recover_results([False, True])
    arm.start(linear_trajectory(Q0, Q1, 0.5))
    assert [arm.poll(), arm.poll()] == [MotionStatus.RUNNING, MotionStatus.FAILED]
    assert arm.recover() is False and arm.state().fault == "reflex"
    assert arm.recover() is True and arm.state().fault is None


def test_mock_arm_stop_halts_where_it_is_and_is_idempotent():
    clock = ManualClock()
    arm = MockArm(clock=clock)
    arm.start(linear_trajectory(Q0, Q1, 1.0))
    clock.sleep(0.3)
    arm.stop()
    q_stop = arm.state().q_rad
    arm.stop()
    clock.sleep(1.0)
    assert arm.poll() is MotionStatus.IDLE
    np.testing.assert_allclose(arm.state().q_rad, q_stop)
    np.testing.assert_allclose(q_stop, 0.7 * Q0 + 0.3 * Q1, atol=1e-6)
    assert arm.called("stop") == [(), ()]


def test_mock_arm_refuses_a_trajectory_that_does_not_start_here_or_overlaps():
    arm = MockArm()
    with pytest.raises(DriverError, match="rad from the current configuration"):
        arm.start(linear_trajectory(Q1, Q0, 0.5))
    arm.start(linear_trajectory(Q0, Q1, 0.5))
    with pytest.raises(DriverError, match="stop"):
        arm.start(linear_trajectory(Q0, Q1, 0.5))


# ----------------------------------------------------------------- gripper
def test_mock_gripper_contact_script_per_close():
    g = MockGripper(contact_force_n=6.0, object_width_m=0.04)
    g.contact_script([False, True, "no_close"])
    g.close(20.0)
    assert g.poll() is MotionStatus.SUCCEEDED
    s = g.state()
    assert s.width_m == 0.0 and np.all(s.taxels_n == 0)
    g.open()
    assert g.poll() is MotionStatus.SUCCEEDED and g.state().width_m == pytest.approx(0.12)
    g.close(20.0)
    g.poll()
    s = g.state()
    assert s.width_m == pytest.approx(0.04)
    assert s.taxels_n.shape == (2, 7)
    np.testing.assert_allclose(s.pad_forces_n(), [6.0, 6.0])
    g.open()
    g.poll()
    g.close(20.0)  # no_close: the fingers stay open, the command still completes
    assert g.poll() is MotionStatus.SUCCEEDED
    assert g.state().width_m == pytest.approx(0.12) and np.all(g.state().taxels_n == 0)
    assert g.called("close") == [(20.0, 0.0)] * 3


def test_mock_gripper_explicit_taxels_and_outcomes():
    below = np.full((2, 7), 0.05)  # 0.35 N per pad: below a 1 N threshold
    g = MockGripper(polls_to_finish=2, default_contact=False)
    g.contact_script(
        [below, CloseOutcome(width_m=0.03, taxels_n=contact_taxels(3.0)), "stall", "fault: motor overcurrent"]
    )
    g.close(10.0)
    assert g.poll() is MotionStatus.RUNNING and g.poll() is MotionStatus.SUCCEEDED
    np.testing.assert_allclose(g.state().pad_forces_n(), [0.35, 0.35])
    g.close(10.0)
    g.poll(), g.poll()
    assert g.state().width_m == pytest.approx(0.03)
    g.close(10.0)  # stall: RUNNING until stopped
    assert [g.poll() for _ in range(5)] == [MotionStatus.RUNNING] * 5
    g.stop()
    assert g.poll() is MotionStatus.IDLE
    g.close(10.0)
    assert g.poll() is MotionStatus.FAILED
    assert g.state().fault == "fault: motor overcurrent"
    g.close(10.0)  # script empty, default_contact=False: closes on nothing, fault cleared
    g.poll(), g.poll()
    assert g.state().fault is None and g.state().width_m == 0.0


def test_mock_gripper_refuses_bad_script_entries_and_commands():
    g = MockGripper()
    with pytest.raises(ValueError, match="unknown script entry"):
        g.contact_script(["wobble"])
    with pytest.raises(ValueError, match=r"\(2, 7\)"):
        g.contact_script([np.zeros(7)])
    with pytest.raises(DriverError, match="force"):
        g.close(0.0)


def test_mock_gripper_set_state_simulates_a_slip():
    g = MockGripper()
    g.close(20.0)
    g.poll()
    assert g.state().pad_forces_n().min() > 1.0
    g.set_state(taxels_n=0.0)
    assert np.all(g.state().taxels_n == 0)


# ----------------------------------------------------------------- conveyor
def test_mock_conveyor_advances_and_fails_on_script():
    c = MockConveyor(polls_to_finish=2)
    c.advance(0.2)
    assert [c.poll(), c.poll()] == [MotionStatus.RUNNING, MotionStatus.SUCCEEDED]
    assert c.position_m == pytest.approx(0.2)
    c.fail_next("belt jammed")
    c.advance(0.2)
    assert c.poll() is MotionStatus.FAILED and c.fault == "belt jammed"
    c.advance(0.1)
    c.stop()
    assert c.poll() is MotionStatus.IDLE and c.position_m == pytest.approx(0.2)


def test_mock_cell_shares_one_clock():
    cell = mock_cell()
    assert cell.arm.clock is cell.clock and cell.gripper.clock is cell.clock
    assert cell.camera.clock is cell.clock and cell.name == "mock"
