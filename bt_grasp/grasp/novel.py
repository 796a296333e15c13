"""The novel planner (``--method novel``, the default): the physical choice among feasible pairs.

docs/planner.md. The candidates are the thesis's search's pairs (:mod:`.search`), widened for
objects with holes, and the choice among them is by what makes a two-finger grasp hold
(:mod:`.choice`) instead of the thesis's score:

1. **Pairs.** Every pair of the thesis's search within the friction cone, counted once however
   many rotations found it. An object with holes gets both kinds: one point on the outer
   contour and one on any hole (a finger in the hole, the thesis's double-contour search), and
   both on the outer contour (the whole object gripped from outside).
2. **Feasibility.** The pads swept onto the surface as a flat pad meets it (:mod:`.footprint`):
   room for each finger beyond its real first touch, of this object or a neighbour; and the
   commanded opening (the contacts' distance plus each finger's wait beyond its contact) within
   the gripper's widest, ``max_width_px``.
3. **Choice.** The feasible pairs best first by the weighted terms, each distinct from every
   better one taken (:func:`.candidates.distinct`), up to ``top_k``.

The sweep is the costly step, so the walk is a branch and bound over a pool: each pair's score
is bounded above by its cheap terms (the pads' terms at 1, the opening at its least); the
``choice_pool`` pairs of best bound are the pool, swept in batches best bound first, and a
pair is taken only once no unswept pair of the pool can beat it. The result is the plain
best-first walk over the pool (tests/test_grasp_novel.py checks it); a pair outside the pool
has a worse balance, alignment or margin than all of the pool's. When nothing in the pool is
feasible the walk goes on beyond it, batch by batch, so an object that has a feasible pair
always gets a grasp.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from bt_grasp.config import GraspConfig
from bt_grasp.datatypes import Grasp, GraspPlan
from bt_grasp.grasp import kernel
from bt_grasp.grasp.candidates import distinct, table_grasps
from bt_grasp.grasp.choice import (
    MARGIN_SHARE,
    alignment_cos_min,
    alignment_term,
    balance_term,
    choice_score,
    margin_term,
)
from bt_grasp.grasp.feasibility import check_occupancy, pad_axes
from bt_grasp.grasp.footprint import sweep_axis, sweep_inputs, sweep_pads
from bt_grasp.grasp.search import PairTable, compiled_search_inputs, compiled_table, search_table
from bt_grasp.grasp.terms import DEG_TO_RAD, centre_of_mass, centre_radius, kind_weights
from bt_grasp.perception import DetectedObject, Occupancy
from bt_grasp.vocabulary import METHOD_NOVEL

_FIRST_BATCH = 8  # pairs swept in the walk's first round (doubling after)
_NOVEL_COLUMNS = 15  # the kernel's novel_pairs columns: the search's 12, balance, alignment, bound


@dataclasses.dataclass(frozen=True)
class NovelPairs:
    """The distinct pairs within the friction cone, with the cheap terms, in search order."""

    table: PairTable  # points, normals, ... of the object; i, j, d_px, ... of the pairs
    cos1: np.ndarray
    cos2: np.ndarray
    balance: np.ndarray
    alignment: np.ndarray


def _with_pair_columns(table: PairTable, f: Callable[[str], np.ndarray]) -> PairTable:
    """The table with every per-pair column replaced by ``f(name)``."""
    return dataclasses.replace(
        table,
        i=f("i"),
        j=f("j"),
        rotation_deg=f("rotation_deg"),
        d_px=f("d_px"),
        slope=f("slope"),
        centre=f("centre"),
        width=f("width"),
        score=f("score"),
        eu_px=f("eu_px"),
        ev_px=f("ev_px"),
    )


def novel_pairs(obj: DetectedObject, cfg: GraspConfig) -> NovelPairs:
    """Step 1 of the module docstring, with the terms that need no sweep."""
    return _pairs_and_bounds(obj, cfg)[0]


def _pairs_and_bounds(obj: DetectedObject, cfg: GraspConfig) -> tuple[NovelPairs, np.ndarray]:
    """:func:`novel_pairs` and each pair's bound (:func:`_bounds`), in the kernel when built."""
    if kernel.KERNEL is not None:
        return _novel_pairs_compiled(obj, cfg)
    pairs = _novel_pairs_numpy(obj, cfg)
    return pairs, _bounds(pairs, cfg)


