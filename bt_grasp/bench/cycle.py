"""``python -m bt_grasp.bench cycle``: where a pick's time goes, on the simulated cell.

Sessions of the default belt (four objects, one per area), one per seed, with the default motion
and with a collaborative one (the tool at most 0.25 m/s), each attempt's cell-clock seconds
split by phase (bt_grasp.trees.phases). Printed: the median seconds of each phase in an attempt,
the median and 95th-percentile cycle, successful picks per hour of the cell's clock, the
software's compute charged in an attempt (median), successes and false successes. The cell is
the ideal one with the software's compute charged to its clock (``[sim] compute_charge =
"measured"``): perception, planning and the gate cost the cell the time they take on this
machine, as on a real cell, so the figures depend on the machine and its load and differ a
little from run to run.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections.abc import Sequence
from typing import Any

from bt_grasp.bench.faults import belt_session
from bt_grasp.cli.run import DEFAULT_OBJECTS
from bt_grasp.config import CellConfig
from bt_grasp.config.profile import COMPUTE_MEASURED

BELT = tuple(DEFAULT_OBJECTS)  # the default mix (a second copy of it finds no room on the belt)
COLLABORATIVE_TOOL_SPEED_M_S = 0.25  # a person may be in the cell (ISO/TS 15066 speeds)


def profiles() -> dict[str, CellConfig]:
    cfg = CellConfig().with_section("sim", compute_charge=COMPUTE_MEASURED)
    return {
        "default": cfg,
        "collaborative": cfg.with_section("motion", tool_speed_max_m_s=COLLABORATIVE_TOOL_SPEED_M_S),
    }


def run_profile(
    cfg: CellConfig, seeds: Sequence[int], solvers: dict[str, Any] | None = None
) -> dict[str, Any]:
    """Sessions of :data:`BELT`, one per seed: the phases' medians and the session figures."""
    from bt_grasp.trees.phases import phase_medians
    from bt_grasp.trees.runner import RunSummary
    from bt_grasp.trees.services import make_solvers

    solvers = solvers if solvers is not None else make_solvers(cfg)
    phases: list[dict[str, float]] = []
    cycles: list[float] = []
    computes: list[float] = []
    succeeded = attempts = false_successes = 0
    for seed in seeds:
        s = belt_session(cfg, seed, BELT, solvers)
        phases.extend(s.phase_s)
        cycles.extend(s.cycle_s)
        computes.extend(s.compute_attempt_s)
        succeeded += s.succeeded
        attempts += s.picks
        false_successes += s.false_successes or 0
    whole = RunSummary(
        picks=attempts,
        succeeded=succeeded,
        failures={},
        cycle_s_median=None,
        false_successes=false_successes,
        cycle_s=tuple(cycles),
        compute_charge=cfg.sim.effects.compute_charge,
        compute_attempt_s=tuple(computes),
    )
    return {
        "attempts": attempts,
        "succeeded": succeeded,
        "false_successes": false_successes,
        "cycle_s_median": round(statistics.median(cycles), 3) if cycles else None,
        "cycle_s_p95": whole.cycle_s_p95,
        "picks_per_hour": whole.picks_per_hour,
        "compute_s_median": whole.compute_s_median,
        "phase_s_median": phase_medians(phases),
    }


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("cycle", help="a pick's time by phase, default and collaborative motion")
    p.add_argument("--seeds", type=int, default=4, help="sessions of four objects per profile (default 4)")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not 1 <= args.seeds <= 1000:
        print(f"bench cycle: --seeds must be in [1, 1000], got {args.seeds}", file=sys.stderr)
        return 2
    report = {name: run_profile(cfg, range(args.seeds)) for name, cfg in profiles().items()}
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    names: list[str] = []
    for r in report.values():
        names.extend(n for n in r["phase_s_median"] if n not in names)
    # In the tree's order (a phase first seen late, as the descent that a blended approach
    # leaves nothing to, is still printed in its place); the others after them.
    from bt_grasp.trees.pick_and_place import pick_object

    steps = [c.name for c in pick_object(CellConfig()).children]
    names.sort(key=lambda n: steps.index(n) if n in steps else len(steps))
    print(
        "a pick's phases, median seconds in an attempt (cell clock, the software's compute"
        f" charged as measured on this machine; {args.seeds} sessions of {len(BELT)} objects)"
    )
    print(f"{'phase':34}" + "".join(f"{k:>15}" for k in report))
    for n in names:
        print(f"{n:34}" + "".join(f"{r['phase_s_median'].get(n, 0.0):15.2f}" for r in report.values()))
    for key, label in (
        ("cycle_s_median", "cycle, median (s)"),
        ("cycle_s_p95", "cycle, p95 (s)"),
        ("picks_per_hour", "successful picks per hour"),
        ("compute_s_median", "compute charged, median (s)"),
        ("succeeded", "succeeded"),
        ("attempts", "attempts"),
        ("false_successes", "false successes"),
    ):
        print(f"{label:34}" + "".join(f"{r[key]!s:>15}" for r in report.values()))
    return 0
