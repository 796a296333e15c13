"""The grasp datasets' rectangle metric: exact overlaps of rotated rectangles, the two thresholds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_grasp.rectangle_metric import (
    GraspRectangle,
    angle_difference_deg,
    is_correct,
    matches,
    rectangle_iou,
)


def rect(cx=100.0, cy=100.0, angle_deg=0.0, length=40.0, height=20.0) -> GraspRectangle:
    return GraspRectangle((cx, cy), math.radians(angle_deg), length, height)


def test_a_rectangle_overlaps_itself_wholly():
    assert rectangle_iou(rect(), rect()) == pytest.approx(1.0)


def test_a_shift_along_the_closing_line_leaves_the_overlap_of_two_strips():
    # 40 x 20 shifted 10 px along its length: 30 x 20 shared, 50 x 20 covered.
    assert rectangle_iou(rect(), rect(cx=110.0)) == pytest.approx(30.0 / 50.0)


def test_crossed_rectangles_share_the_square_of_their_heights():
    # 40 x 20 and the same turned 90 degrees about the same centre: a 20 x 20 square in common.
    assert rectangle_iou(rect(), rect(angle_deg=90.0)) == pytest.approx(400.0 / (800.0 + 800.0 - 400.0))


def test_apart_rectangles_do_not_overlap():
    assert rectangle_iou(rect(), rect(cx=200.0)) == 0.0


def test_a_closing_line_has_no_direction():
    assert angle_difference_deg(math.radians(10.0), math.radians(190.0)) == pytest.approx(0.0)
    assert angle_difference_deg(math.radians(10.0), math.radians(170.0)) == pytest.approx(20.0)
    assert angle_difference_deg(math.radians(-80.0), math.radians(80.0)) == pytest.approx(20.0)


def test_the_angle_must_be_within_30_degrees_whatever_the_overlap():
    assert matches(rect(angle_deg=29.0), rect())
    # at 31 degrees the overlap is still large (above 0.5), but the closing line is too far off
    assert rectangle_iou(rect(angle_deg=31.0), rect()) > 0.5
    assert not matches(rect(angle_deg=31.0), rect())


def test_the_overlap_must_be_above_a_quarter():
    # shifted along the length by s: IoU = (40 - s) / (40 + s); 0.25 at s = 24
    assert rectangle_iou(rect(cx=124.0), rect()) == pytest.approx(0.25)
    assert not matches(rect(cx=124.0), rect())
    assert matches(rect(cx=123.0), rect())


def test_correct_when_any_annotated_rectangle_matches():
    annotated = [rect(cx=300.0), rect(angle_deg=90.0, length=60.0)]
    assert is_correct(rect(angle_deg=80.0, length=60.0), annotated)
    assert not is_correct(rect(), annotated)
    assert not is_correct(rect(), [])


def test_corners_go_round_the_rectangle():
    c = rect(angle_deg=90.0).corners()
    assert c.shape == (4, 2)
    # turned 90 degrees the 40 px length runs along v, the 20 px height along u
    np.testing.assert_allclose(np.ptp(c, axis=0), [20.0, 40.0], atol=1e-4)
