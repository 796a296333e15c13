"""Place: carry to the bin watching contact, then open; success only after the release."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from bt_grasp.behaviours import keys
from bt_grasp.behaviours.carry import Place
from bt_grasp.behaviours.testing import tick, tick_until_done
from bt_grasp.config import CellConfig
from bt_grasp.drivers.testing import ManualClock, MockArm, MockGripper, contact_taxels, mock_cell
from bt_grasp.trees.services import planning_services

CFG = CellConfig()
ZONES = planning_services(CFG)["drop_zones"]
BB = py_trees.blackboard.Blackboard
POS_ATOL_M = 2e-3


pytestmark = pytest.mark.usefixtures("clean_blackboard")


@pytest.fixture
def holding():
    clock = ManualClock()
    arm, gripper = MockArm(clock=clock), MockGripper(clock=clock, polls_to_finish=3)
    gripper.set_state(width_m=0.05, taxels_n=contact_taxels(5.0))
    BB.storage[keys.GRIPPER_HELD_WIDTH] = 0.05  # where the tactile check found it
    return mock_cell(arm=arm, gripper=gripper, clock=clock)


def place(cell, solvers):
    b = Place("Place", CFG.kinematics, CFG.motion, CFG.gripper, CFG.tree)
    b.setup(cell=cell, drop_zones=ZONES, **solvers)
    return b


def test_carries_to_the_bin_then_opens(holding, solvers):
    b = place(holding, solvers)
    status, _ = tick_until_done(b, holding.clock, max_ticks=5000)
    assert status == Status.SUCCESS and b.feedback_message == "released in the bin"
    p, _ = solvers["solver"].fk(holding.arm.state().q_rad)
    np.testing.assert_allclose(p, CFG.tree.place_position_m, atol=POS_ATOL_M)
    assert holding.gripper.call_names() == ["set_state", "open"]
    assert BB.storage[keys.GRIPPER_CONTACT] is True  # the reading taken at the bin, before opening


def test_opening_at_the_bin_is_running_until_the_fingers_are_open(holding, solvers):
    b = place(holding, solvers)
    statuses = []
    while "open" not in holding.gripper.call_names():
        statuses.append(tick(b))
        holding.clock.sleep(CFG.tree.tick_period_s)
    assert set(statuses) == {Status.RUNNING} and b.feedback_message == "at the bin: opening"
    assert [tick(b), tick(b), tick(b)] == [Status.RUNNING, Status.RUNNING, Status.SUCCESS]


def test_losing_the_object_on_the_way_is_a_loss_and_nothing_is_released(holding, solvers):
    b = place(holding, solvers)
    tick(b)
    holding.clock.advance(0.2)
    holding.gripper.set_state(width_m=0.0, taxels_n=0.0)  # gone: the fingers closed through it
    assert tick(b) == Status.FAILURE and BB.storage[keys.OUTCOME_CAUSE] == "dropped"
    assert BB.storage[keys.OUTCOME_LOST].endswith(" m in Place")
    assert "open" not in holding.gripper.call_names()
    assert holding.arm.call_names()[-1] == "stop"


def test_an_object_pushed_out_before_the_fingers_open_is_not_a_release(holding, solvers):
    # The soft ball of the all-faults run: squeezed out of the fingers (which closed further)
    # as the opening began, it flew off the cell; contact ending while the fingers are narrower
    # than where they held it is not a release.
    b = place(holding, solvers)
    while "open" not in holding.gripper.call_names():
        tick(b)
        holding.clock.sleep(CFG.tree.tick_period_s)
    holding.gripper.set_state(width_m=0.03, taxels_n=0.0)
    assert tick(b) == Status.FAILURE and BB.storage[keys.OUTCOME_CAUSE] == "dropped"
    assert (
        "pushed out of the fingers at the release (fingers at 30.0 mm, held at 50.0 mm)" in b.feedback_message
    )
    assert BB.storage.get(keys.MOTION_RELEASES, 0) == 0


def test_preempted_while_opening_holds_the_gripper(holding, solvers):
    b = place(holding, solvers)
    while "open" not in holding.gripper.call_names():
        tick(b)
        holding.clock.sleep(CFG.tree.tick_period_s)
    b.stop(Status.INVALID)
    assert holding.gripper.call_names()[-1] == "stop"


def test_successive_releases_spread_over_the_bin(holding, solvers):
    from bt_grasp.motion import RELEASE_PATTERN, release_point_m

    tree = CFG.tree
    points = [
        release_point_m(tree.place_position_m, tree.place_spread_m, k)
        for k in range(len(RELEASE_PATTERN) + 1)
    ]
    np.testing.assert_allclose(points[0], CFG.tree.place_position_m)
    np.testing.assert_allclose(points[-1], points[0])  # the pattern repeats
    offsets = {tuple(np.round(p - points[0], 6)) for p in points[1:-1]}
    s = CFG.tree.place_spread_m
    assert offsets == {(s, 0.0, 0.0), (0.0, s, 0.0), (-s, 0.0, 0.0), (0.0, -s, 0.0)}
    BB.storage[keys.MOTION_RELEASES] = 1
    b = place(holding, solvers)
    assert tick_until_done(b, holding.clock, max_ticks=5000)[0] == Status.SUCCESS
    p, _ = solvers["solver"].fk(holding.arm.state().q_rad)
    np.testing.assert_allclose(p, points[1], atol=POS_ATOL_M)
    assert BB.storage[keys.MOTION_RELEASES] == 2
