"""Arm behaviours: PlanApproach (IK + Ruckig), Move and its variants, Descend; the moves with
the object in the fingers are in :mod:`bt_grasp.behaviours.carry`.

Every arm motion follows one pattern (:class:`_ArmMotion`): ``initialise`` makes the
trajectory from where the arm really is and starts it, ``update`` polls, ``terminate(INVALID)``
stops the arm. The tree bounds each one with a :class:`~bt_grasp.behaviours.timing.ClockTimeout`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from py_trees.common import Status

from bt_grasp import joint_motion
from bt_grasp import motion as core_motion
from bt_grasp.behaviours import keys
from bt_grasp.behaviours.base import (
    CAUSE_ARM_FAULT,
    CAUSE_GRIPPER,
    CAUSE_IK,
    CellBehaviour,
)
from bt_grasp.behaviours.gripper import preshape_width_m
from bt_grasp.config import GripperConfig, KinematicsConfig, MotionConfig, TreeConfig
from bt_grasp.datatypes import JointTrajectory, MotionStatus, RobotGrasp
from bt_grasp.kinematics import IKSolver


class _NeedsSolver(CellBehaviour):
    """``setup(solver=..., solver_direct=...)``: the IK solvers the tree shares
    (:func:`bt_grasp.trees.services.make_solvers`); ``solver_direct`` defaults to ``solver``."""

    def __init__(self, name: str, motion: MotionConfig) -> None:
        super().__init__(name)
        self.motion_cfg = motion
        self._solver: IKSolver | None = None
        self.solver_direct: IKSolver | None = None

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        self._solver = self.require(kwargs, "solver")
        self.solver_direct = kwargs.get("solver_direct", self._solver)

    @property
    def solver(self) -> IKSolver:
        if self._solver is None:
            raise RuntimeError(f"{type(self).__name__} '{self.name}': ticked before setup(solver=...)")
        return self._solver

    def q_now(self) -> np.ndarray:
        return np.asarray(self.cell.arm.state().q_rad, dtype=float)

    def tcp_now(self) -> tuple[float, float, float]:
        """Where the TCP is (base frame, m), by forward kinematics of the arm's reading."""
        p, _ = self.solver.fk(self.q_now())
        return (float(p[0]), float(p[1]), float(p[2]))


class PlanApproach(_NeedsSolver):
    """IK for the current grasp and the Ruckig trajectories of the pick (approach, descend, lift).

    Every plan tries both yaws of the parallel gripper (yaw and yaw + pi, the nearer first:
    :func:`bt_grasp.motion.plan_pick`). ``recovery=False`` seeds the IK from the current
    configuration only (cheap, and what works nearly always); ``recovery=True`` adds the
    random restarts (``kinematics.max_restarts`` other seeds). FAILURE: cause "ik", with the
    IK's reason. Given ``gripper``, an approach run on into the descent reaches it no sooner
    than the fingers' pre-shape is done (:meth:`preshape_s`).
    """

    READS = (keys.GRASP_CURRENT, keys.MOTION_IK_TRIES)
    WRITES = (keys.MOTION_PICK, keys.MOTION_IK_TRIES)
    REPORTS_FAILURES = True

    # Beyond the fingers' travel at gripper.finger_speed_m_s, the time a pre-shape takes: the
    # servo's settle, the approach's check ahead of the descent (Move.PRESHAPE_CHECK_LEAD_S)
    # and a tick or two.
    PRESHAPE_MARGIN_S = 0.2

    def __init__(
        self,
        name: str,
        kinematics: KinematicsConfig,
        motion: MotionConfig,
        recovery: bool = False,
        gripper: GripperConfig | None = None,
    ) -> None:
        super().__init__(name, motion)
        self.kinematics_cfg = kinematics
        self.recovery = recovery
        self.gripper_cfg = gripper
        self.ready_q = np.asarray(motion.home_q_rad, dtype=float)

    def preshape_s(self, grasp: RobotGrasp) -> float:
        """How long the fingers take from where they are to the grasp's pre-shape (0 without
        the gripper config: no blended approach waits for them)."""
        g = self.gripper_cfg
        if g is None:
            return 0.0
        travel = abs(float(self.cell.gripper.state().width_m) - preshape_width_m(grasp, g))
        return travel / g.finger_speed_m_s + self.PRESHAPE_MARGIN_S

    def update(self) -> Status:
        grasp: RobotGrasp | None = self.get(keys.GRASP_CURRENT)
        if grasp is None:
            return self.fail(CAUSE_IK, "no current grasp to plan")
        self.set(keys.MOTION_IK_TRIES, self.get(keys.MOTION_IK_TRIES, 0) + 1)
        solver = self.solver if self.recovery or self.solver_direct is None else self.solver_direct
        # The IK is seeded from the ready pose wherever the arm is (the bin, after a carry that
        # confirmed this grasp): the posture above the grasp is the one the pick was made for.
        plan = core_motion.plan_pick(
            solver,
            self.q_now(),
            grasp,
            self.kinematics_cfg,
            self.motion_cfg,
            q_seed=self.ready_q,
            descent_not_before_s=self.preshape_s(grasp),
        )
        where = f"({grasp.x_m:.3f}, {grasp.y_m:.3f}) m, yaw {math.degrees(grasp.yaw_rad):.0f} deg"
        if not plan.ok:
            self.set(keys.MOTION_PICK, None)
            return self.fail(CAUSE_IK, f"IK at {where}: {plan.reason}")
        self.set(keys.MOTION_PICK, plan)
        return self.ok(
            f"IK at {where}: yaw used {math.degrees(plan.yaw_used_rad):.0f} deg, pick {plan.duration_s:.2f} s"
        )


