"""The TCP's speed cap: whatever the joint-limit scales, the tool never moves faster than
``motion.tool_speed_max_m_s`` (Franka's 1.7 m/s by default; its controller stops the arm above
it), the joint limits still hold, and a collaborative cap of 0.25 m/s slows every motion."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from bt_grasp.config import CellConfig, MotionConfig
from bt_grasp.config.robot import ALL_SCALE_NAMES
from bt_grasp.datatypes import RobotGrasp
from bt_grasp.errors import ConfigError
from bt_grasp.joint_motion import JointLimits, limit_violations, plan_joint_motion
from bt_grasp.kinematics import IKSolver
from bt_grasp.motion import plan_pick, plan_place, plan_vertical
from bt_grasp.robot_model import load_panda_arm

CFG = CellConfig()
KIN = CFG.kinematics
# Every kind of motion (free, near the object, the carry) at the published limits.
FULL = MotionConfig(**{name: 1.0 for name in ALL_SCALE_NAMES})
Q_READY = np.asarray(CFG.motion.home_q_rad)
# Grasps over the belt's reachable part (x from the near end to the reach limit, both edges).
BELT = [(x, y) for x in (-0.15, 0.1, 0.35, 0.5) for y in (0.37, 0.53)]


@pytest.fixture(scope="module")
def solver():
    return IKSolver(load_panda_arm(), KIN)


def every_sample_speed(solver, traj) -> np.ndarray:
    """Independent of the cap's own reading: the TCP's position by forward kinematics at every
    sample, differentiated (central differences)."""
    p = np.array([solver.fk(q)[0] for q in traj.q_rad])
    if len(p) < 3:
        return np.zeros(1)
    return np.linalg.norm(p[2:] - p[:-2], axis=1) / (2 * traj.dt_s)


def grasp(x, y):
    return RobotGrasp(x_m=x, y_m=y, yaw_rad=0.0, oz_rad=math.pi, width_m=0.05)


def at_the_bin(solver):
    """The arm's configuration at the release pose, where each next pick starts."""
    place = plan_place(solver, Q_READY, CFG.tree.place_position_m, 0.0, CFG.motion)
    assert place.ok
    return place.q_end


def pick_and_place(solver, mot, x, y):
    """From the bin to the grasp and back: the cell's longest motions (and the approach run on
    into the descent, last, where the plan has one)."""
    plan = plan_pick(solver, at_the_bin(solver), grasp(x, y), KIN, mot)
    assert plan.ok, plan.reason
    place = plan_place(solver, plan.lift.q_rad[-1], CFG.tree.place_position_m, 0.0, mot)
    assert place.ok, place.reason
    blended = [] if plan.approach_descend is None else [plan.approach_descend]
    return [plan.approach, plan.descend, plan.lift, place.trajectory, *blended]


def test_the_panda_at_its_full_limits_would_move_the_tool_faster_than_franka_allows(solver):
    # Why the cap exists: at the published joint limits the approach from the bin to the
    # belt's far edge swings the tool round at about 2 m/s.
    lim = JointLimits.of_solver(FULL, solver)
    q_bin = at_the_bin(solver)
    plan = plan_pick(solver, q_bin, grasp(0.35, 0.53), KIN, FULL)
    uncapped = plan_joint_motion(q_bin, plan.approach.q_rad[-1], FULL, limits=lim)
    assert every_sample_speed(solver, uncapped).max() > 1.9
    assert every_sample_speed(solver, plan.approach).max() <= 1.7
    assert plan.approach.t_s[-1] > uncapped.t_s[-1]  # the same motion, slower


@pytest.mark.parametrize("x, y", BELT)
def test_over_the_belt_the_tool_stays_under_1_7_m_s_and_the_joints_in_their_limits(solver, x, y):
    lim = JointLimits.of_solver(FULL, solver)
    for traj in pick_and_place(solver, FULL, x, y):
        assert every_sample_speed(solver, traj).max() <= 1.7
        assert limit_violations(traj, lim) == []


def test_a_collaborative_cap_slows_every_motion_to_0_25_m_s(solver):
    slow = dataclasses.replace(CFG.motion, tool_speed_max_m_s=0.25)
    fast = pick_and_place(solver, CFG.motion, 0.35, 0.45)
    capped = pick_and_place(solver, slow, 0.35, 0.45)
    for c in capped:
        assert every_sample_speed(solver, c).max() <= 0.25
    # (the pick may take the other posture above the grasp: the faster one at this speed)
    assert sum(c.t_s[-1] for c in capped) > 1.5 * sum(f.t_s[-1] for f in fast)
    # The place motion crosses about half a metre: at 0.25 m/s that is at least 2 s.
    p0, p1 = solver.fk(capped[3].q_rad[0])[0], solver.fk(capped[3].q_rad[-1])[0]
    assert capped[3].t_s[-1] >= np.linalg.norm(p1 - p0) / 0.25


def test_a_straight_segment_moves_at_the_cap_at_most(solver):
    slow = dataclasses.replace(FULL, tool_speed_max_m_s=0.1)
    plan = plan_pick(solver, Q_READY, grasp(0.35, 0.45), KIN, FULL)
    q_above = plan.approach.q_rad[-1]
    z_above = solver.fk(q_above)[0][2]
    seg = plan_vertical(solver, q_above, 0.35, 0.45, z_above, z_above - 0.13, 0.0, slow)
    assert seg.ok
    speed = every_sample_speed(solver, seg.trajectory)
    assert speed.max() <= 0.1 + 1e-6
    assert speed.max() > 0.09  # a 13 cm segment reaches the cap


def test_the_cap_is_bounded_by_franka_s_limit():
    with pytest.raises(ConfigError, match="tool_speed_max_m_s"):
        MotionConfig(tool_speed_max_m_s=2.0)
    with pytest.raises(ConfigError, match="tool_speed_max_m_s"):
        MotionConfig(tool_speed_max_m_s=0.0)
