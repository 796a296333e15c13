"""OpenGripper with a mocked gripper."""

from __future__ import annotations

import py_trees
import pytest
from py_trees.common import Status

from bt_grasp.behaviours.gripper import OpenGripper
from bt_grasp.behaviours.testing import tick
from bt_grasp.config import CellConfig
from bt_grasp.datatypes import MotionStatus
from bt_grasp.drivers.testing import MockGripper, mock_cell

CFG = CellConfig()


pytestmark = pytest.mark.usefixtures("clean_blackboard")


def make(polls: int = 1):
    gripper = MockGripper(polls_to_finish=polls)
    b = OpenGripper("Open", CFG.gripper)
    b.setup(cell=mock_cell(gripper=gripper))
    return b, gripper


def test_open_runs_then_succeeds_at_the_full_opening():
    b, gripper = make(polls=3)
    assert [tick(b) for _ in range(3)] == [Status.RUNNING, Status.RUNNING, Status.SUCCESS]
    assert gripper.called("open") == [(CFG.gripper.max_opening_m,)]
    assert gripper.state().width_m == pytest.approx(CFG.gripper.max_opening_m)
    assert "open done at 120.0 mm" == b.feedback_message


def test_open_failure_names_the_fault():
    b, gripper = make(polls=5)
    tick(b)
    gripper.inject_fault("finger jammed")
    assert tick(b) == Status.FAILURE
    assert b.feedback_message == "open failed: finger jammed"


def test_preempted_open_holds():
    b, gripper = make(polls=5)
    tick(b)
    b.stop(Status.INVALID)
    assert gripper.call_names() == ["open", "stop"]


def test_preshape_opens_to_the_grasp_width_plus_margins_capped_at_the_full_opening():
    import math

    from bt_grasp.behaviours import keys
    from bt_grasp.calibration import RobotGrasp

    gripper = MockGripper()
    b = OpenGripper("Pre-shape", CFG.gripper, preshape=True)
    b.setup(cell=mock_cell(gripper=gripper))
    bb = py_trees.blackboard.Blackboard.storage
    bb[keys.GRASP_CURRENT] = RobotGrasp(x_m=0.1, y_m=0.4, yaw_rad=0.0, oz_rad=math.pi, width_m=0.05)
    assert tick(b) == Status.SUCCESS
    bb[keys.GRASP_CURRENT] = RobotGrasp(x_m=0.1, y_m=0.4, yaw_rad=0.0, oz_rad=math.pi, width_m=0.11)
    tick(b)
    m = CFG.gripper.preshape_margin_m
    assert gripper.called("open") == [(pytest.approx(0.05 + 2 * m),), (CFG.gripper.max_opening_m,)]


def test_preshape_opens_to_the_planned_opening_when_the_grasp_has_one():
    import math

    from bt_grasp.behaviours import keys
    from bt_grasp.calibration import RobotGrasp

    gripper = MockGripper()
    b = OpenGripper("Pre-shape", CFG.gripper, preshape=True)
    b.setup(cell=mock_cell(gripper=gripper))
    bb = py_trees.blackboard.Blackboard.storage
    # A finger in a small hole: the planned opening is narrower than width + 2 margins.
    bb[keys.GRASP_CURRENT] = RobotGrasp(
        x_m=0.1, y_m=0.4, yaw_rad=0.0, oz_rad=math.pi, width_m=0.03, opening_m=0.041
    )
    assert tick(b) == Status.SUCCESS
    bb[keys.GRASP_CURRENT] = RobotGrasp(
        x_m=0.1, y_m=0.4, yaw_rad=0.0, oz_rad=math.pi, width_m=0.10, opening_m=0.5
    )
    tick(b)
    assert gripper.called("open") == [(pytest.approx(0.041),), (CFG.gripper.max_opening_m,)]


def _holding(gripper: MockGripper, held_width_m):
    from bt_grasp.behaviours import keys
    from bt_grasp.behaviours.gripper import HoldingObject

    py_trees.blackboard.Blackboard.storage[keys.GRIPPER_HELD_WIDTH] = held_width_m
    b = HoldingObject("Still holding?", CFG.gripper)
    b.setup(cell=mock_cell(gripper=gripper))
    return tick(b), b.feedback_message


def _closed_on_contact() -> MockGripper:
    gripper = MockGripper()
    gripper.close(CFG.gripper.close_force_n)  # the script's default: it meets the object
    while gripper.poll() is MotionStatus.RUNNING:
        pass
    return gripper


def test_a_recovery_carries_on_only_what_the_fingers_still_hold_on_a_healthy_gripper():
    gripper = _closed_on_contact()
    held = gripper.state().width_m
    assert _holding(gripper, held) == (Status.SUCCESS, "the fingers still hold the object")
    # No close has held anything in this attempt: nothing to carry.
    assert _holding(gripper, None)[0] == Status.FAILURE
    # The fingers closed through where they held it: it is gone.
    gripper.set_state(width_m=0.0, taxels_n=0.0)
    assert _holding(gripper, held) == (Status.FAILURE, "the fingers hold nothing")
    # A faulted gripper is not trusted with a carry, whatever its readings say.
    gripper = _closed_on_contact()
    gripper.inject_fault("finger jammed")
    status, text = _holding(gripper, gripper.state().width_m)
    assert status == Status.FAILURE and "finger jammed" in text
