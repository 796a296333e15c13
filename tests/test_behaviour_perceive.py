"""Perceive: one frame -> objects -> target (leftmost, not skipped) -> grasp, never waiting."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from bt_grasp.behaviours import keys
from bt_grasp.behaviours.perception import Perceive
from bt_grasp.behaviours.testing import belt_frame, tick
from bt_grasp.calibration import PixelCalibration
from bt_grasp.config import CellConfig
from bt_grasp.drivers.testing import MockCamera, mock_cell
from bt_grasp.errors import InputError
from bt_grasp.trees.services import planning_services

CFG = CellConfig()
BB = py_trees.blackboard.Blackboard
LEFT = ("box", (900, 1010), (60, 40), 20.0)
RIGHT = ("ellipse", (1300, 1010), (50, 50), 0.0)


pytestmark = pytest.mark.usefixtures("clean_blackboard")


def perceive(frames, method="novel") -> tuple[Perceive, MockCamera]:
    camera = MockCamera(frames)
    b = Perceive("Perceive", CFG.tree)
    b.setup(cell=mock_cell(camera=camera), **planning_services(CFG, method))
    return b, camera


def test_plans_the_leftmost_object_in_one_tick():
    b, camera = perceive([belt_frame(CFG, [RIGHT, LEFT])])
    assert tick(b) == Status.SUCCESS
    scene = BB.storage[keys.PERCEPTION_SCENE]
    assert len(scene.perception.objects) == 2
    u, v = scene.plan.best.center_px
    assert abs(u - 900) < 10 and abs(v - 1010) < 10
    assert b.feedback_message.startswith("2 object(s); target grasp at (")
    assert camera.call_names() == ["grab"]
    assert BB.storage[keys.PERCEPTION_FRAMES] == 1


def test_baseline_method_is_used_when_asked():
    b, _ = perceive([belt_frame(CFG, [LEFT])], method="baseline")
    assert tick(b) == Status.SUCCESS
    assert BB.storage[keys.PERCEPTION_SCENE].plan.best.method == "baseline"


def test_a_dropped_frame_is_a_perception_failure():
    b, _ = perceive([None])
    assert tick(b) == Status.FAILURE
    assert b.feedback_message == "no frame from the camera"
    assert BB.storage[keys.OUTCOME_CAUSE] == "perception"


def test_an_empty_belt_is_a_perception_failure():
    b, _ = perceive([belt_frame(CFG, [])])
    assert tick(b) == Status.FAILURE and b.feedback_message == "no object on the belt"


def test_a_skipped_object_is_passed_over_for_the_next_one():
    cal = PixelCalibration.from_config(CFG.calibration)
    x, y = cal.px_to_base(np.array([900.0, 1010.0]))
    BB.storage[keys.PERCEPTION_SKIPPED] = ((float(x), float(y)),)
    b, _ = perceive([belt_frame(CFG, [LEFT, RIGHT])])
    assert tick(b) == Status.SUCCESS
    scene = BB.storage[keys.PERCEPTION_SCENE]
    u, _ = scene.plan.best.center_px
    assert abs(u - 1300) < 10
    # The target is the object planned for, not the skipped leftmost one: the belt's count
    # after a failure leaves out, by this id, the object the attempt put in the bin.
    target = scene.perception.target()
    assert target is not None and abs(target.centroid_px[0] - 1300) < 10
    BB.storage[keys.PERCEPTION_SKIPPED] = ((float(x), float(y)),)
    b, _ = perceive([belt_frame(CFG, [LEFT])])
    assert tick(b) == Status.FAILURE and b.feedback_message == "no object on the belt (1 seen, all skipped)"


def test_an_object_wider_than_the_fingers_has_no_feasible_grasp():
    b, _ = perceive([belt_frame(CFG, [("box", (900, 1010), (160, 140), 0.0)])])
    assert tick(b) == Status.FAILURE
    assert b.feedback_message.startswith("no feasible grasp: ")


def test_a_wrong_method_is_refused_when_building():
    with pytest.raises(InputError, match="method: 'magic' is not one of novel, thesis, baseline"):
        planning_services(CFG, "magic")
