"""OpenGripper, CloseGripper, TactileCheck, TactileStability: the two-finger tactile gripper.

The tactile check is the thesis's grasp verification (docs/method.md#sequence-after-the-grasp),
with the fingers' width as its second witness (bt_grasp.grip_evidence, docs/outcomes.md).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from py_trees.common import Status

from bt_grasp.attempts import DropZones, describe_loss
from bt_grasp.behaviours import keys
from bt_grasp.behaviours.base import CAUSE_GRIPPER, LOSS_READS, LOSS_WRITES, CellBehaviour, report_loss
from bt_grasp.config import GripperConfig, StabilityConfig
from bt_grasp.datatypes import GripperState, MotionStatus
from bt_grasp.grip_evidence import LOST, judge_close, judge_hold


def pad_forces(state: GripperState) -> tuple[float, float]:
    """Each pad's total force (N), pad 0 then pad 1."""
    forces = np.asarray(state.pad_forces_n(), dtype=float)
    return (float(forces[0]), float(forces[1]))


def describe_forces(pair: tuple[float, float], threshold_n: float) -> str:
    return f"pads {pair[0]:.1f} N, {pair[1]:.1f} N (threshold {threshold_n:.1f} N)"


class _GripperMotion(CellBehaviour):
    """Start a gripper motion in ``initialise``, poll it in ``update``, hold on preemption."""

    verb = "move"
    REPORTS_FAILURES = True

    def __init__(self, name: str, gripper: GripperConfig) -> None:
        super().__init__(name)
        self.gripper_cfg = gripper
        self.started = False

    def start(self) -> None:  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    def initialise(self) -> None:
        self.start()
        self.started = True

    def update(self) -> Status:
        status = self.cell.gripper.poll()
        if status is MotionStatus.RUNNING:
            return self.running(f"{self.verb}ing")
        self.started = False
        if status is MotionStatus.SUCCEEDED:
            return self.ok(f"{self.verb} done at {self.cell.gripper.state().width_m * 1e3:.1f} mm")
        fault = self.cell.gripper.state().fault
        return self.fail(CAUSE_GRIPPER, f"{self.verb} failed: {fault or status.value}")

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID and self.started:
            # Preempted mid-motion: hold where the fingers are, not where they were going.
            self.cell.gripper.stop()
        self.started = False


def preshape_width_m(grasp: Any, g: GripperConfig) -> float:
    """The fingers' opening before a close on ``grasp`` (a RobotGrasp, or None: fully open):
    its planned opening, or its width plus ``preshape_margin_m`` each side; never wider than
    fully open."""
    if grasp is None:
        return g.max_opening_m
    opening = grasp.opening_m
    if opening is None:
        opening = float(grasp.width_m) + 2.0 * g.preshape_margin_m
    return min(g.max_opening_m, float(opening))


class OpenGripper(_GripperMotion):
    """Open the fingers fully (``gripper.max_opening_m``), or with ``preshape`` to the current
    grasp's planned opening (``opening_m``: the room the planner verified beside each contact),
    or, for a grasp without one, its width plus ``gripper.preshape_margin_m`` on each side;
    never wider than fully."""

    verb = "open"
    READS: tuple[str, ...] = (keys.GRASP_CURRENT,)
    # Opening lets go of whatever the fingers held: the carry's witness no longer applies.
    WRITES: tuple[str, ...] = (keys.GRIPPER_HELD_WIDTH,)

    def __init__(self, name: str, gripper: GripperConfig, preshape: bool = False) -> None:
        super().__init__(name, gripper)
        self.preshape = preshape

    def width_m(self) -> float:
        if not self.preshape:
            return self.gripper_cfg.max_opening_m
        return preshape_width_m(self.get(keys.GRASP_CURRENT), self.gripper_cfg)

    def start(self) -> None:
        self.set(keys.GRIPPER_HELD_WIDTH, None)
        self.cell.gripper.open(self.width_m())


