"""PlanApproach: IK + Ruckig for the current grasp (instant: SUCCESS or FAILURE in one tick)."""

from __future__ import annotations

import math

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from bt_grasp.behaviours import keys
from bt_grasp.behaviours.motion import PlanApproach
from bt_grasp.behaviours.testing import tick
from bt_grasp.calibration import RobotGrasp
from bt_grasp.config import CellConfig
from bt_grasp.drivers.testing import MockArm, mock_cell
from bt_grasp.kinematics import IKResult

CFG = CellConfig()
BB = py_trees.blackboard.Blackboard
REACHABLE = RobotGrasp(x_m=0.1, y_m=0.42, yaw_rad=-0.4, oz_rad=math.pi - 0.4, width_m=0.04)
BEYOND_REACH = RobotGrasp(x_m=0.93, y_m=0.50, yaw_rad=0.0, oz_rad=math.pi, width_m=0.04)
Q_ATOL_RAD = 1e-9


class NeverConverges:
    def __init__(self, real) -> None:
        self.real = real

    def __getattr__(self, name):
        return getattr(self.real, name)

    def solve(self, x_m, y_m, z_m, yaw_rad, q_seed, try_equivalent_yaw=True, rng_seed=None):
        return IKResult(
            ok=False,
            q_rad=np.asarray(q_seed, dtype=float),
            reason="no_convergence",
            position_error_m=0.004,
            yaw_error_rad=0.0,
            iterations=200,
            yaw_used_rad=yaw_rad,
        )


pytestmark = pytest.mark.usefixtures("clean_blackboard")


def planner(solvers, grasp, recovery=False, arm=None):
    arm = arm if arm is not None else MockArm()
    b = PlanApproach("Plan approach", CFG.kinematics, CFG.motion, recovery=recovery)
    b.setup(cell=mock_cell(arm=arm), **solvers)
    BB.storage[keys.GRASP_CURRENT] = grasp
    return b, arm


def test_plans_approach_descend_lift_from_the_arms_configuration(solvers):
    b, arm = planner(solvers, REACHABLE)
    assert tick(b) == Status.SUCCESS
    plan = BB.storage[keys.MOTION_PICK]
    assert plan.ok
    np.testing.assert_allclose(plan.approach.q_rad[0], arm.state().q_rad, atol=Q_ATOL_RAD)
    np.testing.assert_allclose(plan.descend.q_rad[0], plan.approach.q_rad[-1], atol=Q_ATOL_RAD)
    pos, _ = solvers["solver"].fk(plan.q_grasp)
    assert pos[:2] == pytest.approx(
        (REACHABLE.x_m, REACHABLE.y_m), abs=CFG.kinematics.position_tolerance_m * 2
    )
    assert b.feedback_message.startswith("IK at (0.100, 0.420) m, yaw -23 deg: yaw used ")
    assert BB.storage[keys.MOTION_IK_TRIES] == 1


def test_beyond_the_reach_is_an_ik_failure_with_the_reason(solvers):
    b, _ = planner(solvers, BEYOND_REACH)
    assert tick(b) == Status.FAILURE
    assert BB.storage[keys.OUTCOME_CAUSE] == "ik"
    assert "out_of_reach" in b.feedback_message
    assert BB.storage[keys.MOTION_PICK] is None


def test_the_first_try_uses_the_direct_solver_and_the_recovery_the_restarts(solvers):
    injected = {"solver": solvers["solver"], "solver_direct": NeverConverges(solvers["solver_direct"])}
    first, _ = planner(injected, REACHABLE)
    assert tick(first) == Status.FAILURE and "no_convergence" in first.feedback_message
    again, _ = planner(injected, REACHABLE, recovery=True)
    assert tick(again) == Status.SUCCESS


def test_planning_never_moves_the_arm_so_preemption_has_nothing_to_stop(solvers):
    b, arm = planner(solvers, REACHABLE)
    tick(b)
    b.stop(Status.INVALID)
    assert arm.call_names() == []


def test_no_grasp_is_a_failure(solvers):
    b, _ = planner(solvers, None)
    assert tick(b) == Status.FAILURE and b.feedback_message == "no current grasp to plan"


@pytest.mark.parametrize("open_m", [CFG.gripper.max_opening_m, 0.06])
def test_a_blended_approach_reaches_the_descent_only_once_the_pre_shape_can_be_done(solvers, open_m):
    # The fingers fully open (the ready pose) and a grasp whose pre-shape is narrow: 120 -> 40 mm
    # at 0.1 m/s is 0.8 s of travel, more than the approach from the ready pose takes to the
    # point above the grasp; the plan slows the approach to it (or stops there).
    from bt_grasp.behaviours.gripper import preshape_width_m

    narrow = RobotGrasp(x_m=0.1, y_m=0.42, yaw_rad=-0.4, oz_rad=math.pi - 0.4, width_m=0.01)
    g = CFG.gripper
    cell = mock_cell(arm=MockArm())
    cell.gripper.set_state(width_m=open_m)
    b = PlanApproach("Plan approach", CFG.kinematics, CFG.motion, gripper=g)
    b.setup(cell=cell, **solvers)
    BB.storage[keys.GRASP_CURRENT] = narrow
    assert tick(b) == Status.SUCCESS
    plan = BB.storage[keys.MOTION_PICK]
    travel_s = abs(open_m - preshape_width_m(narrow, g)) / g.finger_speed_m_s
    assert b.preshape_s(narrow) == pytest.approx(travel_s + PlanApproach.PRESHAPE_MARGIN_S)
    if plan.approach_descend is not None:
        assert plan.descent_starts_s >= travel_s + PlanApproach.PRESHAPE_MARGIN_S - 1e-9
    # Without the gripper config nothing waits: the same grasp's approach reaches its descent
    # before the fully open fingers could be pre-shaped and checked.
    if open_m == g.max_opening_m:
        bare, _ = planner(solvers, narrow)
        assert tick(bare) == Status.SUCCESS
        eager = BB.storage[keys.MOTION_PICK]
        assert eager.approach_descend is not None
        assert eager.descent_starts_s < travel_s + PlanApproach.PRESHAPE_MARGIN_S
