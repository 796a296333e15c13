"""``python -m bt_grasp.bench silhouettes``: the planners on held-out object silhouettes.

Shapes no test names and no weight was fitted on: the filled glyphs of everyday objects in
the Font Awesome 4.7 icon font (Debian's ``fonts-font-awesome``; a wrench, a key, a mug, a
lock, a spoon, binoculars ...), each rendered once at one scale for the whole set (120 px
font size: objects 60-120 px across, the gripper opens 100 px), small drawing gaps closed (a
7 px closing: a real object's mask has no hairline cuts) and its largest part kept. Each
glyph is placed on the belt upright and in ``--poses`` - 1 more seeded rotations.

The grasps a person would accept for the parallel gripper were annotated by eye on the
upright glyphs in ``silhouette_grasps.csv``, the first pass before any planner was run on them
(docs/planner.md gives the protocol, the second pass and the dev / held-out split of the
glyphs): one row a graspable section, its centre, closing-line angle and width in
the glyph's 200 px canvas, and how far the fingers may slide along it (``strip_px``, one
annotated rectangle every 8 px of it). An annotated rectangle is the width plus 16 px long
(each finger 8 px of opening beyond its contact) and ``pad_length_px`` high; a planned grasp
is measured the same way (its contacts' distance plus 16 px, the same height, whatever
opening the planner commands), so the metric judges where the fingers go, not the pre-shape.
The score is the grasp datasets' rectangle metric (:mod:`bt_grasp.rectangle_metric`).

Printed: each method's share of correct choices, the share of scenes where one of its ranked
candidates (up to ``grasp.top_k``) is correct, and each miss of the novel planner. ``--sheet``
draws every scene with the annotations and the novel and thesis choices.
"""

from __future__ import annotations

import argparse
import csv
import functools
import io
import json
import math
import re
import sys
import zlib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from bt_grasp.config import CellConfig
from bt_grasp.datatypes import Grasp
from bt_grasp.errors import BtGraspError, InputError
from bt_grasp.inputs import read_input_text
from bt_grasp.outputs import Output, check_outputs, write_bytes_atomic
from bt_grasp.perception import detect
from bt_grasp.rectangle_metric import GraspRectangle, is_correct
from bt_grasp.scene import plan_object
from bt_grasp.testing_scenes import OBJECT_GREY, belt_centre, blank_frame
from bt_grasp.vocabulary import METHOD_BASELINE, METHOD_NOVEL, METHOD_THESIS

FONT_PATH = Path("/usr/share/fonts/truetype/font-awesome/fontawesome-webfont.ttf")
CSS_PATH = Path("/usr/share/fonts-font-awesome/css/font-awesome.css")
FONT_SIZE_PX = 120
CANVAS_PX = 200  # the annotations' frame: the glyph anchored at the canvas centre
CLOSING_PX = 7
OPENING_MARGIN_PX = 8.0  # each finger's opening beyond its contact, in the metric's rectangles
STRIP_STEP_PX = 8.0
MAX_POSE_HEIGHT_PX = 140  # a rotated glyph must lie on the 166 px belt with room to spare
MAX_POSE_DRAWS = 1000
METHODS_COMPARED = (METHOD_NOVEL, METHOD_THESIS, METHOD_BASELINE)
ANNOTATIONS = "silhouette_grasps.csv"
SPLITS = ("dev", "held-out")
_CSS_RULE = re.compile(r'((?:\.fa-[a-z0-9-]+:before,?\s*)+)\{\s*content:\s*"\\([0-9a-f]+)"')


@dataclass(frozen=True)
class Section:
    """One annotated graspable section of an upright glyph, in its canvas's pixels."""

    name: str
    center_px: tuple[float, float]
    angle_deg: float
    width_px: float
    strip_px: float
    annotation_pass: int  # 1: the first pass; 2: added by the second (docs/planner.md)


@dataclass(frozen=True)
class Scene:
    name: str
    split: str  # "dev" or "held-out" (see split_of)
    pose_deg: float
    image: np.ndarray
    annotated: tuple[GraspRectangle, ...]


def read_sections(text: str, source: str, passes: int = 2) -> dict[str, list[Section]]:
    """The annotation table by glyph name, the rows of the first ``passes`` annotation passes;
    a malformed row is one clear error naming its line."""
    out: dict[str, list[Section]] = {}
    rows = csv.DictReader(io.StringIO(text))
    want = ["name", "cx", "cy", "angle_deg", "width_px", "strip_px", "pass"]
    if rows.fieldnames != want:
        raise InputError(f"{source}: columns must be {','.join(want)}, got {rows.fieldnames}")
    for line, row in enumerate(rows, start=2):
        try:
            s = Section(
                row["name"],
                (float(row["cx"]), float(row["cy"])),
                float(row["angle_deg"]),
                float(row["width_px"]),
                float(row["strip_px"]),
                int(row["pass"]),
            )
        except (TypeError, ValueError):
            raise InputError(f"{source}: line {line}: every column but name must be a number") from None
        if s.annotation_pass <= passes:
            out.setdefault(s.name, []).append(s)
    return out