def holds_object(node: CellBehaviour, gripper: GripperConfig) -> bool:
    """Whether the fingers still hold what a close held (``/gripper/held_width_m``): the taxels
    and the fingers' width do not say it is gone (:func:`~bt_grasp.grip_evidence.judge_hold`)."""
    state = node.cell.gripper.state()
    held = node.get(keys.GRIPPER_HELD_WIDTH)
    g = gripper
    verdict = judge_hold(
        pad_forces(state), g.contact_threshold_n, float(state.width_m), held, g.hold_width_tolerance_m
    )
    return held is not None and verdict != LOST


class HoldingObject(CellBehaviour):
    """Condition: SUCCESS while the fingers hold the attempt's object and the gripper reports
    no fault (after an arm fault, the recovery then carries it on to the bin instead of
    opening where the arm stopped); FAILURE otherwise."""

    READS = (keys.GRIPPER_HELD_WIDTH,)

    def __init__(self, name: str, gripper: GripperConfig) -> None:
        super().__init__(name)
        self.gripper_cfg = gripper

    def update(self) -> Status:
        fault = self.cell.gripper.state().fault
        if fault:
            return self.fail_quietly(f"the gripper reports a fault ({fault}): not carrying on")
        if not holds_object(self, self.gripper_cfg):
            return self.fail_quietly("the fingers hold nothing")
        return self.ok("the fingers still hold the object")


class OpenAndAccount(OpenGripper):
    """Open the fingers fully where the arm stopped (a recovery's open), and say what it let go.

    When the fingers still held the object as the open began, it falls where the TCP is: over
    the belt, ``/motion/fell_xy_m`` says where (CheckNothingLost then looks for it); over the
    bin it is where it belongs; anywhere else it is lost, reported as such
    (:func:`~bt_grasp.behaviours.base.report_loss`). ``setup(solver=..., drop_zones=...)``.
    """

    READS = OpenGripper.READS + (keys.GRIPPER_HELD_WIDTH,) + LOSS_READS
    WRITES = OpenGripper.WRITES + LOSS_WRITES + (keys.MOTION_FELL, keys.MOTION_IN_BIN)

    def __init__(self, name: str, gripper: GripperConfig) -> None:
        super().__init__(name, gripper)
        self.solver: Any = None
        self.drop_zones: DropZones | None = None
        self.held_at_start = False

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        self.solver = self.require(kwargs, "solver")
        self.drop_zones = self.require(kwargs, "drop_zones")

    def initialise(self) -> None:
        self.held_at_start = holds_object(self, self.gripper_cfg)
        super().initialise()

    def update(self) -> Status:
        status = super().update()
        if status == Status.RUNNING or not self.held_at_start:
            return status
        assert self.drop_zones is not None, "setup() sets the drop zones"
        p, _ = self.solver.fk(self.cell.arm.state().q_rad)
        x, y, z = (float(v) for v in p[:3])
        if self.drop_zones.over_belt(x, y):
            self.set(keys.MOTION_FELL, (x, y))
            self.feedback_message += f" (the object fell onto the belt at ({x:.3f}, {y:.3f}) m)"
        elif self.drop_zones.over_bin(x, y):
            self.set(keys.MOTION_IN_BIN, True)  # the count of the belt expects it gone
            self.feedback_message += " (the object fell into the bin)"
        else:
            where = describe_loss((x, y, z), self.name)
            report_loss(
                self,
                where,
                f"the fingers opened on the object away from the belt and the bin: lost at {where}",
            )
            self.feedback_message = f"object lost at {where}"
        return status


