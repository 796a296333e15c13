"""The held-out silhouettes benchmark: its annotations lie on the objects, its scenes are the
objects turned on the belt with their annotations turned alike, and it refuses bad input in a line."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pytest

from bt_grasp.bench import silhouettes as sil
from bt_grasp.config import CellConfig
from bt_grasp.datatypes import Grasp, GraspTerms
from bt_grasp.errors import InputError
from bt_grasp.rectangle_metric import is_correct
from bt_grasp.vocabulary import METHOD_NOVEL, METHOD_THESIS

needs_font = pytest.mark.skipif(
    not (sil.FONT_PATH.exists() and sil.CSS_PATH.exists()),
    reason="no Font Awesome: apt-get install fonts-font-awesome (.ci/run does)",
)


def _font():
    from PIL import ImageFont

    return ImageFont.truetype(str(sil.FONT_PATH), sil.FONT_SIZE_PX)


def _edge_distance(mask: np.ndarray, centre, u, t0: float, side: float) -> float:
    """How far from the point at t0 along u the silhouette's nearest edge lies on this line."""

    def on(t: float) -> bool:
        x, y = np.rint(np.asarray(centre) + t * u).astype(int)
        return bool(0 <= x < mask.shape[1] and 0 <= y < mask.shape[0] and mask[y, x])

    for d in sorted(np.arange(-40.0, 40.01, 0.5), key=abs):
        t = t0 + side * d
        if on(t) != on(t + side * 0.5):
            return abs(d)
    return math.inf


@needs_font
def test_every_annotated_contact_lies_on_an_edge_of_its_object():
    # Annotated by eye on a 10 px grid: each contact within 12 px of the silhouette's edge
    # along its closing line, and most much nearer (a row off the object would fail).
    codes = sil.glyph_codes(sil.CSS_PATH.read_text())
    font = _font()
    distances = []
    for name, sections in sil.bundled_sections().items():
        mask = sil.glyph_mask(font, codes[name])
        for s in sections:
            a = math.radians(s.angle_deg)
            u = np.array([math.cos(a), math.sin(a)])
            for side in (-1.0, 1.0):
                d = _edge_distance(mask, s.center_px, u, side * s.width_px / 2, side)
                assert d <= 12.0, f"{name}: contact {side:+.0f} of {s} is {d} px from an edge"
                distances.append(d)
    assert np.median(distances) <= 2.0


@needs_font
def test_a_glyph_is_one_solid_object_that_fits_the_gripper_somewhere():
    codes = sil.glyph_codes(sil.CSS_PATH.read_text())
    mask = sil.glyph_mask(_font(), codes["wrench"])
    n, _ = __import__("cv2").connectedComponents(mask)
    assert n == 2  # the background and one object: the closing joined the drawn handle and head
    ys, xs = np.nonzero(mask)
    assert 60 <= np.ptp(xs) <= 130 and 60 <= np.ptp(ys) <= 130


@needs_font
def test_scenes_turn_the_annotations_with_the_object():
    cfg = CellConfig()
    sections = {k: v for k, v in sil.bundled_sections().items() if k in ("spoon", "lock", "key")}
    scenes = sil.build_scenes(sections, poses=3, seed=4, cfg=cfg)
    assert len(scenes) == 9 and [s.pose_deg for s in scenes][0::3] == [0.0, 0.0, 0.0]
    for upright, turned in zip(scenes[0::3] * 2, scenes[1::3] + scenes[2::3]):
        assert upright.name == turned.name
        ys, _ = np.nonzero(turned.image)
        assert np.ptp(ys) + 1 <= sil.MAX_POSE_HEIGHT_PX
        assert len(turned.annotated) == len(upright.annotated)
        # Each annotated rectangle's corners, turned about the object's centre by the pose, are
        # the turned scene's: and what lies under them (object or belt) is the same in both.
        a = math.radians(-turned.pose_deg)  # cv2 turns counter-clockwise as seen, y down
        rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        pivot = np.array(sil.belt_centre(roi_px=cfg.perception.roi_px)) - 0.5
        for r0, r1 in zip(upright.annotated, turned.annotated):
            c0 = np.array(r0.center_px)
            np.testing.assert_allclose(rot @ (c0 - pivot) + pivot, r1.center_px, atol=1e-6)
            d = math.degrees(r1.angle_rad - r0.angle_rad - a) % 360.0
            assert min(d, 360.0 - d) < 1e-6
            for p0, p1 in zip(r0.corners(), r1.corners()):
                np.testing.assert_allclose(rot @ (p0 - pivot) + pivot, p1, atol=1e-3)
        for v, u in zip(*np.nonzero(upright.image[::7, ::7])):
            p = rot @ (np.array([u * 7, v * 7]) - pivot) + pivot
            assert turned.image[int(round(p[1])), int(round(p[0]))] > 0 or _near_edge(
                upright.image, u * 7, v * 7
            )


