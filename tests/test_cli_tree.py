"""bt-grasp tree: the whole tree drawn in every format, no hardware touched."""

from __future__ import annotations

import shutil
import struct
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from bt_grasp.cli import main
from bt_grasp.config import CellConfig
from bt_grasp.trees.pick_and_place import create_root

NAMES = [n.name for n in create_root(CellConfig()).iterate()]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
# A landscape page is 1.41 wide for 1 high (A4, Letter 1.29); a picture much wider than that
# shrinks its 11 pt labels below reading size when printed or shown on a screen.
MAX_ASPECT = 1.8
needs_dot = pytest.mark.skipif(shutil.which("dot") is None, reason="graphviz 'dot' is not installed")


def _svg_texts(path: Path) -> list[tuple[str, str]]:
    svg = ET.parse(path).getroot()
    return [("".join(t.itertext()), t.get("font-family", "")) for t in svg.iter() if t.tag.endswith("text")]


@pytest.mark.parametrize("fmt", ["ascii", "unicode"])
def test_text_formats_list_every_node(fmt, capsys):
    assert main(["tree", "--format", fmt]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0] == "{-} Pick and place"
    assert len(out.splitlines()) == len(NAMES)
    for name in ("Safe?", "Acquire grasp", "Other IK seeds", "Re-close (<= 2)", "Arm fault recovery"):
        assert name in out


def test_unicode_draws_branches_and_ascii_indents(capsys):
    main(["tree", "--format", "unicode"])
    unicode = capsys.readouterr().out.splitlines()
    main(["tree", "--format", "ascii"])
    ascii_ = capsys.readouterr().out.splitlines()
    assert unicode[1] == "\u251c\u2500\u2500 --> Start attempt" and ascii_[1] == "    --> Start attempt"
    assert unicode[-1] == "\u2514\u2500\u2500 --> Record outcome"
    assert all(line.isascii() for line in ascii_)


@needs_dot
def test_svg_draws_every_node_once_with_a_title_and_a_legend(tmp_path, capsys):
    out = tmp_path / "tree.svg"
    assert main(["tree", "--format", "svg", "--out", str(out)]) == 0
    svg = ET.parse(out).getroot()
    title = next(t for t in svg.iter() if t.tag.endswith("title"))
    assert title.text == "Pick and place"
    texts = [t for t, _ in _svg_texts(out)]
    assert f"Pick and place: the bt-grasp behaviour tree ({len(NAMES)} nodes)" in texts
    assert "Legend" in texts and "{o}" in texts and "[-]" in texts
    assert not any("*" in t for t in texts)  # py_trees' marks for repeated names
    # graphviz titles each node's group with its DOT id: n<id> a behaviour, p<id> a panel's
    # reference to a wrapped subtree
    dot_ids = [
        next(c for c in g if c.tag.endswith("title")).text
        for g in svg.iter()
        if g.tag.endswith("g") and g.get("class") == "node"
    ]
    assert sorted(i for i in dot_ids if i.startswith("n")) == sorted(f"n{i}" for i in range(len(NAMES)))
    for name in ("Safe?", "Skip and say why", "Mark success", "Tactile check", "Open gripper"):
        assert name in texts
    assert f"({len(NAMES)} nodes)" in capsys.readouterr().err


def _font_file(family: str) -> str:
    return subprocess.run(
        ["fc-match", "--format=%{file}", family], capture_output=True, text=True, check=True
    ).stdout


@needs_dot
@pytest.mark.skipif(shutil.which("fc-match") is None, reason="fontconfig's fc-match is not installed")
def test_every_character_drawn_is_in_the_font_that_draws_it(tmp_path):
    from fontTools.ttLib import TTFont

    out = tmp_path / "tree.svg"
    assert main(["tree", "--format", "svg", "--out", str(out)]) == 0
    texts = _svg_texts(out)
    families = {f for _, f in texts}
    assert families == {"DejaVu Sans", "DejaVu Sans,Bold"} or families == {"DejaVu Sans"}
    cmap = TTFont(_font_file("DejaVu Sans")).getBestCmap()
    missing = {c for t, _ in texts for c in t if ord(c) not in cmap}
    assert not missing


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data.startswith(PNG_MAGIC)
    return struct.unpack(">II", data[16:24])


@needs_dot
def test_the_png_fits_a_landscape_page(tmp_path):
    png = tmp_path / "tree.png"
    assert main(["tree", "--format", "png", "--out", str(png)]) == 0
    width, height = _png_size(png)
    assert width / height <= MAX_ASPECT


@needs_dot
def test_depth_folds_subtrees_into_one_node(tmp_path, capsys):
    assert main(["tree", "--format", "ascii", "--depth", "2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines == [
        "{-} Pick and place",
        "    --> Start attempt",
        "    [o] Attempt",
        "        [-] Guarded pick [+86]",
        "        {-} Arm fault recovery [+31]",
        "    --> Record outcome",
    ]
    assert 86 + 31 + 6 == len(NAMES)
    out = tmp_path / "top.svg"
    assert main(["tree", "--format", "svg", "--depth", "2", "--out", str(out)]) == 0
    texts = [t for t, _ in _svg_texts(out)]
    assert "[+86 nodes]" in texts and "Safe?" not in texts
    assert main(["tree", "--depth", "-1"]) == 2


@needs_dot
def test_png_and_dot(tmp_path):
    png, dot = tmp_path / "tree.png", tmp_path / "tree.dot"
    assert main(["tree", "--format", "png", "--out", str(png)]) == 0
    assert png.read_bytes().startswith(PNG_MAGIC)
    assert main(["tree", "--format", "dot", "--out", str(dot)]) == 0
    assert dot.read_text().startswith('digraph "Pick and place" {')


def test_text_can_go_to_a_file(tmp_path):
    out = tmp_path / "tree.txt"
    assert main(["tree", "--format", "ascii", "--out", str(out)]) == 0
    assert len(out.read_text().splitlines()) == len(NAMES)


def test_a_picture_needs_out_and_a_writable_place(tmp_path, capsys):
    assert main(["tree", "--format", "svg"]) == 2
    assert capsys.readouterr().err.strip() == "bt-grasp tree: error: --format svg needs --out FILE"
    assert main(["tree", "--format", "png", "--out", str(tmp_path / "no" / "such" / "dir.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("bt-grasp tree: error: --out ")


def test_the_tree_follows_the_config(tmp_path, capsys):
    cfg = tmp_path / "cell.toml"
    cfg.write_text("[gripper]\nmax_close_retries = 0\n")
    assert main(["tree", "--format", "ascii", "--config", str(cfg)]) == 0
    out = capsys.readouterr().out
    assert "Re-close" not in out and "Give up on the gripper" in out


@needs_dot
def test_py_trees_render_draws_the_documented_entry_point(tmp_path):
    exe = Path(sys.executable).with_name("py-trees-render")
    assert exe.exists(), "py_trees installs py-trees-render beside the interpreter"
    proc = subprocess.run(
        [str(exe), "bt_grasp.trees.create_root"], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    assert {p.suffix for p in tmp_path.iterdir()} >= {".dot", ".png", ".svg"}
