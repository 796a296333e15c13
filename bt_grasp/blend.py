"""The approach run on into the descent: one trajectory through the point above the grasp.

Unblended, the approach (a Ruckig joint motion) stops above the grasp and the descent (a
straight vertical segment, :func:`bt_grasp.straight_segment.plan_vertical`) starts there from rest: the
arm brakes to a stop and accelerates again. Blended, the descent enters its line already moving
(``start_speed_fraction``) and the approach arrives above the grasp with the descent's first
joint velocity and acceleration (Ruckig's target state), so that the two join without a stop:
position, velocity and acceleration continuous. The result starts and ends at rest, as every
trajectory the planners hand the drivers does (drivers/protocols.py ``Arm.start``): panda-py
streams its samples like any other's, franky receives the approach as one waypoint at the
join, moving, and the descent as knots (drivers/real/franka_franky.py).

A blend is used only where it is safe; :func:`blend_approach_descent` returns None otherwise and
the pick stops above the object as before:

- every sample of the approach keeps its joint limits (position, velocity, acceleration) and
  the tool its speed cap; the descent part was planned and checked as the descent always is
  (its near-the-object limits, the straight line within ``path_tolerance_m``);
- the TCP never goes below the point above the grasp before it passes it: the straight line is
  the only way down to the object;
- the descent stops at the grasp height without overshooting it (plan_vertical refuses one
  that would);
- it is faster than stopping.

The tree checks the last condition a blend cannot plan for: the fingers must be pre-shaped
when the descent begins (behaviours/motion.py, ``Move``), else the arm is stopped above the
object.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bt_grasp.config import MotionConfig
from bt_grasp.datatypes import JointTrajectory
from bt_grasp.joint_motion import (
    TCP_SPEED_MARGIN,
    TCP_SPEED_READ_S,
    TCP_SPEED_RETRIES,
    JointLimits,
    MotionError,
    check_dt,
    limit_violations,
    measured_into_limits,
    peak_tcp_speed_m_s,
    ruckig_profile,
)
from bt_grasp.kinematics import IKSolver
from bt_grasp.straight_segment import plan_vertical

# The descent's entry speed, as fractions of its top speed along the line, tried in order: the
# fastest first; a slower entry bends the approach's path less where the first is refused.
ENTRY_SPEED_FRACTIONS = (1.0, 0.5, 0.25)
# Ruckig is asked for a duration on the sampling grid (the descent's samples follow on at the
# same period); a profile that cannot end on it after this many tries is not blended.
_GRID_TRIES = 4


@dataclass(frozen=True)
class Blend:
    """The approach and the descent in one trajectory; ``descent_starts_s`` is when the TCP
    passes the point above the grasp and goes down the straight line."""

    trajectory: JointTrajectory
    descent_starts_s: float


def blend_approach_descent(
    solver: IKSolver,
    q_start: np.ndarray,
    q_above: np.ndarray,
    line: tuple[float, float, float, float, float],
    mot: MotionConfig,
    dt_s: float | None,
    unblended_s: float,
    descent_not_before_s: float = 0.0,
) -> Blend | None:
    """From rest at ``q_start`` through ``q_above`` (the TCP above the grasp) down the straight
    vertical ``line`` = (x, y, z_above, z_grasp, yaw) to rest at the grasp, without stopping
    at ``q_above``, and not before ``descent_not_before_s`` (the approach slowed to last that
    long: the fingers' pre-shape); None where that is not safe or not faster than
    ``unblended_s`` (see the module docstring)."""
    dt = check_dt(dt_s, mot)
    free = JointLimits.of_solver(mot, solver)
    q_start = measured_into_limits(np.asarray(q_start, float), free, mot.measured_limit_tolerance_rad)
    x, y, z_above, z_grasp, yaw = line
    for fraction in ENTRY_SPEED_FRACTIONS:
        descent = plan_vertical(
            solver, q_above, x, y, z_above, z_grasp, yaw, mot, dt, kind="near", start_speed_fraction=fraction
        )
        if not descent.ok or descent.trajectory is None:
            continue
        d = descent.trajectory
        approach = _approach_into(solver, q_start, d, free, mot, dt, descent_not_before_s)
        if approach is None or _dips_below(solver, approach, z_above - mot.path_tolerance_m):
            continue
        n = len(approach.t_s) - 1  # its last sample is the descent's first
        joined = JointTrajectory(
            t_s=np.arange(n + len(d.t_s)) * dt,
            q_rad=np.vstack([approach.q_rad[:n], d.q_rad]),
            dq_rad_s=np.vstack([approach.dq_rad_s[:n], d.dq_rad_s]),
            ddq_rad_s2=np.vstack([approach.ddq_rad_s2[:n], d.ddq_rad_s2]),
            dt_s=dt,
            # The faster of the two parts' limits: franky's dynamics factor (the descent's
            # knots carry their own, slower, velocities).
            planned_limits=approach.planned_limits,
            profile_end_s=approach.duration_s,
        )
        if joined.duration_s >= unblended_s:
            return None
        return Blend(trajectory=joined, descent_starts_s=approach.duration_s)
    return None


def _approach_into(
    solver: IKSolver,
    q_start: np.ndarray,
    descent: JointTrajectory,
    lim: JointLimits,
    mot: MotionConfig,
    dt: float,
    at_least_s: float,
) -> JointTrajectory | None:
    """A joint motion from rest at ``q_start`` arriving where ``descent`` starts, in its
    state, on the sampling grid, lasting at least ``at_least_s``, inside ``lim`` and the
    tool's speed cap (slowed as plan_joint_motion slows one); None if there is none."""
    goal, dq_goal, ddq_goal = descent.q_rad[0], descent.dq_rad_s[0], descent.ddq_rad_s2[0]
    cap = mot.tool_speed_max_m_s
    for _ in range(TCP_SPEED_RETRIES + 1):
        traj = _on_grid(q_start, goal, dq_goal, ddq_goal, lim, dt, at_least_s)
        if traj is None or limit_violations(traj, lim):
            return None
        peak = peak_tcp_speed_m_s(solver, traj)
        if peak <= cap:
            return traj
        # The same motion slower; the descent's entry velocity stays what it is, so a slowed
        # limit below it ends the tries (Ruckig refuses).
        lim = lim.slowed(cap * TCP_SPEED_MARGIN / peak)
        if np.any(np.abs(dq_goal) > lim.velocity_rad_s) or np.any(np.abs(ddq_goal) > lim.acceleration_rad_s2):
            return None
    return None


def _on_grid(
    q_start: np.ndarray,
    goal: np.ndarray,
    dq_goal: np.ndarray,
    ddq_goal: np.ndarray,
    lim: JointLimits,
    dt: float,
    at_least_s: float,
) -> JointTrajectory | None:
    """Ruckig's profile lasting a whole number of sampling periods, and at least
    ``at_least_s``, sampled (end included)."""
    minimum = math.ceil(at_least_s / dt - 1e-9) * dt if at_least_s > 0 else None
    for _ in range(_GRID_TRIES):
        try:
            profile = ruckig_profile(
                q_start,
                goal,
                lim.velocity_rad_s,
                lim.acceleration_rad_s2,
                lim.jerk_rad_s3,
                goal_velocity=dq_goal,
                goal_acceleration=ddq_goal,
                minimum_duration_s=minimum,
            )
        except MotionError:
            return None
        steps = profile.duration / dt
        if abs(steps - round(steps)) < 1e-6:
            break
        minimum = math.ceil(steps) * dt
    else:
        return None
    n = int(round(profile.duration / dt))
    q, dq, ddq = (np.empty((n + 1, len(goal))) for _ in range(3))
    for i in range(n + 1):
        p, v, a = profile.at_time(min(i * dt, profile.duration))
        q[i], dq[i], ddq[i] = p, v, a
    # The end is the descent's first state exactly (at_time carries round-off).
    q[-1], dq[-1], ddq[-1] = goal, dq_goal, ddq_goal
    return JointTrajectory(
        t_s=np.arange(n + 1) * dt,
        q_rad=q,
        dq_rad_s=dq,
        ddq_rad_s2=ddq,
        dt_s=dt,
        planned_limits=lim.dynamics(),
    )


def _dips_below(solver: IKSolver, approach: JointTrajectory, z_min_m: float) -> bool:
    """The TCP goes below ``z_min_m`` somewhere on the approach (read every few samples, as
    its speed is; the end is the point above the grasp itself)."""
    stride = max(1, int(round(TCP_SPEED_READ_S / approach.dt_s)))
    return any(float(solver.fk(q)[0][2]) < z_min_m for q in approach.q_rad[::stride])
