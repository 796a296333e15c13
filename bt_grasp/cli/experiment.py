"""``bt-grasp experiment``: the thesis's comparative experiment (5.3) in the simulated cell.

    bt-grasp experiment --method novel|baseline|both --objects simple|complex|NAMES
        --trials-per-area N [--areas 1,2,3,4] [--seed S] [--faults NAME=P,...] [--out DIR]
        [--jobs N] [--backend local|ray [--address ADDR]]

Each trial spawns one object in one belt area of the simulated cell and runs one pick with
the behaviour tree (trees.runner.run_session, picks=1); every attempt is appended to
DIR/records.csv as its trial ends, in trial order whatever ran it (bt_grasp/campaign.py:
one cell reset between trials, ``--jobs N`` worker processes, ``--backend ray`` Ray tasks).
At the end: DIR/summary.json, the four bar charts of thesis figures 43-46 (per object and
per area, overall and excluding IK errors) and DIR/report.md with the thesis's numbers
beside ours. Progress on stderr: a bar with the rate and the ETA on a terminal (failures
kept above it), one line per trial elsewhere. Ctrl-C stops the workers, keeps the records of
the trials that finished, writes the summary and report over them and exits 130.

The trial seeds depend on (seed, object, area, repeat) only, so both methods meet the same
object in the same pose. ``--no-gate`` sets the stability threshold to 0: every grasp is tried
(the model's probability is still recorded), which is what training data and the
``--evaluate-gate MODEL`` count (attempts a gate would have avoided, good grasps it would
have lost) need.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import math
import shlex
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from bt_grasp.campaign import RunnerFactory, SimTrialRunner, TrialResult, TrialRunner, trial_results
from bt_grasp.cli import arguments
from bt_grasp.config import CellConfig, load_config, parse_faults
from bt_grasp.config.profile import command_profile
from bt_grasp.errors import InputError
from bt_grasp.experiment import (
    RunSpec,
    Trial,
    TrialOutcome,
    gate_effect,
    judge_trial,
    parse_areas,
    parse_methods,
    parse_objects,
    plan_trials,
    summarise,
    summarise_method,
    thesis_reported,
)
from bt_grasp.experiment_report import render_report
from bt_grasp.outputs import Output, add_force_argument, check_outputs, save_figure_atomic, write_text_atomic
from bt_grasp.progress import Progress
from bt_grasp.records import AttemptRecord, RecordWriter
from bt_grasp.vocabulary import METHOD_BASELINE, METHOD_NOVEL, METHOD_THESIS, METHODS

RECORDS_NAME = "records.csv"
SUMMARY_NAME = "summary.json"
REPORT_NAME = "report.md"
CHART_FIGURES = {  # file stem -> (summary key, title, thesis figure)
    "per_object_overall": ("per_object", "Success rate per object (overall)", 43),
    "per_object_excluding_ik": (
        "per_object_excluding_ik",
        "Success rate per object (excluding IK errors)",
        44,
    ),
    "per_area_overall": ("per_area", "Success rate per area (overall)", 45),
    "per_area_excluding_ik": ("per_area_excluding_ik", "Success rate per area (excluding IK errors)", 46),
}
CHART_SIZE_IN = (8.0, 4.5)
CHART_DPI = 120
METHOD_COLOURS = {METHOD_NOVEL: "#1f77b4", METHOD_THESIS: "#2ca02c", METHOD_BASELINE: "#ff7f0e"}

BACKEND_LOCAL, BACKEND_RAY = "local", "ray"
BACKENDS = (BACKEND_LOCAL, BACKEND_RAY)
EXIT_INTERRUPTED = 130  # the shell's code for a run ended by SIGINT


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "experiment",
        help="run the thesis's comparative grasping experiment in the sim",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument(
        "--method",
        default="both",
        help=f"{', '.join(METHODS)}, both (novel and baseline) or all (default both)",
    )
    p.add_argument(
        "--objects",
        default="simple",
        help="simple, complex, all or comma-separated object names (default simple)",
    )
    p.add_argument(
        "--trials-per-area",
        type=arguments.trials_per_area,
        required=True,
        metavar="N",
        help="trials per object and area (the thesis: 5)",
    )
    p.add_argument("--areas", default="1,2,3,4", help="belt areas, comma-separated (default 1,2,3,4)")
    arguments.add_seed_argument(p, "seed of every trial")
    p.add_argument(
        "--faults",
        default="",
        metavar="NAME=P,...",
        help="injected fault probabilities, e.g. gripper_no_close=0.05",
    )
    p.add_argument("--out", default="experiment", metavar="DIR", help="output folder (default ./experiment)")
    p.add_argument("--config", default=None, metavar="CELL.toml", help="cell config (default: thesis values)")
    arguments.add_profile_argument(p)
    p.add_argument(
        "--model",
        default=None,
        metavar="MODEL",
        help="stability model the gate uses (default: [stability] model_path or the bundled one)",
    )
    p.add_argument(
        "--no-gate",
        action="store_true",
        help="try every grasp (threshold 0; the probability is still recorded)",
    )
    p.add_argument(
        "--evaluate-gate",
        default=None,
        metavar="MODEL",
        help="count what a gate with MODEL would have done to this run's attempts",
    )
    p.add_argument(
        "--jobs",
        type=arguments.jobs,
        default=1,
        metavar="N",
        help="worker processes, each with its own simulated cell (default 1)",
    )
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default=BACKEND_LOCAL,
        help="local: this machine's processes (--jobs); ray: every trial a Ray task, on a local"
        " Ray with --jobs CPUs or the cluster at --address (pip install 'bt-grasp[ray]')"
        " (default local)",
    )
    p.add_argument(
        "--address",
        default=None,
        metavar="ADDR",
        help="with --backend ray: the Ray cluster to run on (host:port, ray://host:port or auto)",
    )
    add_force_argument(p)
    p.set_defaults(func=run)


def experiment_outputs(out: Path) -> list[Output]:
    """The files an experiment writes into its folder: all refused if there, unless --force."""
    return [
        Output(out / RECORDS_NAME, "--out records"),
        Output(out / SUMMARY_NAME, "--out summary"),
        Output(out / REPORT_NAME, "--out report"),
        *(Output(out / f"{stem}.png", "--out chart") for stem in CHART_FIGURES),
    ]


# --------------------------------------------------------------------------- the loop
@contextlib.contextmanager
def _interrupt_deferred() -> Iterator[None]:
    """A Ctrl-C inside the block is held back and delivered as it ends.

    Python runs signal handlers in the main thread, so a handler that only notes the interrupt
    does it wherever the kernel delivered the signal (blocking SIGINT in the main thread alone
    would not: any other thread, MuJoCo's or a thread pool's, then takes it and the main thread
    raises at once). Handlers can only be set from the main thread; elsewhere nothing is held.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if caught:
            if callable(previous):
                previous(signal.SIGINT, None)  # Python's own raises KeyboardInterrupt here
            elif previous != signal.SIG_IGN:
                signal.raise_signal(signal.SIGINT)  # the default action, as it would have been


