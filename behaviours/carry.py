"""The arm's moves with the object in the fingers: Lift, Place, and the fault recovery's carry.

Each watches the grasp's two witnesses, the taxels and the fingers' width
(:func:`bt_grasp.grip_evidence.judge_hold`), every tick while it moves and when it arrives;
they follow the pattern of :mod:`bt_grasp.behaviours.motion` (make, start, poll, stop on
preemption).
"""

from __future__ import annotations

from typing import Any

from py_trees.common import Status

from bt_grasp import motion as core_motion
from bt_grasp.attempts import DropZones, describe_loss
from bt_grasp.behaviours import keys
from bt_grasp.behaviours.base import CAUSE_DROPPED, CAUSE_GRIPPER, CAUSE_SLIP, add_to_reason
from bt_grasp.behaviours.gripper import describe_forces, pad_forces
from bt_grasp.behaviours.motion import PickSegment
from bt_grasp.datatypes import JointTrajectory, MotionStatus
from bt_grasp.grip_evidence import HOLDING, LOST, SILENT, judge_hold, pads_pressed, squeezed_out


class Lift(PickSegment):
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


class RiseHolding(Lift):
    """After a fault stopped the arm with the object in the fingers: up to the lift height when
    below it (nothing to do above), at the carry's scales, watching the grasp as :class:`Lift`
    does; the carry to the bin (:class:`Place`) follows from there.

    Straight up where it can; a fault can stop the arm in a posture from which the straight line
    needs a posture change (as :class:`~bt_grasp.behaviours.motion.RiseClear` finds for the
    empty gripper), and then the same rise goes in joint space to the pose above.
    """

    SEGMENT = None  # planned from where the fault stopped the arm
    TARGET = "lift_clear"

    def make(self) -> JointTrajectory | str | None:
        straight = super().make()
        if not isinstance(straight, str):
            return straight
        rise = self.rise_in_joint_space(self.target, self.kinematics_cfg)  # at the carry's scales
        return f"{straight}; in joint space: {rise}" if isinstance(rise, str) else rise


class Place(Lift):
    """Carry the object to the bin watching the grasp (as :class:`Lift`), then open there.

    The release point is ``tree.place_position_m``, moved by ``tree.place_spread_m`` from one
    release to the next (:func:`bt_grasp.motion.release_point_m`) so that objects spread over
    the bin. While the fingers open the pads must let go only once the fingers have opened to
    where they held the object: contact ending while the fingers are still narrower means the
    object was pushed out of the grasp (it can fly anywhere), cause "dropped". SUCCESS only
    after the object was held all the way to the bin and let go there by the opening fingers.
    """

    READS: tuple[str, ...] = (keys.GRIPPER_HELD_WIDTH, keys.GRIPPER_SENSOR_FAULT, keys.MOTION_RELEASES)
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
            # The object is in the bin: a count of the belt after a recovery's carry expects it gone.
            self.set(keys.MOTION_IN_BIN, True)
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


class PlaceAfterFault(Place):
    """The fault recovery's carry of an object still in the fingers: :class:`Place` from where
    the fault stopped the arm. Its success goes into the failure's reason, so that the record
    says where the object went (the attempt stays a failure: it was not the pick's own place)."""

    READS = Place.READS + (keys.OUTCOME_REASON,)

    def update(self) -> Status:
        status = super().update()
        if status == Status.SUCCESS:
            add_to_reason(self, "the object, still in the fingers, was let go in the bin")
        return status
