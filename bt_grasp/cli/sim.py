"""``bt-grasp sim``: the simulated cell's objects and camera.

``bt-grasp sim objects [--json]`` lists the objects (JSON: a list of names).

``bt-grasp sim render --object NAME --area N [--seed S] [--config FILE] [--faults NAME=P,...]
--out FRAME.png [--json]`` places the object in belt area N (1 at the belt's far end, next to
the reach limit) with a seeded random pose, writes one camera frame (1936 x 1216 mono8 PNG, the
frame ``bt-grasp plan`` reads) and prints the ground truth; with ``--json`` it is one object::

    {"object": NAME, "area": N, "x": m, "y": m, "yaw": rad}

(robot base frame; x, y the centre of the object's footprint, yaw about the vertical in
[-pi, pi)). Exit 2 with one line on stderr for an unknown object or area (the message lists
the valid ones), a bad config or an unwritable output file.

``bt-grasp sim grasp --object NAME [--area N] [--seed S] (--grasp U1,V1,U2,V2 | --plan
novel|thesis|baseline) [--hold S] [--config FILE] [--json]`` places the object as ``sim render``
does and executes one grasp on it, the two contacts given in the camera's pixels (or planned
on a camera frame): pre-shape, descend, close, check the taxels, lift, carry, hold
(drivers/sim/grasp_trial.py; the physics: docs/sim_physics.md). With ``--json`` one object::

    {"lifted", "held_s", "slip_mm", "rotation_deg", "dropped", "cause", "detail",
     "pads": {"force_n": [2], "taxels": [14]}, "object", "area", "seed", "grasp_px",
     "robot": {"x", "y", "yaw", "width_m"} | null, "cell_time_s"}

``cause`` is null when the object was held to the end of the hold, else "perception",
"ik", "gripper" (nothing between the pads after the close), "slip" (left behind in the lift
or lost later: see ``lifted`` and ``dropped``) or "other" (an arm fault). Exit 0 whatever the
grasp's outcome; 2 for bad input (a malformed ``--grasp``, contacts wider than the gripper).

``bt-grasp sim outcomes --out RECORDS.csv [--objects simple|complex|all|A,B] [--areas 1,2,3,4] [--per-area N]
[--drawn K] [--hold S] [--rotations R] [--seed S] [--jobs N] [--config FILE] [--force]``: a
grasp-outcome campaign (drivers/sim/grasp_campaign.py, docs/grasp_models.md): ``--per-area``
scenes of every object in every area; on each the novel planner's grasp, the thesis method's and
``--drawn`` facing pairs drawn at random, each executed as ``sim grasp`` does; one row a trial
(the grasp's geometry, the taxels after the close, the outcome), the training records of
``bt-grasp train --model geometry|tactile``. Progress with rate and ETA on stderr.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import Any

from bt_grasp.cli import arguments
from bt_grasp.config import load_config, parse_faults
from bt_grasp.errors import InputError
from bt_grasp.outputs import Output, add_force_argument, check_outputs, write_bytes_atomic
from bt_grasp.vocabulary import METHODS


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sim",
        help="the simulated cell: list objects, render a camera frame",
        description=__doc__.split("\n\n")[0],
    )
    sim_sub = p.add_subparsers(dest="sim_command", metavar="SIM_COMMAND", parser_class=type(p))
    sim_sub.required = True
    o = sim_sub.add_parser("objects", help="list the objects")
    o.add_argument("--json", action="store_true", help="a JSON list of names on stdout")
    o.set_defaults(func=run_objects)
    r = sim_sub.add_parser("render", help="place one object and write a camera frame")
    # Names and areas are checked by the sim (exit 2 naming the valid ones), not by argparse's
    # choices, so that the message is the same one the Python API gives.
    r.add_argument("--object", required=True, metavar="NAME", help="object name (see: sim objects)")
    r.add_argument("--area", required=True, metavar="N", help="belt area, 1 (far end) to 4")
    arguments.add_seed_argument(r, "pose seed")
    r.add_argument("--config", metavar="FILE", default=None, help="cell config (TOML)")
    r.add_argument(
        "--faults", metavar="NAME=P,...", default="", help="fault probabilities, e.g. camera_drop=0.5"
    )
    r.add_argument("--out", required=True, metavar="FRAME.png", help="where to write the frame")
    r.add_argument("--json", action="store_true", help="the ground truth as JSON on stdout")
    add_force_argument(r)
    r.set_defaults(func=run_render)
    g = sim_sub.add_parser(
        "grasp", help="execute one grasp in the simulated cell and report what physics made of it"
    )
    g.add_argument("--object", required=True, metavar="NAME", help="object name (see: sim objects)")
    g.add_argument("--area", default="3", metavar="N", help="belt area, 1 (far end) to 4 (default 3)")
    g.add_argument("--seed", type=int, default=0, metavar="S", help="pose seed (default 0)")
    how = g.add_mutually_exclusive_group(required=True)
    how.add_argument("--grasp", metavar="U1,V1,U2,V2", help="the two contact points, camera pixels")
    how.add_argument(
        "--plan", metavar="METHOD", help=f"plan the grasp on a camera frame: {', '.join(METHODS)}"
    )
    g.add_argument(
        "--hold", type=float, default=None, metavar="S", help="hold time, s (default sim.trial_hold_s)"
    )
    g.add_argument("--config", metavar="FILE", default=None, help="cell config (TOML)")
    g.add_argument("--json", action="store_true", help="the outcome as one JSON object on stdout")
    g.set_defaults(func=run_grasp)
    c = sim_sub.add_parser(
        "outcomes", help="a grasp-outcome campaign: the records the grasp models learn from"
    )
    c.add_argument("--out", required=True, metavar="RECORDS.csv", help="where to write the records")
    c.add_argument(
        "--objects", default="all", metavar="SET|A,B", help="simple, complex, all (default) or object names"
    )
    c.add_argument(
        "--areas", default="1,2,3,4", metavar="1,2", help="comma-separated belt areas (default: all)"
    )
    c.add_argument(
        "--per-area",
        type=arguments.int_in(1, 10000),
        default=4,
        metavar="N",
        help="scenes per object and area (default 4)",
    )
    c.add_argument(
        "--drawn",
        type=arguments.int_in(0, 1000),
        default=8,
        metavar="K",
        help="random facing pairs per scene (default 8)",
    )
    c.add_argument(
        "--hold",
        type=arguments.float_in(0.0, 600.0),
        default=3.0,
        metavar="S",
        help="hold time of a trial, s (default 3)",
    )
    c.add_argument(
        "--rotations",
        type=arguments.int_in(1, 3600),
        default=18,
        metavar="R",
        help="search rotations the pairs are drawn from (default 18)",
    )
    arguments.add_seed_argument(c, "campaign seed")
    c.add_argument(
        "--jobs", type=arguments.int_in(1, 256), default=1, metavar="N", help="worker processes (default 1)"
    )
    c.add_argument("--config", metavar="FILE", default=None, help="cell config (TOML)")
    add_force_argument(c)
    c.set_defaults(func=run_outcomes)


def run_objects(args: argparse.Namespace) -> int:
    from bt_grasp.drivers.sim.objects import OBJECT_NAMES

    if args.json:
        print(json.dumps(list(OBJECT_NAMES)))
    else:
        print("\n".join(OBJECT_NAMES))
    return 0


def _parse_area(text: str, n_areas: int) -> int:
    from bt_grasp.drivers.sim.cell import check_area

    try:
        area: int | str = int(text)
    except ValueError:
        area = text  # check_area names it and the valid choices
    check_area(area, n_areas)  # type: ignore[arg-type]
    return int(area)


def run_render(args: argparse.Namespace) -> int:
    import cv2

    from bt_grasp.drivers.sim.cell import SimCell, check_object_name

    cfg = load_config(args.config)
    check_object_name(args.object)
    area = _parse_area(args.area, len(cfg.sim.belt_areas_m))
    if args.faults:
        cfg = dataclasses.replace(cfg, faults=dataclasses.replace(cfg.faults, **parse_faults(args.faults)))
    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise InputError(f"{out}: --out must be a .png file")
    check_outputs([Output(out, "--out")], {"--config": args.config}, force=args.force)
    cell = SimCell(cfg, seed=args.seed)
    cell.connect()
    try:
        truth = cell.spawn([(args.object, area)], seed=args.seed)[0]
        frame = cell.camera.grab()
    finally:
        cell.disconnect()
    if frame is None:
        raise InputError("the camera dropped the frame (camera_drop fault): nothing written")
    ok, png = cv2.imencode(".png", frame.image)
    if not ok:
        raise InputError(f"{out}: cannot encode the frame as PNG")
    write_bytes_atomic(out, png.tobytes(), "--out")
    result = {"object": truth.name, "area": area, "x": truth.x_m, "y": truth.y_m, "yaw": truth.yaw_rad}
    if args.json:
        print(json.dumps(result))
    else:
        print(
            f"{truth.name} in area {area}: x {truth.x_m:.4f} m, y {truth.y_m:.4f} m, "
            f"yaw {truth.yaw_rad:.4f} rad -> {out}"
        )
    return 0


def run_grasp(args: argparse.Namespace) -> int:
    from bt_grasp.drivers.sim.cell import check_object_name
    from bt_grasp.drivers.sim.grasp_trial import GraspTrialRunner, PixelContacts

    cfg = load_config(args.config)
    check_object_name(args.object)
    area = _parse_area(args.area, len(cfg.sim.belt_areas_m))
    contacts = PixelContacts.parse(args.grasp) if args.grasp is not None else None
    with GraspTrialRunner(cfg) as runner:
        trial = runner.run(
            args.object, area, args.seed, contacts=contacts, method=args.plan, hold_s=args.hold
        )
    if args.json:
        print(json.dumps(trial.to_json()))
        return 0
    f0, f1 = trial.pads.force_n
    verdict = "held" if trial.held else f"failed ({trial.cause})"
    print(
        f"{trial.object} in area {area}, seed {args.seed}: {verdict}: {trial.detail}\n"
        f"lifted {trial.lifted}, held {trial.held_s:.2f} s, slip {trial.slip_mm:.2f} mm, "
        f"turned {trial.rotation_deg:.1f} deg, dropped {trial.dropped}; pads {f0:.1f} N, {f1:.1f} N"
    )
    return 0


def run_outcomes(args: argparse.Namespace) -> int:
    import csv
    import io
    import sys

    from bt_grasp.drivers.sim.grasp_campaign import COLUMNS, CampaignSpec, campaign_scenes, run_campaign
    from bt_grasp.experiment import parse_areas, parse_objects
    from bt_grasp.progress import Progress

    cfg = load_config(args.config)
    objects = parse_objects(args.objects)
    areas = parse_areas(args.areas)
    out = Path(args.out)
    if out.suffix.lower() != ".csv":
        raise InputError(f"{out}: --out must be a .csv file")
    check_outputs([Output(out, "--out")], {"--config": args.config}, force=args.force)
    scenes = campaign_scenes(objects, areas, args.per_area, args.seed)
    spec = CampaignSpec(cfg, drawn=args.drawn, hold_s=args.hold, rotations=args.rotations)
    progress = Progress(sys.stderr, len(scenes), unit="scenes")
    held = [0, 0]

    def on_scene(scene: Any, rows: list[dict[str, Any]]) -> None:
        held[0] += sum(r["held"] for r in rows)
        held[1] += len(rows)
        progress.step(f"{scene.key}: {len(rows)} trials", tally=f"{held[0]}/{held[1]} held")

    rows = run_campaign(spec, scenes, jobs=args.jobs, on_scene=on_scene)
    progress.close()
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(COLUMNS), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    write_bytes_atomic(out, buf.getvalue().encode(), "--out")
    print(f"{len(rows)} trials of {len(scenes)} scenes, {held[0]} held -> {out}")
    return 0
