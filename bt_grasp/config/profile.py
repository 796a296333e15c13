"""The simulated cell's profiles: ``ideal`` (the exact cell) and ``realistic`` (the real cell's
inexactness), and the effects a profile turns on.

``[sim] profile = "realistic"`` turns every effect of docs/realistic_cell.md on at once with
its default; each effect also has its own key in ``[sim]`` (:data:`EFFECT_KEYS`), which, when
given, wins over the profile, so one effect can be turned on alone (``profile = "ideal"``
and ``lens_k1 = -0.2286``) or off alone (``profile = "realistic"`` and ``lens_k1 = 0.0``).
Every default below and where it comes from: docs/realistic_cell.md#the-effects.

A key left out is None in :class:`~bt_grasp.config.cell.SimConfig` and means "the profile's
value"; :attr:`SimConfig.effects` resolves them into one :class:`CellEffects`, so a copy of a
config with another profile (``cfg.with_section("sim", profile="realistic")``) changes every
effect that was not given. An effect is a number within :data:`EFFECT_RANGES` or one word of
:data:`EFFECT_CHOICES`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

PROFILE_IDEAL = "ideal"
PROFILE_REALISTIC = "realistic"
PROFILES = (PROFILE_IDEAL, PROFILE_REALISTIC)

AREAS_DEFAULT = "default"  # sim.area_x_ranges_m, area 1 next to the reach limit
AREAS_THESIS = "thesis"  # the belt in four equal quarters, area 1 at its far end
AREA_SETS = (AREAS_DEFAULT, AREAS_THESIS)

# Whether the software's own compute costs cell time (docs/realistic_cell.md#compute-time):
# "measured": each tick of the tree advances the cell's clock by the time its computation took
# on this machine, as the real cell's wall clock runs while the software thinks (times then
# depend on the machine and its load); "off": the clock stops while the software computes
# (bit-reproducible).
COMPUTE_MEASURED = "measured"
COMPUTE_OFF = "off"
COMPUTE_CHARGES = (COMPUTE_MEASURED, COMPUTE_OFF)

# The banana's midline bends on this radius in the ideal cell (drivers/sim/objects.py: a
# 170 mm arc on 0.16 m subtends 61 degrees, chord / arc 0.95).
BANANA_ARC_RADIUS_IDEAL_M = 0.16


@dataclass(frozen=True)
class CellEffects:
    """The realistic cell's effects as resolved for one config (each off at 0).

    The drawn errors are uniform in [-bound, +bound] (a tolerance, not a spread with tails):
    ``calibration_offset_m`` per axis, ``calibration_scale`` relative, ``calibration_yaw_rad``;
    ``belt_height_error_m`` on the belt height the grasp height is measured from; the
    object spreads relative to each object's nominal size, mass and friction.
    """

    calibration_offset_m: float = 0.0
    calibration_scale: float = 0.0
    calibration_yaw_rad: float = 0.0
    lens_k1: float = 0.0
    lens_k2: float = 0.0
    object_size_spread: float = 0.0
    object_mass_spread: float = 0.0
    object_friction_spread: float = 0.0
    belt_height_error_m: float = 0.0
    banana_arc_radius_m: float = BANANA_ARC_RADIUS_IDEAL_M
    areas: str = AREAS_DEFAULT
    compute_charge: str = COMPUTE_OFF

    @property
    def calibration_error(self) -> bool:
        return bool(self.calibration_offset_m or self.calibration_scale or self.calibration_yaw_rad)

    @property
    def distortion(self) -> bool:
        return bool(self.lens_k1 or self.lens_k2)

    @property
    def object_spread(self) -> bool:
        return bool(self.object_size_spread or self.object_mass_spread or self.object_friction_spread)


# Sources: docs/realistic_cell.md#the-effects (one row per key).
PROFILE_EFFECTS: dict[str, CellEffects] = {
    PROFILE_IDEAL: CellEffects(),
    PROFILE_REALISTIC: CellEffects(
        calibration_offset_m=0.003,
        calibration_scale=0.002,
        calibration_yaw_rad=0.0025,
        lens_k1=-0.2286,
        lens_k2=0.1903,
        object_size_spread=0.024,
        object_mass_spread=0.075,
        object_friction_spread=0.2,
        belt_height_error_m=0.002,
        banana_arc_radius_m=0.09,
        areas=AREAS_THESIS,
        compute_charge=COMPUTE_MEASURED,
    ),
}

# The [sim] keys of the effects (each a CellEffects field of the same name).
EFFECT_KEYS = tuple(f for f in CellEffects.__dataclass_fields__)

# The bound of each numeric key: (low, high). Why each: docs/realistic_cell.md#bounds.
EFFECT_RANGES: dict[str, tuple[float, float]] = {
    "calibration_offset_m": (0.0, 0.05),
    "calibration_scale": (0.0, 0.05),
    "calibration_yaw_rad": (0.0, 0.1),
    "lens_k1": (-1.0, 1.0),
    "lens_k2": (-1.0, 1.0),
    "object_size_spread": (0.0, 0.1),
    "object_mass_spread": (0.0, 0.5),
    "object_friction_spread": (0.0, 0.5),
    "belt_height_error_m": (0.0, 0.004),
    "banana_arc_radius_m": (0.06, 10.0),
}

# The words each of the other keys takes.
EFFECT_CHOICES: dict[str, tuple[str, ...]] = {
    "areas": AREA_SETS,
    "compute_charge": COMPUTE_CHARGES,
}


def radial_distortion_monotonic(k1: float, k2: float, r_max: float) -> bool:
    """Whether r (1 + k1 r^2 + k2 r^4) rises on [0, r_max] (r normalised by the focal length):
    a real lens's radial distortion always does, and only then is it one to one, so that the
    simulated camera's maps (drivers/sim/lens.py) can invert it. The derivative
    1 + 3 k1 r^2 + 5 k2 r^4 is a quadratic in r^2: positive at 0, so checking its value at
    r_max^2 and at its minimum (when that lies inside) suffices."""
    r2_max = r_max * r_max

    def slope(r2: float) -> float:
        return 1.0 + 3.0 * k1 * r2 + 5.0 * k2 * r2 * r2

    inside = [-3.0 * k1 / (10.0 * k2)] if k2 > 0.0 and 0.0 < -3.0 * k1 / (10.0 * k2) < r2_max else []
    return all(slope(r2) > 0.0 and math.isfinite(slope(r2)) for r2 in [r2_max, *inside])


def command_profile(cfg: Any, chosen: str | None, default: str = PROFILE_REALISTIC) -> Any:
    """``cfg`` with the profile a command runs on: ``chosen`` (``--profile``), else the
    config's ``[sim] profile``, else ``default`` (realistic for ``run`` and ``experiment``)."""
    profile = chosen or cfg.sim.profile or default
    return cfg if cfg.sim.profile == profile else cfg.with_section("sim", profile=profile)
