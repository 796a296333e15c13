"""CheckNothingLost: every object seen when the grasp was confirmed is still on the belt, or the
one that left is reported lost ("dropped") with where it was last seen.

Objects are counted by their area, not by their contours: two objects that came to touch are
one contour and none is lost; one that left while two that touched are seen apart again is
lost although as many contours are seen as before.
"""

from __future__ import annotations

import py_trees
import pytest
from py_trees.common import Status

from bt_grasp.behaviours import keys
from bt_grasp.behaviours.belt_count import REST_FRAMES, CheckNothingLost
from bt_grasp.behaviours.perception import ConsistencyCheck, Perceive
from bt_grasp.behaviours.testing import belt_frame, setup_tree, tick
from bt_grasp.config import CellConfig
from bt_grasp.drivers.testing import ManualClock, MockCamera, mock_cell
from bt_grasp.trees.services import planning_services

BB = py_trees.blackboard.Blackboard
pytestmark = pytest.mark.usefixtures("clean_blackboard")

A = ("box", (700, 1000), (60, 40), 0.0)
B_APART = ("box", (900, 1000), (60, 40), 0.0)
B_TOUCHING = ("box", (758, 1000), (60, 40), 0.0)  # overlaps A by 2 px: one contour
C = ("box", (1300, 1000), (60, 40), 0.0)


def make(before, after, max_frames=10, fell_xy_m=None):
    """Confirm a grasp on ``before`` (one frame), then check ``after`` (repeated); ``fell_xy_m``:
    where the fingers lost the object over the belt, if they did."""
    cfg = CellConfig().with_section("consistency", required_count=1, max_frames=max_frames)
    camera = MockCamera([belt_frame(cfg, before), belt_frame(cfg, after)], repeat_last=True)
    confirm = ConsistencyCheck("Confirm", Perceive("Perceive", cfg.tree), cfg.consistency)
    check = CheckNothingLost("Nothing lost?", cfg.tree, cfg.consistency)
    services = planning_services(cfg)
    setup_tree(confirm, cell=mock_cell(camera=camera), **services)
    setup_tree(check, cell=mock_cell(camera=camera), **services)
    assert tick(confirm) == Status.SUCCESS
    BB.storage[keys.MOTION_FELL] = fell_xy_m
    return check, services["calibration"]


def run(check, n):
    return [tick(check) for _ in range(n)]


AT_REST = [Status.RUNNING] * (REST_FRAMES - 1) + [Status.SUCCESS]  # frames alike: the belt is at rest


def test_all_objects_seen_again_succeeds_once_the_belt_is_at_rest():
    check, _ = make([A, B_APART, C], [A, B_APART, C])
    assert run(check, REST_FRAMES) == AT_REST
    assert check.feedback_message == "all 3 object(s) still on the belt"
    assert BB.storage.get(keys.OUTCOME_CAUSE) is None


def test_two_objects_that_came_to_touch_are_not_a_lost_one():
    # one contour fewer, as much object: a ball that fell against a block
    check, _ = make([A, B_APART, C], [A, B_TOUCHING, C])
    assert run(check, REST_FRAMES) == AT_REST
    assert check.feedback_message == "all 3 object(s) still on the belt, seen as 2 (some touch)"
    assert BB.storage.get(keys.OUTCOME_CAUSE) is None


def test_an_object_gone_is_lost_after_max_frames_with_where_it_was_last_seen():
    check, calibration = make([A, B_APART, C], [A, B_APART], max_frames=5)
    assert run(check, 5) == [Status.RUNNING] * 4 + [Status.FAILURE]
    assert BB.storage[keys.OUTCOME_CAUSE] == "dropped"
    x, y = calibration.px_to_base((1300, 1000))
    assert BB.storage[keys.OUTCOME_LOST] == f"({x:.3f}, {y:.3f}) m in the attempt (where it was last seen)"
    assert f"the object last seen at ({x:.3f}, {y:.3f}) m left the belt" in BB.storage[keys.OUTCOME_REASON]


def test_an_object_gone_while_two_touching_ones_part_is_lost():
    # as many contours as before (two parted, one left): counting contours would miss it
    check, calibration = make([A, B_TOUCHING, C], [A, B_APART], max_frames=3)
    assert run(check, 3) == [Status.RUNNING, Status.RUNNING, Status.FAILURE]
    assert BB.storage[keys.OUTCOME_CAUSE] == "dropped"
    x, y = calibration.px_to_base((1300, 1000))
    assert BB.storage[keys.OUTCOME_LOST].startswith(f"({x:.3f}, {y:.3f}) m")
    assert "at most 2 object(s)" in BB.storage[keys.OUTCOME_REASON]


A_ON_ITS_SIDE = ("box", (1000, 1000), (60, 15), 0.0)  # A fell and lies on a narrow face


def test_an_object_that_fell_onto_the_belt_on_another_face_is_not_lost():
    # as many contours as before, less area: the one that fell shows a smaller face
    check, _ = make([A, B_APART, C], [A_ON_ITS_SIDE, B_APART, C], fell_xy_m=(0.3, 0.45))
    assert run(check, REST_FRAMES) == AT_REST
    assert check.feedback_message.endswith("(the one that fell shows another face)")
    assert BB.storage.get(keys.OUTCOME_CAUSE) is None and BB.storage[keys.MOTION_FELL] is None