class _ArmMotion(_NeedsSolver):
    """Make a trajectory (``make``), start it, poll it; stop the arm when preempted."""

    REPORTS_FAILURES = True

    def __init__(self, name: str, motion: MotionConfig) -> None:
        super().__init__(name, motion)
        self.started = False
        self.problem: str | None = None
        self.trajectory: JointTrajectory | None = None
        self.t0_s = 0.0

    def make(self) -> JointTrajectory | str | None:
        """The trajectory; a str is why there is none (FAILURE); None: already there."""
        raise NotImplementedError  # pragma: no cover

    fail_cause = CAUSE_IK  # no trajectory: the planner could not make one

    def rise_in_joint_space(self, target: str, kinematics: KinematicsConfig) -> JointTrajectory | str | None:
        """A joint-space move to the pose above where the TCP is, at the height of the vertical
        ``target`` (its yaw kept, the target's scales): the fallback of a straight rise that
        cannot be planned from the posture a fault left. None when the TCP is high enough."""
        q = self.q_now()
        p, yaw = self.solver.fk(q)
        z_to = core_motion.vertical_goal_m(target, float(p[2]), kinematics, 0.0)  # no back-off
        if z_to is None:
            return None
        r = self.solver.solve(float(p[0]), float(p[1]), z_to, yaw, q)
        if not r.ok:
            return f"no configuration above ({p[0]:.3f}, {p[1]:.3f}) m: IK {r.reason}"
        kind = core_motion.vertical_kind(target)
        return joint_motion.plan_joint_motion(q, r.q_rad, self.motion_cfg, tcp=self.solver, kind=kind)

    def initialise(self) -> None:
        self.started = False
        self.problem = None
        self.trajectory = None
        made = self.make()
        if isinstance(made, str):
            self.problem = made
            return
        self.trajectory = made
        if made is not None:
            self.cell.arm.start(made)
            self.started = True
            self.t0_s = self.cell.clock.now_s()

    already_there = "already there"  # what a motion with nothing to do reports

    def update(self) -> Status:
        if self.problem is not None:
            return self.fail(self.fail_cause, self.problem)
        if self.trajectory is None:
            return self.ok(self.already_there)
        status = self.cell.arm.poll()
        if status is MotionStatus.RUNNING:
            return self.watch() or self.running(self.running_text())
        self.started = False
        if status is MotionStatus.SUCCEEDED:
            return self.arrived()
        fault = self.cell.arm.state().fault
        return self.fail(CAUSE_ARM_FAULT, f"arm {status.value}: {fault or 'stopped'}")

    def watch(self) -> Status | None:
        """Checked every tick while moving; a Status ends the motion (the arm is stopped)."""
        return None

    def running_text(self) -> str:
        duration = self.trajectory.duration_s if self.trajectory is not None else 0.0
        return f"{self.cell.clock.now_s() - self.t0_s:.2f} / {duration:.2f} s"

    def arrived(self) -> Status:
        return self.ok(f"arrived in {self.cell.clock.now_s() - self.t0_s:.2f} s")

    def stop_arm(self) -> None:
        if self.started:
            self.cell.arm.stop()
        self.started = False

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:
            self.stop_arm()


PICK_SEGMENTS = ("approach", "descend", "lift")


