"""The cell's own sections (faults, the simulated cell, the tree) and the whole cell config."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from bt_grasp.config.checks import (
    CELL_EXTENT_M,
    require,
    require_finite,
    require_in,
    require_in_reach,
    require_seed,
)
from bt_grasp.config.planning import (
    BaselineConfig,
    CalibrationConfig,
    ConsistencyConfig,
    GraspConfig,
    PerceptionConfig,
    StabilityConfig,
)
from bt_grasp.config.profile import (
    AREAS_THESIS,
    EFFECT_CHOICES,
    EFFECT_KEYS,
    EFFECT_RANGES,
    PROFILE_EFFECTS,
    PROFILE_IDEAL,
    PROFILES,
    CellEffects,
    radial_distortion_monotonic,
)
from bt_grasp.config.real import RealConfig
from bt_grasp.config.robot import GripperConfig, KinematicsConfig, MotionConfig
from bt_grasp.errors import ConfigError
from bt_grasp.robot_model import ARM_LIMITS
from bt_grasp.vocabulary import FAULT_NAMES

# --------------------------------------------------------------------------- faults


@dataclass(frozen=True)
class FaultConfig:
    """Probabilities of the injected faults of the simulated cell (each in [0, 1])."""

    gripper_no_close: float = 0.0
    taxel_dropout: float = 0.0
    camera_drop: float = 0.0
    arm_reflex: float = 0.0
    slip: float = 0.0

    def __post_init__(self) -> None:
        require_finite(self)
        for name in FAULT_NAMES:
            p = getattr(self, name)
            require(0.0 <= p <= 1.0, name, "must be a probability in [0, 1]")


def parse_faults(text: str) -> dict[str, float]:
    """Parse ``NAME=P,NAME=P`` (the command-line form) into a dict, refusing unknown names."""
    out: dict[str, float] = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep:
            raise ConfigError(f"faults: '{item}' is not NAME=P")
        if name not in FAULT_NAMES:
            raise ConfigError(f"faults: unknown fault '{name}' (valid: {', '.join(FAULT_NAMES)})")
        try:
            p = float(value)
        except ValueError:
            raise ConfigError(f"faults.{name}: '{value}' is not a number") from None
        require(0.0 <= p <= 1.0, f"faults.{name}", f"must be a probability in [0, 1], got {value.strip()}")
        out[name] = p
    return out


# --------------------------------------------------------------------------- sim
# Belt areas 1..4 as x ranges, area 1 at the far end next to the reach limit.
_DEFAULT_AREAS_M = ((0.45, 0.65), (0.25, 0.45), (0.05, 0.25), (-0.15, 0.05))


@dataclass(frozen=True)
class SimConfig:
    """The simulated cell (MuJoCo): geometry, camera, controllers, placement."""

    timestep_s: float = 0.002
    camera_noise_std: float = 2.0  # grey levels, per pixel
    # Frames a second of the free-running camera (a grab waits for the next one, in cell
    # time); 0: a frame whenever asked. 30: a usual free-running rate of a 2.3 MP industrial
    # camera (the thesis does not give its camera's); set it to the cell's camera's.
    camera_fps: float = 30.0
    seed: int = 0
    # The belt's top surface in the base frame (thesis 4.5.1: x -0.481..0.935, y 0.355..0.547);
    # its top is at kinematics.belt_height_m. The camera maps perception.roi_px onto it.
    belt_x_range_m: tuple[float, float] = (-0.481, 0.935)
    belt_y_range_m: tuple[float, float] = (0.355, 0.547)
    # Height of the camera's optical centre above the belt: perspective shifts an object's top
    # outwards by (distance from the optical axis) * height / camera_height, so it is high.
    camera_height_m: float = 3.0
    # Belt areas 1..4 as x ranges, area 1 at the far end next to the reach limit (with
    # areas = "thesis": belt_areas_m).
    area_x_ranges_m: tuple[tuple[float, float], ...] = _DEFAULT_AREAS_M
    placement_margin_m: float = 0.008  # gap to the belt's edges and between spawned objects
    placement_tries: int = 200
    instances_per_object: int = 2  # how many of each object can be on the belt at once
    spawn_settle_s: float = 0.05
    belt_speed_m_s: float = 0.1
    # Arm joint position servos (the Panda's torque limits from the URDF bound them).
    arm_kp_nm_rad: tuple[float, ...] = (4500.0, 4500.0, 3500.0, 3500.0, 2000.0, 2000.0, 2000.0)
    arm_kv_nms_rad: tuple[float, ...] = (450.0, 450.0, 350.0, 350.0, 200.0, 200.0, 200.0)
    # A motion has arrived once the arm is this close to its end (per joint) at or after the
    # trajectory's end: the real drivers' real.goal_tolerance_rad, so that a simulated motion
    # takes the time a real one would (the servos still pull the arm onto the end after that).
    arm_settle_tolerance_rad: float = 0.01
    arm_settle_timeout_s: float = 1.0
    arm_start_tolerance_rad: float = 0.05  # a trajectory must start this close to the arm
    # Gripper: the fingers' set point moves at finger_speed_m_s; a force-limited servo.
    finger_speed_m_s: float = 0.1
    finger_kp_n_m: float = 2000.0
    finger_settle_s: float = 0.05  # fingers still this long: the close/open is done
    taxel_noise_n: float = 0.5  # taxel_dropout's "noise" mode, per taxel (half-normal scale)
    # MuJoCo's no-slip pass after each step (0 turns it off: held objects then creep out of
    # the soft friction model's cone; docs/sim_physics.md#no-slip).
    noslip_iterations: int = 10
    # One grasp trial (`bt-grasp sim grasp`): after the lift, the object is carried this far
    # horizontally towards the bin (tree.place_position_m), then held still for trial_hold_s;
    # it counts as lost once both pads have not touched it for trial_lost_s.
    trial_carry_m: float = 0.2
    trial_hold_s: float = 10.0
    trial_lost_s: float = 0.05
    # The profile (bt_grasp/config/profile.py, docs/realistic_cell.md): "ideal" is the exact
    # cell; "realistic" turns on every effect below. Each effect key, when given, wins over
    # the profile (None: the profile's value; resolved in ``effects``). The profile left out
    # (None) is the command's default: realistic for `bt-grasp run` and `experiment`
    # (profile.command_profile), ideal everywhere else (the tests' exact cell).
    profile: str | None = None
    calibration_offset_m: float | None = None
    calibration_scale: float | None = None
    calibration_yaw_rad: float | None = None
    lens_k1: float | None = None
    lens_k2: float | None = None
    object_size_spread: float | None = None
    object_mass_spread: float | None = None
    object_friction_spread: float | None = None
    belt_height_error_m: float | None = None
    banana_arc_radius_m: float | None = None
    areas: str | None = None  # "default" (area_x_ranges_m) or "thesis"
    # "measured": the software's compute costs cell time, tick by tick (trees/pacing.py);
    # "off": the clock stops while it computes (profile.COMPUTE_CHARGES).
    compute_charge: str | None = None

    @property
    def effects(self) -> CellEffects:
        """The profile's effects with every key given here in place of the profile's value."""
        base = PROFILE_EFFECTS[self.profile or PROFILE_IDEAL]
        given = {k: getattr(self, k) for k in EFFECT_KEYS if getattr(self, k) is not None}
        return dataclasses.replace(base, **given) if given else base

    @property
    def belt_areas_m(self) -> tuple[tuple[float, float], ...]:
        """The belt areas 1..n as x ranges, area 1 at the belt's far end: ``area_x_ranges_m``,
        or with ``areas = "thesis"`` the belt in four equal quarters (docs/realistic_cell.md)."""
        if self.effects.areas != AREAS_THESIS:
            return self.area_x_ranges_m
        x0, x1 = self.belt_x_range_m
        step = (x1 - x0) / 4.0
        return tuple((x1 - (k + 1) * step, x1 - k * step) for k in range(4))

    def __post_init__(self) -> None:
        require_finite(self)
        require(
            self.profile is None or self.profile in PROFILES,
            "profile",
            f"must be one of {', '.join(PROFILES)}, got {self.profile!r}",
        )
        for key, (lo, hi) in EFFECT_RANGES.items():
            if getattr(self, key) is not None:
                require_in(getattr(self, key), key, lo, hi)
        for key, words in EFFECT_CHOICES.items():
            value = getattr(self, key)
            require(value is None or value in words, key, f"must be one of {', '.join(words)}, got {value!r}")
        require(
            self.effects.areas != AREAS_THESIS or self.area_x_ranges_m == _DEFAULT_AREAS_M,
            "area_x_ranges_m",
            'the thesis areas replace it: give areas = "default" with your own ranges',
        )
        # MuJoCo's default step is 2 ms; above 10 ms the arm's position servos (kp up to
        # 4500 N m/rad on the link inertias) go unstable, below 10 us one second of cell time
        # is 100,000 steps (1e-300 s would never finish a tick).
        require_in(self.timestep_s, "timestep_s", 1e-5, 0.01)
        require(
            isinstance(self.noslip_iterations, int) and 0 <= self.noslip_iterations <= 1000,
            "noslip_iterations",
            "must be an integer in [0, 1000]",
        )
        require_in(self.trial_carry_m, "trial_carry_m", 0.0, 1.0)
        require_in(self.trial_hold_s, "trial_hold_s", 0.0, 600.0)
        require_in(self.trial_lost_s, "trial_lost_s", 0.0, 1.0)
        require_in(self.camera_noise_std, "camera_noise_std", 0, 255)  # grey levels of mono8
        require_in(self.camera_fps, "camera_fps", 0, 1000.0)
        require_seed(self.seed, "seed")
        for name in ("belt_x_range_m", "belt_y_range_m"):
            lo, hi = getattr(self, name)
            require(hi > lo, name, "must be [low, high] with high > low")
            require(
                -CELL_EXTENT_M <= lo and hi <= CELL_EXTENT_M,
                name,
                f"must lie within {CELL_EXTENT_M} m of the base",
            )
        require_in(self.camera_height_m, "camera_height_m", 0, CELL_EXTENT_M, low_open=True)
        # The camera sees the belt; its corner lies this far off the optical axis (the belt's
        # centre), in the lens model's units (docs/realistic_cell.md#lens-distortion).
        (bx0, bx1), (by0, by1) = self.belt_x_range_m, self.belt_y_range_m
        corner_r = math.hypot(bx1 - bx0, by1 - by0) / 2.0 / self.camera_height_m
        fx = self.effects
        require(
            radial_distortion_monotonic(fx.lens_k1, fx.lens_k2, corner_r),
            "lens_k1",
            f"with lens_k2 = {fx.lens_k2:g} the distortion folds back before the belt's corner"
            f" (r = {corner_r:.3f}): a lens's distortion rises with the radius",
        )
        require(len(self.area_x_ranges_m) >= 1, "area_x_ranges_m", "must list at least one area")
        for lo, hi in self.area_x_ranges_m:
            require(hi > lo, "area_x_ranges_m", "each area must be [low, high] with high > low")
            require(
                self.belt_x_range_m[0] <= lo and hi <= self.belt_x_range_m[1],
                "area_x_ranges_m",
                "each area must lie on the belt (belt_x_range_m)",
            )
        width = self.belt_y_range_m[1] - self.belt_y_range_m[0]
        require_in(self.placement_margin_m, "placement_margin_m", 0, width / 2)
        require_in(self.placement_tries, "placement_tries", 1, 100_000)
        # Every instance is a body compiled into the MuJoCo model, each object that many times.
        require_in(self.instances_per_object, "instances_per_object", 1, 20)
        require_in(self.spawn_settle_s, "spawn_settle_s", 0, 60.0)
        require_in(self.belt_speed_m_s, "belt_speed_m_s", 0, 2.0, low_open=True)  # industrial belts: < 2 m/s
        for name in ("arm_kp_nm_rad", "arm_kv_nms_rad"):
            v = getattr(self, name)
            require(len(v) == 7 and all(0 < x <= 1e6 for x in v), name, "must be 7 values in (0, 1e6]")
        for name, high in (
            ("arm_settle_tolerance_rad", 0.1),
            ("arm_settle_timeout_s", 60.0),
            ("arm_start_tolerance_rad", 0.5),
            ("finger_speed_m_s", 1.0),
            ("finger_kp_n_m", 1e6),
            ("finger_settle_s", 10.0),
        ):
            require_in(getattr(self, name), name, 0, high, low_open=True)
        require_in(self.taxel_noise_n, "taxel_noise_n", 0, 100.0)


# --------------------------------------------------------------------------- tree
@dataclass(frozen=True)
class TreeConfig:
    """The pick-and-place tree."""

    tick_period_s: float = 0.01
    conveyor_advance_m: float = 0.2
    max_perception_attempts: int = 3
    # The release bin, robot base frame: where Place opens the gripper.
    place_position_m: tuple[float, float, float] = (0.35, -0.35, 0.25)
    # Successive releases go to the centre, then the four points this far off it along x and
    # y (then again), so the objects spread over the bin instead of piling up above its walls.
    place_spread_m: float = 0.07
    # The conveyor recovery advances the belt only when the target (x, base frame) stays at or
    # below this afterwards: past it the arm's reach ends (thesis 5.3: area 1's IK failures),
    # so moving a far object further would not help.
    conveyor_max_target_x_m: float = 0.45
    # An object given up on is ignored by later perception within this radius of its centre.
    skip_radius_m: float = 0.05
    # An object on which this many attempts ended in a driver fault is skipped from then on
    # (a collision the arm meets every time is not worth a third try).
    max_faults_per_object: int = 2
    # An object whose attempts failed this many times in a way that may not recur (a missed
    # close, a taxel fault, a slip back onto the belt) is skipped from then on; before that it
    # is left for the next attempt.
    max_failed_attempts_per_object: int = 2
    # Re-perceive and pick again after the object is lost in lift or transport, this many times.
    max_lost_object_retries: int = 1
    # Counting the objects on the belt after something fell (CheckNothingLost): every object
    # seen is not yet all there while one still moves (a ball knocked rolling may leave the belt
    # a second later); the count waits at most this long (cell clock) for the belt to come to
    # rest, as the simulated cell's judge waits (sim: tree.judge_rest_max_s).
    belt_rest_max_s: float = 6.0
    # arm.recover() calls before the fault recovery gives up.
    max_recover_attempts: int = 3
    # A stored trajectory (the pick plan's approach, descent, lift) is followed when the arm is
    # within this of its start (per joint), else re-planned from the arm's reading. As wide as
    # the arrival (sim.arm_settle_tolerance_rad, real.goal_tolerance_rad): a motion that has
    # arrived starts the next segment planned from its end.
    replan_tolerance_rad: float = 0.01
    # The arm counts as at a pose (the ready pose) within this, per joint.
    at_pose_tolerance_rad: float = 0.01
    # Look at the belt during the carry (bt_grasp/occlusion.py) and go from the bin straight to
    # the next approach when that confirmed a grasp; false: every attempt perceives from the
    # ready pose.
    look_ahead: bool = True
    # The arm leaves the belt's view once its links' polyline keeps this far from the belt's
    # rectangle (horizontally): the link housings (up to about 0.07 m round the joint axes) and
    # the arm's travel while a frame is grabbed (at most 1.7 m/s over a 30 fps frame: 0.06 m)...
    view_clear_link_margin_m: float = 0.14
    # ... and the hand (the wrist to the TCP) this far: the Franka Hand reaches about 0.1 m
    # either side of the TCP, its fingers and a held object as far, plus that travel.
    view_clear_hand_margin_m: float = 0.18
    # Simulated cell: how long (cell time) a released object may take to fall into the bin
    # before the ground truth judges a success false.
    judge_settle_s: float = 1.5
    # ... and, after an attempt, how long it waits at most for every loose object to come to
    # rest (a ball rolling towards the belt's end is lost, but not yet).
    judge_rest_max_s: float = 6.0

    def __post_init__(self) -> None:
        require_finite(self)
        # The tree polls every motion once a tick: at 1 s a 15 s motion is seen 15 times, and a
        # stop takes up to a second to be sent; below 0.1 ms a tick costs more than it lasts
        # (a tick is 0.15-1.3 ms of work). 1e9 s would never tick twice.
        require_in(self.tick_period_s, "tick_period_s", 1e-4, 1.0)
        require_in(self.conveyor_advance_m, "conveyor_advance_m", 0, CELL_EXTENT_M)
        require_in(self.max_perception_attempts, "max_perception_attempts", 1, 100)
        require(len(self.place_position_m) == 3, "place_position_m", "must be [x, y, z]")
        require_in_reach(self.place_position_m, "place_position_m")
        require_in(self.conveyor_max_target_x_m, "conveyor_max_target_x_m", -CELL_EXTENT_M, CELL_EXTENT_M)
        require_in(self.skip_radius_m, "skip_radius_m", 0, CELL_EXTENT_M, low_open=True)
        require_in(self.place_spread_m, "place_spread_m", 0, 1.0)
        require_in(self.max_lost_object_retries, "max_lost_object_retries", 0, 100)
        require_in(self.max_faults_per_object, "max_faults_per_object", 1, 100)
        require_in(self.max_failed_attempts_per_object, "max_failed_attempts_per_object", 1, 100)
        require_in(self.max_recover_attempts, "max_recover_attempts", 1, 100)
        require_in(self.replan_tolerance_rad, "replan_tolerance_rad", 0, 0.5, low_open=True)
        require_in(self.at_pose_tolerance_rad, "at_pose_tolerance_rad", 0, 0.5, low_open=True)
        require_in(self.view_clear_link_margin_m, "view_clear_link_margin_m", 0, CELL_EXTENT_M)
        require_in(self.view_clear_hand_margin_m, "view_clear_hand_margin_m", 0, CELL_EXTENT_M)
        require_in(self.judge_settle_s, "judge_settle_s", 0, 60.0)
        require_in(self.judge_rest_max_s, "judge_rest_max_s", 0, 60.0)
        require_in(self.belt_rest_max_s, "belt_rest_max_s", 0, 60.0)


# --------------------------------------------------------------------------- the cell
@dataclass(frozen=True)
class CellConfig:
    """The whole cell: one section per concern."""

    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    grasp: GraspConfig = field(default_factory=GraspConfig)
    calibration: CalibrationConfig = field(default_factory=CalibrationConfig)
    baseline: BaselineConfig = field(default_factory=BaselineConfig)
    consistency: ConsistencyConfig = field(default_factory=ConsistencyConfig)
    stability: StabilityConfig = field(default_factory=StabilityConfig)
    kinematics: KinematicsConfig = field(default_factory=KinematicsConfig)
    motion: MotionConfig = field(default_factory=MotionConfig)
    gripper: GripperConfig = field(default_factory=GripperConfig)
    faults: FaultConfig = field(default_factory=FaultConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    tree: TreeConfig = field(default_factory=TreeConfig)
    real: RealConfig = field(default_factory=RealConfig)

    def __post_init__(self) -> None:
        # Joint targets within the joint limits of the arm the planner plans for (the Panda's
        # or the FR3's, robot_model.ARM_LIMITS): a target outside them cannot be reached, and
        # the simulation would press the joint into its stop. The posture target counts only
        # for the joints it weights.
        limits = ARM_LIMITS[self.real.arm]
        for section, name, weights in (
            ("motion", "home_q_rad", (1.0,) * 7),
            ("kinematics", "posture_target_rad", self.kinematics.posture_weights),
        ):
            q = getattr(getattr(self, section), name)
            for i, (v, lo, hi, w) in enumerate(zip(q, limits.q_lower_rad, limits.q_upper_rad, weights)):
                require(
                    w == 0 or lo <= v <= hi,
                    f"{section}.{name}",
                    f"joint {i + 1} at {v:g} rad is outside the {self.real.arm}'s limits"
                    f" [{lo:g}, {hi:g}] rad",
                )

    def with_section(self, name: str, **changes: Any) -> CellConfig:
        """A copy with some fields of one section changed (validated)."""
        section = getattr(self, name)
        try:
            new = dataclasses.replace(section, **changes)
        except ConfigError as exc:
            raise ConfigError(f"{name}.{exc}") from None
        return dataclasses.replace(self, **{name: new})
