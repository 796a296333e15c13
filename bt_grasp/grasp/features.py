"""The geometry of any two-finger grasp on a detected object: what a pre-grasp model reads.

The novel planner (:mod:`.novel`) scores only the pairs it finds feasible, within the friction
cone; a model that is to learn which grasps hold must also see the ones that do not. Here every
facing pair of the thesis's search is kept (the cone widened to ``WIDE_CONE_DEG``), and each
gets the planner's own quantities (docs/planner.md), computed by the same functions:

* ``width_px`` and ``opening_px`` (the contacts' distance; the opening the pads' sweep asks
  for), their margins to the gripper's range (``min_width_px``, ``max_width_px``);
* ``normal_worst_deg`` / ``normal_best_deg``: each contact normal's angle from the closing
  line, the worse and the better of the two (the friction cone is ``friction_cone_deg``);
* ``com_arm_px``: the distance of the closing line from the material's area centroid (the
  lever of gravity's torque about it) and ``com_arm_share``, that over the outer contour's
  largest radius;
* ``contact_worst`` / ``contact_best``: each pad's share of its width on material;
  ``clearance_worst``: the worse finger's free room; ``pads_free``: both fingers have room;
* the novel planner's five terms and its ``feasible`` verdict (the cone, the pads, the opening).

Nothing here simulates: numpy and the detected contours in, a :class:`PairFeatures` table out.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from bt_grasp.config import GraspConfig
from bt_grasp.grasp.choice import alignment_term, balance_term, closing_line_arm, margin_term
from bt_grasp.grasp.footprint import sweep_pads
from bt_grasp.grasp.novel import facing_pairs
from bt_grasp.grasp.search import PairTable
from bt_grasp.grasp.terms import DEG_TO_RAD, centre_of_mass, centre_radius
from bt_grasp.perception import DetectedObject, Occupancy

WIDE_CONE_DEG = 85.0  # every pair whose normals face each other at all (the search's rows)

GEOMETRY_FEATURES = (
    "width_px",
    "opening_px",
    "width_margin_px",
    "opening_margin_px",
    "normal_worst_deg",
    "normal_best_deg",
    "com_arm_px",
    "com_arm_share",
    "contact_worst",
    "contact_best",
    "clearance_worst",
    "pads_free",
    "balance",
    "alignment",
    "contact",
    "margin",
    "clearance",
    "feasible",
)


@dataclass(frozen=True)
class PairFeatures:
    """The facing pairs of one object (p1, p2 in full-frame pixels) and their features."""

    p1_px: np.ndarray  # (K, 2)
    p2_px: np.ndarray  # (K, 2)
    values: np.ndarray  # (K, len(GEOMETRY_FEATURES))

    def __len__(self) -> int:
        return len(self.values)

    def row(self, k: int) -> dict[str, float]:
        return {n: float(v) for n, v in zip(GEOMETRY_FEATURES, self.values[k])}

    def nearest(self, p1: tuple[float, float], p2: tuple[float, float]) -> int:
        """The pair whose contacts are nearest (p1, p2) in either order (a planner's grasp)."""
        a, b = np.asarray(p1, float), np.asarray(p2, float)
        same = np.hypot(*(self.p1_px - a).T) + np.hypot(*(self.p2_px - b).T)
        swapped = np.hypot(*(self.p1_px - b).T) + np.hypot(*(self.p2_px - a).T)
        return int(np.argmin(np.minimum(same, swapped)))


def _facing_table(
    obj: DetectedObject, cfg: GraspConfig, rotations: int
) -> tuple[PairTable, np.ndarray, np.ndarray]:
    """The novel planner's pairs (:func:`.novel.facing_pairs`) within the wide cone."""
    # The search drops points facing neither way along a row by more than the cone allows
    # (its facing limit): searched with the wide cone, only points facing away are dropped.
    wide = dataclasses.replace(cfg, friction_cone_deg=WIDE_CONE_DEG, rotations=max(cfg.rotations, rotations))
    return facing_pairs(obj, wide, math.cos(WIDE_CONE_DEG * DEG_TO_RAD))


def pair_features(
    obj: DetectedObject, occupancy: np.ndarray | Occupancy, cfg: GraspConfig, rotations: int = 0
) -> PairFeatures:
    """Every facing pair of ``obj`` and its features (the module docstring); empty if none.

    ``rotations``: search this many rotations if more than ``cfg.rotations`` (more chords to
    draw from; the planner's own pairs are among them when it is a multiple).
    """
    table, cos1, cos2 = _facing_table(obj, cfg, rotations)
    p1 = table.points.take(table.i, axis=0)
    p2 = table.points.take(table.j, axis=0)
    k = len(p1)
    if k == 0:
        empty = np.zeros((0, 2))
        return PairFeatures(empty, empty, np.zeros((0, len(GEOMETRY_FEATURES))))
    d = table.d_px
    e = (p2 - p1) / d[:, None]
    fp = sweep_pads(np.concatenate([p1, p2]), np.concatenate([-e, e]), occupancy, cfg)
    wait = fp.touch_px + cfg.pad_clearance_px
    opening = d + wait[:k] + wait[k:]
    com = centre_of_mass(obj.outer_px, tuple(obj.holes_px))
    mean, r_max = centre_radius(table.points[: len(np.asarray(obj.outer_px).reshape(-1, 2))])
    centre = com if com is not None else mean
    arm = closing_line_arm(p1, p2, centre)
    balance = balance_term(p1, p2, centre, r_max)
    ang1 = np.degrees(np.arccos(np.clip(cos1, -1.0, 1.0)))
    ang2 = np.degrees(np.arccos(np.clip(cos2, -1.0, 1.0)))
    pads_free = fp.free[:k] & fp.free[k:]
    in_cone = np.minimum(cos1, cos2) >= math.cos(cfg.friction_cone_deg * DEG_TO_RAD)
    contact_worst = np.minimum(fp.contact[:k], fp.contact[k:])
    clearance_worst = np.minimum(fp.clearance[:k], fp.clearance[k:])
    values = np.stack(
        [
            d,
            opening,
            d - cfg.min_width_px,
            cfg.max_width_px - opening,
            np.maximum(ang1, ang2),
            np.minimum(ang1, ang2),
            arm,
            arm / r_max,
            contact_worst,
            np.maximum(fp.contact[:k], fp.contact[k:]),
            clearance_worst,
            pads_free.astype(float),
            balance,
            alignment_term(cos1, cos2, cfg),
            contact_worst,  # the planner's contact term is the worse pad's share
            margin_term(d, opening, cfg),
            clearance_worst,
            (in_cone & pads_free & (opening <= cfg.max_width_px) & (d >= cfg.min_width_px)).astype(float),
        ],
        axis=1,
    )
    return PairFeatures(p1, p2, values)
