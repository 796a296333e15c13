"""The camera's view of the belt is clear of the arm (bt_grasp/occlusion.py): the geometry,
and the simulated camera's own frames, which show a link over the belt as pixels that change."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bt_grasp.config import CellConfig
from bt_grasp.drivers.sim.cell import SimCell
from bt_grasp.joint_motion import plan_joint_motion
from bt_grasp.kinematics import IKSolver
from bt_grasp.occlusion import arm_clear_of_belt, chain_samples, clearance_m
from bt_grasp.robot_model import load_panda_arm
from bt_grasp.trees.services import planning_services

CFG = CellConfig()
HOME = np.asarray(CFG.motion.home_q_rad)
ZONES = planning_services(CFG)["drop_zones"]
MARGINS = (CFG.tree.view_clear_link_margin_m, CFG.tree.view_clear_hand_margin_m)


@pytest.fixture(scope="module")
def solver():
    return IKSolver(load_panda_arm(), CFG.kinematics)


def clear(solver, q) -> bool:
    return arm_clear_of_belt(solver.chain_points_m(q), ZONES.belt_x_m, ZONES.belt_y_m, *MARGINS)


def test_samples_are_at_most_a_step_apart_and_keep_the_corners():
    pts = np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.25, 0.0]])
    s = chain_samples(pts, 0.04)
    assert np.all(np.linalg.norm(np.diff(s, axis=0), axis=1) <= 0.04 + 1e-12)
    for p in pts:
        assert np.min(np.linalg.norm(s - p, axis=1)) == 0.0
    with pytest.raises(ValueError, match="step_m"):
        chain_samples(pts, 0.0)


def test_the_clearance_is_the_horizontal_distance_to_the_rectangle():
    rect_x, rect_y = (0.0, 1.0), (0.0, 1.0)
    # 0.3 m beside the rectangle at any height, 0.5 m from a corner (3-4-5), 0 above it.
    assert clearance_m(np.array([[1.3, 0.5, 2.0]]), rect_x, rect_y) == pytest.approx(0.3)
    assert clearance_m(np.array([[1.3, 1.4, 0.0]]), rect_x, rect_y) == pytest.approx(0.5)
    assert clearance_m(np.array([[0.5, 0.5, 3.0]]), rect_x, rect_y) == 0.0
    # A link crossing over the rectangle between two points outside it is seen.
    assert clearance_m(np.array([[-0.5, 0.5, 1.0], [1.5, 0.5, 1.0]]), rect_x, rect_y) == 0.0


def test_a_hand_near_the_belt_hides_it_where_a_link_as_near_does_not():
    rect_x, rect_y = (0.0, 1.0), (0.0, 1.0)
    wrist_near = np.array([[2.0, 0.5, 1.0], [1.16, 0.5, 1.0], [1.5, 0.5, 0.5]])  # a link 0.16 m off
    hand_near = np.array([[2.0, 0.5, 1.0], [1.5, 0.5, 1.0], [1.16, 0.5, 0.5]])  # the TCP 0.16 m off
    assert arm_clear_of_belt(wrist_near, rect_x, rect_y, 0.14, 0.18) is False  # the wrist ends the hand
    assert arm_clear_of_belt(hand_near, rect_x, rect_y, 0.14, 0.18) is False
    assert arm_clear_of_belt(hand_near, rect_x, rect_y, 0.14, 0.15) is True
    elbow_near = np.array([[2.0, 0.5, 1.0], [1.16, 0.5, 1.0], [1.5, 0.5, 1.0], [1.6, 0.5, 0.5]])
    assert arm_clear_of_belt(elbow_near, rect_x, rect_y, 0.14, 0.18) is True


def test_the_ready_pose_and_the_bin_leave_the_belt_in_view_and_a_grasp_does_not(solver):
    at_bin = solver.solve(*CFG.tree.place_position_m, 0.0, HOME)
    k = CFG.kinematics
    above = solver.solve(0.3, 0.45, k.belt_height_m + k.approach_height_m, 0.0, HOME)
    assert at_bin.ok and above.ok
    assert clear(solver, HOME) and clear(solver, at_bin.q_rad)
    assert not clear(solver, above.q_rad)


def render_with_arm_at(sim, q):
    h = sim.world._live()
    sim.data.qpos[h.arm_qadr] = q
    mujoco.mj_forward(sim.model, sim.data)
    return sim.camera.render_roi().astype(int)


@pytest.mark.parametrize("x, y", [(0.3, 0.45), (0.01, 0.5)])  # the second swings the elbow out
def test_where_the_test_says_clear_the_camera_sees_no_part_of_the_arm(solver, x, y):
    # Along the carry from above the belt to the bin: each configuration the test calls clear
    # renders the belt exactly as with the arm at the bin (the arm at several poses renders
    # alike only where the camera sees none of it); the ones over the belt do not (the
    # renderer does show the arm, so the first check could fail).
    sim = SimCell(CFG, seed=0)
    sim.connect()
    try:
        k = CFG.kinematics
        start = solver.solve(x, y, k.belt_height_m + k.approach_height_m + k.lift_height_m, 0.0, HOME)
        end = solver.solve(*CFG.tree.place_position_m, 0.0, HOME)
        carry = plan_joint_motion(start.q_rad, end.q_rad, CFG.motion, tcp=solver)
        reference = render_with_arm_at(sim, end.q_rad)
        verdicts = []
        for q in carry.q_rad[:: max(1, len(carry.q_rad) // 40)]:
            differs = bool(np.any(render_with_arm_at(sim, q) != reference))
            verdicts.append((clear(solver, q), differs))
        assert all(not differs for is_clear, differs in verdicts if is_clear)
        assert any(differs for is_clear, differs in verdicts if not is_clear)
        assert any(is_clear for is_clear, _ in verdicts)  # the carry does leave the view
    finally:
        sim.disconnect()
