"""Whether the arm hides any of the belt from the camera: what lets the cell look at the belt
while the arm is elsewhere (the look-ahead during the carry, behaviours/lookahead.py).

The camera looks down on the belt from above, its optical axis meeting the belt plane at a
point F inside the belt's rectangle. A point P of the arm at height h above the belt plane (below
the camera's height H) is seen where the ray from the camera through P meets that plane: at
``F + (P_xy - F) H / (H - h)``, on the ray from F through P's footprint ``P_xy`` and beyond it.
If ``P_xy`` lies outside the rectangle (a convex region holding F), so does that image point: were
it inside, the segment from F to it, inside too, would hold ``P_xy``. So an arm whose every
part's footprint keeps out of the rectangle hides none of the belt, whatever the camera's
height and wherever the axis meets the belt; the test needs the belt's rectangle alone (the
camera's region of interest on the belt plane, :class:`~bt_grasp.attempts.DropZones`), not the
camera's pose. A part below the belt plane is hidden by the belt itself.

The arm is the polyline of its joint origins and TCP (IKSolver.chain_points_m), sampled every
``step_m``; each sample stands for what is around it: the link housings out to a link margin,
on the last segment (the wrist to the TCP) the hand, its fingers and what they hold out to a
hand margin.
"""

from __future__ import annotations

import numpy as np


def chain_samples(points_m: np.ndarray, step_m: float) -> np.ndarray:
    """The polyline through ``points_m`` (n, 3) sampled at most ``step_m`` apart, ends included."""
    pts = np.asarray(points_m, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
        raise ValueError(f"chain_samples: points must be (n, 3), got shape {pts.shape}")
    if not step_m > 0:
        raise ValueError(f"chain_samples: step_m must be > 0, got {step_m!r}")
    out = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:]):
        n = max(1, int(np.ceil(float(np.linalg.norm(b - a)) / step_m)))
        t = np.arange(1, n + 1, dtype=float)[:, None] / n
        out.append(a + t * (b - a))
    return np.vstack(out)


def clearance_m(
    points_m: np.ndarray, belt_x_m: tuple[float, float], belt_y_m: tuple[float, float], step_m: float = 0.05
) -> float:
    """The smallest horizontal distance (m) from the arm's sampled polyline to the belt's
    rectangle; 0 when a sample's footprint is over the belt (every sample counts, also one below
    the belt plane, which the belt would hide: the test errs on the safe side)."""
    s = chain_samples(points_m, step_m)
    dx = np.maximum.reduce([belt_x_m[0] - s[:, 0], s[:, 0] - belt_x_m[1], np.zeros(len(s))])
    dy = np.maximum.reduce([belt_y_m[0] - s[:, 1], s[:, 1] - belt_y_m[1], np.zeros(len(s))])
    return float(np.min(np.hypot(dx, dy)))


def arm_clear_of_belt(
    points_m: np.ndarray,
    belt_x_m: tuple[float, float],
    belt_y_m: tuple[float, float],
    link_margin_m: float,
    hand_margin_m: float,
    step_m: float = 0.05,
) -> bool:
    """True when no part of the arm hides the belt: its links (the polyline up to the wrist)
    farther than ``link_margin_m`` from the belt's rectangle, the hand (the last segment, from
    the wrist to the TCP) farther than ``hand_margin_m``."""
    pts = np.asarray(points_m, dtype=float)
    links = clearance_m(pts[:-1], belt_x_m, belt_y_m, step_m) if len(pts) > 2 else np.inf
    hand = clearance_m(pts[-2:], belt_x_m, belt_y_m, step_m)
    return bool(links > link_margin_m and hand > hand_margin_m)