class Move(_ArmMotion):
    """Follow one stored segment of the pick plan (``segment``: "approach" | "descend" | "lift"),
    re-planned from the arm's reading when it has drifted more than ``tree.replan_tolerance_rad``
    from the segment's start.

    Given ``gripper``, the approach follows the plan's approach run on into the descent when
    there is one (PickPlan.approach_descend, bt_grasp.blend); drifted, it goes to the point
    above the grasp instead (where the unblended descent starts), never straight to the grasp.
    A blended approach watches the fingers: from ``PRESHAPE_CHECK_LEAD_S`` before
    the descent begins they must be pre-shaped, at the pre-shape opening (within
    ``gripper.hold_width_tolerance_m``) or done moving without a fault (the pre-shape's own
    node fails a move that ended elsewhere), else the arm is stopped above the object and the
    move fails with cause "gripper".
    """

    READS: tuple[str, ...] = (keys.MOTION_PICK, keys.GRASP_CURRENT)
    # The check starts this long before the TCP passes the point above the grasp: the tree
    # ticks every few tens of ms and the arm, coming down at the descent's speed, stops within
    # a few cm; it is still far above the object (the approach height) when it has.
    PRESHAPE_CHECK_LEAD_S = 0.1

    def __init__(
        self,
        name: str,
        segment: str,
        motion: MotionConfig,
        tree: TreeConfig,
        gripper: GripperConfig | None = None,
    ) -> None:
        super().__init__(name, motion)
        if segment not in PICK_SEGMENTS:
            raise ValueError(f"Move '{name}': unknown segment {segment!r}")
        self.segment = segment
        self.replan_tolerance_rad = tree.replan_tolerance_rad
        self.gripper_cfg = gripper
        self.descent_starts_s: float | None = None  # a blended approach's; None: no descent in it
        self.preshape_seen = False

    def make(self) -> JointTrajectory | str | None:
        plan = self.get(keys.MOTION_PICK)
        self.descent_starts_s, self.preshape_seen = None, False
        stored = stored_segment(plan, self.segment)
        if stored is None:
            return f"no {self.segment} trajectory planned"
        q = self.q_now()
        # A blend only with the fingers watched (the gripper config): without it, the stop above
        # the object is where the pre-shape is waited for.
        blended = plan.approach_descend if self.segment == "approach" and self.gripper_cfg else None
        if blended is not None and starts_at(blended, q, self.replan_tolerance_rad):
            self.descent_starts_s = plan.descent_starts_s
            return blended
        if starts_at(stored, q, self.replan_tolerance_rad):
            return stored
        return joint_motion.plan_joint_motion(q, stored.q_rad[-1], self.motion_cfg, tcp=self.solver)

    def watch(self) -> Status | None:
        if self.descent_starts_s is None or self.preshape_seen or self.gripper_cfg is None:
            return None
        elapsed = self.cell.clock.now_s() - self.t0_s
        if elapsed < self.descent_starts_s - self.PRESHAPE_CHECK_LEAD_S:
            return None
        g = self.gripper_cfg
        want = preshape_width_m(self.get(keys.GRASP_CURRENT), g)
        state = self.cell.gripper.state()
        width = float(state.width_m)
        done = not state.moving and state.fault is None
        if done or abs(width - want) <= g.hold_width_tolerance_m:
            self.preshape_seen = True
            return None
        self.stop_arm()
        doing = f"faulted ({state.fault})" if state.fault else "still moving"
        return self.fail(
            CAUSE_GRIPPER,
            f"the fingers {doing} at {width * 1e3:.1f} mm, not pre-shaped to {want * 1e3:.1f} mm, as "
            "the descent was to begin: the arm stopped above the object",
        )

    def running_text(self) -> str:
        text = super().running_text()
        if self.descent_starts_s is None:
            return text
        return f"{text}, going on into the descent at {self.descent_starts_s:.2f} s"


def stored_segment(plan: Any, segment: str) -> JointTrajectory | None:
    """The pick plan's (/motion/pick) trajectory of ``segment``, None without a plan."""
    return None if plan is None else getattr(plan, segment)


def starts_at(trajectory: JointTrajectory, q: np.ndarray, tolerance_rad: float) -> bool:
    """The trajectory starts within ``tolerance_rad`` (every joint) of ``q``: it can be followed
    from there as planned."""
    return float(np.max(np.abs(trajectory.q_rad[0] - q))) <= tolerance_rad


class MoveToPose(_ArmMotion):
    """A joint-space move to a configuration (default: the ready pose ``motion.home_q_rad``);
    nothing happens within ``tree.at_pose_tolerance_rad`` of it."""

    def __init__(
        self, name: str, motion: MotionConfig, tree: TreeConfig, q_goal_rad: tuple[float, ...] | None = None
    ) -> None:
        super().__init__(name, motion)
        self.q_goal = np.asarray(motion.home_q_rad if q_goal_rad is None else q_goal_rad, dtype=float)
        self.at_pose_tolerance_rad = tree.at_pose_tolerance_rad

    def make(self) -> JointTrajectory | str | None:
        q = self.q_now()
        if float(np.max(np.abs(q - self.q_goal))) <= self.at_pose_tolerance_rad:
            return None
        return joint_motion.plan_joint_motion(q, self.q_goal, self.motion_cfg, tcp=self.solver)