def run_trials(
    trials: Sequence[Trial],
    results: Iterator[TrialResult],
    writer: RecordWriter,
    progress: Progress | None = None,
) -> tuple[list[TrialOutcome], bool]:
    """Append each trial's records as its result arrives (in trial order), judge it, report
    progress. Returns the outcomes and whether Ctrl-C ended the run early: the backend is
    closed (its workers stopped) and the records of the trials that finished are kept."""
    outcomes: list[TrialOutcome] = []
    wins: dict[str, list[int]] = {}
    width = len(str(len(trials)))
    try:
        for res in results:
            t = res.trial
            with _interrupt_deferred():
                # A trial's records and its outcome together: a Ctrl-C between them would
                # leave records in the file of a trial the summary does not count.
                for r in res.records:
                    writer.append(r)
                o = judge_trial(t, res.records, duration_s=res.duration_s, error=res.error)
                outcomes.append(o)
            w = wins.setdefault(t.method, [0, 0])
            w[0] += o.success
            w[1] += 1
            if progress is not None:
                what = "success" if o.success else f"failure ({o.cause})"
                if o.error:
                    what = f"ERROR ({o.error})"
                line = (
                    f"[{t.index + 1:>{width}}/{len(trials)}] {t.method} {t.object} area {t.area}"
                    f" #{t.repeat + 1}: {what}, {o.attempts} attempt(s), {o.duration_s:.1f} s"
                    f" | {t.method} {w[0]}/{w[1]}"
                )
                tally = ", ".join(f"{m} {k}/{n}" for m, (k, n) in wins.items())
                progress.step(line, tally, keep=not o.success)
    except KeyboardInterrupt:
        return outcomes, True
    finally:
        close = getattr(results, "close", None)
        if close is not None:
            close()  # a generator backend's cleanup: its workers stopped
        if progress is not None:
            progress.close()
    return outcomes, False


