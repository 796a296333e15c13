"""Fit the novel planner's choice weights on simulated grasp outcomes (docs/planner.md).

    python docs/planner_fit.py run [--seeds 2] [--candidates 4] [--hold 5] [--force]
    python docs/planner_fit.py fit
    python docs/planner_fit.py fit-outcomes [--table RECORDS.csv]

``run``: for every object of the simulated cell, every belt area and ``--seeds`` seeds, the
object placed as :class:`~bt_grasp.drivers.sim.grasp_trial.GraspTrialRunner` places it, one
camera frame, the novel planner's ``--candidates`` best feasible candidates (its top of the
pool, not only the best) and the thesis method's grasp; each executed with the runner (the
tree's conversion, pre-shape to the planner's opening, IK and Ruckig, close, taxel check,
lift, carry, hold; the physics of docs/sim_physics.md decides). Each trial is a row of
``docs/results/planner_fit.csv``: the candidate's five terms, its outcome (held / slipped /
turned / dropped / missed / not the grasp) with slip_mm and rotation_deg. Refuses to overwrite
the table without ``--force``.

``fit``: from the table alone (reproducible, no simulation), leave one object out: the weights
fitted (:func:`bt_grasp.grasp.fit_choice_weights`) on the other objects' rows, then on every
scene of the left-out object the candidate the fitted weights rank first among the executed
ones; the success of that choice beside the hand-set prior's (the planner's own first
candidate), the thesis method's grasp, a candidate drawn at random (the mean) and the best
one could do among the executed candidates. Then the weights fitted on all rows.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("MUJOCO_GL", "osmesa")

from bt_grasp.config import CellConfig  # noqa: E402
from bt_grasp.drivers.sim.grasp_campaign import derived_seed, outcome_of  # noqa: E402
from bt_grasp.errors import PlanningError  # noqa: E402
from bt_grasp.grasp import TERM_NAMES, fit_choice_weights  # noqa: E402
from bt_grasp.vocabulary import METHOD_NOVEL, METHOD_THESIS  # noqa: E402

TABLE = Path(__file__).parent / "results" / "planner_fit.csv"
COLUMNS = (
    "object",
    "area",
    "seed",
    "candidate",  # the novel planner's rank (0: its choice) or "thesis"
    "u1",
    "v1",
    "u2",
    "v2",
    "width_px",
    "opening_px",
    *TERM_NAMES,
    "outcome",
    "success",
    "cause",
    "slip_mm",
    "rotation_deg",
    "held_s",
)


def run(args: argparse.Namespace) -> int:
    from bt_grasp.drivers.sim.grasp_trial import GraspTrialRunner, PixelContacts
    from bt_grasp.drivers.sim.objects import OBJECT_NAMES
    from bt_grasp.scene import ScenePlanner

    if TABLE.exists() and not args.force:
        print(f"{TABLE} exists: pass --force to overwrite it", file=sys.stderr)
        return 2
    cfg = CellConfig()
    wide = cfg.with_section("grasp", top_k=args.candidates)
    objects = args.objects.split(",") if args.objects else list(OBJECT_NAMES)
    rows: list[dict[str, Any]] = []
    scenes = [
        (o, a, derived_seed(args.seed, o, a, s))
        for o in objects
        for a in (1, 2, 3, 4)
        for s in range(args.seeds)
    ]
    t_start = time.monotonic()
    with GraspTrialRunner(cfg) as runner:
        novel, thesis = ScenePlanner(wide, METHOD_NOVEL), ScenePlanner(cfg, METHOD_THESIS)
        for n_scene, (obj, area, seed) in enumerate(scenes):
            runner.place(obj, area, seed)
            frame = runner.cell.camera.grab()
            if frame is None:
                continue
            plan = novel.plan(frame.image).plan
            tplan = thesis.plan(frame.image).plan
            todo: list[tuple[str, Any]] = [(str(k), g) for k, g in enumerate(plan.candidates if plan else ())]
            if tplan is not None and tplan.best is not None:
                todo.append(("thesis", tplan.best))
            for name, g in todo:
                contacts = PixelContacts(g.p1_px, g.p2_px, g.opening_px)
                trial = runner.run(obj, area, seed, contacts=contacts, hold_s=args.hold)
                out = outcome_of(trial)
                terms = (getattr(g.choice, n) for n in TERM_NAMES) if g.choice else ("",) * len(TERM_NAMES)
                rows.append(
                    dict(
                        zip(
                            COLUMNS,
                            (
                                obj,
                                area,
                                seed,
                                name,
                                *g.p1_px,
                                *g.p2_px,
                                g.width_px,
                                g.opening_px,
                                *terms,
                                out,
                                int(out == "held"),
                                trial.cause or "",
                                round(trial.slip_mm, 3),
                                round(trial.rotation_deg, 3),
                                trial.held_s,
                            ),
                        )
                    )
                )
            elapsed = time.monotonic() - t_start
            print(
                f"[{n_scene + 1}/{len(scenes)}] {obj} area {area}: "
                f"{' '.join(r['outcome'][0] for r in rows if r['seed'] == seed and r['object'] == obj)} "
                f"({elapsed:.0f} s)",
                file=sys.stderr,
            )
    TABLE.parent.mkdir(parents=True, exist_ok=True)
    with open(TABLE, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(COLUMNS))
        w.writeheader()
        w.writerows(rows)
    print(f"{len(rows)} trials written to {TABLE}")
    return 0


def _scores(rows: list[dict[str, str]], weights: tuple[float, ...]) -> np.ndarray:
    x = np.array([[float(r[n]) for n in TERM_NAMES] for r in rows])
    return x @ np.asarray(weights)


def fit(args: argparse.Namespace) -> int:
    cfg = CellConfig()
    prior = tuple(cfg.grasp.choice_weights)
    with open(TABLE, newline="") as fh:
        rows = list(csv.DictReader(fh))
    decided = [r for r in rows if r["outcome"] != "not the grasp"]
    novel_rows = [r for r in decided if r["candidate"] != "thesis"]
    counts: dict[str, int] = {}
    for r in decided:
        counts[r["outcome"]] = counts.get(r["outcome"], 0) + 1
    print(f"{len(rows)} trials, {len(decided)} decided by the grasp: {counts}")
    objects = sorted({r["object"] for r in rows})
    tally = {k: [0, 0] for k in ("fitted", "prior", "thesis", "random", "best of executed")}
    print(f"{'held-out object':20} {'scenes':>6} " + " ".join(f"{k[:7]:>7}" for k in tally))
    for held_out in objects:
        train = [r for r in novel_rows if r["object"] != held_out]
        x = np.array([[float(r[n]) for n in TERM_NAMES] for r in train])
        y = np.array([int(r["success"]) for r in train])
        try:
            weights = fit_choice_weights(x, y).weights
        except PlanningError:
            weights = prior  # one outcome only in the training rows: nothing to fit, keep the prior
            print(f"  (leaving out {held_out}: the other objects' rows have one outcome, the prior kept)")
        per = {k: [0.0, 0] for k in tally}
        scenes = sorted({(r["area"], r["seed"]) for r in rows if r["object"] == held_out})
        for area, seed in scenes:
            scene = [r for r in rows if (r["object"], r["area"], r["seed"]) == (held_out, area, seed)]
            cands = [r for r in scene if r["candidate"] != "thesis" and r["outcome"] != "not the grasp"]
            thesis = [r for r in scene if r["candidate"] == "thesis" and r["outcome"] != "not the grasp"]
            if not cands:
                continue
            ok = [int(r["success"]) for r in cands]
            fitted = cands[int(np.argmax(_scores(cands, weights)))]
            first = [r for r in cands if r["candidate"] == "0"]
            for key, value in (
                ("fitted", int(fitted["success"])),
                ("prior", int(first[0]["success"]) if first else None),
                ("thesis", int(thesis[0]["success"]) if thesis else None),
                ("random", float(np.mean(ok))),
                ("best of executed", max(ok)),
            ):
                if value is not None:
                    per[key][0] += value
                    per[key][1] += 1
        for k in tally:
            tally[k][0] += per[k][0]
            tally[k][1] += per[k][1]
        cells = " ".join(f"{per[k][0]:>4.1f}/{per[k][1]:<2}" for k in tally)
        print(f"{held_out:20} {len(scenes):>6} {cells}")
    print(
        "chosen grasp held, leave one object out: "
        + ", ".join(f"{k} {v[0] / max(v[1], 1):.3f} ({v[0]:.1f}/{v[1]})" for k, v in tally.items())
    )
    x = np.array([[float(r[n]) for n in TERM_NAMES] for r in novel_rows])
    y = np.array([int(r["success"]) for r in novel_rows])
    try:
        all_fit = fit_choice_weights(x, y)
    except PlanningError as exc:
        print(f"no fit on all rows: {exc}")
        return 0
    print(
        "weights fitted on all rows:", ", ".join(f"{n} {w:.3f}" for n, w in zip(TERM_NAMES, all_fit.weights))
    )
    print(f"log loss {all_fit.log_loss:.4f} (constant model: {all_fit.log_loss_constant:.4f}); prior {prior}")
    return 0


OUTCOMES = Path(__file__).parent / "results" / "grasp_outcomes" / "records.csv"


def fit_outcomes(args: argparse.Namespace) -> int:
    """The weights fitted on a grasp-outcome campaign's feasible grasps (docs/grasp_models.md):
    the rows the planner could have chosen, held out object by object, each scene's choice among
    its executed feasible grasps by the fitted weights beside the prior's and a random one's."""
    with open(args.table, newline="") as fh:
        rows = [
            r for r in csv.DictReader(fh) if r["outcome"] != "not the grasp" and float(r["feasible"]) == 1.0
        ]
    x = np.array([[float(r[n]) for n in TERM_NAMES] for r in rows])
    y = np.array([int(r["held"]) for r in rows])
    prior = np.asarray(CellConfig().grasp.choice_weights, dtype=float)
    print(f"{len(rows)} feasible grasps decided by the grasp: {int(y.sum())} held, {int((1 - y).sum())} not")
    tally = {k: [0.0, 0] for k in ("fitted", "prior", "random", "best of executed")}
    for held_out in sorted({r["object"] for r in rows}):
        train = np.array([r["object"] != held_out for r in rows])
        try:
            weights = np.asarray(fit_choice_weights(x[train], y[train]).weights)
        except PlanningError:
            weights = prior
        scenes: dict[str, list[int]] = {}
        for i, r in enumerate(rows):
            if r["object"] == held_out:
                scenes.setdefault(r["scene"], []).append(i)
        for idx in scenes.values():
            if len(idx) < 2:
                continue
            for key, w in (("fitted", weights), ("prior", prior)):
                tally[key][0] += y[idx[int(np.argmax(x[idx] @ w))]]
                tally[key][1] += 1
            tally["random"][0] += float(np.mean(y[idx]))
            tally["random"][1] += 1
            tally["best of executed"][0] += float(max(y[idx]))
            tally["best of executed"][1] += 1
    print(
        "chosen grasp held, leave one object out: "
        + ", ".join(f"{k} {v[0] / max(v[1], 1):.3f} ({v[0]:.1f}/{v[1]})" for k, v in tally.items())
    )
    fit_all = fit_choice_weights(x, y)
    print(
        "weights fitted on all rows:", ", ".join(f"{n} {w:.3f}" for n, w in zip(TERM_NAMES, fit_all.weights))
    )
    print(
        f"log loss {fit_all.log_loss:.4f} (constant model: {fit_all.log_loss_constant:.4f});"
        f" prior {tuple(float(w) for w in prior)}"
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="execute the candidates in the simulated cell, write the table")
    r.add_argument("--seeds", type=int, default=2, help="seeds per object and area")
    r.add_argument("--candidates", type=int, default=4, help="novel candidates executed per scene")
    r.add_argument("--hold", type=float, default=5.0, help="hold time of a trial, s")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--objects", default="", help="comma-separated (default: every object)")
    r.add_argument("--force", action="store_true", help="overwrite the table")
    r.set_defaults(func=run)
    f = sub.add_parser("fit", help="fit and evaluate on the table (leave one object out)")
    f.set_defaults(func=fit)
    o = sub.add_parser("fit-outcomes", help="fit on a grasp-outcome campaign's feasible grasps")
    o.add_argument("--table", default=str(OUTCOMES), help="bt-grasp sim outcomes records")
    o.set_defaults(func=fit_outcomes)
    args = p.parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
