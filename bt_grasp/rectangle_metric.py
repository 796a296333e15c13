"""The grasp datasets' rectangle metric: a planned grasp against annotated grasp rectangles.

A two-finger grasp seen from above is a rectangle (Cornell and Jacquard's convention): its
centre between the fingers, its length along the closing line (the fingers' opening), its
height across it (the jaws' size). A planned grasp is correct when some annotated rectangle
overlaps it with an intersection over union above 0.25 and their closing lines differ by less
than 30 degrees (modulo 180: a closing line has no direction).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

IOU_MIN = 0.25
ANGLE_MAX_DEG = 30.0


@dataclass(frozen=True)
class GraspRectangle:
    """Centre (px), closing-line angle (rad, image frame: atan2(dv, du)), length and height (px)."""

    center_px: tuple[float, float]
    angle_rad: float
    length_px: float
    height_px: float

    def corners(self) -> np.ndarray:
        """The four corners, (4, 2) float32, in order round the rectangle."""
        c = np.array(self.center_px, dtype=np.float64)
        u = np.array([math.cos(self.angle_rad), math.sin(self.angle_rad)]) * self.length_px / 2
        v = np.array([-math.sin(self.angle_rad), math.cos(self.angle_rad)]) * self.height_px / 2
        return np.array([c - u - v, c + u - v, c + u + v, c - u + v], dtype=np.float32)


def rectangle_iou(a: GraspRectangle, b: GraspRectangle) -> float:
    """Intersection over union of two rotated rectangles (exact polygon intersection)."""
    ra = ((a.center_px[0], a.center_px[1]), (a.length_px, a.height_px), math.degrees(a.angle_rad))
    rb = ((b.center_px[0], b.center_px[1]), (b.length_px, b.height_px), math.degrees(b.angle_rad))
    kind, region = cv2.rotatedRectangleIntersection(ra, rb)
    if kind == cv2.INTERSECT_NONE or region is None or len(region) < 3:
        return 0.0
    inter = float(cv2.contourArea(cv2.convexHull(region)))
    union = a.length_px * a.height_px + b.length_px * b.height_px - inter
    return inter / union if union > 0 else 0.0


def angle_difference_deg(a_rad: float, b_rad: float) -> float:
    """The angle between two closing lines, in [0, 90] degrees."""
    d = abs(math.degrees(a_rad - b_rad)) % 180.0
    return min(d, 180.0 - d)


def matches(planned: GraspRectangle, annotated: GraspRectangle) -> bool:
    """The metric's test of one pair: IoU above 0.25 and closing lines within 30 degrees."""
    return (
        angle_difference_deg(planned.angle_rad, annotated.angle_rad) < ANGLE_MAX_DEG
        and rectangle_iou(planned, annotated) > IOU_MIN
    )


def is_correct(planned: GraspRectangle, annotated: Sequence[GraspRectangle]) -> bool:
    """A planned grasp is correct when it matches any of the annotated rectangles."""
    return any(matches(planned, a) for a in annotated)