def bundled_sections(passes: int = 2) -> dict[str, list[Section]]:
    text = resources.files("bt_grasp.bench").joinpath(ANNOTATIONS).read_text(encoding="utf-8")
    return read_sections(text, ANNOTATIONS, passes)


def glyph_codes(css_text: str) -> dict[str, int]:
    """Font Awesome's icon names to their code points, from its stylesheet."""
    codes: dict[str, int] = {}
    for names, code in _CSS_RULE.findall(css_text):
        for name in re.findall(r"\.fa-([a-z0-9-]+):before", names):
            codes[name] = int(code, 16)
    return codes


def glyph_mask(font, code: int) -> np.ndarray:
    """The glyph's silhouette in its canvas (uint8 0/1): gaps closed, the largest part kept."""
    from PIL import Image, ImageDraw

    im = Image.new("L", (CANVAS_PX, CANVAS_PX), 0)
    ImageDraw.Draw(im).text((CANVAS_PX // 2, CANVAS_PX // 2), chr(code), font=font, fill=255, anchor="mm")
    drawn = (np.asarray(im) > 127).astype(np.uint8)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (CLOSING_PX, CLOSING_PX))
    closed = cv2.morphologyEx(drawn, cv2.MORPH_CLOSE, kernel)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(closed, connectivity=8)
    if n < 2:
        raise InputError(f"glyph U+{code:04X}: renders empty")
    largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return (labels == largest).astype(np.uint8)


def section_rectangles(section: Section, height_px: float, transform: np.ndarray) -> list[GraspRectangle]:
    """A section's annotated rectangles, one every STRIP_STEP_PX along it, mapped by ``transform``."""
    a = math.radians(section.angle_deg)
    u = np.array([math.cos(a), math.sin(a)])
    v = np.array([-math.sin(a), math.cos(a)])
    n = max(1, int(math.ceil(section.strip_px / STRIP_STEP_PX)) + 1)
    offsets = np.linspace(-section.strip_px / 2, section.strip_px / 2, n) if section.strip_px > 0 else [0.0]
    lin, shift = transform[:, :2], transform[:, 2]
    tu = lin @ u
    angle = math.atan2(tu[1], tu[0])
    out = []
    for t in offsets:
        c = lin @ (np.array(section.center_px) + t * v) + shift
        out.append(
            GraspRectangle(
                (float(c[0]), float(c[1])), angle, section.width_px + 2 * OPENING_MARGIN_PX, height_px
            )
        )
    return out


def planned_rectangle(g: Grasp, height_px: float) -> GraspRectangle:
    p1, p2 = np.array(g.p1_px), np.array(g.p2_px)
    d = p2 - p1
    c = (p1 + p2) / 2
    length = float(np.hypot(*d)) + 2 * OPENING_MARGIN_PX
    return GraspRectangle((float(c[0]), float(c[1])), math.atan2(d[1], d[0]), length, height_px)


@functools.cache
def _bundled_names() -> tuple[str, ...]:
    return tuple(sorted(bundled_sections()))


def split_of(name: str) -> str:
    """Alternate glyphs in the table's name order: "dev" ones may be looked at while improving
    a planner, "held-out" ones only measured."""
    return "dev" if _bundled_names().index(name) % 2 == 0 else "held-out"


def pose_angles(count: int, mask: np.ndarray, name: str, seed: int) -> list[float]:
    """Upright, then ``count`` - 1 rotations that keep the glyph on the belt, drawn from a
    generator seeded by ``seed`` and the glyph's name (the same whatever else is run)."""
    rng = np.random.default_rng([seed, zlib.crc32(name.encode())])
    angles = [0.0]
    for _ in range(MAX_POSE_DRAWS):
        if len(angles) == count:
            return angles
        angle = float(rng.uniform(0.0, 360.0))
        rotated = cv2.warpAffine(mask, _rotation(angle), (CANVAS_PX, CANVAS_PX), flags=cv2.INTER_NEAREST)
        ys = np.nonzero(rotated.any(axis=1))[0]
        if ys.size and ys[-1] - ys[0] + 1 <= MAX_POSE_HEIGHT_PX:
            angles.append(angle)
    if len(angles) < count:
        raise InputError(f"glyph {name}: no pose on the belt in {MAX_POSE_DRAWS} draws (too large)")
    return angles


def _rotation(angle_deg: float) -> np.ndarray:
    c = (CANVAS_PX / 2 - 0.5, CANVAS_PX / 2 - 0.5)
    return cv2.getRotationMatrix2D(c, angle_deg, 1.0)


def canvas_origin_px(cfg: CellConfig) -> tuple[int, int]:
    """Where a glyph's canvas lies in the frame (its top-left pixel): centred on the belt."""
    cu, cv = belt_centre(roi_px=cfg.perception.roi_px)
    return int(cu - CANVAS_PX / 2), int(cv - CANVAS_PX / 2)


def build_scenes(sections: dict[str, list[Section]], poses: int, seed: int, cfg: CellConfig) -> list[Scene]:
    """Every annotated glyph in every pose, alone on the belt of a full frame."""
    from PIL import ImageFont

    for path, package in ((FONT_PATH, "font"), (CSS_PATH, "stylesheet")):
        if not path.exists():
            raise InputError(f"{path}: no Font Awesome {package} (apt-get install fonts-font-awesome)")
    codes = glyph_codes(read_input_text(CSS_PATH, "stylesheet"))
    unknown = sorted(set(sections) - set(codes))
    if unknown:
        raise InputError(f"{ANNOTATIONS}: no such Font Awesome glyph: {', '.join(unknown)}")
    font = ImageFont.truetype(str(FONT_PATH), FONT_SIZE_PX)
    masks = {name: glyph_mask(font, codes[name]) for name in sections}
    p = cfg.perception
    u0, v0 = canvas_origin_px(cfg)
    scenes = []
    for name, mask in masks.items():
        for angle in pose_angles(poses, mask, name, seed):
            rot = _rotation(angle)
            rotated = cv2.warpAffine(mask, rot, (CANVAS_PX, CANVAS_PX), flags=cv2.INTER_NEAREST)
            frame = blank_frame((p.frame_height_px, p.frame_width_px))
            frame[v0 : v0 + CANVAS_PX, u0 : u0 + CANVAS_PX][rotated > 0] = OBJECT_GREY
            to_frame = rot.copy()
            to_frame[:, 2] += (u0, v0)
            rects = [
                r for s in sections[name] for r in section_rectangles(s, cfg.grasp.pad_length_px, to_frame)
            ]
            scenes.append(Scene(name, split_of(name), angle, frame, tuple(rects)))
    return scenes


@dataclass(frozen=True)
class Outcome:
    method: str
    chosen: Grasp | None
    correct: bool
    any_candidate_correct: bool
    reason: str


def judge(scene: Scene, cfg: CellConfig, methods: tuple[str, ...] = METHODS_COMPARED) -> dict[str, Outcome]:
    """Each method's choice on the scene against its annotations (the frame detected once)."""
    perception = detect(scene.image, cfg.perception)
    target = perception.target()
    h = cfg.grasp.pad_length_px
    out = {}
    for method in methods:
        plan = None if target is None else plan_object(target, perception, cfg, method)
        if plan is None or plan.best is None:
            reason = plan.reason if plan is not None else "no object found"
            out[method] = Outcome(method, None, False, False, reason)
            continue
        correct = is_correct(planned_rectangle(plan.best, h), scene.annotated)
        any_ok = correct or any(is_correct(planned_rectangle(g, h), scene.annotated) for g in plan.candidates)
        out[method] = Outcome(method, plan.best, correct, any_ok, "")
    return out


def add_scene_arguments(p: argparse.ArgumentParser) -> None:
    """The scenes' options (shared with ``bench ceiling``): --poses and --seed."""
    p.add_argument("--poses", type=int, default=3, help="poses per glyph: upright and N-1 seeded rotations")
    p.add_argument("--seed", type=int, default=0, help="seed of the rotations")


def check_scene_arguments(args: argparse.Namespace) -> None:
    if args.poses < 1:
        raise InputError(f"--poses: must be >= 1, got {args.poses}")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("silhouettes", help="the planners on held-out object silhouettes (rectangle metric)")
    add_scene_arguments(p)
    p.add_argument(
        "--passes",
        type=int,
        choices=(1, 2),
        default=2,
        help="annotations of the first pass only, or of both (default 2; docs/planner.md)",
    )
    p.add_argument("--glyphs", help="only these annotated glyphs, comma-separated (default: all)")
    p.add_argument("--sheet", type=Path, help="draw every scene with its annotations and choices (PNG)")
    p.add_argument("--force", action="store_true", help="overwrite --sheet if it exists")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        check_scene_arguments(args)
        if args.sheet is not None:
            check_outputs([Output(args.sheet, "--sheet")], force=args.force)
        cfg = CellConfig()
        sections = bundled_sections(args.passes)
        if args.glyphs:
            wanted = [g.strip() for g in args.glyphs.split(",") if g.strip()]
            unknown = [g for g in wanted if g not in sections]
            if unknown:
                raise InputError(f"--glyphs: not annotated: {', '.join(unknown)} (see {ANNOTATIONS})")
            sections = {g: sections[g] for g in wanted}
        scenes = build_scenes(sections, args.poses, args.seed, cfg)
        results = [judge(s, cfg) for s in scenes]
        if args.sheet is not None:
            draw_sheet(scenes, results, cfg, args.sheet)
    except BtGraspError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    splits = {"all": [True] * len(scenes), **{k: [sc.split == k for sc in scenes] for k in SPLITS}}
    summary: dict[str, dict[str, Any]] = {
        split: {
            "scenes": sum(keep),
            **{
                m: {
                    "correct": sum(r[m].correct for r, k in zip(results, keep) if k),
                    "candidate_correct": sum(r[m].any_candidate_correct for r, k in zip(results, keep) if k),
                    "no_grasp": sum(r[m].chosen is None for r, k in zip(results, keep) if k),
                }
                for m in METHODS_COMPARED
            },
        }
        for split, keep in splits.items()
    }
    misses = [
        {
            "glyph": s.name,
            "split": s.split,
            "pose_deg": round(s.pose_deg, 1),
            "reason": r[METHOD_NOVEL].reason,
        }
        for s, r in zip(scenes, results)
        if not r[METHOD_NOVEL].correct
    ]
    glyphs = len({s.name for s in scenes})
    if args.json:
        print(
            json.dumps(
                {
                    "glyphs": glyphs,
                    "poses": args.poses,
                    "seed": args.seed,
                    "passes": args.passes,
                    "splits": summary,
                    "novel_misses": misses,
                },
                indent=2,
            )
        )
        return 0
    print(
        f"{len(scenes)} scenes: {glyphs} glyphs x {args.poses} poses (seed {args.seed}), annotation "
        f"passes 1-{args.passes}; the rectangle "
        f"metric (IoU > 0.25, closing lines within 30 degrees); correct choices, and in brackets "
        f"scenes where one of the ranked candidates is correct"
    )
    heads = "".join(f"{name + ' (' + str(v['scenes']) + ')':>24}" for name, v in summary.items())
    print(f"{'method':10}{heads}{'no grasp':>10}")
    for m in METHODS_COMPARED:
        cells = []
        for v in summary.values():
            n, row = v["scenes"], v[m]
            if n == 0:
                cells.append("-")
                continue
            cells.append(f"{100 * row['correct'] / n:7.1f}% ({100 * row['candidate_correct'] / n:5.1f}%)")
        print(f"{m:10}" + "".join(f"{c:>24}" for c in cells) + f"{summary['all'][m]['no_grasp']:10d}")
    for miss in misses:
        why = f": {miss['reason']}" if miss["reason"] else ""
        print(f"novel missed {miss['glyph']} ({miss['split']}) at {miss['pose_deg']} deg{why}")
    return 0


def draw_sheet(scenes: list[Scene], results: list[dict[str, Outcome]], cfg: CellConfig, path: Path) -> None:
    """Every scene's crop: annotations green, the novel choice red, the thesis's blue."""
    cols = 8
    cell = CANVAS_PX
    rows = (len(scenes) + cols - 1) // cols
    sheet = np.full((rows * cell, cols * cell, 3), 255, np.uint8)
    u0, v0 = canvas_origin_px(cfg)
    for i, (scene, res) in enumerate(zip(scenes, results)):
        crop = scene.image[v0 : v0 + cell, u0 : u0 + cell]
        tile = np.where(crop[..., None] > 0, np.uint8(170), np.uint8(255)).repeat(3, axis=2)
        for r in scene.annotated:
            cv2.polylines(tile, [np.round(r.corners() - (u0, v0)).astype(np.int32)], True, (60, 170, 60), 1)
        for method, colour in ((METHOD_THESIS, (220, 90, 40)), (METHOD_NOVEL, (30, 30, 220))):
            g = res[method].chosen
            if g is not None:
                q = planned_rectangle(g, cfg.grasp.pad_length_px)
                cv2.polylines(tile, [np.round(q.corners() - (u0, v0)).astype(np.int32)], True, colour, 2)
        mark = "ok" if res[METHOD_NOVEL].correct else "MISS"
        cv2.putText(
            tile,
            f"{scene.name} {scene.pose_deg:.0f} {mark}",
            (3, 12),
            cv2.FONT_HERSHEY_PLAIN,
            0.8,
            (0, 0, 0),
            1,
        )
        r0, c0 = (i // cols) * cell, (i % cols) * cell
        sheet[r0 : r0 + cell, c0 : c0 + cell] = tile
        cv2.rectangle(sheet, (c0, r0), (c0 + cell - 1, r0 + cell - 1), (0, 0, 0), 1)
    ok, png = cv2.imencode(".png", sheet)
    if not ok:
        raise InputError(f"{path}: cannot encode the sheet as PNG")
    write_bytes_atomic(path, png.tobytes(), "--sheet")
