"""The safety guard, ticked first on every tick, and the arm-fault recovery steps."""

from __future__ import annotations

from py_trees.common import Status

from bt_grasp.behaviours import keys
from bt_grasp.behaviours.base import CAUSE_ARM_FAULT, CellBehaviour
from bt_grasp.config import TreeConfig


class SafetyGuard(CellBehaviour):
    """SUCCESS while no driver reports a fault and no external stop was asked for.

    Sits in a memory-less Sequence above the pick, so it is re-checked every tick and its
    FAILURE preempts the running motion at once (the preempted behaviour stops the arm).
    It also stops the arm and the gripper itself: the halt must not wait for the preemption
    to reach the right node. A fault is latched in ``/cell/fault`` until the recovery branch
    clears it, so the pick cannot restart in the middle of the recovery.
    """

    READS = (keys.CELL_STOP,)
    WRITES = (keys.CELL_FAULT,)

    def update(self) -> Status:
        if self.get(keys.CELL_STOP, False):
            self.halt()
            return self.fail_quietly("external stop requested")
        latched = self.get(keys.CELL_FAULT)
        if latched:
            return self.fail_quietly(f"fault latched, recovering: {latched}")
        arm_fault = self.cell.arm.state().fault
        gripper_fault = self.cell.gripper.state().fault
        if arm_fault or gripper_fault:
            fault = f"arm: {arm_fault}" if arm_fault else f"gripper: {gripper_fault}"
            self.set(keys.CELL_FAULT, fault)
            self.halt()
            return self.fail_quietly(f"driver fault, motion halted: {fault}")
        return self.ok("arm and gripper healthy")

    def halt(self) -> None:
        self.cell.arm.stop()
        self.cell.gripper.stop()
        if self.cell.conveyor is not None:
            self.cell.conveyor.stop()


class NotStopped(CellBehaviour):
    """SUCCESS unless an external stop was asked for (the recovery must not move then)."""

    READS = (keys.CELL_STOP,)

    def update(self) -> Status:
        if self.get(keys.CELL_STOP, False):
            return self.fail_quietly("external stop requested: not recovering")
        return self.ok("no external stop")


class StopArm(CellBehaviour):
    """Stop the arm and hold the gripper (instant; safe to repeat)."""

    def update(self) -> Status:
        self.cell.arm.stop()
        self.cell.gripper.stop()
        return self.ok("arm stopped, gripper holding")


class RecoverArm(CellBehaviour):
    """``arm.recover()`` up to ``tree.max_recover_attempts`` ticks; FAILURE (cause "arm_fault") after."""

    REPORTS_FAILURES = True

    def __init__(self, name: str, tree: TreeConfig) -> None:
        super().__init__(name)
        self.max_attempts = tree.max_recover_attempts
        self.tries = 0

    def initialise(self) -> None:
        self.tries = 0

    def update(self) -> Status:
        self.tries += 1
        if self.cell.arm.recover():
            return self.ok(f"arm recovered after {self.tries} tr{'y' if self.tries == 1 else 'ies'}")
        n = self.max_attempts
        if self.tries >= n:
            return self.fail(
                CAUSE_ARM_FAULT, f"arm did not recover in {n} tries ({self.cell.arm.state().fault})"
            )
        return self.running(f"recover try {self.tries}/{n} failed, trying again")


class ArmNotFaulted(CellBehaviour):
    """Condition: SUCCESS while the arm reports no fault. In the recovery, a step that failed
    because the arm faulted again must not be followed by the fallback's open where the arm
    stopped: the recovery's Retry stops and recovers the arm first."""

    def update(self) -> Status:
        fault = self.cell.arm.state().fault
        if fault:
            return self.fail_quietly(f"the arm faulted again ({fault})")
        return self.ok("the arm reports no fault")


class ClearFault(CellBehaviour):
    """Clear the latched fault once the recovery is done (the guard passes again)."""

    WRITES = (keys.CELL_FAULT,)

    def update(self) -> Status:
        self.set(keys.CELL_FAULT, None)
        return self.ok("fault cleared")


class FaultLatched(CellBehaviour):
    """Condition: SUCCESS when the guard latched a driver fault (the recovery's entry check)."""

    READS = (keys.CELL_FAULT,)

    def update(self) -> Status:
        fault = self.get(keys.CELL_FAULT)
        if fault:
            return self.ok(f"recovering from {fault}")
        return self.fail_quietly("no fault latched")
