"""``bt-grasp run``: pick and place with the behaviour tree, on the simulated cell by default.

``bt-grasp run [--cell sim|real] [--config FILE] [--objects NAMES] [--picks N] [--seed S]
[--faults NAME=P,...] [--render none|live|web [--port P] [--host H]] [--log TICKS.jsonl]
[--record OUTCOMES.csv] [--summary SUMMARY.json] [--model MODEL] [--method novel|baseline]``

With no arguments: the simulated cell, a mixed set of objects on the belt, picked until the
belt is empty (at most two attempts per object), a line per pick on stderr and the summary on
stdout. ``--summary`` writes
``{"picks", "succeeded", "failures": {cause: count}, "cycle_s_median", "cycle_s_p95",
"picks_per_hour", "phase_s_median": {phase: s}, "compute_charge", "compute_s",
"false_successes", "lost", "unreported_losses", "failed": [{"pick", "object", "cause",
"message", "injected"}]}``
(cycle times in the cell's clock: simulated seconds on the sim, where the software's compute
costs cell time only when ``[sim] compute_charge`` is "measured", as on the realistic profile:
``compute_s`` is the seconds of it charged, 0 when "off", null on a real cell whose wall clock
runs while the software computes; a phase is a step of the pick, bt_grasp/trees/phases.py;
``false_successes`` is the number of picks the tree called done whose object is not in the
bin, ``lost`` the objects that left the belt for anywhere but the bin and
``unreported_losses`` those of them no attempt reported "dropped", all by the simulation's
ground truth and null on a real cell). Ctrl-C
stops the arm and exits (status 130) after
writing what was done so far.

``--render live`` draws the tree in the terminal, fitted to its height, the per-pick lines
above it (on a stream that is not a terminal: the per-pick lines only). ``--render web`` serves
the web view of the run at ``http://127.0.0.1:8765/`` (see ``bt-grasp view``) and keeps serving
it after the run until Ctrl-C.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from bt_grasp.cli import arguments
from bt_grasp.config import CellConfig, load_config, parse_faults
from bt_grasp.config.profile import COMPUTE_MEASURED, COMPUTE_OFF, command_profile
from bt_grasp.errors import InputError
from bt_grasp.outputs import Output, add_force_argument, check_outputs, open_new_text, write_text_atomic
from bt_grasp.vocabulary import FAULT_NAMES, METHODS

CELLS = ("sim", "real")
# The default mix: simple and complex objects (thesis 5.1), in the belt areas the arm reaches
# well (area 1, at the far end, is where the thesis's IK failures are; ask for it by name).
DEFAULT_OBJECTS = (("sponge", 4), ("tennis_ball", 3), ("banana", 2), ("wood_block", 4))
EXIT_INTERRUPTED = 130
RENDER_MODES = ("none", "live", "web")
PICKS_PER_OBJECT = 2


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run",
        help="pick and place with the behaviour tree (simulated cell by default)",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument("--cell", choices=CELLS, default="sim", help="sim (default) or real")
    p.add_argument("--config", metavar="FILE", default=None, help="cell config (TOML)")
    arguments.add_profile_argument(p)
    p.add_argument(
        "--objects",
        metavar="NAMES",
        default=None,
        help="sim: comma-separated objects, each NAME or NAME:AREA (area 1-4, 1 at the "
        "belt's far end); default: " + ",".join(f"{n}:{a}" for n, a in DEFAULT_OBJECTS),
    )
    p.add_argument(
        "--picks",
        metavar="N",
        type=arguments.picks,
        default=None,
        help="attempts to make (default: two per object; the sim run ends when the belt is empty "
        "or only skipped objects are left)",
    )
    arguments.add_seed_argument(p, "seed for placement and faults")
    p.add_argument(
        "--faults",
        metavar="NAME=P,...",
        default="",
        help=f"sim: inject faults with these probabilities ({', '.join(FAULT_NAMES)})",
    )
    p.add_argument(
        "--render",
        choices=RENDER_MODES,
        default="none",
        help="live: the tree in the terminal, redrawn in place; web: a page at --host:--port",
    )
    from bt_grasp.cli.view import add_server_options

    add_server_options(p)
    p.add_argument("--log", metavar="TICKS.jsonl", default=None, help="one JSON line per tick")
    p.add_argument(
        "--record",
        metavar="OUTCOMES.csv",
        default=None,
        help="append one row per attempt (flushed as it ends)",
    )
    p.add_argument("--summary", metavar="SUMMARY.json", default=None, help="write the summary JSON")
    p.add_argument(
        "--model",
        metavar="MODEL",
        default=None,
        help="stability model file for the gate (default: stability.model_path or the bundled one)",
    )
    p.add_argument("--method", choices=METHODS, default="novel", help="grasp planner (default novel)")
    add_force_argument(p)
    p.set_defaults(func=run)


def parse_objects(text: str | None, n_areas: int) -> list[tuple[str, int]]:
    """``NAME[:AREA],...`` -> (name, area) pairs; without an area the defaults' cycle is used."""
    if text is None:
        return list(DEFAULT_OBJECTS)
    from bt_grasp.drivers.sim.objects import OBJECT_NAMES

    out = []
    items = [s.strip() for s in text.split(",") if s.strip()]
    if not items:
        raise InputError("--objects: no object named")
    for i, item in enumerate(items):
        name, sep, area_text = item.partition(":")
        name = name.strip()
        if name not in OBJECT_NAMES:
            raise InputError(f"--objects: unknown object '{name}' (valid: {', '.join(OBJECT_NAMES)})")
        if sep:
            try:
                area = int(area_text)
            except ValueError:
                raise InputError(f"--objects: area '{area_text}' of {name} is not an integer") from None
            if not 1 <= area <= n_areas:
                raise InputError(f"--objects: area {area} of {name} must be in 1..{n_areas}")
        else:
            area = DEFAULT_OBJECTS[i % len(DEFAULT_OBJECTS)][1]
        out.append((name, area))
    return out


