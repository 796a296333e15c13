"""The robot's sections: inverse kinematics, joint motions, the gripper."""

from __future__ import annotations

import math
from dataclasses import dataclass

from bt_grasp.config.checks import (
    ARM_REACH_M,
    SHOULDER_HEIGHT_M,
    require,
    require_finite,
    require_in,
    require_seed,
)

# The tactile gripper board takes its force and width as u16 in mN and 0.01 mm
# (docs/serial_protocol.md): 65.535 N and 0.655 m are the most it can be told, so they are the
# gripper's rating here (what the simulated gripper is allowed too).
GRIPPER_MAX_FORCE_N = 65.0
GRIPPER_MAX_OPENING_M = 0.65
# Bounded solver effort: a DLS run of 100,000 iterations at ~10 us each is a second per seed.
MAX_IK_ITERATIONS = 100_000
# `bt-grasp reach` solves every pose (about 0.5 ms each, and its twin yaw): 100,000 poses is
# about two minutes.
MAX_REACH_POSES = 100_000


# --------------------------------------------------------------------------- kinematics
@dataclass(frozen=True)
class KinematicsConfig:
    """Damped least-squares IK for top-down TCP poses."""

    tcp_frame: str = "panda_hand_tcp"
    position_tolerance_m: float = 1e-4
    yaw_tolerance_rad: float = 1e-3  # on the whole orientation error (yaw and tilt)
    max_iterations: int = 200
    # DLS damping lambda = max(min(damping, |log6 error|^2), min_damping): full far from the
    # target, fading near it (Levenberg-Marquardt) so the last steps converge fast.
    damping: float = 1e-3
    min_damping: float = 1e-9
    max_restarts: int = 30  # random seeds after the current configuration (stalled runs stop early)
    seed: int = 0
    grasp_height_m: float = 0.02  # TCP height above the belt plane at the grasp
    approach_height_m: float = 0.15  # above the grasp, where the descent starts
    lift_height_m: float = 0.15
    belt_height_m: float = 0.0  # belt plane z in the base frame
    # Largest joint change of one DLS step: far from the target the linearisation misleads.
    max_step_rad: float = 1.5  # L2 norm of the step
    # A DLS run stops (fails) after stall_iterations without its error dropping by the
    # fraction stall_improvement: it is pinned at a limit or stuck, the next seed does better.
    stall_iterations: int = 8
    stall_improvement: float = 0.01
    # `bt-grasp reach`: the belt is cut into x_cells x y_cells cells, yaw_count yaws in
    # [-pi/2, pi/2) each (9 = the grasp search's 20 degree steps).
    reach_x_cells: int = 24
    reach_y_cells: int = 4
    reach_yaw_count: int = 9
    # The arm's posture at a pick (bt_grasp.motion.plan_pick): the IK's configuration above
    # the grasp is also moved along the arm's self-motion (the TCP pose held) towards
    # posture_target_rad, each joint weighted by posture_weights, and the faster of the two
    # picks is taken. The default turns joint 3 to 0, the elbow up in the arm's plane: near
    # the base the nearest IK posture can twist the elbow sideways, where a 13 cm descent is
    # a long joint motion (picks took up to 20 s of arm motion there, 4-6 s with this).
    # posture_steps = 0 turns it off.
    posture_weights: tuple[float, ...] = (0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    posture_target_rad: tuple[float, ...] = (0.0,) * 7
    posture_steps: int = 40  # null-space steps, each followed by a re-convergence on the pose
    posture_gain: float = 0.5  # fraction of the remaining posture error per step

    def __post_init__(self) -> None:
        require_finite(self)
        require(len(self.posture_weights) == 7, "posture_weights", "must have 7 joint values")
        require(all(0 <= w <= 1e6 for w in self.posture_weights), "posture_weights", "must be in [0, 1e6]")
        # The joint targets are checked against the arm's limits by the whole config
        # (CellConfig), which knows the arm.
        require(len(self.posture_target_rad) == 7, "posture_target_rad", "must have 7 joint values")
        require_in(self.posture_steps, "posture_steps", 0, 1000)
        require(0.0 < self.posture_gain <= 1.0, "posture_gain", "must be in (0, 1]")
        # Tolerances: finer than 1e-12 m is below double precision at the arm's scale; coarser
        # than 1 cm (0.1 rad) is no grasp.
        require_in(self.position_tolerance_m, "position_tolerance_m", 1e-12, 0.01)
        require_in(self.yaw_tolerance_rad, "yaw_tolerance_rad", 1e-12, 0.1)
        require_in(self.max_iterations, "max_iterations", 1, MAX_IK_ITERATIONS)
        require_in(self.damping, "damping", 0, 1.0, low_open=True)
        require(0 < self.min_damping <= self.damping, "min_damping", "must be in (0, damping]")
        require_in(self.max_restarts, "max_restarts", 0, 10_000)
        require_seed(self.seed, "seed")
        require_in(self.max_step_rad, "max_step_rad", 0, 2 * math.pi, low_open=True)
        require_in(self.stall_iterations, "stall_iterations", 1, MAX_IK_ITERATIONS)
        require(0.0 <= self.stall_improvement < 1.0, "stall_improvement", "must be in [0, 1)")
        require_in(self.reach_x_cells, "reach_x_cells", 1, 1000)
        require_in(self.reach_y_cells, "reach_y_cells", 1, 1000)
        require_in(self.reach_yaw_count, "reach_yaw_count", 1, 360)  # 0.5 degree steps
        poses = self.reach_x_cells * self.reach_y_cells * self.reach_yaw_count
        require(
            poses <= MAX_REACH_POSES,
            "reach_x_cells",
            f"reach_x_cells x reach_y_cells x reach_yaw_count is {poses} poses; at most {MAX_REACH_POSES}",
        )
        # Heights: the belt plane lies where the arm reaches (its shoulder is 0.333 m above
        # the base, its reach ARM_REACH_M); the heights above it are within that reach too.
        require_in(
            self.belt_height_m,
            "belt_height_m",
            SHOULDER_HEIGHT_M - ARM_REACH_M,
            SHOULDER_HEIGHT_M + ARM_REACH_M,
        )
        for name in ("grasp_height_m", "approach_height_m"):
            require_in(getattr(self, name), name, 0, ARM_REACH_M)
        require_in(self.lift_height_m, "lift_height_m", 0, ARM_REACH_M, low_open=True)
        require(self.approach_height_m > self.grasp_height_m, "approach_height_m", "must be > grasp_height_m")


# --------------------------------------------------------------------------- motion
SCALE_NAMES = ("velocity_scale", "acceleration_scale", "jerk_scale")
MOTION_KINDS = ("free", "near", "carry")  # MotionConfig.scales
ALL_SCALE_NAMES = SCALE_NAMES + tuple(f"{k}_{n}" for k in MOTION_KINDS[1:] for n in SCALE_NAMES)


@dataclass(frozen=True)
class MotionConfig:
    """Ruckig jerk-limited joint trajectories with the Panda's published limits, scaled.

    Three kinds of motion get their own scales: the free moves of the empty gripper through
    the space above the belt (the ready pose, the approach, a joint-space rise) take
    ``velocity_scale`` & co.; the straight moves of the empty gripper by the object (the
    descent, a back-off and re-descent, a lift clear) the ``near_`` ones, since there the
    fingers land a few mm from the object; the moves with the object in the fingers (the lift
    and the carry to the bin) the ``carry_`` ones.
    """

    # 0.7, not 1.0: a margin below the published limits, which the Panda's controller
    # enforces with a reflex that stops the arm. Measured over the belt (python -m
    # bt_grasp.bench cycle): a free move at 0.7 takes about half its time at 0.3. Near the
    # object 0.5. With the object 0.3: at 0.5 the lift's acceleration pulls a grasp near the
    # edge of its friction cone out of the pads (tests/test_sim_grasp.py's can), and the carry
    # squeezes a soft object further into the pads (the soft ball reaches the bin with the
    # fingers at 47.1 mm, 8.4 mm narrower than where they held it; at 0.7 the tennis ball
    # 5.1 mm), which the release takes for an object pushed out of the fingers. The speed is
    # 0.3 too: at 0.7 (the acceleration 0.3) the carry to the bin takes 1.0 s less, but the
    # can of tests/test_sim_grasp.py slides out in the lift and a run of one tennis ball drops it.
    velocity_scale: float = 0.7
    acceleration_scale: float = 0.7
    jerk_scale: float = 0.7
    near_velocity_scale: float = 0.5
    near_acceleration_scale: float = 0.5
    near_jerk_scale: float = 0.5
    carry_velocity_scale: float = 0.3
    carry_acceleration_scale: float = 0.3
    carry_jerk_scale: float = 0.3
    # The TCP's speed cap (m/s): Franka's published Cartesian translation limit of the Panda's
    # end effector is 1.7 m/s (Franka Emika, Robot and Interface Specifications); a cell shared
    # with people (ISO/TS 15066 speed and separation) sets 0.25.
    tool_speed_max_m_s: float = 1.7
    # The approach runs on into the descent without stopping above the object, where that is
    # safe (bt_grasp.blend: the TCP never below the point above the grasp before the straight
    # line, every limit kept, the fingers pre-shaped when the descent begins); off: it stops.
    blend_approach_descent: bool = True
    control_rate_hz: float = 1000.0  # the real arm's FCI rate
    cartesian_step_m: float = 0.02  # IK waypoint spacing on straight vertical segments
    # A straight segment is refused when its sampled TCP leaves the line by more than this
    # (the spline through the IK waypoints is checked by forward kinematics at every sample).
    path_tolerance_m: float = 1e-3
    path_rotation_tolerance_rad: float = 0.01  # and the TCP may not turn more than this
    # Consecutive IK waypoints differing by more than this in any joint: the solver jumped to
    # another arm posture, which is no straight segment.
    max_waypoint_joint_step_rad: float = 0.3
    waypoint_bisections: int = 4  # a step is halved up to this many times before that verdict
    motion_timeout_s: float = 15.0
    # A measured start configuration may sit this far beyond a joint limit (a simulated joint
    # presses into its limit, a real encoder reads past it): it is planned from the limit.
    # Farther out is an error, not something to plan from.
    measured_limit_tolerance_rad: float = 0.005
    home_q_rad: tuple[float, ...] = (0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4)

    def scales(self, kind: str) -> tuple[float, float, float]:
        """(velocity, acceleration, jerk) scales of a motion ``kind``: "free", "near" or "carry"."""
        if kind not in MOTION_KINDS:
            raise ValueError(f"motion kind must be one of {', '.join(MOTION_KINDS)}, got {kind!r}")
        prefix = "" if kind == "free" else f"{kind}_"
        v, a, j = (getattr(self, prefix + n) for n in SCALE_NAMES)
        return v, a, j

    def __post_init__(self) -> None:
        require_finite(self)
        for name in ALL_SCALE_NAMES:
            v = getattr(self, name)
            require(0.0 < v <= 1.0, name, "must be in (0, 1]")
        # Above 1.7 m/s the Panda's own controller stops the arm (a cartesian reflex); 1 mm/s
        # would make every motion minutes long.
        require_in(self.tool_speed_max_m_s, "tool_speed_max_m_s", 1e-3, 1.7)
        # Trajectories are sampled at this rate: the FCI runs at 1 kHz; 10 kHz is ten samples
        # per FCI cycle (a 15 s motion at 1e9 Hz would be 1.5e10 samples).
        require_in(self.control_rate_hz, "control_rate_hz", 1.0, 10_000.0)
        # IK waypoints every cartesian_step_m along a straight segment: below 0.1 mm (a tenth
        # of the path tolerance) a 13 cm descent is thousands of IK solves.
        require_in(self.cartesian_step_m, "cartesian_step_m", 1e-4, 0.5)
        # A tolerance finer than the spline can meet refuses the segment (a verdict, not a hang).
        require_in(self.path_tolerance_m, "path_tolerance_m", 0, 0.1, low_open=True)
        require_in(self.path_rotation_tolerance_rad, "path_rotation_tolerance_rad", 0, math.pi, low_open=True)
        require_in(
            self.max_waypoint_joint_step_rad, "max_waypoint_joint_step_rad", 0, 2 * math.pi, low_open=True
        )
        require_in(self.waypoint_bisections, "waypoint_bisections", 0, 20)  # a step halved 2**20 times
        # Timeouts are in the cell's clock; an hour is beyond any motion of the cell.
        require_in(self.motion_timeout_s, "motion_timeout_s", 0, 3600.0, low_open=True)
        require(
            0.0 <= self.measured_limit_tolerance_rad <= 0.05,
            "measured_limit_tolerance_rad",
            "must be in [0, 0.05]",
        )
        # Within the arm's joint limits: checked by CellConfig, which knows the arm.
        require(len(self.home_q_rad) == 7, "home_q_rad", "must have 7 joint values")


# --------------------------------------------------------------------------- gripper
@dataclass(frozen=True)
class GripperConfig:
    """Two-finger tactile gripper (thesis 3.1.2, 4.5.2)."""

    max_opening_m: float = 0.12  # >= 100 px = 0.117 m, the planner's widest grasp
    close_force_n: float = 20.0
    contact_threshold_n: float = 1.0  # per pad, summed over its 7 taxels
    close_timeout_s: float = 3.0
    max_close_retries: int = 2
    back_off_m: float = 0.01
    # Before the approach the fingers open to the grasp's width plus this on each side (not
    # wider than max_opening_m), so they do not land on a neighbouring object.
    preshape_margin_m: float = 0.015
    # At the bin the fingers open to the held width plus this on each side (not wider than
    # max_opening_m): the object falls free; opening fully would cost the time of the travel.
    release_margin_m: float = 0.015
    # The fingers' width is the second witness of a grasp (docs/outcomes.md): fingers that
    # moved less than this did not close, fingers within this of fully closed hold nothing, and
    # fingers this much narrower than where they first held the object have closed through it.
    hold_width_tolerance_m: float = 0.005
    # How fast the opening changes, both fingers together (the gripper's datasheet; the
    # simulated cell's fingers move at sim.finger_speed_m_s). The approach is run on into the
    # descent only where the pre-shape at this speed is done before the descent begins.
    finger_speed_m_s: float = 0.1

    def __post_init__(self) -> None:
        require_finite(self)
        require_in(self.max_opening_m, "max_opening_m", 0, GRIPPER_MAX_OPENING_M, low_open=True)
        # 1 mm/s would make a pre-shape minutes long; no two-finger gripper opens at 10 m/s.
        require_in(self.finger_speed_m_s, "finger_speed_m_s", 1e-3, 10.0)
        # Fingers that close this much past where they held an object have lost it; less than
        # half the opening, or a held object could never be told from an empty grip.
        require_in(
            self.hold_width_tolerance_m, "hold_width_tolerance_m", 0, self.max_opening_m / 2, low_open=True
        )
        require_in(self.preshape_margin_m, "preshape_margin_m", 0, GRIPPER_MAX_OPENING_M)
        require_in(self.release_margin_m, "release_margin_m", 0, GRIPPER_MAX_OPENING_M, low_open=True)
        require_in(self.close_force_n, "close_force_n", 0, GRIPPER_MAX_FORCE_N, low_open=True)
        # Each pad reads the squeeze it is under: a threshold above the closing force is never met.
        require_in(self.contact_threshold_n, "contact_threshold_n", 0, self.close_force_n, low_open=True)
        require_in(self.close_timeout_s, "close_timeout_s", 0, 600.0, low_open=True)
        require_in(self.max_close_retries, "max_close_retries", 0, 100)
        require_in(self.back_off_m, "back_off_m", 0, ARM_REACH_M)