def _near_edge(image: np.ndarray, u: int, v: int) -> bool:
    """Nearest-neighbour turning moves an edge by a pixel: points there are not compared."""
    patch = image[v - 2 : v + 3, u - 2 : u + 3]
    return bool(patch.min() == 0)


def _grasp(p1, p2) -> Grasp:
    c = ((p1[0] + p2[0]) / 2, (p1[1] + p2[1]) / 2)
    d = math.dist(p1, p2)
    angle = math.atan2(p2[1] - p1[1], p2[0] - p1[0])
    return Grasp(METHOD_NOVEL, p1, p2, c, d, angle, 0.0, 1.0, GraspTerms(1.0, 1.0, 1.0))


@needs_font
def test_a_grasp_on_an_annotated_section_is_correct_and_one_across_it_is_not():
    cfg = CellConfig()
    scene = sil.build_scenes({"spoon": sil.bundled_sections()["spoon"]}, poses=1, seed=0, cfg=cfg)[0]
    r = scene.annotated[0]
    u = np.array([math.cos(r.angle_rad), math.sin(r.angle_rad)])
    half = (r.length_px - 2 * sil.OPENING_MARGIN_PX) / 2
    c = np.array(r.center_px)
    along = _grasp(tuple(c - half * u), tuple(c + half * u))
    assert is_correct(sil.planned_rectangle(along, cfg.grasp.pad_length_px), scene.annotated)
    v = np.array([-u[1], u[0]])
    across = _grasp(tuple(c - half * v), tuple(c + half * v))
    assert not is_correct(sil.planned_rectangle(across, cfg.grasp.pad_length_px), scene.annotated)


@needs_font
def test_novel_chooses_better_than_the_thesis_on_both_halves():
    # The documented comparison (docs/planner.md): on the dev and the held-out glyphs alike.
    cfg = CellConfig()
    scenes = sil.build_scenes(sil.bundled_sections(), poses=1, seed=0, cfg=cfg)
    for split in sil.SPLITS:
        part = [s for s in scenes if s.split == split]
        judged = [sil.judge(s, cfg) for s in part]
        novel = sum(j[METHOD_NOVEL].correct for j in judged)
        thesis = sum(j[METHOD_THESIS].correct for j in judged)
        assert novel > thesis, split


def test_annotation_table_errors_name_the_file_and_line():
    with pytest.raises(InputError, match="grasps.csv: columns must be"):
        sil.read_sections("name,x\nkey,1\n", "grasps.csv")
    with pytest.raises(InputError, match="grasps.csv: line 3: every column but name must be a number"):
        sil.read_sections(
            "name,cx,cy,angle_deg,width_px,strip_px,pass\nkey,1,2,3,4,5,1\nkey,a,2,3,4,5,1\n", "grasps.csv"
        )


def _args(**kw) -> argparse.Namespace:
    base = {"poses": 1, "seed": 0, "passes": 2, "glyphs": None, "sheet": None, "force": False, "json": False}
    return argparse.Namespace(**{**base, **kw})


def test_without_the_font_one_line_and_exit_2(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(sil, "FONT_PATH", tmp_path / "missing.ttf")
    assert sil.run(_args()) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "apt-get install fonts-font-awesome" in err[0]


def test_an_existing_sheet_is_kept_without_force(capsys, tmp_path: Path):
    sheet = tmp_path / "sheet.png"
    sheet.write_bytes(b"mine")
    assert sil.run(_args(sheet=sheet)) == 2
    assert sheet.read_bytes() == b"mine"
    assert "already exists (use --force" in capsys.readouterr().err
    assert sil.run(_args(sheet=tmp_path / "no" / "sheet.png")) == 2  # checked before the work
    assert "no such folder" in capsys.readouterr().err
    assert sil.run(_args(poses=0)) == 2
    assert sil.run(_args(glyphs="key,teapot")) == 2
    assert "--glyphs: not annotated: teapot" in capsys.readouterr().err


def test_a_glyph_too_large_for_the_belt_in_any_pose_is_refused_by_name():
    square = np.ones((sil.CANVAS_PX, sil.CANVAS_PX), np.uint8)  # 200 px tall whichever way it turns
    assert sil.pose_angles(1, square, "slab", seed=0) == [0.0]  # upright is as the table has it
    with pytest.raises(InputError, match="glyph slab: no pose on the belt"):
        sil.pose_angles(2, square, "slab", seed=0)


@needs_font
def test_a_reader_that_stops_early_gets_no_traceback():
    # `python -m bt_grasp.bench silhouettes | head -0`: the reader has gone before the first
    # line (closed at once; the benchmark computes for a second before it prints).
    import subprocess
    import sys

    proc = subprocess.Popen(
        [sys.executable, "-m", "bt_grasp.bench", "silhouettes", "--poses", "1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 1
    assert "Traceback" not in err