def build_config(args: argparse.Namespace) -> CellConfig:
    cfg = command_profile(load_config(args.config), args.profile)
    if args.faults:
        faults = parse_faults(args.faults)
        if faults:
            cfg = cfg.with_section("faults", **faults)
    return cfg


def open_cell(kind: str, cfg: CellConfig, seed: int) -> tuple[Any, Any]:
    """(owner, cell): the connected cell's drivers; the caller calls ``owner.disconnect()``.

    The real cell comes from the real drivers' factory (``bt_grasp.drivers.real.cell``) and
    its ``[real]`` config section.
    """
    if kind == "sim":
        from bt_grasp.drivers.sim.cell import SimCell

        sim = SimCell(cfg, seed=seed)
        sim.connect()
        return sim, sim.as_cell()
    from bt_grasp.drivers.real.cell import real_cell

    cell = real_cell(cfg)
    owner = _RealCell(cell)
    owner.connect()
    return owner, cell


class _RealCell:
    """Connects the real drivers in turn, and disconnects those that did connect."""

    def __init__(self, cell: Any) -> None:
        self.drivers = [cell.camera, cell.gripper, cell.arm]
        self.connected: list[Any] = []

    def connect(self) -> None:
        try:
            for driver in self.drivers:
                driver.connect()
                self.connected.append(driver)
        except BaseException:
            self.disconnect()
            raise

    def disconnect(self) -> None:
        while self.connected:
            self.connected.pop().disconnect()


def run(args: argparse.Namespace) -> int:
    from bt_grasp.records import RecordWriter
    from bt_grasp.trees.runner import run_session

    cfg = build_config(args)
    check_outputs(output_files(args), input_files(args, cfg), force=args.force)
    if args.cell == "real" and (args.objects or args.faults):
        raise InputError("--objects and --faults are for the simulated cell")
    spawn = parse_objects(args.objects, len(cfg.sim.belt_areas_m)) if args.cell == "sim" else None
    # Default: room for one retry per object (a failed attempt leaves it on the belt); the sim
    # run ends as soon as the belt is empty or only skipped objects are left.
    picks = args.picks if args.picks is not None else (PICKS_PER_OBJECT * len(spawn) if spawn else 1)
    model = arguments.load_gate_model(args.model, cfg.stability.model_path)
    terminal, web = _open_views(args)
    writer = RecordWriter(args.record) if args.record else None
    if writer is not None and writer.dropped_fields:
        # Never rewritten to the new format: its rows stay in its own (docs/outcomes.md#records).
        print(
            f"--record {args.record}: a first-format records file: its rows have no "
            f"{' and '.join(writer.dropped_fields)} columns (start a new file to keep them)",
            file=sys.stderr,
        )
    log = open_new_text(args.log, "--log", force=args.force) if args.log else None
    if args.cell == "sim":
        # Which cell the figures are of (docs/realistic_cell.md): said before the first pick.
        print(f"simulated cell, {cfg.sim.profile} profile, seed {args.seed}", file=sys.stderr)
    t0 = time.perf_counter()
    try:
        owner, cell = open_cell(args.cell, cfg, args.seed)
    except BaseException:
        if web is not None:
            web.close()
        raise
    try:
        summary = run_session(
            cell,
            cfg,
            picks=picks,
            method=args.method,
            model=model,
            seed=args.seed,
            spawn=spawn,
            on_attempt=writer,
            tick_log=log,
            sinks=[v for v in (terminal, web) if v is not None],
            progress=terminal if terminal is not None and terminal.active else sys.stderr,
        )
    except BaseException:
        if web is not None:
            web.close()
        raise
    finally:
        owner.disconnect()
        if writer is not None:
            writer.close()
        if log is not None:
            log.close()
        if terminal is not None:
            terminal.finish()
    wall = time.perf_counter() - t0
    print(format_summary(summary, wall, cfg.sim))
    if args.summary:
        write_text_atomic(args.summary, json.dumps(summary.to_json(), indent=2) + "\n", "--summary")
    if web is not None:
        _serve_after_the_run(web, interrupted=summary.stopped.startswith("interrupted"))
    if summary.stopped.startswith("interrupted"):
        return EXIT_INTERRUPTED
    return 0


