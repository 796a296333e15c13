"""An FR3 through franky 2.x: its ``Robot``, its motions, its own Ruckig executing them.

franky plans every motion itself, online, with Ruckig: a waypoint motion is one Ruckig profile
per waypoint, from the state reached, with the waypoint's velocity and zero acceleration as the
target (include/franky/motion/position_waypoint_motion.hpp). Resampling a planned trajectory
into dense waypoints therefore runs slower and off the planned path. So a trajectory is sent
as what franky executes exactly or nearly so (:func:`franky_motion_plan`):

* a point-to-point motion (the planner's joint motions: one Ruckig profile from rest to rest,
  every joint moving one way) whose TCP does not run along a straight line is one
  ``JointMotion`` to the goal: franky's Ruckig from the same limits makes the same kind of
  profile;
* a straight TCP segment (the vertical approach, descent and lift: a spline q(s) whose TCP
  stays on the line, checked here by forward kinematics), and anything else, is a
  ``JointWaypointMotion`` through knots of the plan every ``waypoint_period_s`` with the plan's
  velocities, close enough that franky's profiles between them keep the TCP within 1 mm of
  the planned line (tests/test_franka_conformance.py re-enacts franky's execution and
  measures it); the approach run on into the descent (a blend) is one waypoint where the
  approach's Ruckig profile ends, moving, then the descent's knots.

Either way the motion's relative dynamics factor makes franky's limits the planner's (the arm's
limits times the motion config's scales, relative to the robot's own limits), and the robot's
factor is ``real.franky_dynamics_factor`` (1: as planned). ``poll()`` is ``join_motion(timeout=0)``,
which raises what the control thread stored; every franky error there or in ``move`` (franky's
own exceptions, and the plain RuntimeError a planner error becomes) is the fault.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from bt_grasp.config import MotionConfig, RealConfig
from bt_grasp.drivers.protocols import ArmState, MotionStatus
from bt_grasp.drivers.real.franka import ArmReport, FrankaArmBase
from bt_grasp.errors import DriverError
from bt_grasp.motion import JointLimits, JointTrajectory

# A trajectory whose sampled TCP stays this close to the line between its ends, and moves at
# least STRAIGHT_MIN_LENGTH_M, is a straight segment (the planner's keep path_tolerance_m, 1 mm).
STRAIGHT_ATOL_M = 1.5e-3
STRAIGHT_MIN_LENGTH_M = 5e-3


def franky_errors(lib: Any) -> tuple[type[BaseException], ...]:
    """Every exception type franky raises: its own classes (found on the module: they do not
    all derive from franky.Exception) and RuntimeError, which a motion-planner error becomes."""
    found = {
        v
        for v in (getattr(lib, n, None) for n in dir(lib))
        if isinstance(v, type) and issubclass(v, BaseException) and v not in (BaseException, Exception)
    }
    return tuple(found | {RuntimeError})


@dataclass(frozen=True)
class FrankyMotionPlan:
    """What to send for one trajectory: the goal, or knots (position, velocity) ending at rest."""

    kind: str  # "joint" (a JointMotion to the goal) | "waypoints"
    knots_q: np.ndarray  # (K, 7)
    knots_dq: np.ndarray  # (K, 7)
    factor: tuple[float, float, float]  # relative dynamics (velocity, acceleration, jerk)


def line_deviation_m(tcp: np.ndarray) -> float:
    """Largest distance of the points (N, 3) from the segment between the first and the last."""
    a, b = tcp[0], tcp[-1]
    d = b - a
    n2 = float(d @ d)
    s = np.clip((tcp - a) @ d / n2, 0.0, 1.0) if n2 > 0 else np.zeros(len(tcp))
    return float(np.max(np.linalg.norm(tcp - (a + s[:, None] * d), axis=1)))


def _point_to_point(traj: JointTrajectory) -> bool:
    """From rest to rest with every joint moving one way (a Ruckig joint motion)."""
    rest = not np.any(traj.dq_rad_s[0]) and not np.any(traj.dq_rad_s[-1])
    steps = np.diff(traj.q_rad, axis=0)
    one_way = np.all((steps >= -1e-12).all(axis=0) | (steps <= 1e-12).all(axis=0))
    return bool(rest and one_way)


def planned_limits(traj: JointTrajectory, default: JointLimits) -> JointLimits:
    """The limits ``traj`` was planned under (its kind of motion's, slowed for the tool's speed
    cap), else ``default`` (the config's free moves'): franky re-plans a joint motion itself, and
    under the config's limits a carry planned slower, or a swing slowed for the cap, would run
    as fast as a free move."""
    if traj.planned_limits is None:
        return default
    v, a, j = traj.planned_limits
    return dataclasses.replace(default, velocity_rad_s=v, acceleration_rad_s2=a, jerk_rad_s3=j)


def franky_motion_plan(
    traj: JointTrajectory,
    plan_limits: JointLimits,
    robot_limits: tuple[np.ndarray, np.ndarray, np.ndarray],
    tcp_of: Callable[[np.ndarray], np.ndarray],
    knot_period_s: float = 0.05,
) -> FrankyMotionPlan:
    """How to send ``traj`` to franky (see the module docstring). ``plan_limits`` are the
    planner's, ``robot_limits`` franky's (velocity, acceleration, jerk); ``tcp_of(q)`` is the
    TCP position (forward kinematics). At the default knot period (50 ms) franky's execution of
    the planner's descents stays within 0.2 mm of the line (tests/test_franka_conformance.py)."""
    planned = (plan_limits.velocity_rad_s, plan_limits.acceleration_rad_s2, plan_limits.jerk_rad_s3)
    factor = tuple(float(np.clip(np.min(p / r), 1e-6, 1.0)) for p, r in zip(planned, robot_limits))
    goal = traj.q_rad[-1][None, :]
    step = max(1, len(traj.t_s) // 200)  # FK on a few hundred samples is plenty for a verdict
    tcp = np.array([tcp_of(q) for q in traj.q_rad[::step]] + [tcp_of(traj.q_rad[-1])])
    straight = (
        float(np.linalg.norm(tcp[-1] - tcp[0])) >= STRAIGHT_MIN_LENGTH_M
        and line_deviation_m(tcp) <= STRAIGHT_ATOL_M
    )
    if _point_to_point(traj) and not straight:
        return FrankyMotionPlan("joint", goal.copy(), np.zeros((1, 7)), factor)  # type: ignore[arg-type]
    # A leading Ruckig profile (the approach of a blend) is one waypoint, its end: franky's
    # Ruckig makes the same profile to it, where knots through a fast joint-space curve, each
    # reached with zero acceleration, would be run far slower and off the path.
    first = 0.0 if traj.profile_end_s is None else float(traj.profile_end_s)
    times = np.arange(first + knot_period_s, traj.duration_s - 0.5 * knot_period_s, knot_period_s)
    if first > 0.0:
        times = np.concatenate([[first], times])
    q = np.array([traj.sample(t) for t in times] + [traj.q_rad[-1]])
    dq = np.array([traj.sample_velocity(t) for t in times] + [np.zeros(7)])
    # Where the robot's limits are not the planner's in the same ratio on every joint, the
    # factor above is the smallest ratio: the planned velocities are then slowed alike.
    v_robot = robot_limits[0] * factor[0]
    scale = min(1.0, float(np.min(v_robot / np.maximum(np.abs(dq).max(axis=0), 1e-12))))
    return FrankyMotionPlan("waypoints", q, dq * scale, factor)  # type: ignore[arg-type]


class FrankyArm(FrankaArmBase):
    """An FR3 through franky (see the module docstring)."""

    backend = "franky"

    def __init__(
        self,
        cfg: RealConfig | None = None,
        motion_cfg: MotionConfig | None = None,
        module: Any = None,
        robot_factory: Callable[..., Any] | None = None,
    ) -> None:
        super().__init__(cfg, motion_cfg, module, robot_factory)
        self._robot: Any = None
        self._errors: tuple[type[BaseException], ...] = ()
        self._robot_limits: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._fk: Any = None  # the planner's model of this arm: TCP positions of the plans
        self.last_plan: FrankyMotionPlan | None = None  # what the last start() sent

    def connect(self) -> None:
        lib = self._load()
        errors = franky_errors(lib)
        rt = lib.RealtimeConfig
        factory = self._robot_factory if self._robot_factory is not None else lib.Robot
        c = self.cfg
        try:
            robot = factory(c.robot_host, realtime_config=(rt.Enforce if c.realtime_enforce else rt.Ignore))
            robot.relative_dynamics_factor = c.franky_dynamics_factor
            robot.set_load(c.payload_mass_kg, list(c.payload_com_m), list(c.payload_inertia_kg_m2))
            limits = tuple(
                np.array(lim.get(), dtype=float)
                for lim in (
                    robot.joint_velocity_limit,
                    robot.joint_acceleration_limit,
                    robot.joint_jerk_limit,
                )
            )
        except errors as exc:
            raise DriverError(
                f"arm (franky): cannot connect to {c.robot_host} ({type(exc).__name__}: {exc})"
            ) from None
        self._robot, self._lib, self._errors = robot, lib, errors
        self._robot_limits = limits  # type: ignore[assignment]
        from bt_grasp.config import KinematicsConfig
        from bt_grasp.kinematics import IKSolver
        from bt_grasp.robot_model import load_panda_arm

        self._fk = IKSolver(load_panda_arm(c.arm), KinematicsConfig())

    def disconnect(self) -> None:
        if self._robot is None:
            return
        self.stop()
        self._robot = None
        self._lib = None

    def state(self) -> ArmState:
        self._require_connected()
        if self._status is MotionStatus.RUNNING:
            self.poll()  # franky keeps a control-thread error until join_motion: surface it
        try:
            js = self._robot.current_joint_state
            q, dq = np.array(js.position, dtype=float), np.array(js.velocity, dtype=float)
        except self._errors as exc:
            self._fault_from(exc)
            q = dq = np.full(7, np.nan)
        return ArmState(q_rad=q, dq_rad_s=dq, moving=self._status is MotionStatus.RUNNING, fault=self._fault)

    def report(self) -> ArmReport:
        self._require_connected()
        try:
            st = self._robot.state
            return ArmReport.of_state(st)
        except self._errors as exc:
            raise DriverError(
                f"arm (franky): cannot read the robot's state ({type(exc).__name__}: {exc})"
            ) from None

    def start(self, trajectory: JointTrajectory) -> None:
        self._require_connected()
        self._check_start(trajectory, self.state().q_rad)
        if self._fault is not None:
            self._status = MotionStatus.FAILED
            return
        assert self._robot_limits is not None
        plan = franky_motion_plan(
            trajectory,
            planned_limits(trajectory, self.limits),
            self._robot_limits,
            lambda q: self._fk.fk(q)[0],
            self.cfg.waypoint_period_s,
        )
        try:
            self._robot.move(self._motion(plan), asynchronous=True)
        except self._errors as exc:  # e.g. the error of the previous motion
            self._fault_from(exc)
            return
        self._traj, self.last_plan = trajectory, plan
        self._status = MotionStatus.RUNNING

    def poll(self) -> MotionStatus:
        self._require_connected()
        if self._status is not MotionStatus.RUNNING:
            return self._status
        try:
            finished = self._robot.join_motion(timeout=0.0)
            q = np.array(self._robot.current_joint_state.position, dtype=float) if finished else None
        except self._errors as exc:  # the control thread's stored exception, a planner error
            self._fault_from(exc)
            return self._status
        if q is None:
            return MotionStatus.RUNNING
        err = self._goal_error(q)
        if err <= self.cfg.goal_tolerance_rad:
            self._status = MotionStatus.SUCCEEDED
        else:
            self._set_fault(f"goal not reached: motion ended {err:.4f} rad off")
        return self._status

    def stop(self) -> None:
        if self._robot is None:
            return
        if self._status is MotionStatus.RUNNING:
            try:  # decelerates within the limits; preempts the running motion
                self._robot.move(self._lib.JointStopMotion(), asynchronous=True)
            except self._errors as exc:
                self._fault_from(exc)
        if self._fault is None:
            self._status = MotionStatus.IDLE

    def recover(self) -> bool:
        self._require_connected()
        try:
            self._robot.join_motion(timeout=0.0)  # a stored error belongs to the fault, not to recovery
        except self._errors:
            pass
        try:
            ok = bool(self._robot.recover_from_errors()) and not bool(self._robot.has_errors)
        except self._errors as exc:
            self._fault = f"franky: recovery failed: {type(exc).__name__}: {exc}"
            self._status = MotionStatus.FAILED
            return False
        if not ok:
            self._fault = "franky: the robot still has errors after recovery"
            self._status = MotionStatus.FAILED
            return False
        return self._recovered()

    # ----------------------------------------------------------------- internals
    def _fault_from(self, exc: BaseException) -> None:
        self._set_fault(f"franky: {type(exc).__name__}: {exc}")

    def _motion(self, plan: FrankyMotionPlan) -> Any:
        lib = self._lib
        factor = lib.RelativeDynamicsFactor(*plan.factor)
        if plan.kind == "joint":
            return lib.JointMotion(lib.JointState(plan.knots_q[-1]), lib.ReferenceType.Absolute, factor)
        waypoints = [lib.JointWaypoint(lib.JointState(q, dq)) for q, dq in zip(plan.knots_q, plan.knots_dq)]
        return lib.JointWaypointMotion(waypoints, factor)