def test_without_a_fall_less_area_in_as_many_contours_is_a_loss():
    # nothing fell from the fingers: an object's area is gone (knocked off while two that
    # touched came apart), not turned over
    check, _ = make([A, B_APART, C], [A_ON_ITS_SIDE, B_APART, C], max_frames=2)
    assert run(check, 2) == [Status.RUNNING, Status.FAILURE]
    assert BB.storage[keys.OUTCOME_CAUSE] == "dropped"


ROLLING = [("box", (1000 + 12 * k, 1000), (40, 40), 0.0) for k in range(40)]  # 12 px a frame


def count_over(cfg, frames, period_s=1 / 30, repeat_last=True, max_ticks=30):
    """Confirm a grasp on the first frame, then count the objects on the others, one a tick
    ``period_s`` of the cell's clock apart, until the count ends; (the node, its statuses)."""
    camera = MockCamera(frames, repeat_last=repeat_last)
    clock = ManualClock()
    confirm = ConsistencyCheck("Confirm", Perceive("Perceive", cfg.tree), cfg.consistency)
    check = CheckNothingLost("Nothing lost?", cfg.tree, cfg.consistency)
    services = planning_services(cfg)
    setup_tree(confirm, cell=mock_cell(camera=camera, clock=clock), **services)
    setup_tree(check, cell=mock_cell(camera=camera, clock=clock), **services)
    assert tick(confirm) == Status.SUCCESS
    statuses = []
    for _ in range(max_ticks):
        statuses.append(tick(check))
        clock.advance(period_s)
        if statuses[-1] != Status.RUNNING:
            break
    return check, statuses


def test_while_an_object_still_rolls_the_count_waits_for_the_belt_to_come_to_rest():
    # All three seen, the third moving 12 px a frame (a ball knocked rolling): not yet all
    # there; it stops, and REST_FRAMES frames alike say so. Had it rolled off, the count would
    # see it.
    cfg = CellConfig().with_section("consistency", required_count=1, max_frames=5)
    frames = [belt_frame(cfg, [A, B_APART, ("box", (1000, 1000), (40, 40), 0.0)])]
    frames += [belt_frame(cfg, [A, B_APART, r]) for r in ROLLING[:8]]
    frames += [belt_frame(cfg, [A, B_APART, ROLLING[7]])]
    check, statuses = count_over(cfg, frames)
    # 8 moving frames (past max_frames = 5: all seen, so it waits), then REST_FRAMES alike
    # (the last moving frame is the first of them)
    assert statuses == [Status.RUNNING] * (8 + REST_FRAMES - 2) + [Status.SUCCESS]
    assert check.feedback_message == "all 3 object(s) still on the belt"


def test_objects_that_never_come_to_rest_are_all_there_after_the_wait():
    cfg = CellConfig().with_section("consistency", required_count=1, max_frames=3)
    cfg = cfg.with_section("tree", belt_rest_max_s=0.2)
    frames = [belt_frame(cfg, [A, B_APART, ROLLING[0]])]
    frames += [belt_frame(cfg, [A, B_APART, r]) for r in ROLLING]
    check, statuses = count_over(cfg, frames, period_s=0.05, repeat_last=False)
    assert statuses[-1] == Status.SUCCESS and len(statuses) == 5  # 0.2 s of 0.05 s frames
    assert check.feedback_message.endswith("(not at rest after 0.2 s)")


def test_a_ball_that_rolls_off_the_belt_after_the_count_began_is_lost():
    # All three seen at first, the ball rolling; then it is gone and the belt is at rest with
    # two: lost (a count that stopped at the first frame showing all three missed it).
    cfg = CellConfig().with_section("consistency", required_count=1, max_frames=5)
    frames = [belt_frame(cfg, [A, B_APART, ROLLING[0]])]
    frames += [belt_frame(cfg, [A, B_APART, r]) for r in ROLLING[:4]]
    frames += [belt_frame(cfg, [A, B_APART])]
    _, statuses = count_over(cfg, frames)
    assert statuses[-1] == Status.FAILURE
    assert BB.storage[keys.OUTCOME_CAUSE] == "dropped"


def test_after_the_target_fell_into_the_bin_the_rest_is_all_there():
    # A (the leftmost: the target) fell into the bin: B and C are what the belt must hold.
    check, _ = make([A, B_APART, C], [B_APART, C])
    BB.storage[keys.MOTION_IN_BIN] = True
    assert run(check, REST_FRAMES) == AT_REST
    assert check.feedback_message == "all 2 object(s) still on the belt"


def test_a_slip_into_the_bin_is_not_picked_again():
    from bt_grasp.behaviours.outcome import RetryOnLostObject

    cfg = CellConfig()
    retry = RetryOnLostObject("Re-perceive if lost", py_trees.behaviours.Failure(name="Pick"), cfg.tree)
    retry.setup(cell=mock_cell())
    BB.storage[keys.OUTCOME_CAUSE] = "slip"
    BB.storage[keys.MOTION_IN_BIN] = False
    assert tick(retry) == Status.RUNNING  # fell onto the belt: look again
    BB.storage[keys.MOTION_IN_BIN] = True
    assert tick(retry) == Status.FAILURE and retry.feedback_message == "not retried: slip"
