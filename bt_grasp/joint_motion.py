"""Joint-space motions for the Panda: Ruckig's time-optimal, jerk-limited rest-to-rest profile.

:func:`plan_joint_motion` goes from rest to rest under the Panda's published limits scaled by
the config (:class:`JointLimits`). Phase synchronisation makes it a straight line in joint
space, so it never leaves the joint box its ends are in. Every trajectory is sampled at the
driver's period (``1 / control_rate_hz``, or the ``dt_s`` a simulation asks for) and checked
sample by sample against the limits (:func:`limit_violations`) before it is handed out.
Given the arm's kinematics (``tcp``: anything with ``tcp_speed_m_s(q, dq)``, the IK solver),
the TCP's speed is kept under ``cfg.tool_speed_max_m_s`` too: a motion that would be faster is
planned again with every limit scaled down (velocity by k, acceleration by k^2, jerk by k^3),
which is the same motion run slower, k = cap / peak.
:mod:`bt_grasp.motion` builds the pick's straight segments on the same pieces.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from bt_grasp.config import MotionConfig
from bt_grasp.datatypes import JointTrajectory
from bt_grasp.errors import PlanningError
from bt_grasp.robot_model import ARM_LIMITS

# The TCP's speed is read every this many seconds of a joint motion (its changes between two
# readings stay under a few hundredths of a m/s at the Panda's accelerations), and the slowed
# motion aims this far under the cap, so that the speed between two readings stays under it.
TCP_SPEED_READ_S = 0.004
TCP_SPEED_MARGIN = 0.97
TCP_SPEED_RETRIES = 4

# Sampled limits are checked with this slack: Ruckig's profiles touch the limits exactly and
# the samples carry round-off (relative 1e-9 of a limit is far below any physical meaning).
LIMIT_RTOL = 1e-9


class MotionError(PlanningError):
    """A trajectory could not be computed (Ruckig refused the input, or a limit check failed)."""


@dataclass(frozen=True)
class JointLimits:
    """Joint limits a trajectory must keep (the Panda's published ones, scaled)."""

    q_lower_rad: np.ndarray
    q_upper_rad: np.ndarray
    velocity_rad_s: np.ndarray
    acceleration_rad_s2: np.ndarray
    jerk_rad_s3: np.ndarray

    @classmethod
    def panda(
        cls,
        cfg: MotionConfig,
        q_lower_rad: np.ndarray | None = None,
        q_upper_rad: np.ndarray | None = None,
        arm_model: str = "panda",
        kind: str = "free",
    ) -> JointLimits:
        """The published limits of ``arm_model`` (robot_model.ARM_LIMITS) times the config's
        scales for a motion ``kind`` (MotionConfig.scales: "free", "near" or "carry"); the position limits
        from the model (the default: no position check, when the caller has no model at hand)."""
        inf = np.full(7, np.inf)
        arm = ARM_LIMITS[arm_model]
        v, a, j = cfg.scales(kind)
        return cls(
            q_lower_rad=-inf if q_lower_rad is None else np.asarray(q_lower_rad, float),
            q_upper_rad=inf if q_upper_rad is None else np.asarray(q_upper_rad, float),
            velocity_rad_s=arm.velocity_rad_s * v,
            acceleration_rad_s2=arm.acceleration_rad_s2 * a,
            jerk_rad_s3=arm.jerk_rad_s3 * j,
        )

    def slowed(self, k: float) -> JointLimits:
        """The same motion run ``k`` times as fast (k < 1: slower): velocity by k,
        acceleration by k^2, jerk by k^3; the position limits as they are."""
        return dataclasses.replace(
            self,
            velocity_rad_s=self.velocity_rad_s * k,
            acceleration_rad_s2=self.acceleration_rad_s2 * k**2,
            jerk_rad_s3=self.jerk_rad_s3 * k**3,
        )

    def dynamics(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(velocity, acceleration, jerk) limits: JointTrajectory.planned_limits."""
        return (self.velocity_rad_s.copy(), self.acceleration_rad_s2.copy(), self.jerk_rad_s3.copy())

    @classmethod
    def of_solver(cls, cfg: MotionConfig, solver: Any, kind: str = "free") -> JointLimits:
        """The limits of the arm the IK solver's model is (its position limits, its dynamics)."""
        arm_model = getattr(solver.arm, "name", "panda")
        return cls.panda(cfg, solver.q_lower_rad, solver.q_upper_rad, arm_model, kind)


def limit_violations(traj: JointTrajectory, limits: JointLimits) -> list[str]:
    """Every way the samples break the limits, one line each (empty: within the limits)."""
    out = []
    checks = (
        ("position", traj.q_rad, limits.q_lower_rad, limits.q_upper_rad),
        ("velocity", traj.dq_rad_s, -limits.velocity_rad_s, limits.velocity_rad_s),
        ("acceleration", traj.ddq_rad_s2, -limits.acceleration_rad_s2, limits.acceleration_rad_s2),
    )
    for name, values, lo, hi in checks:
        slack_lo = np.where(np.isfinite(lo), np.abs(lo) * LIMIT_RTOL, 0.0)
        slack_hi = np.where(np.isfinite(hi), np.abs(hi) * LIMIT_RTOL, 0.0)
        bad = (values < lo - slack_lo) | (values > hi + slack_hi)
        if not np.all(np.isfinite(values)):
            out.append(f"{name}: non-finite samples")
        for j in np.unique(np.nonzero(bad)[1]):
            i = int(np.nonzero(bad[:, j])[0][0])
            out.append(
                f"{name} of joint {j + 1} at t={traj.t_s[i]:.3f} s: {values[i, j]:.4f} "
                f"outside [{lo[j]:.4f}, {hi[j]:.4f}]"
            )
    return out


# --------------------------------------------------------------------------- joint motions
def ruckig_rest_to_rest(start: np.ndarray, goal: np.ndarray, v: np.ndarray, a: np.ndarray, j: np.ndarray):
    """Ruckig's offline time-optimal rest-to-rest trajectory (errors wrapped)."""
    return ruckig_profile(start, goal, v, a, j)


def ruckig_profile(
    start: np.ndarray,
    goal: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    j: np.ndarray,
    start_velocity: np.ndarray | None = None,
    goal_velocity: np.ndarray | None = None,
    goal_acceleration: np.ndarray | None = None,
    minimum_duration_s: float | None = None,
):
    """Ruckig's offline time-optimal jerk-limited trajectory from ``start`` (at rest, or moving
    at ``start_velocity``) to ``goal`` (at rest, or arriving with ``goal_velocity`` and
    ``goal_acceleration``), lasting at least ``minimum_duration_s`` (errors wrapped).

    Between states at rest the joints are phase-synchronised: every joint follows the same
    normalised profile, so the motion is the straight joint-space line between two in-limit
    ends. With a moving end that line does not exist; the joints are time-synchronised (they
    arrive together) and the caller checks where the path goes.
    """
    from ruckig import InputParameter, Result, Ruckig, RuckigError, Synchronization, Trajectory

    dofs = len(start)
    zeros = [0.0] * dofs

    def listed(x: np.ndarray | None) -> list[float]:
        return zeros if x is None else [float(e) for e in x]

    otg = Ruckig(dofs)  # offline: no control period needed, the trajectory is sampled later
    inp = InputParameter(dofs)
    inp.current_position = listed(start)
    inp.current_velocity = listed(start_velocity)
    inp.current_acceleration = zeros
    inp.target_position = listed(goal)
    inp.target_velocity = listed(goal_velocity)
    inp.target_acceleration = listed(goal_acceleration)
    inp.max_velocity = listed(v)
    inp.max_acceleration = listed(a)
    inp.max_jerk = listed(j)
    at_rest = start_velocity is None and goal_velocity is None and goal_acceleration is None
    # From rest to rest phase synchronisation is always possible (Ruckig falls back to time
    # synchronisation where it is not).
    inp.synchronization = Synchronization.Phase if at_rest else Synchronization.Time
    if minimum_duration_s is not None:
        inp.minimum_duration = float(minimum_duration_s)
    traj = Trajectory(dofs)
    try:
        result = otg.calculate(inp, traj)
    except RuckigError as exc:
        raise MotionError(f"Ruckig refused the motion: {str(exc).strip()}") from None
    if result not in (Result.Working, Result.Finished):
        raise MotionError(f"Ruckig failed: {result}")
    return traj


def sample_times(duration_s: float, dt_s: float) -> np.ndarray:
    """0, dt, 2 dt ... up to the first sample at or after the end (held at the goal)."""
    n = int(math.ceil(duration_s / dt_s - 1e-9)) + 1
    return np.arange(n) * dt_s


def check_dt(dt_s: float | None, cfg: MotionConfig) -> float:
    dt = 1.0 / cfg.control_rate_hz if dt_s is None else float(dt_s)
    if not (math.isfinite(dt) and dt > 0):
        raise PlanningError(f"dt_s must be > 0, got {dt_s!r}")
    return dt


def check_q(q: np.ndarray, name: str) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape != (7,):
        raise PlanningError(f"{name} must have 7 joint values, got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise PlanningError(f"{name} must be finite")
    return q


def measured_into_limits(
    q: np.ndarray, limits: JointLimits, tolerance_rad: float, name: str = "q_start"
) -> np.ndarray:
    """A measured configuration brought onto its joint limits when it is at most tolerance_rad
    beyond them; farther out raises :class:`MotionError` naming the joint."""
    lo, hi = limits.q_lower_rad, limits.q_upper_rad
    beyond = np.maximum(lo - q, q - hi)
    j = int(np.argmax(beyond))
    if beyond[j] > tolerance_rad:
        raise MotionError(
            f"{name}: joint {j + 1} at {q[j]:.5f} rad is {beyond[j]:.2e} rad beyond "
            f"its limits [{lo[j]:.4f}, {hi[j]:.4f}]"
        )
    return np.clip(q, lo, hi)


def plan_joint_motion(
    q_start: np.ndarray,
    q_goal: np.ndarray,
    cfg: MotionConfig,
    dt_s: float | None = None,
    limits: JointLimits | None = None,
    tcp: Any = None,
    kind: str = "free",
) -> JointTrajectory:
    """Time-optimal jerk-limited joint motion from rest at q_start to rest at q_goal.

    q_start is usually measured: within ``cfg.measured_limit_tolerance_rad`` beyond a limit
    it is planned from the limit (the first sample is then that close to the measurement).
    With ``tcp`` (the IK solver) the TCP stays under ``cfg.tool_speed_max_m_s``. ``kind``
    picks the scales when ``limits`` is not given (MotionConfig.scales).
    """
    lim = JointLimits.panda(cfg, kind=kind) if limits is None else limits
    out = _plan_joint_motion(q_start, q_goal, cfg, dt_s, lim)
    if tcp is None:
        return out
    cap = cfg.tool_speed_max_m_s
    for _ in range(TCP_SPEED_RETRIES):
        peak = peak_tcp_speed_m_s(tcp, out)
        if peak <= cap * TCP_SPEED_MARGIN:
            return out
        lim = lim.slowed(cap * TCP_SPEED_MARGIN / peak)
        out = _plan_joint_motion(q_start, q_goal, cfg, dt_s, lim)
    if peak_tcp_speed_m_s(tcp, out) > cap:
        raise MotionError(f"joint motion: the TCP would move faster than {cap} m/s however it is slowed")
    return out


def peak_tcp_speed_m_s(tcp: Any, traj: JointTrajectory, every_s: float = TCP_SPEED_READ_S) -> float:
    """The TCP's highest linear speed over the trajectory, read every ``every_s`` (and at the
    last sample)."""
    stride = max(1, int(round(every_s / traj.dt_s))) if traj.dt_s > 0 else 1
    idx = list(range(0, len(traj.t_s), stride))
    if idx[-1] != len(traj.t_s) - 1:
        idx.append(len(traj.t_s) - 1)
    return max(tcp.tcp_speed_m_s(traj.q_rad[i], traj.dq_rad_s[i]) for i in idx)


def _plan_joint_motion(
    q_start: np.ndarray,
    q_goal: np.ndarray,
    cfg: MotionConfig,
    dt_s: float | None,
    lim: JointLimits,
) -> JointTrajectory:
    q_start, q_goal = check_q(q_start, "q_start"), check_q(q_goal, "q_goal")
    dt = check_dt(dt_s, cfg)
    q_start = measured_into_limits(q_start, lim, cfg.measured_limit_tolerance_rad)
    traj = ruckig_rest_to_rest(q_start, q_goal, lim.velocity_rad_s, lim.acceleration_rad_s2, lim.jerk_rad_s3)
    t = sample_times(traj.duration, dt)
    q = np.empty((len(t), 7))
    dq = np.empty_like(q)
    ddq = np.empty_like(q)
    for i, ti in enumerate(t):
        p, v, a = traj.at_time(min(float(ti), traj.duration))
        q[i], dq[i], ddq[i] = p, v, a
    # The held end sample is the goal exactly (at_time(duration) carries round-off).
    q[-1], dq[-1], ddq[-1] = q_goal, 0.0, 0.0
    out = JointTrajectory(t_s=t, q_rad=q, dq_rad_s=dq, ddq_rad_s2=ddq, dt_s=dt, planned_limits=lim.dynamics())
    bad = limit_violations(out, lim)
    if bad:
        raise MotionError(f"joint motion breaks a limit: {bad[0]}")
    return out
