"""Straight vertical TCP segments for the Panda (the descent, the lift, a back-off).

:func:`plan_vertical`: IK waypoints every ``cartesian_step_m`` along the line, each seeded by
the previous one (the same arm posture all the way), a C2 cubic spline q(s) through them over
the path length s, and a one-dimensional Ruckig profile s(t) (from rest, or entering the line
at a speed, to rest). The arm does not stop at the waypoints (Ruckig's own intermediate
waypoints need its cloud service, and stopping at each one would be slow); instead the limits
of s are derived from the spline's derivatives so that q' s', q'' s'^2 + q' s'' and
q''' s'^3 + 3 q'' s' s'' + q' s''' stay inside the joint limits. Straightness is verified, not
assumed: the TCP of every sample is computed by forward kinematics and must stay within
``path_tolerance_m`` of the line. :mod:`bt_grasp.motion` builds the pick on these.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicSpline, PchipInterpolator

from bt_grasp.config import MotionConfig
from bt_grasp.datatypes import JointTrajectory
from bt_grasp.errors import PlanningError
from bt_grasp.joint_motion import (
    TCP_SPEED_MARGIN,
    JointLimits,
    MotionError,
    check_dt,
    check_q,
    limit_violations,
    measured_into_limits,
    ruckig_profile,
    sample_times,
)
from bt_grasp.kinematics import IKSolver, top_down_pose, wrap_angle

# The spline's derivative maxima are taken on this many points per waypoint interval; the
# sample check afterwards catches what the grid missed (the plan then retries with tighter
# limits).
_DERIVATIVE_GRID_PER_SEGMENT = 16
_LIMIT_RETRIES = 6
_LIMIT_BACKOFF = 0.8


@dataclass(frozen=True)
class MotionPlan:
    """A planned motion, or why there is none (``reason`` for a person, ``ik_reason`` the
    IK's own reason when the IK was what failed)."""

    ok: bool
    reason: str
    trajectory: JointTrajectory | None
    q_end: np.ndarray | None
    ik_reason: str = ""


def failed_plan(reason: str, ik_reason: str = "") -> MotionPlan:
    return MotionPlan(ok=False, reason=reason, trajectory=None, q_end=None, ik_reason=ik_reason)


class _JointPath:
    """q(s) through the IK waypoints: a natural cubic spline per joint (C2, so the sampled
    acceleration is continuous), except for a joint whose spline would overshoot its position
    limit between waypoints (a joint resting on its limit along the segment): that one is
    interpolated shape-preserving (PCHIP, C1), which never leaves the waypoints' range."""

    def __init__(self, s_knots: np.ndarray, knots: np.ndarray, lim: JointLimits) -> None:
        # Natural end conditions: with two knots the spline is the straight joint-space line.
        cubic = CubicSpline(s_knots, knots, axis=0, bc_type="natural")
        grid = np.linspace(s_knots[0], s_knots[-1], (len(s_knots) - 1) * _DERIVATIVE_GRID_PER_SEGMENT + 1)
        q = cubic(grid)
        over = np.any((q < lim.q_lower_rad) | (q > lim.q_upper_rad), axis=0)
        self._cubic = cubic
        self._pchip = {int(j): PchipInterpolator(s_knots, knots[:, j]) for j in np.nonzero(over)[0]}

    def __call__(self, s: np.ndarray, nu: int = 0) -> np.ndarray:
        out = self._cubic(s, nu)
        for j, f in self._pchip.items():
            out[..., j] = f(s, nu)
        return out


def _path_limits(
    spline: _JointPath, length: float, n_knots: int, lim: JointLimits
) -> tuple[float, float, float]:
    """Limits of the path parameter s (m, m/s, m/s^2, m/s^3) that keep the joints in theirs."""
    s = np.linspace(0.0, length, max(2, (n_knots - 1) * _DERIVATIVE_GRID_PER_SEGMENT + 1))
    tiny = 1e-12  # a joint that does not move along the path constrains nothing
    d1 = np.maximum(np.max(np.abs(spline(s, 1)), axis=0), tiny)
    d2 = np.max(np.abs(spline(s, 2)), axis=0)
    d3 = np.max(np.abs(spline(s, 3)), axis=0)
    vmax, amax, jmax = lim.velocity_rad_s, lim.acceleration_rad_s2, lim.jerk_rad_s3
    # Share each joint limit between the terms: q' s' alone for velocity; for acceleration
    # q'' s'^2 may take half, q' s'' the rest; for jerk q''' s'^3 and 3 q'' s' s'' a third each.
    v_s = float(np.min(vmax / d1))
    with np.errstate(divide="ignore"):
        v_s = min(
            v_s,
            float(np.min(np.sqrt(0.5 * amax / np.maximum(d2, tiny)))),
            float(np.min(np.cbrt(jmax / 3.0 / np.maximum(d3, tiny)))),
        )
    a_s = float(np.min((amax - d2 * v_s**2) / d1))
    a_s = min(a_s, float(np.min(jmax / 3.0 / np.maximum(3.0 * d2 * v_s, tiny))))
    j_s = float(np.min((jmax - d3 * v_s**3 - 3.0 * d2 * v_s * a_s) / d1))
    return v_s, a_s, j_s


def plan_vertical(
    solver: IKSolver,
    q_start: np.ndarray,
    x: float,
    y: float,
    z_from: float,
    z_to: float,
    yaw: float,
    cfg_motion: MotionConfig,
    dt_s: float | None = None,
    kind: str = "near",
    start_speed_fraction: float = 0.0,
) -> MotionPlan:
    """A straight vertical TCP segment from z_from to z_to at (x, y), yaw held, at the scales of
    motion ``kind`` (MotionConfig.scales: "near" for the empty gripper by the object, "carry"
    for the lift of a held one).

    From rest by default; with ``start_speed_fraction`` > 0 the TCP enters the segment moving
    along it at that fraction of the segment's top speed (the approach run on into the
    descent, :mod:`bt_grasp.blend`), and a segment too short to stop on from that speed is
    refused. It always ends at rest.

    q_start must put the TCP at the segment's start (it is where the previous motion ended);
    a mismatch is a wiring mistake and raises :class:`PlanningError`. An IK failure on the way
    (the segment leaves the reach, or the arm would have to change posture) is a domain
    outcome: ``ok`` False with the reason.
    """
    cfg = cfg_motion
    q_start = check_q(q_start, "q_start")
    dt = check_dt(dt_s, cfg)
    for name, v in (("x", x), ("y", y), ("z_from", z_from), ("z_to", z_to), ("yaw", yaw)):
        if not math.isfinite(v):
            raise PlanningError(f"plan_vertical: {name} must be finite, got {v!r}")
    if not 0.0 <= start_speed_fraction <= 1.0:
        raise PlanningError(
            f"plan_vertical: start_speed_fraction must be in [0, 1], got {start_speed_fraction!r}"
        )
    kin = solver.cfg
    lim = JointLimits.of_solver(cfg, solver, kind=kind)
    # q_start may be measured (a lift from where the arm stands): onto the limits, as in
    # plan_joint_motion.
    q_start = measured_into_limits(q_start, lim, cfg.measured_limit_tolerance_rad)
    p0, yaw0 = solver.fk(q_start)
    start_err = float(np.linalg.norm(p0 - [x, y, z_from]))
    if start_err > kin.position_tolerance_m or abs(wrap_angle(yaw0 - yaw)) > kin.yaw_tolerance_rad:
        raise PlanningError(
            f"plan_vertical: q_start is {start_err * 1e3:.2f} mm / "
            f"{abs(wrap_angle(yaw0 - yaw)):.4f} rad away from the segment's start"
        )
    length = abs(z_to - z_from)
    if length == 0.0:
        traj = JointTrajectory(
            t_s=np.zeros(1),
            q_rad=q_start[None, :].copy(),
            dq_rad_s=np.zeros((1, 7)),
            ddq_rad_s2=np.zeros((1, 7)),
            dt_s=dt,
        )
        return MotionPlan(ok=True, reason="", trajectory=traj, q_end=q_start.copy())
    n_seg = max(1, int(math.ceil(length / cfg.cartesian_step_m - 1e-9)))
    direction = math.copysign(1.0, z_to - z_from)
    s_list, qs = [0.0], [q_start]
    for s_goal in np.linspace(0.0, length, n_seg + 1)[1:]:
        # Each step is halved (up to waypoint_bisections times) while the joints jump more
        # than max_waypoint_joint_step_rad: where the redundant arm swings fast (its elbow
        # turning about the shoulder-wrist line) that is just a finer path; a jump that does
        # not shrink is the solver changing arm posture, which is no straight segment.
        pending = [(float(s_goal), 0)]  # (path length, halvings so far)
        while pending:
            s_k, depth = pending[-1]
            z = z_from + direction * s_k
            r = solver.solve(x, y, z, yaw, qs[-1], try_equivalent_yaw=False)
            if not r.ok:
                return failed_plan(f"IK {r.reason} at z={z:.3f} m on the straight segment", r.reason)
            jump = float(np.max(np.abs(r.q_rad - qs[-1])))
            if jump > cfg.max_waypoint_joint_step_rad:
                if depth >= cfg.waypoint_bisections:
                    return failed_plan(
                        f"the arm would change posture at z={z:.3f} m (joint jump {jump:.2f} rad)",
                        "joint_limits",
                    )
                pending.append(((s_list[-1] + s_k) / 2, depth + 1))
                continue
            s_list.append(s_k)
            qs.append(r.q_rad)
            pending.pop()
    s_knots = np.array(s_list)
    knots = np.array(qs)
    spline = _JointPath(s_knots, knots, lim)
    v_s, a_s, j_s = _path_limits(spline, length, len(s_knots), lim)
    # s is the distance along the straight line, so the TCP's speed is s' times |dp/ds|, which
    # the spline through the IK waypoints keeps within a fraction of a percent of 1.
    v_s = min(v_s, cfg.tool_speed_max_m_s * TCP_SPEED_MARGIN)
    for _ in range(_LIMIT_RETRIES):
        if min(v_s, a_s, j_s) <= 0:
            return failed_plan("the segment's path is too curved in joint space for the limits")
        v_start = start_speed_fraction * v_s
        s_traj = ruckig_profile(
            np.zeros(1),
            np.array([length]),
            np.array([v_s]),
            np.array([a_s]),
            np.array([j_s]),
            start_velocity=np.array([v_start]) if v_start > 0 else None,
        )
        # Entering at speed, Ruckig may have to run past the end and come back: the fingers
        # below the grasp height. Refused; from rest it never does.
        if s_traj.position_extrema[0].max > length * (1.0 + 1e-9):
            return failed_plan(f"the segment is too short to stop on from {v_start:.3f} m/s")
        traj = _sample_path(spline, s_traj, length, dt, knots[-1], lim)
        bad = limit_violations(traj, lim)
        if not bad:
            break
        # The derivative maxima came from a grid; the samples found a little more. Tighter.
        v_s, a_s, j_s = v_s * _LIMIT_BACKOFF, a_s * _LIMIT_BACKOFF**2, j_s * _LIMIT_BACKOFF**3
    else:
        raise MotionError(f"straight segment breaks a limit: {bad[0]}")
    off_m, off_rad = _line_deviation(solver, traj.q_rad, x, y, z_from, z_to, yaw)
    if off_m > cfg.path_tolerance_m or off_rad > cfg.path_rotation_tolerance_rad:
        return failed_plan(
            f"the TCP leaves the straight line by {off_m * 1e3:.2f} mm, "
            f"{off_rad:.4f} rad (path tolerances {cfg.path_tolerance_m * 1e3:.2f} mm, "
            f"{cfg.path_rotation_tolerance_rad:.4f} rad)"
        )
    return MotionPlan(ok=True, reason="", trajectory=traj, q_end=knots[-1].copy())


def _sample_path(
    spline: _JointPath, s_traj, length: float, dt: float, q_end: np.ndarray, lim: JointLimits
) -> JointTrajectory:
    t = sample_times(s_traj.duration, dt)
    s = np.empty(len(t))
    sd = np.empty(len(t))
    sdd = np.empty(len(t))
    for i, ti in enumerate(t):
        p, v, a = s_traj.at_time(min(float(ti), s_traj.duration))
        s[i], sd[i], sdd[i] = p[0], v[0], a[0]
    s = np.clip(s, 0.0, length)
    d1 = spline(s, 1)
    q = spline(s)
    dq = d1 * sd[:, None]
    ddq = spline(s, 2) * (sd**2)[:, None] + d1 * sdd[:, None]
    q[-1], dq[-1], ddq[-1] = q_end, 0.0, 0.0
    return JointTrajectory(
        t_s=t, q_rad=q, dq_rad_s=dq, ddq_rad_s2=ddq, dt_s=dt, planned_limits=lim.dynamics()
    )


def _line_deviation(
    solver: IKSolver, q: np.ndarray, x: float, y: float, z_from: float, z_to: float, yaw: float
) -> tuple[float, float]:
    """Largest distance (m) of the sampled TCP from the segment, and largest turn (rad) of the
    TCP away from the top-down pose at the given yaw."""
    lo, hi = min(z_from, z_to), max(z_from, z_to)
    R_target_T = top_down_pose(x, y, 0.0, yaw).rotation.T
    worst_m = worst_rad = 0.0
    for qi in q:
        T = solver.fk_pose(qi)
        p = T.translation
        dz = max(lo - p[2], 0.0, p[2] - hi)
        worst_m = max(worst_m, math.sqrt((p[0] - x) ** 2 + (p[1] - y) ** 2 + dz**2))
        worst_rad = max(worst_rad, float(np.linalg.norm(pin.log3(R_target_T @ T.rotation))))
    return worst_m, worst_rad
