"""Arm behaviours: PlanApproach (IK + Ruckig), Move and its variants, Lift, Place.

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
from bt_grasp.attempts import DropZones, describe_loss
from bt_grasp.behaviours import keys
from bt_grasp.behaviours.base import (
    CAUSE_ARM_FAULT,
    CAUSE_DROPPED,
    CAUSE_GRIPPER,
    CAUSE_IK,
    CAUSE_SLIP,
    CellBehaviour,
)
from bt_grasp.behaviours.gripper import describe_forces, pad_forces, preshape_width_m
from bt_grasp.config import GripperConfig, KinematicsConfig, MotionConfig, TreeConfig
from bt_grasp.datatypes import JointTrajectory, MotionStatus, RobotGrasp
from bt_grasp.grip_evidence import HOLDING, LOST, SILENT, judge_hold, pads_pressed, squeezed_out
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
        q = self.q_now()
        p, yaw = self.solver.fk(q)
        # back_off_m is not used by the "clear" goal.
        z_clear = core_motion.vertical_goal_m("clear", float(p[2]), self.kinematics_cfg, 0.0)
        if z_clear is None:
            return None
        r = self.solver.solve(float(p[0]), float(p[1]), z_clear, yaw, q)
        if not r.ok:
            return f"no configuration above ({p[0]:.3f}, {p[1]:.3f}) m: IK {r.reason}"
        # After a fault near the object: its moves' scales.
        return joint_motion.plan_joint_motion(q, r.q_rad, self.motion_cfg, tcp=self.solver, kind="near")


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


class _PickSegment(MoveVertical):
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


class Descend(_PickSegment):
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


class Lift(_PickSegment):
    """Lift the object ``kinematics.lift_height_m``, watching the grasp's two witnesses.

    Every tick while moving, and at the top: the taxels and the fingers' width
    (:func:`bt_grasp.grip_evidence.judge_hold`). Fingers that closed through where they held the
    object mean it is gone: the arm stops and the lift fails with cause "slip" when the TCP is
    over the belt (the object fell back onto it; the tree re-perceives) or "dropped" anywhere
    else (lost: ``/outcome/lost`` says where and in which step). Taxels that go silent while
    the fingers still hold the object are a sensor fault: the carry goes on (the object is
    there), the fault is noted in ``/gripper/sensor_fault`` and the attempt cannot be a success.
    ``setup(drop_zones=...)``: where a falling object lands safely.
    """

    READS: tuple[str, ...] = (keys.GRIPPER_HELD_WIDTH, keys.GRIPPER_SENSOR_FAULT, keys.MOTION_PICK)
    SEGMENT: str | None = "lift"
    TARGET = "lift"
    WRITES: tuple[str, ...] = (
        keys.GRIPPER_CONTACT,
        keys.GRIPPER_PAD_FORCES,
        keys.GRIPPER_SENSOR_FAULT,
        keys.OUTCOME_LOST,
        keys.MOTION_FELL,
        keys.MOTION_IN_BIN,
    )
    drop_zones: DropZones | None = None  # setup()

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        self.drop_zones = self.require(kwargs, "drop_zones")

    def holding(self) -> tuple[str, str]:
        """(HOLDING | SILENT | LOST, the reading for a person); notes a sensor fault."""
        g = self.gripper_cfg
        state = self.cell.gripper.state()
        pair = pad_forces(state)
        width = float(state.width_m)
        verdict = judge_hold(
            pair, g.contact_threshold_n, width, self.get(keys.GRIPPER_HELD_WIDTH), g.hold_width_tolerance_m
        )
        self.set(keys.GRIPPER_CONTACT, verdict == HOLDING)
        self.set(keys.GRIPPER_PAD_FORCES, pair)
        text = f"{describe_forces(pair, g.contact_threshold_n)}, fingers at {width * 1e3:.1f} mm"
        return verdict, text

    def note_sensor_fault(self, text: str) -> None:
        """Silent taxels at the end of a motion, the fingers still on the object: a sensor fault
        (while moving, silence may be the first tick of a slip, before the fingers close)."""
        if not self.get(keys.GRIPPER_SENSOR_FAULT):
            self.set(
                keys.GRIPPER_SENSOR_FAULT,
                f"{self.name}: taxels silent while the fingers hold the object ({text})",
            )

    def lost(self, what: str, text: str) -> Status:
        """The object left the fingers here: back on the belt or into the bin ("slip") or lost
        ("dropped")."""
        assert self.drop_zones is not None, "setup() sets the drop zones"
        xyz = self.tcp_now()
        if self.drop_zones.over_belt(xyz[0], xyz[1]):
            self.set(keys.MOTION_FELL, (xyz[0], xyz[1]))
            return self.fail(CAUSE_SLIP, f"{what} over the belt at ({xyz[0]:.3f}, {xyz[1]:.3f}) m: {text}")
        if self.drop_zones.over_bin(xyz[0], xyz[1]):
            # Not the release (that is Place's open, on both witnesses): not a success, but
            # nothing is lost either, and there is nothing on the belt to pick again.
            self.set(keys.MOTION_IN_BIN, True)
            return self.fail(
                CAUSE_SLIP,
                f"{what} over the bin at ({xyz[0]:.3f}, {xyz[1]:.3f}) m: it fell into the bin: {text}",
            )
        where = describe_loss(xyz, self.name)
        self.set(keys.OUTCOME_LOST, where)
        return self.fail(CAUSE_DROPPED, f"{what}, off the belt: lost at {where}: {text}")

    def watch(self) -> Status | None:
        verdict, text = self.holding()
        if verdict != LOST:
            return None
        self.stop_arm()
        return self.lost("object fell out of the fingers while moving", text)

    def arrived(self) -> Status:
        verdict, text = self.holding()
        if verdict == LOST:
            return self.lost("object fell out of the fingers", text)
        if verdict == SILENT:
            self.note_sensor_fault(text)
            return self.ok(f"lifted; the fingers still hold the object, the taxels are silent: {text}")
        return self.ok(f"lifted, still holding: {text}")


class Place(Lift):
    """Carry the object to the bin watching the grasp (as :class:`Lift`), then open there.

    The release point is ``tree.place_position_m``, moved by ``tree.place_spread_m`` from one
    release to the next (:func:`bt_grasp.motion.release_point_m`) so that objects spread over
    the bin. While the fingers open the pads must let go only once the fingers have opened to
    where they held the object: contact ending while the fingers are still narrower means the
    object was pushed out of the grasp (it can fly anywhere), cause "dropped". SUCCESS only
    after the object was held all the way to the bin and let go there by the opening fingers.
    """

    READS = (keys.GRIPPER_HELD_WIDTH, keys.GRIPPER_SENSOR_FAULT, keys.MOTION_RELEASES)
    SEGMENT = None  # its own motion: the carry to the bin (make)
    WRITES = Lift.WRITES + (keys.MOTION_RELEASES,)

    opening = False
    let_go = False  # the pads let go while the fingers opened

    def make(self) -> JointTrajectory | str | None:
        self.opening = False
        self.let_go = False
        q = self.q_now()
        _, yaw = self.solver.fk(q)
        releases = self.get(keys.MOTION_RELEASES, 0)
        tree = self.tree_cfg
        assert tree is not None, "a pick segment is built with the tree config"
        target = core_motion.release_point_m(tree.place_position_m, tree.place_spread_m, releases)
        mp = core_motion.plan_place(self.solver, q, target, yaw, self.motion_cfg)
        if not mp.ok or mp.trajectory is None:
            return f"no path to the bin: {mp.reason}"
        return mp.trajectory

    def release_width_m(self) -> float:
        """The held width plus ``gripper.release_margin_m`` each side; fully open if unknown."""
        g = self.gripper_cfg
        held = self.get(keys.GRIPPER_HELD_WIDTH)
        if held is None:
            return g.max_opening_m
        return min(g.max_opening_m, float(held) + 2.0 * g.release_margin_m)

    def update(self) -> Status:
        if not self.opening:
            status = super().update()
            if status != Status.SUCCESS:
                return status
            # At the bin, the object between the fingers (arrived() checked): release, opening
            # only as wide as letting it fall free needs.
            self.cell.gripper.open(self.release_width_m())
            self.opening = True
            return self.running("at the bin: opening")
        g = self.gripper_cfg
        state = self.cell.gripper.state()
        pair = pad_forces(state)
        pressed = pads_pressed(pair, g.contact_threshold_n)
        width = float(state.width_m)
        if not pressed and not self.let_go:
            self.let_go = True
            held = self.get(keys.GRIPPER_HELD_WIDTH)
            if squeezed_out(width, held, g.hold_width_tolerance_m) and not self.get(
                keys.GRIPPER_SENSOR_FAULT
            ):
                self.cell.gripper.stop()
                self.opening = False
                where = describe_loss(self.tcp_now(), self.name)
                self.set(keys.OUTCOME_LOST, where)
                return self.fail(
                    CAUSE_DROPPED,
                    f"the object was pushed out of the fingers at the release (fingers at "
                    f"{width * 1e3:.1f} mm, held at {float(held) * 1e3:.1f} mm): lost at {where}",
                )
        gripper = self.cell.gripper.poll()
        if gripper is MotionStatus.RUNNING:
            return self.running("at the bin: opening")
        self.opening = False
        if gripper is MotionStatus.SUCCEEDED:
            self.set(keys.MOTION_RELEASES, self.get(keys.MOTION_RELEASES, 0) + 1)
            opened = self.cell.gripper.state()
            pair, width = pad_forces(opened), float(opened.width_m)
            if pads_pressed(pair, g.contact_threshold_n) and not self.get(keys.GRIPPER_SENSOR_FAULT):
                # Open fingers cannot press on anything: the taxels report what is not there.
                self.set(
                    keys.GRIPPER_SENSOR_FAULT,
                    f"{self.name}: {describe_forces(pair, g.contact_threshold_n)} with the fingers open "
                    f"at {width * 1e3:.1f} mm",
                )
            return self.ok("released in the bin")
        return self.fail(
            CAUSE_GRIPPER,
            f"gripper did not open at the bin: {self.cell.gripper.state().fault or gripper.value}",
        )

    def arrived(self) -> Status:
        verdict, text = self.holding()
        if verdict == LOST:
            return self.lost("object fell out of the fingers on the way to the bin", text)
        if verdict == SILENT:
            self.note_sensor_fault(text)
        return self.ok(f"at the bin, holding: {text}")

    def terminate(self, new_status: Status) -> None:
        super().terminate(new_status)
        if new_status == Status.INVALID and self.opening:
            self.cell.gripper.stop()
        self.opening = False
