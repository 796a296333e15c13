"""Perception (docs/method.md#perception): from a top-down mono8 belt frame to the objects.

Pipeline, every parameter in :class:`~bt_grasp.config.PerceptionConfig`:

1. mask everything outside the region of interest (the belt, ``roi_px``) to black;
2. Gaussian blur; 3. binary threshold close to zero (the belt is black, objects lighter);
4. erode, then dilate (an opening against noise);
5. ``cv2.findContours`` with ``RETR_CCOMP`` (outer boundaries and their holes) and
   ``CHAIN_APPROX_NONE`` (every boundary pixel: the grasp search takes tangents from index
   neighbours, so the points must be contiguous); keep contours with >= ``min_contour_points``;
6. group contours into objects: a hole joins the object whose outer contour contains its
   centre (the thesis's ``cv2.pointPolygonTest`` rule), so an O-shaped object is one object
   with two contours;
7. the target is the object whose centre has the smallest u (leftmost on the belt).

Only the bounding box of the ROI's pixels above the threshold, grown by the reach of the blur
and the morphology, is processed: outside it nothing can exceed the threshold after the blur
and the masked frame stays black through every step, so the result is the same as on the full
frame (``tests/test_perception.py`` checks it against
:func:`bt_grasp.grasp_literal.literal_preprocess`, the full-frame thesis version). The result
keeps the binary image as that box (:class:`Occupancy`, what the planner reads);
``PerceptionResult.occupancy`` writes out the full frame on first use.

Objects with holes: one hole is the thesis's O-shape (``kind == "double"``). More than one hole
(a plate with two openings) is kept, all holes listed, and also planned as ``"double"``: each
pair takes one point on the outer contour and one on any hole, the wall between them being what
the fingers pinch; a pair with both points on holes would need the two fingers in two holes,
which the thesis's method does not consider. Holes with fewer than ``min_contour_points`` points
are noise by the thesis's filter: they are not listed and do not change the kind.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from bt_grasp.config import PerceptionConfig
from bt_grasp.errors import InputError

OBJECT_VALUE = 255  # occupancy value of object pixels (cv2.threshold's maxval)


@dataclass(frozen=True, eq=False)
class DetectedObject:
    """One object: its outer contour, its holes, centre and area, in full-frame pixels.

    Compared (and hashed) by identity: it holds arrays, whose ``==`` is element-wise.
    """

    id: int
    kind: str  # "single" | "double" (at least one kept hole)
    outer_px: np.ndarray  # (N, 2) int32 (u, v), OpenCV order, closed (last joins first)
    holes_px: tuple[np.ndarray, ...]  # each (M, 2) int32
    centroid_px: tuple[float, float]  # mean of the outer contour points (thesis: contour centre)
    area_px: float  # outer area minus the kept holes' areas (cv2.contourArea)

    @property
    def contours(self) -> tuple[np.ndarray, ...]:
        """The outer contour first, then the holes."""
        return (self.outer_px, *self.holes_px)


@dataclass(frozen=True, eq=False)
class Occupancy:
    """The full-frame binary image after the opening, kept as its processed box only.

    Every object pixel lies in ``box`` (see :func:`_process_box`): the rest of the frame is
    black by construction, so the frame need not be written out for the planner, which reads
    pixels near the object only (writing a fresh 1936 x 1216 frame costs about as much as the
    whole grasp search). :meth:`full` gives the frame.
    """

    box: np.ndarray  # uint8 (rows, cols), 255 = object
    origin_px: tuple[int, int]  # (u, v) of box[0, 0] in the frame
    frame_shape: tuple[int, int]  # (height, width) of the frame

    def full(self) -> np.ndarray:
        """The whole frame (a new uint8 array, 255 = object)."""
        frame = np.zeros(self.frame_shape, np.uint8)
        u0, v0 = self.origin_px
        bh, bw = self.box.shape
        frame[v0 : v0 + bh, u0 : u0 + bw] = self.box
        return frame


@dataclass(frozen=True, eq=False)
class PerceptionResult:
    objects: tuple[DetectedObject, ...]  # sorted by centroid u (leftmost first)
    target_id: int | None  # the leftmost object (ScenePlanner: the leftmost not skipped); None: none
    occupancy_box: Occupancy  # the binary image after the opening (what the planner reads)

    @functools.cached_property
    def occupancy(self) -> np.ndarray:
        """Full-frame uint8 binary (255 = object) after the opening, written out on first use."""
        return self.occupancy_box.full()

    def target(self) -> DetectedObject | None:
        if self.target_id is None:
            return None
        return next(o for o in self.objects if o.id == self.target_id)


def all_there_area_px(objects: Sequence[DetectedObject]) -> float:
    """The least object area (px) a frame must show for every object of ``objects`` to be
    still on the belt: their total less half the smallest one's (a lost object takes a whole
    one's area away; touching objects merge into one contour but keep their area)."""
    areas = [o.area_px for o in objects]
    return sum(areas) - 0.5 * min(areas) if areas else 0.0