class RiseClear(_ArmMotion):
    """A joint-space move to the pose above where the TCP is (the approach height, its yaw).

    The fallback of the straight "clear" lift when that cannot be planned: after a collision
    or a fault the arm may stop in a posture from which the straight line needs a posture
    change. The IK uses the restarts; nothing happens when the TCP is already high enough.
    """

    def __init__(self, name: str, kinematics: KinematicsConfig, motion: MotionConfig) -> None:
        super().__init__(name, motion)
        self.kinematics_cfg = kinematics

    def make(self) -> JointTrajectory | str | None:
        # After a fault near the object: its moves' scales ("clear" is a "near" move).
        return self.rise_in_joint_space("clear", self.kinematics_cfg)


class MoveVertical(_ArmMotion):
    """A straight vertical TCP segment from where the TCP is, keeping its yaw.

    ``target``: "grasp" (down to the grasp height), "back_off" (up ``gripper.back_off_m``),
    "clear" (up to the approach height if below it; nothing when above), "lift" (Lift).
    A subclass with a ``SEGMENT`` of the pick plan (:class:`Descend`, :class:`Lift`) follows
    the plan's stored segment when the arm is within ``tree.replan_tolerance_rad`` of its
    start (the plan made it with the approach, from where the previous segment ends): the
    segment is planned once, and here only when the arm is elsewhere.
    """

    SEGMENT: str | None = None

    def __init__(
        self,
        name: str,
        target: str,
        kinematics: KinematicsConfig,
        motion: MotionConfig,
        gripper: GripperConfig,
        tree: TreeConfig | None = None,
    ) -> None:
        super().__init__(name, motion)
        if target not in core_motion.VERTICAL_TARGETS:
            raise ValueError(f"MoveVertical '{name}': unknown target {target!r}")
        if self.SEGMENT is not None and tree is None:
            raise ValueError(f"{type(self).__name__} '{name}': following the stored segment needs tree")
        self.target = target
        self.kinematics_cfg = kinematics
        self.gripper_cfg = gripper
        self.tree_cfg = tree

    def make(self) -> JointTrajectory | str | None:
        q = self.q_now()
        if self.SEGMENT is not None and self.tree_cfg is not None:  # (__init__ requires the tree)
            stored = stored_segment(self.get(keys.MOTION_PICK), self.SEGMENT)
            if stored is not None and starts_at(stored, q, self.tree_cfg.replan_tolerance_rad):
                return stored
        # The segment starts exactly where the TCP is (x, y, yaw from the arm's reading):
        # after the approach that is above the grasp, after a back-off above the contact.
        p, yaw = self.solver.fk(q)
        z_to = core_motion.vertical_goal_m(
            self.target, float(p[2]), self.kinematics_cfg, self.gripper_cfg.back_off_m
        )
        if z_to is None:
            return None
        kind = core_motion.vertical_kind(self.target)
        mp = core_motion.plan_vertical(
            self.solver, q, float(p[0]), float(p[1]), float(p[2]), z_to, yaw, self.motion_cfg, kind=kind
        )
        if not mp.ok or mp.trajectory is None:
            return f"vertical move to z {z_to:.3f} m: {mp.reason}"
        return mp.trajectory


class PickSegment(MoveVertical):
    """A vertical move of the pick plan: its ``TARGET`` height, its stored ``SEGMENT``."""

    TARGET = ""

    def __init__(
        self,
        name: str,
        kinematics: KinematicsConfig,
        motion: MotionConfig,
        gripper: GripperConfig,
        tree: TreeConfig,
    ) -> None:
        super().__init__(name, self.TARGET, kinematics, motion, gripper, tree)


class Descend(PickSegment):
    """Down to the grasp height: the pick plan's descent, from where the approach ended;
    nothing to do where the approach ran on into the descent (PickPlan.approach_descend) and
    the arm stands where that ended."""

    READS = (keys.MOTION_PICK,)
    SEGMENT = "descend"
    TARGET = "grasp"
    already_there = "at the grasp height: the approach went on into the descent"

    def make(self) -> JointTrajectory | str | None:
        plan = self.get(keys.MOTION_PICK)
        blended = None if plan is None else plan.approach_descend
        if blended is not None and self.tree_cfg is not None:
            q = self.q_now()
            if float(np.max(np.abs(blended.q_rad[-1] - q))) <= self.tree_cfg.replan_tolerance_rad:
                return None
        return super().make()