def facing_pairs(
    obj: DetectedObject, cfg: GraspConfig, cos_min: float
) -> tuple[PairTable, np.ndarray, np.ndarray]:
    """The search's pairs within ``cos_min`` and their contact cosines: for an object with
    holes both kinds of pairs, each pair once (its first find, in search order)."""
    table, cos1, cos2 = search_table(obj, cfg, cos_min)
    assert cos1 is not None and cos2 is not None  # search_table gives them with cos_min
    if obj.holes_px:
        # The other kind of pairs: both points on the outer contour (kind "single" with holes
        # is the search's outer-outer mode) or, for an object perception called single, one
        # on a hole.
        other = dataclasses.replace(obj, kind="single" if obj.kind == "double" else "double")
        t2, c1b, c2b = search_table(other, cfg, cos_min)
        assert c1b is not None and c2b is not None
        first_kind = table
        table = _with_pair_columns(
            first_kind, lambda c: np.concatenate([getattr(first_kind, c), getattr(t2, c)])
        )
        cos1, cos2 = np.concatenate([cos1, c1b]), np.concatenate([cos2, c2b])
    # A pair found at several rotations counts once (its first find: the search order).
    key = table.i * len(table.points) + table.j
    _, first = np.unique(key, return_index=True)
    first.sort()
    found = table
    table = _with_pair_columns(found, lambda c: getattr(found, c).take(first))
    return table, cos1.take(first), cos2.take(first)


def _novel_pairs_numpy(obj: DetectedObject, cfg: GraspConfig) -> NovelPairs:
    table, cos1, cos2 = facing_pairs(obj, cfg, math.cos(cfg.friction_cone_deg * DEG_TO_RAD))
    com = centre_of_mass(obj.outer_px, tuple(obj.holes_px))
    outer = table.points[: len(np.asarray(obj.outer_px).reshape(-1, 2))]
    mean, r_max = centre_radius(outer)
    p1 = table.points.take(table.i, axis=0)
    p2 = table.points.take(table.j, axis=0)
    balance = balance_term(p1, p2, com if com is not None else mean, r_max)
    return NovelPairs(table, cos1, cos2, balance, alignment_term(cos1, cos2, cfg))


def _novel_pairs_compiled(obj: DetectedObject, cfg: GraspConfig) -> tuple[NovelPairs, np.ndarray]:
    """:func:`_novel_pairs_numpy` and :func:`_bounds` in one kernel call (``novel_pairs``).

    One search gives both kinds of pairs of an object with holes (the two searches differ
    only in which pairs of contours they keep), each pair once, in the same order; the
    balance, alignment and bound are computed there as the NumPy code does (the same doubles).
    The search's outer-contour mean and radius are :func:`centre_radius`'s of the outer contour.
    """
    cos_min = math.cos(cfg.friction_cone_deg * DEG_TO_RAD)
    arrays, params, rot, mean = compiled_search_inputs(obj, cfg, cos_min)
    com = centre_of_mass(obj.outer_px, tuple(obj.holes_px))
    com_u, com_v = com if com is not None else mean
    other_kind = "single" if obj.kind == "double" else "double"
    novel_params = (
        int(bool(obj.holes_px)),
        *kind_weights(other_kind, cfg),
        com_u,
        com_v,
        alignment_cos_min(cfg),
        2.0 * cfg.pad_clearance_px,
        MARGIN_SHARE * (cfg.max_width_px - cfg.min_width_px),
        *(float(w) for w in cfg.choice_weights),
    )
    buf, n, rows_total, rows_skipped = kernel.compiled().novel_pairs(*arrays, params, novel_params)
    table, cols = compiled_table(arrays, rot, buf, n, _NOVEL_COLUMNS, rows_total, rows_skipped)
    return NovelPairs(table, cols[10], cols[11], cols[12], cols[13]), cols[14]


