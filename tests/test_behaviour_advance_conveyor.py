"""AdvanceConveyor with a mocked belt."""
from __future__ import annotations

import py_trees
import pytest
from py_trees.common import Status

from bt_grasp.behaviours import keys
from bt_grasp.behaviours.conveyor import AdvanceConveyor
from bt_grasp.behaviours.testing import tick
from bt_grasp.config import CellConfig
from bt_grasp.drivers.mock import MockConveyor, mock_cell
from bt_grasp.drivers.protocols import Cell

CFG = CellConfig()
BB = py_trees.blackboard.Blackboard


@pytest.fixture(autouse=True)
def clean_blackboard():
    BB.clear()
    yield
    BB.clear()


def test_advances_and_moves_the_skipped_positions_with_the_belt():
    belt = MockConveyor(polls_to_finish=2)
    BB.storage[keys.PERCEPTION_SKIPPED] = ((0.1, 0.4),)
    b = AdvanceConveyor("Advance", CFG)
    b.setup(cell=mock_cell(conveyor=belt))
    assert tick(b) == Status.RUNNING
    assert tick(b) == Status.SUCCESS
    assert belt.position_m == pytest.approx(CFG.tree.conveyor_advance_m)
    assert BB.storage[keys.PERCEPTION_SKIPPED] == (pytest.approx((0.1 + CFG.tree.conveyor_advance_m, 0.4)),)


def test_a_cell_without_a_conveyor_fails_at_once():
    m = mock_cell()
    cell = Cell(camera=m.camera, arm=m.arm, gripper=m.gripper, clock=m.clock, conveyor=None)
    b = AdvanceConveyor("Advance", CFG)
    b.setup(cell=cell)
    assert tick(b) == Status.FAILURE and b.feedback_message == "the cell has no conveyor"


def test_a_belt_fault_fails_and_preemption_stops_the_belt():
    belt = MockConveyor(polls_to_finish=3)
    belt.fail_next("jam")
    b = AdvanceConveyor("Advance", CFG)
    b.setup(cell=mock_cell(conveyor=belt))
    assert tick(b) == Status.FAILURE and b.feedback_message == "conveyor failed"
    assert tick(b) == Status.RUNNING
    b.stop(Status.INVALID)
    assert belt.call_names()[-1] == "stop"