class CloseGripper(_GripperMotion):
    """Close with ``gripper.close_force_n``; counts the closes of this attempt.

    SUCCESS means the command completed, not that anything is held: TactileCheck decides that
    (the thesis's failure mode is a close that completes with the fingers short of the object).
    """

    verb = "close"
    READS = (keys.GRIPPER_CLOSE_ATTEMPTS,)
    WRITES = (keys.GRIPPER_CLOSE_ATTEMPTS, keys.GRIPPER_WIDTH_BEFORE)

    def start(self) -> None:
        self.set(keys.GRIPPER_CLOSE_ATTEMPTS, self.get(keys.GRIPPER_CLOSE_ATTEMPTS, 0) + 1)
        # Where the fingers start: the tactile check tells a close that never moved from one
        # that closed on nothing.
        self.set(keys.GRIPPER_WIDTH_BEFORE, float(self.cell.gripper.state().width_m))
        self.cell.gripper.close(self.gripper_cfg.close_force_n, 0.0)

    def update(self) -> Status:
        status = super().update()
        n = self.get(keys.GRIPPER_CLOSE_ATTEMPTS, 0)
        self.feedback_message = f"{self.feedback_message} (close {n})"
        return status


class TactileCheck(CellBehaviour):
    """SUCCESS when both pads read above ``gripper.contact_threshold_n`` and the fingers stopped
    on something (instant, one reading; :func:`bt_grasp.grip_evidence.judge_close`).

    FAILURE names what happened: cause "gripper" when the fingers did not move or closed on
    nothing, "sensor" when the taxels contradict the fingers. On SUCCESS the width the object
    holds the fingers at is written for the carry (``/gripper/held_width_m``).
    """

    READS = (keys.GRIPPER_WIDTH_BEFORE,)
    WRITES = (keys.GRIPPER_CONTACT, keys.GRIPPER_PAD_FORCES, keys.GRIPPER_HELD_WIDTH)
    REPORTS_FAILURES = True

    def __init__(self, name: str, gripper: GripperConfig) -> None:
        super().__init__(name)
        self.threshold_n = gripper.contact_threshold_n
        self.tolerance_m = gripper.hold_width_tolerance_m

    def update(self) -> Status:
        state = self.cell.gripper.state()
        pair = pad_forces(state)
        width = float(state.width_m)
        verdict = judge_close(
            pair, self.threshold_n, width, self.get(keys.GRIPPER_WIDTH_BEFORE), self.tolerance_m
        )
        self.set(keys.GRIPPER_CONTACT, verdict.held)
        self.set(keys.GRIPPER_PAD_FORCES, pair)
        self.set(keys.GRIPPER_HELD_WIDTH, width if verdict.held else None)
        if verdict.held:
            return self.ok(verdict.reason)
        return self.fail(verdict.cause, verdict.reason)


class TactileStability(CellBehaviour):
    """After a passed tactile check, before the lift: SUCCESS when the tactile model expects the
    grasp to hold (P(held) >= ``stability.tactile_threshold``), else FAILURE, cause "gripper":
    the Grip selector then re-grasps (docs/grasp_models.md).

    ``setup(tactile_model=...)``: anything with ``predict_proba(X)`` over
    :data:`bt_grasp.grasp_models.TACTILE_FEATURES` (:class:`bt_grasp.grasp_models.GraspModel`);
    the services load it from the config, so the tree never reads files itself.
    """

    READS = (keys.GRIPPER_CONTACT,)
    WRITES = (keys.GRIPPER_HOLD_PROBABILITY,)
    REPORTS_FAILURES = True

    def __init__(self, name: str, stability: StabilityConfig) -> None:
        super().__init__(name)
        self.threshold = stability.tactile_threshold
        self.model: Any = None

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        self.model = self.require(kwargs, "tactile_model")

    def update(self) -> Status:
        from bt_grasp.grasp_models import tactile_features

        state = self.cell.gripper.state()
        features = tactile_features(state.taxels_n)
        p = float(self.model.predict_proba(features[None, :])[0])
        self.set(keys.GRIPPER_HOLD_PROBABILITY, p)
        said = f"P(held) {p:.2f} from the taxels ({features[0]:.1f} N, balance {features[1]:.2f})"
        if p >= self.threshold:
            return self.ok(f"{said} >= {self.threshold:.2f}: lift")
        return self.fail(CAUSE_GRIPPER, f"{said} < {self.threshold:.2f}: re-grasp instead of lifting")
