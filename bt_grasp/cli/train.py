"""``bt-grasp train RECORDS.csv [RECORDS.csv ...] [--out MODEL] [--seed S] [--split grouped|thesis]
[--json]``: fit the grasp-stability model (several records files are read in order as one set).

The thesis's procedure (4.4.2): GridSearchCV over the [stability] grid, refit with the best
parameters, metrics of the success class on the held-out part. Exact duplicates are dropped
first; ``--split grouped`` (the default) keeps each object's attempts at one area of one file on
one side (bt_grasp.stability_evaluation), ``--split thesis`` is the thesis's seeded stratified
70/30 random split. The metrics are printed beside the baselines "always success" and the best
single-feature threshold on the same test part. Writes the model file (features, versions,
metrics inside) and, beside it, the plot_tree picture (thesis figure 38) as MODEL with the
suffix ``.png``.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from bt_grasp.cli import arguments
from bt_grasp.config import load_config
from bt_grasp.config.checks import CELL_EXTENT_M
from bt_grasp.errors import InputError
from bt_grasp.outputs import Output, add_force_argument, check_outputs, save_figure_atomic

DEFAULT_MODEL_NAME = "stability_model.btgs"
# Figure size of the tree picture (inches): a depth-4 tree stays readable at 150 dpi.
TREE_FIGURE_SIZE_IN = (16.0, 8.0)
TREE_FIGURE_DPI = 150


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train",
        help="train the grasp-stability decision tree on outcome records",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument(
        "records",
        metavar="RECORDS.csv",
        nargs="+",
        help="outcome records (bt-grasp run/experiment); several are joined in order",
    )
    p.add_argument(
        "--out",
        metavar="MODEL",
        default=None,
        help=f"model file to write (default: {DEFAULT_MODEL_NAME} beside RECORDS.csv)",
    )
    arguments.add_seed_argument(p, "seed of the split, folds and tree")
    p.add_argument(
        "--config",
        metavar="CELL.toml",
        default=None,
        help="cell config ([stability] holds the grid); default: the thesis's values",
    )
    p.add_argument(
        "--split",
        choices=("grouped", "thesis"),
        default="grouped",
        help="grouped: no object-at-an-area of a file on both sides (default);"
        " thesis: the thesis's random 70/30 split",
    )
    p.add_argument(
        "--model",
        choices=("gate", "geometry", "tactile"),
        default="gate",
        help="gate: the thesis's pre-grasp gate on (x, y, oz), from run/experiment records (default);"
        " geometry / tactile: the grasp models, from bt-grasp sim outcomes records",
    )
    p.add_argument("--json", action="store_true", help="print the evaluation as one JSON object")
    add_force_argument(p)
    p.set_defaults(func=run)


def tree_picture_path(model_path: Path) -> Path:
    return model_path.with_suffix(".png")


def calibration_picture_path(model_path: Path) -> Path:
    return model_path.with_suffix(".calibration.png")


def write_tree_picture(
    model, path: Path, title: str = "", feature_names: tuple[str, ...] | None = None
) -> None:
    """sklearn.tree.plot_tree of the model's tree (thesis figure 38), with matplotlib Agg."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sklearn.tree import plot_tree

    from bt_grasp.stability import FAILURE, FEATURES, SUCCESS

    names = {FAILURE: "failure", SUCCESS: "success"}
    # The gate's model (the gate's features), or a grasp model fitted in this process.
    estimator = model.estimator if feature_names is None else model.estimator_
    fig, ax = plt.subplots(figsize=TREE_FIGURE_SIZE_IN)
    try:
        plot_tree(
            estimator,
            feature_names=list(FEATURES if feature_names is None else feature_names),
            class_names=[names[int(c)] for c in estimator.classes_],
            filled=True,
            rounded=True,
            impurity=True,
            proportion=False,
            ax=ax,
        )
        if title:
            ax.set_title(title)
        save_figure_atomic(fig, path, "tree picture", dpi=TREE_FIGURE_DPI, bbox_inches="tight")
    finally:
        plt.close(fig)


