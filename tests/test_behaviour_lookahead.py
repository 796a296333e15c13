"""LookAhead, GraspSeenAhead and TakeGraspSeenAhead with mocked drivers: the next grasp is
confirmed from frames taken only while no part of the arm is over the belt, and it serves the
next attempt only, after a success."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from bt_grasp.behaviours import keys
from bt_grasp.behaviours.lookahead import LookAhead, SeenAhead, SeenAheadOr
from bt_grasp.behaviours.outcome import StartAttempt
from bt_grasp.behaviours.testing import belt_frame, tick
from bt_grasp.config import CellConfig
from bt_grasp.drivers.testing import ManualClock, MockArm, MockCamera, mock_cell
from bt_grasp.trees.services import planning_services

CFG = CellConfig().with_section("consistency", required_count=3, max_frames=6)
BB = py_trees.blackboard.Blackboard
HOME = np.asarray(CFG.motion.home_q_rad)
BOX = [("box", (900, 1010), (60, 40), 20.0)]

pytestmark = pytest.mark.usefixtures("clean_blackboard")


@pytest.fixture(scope="module")
def services():
    return planning_services(CFG)


def over_the_belt(solver) -> np.ndarray:
    k = CFG.kinematics
    r = solver.solve(0.3, 0.45, k.belt_height_m + k.approach_height_m, 0.0, HOME)
    assert r.ok
    return r.q_rad


def look_ahead(services, solvers, q, frames):
    clock = ManualClock()
    arm = MockArm(q_rad=q, clock=clock)
    camera = MockCamera(frames, clock=clock, repeat_last=True)
    cell = mock_cell(arm=arm, camera=camera, clock=clock)
    b = LookAhead("Look ahead", CFG.tree, CFG.consistency)
    b.setup(cell=cell, **services, **solvers)
    BB.storage[keys.PERCEPTION_SKIPPED] = ()
    BB.storage[keys.OUTCOME_STARTED] = 5.0
    return b, arm, camera


def test_no_frame_is_taken_while_the_arm_is_over_the_belt(services, solvers):
    b, arm, camera = look_ahead(services, solvers, over_the_belt(solvers["solver"]), [belt_frame(CFG, BOX)])
    for _ in range(10):
        assert tick(b) == Status.RUNNING
    assert b.feedback_message == "waiting for the arm to leave the camera's view of the belt"
    assert len(camera.called("grab")) == 0 and BB.storage[keys.GRASP_AHEAD] is None


def test_once_the_arm_is_away_the_grasp_is_confirmed_on_its_frames(services, solvers):
    b, arm, camera = look_ahead(services, solvers, HOME, [belt_frame(CFG, BOX)])
    statuses = [tick(b) for _ in range(CFG.consistency.required_count)]
    assert statuses == [Status.RUNNING] * (CFG.consistency.required_count - 1) + [Status.SUCCESS]
    assert len(camera.called("grab")) == CFG.consistency.required_count
    ahead = BB.storage[keys.GRASP_AHEAD]
    assert isinstance(ahead, SeenAhead) and ahead.attempt_started_s == 5.0
    assert ahead.scene.robot is not None


def test_an_empty_belt_confirms_nothing_and_still_succeeds(services, solvers):
    empty = belt_frame(CFG, [])
    b, _, camera = look_ahead(services, solvers, HOME, [empty])
    statuses = [tick(b) for _ in range(CFG.consistency.max_frames)]
    assert statuses[-1] == Status.SUCCESS and Status.FAILURE not in statuses
    assert BB.storage[keys.GRASP_AHEAD] is None
    assert b.feedback_message.startswith("nothing confirmed ahead")


def seen(started_s: float) -> SeenAhead:
    scene = planning_services(CFG)["planner"].plan(belt_frame(CFG, BOX), (), CFG.tree.skip_radius_m)
    return SeenAhead(scene, started_s)


def test_a_grasp_seen_ahead_serves_the_next_attempt_only_and_skips_the_child(services):
    cell = mock_cell()
    skip_pose = SeenAheadOr("Ready pose unless seen ahead", py_trees.behaviours.Failure(name="Ready pose"))
    take = SeenAheadOr("Seen ahead, or confirm", py_trees.behaviours.Failure(name="Confirm"), take=True)
    for node in (skip_pose, take):
        node.setup(cell=cell)
    BB.storage[keys.GRASP_AHEAD] = seen(5.0)
    BB.storage[keys.OUTCOME_STARTED] = 5.0  # the attempt that saw it (a pick tried again after a slip)
    assert tick(skip_pose) == Status.FAILURE and tick(take) == Status.FAILURE  # the children decide
    BB.storage[keys.OUTCOME_STARTED] = 12.0  # the next attempt
    skip_pose, take = (
        SeenAheadOr(d.name, d.decorated.__class__(name="never ticked"), d.take) for d in (skip_pose, take)
    )
    for node in (skip_pose, take):
        node.setup(cell=cell)
    assert tick(skip_pose) == Status.SUCCESS and skip_pose.decorated.status == Status.INVALID
    assert BB.storage[keys.GRASP_AHEAD] is not None  # only the take uses it up
    assert tick(take) == Status.SUCCESS and take.decorated.status == Status.INVALID
    assert BB.storage[keys.GRASP_CONFIRMED] is BB.storage[keys.PERCEPTION_SCENE]
    assert BB.storage[keys.GRASP_CURRENT] is BB.storage[keys.GRASP_CONFIRMED].robot
    assert BB.storage[keys.GRASP_AHEAD] is None  # taken once
    assert tick(skip_pose) == Status.FAILURE


@pytest.mark.parametrize("last_result, kept", [("success", True), ("failure", False), (None, False)])
def test_start_attempt_keeps_the_grasp_seen_ahead_only_after_a_success(last_result, kept):
    cell = mock_cell()
    start = StartAttempt("Start attempt")
    start.setup(cell=cell)
    ahead = seen(1.0)
    BB.storage[keys.GRASP_AHEAD] = ahead
    BB.storage[keys.OUTCOME_RESULT] = last_result
    assert tick(start) == Status.SUCCESS
    assert (BB.storage[keys.GRASP_AHEAD] is ahead) == kept