def _open_views(args: argparse.Namespace) -> tuple[Any, Any]:
    """(terminal view, web view) as --render asks; the web view listens at once, so that a
    port in use is refused before the cell moves."""
    from bt_grasp.cli.view import server_address

    if args.render != "web" and (args.port is not None or args.host is not None):
        raise InputError("--port and --host go with --render web")
    if args.render == "live":
        from bt_grasp.trees.view.terminal import LiveTerminalView

        return LiveTerminalView(sys.stdout), None
    if args.render == "web":
        from bt_grasp.trees.view.web import WebView

        web = WebView(*server_address(args), source="live run")
        print(f"web view at {web.url} (Ctrl-C stops the run)", file=sys.stderr, flush=True)
        return None, web
    return None, None


def _serve_after_the_run(web: Any, interrupted: bool) -> None:
    """The page stays up after the run, for looking back, until Ctrl-C."""
    web.finish()
    try:
        if not interrupted:
            print(
                f"the run is over; the web view stays at {web.url} until Ctrl-C", file=sys.stderr, flush=True
            )
            web.wait()
    except KeyboardInterrupt:
        pass
    finally:
        web.close()


def output_files(args: argparse.Namespace) -> list[Output | None]:
    """What the run will write; checked before the cell moves (bt_grasp.outputs)."""
    return [
        Output(Path(args.record), "--record", append=True) if args.record else None,
        Output(Path(args.log), "--log") if args.log else None,
        Output(Path(args.summary), "--summary") if args.summary else None,
    ]


def input_files(args: argparse.Namespace, cfg: CellConfig) -> dict[str, Any]:
    return {"--config": args.config, "--model": args.model or cfg.stability.model_path}


def format_summary(summary: Any, wall_s: float, sim: Any = None) -> str:
    """The summary's lines; ``sim`` (the config's [sim] section) says why compute was not charged."""
    rate = f" ({100.0 * summary.succeeded / summary.picks:.0f}%)" if summary.picks else ""
    failures = ", ".join(f"{c} {n}" for c, n in summary.failures.items()) or "none"
    cycle = "-" if summary.cycle_s_median is None else f"{summary.cycle_s_median:.2f} s"
    false = "n/a (no ground truth)" if summary.false_successes is None else str(summary.false_successes)
    lines = [
        f"picks {summary.picks}, succeeded {summary.succeeded}{rate}",
        f"failures: {failures}",
        f"cycle time (median, cell clock): {cycle}",
        *(
            [
                f"cycle time p95: {summary.cycle_s_p95:.2f} s,"
                f" {summary.picks_per_hour:.0f} successful picks per hour"
            ]
            if summary.cycle_s_p95 is not None and summary.picks_per_hour is not None
            else []
        ),
        format_compute(summary, sim),
        f"false successes: {false}",
        f"wall time: {wall_s:.1f} s, ticks: {summary.ticks}",
    ]
    if summary.stopped:
        lines.append(f"stopped: {summary.stopped}")
    return "\n".join(lines)


def format_compute(summary: Any, sim: Any = None) -> str:
    """One line on what the software's own compute cost of the cell's clock (bt_grasp.trees.pacing)."""
    if summary.compute_charge == COMPUTE_MEASURED:
        attempts = f"{summary.picks} attempt{'' if summary.picks == 1 else 's'}"
        return f"compute charged to the cell clock: {summary.compute_s:.1f} s over {attempts} (measured)"
    if summary.compute_charge == COMPUTE_OFF:
        # Off by the profile (left out of [sim]), or given.
        if sim is None or sim.compute_charge is not None:
            why = 'compute_charge = "off"'
        else:
            why = f"{sim.profile or 'ideal'} profile"
        return f"compute not charged ({why}: the clock stops while the software computes)"
    return "compute in the cell clock as it runs (the wall clock runs while the software computes)"
