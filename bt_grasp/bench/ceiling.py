"""``python -m bt_grasp.bench ceiling``: how far the novel planner's choice can go on the silhouettes.

The silhouettes benchmark (:mod:`.silhouettes`) scores the planner's choice. When the choice
misses, is it the weights, the terms or the candidates? Here every pair of each scene's target
within the friction cone is swept (not only the planner's pool), the feasible ones kept with
their five terms (docs/planner.md#the-choice), and each judged by the rectangle metric. Printed
per split (dev, held-out):

* ``feasible``: scenes where some feasible pair is correct (what any choice among the feasible
  pairs could reach);
* ``planner``: the planner's own choice (its pool of ``choice_pool`` pairs);
* ``every pair``: the best pair by the planner's weights among all feasible pairs (no pool);
* ``best weights``: the best share that any weights reach, over every weighting of the five
  terms in steps of ``--step`` (non-negative, summing to 1), the weights found on that very
  split. On held-out glyphs this is an oracle, not a fit: nothing here changes the planner.
  It says how much a reweighting of these five terms could ever give.

The dev split's best weights are also scored on the held-out split: what a reweighting chosen on
the dev glyphs would give on the others.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from itertools import combinations

import numpy as np

from bt_grasp.config import CellConfig, GraspConfig
from bt_grasp.errors import BtGraspError, InputError
from bt_grasp.grasp.choice import TERM_NAMES, choice_score
from bt_grasp.grasp.novel import novel_pairs, swept_terms
from bt_grasp.perception import detect
from bt_grasp.rectangle_metric import GraspRectangle, is_correct
from bt_grasp.scene import plan_object
from bt_grasp.vocabulary import METHOD_NOVEL

from .silhouettes import (
    OPENING_MARGIN_PX,
    SPLITS,
    Scene,
    add_scene_arguments,
    build_scenes,
    bundled_sections,
    check_scene_arguments,
    planned_rectangle,
)


@dataclass(frozen=True)
class SceneTerms:
    """One scene's feasible pairs: their terms and whether the rectangle metric accepts each."""

    split: str
    terms: np.ndarray  # (K, 5), columns in TERM_NAMES order
    correct: np.ndarray  # (K,) bool
    planner_correct: bool  # the planner's own choice


def scene_terms(scene: Scene, cfg: CellConfig) -> SceneTerms:
    """Every pair of the scene's target within the friction cone, swept; the feasible ones kept."""
    perception = detect(scene.image, cfg.perception)
    target = perception.target()
    empty = SceneTerms(scene.split, np.zeros((0, len(TERM_NAMES))), np.zeros(0, bool), False)
    if target is None:
        return empty
    g = cfg.grasp
    plan = plan_object(target, perception, cfg, METHOD_NOVEL)
    planner_ok = plan.best is not None and is_correct(
        planned_rectangle(plan.best, g.pad_length_px), scene.annotated
    )
    pairs = novel_pairs(target, g)
    n = len(pairs.table.d_px)
    if n == 0:
        return SceneTerms(scene.split, empty.terms, empty.correct, planner_ok)
    feasible, terms, _ = swept_terms(pairs, np.arange(n), perception.occupancy_box, g)
    keep = np.flatnonzero(feasible)
    t = pairs.table
    p1 = t.points.take(t.i.take(keep), axis=0)
    p2 = t.points.take(t.j.take(keep), axis=0)
    correct = np.array([_pair_correct(a, b, g, scene) for a, b in zip(p1, p2)], dtype=bool)
    return SceneTerms(scene.split, terms[keep], correct, planner_ok)


def _pair_correct(p1: np.ndarray, p2: np.ndarray, g: GraspConfig, scene: Scene) -> bool:
    d = p2 - p1
    c = (p1 + p2) / 2.0
    rect = GraspRectangle(
        (float(c[0]), float(c[1])),
        math.atan2(d[1], d[0]),
        float(np.hypot(d[0], d[1])) + 2 * OPENING_MARGIN_PX,
        g.pad_length_px,
    )
    return is_correct(rect, scene.annotated)