def swept_terms(pairs: NovelPairs, idx: np.ndarray, occupancy: np.ndarray | Occupancy, cfg: GraspConfig):
    """(feasible, terms (K, 5), opening_px) of the pairs idx: steps 2 and 3's exact terms."""
    t = pairs.table
    p1 = t.points.take(t.i.take(idx), axis=0)
    p2 = t.points.take(t.j.take(idx), axis=0)
    d = t.d_px.take(idx)
    e = (p2 - p1) / d[:, None]
    fp = sweep_pads(np.concatenate([p1, p2]), np.concatenate([-e, e]), occupancy, cfg)
    k = len(idx)
    wait = fp.touch_px + cfg.pad_clearance_px
    opening = d + wait[:k] + wait[k:]
    feasible = fp.free[:k] & fp.free[k:] & (opening <= cfg.max_width_px)
    terms = np.stack(
        [
            pairs.balance.take(idx),
            pairs.alignment.take(idx),
            np.minimum(fp.contact[:k], fp.contact[k:]),
            margin_term(d, opening, cfg),
            np.minimum(fp.clearance[:k], fp.clearance[k:]),
        ],
        axis=1,
    )
    return feasible, terms, opening


def _bounds(pairs: NovelPairs, cfg: GraspConfig) -> np.ndarray:
    """Each pair's score with the pads' terms at 1 and the least opening (no touch)."""
    d = pairs.table.d_px
    ones = np.ones_like(d)
    terms = np.stack(
        [pairs.balance, pairs.alignment, ones, margin_term(d, d + 2.0 * cfg.pad_clearance_px, cfg), ones],
        axis=1,
    )
    return choice_score(terms, cfg.choice_weights)


def _grasps(pairs: NovelPairs, chosen: Chosen) -> tuple[Grasp, ...]:
    """The Grasps of the chosen pairs."""
    idx = np.array([c[0] for c in chosen], dtype=np.intp)
    scores, terms, openings = [c[1] for c in chosen], [c[2] for c in chosen], [c[3] for c in chosen]
    return table_grasps(pairs.table, idx, METHOD_NOVEL, scores, openings, terms)


def plan_grasp_novel(obj: DetectedObject, occupancy: np.ndarray | Occupancy, cfg: GraspConfig) -> GraspPlan:
    """The novel planner's grasps of ``obj``: up to ``top_k`` feasible pairs, best first.

    ``occupancy`` as for :func:`.candidates.plan_grasp` (every object's pixels: the fingers'
    room is judged against the neighbours too).
    """
    check_occupancy(occupancy)
    pairs, bound = _pairs_and_bounds(obj, cfg)
    n = len(bound)
    if n == 0:
        return GraspPlan(best=None, candidates=(), reason=_why_none(obj, cfg, 0, 0))
    t = pairs.table
    angles = np.arctan2(t.ev_px, t.eu_px)
    if kernel.KERNEL is not None:
        chosen, n_feasible = _walk_compiled(pairs, bound, angles, occupancy, cfg)
    else:
        order = np.argsort(-bound, kind="stable")
        chosen, n_feasible = _walk_numpy(pairs, bound, order, angles, occupancy, cfg)
    if not chosen:
        return GraspPlan(best=None, candidates=(), reason=_why_none(obj, cfg, n, n_feasible))
    grasps = _grasps(pairs, chosen)
    return GraspPlan(best=grasps[0], candidates=grasps, reason="")


Chosen = list[tuple[int, float, tuple[float, ...], float]]  # (pair, score, 5 terms, opening_px)


