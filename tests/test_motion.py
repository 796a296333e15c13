"""Ruckig joint motions, straight vertical segments, pick and place plans (bt_grasp.motion)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bt_grasp.calibration import RobotGrasp
from bt_grasp.config import CellConfig, MotionConfig
from bt_grasp.errors import PlanningError
from bt_grasp.kinematics import IKSolver, equivalent_yaw, top_down_pose, wrap_angle
from bt_grasp.motion import (
    JointLimits,
    JointTrajectory,
    MotionError,
    limit_violations,
    pick_heights_m,
    plan_joint_motion,
    plan_pick,
    plan_place,
    plan_vertical,
    vertical_goal_m,
    vertical_kind,
)
from bt_grasp.robot_model import (
    PANDA_MAX_ACCELERATION_RAD_S2,
    PANDA_MAX_VELOCITY_RAD_S,
    Q_READY,
    load_panda_arm,
)

CFG = CellConfig()
KIN, MOT = CFG.kinematics, CFG.motion
POS_ATOL_M = KIN.position_tolerance_m
LIMIT_SLACK = 1e-9  # relative, as motion.LIMIT_RTOL


@pytest.fixture(scope="module")
def solver():
    return IKSolver(load_panda_arm(), KIN)


@pytest.fixture(scope="module")
def limits(solver):
    return JointLimits.panda(MOT, solver.q_lower_rad, solver.q_upper_rad)


def assert_within_limits(traj: JointTrajectory, lim: JointLimits) -> None:
    """Independent of limit_violations: every sample, every joint."""
    tol = 1 + LIMIT_SLACK
    assert np.all(traj.q_rad >= lim.q_lower_rad - 1e-12) and np.all(traj.q_rad <= lim.q_upper_rad + 1e-12)
    assert np.all(np.abs(traj.dq_rad_s) <= lim.velocity_rad_s * tol)
    assert np.all(np.abs(traj.ddq_rad_s2) <= lim.acceleration_rad_s2 * tol)


def assert_sampled_at(traj: JointTrajectory, dt: float) -> None:
    assert traj.t_s[0] == 0.0
    np.testing.assert_allclose(np.diff(traj.t_s), dt, rtol=1e-9)
    assert traj.dt_s == dt


# --------------------------------------------------------------------------- joint motions
def test_joint_motion_goes_from_rest_to_rest_at_the_control_rate(limits):
    q_goal = Q_READY + np.array([0.5, -0.3, 0.2, 0.4, -0.6, 0.3, -0.8])
    traj = plan_joint_motion(Q_READY, q_goal, MOT)
    assert_sampled_at(traj, 1.0 / MOT.control_rate_hz)
    np.testing.assert_array_equal(traj.q_rad[0], Q_READY)
    np.testing.assert_array_equal(traj.q_rad[-1], q_goal)
    np.testing.assert_allclose(traj.dq_rad_s[[0, -1]], 0.0, atol=1e-12)
    assert_within_limits(traj, limits)
    assert limit_violations(traj, limits) == []


def test_joint_motion_is_time_optimal_on_its_leading_joint():
    # A long move of one joint cruises at its (scaled) velocity limit.
    q_goal = Q_READY.copy()
    q_goal[0] += 2.0
    traj = plan_joint_motion(Q_READY, q_goal, MOT)
    v_max = PANDA_MAX_VELOCITY_RAD_S[0] * MOT.velocity_scale
    assert np.max(np.abs(traj.dq_rad_s[:, 0])) == pytest.approx(v_max, rel=1e-6)
    a_max = PANDA_MAX_ACCELERATION_RAD_S2[0] * MOT.acceleration_scale
    assert np.max(np.abs(traj.ddq_rad_s2[:, 0])) == pytest.approx(a_max, rel=1e-3)


def test_faster_scales_give_shorter_motions():
    q_goal = Q_READY + 0.6
    slow = plan_joint_motion(Q_READY, q_goal, MOT)
    fast = plan_joint_motion(
        Q_READY, q_goal, dataclasses.replace(MOT, velocity_scale=0.9, acceleration_scale=0.9, jerk_scale=0.9)
    )
    assert fast.duration_s < slow.duration_s


def test_joint_motion_is_a_straight_line_in_joint_space():
    q_goal = Q_READY + np.array([0.5, -0.3, 0.2, 0.4, -0.6, 0.3, -0.8])
    traj = plan_joint_motion(Q_READY, q_goal, MOT)
    d = q_goal - Q_READY
    frac = (traj.q_rad - Q_READY) @ d / (d @ d)
    np.testing.assert_allclose(traj.q_rad, Q_READY + np.outer(frac, d), atol=1e-9)
    assert np.all(np.diff(frac) >= -1e-12)  # never goes back


def test_joint_motion_samples_at_the_period_the_simulation_asks_for():
    traj = plan_joint_motion(Q_READY, Q_READY + 0.2, MOT, dt_s=0.002)
    assert_sampled_at(traj, 0.002)


def test_zero_motion_is_a_single_sample():
    traj = plan_joint_motion(Q_READY, Q_READY, MOT)
    assert len(traj.t_s) == 1 and traj.duration_s == 0.0


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_random_joint_motions_keep_every_limit(limits, seed):
    rng = np.random.default_rng(seed)
    a, b = rng.uniform(limits.q_lower_rad, limits.q_upper_rad, size=(2, 7))
    traj = plan_joint_motion(a, b, MOT, dt_s=0.004, limits=limits)
    assert_within_limits(traj, limits)


def test_ruckig_errors_are_wrapped():
    bad = dataclasses.replace(JointLimits.panda(MOT), velocity_rad_s=-np.ones(7))
    with pytest.raises(MotionError, match="Ruckig refused"):
        plan_joint_motion(Q_READY, Q_READY + 0.1, MOT, limits=bad)
    assert issubclass(MotionError, PlanningError)


def test_bad_joint_vectors_and_periods_are_refused():
    with pytest.raises(PlanningError, match="q_goal must have 7"):
        plan_joint_motion(Q_READY, np.zeros(3), MOT)
    with pytest.raises(PlanningError, match="q_start must be finite"):
        plan_joint_motion(np.full(7, np.nan), Q_READY, MOT)
    with pytest.raises(PlanningError, match="dt_s must be > 0"):
        plan_joint_motion(Q_READY, Q_READY, MOT, dt_s=0.0)


def test_limit_violations_names_the_joint_and_time(limits):
    traj = plan_joint_motion(Q_READY, Q_READY + 0.3, MOT)
    fast = dataclasses.replace(traj, dq_rad_s=traj.dq_rad_s * 2.0)
    bad = limit_violations(fast, limits)
    assert bad and bad[0].startswith("velocity of joint")


# --------------------------------------------------------------------------- straight segments
def _above(solver, x, y, z, yaw):
    r = solver.solve(x, y, z, yaw, Q_READY, try_equivalent_yaw=False)
    assert r.ok
    return r.q_rad


@pytest.mark.parametrize("x", [-0.4, 0.1, 0.6])
def test_descend_is_a_straight_vertical_tcp_segment_within_limits(solver, limits, x):
    y, yaw, z0, z1 = 0.45, 0.4, 0.15, 0.02
    plan = plan_vertical(solver, _above(solver, x, y, z0, yaw), x, y, z0, z1, yaw, MOT)
    assert plan.ok, plan.reason
    traj = plan.trajectory
    assert_sampled_at(traj, 1.0 / MOT.control_rate_hz)
    assert_within_limits(traj, limits)
    np.testing.assert_array_equal(traj.q_rad[-1], plan.q_end)
    R_target = top_down_pose(x, y, 0.0, yaw).rotation
    z_prev = math.inf
    for q in traj.q_rad[::5]:
        T = solver.fk_pose(q)
        assert math.hypot(T.translation[0] - x, T.translation[1] - y) <= MOT.path_tolerance_m
        assert T.translation[2] <= z_prev + 1e-6  # monotone descent
        z_prev = T.translation[2]
        assert np.linalg.norm(pin.log3(R_target.T @ T.rotation)) <= MOT.path_rotation_tolerance_rad
    np.testing.assert_allclose(solver.fk(plan.q_end)[0], [x, y, z1], atol=POS_ATOL_M)
    # Not stop-and-go: the arm keeps moving through the inner waypoints.
    speed = np.linalg.norm(traj.dq_rad_s, axis=1)
    inner = speed[len(speed) // 4 : 3 * len(speed) // 4]
    assert np.all(inner > 0)


def test_vertical_segment_leaving_the_reach_fails_with_the_ik_reason(solver):
    x, y, yaw = 0.6, 0.45, 0.0
    q0 = _above(solver, x, y, 0.15, yaw)
    plan = plan_vertical(solver, q0, x, y, 0.15, 0.9, yaw, MOT)
    assert not plan.ok
    assert plan.ik_reason == "out_of_reach"
    assert "out_of_reach" in plan.reason and plan.trajectory is None


def test_vertical_segment_from_the_wrong_start_is_a_wiring_error(solver):
    with pytest.raises(PlanningError, match="away from the segment's start"):
        plan_vertical(solver, Q_READY, 0.4, 0.45, 0.15, 0.02, 0.0, MOT)


def test_tiny_path_tolerance_refuses_the_segment(solver):
    x, y, yaw = 0.1, 0.45, 0.4
    strict = dataclasses.replace(MOT, path_tolerance_m=1e-9)
    plan = plan_vertical(solver, _above(solver, x, y, 0.15, yaw), x, y, 0.15, 0.02, yaw, strict)
    assert not plan.ok and "straight line" in plan.reason


# --------------------------------------------------------------------------- pick and place
def test_pick_plan_chains_approach_descend_lift(solver, limits):
    g = RobotGrasp(x_m=0.3, y_m=0.45, yaw_rad=-0.6, oz_rad=math.pi - 0.6, width_m=0.05)
    plan = plan_pick(solver, Q_READY, g, KIN, MOT)
    assert plan.ok, plan.reason
    z_above, z_grasp, z_lift = pick_heights_m(KIN)
    assert z_above == KIN.belt_height_m + KIN.approach_height_m
    assert z_lift == z_grasp + KIN.lift_height_m
    np.testing.assert_array_equal(plan.approach.q_rad[0], Q_READY)
    np.testing.assert_allclose(plan.approach.q_rad[-1], plan.descend.q_rad[0], atol=1e-12)
    np.testing.assert_allclose(plan.descend.q_rad[-1], plan.lift.q_rad[0], atol=1e-12)
    np.testing.assert_array_equal(plan.q_grasp, plan.descend.q_rad[-1])
    p, yaw = solver.fk(plan.q_grasp)
    np.testing.assert_allclose(p, [0.3, 0.45, z_grasp], atol=POS_ATOL_M)
    assert plan.yaw_used_rad in (pytest.approx(g.yaw_rad), pytest.approx(equivalent_yaw(g.yaw_rad)))
    assert abs(wrap_angle(yaw - plan.yaw_used_rad)) <= KIN.yaw_tolerance_rad
    np.testing.assert_allclose(solver.fk(plan.lift.q_rad[-1])[0], [0.3, 0.45, z_lift], atol=POS_ATOL_M)
    for traj in (plan.approach, plan.descend, plan.lift):
        assert_within_limits(traj, limits)


def test_pick_at_the_far_end_of_the_belt_is_out_of_reach(solver):
    g = RobotGrasp(x_m=0.9, y_m=0.45, yaw_rad=0.0, oz_rad=math.pi, width_m=0.05)
    plan = plan_pick(solver, Q_READY, g, KIN, MOT)
    assert not plan.ok and plan.ik_reason == "out_of_reach"
    assert plan.approach is None and plan.q_grasp is None


def test_place_plan_ends_above_the_bin(solver, limits):
    plan = plan_place(solver, Q_READY, CFG.tree.place_position_m, 0.0, MOT)
    assert plan.ok, plan.reason
    np.testing.assert_allclose(solver.fk(plan.q_end)[0], CFG.tree.place_position_m, atol=POS_ATOL_M)
    assert_within_limits(plan.trajectory, limits)


def test_place_out_of_reach_is_reported(solver):
    plan = plan_place(solver, Q_READY, (2.0, 0.0, 0.3), 0.0, MOT)
    assert not plan.ok and plan.ik_reason == "out_of_reach"
    with pytest.raises(PlanningError, match="place_position_m"):
        plan_place(solver, Q_READY, (0.3, 0.0), 0.0, MOT)


def test_motion_config_validates_its_tolerances():
    from bt_grasp.errors import ConfigError

    with pytest.raises(ConfigError, match="path_tolerance_m"):
        MotionConfig(path_tolerance_m=0.0)


@settings(max_examples=12, deadline=None)
@given(x=st.floats(-0.481, 0.935), y=st.floats(0.355, 0.547), yaw=st.floats(-math.pi / 2, math.pi / 2))
def test_any_belt_pick_is_planned_within_limits_or_refused_with_a_reason(solver, limits, x, y, yaw):
    g = RobotGrasp(x_m=x, y_m=y, yaw_rad=yaw, oz_rad=math.pi + yaw, width_m=0.05)
    plan = plan_pick(solver, Q_READY, g, KIN, MOT)
    if not plan.ok:
        assert plan.reason and plan.ik_reason in ("out_of_reach", "joint_limits", "no_convergence")
        return
    _, z_grasp, _ = pick_heights_m(KIN)
    np.testing.assert_allclose(solver.fk(plan.q_grasp)[0], [x, y, z_grasp], atol=POS_ATOL_M)
    for traj in (plan.approach, plan.descend, plan.lift):
        assert_within_limits(traj, limits)
    for traj in (plan.descend, plan.lift):
        for q in traj.q_rad[::25]:
            p, _ = solver.fk(q)
            assert math.hypot(p[0] - x, p[1] - y) <= MOT.path_tolerance_m


# --------------------------------------------------------------------------- measured starts
def test_a_measured_start_just_past_a_limit_is_planned_from_the_limit():
    """A simulated joint presses a hair into its limit: the plan starts on the limit and every
    sample stays within the limits (the reproduction once died on exactly this)."""
    cfg = CellConfig().motion
    arm = load_panda_arm()
    lim = JointLimits.panda(cfg, arm.q_lower_rad, arm.q_upper_rad)
    q_start = Q_READY.copy()
    q_start[1] = arm.q_lower_rad[1] - 1e-6
    traj = plan_joint_motion(q_start, Q_READY, cfg, limits=lim)
    assert traj.q_rad[0, 1] == arm.q_lower_rad[1]
    assert limit_violations(traj, lim) == []


def test_a_start_far_past_a_limit_is_refused_naming_the_joint():
    cfg = CellConfig().motion
    arm = load_panda_arm()
    lim = JointLimits.panda(cfg, arm.q_lower_rad, arm.q_upper_rad)
    q_start = Q_READY.copy()
    q_start[1] = arm.q_lower_rad[1] - 10 * cfg.measured_limit_tolerance_rad
    with pytest.raises(MotionError, match="joint 2 at .* beyond its limits"):
        plan_joint_motion(q_start, Q_READY, cfg, limits=lim)


# --------------------------------------------------------------------------- posture
# Near the base, where the nearest IK posture twists the elbow: measured 8.7-21.8 s of arm
# motion for these picks from the ready pose with it, 4.0-5.2 s with the elbow turned up.
NEAR_BASE = [(-0.135, 0.403, -1.57), (0.028, 0.375, 0.52), (0.028, 0.403, 0.52), (0.191, 0.375, 0.0)]


@pytest.mark.parametrize("x, y, yaw", NEAR_BASE + [(0.35, 0.45, 0.0), (-0.4, 0.5, 1.0)])
def test_toward_posture_keeps_the_pose_and_the_limits_and_never_turns_away(solver, x, y, yaw):
    z_above = pick_heights_m(KIN)[0]
    above = solver.solve(x, y, z_above, yaw, Q_READY)
    assert above.ok, above.reason
    T = top_down_pose(x, y, z_above, above.yaw_used_rad)
    turned = solver.toward_posture(above.q_rad, T)
    assert solver.within_limits(turned)
    err = pin.log6(solver.fk_pose(turned).actInv(T)).vector
    assert np.linalg.norm(err[:3]) <= KIN.position_tolerance_m
    assert np.linalg.norm(err[3:]) <= KIN.yaw_tolerance_rad
    w, target = np.array(KIN.posture_weights), np.array(KIN.posture_target_rad)
    before, after = (np.abs(w * (q - target)).sum() for q in (above.q_rad, turned))
    assert after <= before + 1e-9
    if (x, y, yaw) in NEAR_BASE:
        assert after < 0.5 * before  # joint 3 turned most of the way to 0


def test_toward_posture_does_nothing_with_no_steps_or_at_the_posture(solver):
    z_above = pick_heights_m(KIN)[0]
    above = solver.solve(0.028, 0.403, z_above, 0.52, Q_READY)
    T = top_down_pose(0.028, 0.403, z_above, above.yaw_used_rad)
    off = IKSolver(solver.arm, dataclasses.replace(KIN, posture_steps=0))
    np.testing.assert_array_equal(off.toward_posture(above.q_rad, T), above.q_rad)
    turned = solver.toward_posture(above.q_rad, T)
    again = solver.toward_posture(turned, T)
    assert np.max(np.abs(again - turned)) < 1e-3


@pytest.mark.parametrize("x, y, yaw", NEAR_BASE)
def test_near_the_base_the_pick_takes_the_faster_posture(solver, limits, x, y, yaw):
    # The postures compared on the three motions each is chosen by (the approach stopping above
    # the grasp; the blend shortens both picks alike).
    mot = dataclasses.replace(MOT, blend_approach_descent=False)
    g = RobotGrasp(x_m=x, y_m=y, yaw_rad=yaw, oz_rad=math.pi + yaw, width_m=0.05)
    plan = plan_pick(solver, Q_READY, g, KIN, mot)
    nearest = plan_pick(
        IKSolver(solver.arm, dataclasses.replace(KIN, posture_steps=0)),
        Q_READY,
        g,
        dataclasses.replace(KIN, posture_steps=0),
        mot,
    )
    assert plan.ok and nearest.ok
    assert plan.duration_s <= nearest.duration_s + 1e-9
    assert plan.duration_s < 0.5 * nearest.duration_s
    assert plan.duration_s < 6.0
    for traj in (plan.approach, plan.descend, plan.lift):
        assert_within_limits(traj, limits)
    np.testing.assert_allclose(solver.fk(plan.q_grasp)[0], [x, y, pick_heights_m(KIN)[1]], atol=POS_ATOL_M)


def test_posture_settings_are_checked():
    for bad in (
        {"posture_weights": (1.0,) * 6},
        {"posture_weights": (-1.0,) + (0.0,) * 6},
        {"posture_target_rad": (0.0,) * 8},
        {"posture_steps": -1},
        {"posture_gain": 0.0},
        {"posture_gain": 1.5},
    ):
        with pytest.raises(Exception, match=next(iter(bad))):
            dataclasses.replace(KIN, **bad)


@pytest.mark.parametrize("x, y", [(-0.3, 0.4), (0.028, 0.5), (0.35, 0.45), (0.55, 0.4)])
def test_the_turned_posture_is_never_slower(solver, x, y):
    off_kin = dataclasses.replace(KIN, posture_steps=0)
    off = IKSolver(solver.arm, off_kin)
    for yaw in (-1.2, 0.0, 0.9):
        g = RobotGrasp(x_m=x, y_m=y, yaw_rad=yaw, oz_rad=math.pi + yaw, width_m=0.05)
        plan, nearest = plan_pick(solver, Q_READY, g, KIN, MOT), plan_pick(off, Q_READY, g, off_kin, MOT)
        assert plan.ok or not nearest.ok  # a second posture can only add a way
        if nearest.ok:
            assert plan.duration_s <= nearest.duration_s + 1e-9


def test_the_motion_benchmark_compares_both_postures(capsys):
    from bt_grasp.bench.__main__ import main as bench_main

    assert bench_main(["motion", "--x-cells", "3", "--y-cells", "2", "--yaws", "2", "--json"]) == 0
    import json

    report = json.loads(capsys.readouterr().out)
    assert report["picks_compared"] > 0
    two, near = report["rows"]["two postures"], report["rows"]["nearest posture only"]
    assert two["pick_motion_s"]["max"] <= near["pick_motion_s"]["max"] + 1e-9
    assert two["pick_motion_s"]["mean"] <= near["pick_motion_s"]["mean"] + 1e-9
    assert 0 <= report["pick_and_place_slower_with_two_postures"] <= report["picks_compared"]


def test_the_held_clear_rises_to_the_lift_height_only_from_below_it():
    kin = CellConfig().kinematics
    z_above, z_grasp, z_lift = pick_heights_m(kin)
    assert z_grasp < z_lift
    # Stopped mid-lift, the object in the fingers: up to the lift height, at the carry's scales.
    assert vertical_goal_m("lift_clear", (z_grasp + z_lift) / 2, kin, 0.0) == z_lift
    assert vertical_kind("lift_clear") == vertical_kind("lift") == "carry"
    # At or above it (on the way to the bin): no move, where "lift" would go back down to it.
    assert vertical_goal_m("lift_clear", z_lift, kin, 0.0) is None
    assert vertical_goal_m("lift_clear", z_lift + 0.1, kin, 0.0) is None
    assert vertical_goal_m("lift", z_lift + 0.1, kin, 0.0) == z_lift
    assert vertical_kind("clear") == "near"
