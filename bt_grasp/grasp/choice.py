"""The novel planner's choice: what makes a two-finger grasp hold, and its weights (docs/planner.md).

Five terms of a feasible pair, each in [0, 1], weighed by ``grasp.choice_weights``:

* ``balance``: the object hangs from the closing line; gravity's torque about that line grows
  with the line's distance from the material's centre of mass, and the pads' friction must
  resist it. 1 through the centre of mass, 0 at ``r_max`` (the outer contour's largest
  distance from its mean) or beyond.
* ``alignment``: the worse contact's normal against the closing line, 1 when both push straight
  into the surface, 0 at the friction cone's edge.
* ``contact``: the worse pad's share of its width flat on material (:mod:`.footprint`).
* ``margin``: the worse of the width's room above ``min_width_px`` and the opening's room
  below ``max_width_px``, over a tenth of the range (1 from there on).
* ``clearance``: the worse finger's free room beyond its box (:mod:`.footprint`).

:func:`fit_choice_weights` fits the weights on a table of (terms, outcome) rows, the outcomes of
grasps executed in the simulated cell: a logistic model of success with non-negative
coefficients, the coefficients normalised to sum to 1 (the score is then a monotone stand-in
for the predicted success among pairs of one object). ``docs/planner_fit.py`` collects the rows
and writes the fitted weights.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bt_grasp.config import GraspConfig
from bt_grasp.errors import PlanningError

TERM_NAMES = ("balance", "alignment", "contact", "margin", "clearance")
MARGIN_SHARE = 0.1  # of the width range, where the margin term reaches 1


def closing_line_arm(p1: np.ndarray, p2: np.ndarray, com: tuple[float, float]) -> np.ndarray:
    """The distance of the centre of mass from each closing line p1 -> p2 (px): gravity's lever."""
    e = p2 - p1
    d = np.hypot(e[:, 0], e[:, 1])
    return np.abs(e[:, 0] * (com[1] - p1[:, 1]) - e[:, 1] * (com[0] - p1[:, 0])) / d


def balance_term(p1: np.ndarray, p2: np.ndarray, com: tuple[float, float], r_max_px: float) -> np.ndarray:
    """1 - (distance of the centre of mass from the closing line) / r_max, clipped to [0, 1]."""
    return np.clip(1.0 - closing_line_arm(p1, p2, com) / r_max_px, 0.0, 1.0)


def alignment_cos_min(cfg: GraspConfig) -> float:
    """The cosine at the friction cone's edge, where the alignment term is 0."""
    return math.cos(cfg.friction_cone_deg * math.pi / 180.0)


def alignment_term(cos1: np.ndarray, cos2: np.ndarray, cfg: GraspConfig) -> np.ndarray:
    cos_min = alignment_cos_min(cfg)
    if cos_min >= 1.0:
        return np.ones_like(cos1)
    return np.clip((np.minimum(cos1, cos2) - cos_min) / (1.0 - cos_min), 0.0, 1.0)


def margin_term(d_px: np.ndarray, opening_px: np.ndarray, cfg: GraspConfig) -> np.ndarray:
    scale = MARGIN_SHARE * (cfg.max_width_px - cfg.min_width_px)
    room = np.minimum(d_px - cfg.min_width_px, cfg.max_width_px - opening_px)
    return np.clip(room / scale, 0.0, 1.0)


def choice_score(terms: np.ndarray, weights: Sequence[float]) -> np.ndarray:
    """The weighted sum of (N, 5) terms (columns in :data:`TERM_NAMES` order), term by term.

    Summed left to right, ``((t0 w0 + t1 w1) + t2 w2) + ...``, as the C kernel does: not
    ``terms @ weights``, whose BLAS kernel sums in an order that depends on the CPU and even
    on N (the same pair could score a bit differently in another batch or on another machine).
    """
    t = np.asarray(terms, dtype=np.float64)
    score = t[:, 0] * float(weights[0])
    for c in range(1, t.shape[1]):
        score = score + t[:, c] * float(weights[c])
    return score


@dataclass(frozen=True)
class ChoiceFit:
    """Fitted weights (sum 1) and how well the logistic model separates the outcomes."""

    weights: tuple[float, ...]
    coefficients: tuple[float, ...]  # the logistic model's, before normalising
    intercept: float
    rows: int
    successes: int
    log_loss: float  # of the fitted model on the rows
    log_loss_constant: float  # of the constant model (the success rate): the baseline


def fit_choice_weights(terms: np.ndarray, success: np.ndarray, l2: float = 1e-3) -> ChoiceFit:
    """Fit the choice weights on (N, 5) terms and N outcomes (1 success, 0 failure).

    Minimises the mean logistic loss plus ``l2`` times the squared coefficients, the
    coefficients bounded below by 0 (a term that makes a grasp hold can only help), with
    SciPy's L-BFGS-B. Refuses a table without both outcomes: the weights would be arbitrary.
    """
    from scipy.optimize import minimize

    x = np.asarray(terms, dtype=np.float64)
    y = np.asarray(success, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != len(TERM_NAMES) or len(x) != len(y):
        raise PlanningError(f"choice fit: expected (N, {len(TERM_NAMES)}) terms and N outcomes")
    n_ok = int(y.sum())
    if n_ok == 0 or n_ok == len(y):
        raise PlanningError(f"choice fit: {len(y)} rows, {n_ok} successes: both outcomes are needed")

    def loss(theta: np.ndarray) -> tuple[float, np.ndarray]:
        z = x @ theta[:-1] + theta[-1]
        p = 1.0 / (1.0 + np.exp(-z))
        ll = np.logaddexp(0.0, z) - y * z
        g = p - y
        grad = np.concatenate([x.T @ g / len(y) + 2 * l2 * theta[:-1], [g.mean()]])
        return float(ll.mean() + l2 * theta[:-1] @ theta[:-1]), grad

    bounds = [(0.0, None)] * x.shape[1] + [(None, None)]
    res = minimize(loss, np.zeros(x.shape[1] + 1), jac=True, method="L-BFGS-B", bounds=bounds)
    coef = res.x[:-1]
    total = float(coef.sum())
    weights = coef / total if total > 0 else np.full(len(coef), 1.0 / len(coef))
    rate = n_ok / len(y)
    const = -(rate * math.log(rate) + (1 - rate) * math.log(1 - rate))
    z = x @ coef + res.x[-1]
    return ChoiceFit(
        weights=tuple(float(w) for w in weights),
        coefficients=tuple(float(c) for c in coef),
        intercept=float(res.x[-1]),
        rows=len(y),
        successes=n_ok,
        log_loss=float((np.logaddexp(0.0, z) - y * z).mean()),
        log_loss_constant=const,
    )