def weight_grid(step: float) -> np.ndarray:
    """Every weighting of the five terms in steps of ``step``: (N, 5), each row summing to 1."""
    parts = round(1.0 / step) if step > 0 else 0
    if parts < 1 or abs(parts * step - 1.0) > 1e-9:
        raise InputError(f"--step: must divide 1 into whole steps (0.1, 0.05, ...), got {step:g}")
    k = len(TERM_NAMES)
    rows = []
    # Stars and bars: the positions of k - 1 bars among parts + k - 1 slots.
    for bars in combinations(range(parts + k - 1), k - 1):
        edges = (-1, *bars, parts + k - 1)
        rows.append([edges[c + 1] - edges[c] - 1 for c in range(k)])
    return np.array(rows, dtype=np.float64) / parts


def shares_correct(scenes: list[SceneTerms], weights: np.ndarray) -> np.ndarray:
    """For each weighting (row of ``weights``), the share of ``scenes`` whose best-scored
    feasible pair is correct (ties to the pair found first); a scene without one misses."""
    hits = np.zeros(len(weights))
    for s in scenes:
        if len(s.terms):
            best = np.argmax(s.terms @ weights.T, axis=0)  # (N,)
            hits += s.correct[best]
    return hits / max(len(scenes), 1)


def ceiling(scenes: list[SceneTerms], prior: tuple[float, ...], step: float) -> dict:
    grid = weight_grid(step)
    out: dict = {"step": step, "splits": {}}
    dev_best = None
    for split in SPLITS:
        part = [s for s in scenes if s.split == split]
        shares = shares_correct(part, grid)
        k = int(np.argmax(shares))
        prior_hits = sum(
            bool(s.correct[int(np.argmax(choice_score(s.terms, prior)))]) for s in part if len(s.terms)
        )
        out["splits"][split] = {
            "scenes": len(part),
            "feasible": sum(bool(s.correct.any()) for s in part) / max(len(part), 1),
            "planner": sum(s.planner_correct for s in part) / max(len(part), 1),
            "every_pair": prior_hits / max(len(part), 1),
            "best_weights": dict(zip(TERM_NAMES, grid[k].tolist())),
            "best_share": float(shares[k]),
        }
        if split == "dev":
            dev_best = grid[k : k + 1]
    if dev_best is not None:
        held = [s for s in scenes if s.split == "held-out"]
        out["dev_best_on_held_out"] = float(shares_correct(held, dev_best)[0])
    return out


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "ceiling", help="how far a reweighting of the novel planner's terms could go (silhouettes)"
    )
    add_scene_arguments(p)
    p.add_argument("--step", type=float, default=0.1, help="step of the weight grid (default 0.1)")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        check_scene_arguments(args)
        weight_grid(args.step)  # a bad step is refused before the scenes are built
        cfg = CellConfig()
        scenes = build_scenes(bundled_sections(), args.poses, args.seed, cfg)
        tables = []
        for i, s in enumerate(scenes):
            tables.append(scene_terms(s, cfg))
            if not args.json and sys.stderr.isatty():
                print(f"\r{i + 1}/{len(scenes)} scenes swept", end="", file=sys.stderr, flush=True)
        result = ceiling(tables, cfg.grasp.choice_weights, args.step)
    except BtGraspError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not args.json and sys.stderr.isatty():
        print(file=sys.stderr)
    result.update(poses=args.poses, seed=args.seed, prior=list(cfg.grasp.choice_weights))
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(
        f"{len(tables)} silhouette scenes (seed {args.seed}, {args.poses} poses): the novel planner's "
        f"choice against what its five terms could give (weights {tuple(cfg.grasp.choice_weights)})"
    )
    print(
        f"{'split':10}{'scenes':>7}{'feasible':>10}{'planner':>9}{'every pair':>12}{'best weights':>14}"
        "  found at"
    )
    for split, v in result["splits"].items():
        w = ", ".join(f"{n} {x:.2f}" for n, x in v["best_weights"].items())
        print(
            f"{split:10}{v['scenes']:7d}{100 * v['feasible']:9.1f}%{100 * v['planner']:8.1f}%"
            f"{100 * v['every_pair']:11.1f}%{100 * v['best_share']:13.1f}%  {w}"
        )
    if "dev_best_on_held_out" in result:
        share = 100 * result["dev_best_on_held_out"]
        print(f"the dev split's best weights on the held-out split: {share:.1f}%")
    return 0