# A record's grasp lies in the cell (metres, base frame) and its Oz is pi + psi, psi in
# [-pi/2, pi/2) (docs/method.md, "Gripper yaw"); the check leaves room. NaN is "no grasp" and
# is dropped later; beyond these a value was not measured by a cell (1e308 overflows the
# tree's float32 features).
FEATURE_BOUNDS = {"calc_x": CELL_EXTENT_M, "calc_y": CELL_EXTENT_M, "calc_oz": 2 * math.pi}


def _checked_features(path: Path, records: list) -> list:
    for line, r in enumerate(records, start=2):  # line 1 is the header; one row per line
        for name, bound in FEATURE_BOUNDS.items():
            v = getattr(r, name)
            if not math.isnan(v) and not abs(v) <= bound:
                raise InputError(f"{path}: line {line}: {name} {v!r} lies outside [-{bound:g}, {bound:g}]")
    return records


def _line(name: str, m: dict[str, float]) -> str:
    return (
        f"{name}: accuracy {m['accuracy']:.4f}  balanced {m['balanced_accuracy']:.4f}"
        f"  precision {m['precision']:.4f}  recall {m['recall']:.4f}  F1 {m['f1']:.4f}"
    )


def write_calibration_picture(calibration: dict[str, list[float]], path: Path, title: str) -> None:
    """Predicted P(held) against the share held on the test part, per bin (the diagonal: calibrated)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.0, 5.0))
    try:
        ax.plot([0, 1], [0, 1], color="0.6", linestyle="--", label="calibrated")
        ax.plot(calibration["predicted"], calibration["observed"], marker="o", label="model (test scenes)")
        for x, y, n in zip(calibration["predicted"], calibration["observed"], calibration["count"]):
            ax.annotate(f"{int(n)}", (x, y), textcoords="offset points", xytext=(6, -12), fontsize=8)
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.set_xlabel("predicted P(held)")
        ax.set_ylabel("share held")
        ax.set_title(title, fontsize=9)
        ax.legend(loc="upper left")
        save_figure_atomic(fig, path, "calibration picture", dpi=120, bbox_inches="tight")
    finally:
        plt.close(fig)


def run_grasp_model(args: argparse.Namespace) -> int:
    """``--model geometry|tactile``: bt_grasp.grasp_models on grasp-outcome records."""
    import json

    from bt_grasp.grasp_models import evaluate_grasp_model, outcome_rows, read_outcome_records

    if args.split != "grouped":
        raise InputError("--split thesis is the gate's procedure; the grasp models split by scene only")
    cell = load_config(args.config)
    paths = [Path(p) for p in args.records]
    per_file = [read_outcome_records(p) for p in paths]
    out = Path(args.out) if args.out else paths[0].with_name(f"{args.model}_model.btgs")
    if out.suffix == ".png":
        raise InputError(f"--out {out}: the model file cannot be a .png (the tree picture goes there)")
    pictures = (tree_picture_path(out), calibration_picture_path(out))
    check_outputs(
        [
            Output(out, "--out"),
            Output(pictures[0], "tree picture"),
            Output(pictures[1], "calibration picture"),
        ],
        [*(("RECORDS.csv", p) for p in paths), ("--config", args.config)],
        force=args.force,
    )
    rows = outcome_rows(args.model, per_file, cell.gripper.contact_threshold_n, [str(p) for p in paths])
    names = " + ".join(f"{p.parent.name}/{p.name}" if p.parent.name else p.name for p in paths)
    ev = evaluate_grasp_model(args.model, rows, cell.stability, seed=args.seed, source=names)
    ev.model.save(out)
    m = ev.metrics
    write_tree_picture(
        ev.model,
        pictures[0],
        f"{args.model} model: {names}, balanced accuracy {m['balanced_accuracy']:.2f}",
        rows.names,
    )
    write_calibration_picture(ev.calibration, pictures[1], f"{args.model} model, {ev.n_test} test attempts")
    if args.json:
        doc = ev.to_json()
        doc["model_file"], doc["tree_picture"], doc["calibration_picture"] = str(out), *map(str, pictures)
        print(json.dumps(doc, indent=2))
        return 0
    n_held = int((rows.y == 1).sum())
    print(
        f"records: {len(rows.y) + rows.left_out} trials, {len(rows.y)} the {args.model} model learns from"
        f" ({n_held} held, {len(rows.y) - n_held} not), {rows.left_out} left out,"
        f" {ev.duplicates_dropped} duplicates dropped"
    )
    print(
        f"split: {ev.n_train} train / {ev.n_test} test ({ev.n_test_failures} failures),"
        f" grouped by scene (seed {args.seed})"
    )
    print("best parameters: " + " ".join(f"{k}={v}" for k, v in sorted(ev.best_params.items())))
    print(_line(f"{args.model} model", m))
    print(_line("baseline always success", ev.always_success))
    rule = ev.best_rule
    side = "<=" if rule.below else ">"
    print(_line(f"baseline success when {rule.feature} {side} {rule.threshold:.4g}", ev.best_rule_metrics))
    print(f"model: {out}\ntree picture: {pictures[0]}\ncalibration picture: {pictures[1]}")
    return 0


def run(args: argparse.Namespace) -> int:
    import json

    if args.model != "gate":
        return run_grasp_model(args)

    from bt_grasp.records import read_records
    from bt_grasp.stability_evaluation import evaluate_stability, records_groups

    cfg = load_config(args.config).stability
    paths = [Path(p) for p in args.records]
    per_file = [_checked_features(p, read_records(p)) for p in paths]
    records = [r for rs in per_file for r in rs]
    out = Path(args.out) if args.out else paths[0].with_name(DEFAULT_MODEL_NAME)
    if out.suffix == ".png":
        raise InputError(f"--out {out}: the model file cannot be a .png (the tree picture goes there)")
    check_outputs(
        [Output(out, "--out"), Output(tree_picture_path(out), "tree picture")],
        [*(("RECORDS.csv", p) for p in paths), ("--config", args.config)],
        force=args.force,
    )
    cells = sorted({r.cell for r in records})
    # Folder and file name: several runs' files are all called records.csv.
    names = " + ".join(f"{p.parent.name}/{p.name}" if p.parent.name else p.name for p in paths)
    source = f"{names} ({', '.join(cells) or 'no cell'})"
    X, y, groups = records_groups(per_file)
    ev = evaluate_stability(X, y, groups, cfg, seed=args.seed, split=args.split, source=source)
    model = ev.model
    model.save(out)
    picture = tree_picture_path(out)
    m = model.metrics
    assert m is not None
    write_tree_picture(
        model, picture, title=f"grasp stability: {source}, accuracy {m.accuracy:.2f}, F1 {m.f1:.2f}"
    )
    if args.json:
        doc = ev.to_json()
        doc["model"], doc["tree_picture"] = str(out), str(picture)
        print(json.dumps(doc, indent=2))
        sys.stdout.flush()
        return 0
    n_grid = len(cfg.max_depth) * len(cfg.min_samples_split) * len(cfg.min_samples_leaf)
    n_success = int((y == 1).sum())
    print(
        f"records: {len(records)} rows, {len(y)} usable attempts ({n_success} success,"
        f" {len(y) - n_success} failure), {ev.duplicates_dropped} exact duplicates dropped;"
        f" cells: {', '.join(cells)}"
    )
    print(
        f"split: {ev.n_train} train / {ev.n_test} test ({ev.n_test_failures} failures), {ev.split}"
        f" (seed {args.seed}); grid: {n_grid} combinations x {cfg.cv_folds} folds"
    )
    best = " ".join(f"{k}={v}" for k, v in sorted(ev.best_params.items()))
    print(f"best parameters: {best}")
    print(
        f"accuracy {m.accuracy:.4f}  precision {m.precision:.4f}  recall {m.recall:.4f}"
        f"  F1 {m.f1:.4f}  balanced accuracy {ev.metrics['balanced_accuracy']:.4f}  (test set, success class)"
    )
    (tn, fp), (fn, tp) = m.confusion
    print(f"confusion: tn {tn}  fp {fp}  fn {fn}  tp {tp}")
    print(_line("baseline always success", ev.always_success))
    rule = ev.best_rule
    side = "<=" if rule.below else ">"
    print(_line(f"baseline success when {rule.feature} {side} {rule.threshold:.4g}", ev.best_rule_metrics))
    print(f"model: {out}")
    print(f"tree picture: {picture}")
    sys.stdout.flush()
    return 0
