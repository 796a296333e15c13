"""Move (a stored segment), MoveToPose and MoveVertical with a mocked arm in cell time."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from bt_grasp.behaviours import keys
from bt_grasp.behaviours.carry import Lift
from bt_grasp.behaviours.gripper import preshape_width_m
from bt_grasp.behaviours.motion import Descend, Move, MoveToPose, MoveVertical, PlanApproach
from bt_grasp.behaviours.testing import tick, tick_until_done
from bt_grasp.config import CellConfig
from bt_grasp.datatypes import RobotGrasp
from bt_grasp.drivers.testing import ManualClock, MockArm, mock_cell
from bt_grasp.motion import PickPlan, pick_heights_m, plan_joint_motion
from bt_grasp.trees.services import planning_services

CFG = CellConfig()
BB = py_trees.blackboard.Blackboard
HOME = np.asarray(CFG.motion.home_q_rad)
ELSEWHERE = HOME + np.array([0.3, 0.1, 0.0, 0.2, 0.0, -0.1, 0.4])
Q_ATOL_RAD = 1e-9
Z_ATOL_M = 2e-3


pytestmark = pytest.mark.usefixtures("clean_blackboard")


def arm_and_cell(q=None):
    clock = ManualClock()
    arm = MockArm(q_rad=q, clock=clock)
    return arm, mock_cell(arm=arm, clock=clock)


def stored(q_from, q_to):
    traj = plan_joint_motion(q_from, q_to, CFG.motion)
    BB.storage[keys.MOTION_PICK] = PickPlan(True, "", traj, None, None, q_to, 0.0)
    return traj


def test_move_follows_the_stored_approach_and_succeeds_at_its_end(solvers):
    arm, cell = arm_and_cell()
    traj = stored(HOME, ELSEWHERE)
    b = Move("Approach", "approach", CFG.motion, CFG.tree)
    b.setup(cell=cell, **solvers)
    assert tick(b) == Status.RUNNING
    assert arm.trajectories == [traj]
    assert b.feedback_message == f"0.00 / {traj.duration_s:.2f} s"
    status, _ = tick_until_done(b, cell.clock)
    assert status == Status.SUCCESS and b.feedback_message.startswith("arrived in ")
    np.testing.assert_allclose(arm.state().q_rad, ELSEWHERE, atol=Q_ATOL_RAD)


def test_a_stored_segment_is_replanned_when_the_arm_is_not_at_its_start(solvers):
    off = 2 * CFG.tree.replan_tolerance_rad  # beyond the tolerance
    arm, cell = arm_and_cell(q=HOME + off)
    stored(HOME, ELSEWHERE)
    b = Move("Approach", "approach", CFG.motion, CFG.tree)
    b.setup(cell=cell, **solvers)
    tick(b)
    np.testing.assert_allclose(arm.trajectories[0].q_rad[0], HOME + off, atol=Q_ATOL_RAD)
    np.testing.assert_allclose(arm.trajectories[0].q_rad[-1], ELSEWHERE, atol=Q_ATOL_RAD)


def test_an_arm_fault_is_failure_with_the_fault(solvers):
    arm, cell = arm_and_cell()
    arm.fail_next("reflex: joint_velocity", after_polls=3)
    stored(HOME, ELSEWHERE)
    b = Move("Approach", "approach", CFG.motion, CFG.tree)
    b.setup(cell=cell, **solvers)
    status, n = tick_until_done(b, cell.clock)
    assert (status, n) == (Status.FAILURE, 3)
    assert b.feedback_message == "arm failed: reflex: joint_velocity"
    assert BB.storage[keys.OUTCOME_CAUSE] == "arm_fault"


def test_preempted_move_stops_the_arm(solvers):
    arm, cell = arm_and_cell()
    stored(HOME, ELSEWHERE)
    b = Move("Approach", "approach", CFG.motion, CFG.tree)
    b.setup(cell=cell, **solvers)
    tick(b)
    cell.clock.advance(0.2)
    b.stop(Status.INVALID)
    assert arm.call_names() == ["start", "stop"]
    assert not arm.state().moving


def test_no_stored_plan_is_failure_without_moving(solvers):
    arm, cell = arm_and_cell()
    b = Move("Approach", "approach", CFG.motion, CFG.tree)
    b.setup(cell=cell, **solvers)
    assert tick(b) == Status.FAILURE and b.feedback_message == "no approach trajectory planned"
    assert arm.call_names() == []


def test_move_to_pose_goes_home_or_is_already_there(solvers):
    arm, cell = arm_and_cell(q=ELSEWHERE)
    b = MoveToPose("Ready pose", CFG.motion, CFG.tree)
    b.setup(cell=cell, **solvers)
    assert tick_until_done(b, cell.clock)[0] == Status.SUCCESS
    np.testing.assert_allclose(arm.state().q_rad, HOME, atol=Q_ATOL_RAD)
    assert tick(b) == Status.SUCCESS and b.feedback_message == "already there"
    assert len(arm.trajectories) == 1


def test_vertical_moves_keep_x_y_yaw_and_reach_their_heights(solvers):
    solver = solvers["solver"]
    arm, cell = arm_and_cell()
    k = CFG.kinematics
    p0, yaw0 = solver.fk(HOME)
    down = MoveVertical("Descend", "grasp", CFG.kinematics, CFG.motion, CFG.gripper)
    down.setup(cell=cell, **solvers)
    assert tick_until_done(down, cell.clock, max_ticks=5000)[0] == Status.SUCCESS
    p1, yaw1 = solver.fk(arm.state().q_rad)
    assert p1[2] == pytest.approx(k.belt_height_m + k.grasp_height_m, abs=Z_ATOL_M)
    assert p1[:2] == pytest.approx(p0[:2], abs=Z_ATOL_M) and yaw1 == pytest.approx(yaw0, abs=1e-2)
    back = MoveVertical("Back off", "back_off", CFG.kinematics, CFG.motion, CFG.gripper)
    back.setup(cell=cell, **solvers)
    assert tick_until_done(back, cell.clock, max_ticks=5000)[0] == Status.SUCCESS
    p2, _ = solver.fk(arm.state().q_rad)
    assert p2[2] - p1[2] == pytest.approx(CFG.gripper.back_off_m, abs=Z_ATOL_M)
    clear = MoveVertical("Lift clear", "clear", CFG.kinematics, CFG.motion, CFG.gripper)
    clear.setup(cell=cell, **solvers)
    assert tick_until_done(clear, cell.clock, max_ticks=5000)[0] == Status.SUCCESS
    p3, _ = solver.fk(arm.state().q_rad)
    assert p3[2] == pytest.approx(k.belt_height_m + k.approach_height_m, abs=Z_ATOL_M)
    assert tick(clear) == Status.SUCCESS and clear.feedback_message == "already there"


def test_unknown_segments_and_targets_are_refused():
    with pytest.raises(ValueError, match="unknown segment"):
        Move("m", "sideways", CFG.motion, CFG.tree)
    with pytest.raises(ValueError, match="unknown target"):
        MoveVertical("m", "sideways", CFG.kinematics, CFG.motion, CFG.gripper)


def test_the_descent_follows_the_plan_made_with_the_approach_and_plans_only_elsewhere(solvers):
    # PlanApproach plans approach, descent and lift together; the descent is not planned again
    # where the approach ended (the plan's descent starts there), only from elsewhere. (The
    # approach stopping above the grasp: the blend off.)
    arm, cell = arm_and_cell()
    BB.storage[keys.GRASP_CURRENT] = RobotGrasp(x_m=0.45, y_m=0.45, yaw_rad=0.3, oz_rad=0.3, width_m=0.05)
    unblended = CFG.with_section("motion", blend_approach_descent=False).motion
    plan_node = PlanApproach("Plan approach", CFG.kinematics, unblended)
    plan_node.setup(cell=cell, **solvers)
    assert tick(plan_node) == Status.SUCCESS
    plan = BB.storage[keys.MOTION_PICK]
    assert plan.approach_descend is None
    approach = Move("Approach", "approach", CFG.motion, CFG.tree)
    approach.setup(cell=cell, **solvers)
    assert tick_until_done(approach, cell.clock, max_ticks=20000)[0] == Status.SUCCESS
    down = Descend("Descend", CFG.kinematics, CFG.motion, CFG.gripper, CFG.tree)
    down.setup(cell=cell, **solvers)
    assert tick(down) == Status.RUNNING
    assert arm.trajectories[-1] is plan.descend
    assert tick_until_done(down, cell.clock, max_ticks=20000)[0] == Status.SUCCESS
    lift = Lift("Lift", CFG.kinematics, CFG.motion, CFG.gripper, CFG.tree)
    lift.setup(cell=cell, drop_zones=planning_services(CFG)["drop_zones"], **solvers)
    tick(lift)
    assert arm.trajectories[-1] is plan.lift
    lift.stop(Status.INVALID)
    # From a configuration off the plan's start (the wrist turned: still a top-down TCP) the
    # descent is planned from the arm's reading.
    q_off = plan.approach.q_rad[-1] + np.array([0, 0, 0, 0, 0, 0, 2 * CFG.tree.replan_tolerance_rad])
    arm, cell = arm_and_cell(q=q_off)
    down.setup(cell=cell, **solvers)
    assert tick(down) == Status.RUNNING, down.feedback_message
    np.testing.assert_allclose(arm.trajectories[-1].q_rad[0], q_off, atol=Q_ATOL_RAD)


GRASP = RobotGrasp(x_m=0.45, y_m=0.1, yaw_rad=0.3, oz_rad=0.3, width_m=0.05)


def blended_plan(cell, solvers):
    BB.storage[keys.GRASP_CURRENT] = GRASP
    plan_node = PlanApproach("Plan approach", CFG.kinematics, CFG.motion)
    plan_node.setup(cell=cell, **solvers)
    assert tick(plan_node) == Status.SUCCESS
    plan = BB.storage[keys.MOTION_PICK]
    assert plan.approach_descend is not None, "the default plan runs the approach on into the descent"
    return plan


def tcp_z(solvers, q):
    return float(solvers["solver"].fk(q)[0][2])


def test_a_blended_approach_goes_down_to_the_grasp_and_leaves_the_descent_nothing_to_do(solvers):
    arm, cell = arm_and_cell()
    plan = blended_plan(cell, solvers)
    cell.gripper.set_state(width_m=preshape_width_m(GRASP, CFG.gripper))  # pre-shaped
    approach = Move("Approach", "approach", CFG.motion, CFG.tree, CFG.gripper)
    approach.setup(cell=cell, **solvers)
    assert tick(approach) == Status.RUNNING
    assert arm.trajectories[-1] is plan.approach_descend
    assert "into the descent at" in approach.feedback_message
    assert tick_until_done(approach, cell.clock, max_ticks=20000)[0] == Status.SUCCESS
    _, z_grasp, _ = pick_heights_m(CFG.kinematics)
    assert tcp_z(solvers, arm.state().q_rad) == pytest.approx(z_grasp, abs=Z_ATOL_M)
    down = Descend("Descend", CFG.kinematics, CFG.motion, CFG.gripper, CFG.tree)
    down.setup(cell=cell, **solvers)
    started = len(arm.trajectories)
    assert tick(down) == Status.SUCCESS
    assert down.feedback_message == "at the grasp height: the approach went on into the descent"
    assert len(arm.trajectories) == started  # no motion


@pytest.mark.parametrize("fault", [None, "stalled"])
def test_fingers_not_pre_shaped_stop_a_blended_approach_above_the_object(solvers, fault):
    # The fingers still on their way from fully open (wider than the pre-shape the planner
    # checked room for), or stopped by a fault there: the arm must not go down among the objects.
    arm, cell = arm_and_cell()
    plan = blended_plan(cell, solvers)
    g = CFG.gripper
    want = preshape_width_m(GRASP, g)
    assert g.max_opening_m - want > g.hold_width_tolerance_m
    cell.gripper.polls_to_finish = 10**9  # the pre-shape's open does not end in this test
    cell.gripper.open(want)
    if fault:
        cell.gripper.inject_fault(fault)
    approach = Move("Approach", "approach", CFG.motion, CFG.tree, CFG.gripper)
    approach.setup(cell=cell, **solvers)
    status, _ = tick_until_done(approach, cell.clock, max_ticks=20000)
    assert status == Status.FAILURE
    assert BB.storage[keys.OUTCOME_CAUSE] == "gripper"
    assert "not pre-shaped" in approach.feedback_message
    assert ("faulted" if fault else "still moving") in approach.feedback_message
    assert arm.calls[-1][0] == "stop"
    z_above, _, _ = pick_heights_m(CFG.kinematics)
    assert tcp_z(solvers, arm.state().q_rad) >= z_above - CFG.motion.path_tolerance_m
    # It stopped at the check, the lead before the descent, not at the start.
    assert cell.clock.now_s() >= plan.descent_starts_s - Move.PRESHAPE_CHECK_LEAD_S


def test_fingers_done_moving_let_a_blended_approach_go_down_whatever_width_they_report(solvers):
    # A gripper whose width reading is off by more than the tolerance (calibration) but whose
    # pre-shape move has ended without a fault: its own node judged the move; the arm goes on.
    arm, cell = arm_and_cell()
    blended_plan(cell, solvers)
    cell.gripper.set_state(
        width_m=preshape_width_m(GRASP, CFG.gripper) + 2 * CFG.gripper.hold_width_tolerance_m
    )
    approach = Move("Approach", "approach", CFG.motion, CFG.tree, CFG.gripper)
    approach.setup(cell=cell, **solvers)
    assert tick_until_done(approach, cell.clock, max_ticks=20000)[0] == Status.SUCCESS


def test_without_the_gripper_config_the_approach_stops_above_the_grasp(solvers):
    # Nothing would watch the fingers: the unblended approach, the descent after it.
    arm, cell = arm_and_cell()
    plan = blended_plan(cell, solvers)
    approach = Move("Approach", "approach", CFG.motion, CFG.tree)
    approach.setup(cell=cell, **solvers)
    assert tick(approach) == Status.RUNNING
    assert arm.trajectories[-1] is plan.approach


def test_a_drifted_blended_approach_goes_to_the_point_above_the_grasp_not_down(solvers):
    arm, cell = arm_and_cell()
    plan = blended_plan(cell, solvers)
    q_off = HOME + 2 * CFG.tree.replan_tolerance_rad
    arm, cell = arm_and_cell(q=q_off)
    approach = Move("Approach", "approach", CFG.motion, CFG.tree, CFG.gripper)
    approach.setup(cell=cell, **solvers)
    assert tick(approach) == Status.RUNNING
    replanned = arm.trajectories[-1]
    np.testing.assert_allclose(replanned.q_rad[-1], plan.descend.q_rad[0], atol=Q_ATOL_RAD)
    assert "into the descent" not in approach.feedback_message


def test_a_stored_vertical_segment_needs_the_tree_config():
    with pytest.raises(ValueError, match="needs tree"):
        Descend("Descend", CFG.kinematics, CFG.motion, CFG.gripper, None)  # type: ignore[arg-type]
