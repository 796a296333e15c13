"""The approach run on into the descent (bt_grasp.blend): one trajectory from rest to rest that
passes the point above the grasp moving, and is used only where it is safe."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bt_grasp.config import CellConfig
from bt_grasp.datatypes import RobotGrasp
from bt_grasp.errors import PlanningError
from bt_grasp.joint_motion import JointLimits, limit_violations, peak_tcp_speed_m_s
from bt_grasp.kinematics import IKSolver
from bt_grasp.motion import pick_heights_m, plan_pick, plan_place, plan_vertical
from bt_grasp.robot_model import Q_READY, load_panda_arm

CFG = CellConfig()
KIN, MOT = CFG.kinematics, CFG.motion
Z_ABOVE, Z_GRASP, _ = pick_heights_m(KIN)
# Belt grasps that the default plan reaches (the belt spans y 0.355-0.547 m).
BELT = [(0.3, 0.45, -0.6), (0.55, 0.4, 0.3), (0.1, 0.5, 1.2), (0.7, 0.38, -1.4)]


@pytest.fixture(scope="module")
def solver():
    return IKSolver(load_panda_arm(), KIN)


@pytest.fixture(scope="module")
def q_bin(solver):
    """Where the arm stands after a release: the start of a pick that the look ahead planned."""
    return plan_place(solver, Q_READY, CFG.tree.place_position_m, 0.0, MOT).q_end


def grasp(x, y, yaw):
    return RobotGrasp(x_m=x, y_m=y, yaw_rad=yaw, oz_rad=math.pi + yaw, width_m=0.05)


def check_blend(solver, plan, q_start, x, y):
    """Everything a blended approach promises, read off its samples."""
    b, dt = plan.approach_descend, plan.approach_descend.dt_s
    free = JointLimits.of_solver(MOT, solver)
    # From rest where the arm is to rest at the grasp, the plan's grasp configuration.
    np.testing.assert_allclose(b.q_rad[0], q_start, atol=1e-9)
    np.testing.assert_array_equal(b.q_rad[-1], plan.q_grasp)
    assert not np.any(b.dq_rad_s[0]) and not np.any(b.dq_rad_s[-1])
    assert limit_violations(b, free) == []
    assert peak_tcp_speed_m_s(solver, b) <= MOT.tool_speed_max_m_s
    # No stop on the way, and no jump: the velocity changes by at most what the acceleration
    # limit allows in one period, the acceleration by what the jerk limit allows.
    k = int(round(plan.descent_starts_s / dt))
    np.testing.assert_allclose(b.q_rad[k], plan.descend.q_rad[0], atol=1e-9)  # above the grasp
    assert solver.tcp_speed_m_s(b.q_rad[k], b.dq_rad_s[k]) > 0.1
    assert np.all(np.abs(np.diff(b.dq_rad_s, axis=0)) <= free.acceleration_rad_s2 * dt * (1 + 1e-6))
    assert np.all(np.abs(np.diff(b.ddq_rad_s2, axis=0)) <= free.jerk_rad_s3 * dt * (1 + 1e-6))
    # Down only on the straight line: above the approach height before it, on the vertical
    # through the grasp after it, never below the grasp height.
    tcp = np.array([solver.fk(q)[0] for q in b.q_rad])
    assert np.all(tcp[:k, 2] >= Z_ABOVE - MOT.path_tolerance_m)
    assert np.all(np.hypot(tcp[k:, 0] - x, tcp[k:, 1] - y) <= MOT.path_tolerance_m)
    assert np.all(tcp[k:, 2] >= Z_GRASP - KIN.position_tolerance_m)
    assert np.all(np.diff(tcp[k:, 2]) <= 1e-9)
    # Faster than stopping above the grasp.
    assert b.duration_s < plan.approach.duration_s + plan.descend.duration_s


@pytest.mark.parametrize("x, y, yaw", BELT)
def test_the_approach_runs_on_into_the_descent_from_the_ready_pose_and_from_the_bin(solver, q_bin, x, y, yaw):
    for q_start in (Q_READY, q_bin):
        plan = plan_pick(solver, q_start, grasp(x, y, yaw), KIN, MOT, q_seed=Q_READY)
        assert plan.ok, plan.reason
        assert plan.approach_descend is not None
        check_blend(solver, plan, q_start, x, y)
        assert plan.duration_s == pytest.approx(plan.approach_descend.duration_s + plan.lift.duration_s)


@settings(max_examples=8, deadline=None)
@given(x=st.floats(-0.481, 0.935), y=st.floats(0.355, 0.547), yaw=st.floats(-math.pi / 2, math.pi / 2))
def test_any_blend_over_the_belt_keeps_its_promises(solver, x, y, yaw):
    plan = plan_pick(solver, Q_READY, grasp(x, y, yaw), KIN, MOT)
    if plan.ok and plan.approach_descend is not None:
        check_blend(solver, plan, Q_READY, x, y)


def test_with_the_blend_off_the_approach_stops_above_the_grasp(solver):
    off = CFG.with_section("motion", blend_approach_descent=False).motion
    plan = plan_pick(solver, Q_READY, grasp(*BELT[0]), KIN, off)
    assert plan.ok and plan.approach_descend is None
    assert plan.duration_s == pytest.approx(
        plan.approach.duration_s + plan.descend.duration_s + plan.lift.duration_s
    )


def test_a_segment_too_short_to_stop_on_from_its_entry_speed_is_refused(solver):
    x, y, yaw = BELT[0]
    plan = plan_pick(solver, Q_READY, grasp(x, y, yaw), KIN, MOT)
    q_above = plan.descend.q_rad[0]
    z_to = Z_ABOVE - 0.005
    args = (solver, q_above, x, y, Z_ABOVE, z_to, plan.yaw_used_rad, MOT)
    assert plan_vertical(*args).ok  # from rest, 5 mm is a segment
    moving = plan_vertical(*args, start_speed_fraction=1.0)
    assert not moving.ok and "too short to stop on" in moving.reason
    # Entering at speed, the first sample moves along the line (down).
    whole = (solver, q_above, x, y, Z_ABOVE, Z_GRASP, plan.yaw_used_rad, MOT)
    entering = plan_vertical(*whole, start_speed_fraction=0.5).trajectory
    assert entering is not None and solver.tcp_speed_m_s(entering.q_rad[0], entering.dq_rad_s[0]) > 0.05
    with pytest.raises(PlanningError, match="start_speed_fraction"):
        plan_vertical(*args, start_speed_fraction=1.5)


def test_a_blend_passes_above_the_grasp_no_sooner_than_asked(solver):
    x, y, yaw = BELT[0]
    eager = plan_pick(solver, Q_READY, grasp(x, y, yaw), KIN, MOT)
    later = eager.descent_starts_s + 0.3
    plan = plan_pick(solver, Q_READY, grasp(x, y, yaw), KIN, MOT, descent_not_before_s=later)
    assert plan.ok
    if plan.approach_descend is not None:  # (else stopping above the grasp was as fast)
        assert plan.descent_starts_s >= later - 1e-9
        check_blend(solver, plan, Q_READY, x, y)
    # Asked for more than stopping takes: no blend.
    slow = eager.approach.duration_s + eager.descend.duration_s
    plan = plan_pick(solver, Q_READY, grasp(x, y, yaw), KIN, MOT, descent_not_before_s=slow)
    assert plan.ok and plan.approach_descend is None