def _walk_numpy(
    pairs: NovelPairs,
    bound: np.ndarray,
    order: np.ndarray,
    angles: np.ndarray,
    occupancy: np.ndarray | Occupancy,
    cfg: GraspConfig,
) -> tuple[Chosen, int]:
    """The walk of the module docstring: (chosen pairs best first, feasible pairs swept)."""
    n = len(order)
    t = pairs.table
    mids = (t.points.take(t.i, axis=0) + t.points.take(t.j, axis=0)) / 2.0
    swept = 0
    batch = _FIRST_BATCH
    ready: list[tuple[float, int, tuple[float, ...], float]] = []  # feasible swept pairs: (-score, k, ...)
    chosen: Chosen = []
    n_feasible = 0
    while swept < n and len(chosen) < cfg.top_k:
        idx = order[swept : min(swept + batch, n if swept >= cfg.choice_pool else cfg.choice_pool)]
        swept += len(idx)
        batch *= 2
        feasible, terms, opening = swept_terms(pairs, idx, occupancy, cfg)
        scores = choice_score(terms, cfg.choice_weights)
        for x in np.flatnonzero(feasible).tolist():
            ready.append((-float(scores[x]), int(idx[x]), tuple(terms[x].tolist()), float(opening[x])))
        n_feasible += int(feasible.sum())
        ready.sort(key=lambda r: (r[0], r[1]))
        # Beyond the pool (or at the end) every swept pair is final; within it, only those
        # no unswept pair of the pool can beat.
        cap = -math.inf if swept >= min(n, cfg.choice_pool) else float(bound[order[swept]])
        while ready and -ready[0][0] >= cap and len(chosen) < cfg.top_k:
            neg, k, tk, op = ready.pop(0)
            if chosen:
                taken = np.array([c[0] for c in chosen])
                if not distinct(mids[k], angles[k], mids[taken], angles[taken], cfg).all():
                    continue
            chosen.append((k, -neg, tk, op))
        if chosen and swept >= cfg.choice_pool:
            break  # the pool gave grasps: the pairs beyond it are not looked at
    return chosen, n_feasible


def _walk_compiled(
    pairs: NovelPairs,
    bound: np.ndarray,
    angles: np.ndarray,
    occupancy: np.ndarray | Occupancy,
    cfg: GraspConfig,
) -> tuple[Chosen, int]:
    """:func:`_walk_numpy` by the C kernel (``choose``): the same pairs, the same doubles.

    The kernel takes the pairs in ``np.argsort(-bound, kind="stable")`` order from a heap, as
    far as the walk goes (usually the pool, a few dozen of hundreds).
    """
    t = pairs.table
    box, sweep_params = sweep_inputs(occupancy, cfg)
    buf, ks, n_feasible = kernel.compiled().choose(
        bound,
        t.i,
        t.j,
        t.points,
        t.d_px,
        pairs.balance,
        pairs.alignment,
        angles,
        box,
        sweep_axis(cfg),
        pad_axes(cfg.pad_depth_px, cfg.pad_length_px)[1],
        np.asarray(cfg.choice_weights, dtype=np.float64),
        sweep_params,
        (
            cfg.top_k,
            cfg.choice_pool,
            _FIRST_BATCH,
            float(cfg.min_width_px),
            float(cfg.max_width_px),
            MARGIN_SHARE * (cfg.max_width_px - cfg.min_width_px),
            cfg.distinct_center_px * cfg.distinct_center_px,
            cfg.distinct_angle_deg * DEG_TO_RAD,
        ),
    )
    cols = np.frombuffer(buf, np.float64).reshape(len(ks), 7).tolist()
    return [(k, c[0], tuple(c[1:6]), c[6]) for k, c in zip(ks, cols)], n_feasible


def _why_none(obj: DetectedObject, cfg: GraspConfig, n_pairs: int, n_feasible: int) -> str:
    if n_pairs == 0:
        return (
            f"no pair of contour points {cfg.min_width_px:g}-{cfg.max_width_px:g} px apart on one row "
            f"within the {cfg.friction_cone_deg:g} deg friction cone in {cfg.rotations} rotations: "
            f"the object is too large or too small for the gripper"
        )
    return (
        f"none of {n_pairs} pairs within the friction cone is feasible: a finger has no room beyond "
        f"its pad's first touch (this object or a neighbour) or the opening exceeds "
        f"{cfg.max_width_px:g} px"
    )
