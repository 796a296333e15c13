"""Argument types every command shares: numbers checked as argparse reads them.

A bad number is refused by argparse itself, in one line naming the option, with exit 2
(``bt-grasp run: error: argument --seed: must be an integer in [0, 4294967295], got -1``),
before anything is loaded or written. Each range says where it comes from.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import Any

from bt_grasp.config.checks import CELL_EXTENT_M, SEED_MAX, SEED_MIN
from bt_grasp.errors import BtGraspError, ConfigError

# A run on a real cell picks a few thousand objects a day; a million attempts is a year.
MAX_PICKS = 1_000_000
# An experiment's trials are a few seconds each, times objects, areas and methods: 1000 per
# object and area is weeks of simulated picks (the thesis ran 5).
MAX_TRIALS_PER_AREA = 1000
# Worker processes each hold a simulated cell (about 300 MB): 64 is beyond any machine's use.
MAX_JOBS = 64
MAX_TREE_DEPTH = 1000  # the tree is 10 levels deep; deeper only means "everything"
MAX_ROTATIONS = 3600  # as [grasp] rotations: 0.05 degree steps
MAX_PORT = 65535


def int_in(low: int, high: int) -> Callable[[str], int]:
    """An argparse type: an integer in [low, high]."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be an integer in [{low}, {high}], got {text}")
        return value

    return parse


def float_in(low: float, high: float) -> Callable[[str], float]:
    """An argparse type: a finite number in [low, high] (NaN and infinities refused)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"'{text}' is not a finite number")
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be in [{low:g}, {high:g}], got {text}")
        return value

    return parse


seed = int_in(SEED_MIN, SEED_MAX)
picks = int_in(1, MAX_PICKS)
trials_per_area = int_in(1, MAX_TRIALS_PER_AREA)
jobs = int_in(1, MAX_JOBS)
tree_depth = int_in(0, MAX_TREE_DEPTH)
rotations = int_in(1, MAX_ROTATIONS)
port = int_in(0, MAX_PORT)
attempt = int_in(1, MAX_PICKS)
# A position in the cell, metres in the base frame; a yaw in two turns either way.
cell_coordinate_m = float_in(-CELL_EXTENT_M, CELL_EXTENT_M)
yaw_rad = float_in(-2 * math.pi, 2 * math.pi)


def add_seed_argument(p: argparse.ArgumentParser, help_text: str) -> None:
    p.add_argument(
        "--seed", metavar="S", type=seed, default=0, help=f"{help_text} (0..{SEED_MAX}; default 0)"
    )


def load_gate_model(model_option: str | None, model_path: str | None) -> Any:
    """The stability model of ``--model`` (its message names the file), else of the config's
    ``stability.model_path`` (named in the message: the file came from the config), else the
    bundled one."""
    from bt_grasp.stability import load_model

    if model_option is not None:
        return load_model(model_option)
    try:
        return load_model(model_path)
    except BtGraspError as exc:
        raise ConfigError(f"stability.model_path: {exc}") from None


def add_profile_argument(p: argparse.ArgumentParser) -> None:
    """``--profile ideal|realistic``: the simulated cell's profile (docs/realistic_cell.md);
    without it the config's ``[sim] profile``, else realistic."""
    from bt_grasp.config.profile import PROFILES

    p.add_argument(
        "--profile",
        choices=PROFILES,
        default=None,
        help="simulated cell: realistic (default, unless the config's [sim] profile says) or ideal",
    )