def check_image(image: np.ndarray) -> None:
    """Refuse anything that is not a 2-D uint8 (mono8) frame, with one line saying why."""
    if not isinstance(image, np.ndarray):
        raise InputError(f"image: expected a numpy array, got {type(image).__name__}")
    if image.ndim != 2:
        raise InputError(f"image: expected a 2-D mono8 frame, got shape {image.shape}")
    if image.dtype != np.uint8:
        raise InputError(f"image: expected dtype uint8 (mono8), got {image.dtype}")
    if image.size == 0:
        raise InputError("image: empty frame")


def roi_box(image_shape: tuple[int, int], cfg: PerceptionConfig) -> tuple[int, int, int, int]:
    """The ROI clipped to the frame as (u0, v0, u1, v1), u1/v1 exclusive."""
    h, w = image_shape
    u0, v0, rw, rh = cfg.roi_px
    box = (max(u0, 0), max(v0, 0), min(u0 + rw, w), min(v0 + rh, h))
    if box[0] >= box[2] or box[1] >= box[3]:
        raise InputError(f"perception.roi_px {cfg.roi_px} lies outside the {w} x {h} frame")
    return box


def processing_margin_px(cfg: PerceptionConfig) -> int:
    """How far outside the ROI the steps can make a pixel non-zero, plus one.

    The blur spreads the ROI's content by its kernel radius; the erosion only shrinks; the
    dilation grows by its radius per iteration. The erosion must also see the true (black)
    neighbours of every pixel the blur lit up, hence its reach is added too.
    """
    blur = cfg.blur_kernel_px // 2
    erode = (cfg.erode_kernel_px // 2) * cfg.erode_iterations
    dilate = (cfg.dilate_kernel_px // 2) * cfg.dilate_iterations
    return blur + erode + dilate + 1


def _process_box(image: np.ndarray, cfg: PerceptionConfig) -> tuple[np.ndarray, int, int]:
    """Binary image of the part of the frame that can hold objects, and its origin (u, v).

    The Gaussian blur averages with non-negative weights that sum to one, so a pixel can come
    out brighter than the threshold only if a pixel of its window already was. Nothing outside
    the bounding box of the ROI's pixels above the threshold, grown by the steps' reach, can
    become object: that box (at most the ROI's, grown) is all that is processed. Its borders
    see only pixels at or below the threshold, in the frame as in the box, which stay black.
    ``image`` must have passed :func:`check_image`.
    """
    h, w = image.shape
    u0, v0, u1, v1 = roi_box(image.shape, cfg)
    bright = (image[v0:v1, u0:u1] > cfg.threshold).view(np.uint8)
    x, y, bw, bh = cv2.boundingRect(bright)
    if bw == 0 or bh == 0:
        return np.zeros((1, 1), np.uint8), u0, v0  # nothing can be an object
    # The blur at the box's border reads up to its radius beyond, hence twice the radius.
    m = max(processing_margin_px(cfg), 2 * (cfg.blur_kernel_px // 2) + 1)
    bu0, bv0 = max(u0 + x - m, 0), max(v0 + y - m, 0)
    bu1, bv1 = min(u0 + x + bw + m, w), min(v0 + y + bh + m, h)
    work = np.zeros((bv1 - bv0, bu1 - bu0), np.uint8)
    # Step 1: everything outside the ROI is black (the thesis's black rectangles).
    iu0, iv0, iu1, iv1 = max(bu0, u0), max(bv0, v0), min(bu1, u1), min(bv1, v1)
    work[iv0 - bv0 : iv1 - bv0, iu0 - bu0 : iu1 - bu0] = image[iv0:iv1, iu0:iu1]
    return _binarise_box(work, cfg), bu0, bv0


def _binarise(masked: np.ndarray, cfg: PerceptionConfig) -> np.ndarray:
    """Steps 2-4 on an already masked image, step by step (the full-frame thesis reference)."""
    k = cfg.blur_kernel_px
    blurred = cv2.GaussianBlur(masked, (k, k), cfg.blur_sigma_px)
    _, binary = cv2.threshold(blurred, cfg.threshold, OBJECT_VALUE, cv2.THRESH_BINARY)
    if cfg.erode_iterations:
        kernel = np.ones((cfg.erode_kernel_px, cfg.erode_kernel_px), np.uint8)
        binary = cv2.erode(binary, kernel, iterations=cfg.erode_iterations)
    if cfg.dilate_iterations:
        kernel = np.ones((cfg.dilate_kernel_px, cfg.dilate_kernel_px), np.uint8)
        binary = cv2.dilate(binary, kernel, iterations=cfg.dilate_iterations)
    return binary


def _binarise_box(masked: np.ndarray, cfg: PerceptionConfig) -> np.ndarray:
    """:func:`_binarise` with fewer passes and copies, the same pixels.

    The threshold runs in place on the blurred image. With the same kernel and iterations
    both ways the erosions and dilations are one ``cv2.morphologyEx(MORPH_OPEN)`` call, which
    is exactly those steps in that order.
    """
    k = cfg.blur_kernel_px
    binary = cv2.GaussianBlur(masked, (k, k), cfg.blur_sigma_px)
    cv2.threshold(binary, cfg.threshold, OBJECT_VALUE, cv2.THRESH_BINARY, dst=binary)
    erode, dilate = cfg.erode_iterations, cfg.dilate_iterations
    if erode and erode == dilate and cfg.erode_kernel_px == cfg.dilate_kernel_px:
        kernel = np.ones((cfg.erode_kernel_px, cfg.erode_kernel_px), np.uint8)
        return cv2.morphologyEx(binary, cv2.MORPH_OPEN, kernel, iterations=erode)
    if erode:
        kernel = np.ones((cfg.erode_kernel_px, cfg.erode_kernel_px), np.uint8)
        binary = cv2.erode(binary, kernel, iterations=erode)
    if dilate:
        kernel = np.ones((cfg.dilate_kernel_px, cfg.dilate_kernel_px), np.uint8)
        binary = cv2.dilate(binary, kernel, iterations=dilate)
    return binary


def _point_mean(pts: np.ndarray) -> tuple[float, float]:
    """Mean (u, v) of integer points, as ``pts.mean(axis=0)`` gives it, with less overhead.

    The integer sums are exact and so is their float64 sum in ``mean``; either way the only
    rounding is the one division. OpenCV's contours (int32) are summed by ``cv2.sumElems``
    (one call; in double, exact for pixel coordinates), other arrays by NumPy.
    """
    if pts.dtype == np.int32 and pts.flags.c_contiguous:
        su, sv = cv2.sumElems(pts.reshape(-1, 1, 2))[:2]
    else:
        su, sv = pts.sum(axis=0).tolist()
    return su / len(pts), sv / len(pts)


def group_contours(
    contours: list[np.ndarray], hierarchy: np.ndarray | None, cfg: PerceptionConfig
) -> tuple[DetectedObject, ...]:
    """Steps 5-7 on OpenCV's (contours, hierarchy) in full-frame coordinates.

    Outer boundaries (no parent in the two-level ``RETR_CCOMP`` hierarchy) come first, each a
    new object; then every hole joins the first object whose outer contour contains the hole's
    centre (``cv2.pointPolygonTest`` >= 0), as the thesis groups contours. A hole's centre
    practically always lies inside its own parent; for the rare hole whose point mean falls
    outside (a thin C-shaped hole) the hierarchy's parent is used, so no hole is ever lost.
    An outer boundary never joins another object: a separate object lying inside a ring's hole
    is its own object (the thesis's rule, applied to every contour, would merge it).
    """
    if hierarchy is None or not contours:
        return ()
    parents = hierarchy.reshape(-1, 4)[:, 3].tolist()
    # Contours below min_contour_points (noise) are never converted; OpenCV's are int32
    # already, so reshape gives a view, no copy.
    kept = [i for i, c in enumerate(contours) if len(c) >= cfg.min_contour_points]
    pts = {i: contours[i].reshape(-1, 2).astype(np.int32, copy=False) for i in kept}
    outer_idx = [i for i in kept if parents[i] < 0]
    holes_of: dict[int, list[int]] = {i: [] for i in outer_idx}
    for i in kept:
        if parents[i] < 0:
            continue
        centre = _point_mean(pts[i])
        home = next((o for o in outer_idx if cv2.pointPolygonTest(pts[o], centre, False) >= 0), None)
        if home is None:
            home = int(parents[i])
        if home in holes_of:  # a kept hole of a dropped (too short) outer contour is noise
            holes_of[home].append(i)
    made = []
    for o in outer_idx:
        outer = pts[o]
        holes = tuple(pts[i] for i in holes_of[o])
        area = float(cv2.contourArea(outer)) - sum(float(cv2.contourArea(hh)) for hh in holes)
        made.append((*_point_mean(outer), outer, holes, area))
    made.sort(key=lambda m: (m[0], m[1]))
    return tuple(
        DetectedObject(
            id=k,
            kind="double" if holes else "single",
            outer_px=outer,
            holes_px=holes,
            centroid_px=(cu, cv),
            area_px=area,
        )
        for k, (cu, cv, outer, holes, area) in enumerate(made)
    )


def detect(image: np.ndarray, cfg: PerceptionConfig) -> PerceptionResult:
    """The whole perception stage on one mono8 frame."""
    check_image(image)
    binary, bu0, bv0 = _process_box(image, cfg)
    # findContours reads its input only (OpenCV >= 3.2); offset gives full-frame coordinates.
    contours, hierarchy = cv2.findContours(binary, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE, offset=(bu0, bv0))
    objects = group_contours(list(contours), hierarchy, cfg)
    target = objects[0].id if objects else None  # sorted by centroid u: leftmost first
    return PerceptionResult(
        objects=objects, target_id=target, occupancy_box=Occupancy(binary, (bu0, bv0), image.shape)
    )
