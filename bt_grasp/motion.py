"""The pick's arm motions for the Panda: the pick and the place.

The :class:`~bt_grasp.datatypes.JointTrajectory` (sampled at ``dt_s`` from ``t_s[0] == 0``)
is the contract between the planners and the arm drivers; it lives in :mod:`bt_grasp.datatypes`
so that the drivers need not import the planners. Joint-space motions (Ruckig, rest to rest)
are :mod:`bt_grasp.joint_motion`'s, straight vertical segments (descend, lift)
:mod:`bt_grasp.straight_segment`'s, the approach run on into the descent
:mod:`bt_grasp.blend`'s; this module builds the pick and the place on them.

Every trajectory is sampled at the driver's period (``1 / control_rate_hz``, 1 kHz for the
real arm, or the ``dt_s`` a simulation asks for) and checked sample by sample against the
joint position, velocity and acceleration limits before it is handed out.

- :func:`plan_pick` chains current -> above the grasp (joint motion) -> descend -> lift, from
  the faster of two postures above the grasp (the IK's and the elbow turned up), and runs the
  approach on into the descent where that is safe;
  :func:`plan_place` moves to the release pose (:func:`release_point_m`).
- The heights: :func:`pick_heights_m` (above, at and after the grasp) and
  :func:`vertical_goal_m` (where each of the tree's vertical moves ends).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from bt_grasp.blend import blend_approach_descent
from bt_grasp.config import KinematicsConfig, MotionConfig
from bt_grasp.datatypes import JointTrajectory
from bt_grasp.errors import PlanningError
from bt_grasp.joint_motion import (
    JointLimits,
    MotionError,
    check_q,
    limit_violations,
    measured_into_limits,
    plan_joint_motion,
)
from bt_grasp.kinematics import IKSolver, equivalent_yaw, top_down_pose
from bt_grasp.straight_segment import MotionPlan, failed_plan, plan_vertical

__all__ = [
    "JointLimits",
    "JointTrajectory",
    "MotionError",
    "MotionPlan",
    "PickPlan",
    "limit_violations",
    "measured_into_limits",
    "pick_heights_m",
    "plan_joint_motion",
    "plan_pick",
    "plan_place",
    "plan_vertical",
    "release_point_m",
    "vertical_goal_m",
]


# --------------------------------------------------------------------------- pick and place
@dataclass(frozen=True)
class PickPlan:
    """current -> above the grasp (joint motion) -> descend (straight) -> lift (straight).

    ``approach_descend``: the approach run on into the descent without the stop above the
    grasp (:mod:`bt_grasp.blend`), where that is safe and ``motion.blend_approach_descent``
    is on; it passes the point above the grasp at ``descent_starts_s``. ``approach`` and
    ``descend`` stay the unblended pair (what the tree falls back on)."""

    ok: bool
    reason: str
    approach: JointTrajectory | None
    descend: JointTrajectory | None
    lift: JointTrajectory | None
    q_grasp: np.ndarray | None
    yaw_used_rad: float
    ik_reason: str = ""  # the IK's reason when the IK was what failed ("" otherwise)
    approach_descend: JointTrajectory | None = None
    descent_starts_s: float = 0.0

    @property
    def duration_s(self) -> float:
        """Approach, descent and lift together, blended where planned so (0 for a failed plan)."""
        if not self.ok or self.approach is None or self.descend is None or self.lift is None:
            return 0.0
        if self.approach_descend is not None:
            return self.approach_descend.duration_s + self.lift.duration_s
        return self.approach.duration_s + self.descend.duration_s + self.lift.duration_s


def pick_heights_m(kin: KinematicsConfig) -> tuple[float, float, float]:
    """TCP z (base frame) above the grasp, at the grasp and after the lift.

    The approach and grasp heights are above the belt plane; the lift is above the grasp.
    """
    z_grasp = kin.belt_height_m + kin.grasp_height_m
    return kin.belt_height_m + kin.approach_height_m, z_grasp, z_grasp + kin.lift_height_m


VERTICAL_TARGETS = ("grasp", "back_off", "clear", "lift", "lift_clear")


def vertical_kind(target: str) -> str:
    """The kind of motion (MotionConfig.scales) of a vertical move to ``target``: the lifts
    raise the object in the fingers ("carry"); the others move the empty gripper by the
    object ("near")."""
    return "carry" if target in ("lift", "lift_clear") else "near"


def vertical_goal_m(target: str, z_now_m: float, kin: KinematicsConfig, back_off_m: float) -> float | None:
    """TCP z (base frame) where a straight vertical move from ``z_now_m`` ends.

    ``target``: "grasp" (down to the grasp height), "back_off" (up ``back_off_m``, the
    gripper's back-off), "lift" (the lift height above the grasp), "clear" (up to the
    approach height; None when the TCP is already there, within the IK's position tolerance),
    "lift_clear" (up to the lift height, the same way: an object in the fingers after a fault
    stopped the arm between the grasp and the bin).
    """
    z_above, z_grasp, z_lift = pick_heights_m(kin)
    if target == "grasp":
        return z_grasp
    if target == "back_off":
        return z_now_m + back_off_m
    if target == "lift":
        return z_lift
    if target == "clear":
        return z_above if z_now_m < z_above - kin.position_tolerance_m else None
    if target == "lift_clear":
        return z_lift if z_now_m < z_lift - kin.position_tolerance_m else None
    raise PlanningError(f"vertical_goal_m: unknown target {target!r} (valid: {', '.join(VERTICAL_TARGETS)})")


# Release points in the bin, in units of the spread: the centre, then around it.
RELEASE_PATTERN = ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))


def release_point_m(place_position_m: tuple[float, ...], spread_m: float, releases: int) -> np.ndarray:
    """Where the ``releases``-th release (0-based) opens the gripper, base frame: the bin's
    centre, then :data:`RELEASE_PATTERN` around it, so that the objects spread over the bin."""
    dx, dy = RELEASE_PATTERN[releases % len(RELEASE_PATTERN)]
    return np.asarray(place_position_m, dtype=float) + np.array([dx * spread_m, dy * spread_m, 0.0])


def plan_pick(
    solver: IKSolver,
    q_current: np.ndarray,
    grasp,
    kin: KinematicsConfig,
    mot: MotionConfig,
    dt_s: float | None = None,
    q_seed: np.ndarray | None = None,
    descent_not_before_s: float = 0.0,
) -> PickPlan:
    """Plan the three motions of a top-down pick of ``grasp`` (a RobotGrasp: x_m, y_m, yaw_rad).

    Both yaws of the parallel gripper are candidates: the nearer one first (the IK's choice),
    the other when the first one's descent or lift cannot be planned. For each yaw two
    postures above the grasp are planned, the IK's and the same pose turned towards
    ``kin.posture_*`` (:meth:`IKSolver.toward_posture`), and the faster pick is taken. The IK
    starts from ``q_seed`` (default: ``q_current``, where the approach starts): seeded from the
    ready pose, a pick from the bin takes the posture a pick from the ready pose takes, not the
    one nearest the bin's (whose descent, lift and carry can be twice as long). A blended
    approach passes the point above the grasp no sooner than ``descent_not_before_s`` (the
    time the fingers' pre-shape takes).
    """
    q_current = check_q(q_current, "q_current")
    q_ik = q_current if q_seed is None else check_q(q_seed, "q_seed")
    x, y, yaw = float(grasp.x_m), float(grasp.y_m), float(grasp.yaw_rad)
    z_above, z_grasp, z_lift = pick_heights_m(kin)
    # Fast refusal: the grasp pose itself out of reach (the far end of the belt).
    if not solver.geometry.may_reach(top_down_pose(x, y, z_grasp, yaw)):
        return PickPlan(False, "IK out_of_reach at the grasp", None, None, None, None, yaw, "out_of_reach")
    first = solver.solve(x, y, z_above, yaw, q_ik)
    if not first.ok:
        return PickPlan(
            False, f"IK {first.reason} above the grasp", None, None, None, None, yaw, first.reason
        )
    failures = []
    limits = JointLimits.of_solver(mot, solver)
    for yaw_try in (first.yaw_used_rad, equivalent_yaw(first.yaw_used_rad)):
        if yaw_try == first.yaw_used_rad:
            above = first
        else:
            above = solver.solve(x, y, z_above, yaw_try, q_ik, try_equivalent_yaw=False)
            if not above.ok:
                failures.append((f"IK {above.reason} above the grasp", above.reason))
                continue
        # Two postures above the grasp: the IK's (nearest the current configuration) and
        # the same pose with the arm turned towards the preferred posture (its self-motion,
        # see IKSolver.toward_posture). The faster pick of the two is taken.
        postures = [above.q_rad]
        if kin.posture_steps:
            turned = solver.toward_posture(above.q_rad, top_down_pose(x, y, z_above, yaw_try))
            if float(np.max(np.abs(turned - above.q_rad))) > 1e-3:
                postures.append(turned)
        best = None
        for q_above in postures:
            descend = plan_vertical(
                solver, q_above, x, y, z_above, z_grasp, yaw_try, mot, dt_s, vertical_kind("grasp")
            )
            if not descend.ok or descend.q_end is None:
                failures.append((f"descend: {descend.reason}", descend.ik_reason))
                continue
            lift = plan_vertical(
                solver, descend.q_end, x, y, z_grasp, z_lift, yaw_try, mot, dt_s, vertical_kind("lift")
            )
            if not lift.ok:
                failures.append((f"lift: {lift.reason}", lift.ik_reason))
                continue
            approach = plan_joint_motion(q_current, q_above, mot, dt_s, limits, tcp=solver)
            plan = PickPlan(
                True, "", approach, descend.trajectory, lift.trajectory, descend.q_end, yaw_try, ""
            )
            if best is None or plan.duration_s < best.duration_s:
                best = plan
        if best is not None:
            return _blended(
                solver, q_current, best, (x, y, z_above, z_grasp), mot, dt_s, descent_not_before_s
            )
    reason, ik_reason = failures[0]
    return PickPlan(False, reason, None, None, None, None, first.yaw_used_rad, ik_reason)


def _blended(
    solver: IKSolver,
    q_current: np.ndarray,
    plan: PickPlan,
    where: tuple[float, float, float, float],
    mot: MotionConfig,
    dt_s: float | None,
    descent_not_before_s: float,
) -> PickPlan:
    """``plan`` with its approach run on into its descent where that is safe (bt_grasp.blend)."""
    if not mot.blend_approach_descent or plan.approach is None or plan.descend is None:
        return plan
    x, y, z_above, z_grasp = where
    blend = blend_approach_descent(
        solver,
        q_current,
        plan.descend.q_rad[0],
        (x, y, z_above, z_grasp, plan.yaw_used_rad),
        mot,
        dt_s,
        unblended_s=plan.approach.duration_s + plan.descend.duration_s,
        descent_not_before_s=descent_not_before_s,
    )
    if blend is None:
        return plan
    return dataclasses.replace(
        plan, approach_descend=blend.trajectory, descent_starts_s=blend.descent_starts_s
    )


def plan_place(
    solver: IKSolver,
    q_current: np.ndarray,
    place_position_m,
    yaw_rad: float,
    mot: MotionConfig,
    dt_s: float | None = None,
) -> MotionPlan:
    """A joint motion to the release pose: TCP at place_position_m pointing down, yaw (or its
    twin, whichever is nearer)."""
    q_current = check_q(q_current, "q_current")
    p = np.asarray(place_position_m, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise PlanningError(f"place_position_m must be 3 finite values, got {place_position_m!r}")
    r = solver.solve(float(p[0]), float(p[1]), float(p[2]), float(yaw_rad), q_current)
    if not r.ok:
        return failed_plan(f"IK {r.reason} at the place position", r.reason)
    # The object is in the fingers: the carry's scales.
    limits = JointLimits.of_solver(mot, solver, kind="carry")
    traj = plan_joint_motion(q_current, r.q_rad, mot, dt_s, limits, tcp=solver)
    return MotionPlan(ok=True, reason="", trajectory=traj, q_end=r.q_rad.copy())