# --------------------------------------------------------------------------- outputs
def write_charts(summary: dict[str, Any], out_dir: Path) -> list[str]:
    """Grouped bars per object / per area, overall and excluding IK (thesis figures 43-46)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    methods = summary["methods"]
    comparable = summary["run"]["object_set"] == "simple"
    names = []
    for stem, (key, title, fig_no) in CHART_FIGURES.items():
        cats = list(next(iter(methods.values()))[key])
        labels = [f"area {c}" if key.startswith("per_area") else c.replace("_", " ") for c in cats]
        x = np.arange(len(cats))
        width = 0.8 / max(1, len(methods))
        fig, ax = plt.subplots(figsize=CHART_SIZE_IN)
        try:
            for i, (m, s) in enumerate(methods.items()):
                vals = [s[key][c] for c in cats]
                heights = [0.0 if v is None else 100.0 * v for v in vals]
                bars = ax.bar(
                    x + (i - (len(methods) - 1) / 2) * width,
                    heights,
                    width,
                    label=m,
                    color=METHOD_COLOURS.get(m),
                )
                for b, v in zip(bars, vals):
                    ax.annotate(
                        "n/a" if v is None else f"{100 * v:.0f}",
                        (b.get_x() + b.get_width() / 2, b.get_height()),
                        ha="center",
                        va="bottom",
                        fontsize=8,
                    )
                if comparable:
                    ref = thesis_reported(m)["excluding_ik" if "excluding" in key else "overall"]
                    ax.axhline(
                        100 * ref,
                        color=METHOD_COLOURS.get(m),
                        linestyle="--",
                        linewidth=1,
                        label=f"thesis {m} {100 * ref:.0f}%",
                    )
            ax.set_xticks(x, labels, rotation=20 if len(cats) > 4 else 0)
            ax.set_ylim(0, 110)
            ax.set_ylabel("success rate (%)")
            ax.set_title(f"{title} - cf. thesis figure {fig_no}")
            # Below the axes: inside, the legend would hide bars near 100%.
            ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=4)
            path = out_dir / f"{stem}.png"
            save_figure_atomic(fig, path, "chart", dpi=CHART_DPI, bbox_inches="tight")
        finally:
            plt.close(fig)
        names.append(path.name)
    return names


def _evaluate_gate(
    records: Sequence[AttemptRecord], model_path: str, threshold: float, methods: Sequence[str]
) -> dict[str, Any]:
    from bt_grasp.stability import NON_GRASP_CAUSES, StabilityModel

    model = StabilityModel.load(model_path)
    out = {}
    for m in methods:
        tried = [
            r for r in records if r.method == m and r.has_grasp and r.failure_cause not in NON_GRASP_CAUSES
        ]
        probs: Sequence[float] = (
            model.predict_proba([[r.calc_x, r.calc_y, r.calc_oz] for r in tried]).tolist() if tried else []
        )
        out[m] = gate_effect(tried, probs, threshold).to_dict()
        out[m]["model"] = model.describe()
    return out


def write_outputs(
    out_dir: Path,
    spec: RunSpec,
    outcomes: Sequence[TrialOutcome],
    records: Sequence[AttemptRecord],
    evaluate_gate: str | None,
    threshold: float,
    notes: Sequence[str] = (),
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    extra = dict(extra or {})
    if evaluate_gate:
        extra["gate_effect"] = _evaluate_gate(records, evaluate_gate, threshold, spec.methods)
    summary = summarise(outcomes, spec, extra)
    write_text_atomic(
        out_dir / SUMMARY_NAME, json.dumps(summary, indent=2, sort_keys=False) + "\n", "summary"
    )
    charts = write_charts(summary, out_dir)
    failures = {m: summarise_method(outcomes, m, spec.objects, spec.areas).failures for m in spec.methods}
    write_text_atomic(out_dir / REPORT_NAME, render_report(summary, failures, charts, notes), "report")
    return summary


# --------------------------------------------------------------------------- the command
def _command_line(args: argparse.Namespace) -> str:
    parts = [
        "bt-grasp",
        "experiment",
        "--method",
        args.method,
        "--objects",
        args.objects,
        "--trials-per-area",
        str(args.trials_per_area),
        "--areas",
        args.areas,
        "--seed",
        str(args.seed),
    ]
    for flag, value in (
        ("--faults", args.faults),
        ("--config", args.config),
        ("--profile", args.profile),
        ("--model", args.model),
        ("--evaluate-gate", args.evaluate_gate),
    ):
        if value:
            parts += [flag, value]
    if args.no_gate:
        parts.append("--no-gate")
    parts += ["--out", args.out]
    return shlex.join(parts)


def check_backend(args: argparse.Namespace) -> None:
    """--backend, --address and --jobs together; Ray importable when it is asked for."""
    if args.address is not None and args.backend != BACKEND_RAY:
        raise InputError("--address: only with --backend ray")
    if args.address is not None and not args.address.strip():
        raise InputError("--address: empty (host:port, ray://host:port or auto)")
    if args.address and args.jobs != 1:
        raise InputError("--jobs: not with --address (the cluster's CPUs run the trials)")
    if args.backend == BACKEND_RAY:
        from bt_grasp.campaign_ray import import_ray

        import_ray()  # not installed: one line now, not after the set-up


def _where(args: argparse.Namespace) -> str:
    if args.backend == BACKEND_RAY:
        return f"as Ray tasks on {args.address}" if args.address else f"as Ray tasks ({args.jobs} CPUs)"
    return f"in {args.jobs} worker processes" if args.jobs > 1 else "in this process"


def prepare(args: argparse.Namespace) -> tuple[CellConfig, RunSpec, tuple[Trial, ...], Path]:
    """Check every argument before anything runs or is written."""
    cfg = command_profile(load_config(args.config), args.profile)
    faults = parse_faults(args.faults) if args.faults else {}
    if faults:
        cfg = cfg.with_section("faults", **faults)
    if args.no_gate:
        cfg = cfg.with_section("stability", threshold=0.0)
    methods = parse_methods(args.method)
    objects = parse_objects(args.objects)
    areas = parse_areas(args.areas)
    trials = plan_trials(methods, objects, areas, args.trials_per_area, args.seed)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: not a folder")
    if out.is_dir():
        check_outputs(
            experiment_outputs(out),
            {"--config": args.config, "--model": args.model, "--evaluate-gate": args.evaluate_gate},
            force=args.force,
        )
    check_backend(args)
    gate = (
        "off (threshold 0)" if args.no_gate else (args.model or cfg.stability.model_path or "bundled model")
    )
    spec = RunSpec(
        methods=methods,
        objects=objects,
        areas=areas,
        trials_per_area=args.trials_per_area,
        seed=args.seed,
        faults=faults,
        gate=gate,
        command=_command_line(args),
        profile=cfg.sim.profile or "ideal",
    )
    return cfg, spec, trials, out


def run(
    args: argparse.Namespace,
    run_trial: TrialRunner | None = None,
    make_runner: RunnerFactory | None = None,
) -> int:
    """The command. ``run_trial`` (run in this process) or ``make_runner`` (a factory each
    worker calls, on the backend the arguments choose) replace the simulated cell's runner."""
    cfg, spec, trials, out = prepare(args)
    model = arguments.load_gate_model(args.model or None, cfg.stability.model_path)
    if args.evaluate_gate:
        from bt_grasp.stability import StabilityModel

        StabilityModel.load(args.evaluate_gate)  # refuse a bad model before hours of trials
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out {out}: cannot create the folder ({exc.strerror})") from None
    records_path = out / RECORDS_NAME
    if args.force and records_path.exists():
        records_path.unlink()  # --force: this run's records replace the folder's

    print(
        f"experiment: {len(trials)} trials ({', '.join(spec.methods)}; {len(spec.objects)}"
        f" objects x {len(spec.areas)} areas x {spec.trials_per_area}) {_where(args)}; gate:"
        f" {spec.gate}; records -> {out / RECORDS_NAME}",
        file=sys.stderr,
    )
    print(f"gate model: {model.describe()}", file=sys.stderr, flush=True)
    with RecordWriter(records_path) as writer:
        results = trial_results(
            trials,
            run_trial=run_trial,
            make_runner=make_runner or functools.partial(SimTrialRunner, cfg, model),
            jobs=args.jobs,
            backend=args.backend,
            address=args.address,
        )
        outcomes, interrupted = run_trials(trials, results, writer, Progress(sys.stderr, len(trials)))
    from bt_grasp.records import read_records

    records = read_records(records_path)
    notes, extra = [], {}
    if interrupted:
        done = f"{len(outcomes)} of {len(trials)} trials"
        notes.append(f"Interrupted (Ctrl-C) after {done}: the rates are over those trials only.")
        extra["interrupted"] = {"trials_done": len(outcomes), "trials_planned": len(trials)}
    summary = write_outputs(
        out,
        spec,
        outcomes,
        records,
        args.evaluate_gate,
        threshold=load_config(args.config).stability.threshold,
        notes=notes,
        extra=extra,
    )
    for m, s in summary["methods"].items():
        print(
            f"{m}: overall {_fmt(s['overall'])} of {s['trials']} trials, excluding IK"
            f" {_fmt(s['excluding_ik'])} of {s['trials_excluding_ik']}"
        )
    print(f"summary: {out / SUMMARY_NAME}")
    print(f"report: {out / REPORT_NAME}")
    if interrupted:
        print(
            f"experiment: interrupted (Ctrl-C) after {done}; their records are in {records_path},"
            " the summary and the report cover them",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    return 0


def _fmt(r: float | None) -> str:
    return "n/a" if r is None or (isinstance(r, float) and math.isnan(r)) else f"{100 * r:.1f}%"
