"""How an attempt starts and ends: StartAttempt, GiveUp, MarkSuccess, MarkFailure, SkipObject,
RetryOnLostObject and RecordOutcome.

An attempt is decided exactly once: ``/outcome/result`` goes from None to "success" (only
MarkSuccess, placed after Lift and Place) or "failure" (with a cause). RecordOutcome then builds
the :class:`~bt_grasp.records.AttemptRecord` (:func:`bt_grasp.attempts.build_record`, a pure
function of the outcome) and hands it to the sink given to ``setup``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import py_trees
from py_trees.common import Status

from bt_grasp.attempts import AttemptOutcome, DescribeObject, build_record
from bt_grasp.behaviours import keys
from bt_grasp.behaviours.base import (
    CAUSE_ARM_FAULT,
    CAUSE_DROPPED,
    CAUSE_GRIPPER,
    CAUSE_SENSOR,
    CAUSE_SLIP,
    CellBehaviour,
    CellMixin,
)
from bt_grasp.behaviours.perception import TARGET_READS, CurrentTarget
from bt_grasp.config import TreeConfig
from bt_grasp.records import AttemptRecord
from bt_grasp.skipping import count_near
from bt_grasp.vocabulary import FAILURE_CAUSES, RESULT_FAILURE, RESULT_SUCCESS

# Failures that may not come back on the next try of the same object (a close that missed, a
# taxel fault, an object that fell back onto the belt): the object is left for another attempt
# while tree.max_failed_attempts_per_object allows. An unreachable pose, a gate refusal or an
# object perception cannot plan come back the same: skipped at once.
TRANSIENT_CAUSES = (CAUSE_GRIPPER, CAUSE_SENSOR, CAUSE_SLIP)

# The keys that belong to one attempt and are reset when the next one starts.
PER_ATTEMPT_KEYS: dict[str, Any] = {
    keys.PERCEPTION_SCENE: None,
    keys.PERCEPTION_FRAMES: 0,
    keys.GRASP_CONFIRMED: None,
    keys.GRASP_INDEX: 0,
    keys.GRASP_CURRENT: None,
    keys.GRASP_PROBABILITY: math.nan,
    keys.MOTION_PICK: None,
    keys.MOTION_IK_TRIES: 0,
    keys.GRIPPER_CONTACT: False,
    keys.GRIPPER_PAD_FORCES: (0.0, 0.0),
    keys.GRIPPER_CLOSE_ATTEMPTS: 0,
    keys.GRIPPER_WIDTH_BEFORE: None,
    keys.GRIPPER_HELD_WIDTH: None,
    keys.GRIPPER_SENSOR_FAULT: "",
    keys.OUTCOME_RESULT: None,
    keys.OUTCOME_CAUSE: "",
    keys.OUTCOME_REASON: "",
    keys.OUTCOME_RECORD: None,
    keys.OUTCOME_LOST: "",
    keys.MOTION_FELL: None,
    keys.MOTION_IN_BIN: False,
}


class StartAttempt(CellBehaviour):
    """Reset the per-attempt keys and note the start time (cell clock). Instant.

    The grasp seen ahead during the last carry (``/grasp/ahead``, behaviours/lookahead.py) is
    kept only when the last attempt succeeded: a failed one (a slip, a fault, a recovery's
    open) may have moved what is on the belt since.
    """

    READS = (keys.OUTCOME_RESULT,)
    WRITES = tuple(PER_ATTEMPT_KEYS) + (
        keys.GRASP_AHEAD,
        keys.OUTCOME_STARTED,
        keys.PERCEPTION_SKIPPED,
        keys.PERCEPTION_FAULTED,
        keys.PERCEPTION_FAILED,
        keys.CELL_FAULT,
        keys.CELL_STOP,
    )

    def update(self) -> Status:
        if self.get(keys.OUTCOME_RESULT) != RESULT_SUCCESS:  # before the reset: the last attempt's
            self.set(keys.GRASP_AHEAD, None)
        for key, value in PER_ATTEMPT_KEYS.items():
            self.set(key, value)
        # Session-long keys: created once, kept across attempts.
        for key, value in (
            (keys.PERCEPTION_SKIPPED, ()),
            (keys.PERCEPTION_FAULTED, ()),
            (keys.PERCEPTION_FAILED, ()),
            (keys.CELL_FAULT, None),
            (keys.CELL_STOP, False),
        ):
            if not self.bb.exists(key):
                self.set(key, value)
        now = self.cell.clock.now_s()
        self.set(keys.OUTCOME_STARTED, now)
        return self.ok(f"attempt started at {now:.2f} s")


class GiveUp(CellBehaviour):
    """Always FAILURE: the visible end of a chain of recoveries. With ``cause`` None it keeps
    the cause the last failed step wrote (the recoveries tried, it is still what happened) and
    adds ``reason`` to that step's reason."""

    READS = (keys.OUTCOME_CAUSE, keys.OUTCOME_REASON)
    REPORTS_FAILURES = True

    def __init__(self, name: str, cause: str | None, reason: str) -> None:
        super().__init__(name)
        if cause is not None and cause not in FAILURE_CAUSES:
            raise ValueError(f"GiveUp '{name}': cause {cause!r} not in {FAILURE_CAUSES}")
        self.cause, self.reason = cause, reason

    def update(self) -> Status:
        if self.cause is not None:
            return self.fail(self.cause, self.reason)
        last = self.get(keys.OUTCOME_CAUSE)
        if last not in FAILURE_CAUSES:
            raise RuntimeError(f"GiveUp '{self.name}': no failed step before it: the tree is miswired")
        self.feedback_message = f"{self.reason}; last: {self.get(keys.OUTCOME_REASON)}"
        if self.get(keys.OUTCOME_RESULT) is None:
            self.set(keys.OUTCOME_REASON, f"{self.reason}; last: {self.get(keys.OUTCOME_REASON)}")
        return Status.FAILURE


class MarkSuccess(CellBehaviour):
    """Decide "success". Placed after Lift and Place, and it re-checks their evidence: contact
    held when the fingers opened at the bin. A failed pick is never recorded as a success."""

    READS = (keys.GRIPPER_CONTACT, keys.GRIPPER_SENSOR_FAULT, keys.OUTCOME_RESULT)
    WRITES = (keys.OUTCOME_RESULT,)
    REPORTS_FAILURES = True

    def update(self) -> Status:
        if self.get(keys.OUTCOME_RESULT) is not None:
            raise RuntimeError(
                f"MarkSuccess '{self.name}': the attempt was already decided "
                f"({self.get(keys.OUTCOME_RESULT)}): the tree is miswired"
            )
        sensor = self.get(keys.GRIPPER_SENSOR_FAULT)
        if sensor:
            # The fingers carried it to the bin, but the taxels' evidence is missing.
            return self.fail(CAUSE_SENSOR, f"released at the bin without the taxels' evidence: {sensor}")
        if not self.get(keys.GRIPPER_CONTACT, False):
            return self.fail(CAUSE_SENSOR, "no contact recorded at the release: not a success")
        self.set(keys.OUTCOME_RESULT, RESULT_SUCCESS)
        self.set(keys.OUTCOME_CAUSE, "")
        return self.ok("picked and placed")


def decide_failure(node: CellMixin, cause: str | None, reason: str | None) -> tuple[str, str]:
    """Decide the attempt "failure": with ``cause`` (default: the one the last failed step
    wrote) and ``reason`` (default: its reason; the latched fault's when only a cause is given).
    A failure with no cause at all is a wiring mistake of the tree (RuntimeError)."""
    cause_ = cause or node.get(keys.OUTCOME_CAUSE)
    if cause_ not in FAILURE_CAUSES:
        raise RuntimeError(f"{node.name}: the attempt failed with no cause recorded: the tree is miswired")
    reason_ = reason or node.get(keys.OUTCOME_REASON) or "no reason recorded"
    if cause is not None and reason is None and node.get(keys.CELL_FAULT):
        reason_ = str(node.get(keys.CELL_FAULT))
    node.set(keys.OUTCOME_RESULT, RESULT_FAILURE)
    node.set(keys.OUTCOME_CAUSE, cause_)
    node.set(keys.OUTCOME_REASON, reason_)
    return cause_, reason_


# What deciding a failure reads and writes.
DECIDE_READS = (keys.OUTCOME_CAUSE, keys.OUTCOME_REASON, keys.CELL_FAULT)
DECIDE_WRITES = (keys.OUTCOME_RESULT, *keys.FAILURE_REPORT)


class MarkFailure(CellBehaviour):
    """Decide "failure" with ``cause`` (default: the cause the last failed step wrote). SUCCESS:
    deciding is done; the attempt's outcome is in the blackboard, not in this status."""

    READS = DECIDE_READS
    WRITES = DECIDE_WRITES

    def __init__(self, name: str, cause: str | None = None, reason: str | None = None) -> None:
        super().__init__(name)
        if cause is not None and cause not in FAILURE_CAUSES:
            raise ValueError(f"MarkFailure '{name}': cause {cause!r} not in {FAILURE_CAUSES}")
        self.cause, self.reason = cause, reason

    def update(self) -> Status:
        cause, reason = decide_failure(self, self.cause, self.reason)
        return self.ok(f"failed ({cause}): {reason}")


def fault_cause(fault: str) -> str:
    """The cause of a latched driver fault (SafetyGuard writes "arm: ..." or "gripper: ...")."""
    return CAUSE_GRIPPER if fault.startswith("gripper:") else CAUSE_ARM_FAULT


class MarkFault(CellBehaviour):
    """Decide "failure" for the latched driver fault: cause "arm_fault" or "gripper" (whose
    fault it was), the fault's text as the reason (an injected one says so)."""

    READS = DECIDE_READS
    WRITES = DECIDE_WRITES

    def update(self) -> Status:
        fault = str(self.get(keys.CELL_FAULT) or "")
        if not fault:
            raise RuntimeError(f"MarkFault '{self.name}': no fault latched: the tree is miswired")
        cause, reason = decide_failure(self, fault_cause(fault), fault)
        return self.ok(f"failed ({cause}): {reason}")


class SkipObject(CurrentTarget):
    """Decide "failure" (with the last failed step's cause) and decide the object's fate.

    A transient failure (TRANSIENT_CAUSES) is counted against the object, which stays for the
    next attempt until ``tree.max_failed_attempts_per_object`` failures; any other failure, or
    the last one allowed, skips it (later perception ignores it). A lost object is not skipped:
    it is not there any more.
    """

    READS = DECIDE_READS + TARGET_READS + (keys.PERCEPTION_FAILED,)
    WRITES = DECIDE_WRITES + (keys.PERCEPTION_SKIPPED, keys.PERCEPTION_FAILED)

    def __init__(self, name: str, tree: TreeConfig) -> None:
        super().__init__(name, tree)
        self.budget = tree.max_failed_attempts_per_object

    def update(self) -> Status:
        cause, reason = decide_failure(self, None, None)
        where = self.target_centre()
        if where is None or cause == CAUSE_DROPPED:
            return self.ok(f"nothing to skip ({cause}): {reason}")
        at = f"({where[0]:.3f}, {where[1]:.3f}) m"
        if cause in TRANSIENT_CAUSES:
            failed = tuple(self.get(keys.PERCEPTION_FAILED, ())) + (where,)
            self.set(keys.PERCEPTION_FAILED, failed)
            n = count_near(failed, where, self.skip_radius_m)
            if n < self.budget:
                return self.ok(
                    f"leaving the object at {at} for the next attempt ({cause}, failure "
                    f"{n}/{self.budget}): {reason}"
                )
        self.set(keys.PERCEPTION_SKIPPED, tuple(self.get(keys.PERCEPTION_SKIPPED, ())) + (where,))
        return self.ok(f"skipping the object at {at} ({cause}): {reason}")


class NoteFault(CurrentTarget):
    """Count a driver fault against the object being picked; skip it at ``tree.max_faults_per_object``.

    A random reflex deserves another try; a collision the arm meets every time does not.
    """

    READS = TARGET_READS + (keys.PERCEPTION_FAULTED,)
    WRITES = (keys.PERCEPTION_FAULTED, keys.PERCEPTION_SKIPPED)

    def __init__(self, name: str, tree: TreeConfig) -> None:
        super().__init__(name, tree)
        self.max_faults = tree.max_faults_per_object

    def update(self) -> Status:
        where = self.target_centre()
        if where is None:
            return self.ok("no object being picked")
        faulted = tuple(self.get(keys.PERCEPTION_FAULTED, ())) + (where,)
        self.set(keys.PERCEPTION_FAULTED, faulted)
        n = count_near(faulted, where, self.skip_radius_m)
        limit = self.max_faults
        if n >= limit:
            self.set(keys.PERCEPTION_SKIPPED, tuple(self.get(keys.PERCEPTION_SKIPPED, ())) + (where,))
            return self.ok(f"fault {n} on the object at ({where[0]:.3f}, {where[1]:.3f}) m: skipping it")
        return self.ok(f"fault {n}/{limit} on the object at ({where[0]:.3f}, {where[1]:.3f}) m")


class RetryOnLostObject(CellMixin, py_trees.decorators.Decorator):
    """Run the pick again (which re-perceives) when it failed because the object was lost.

    Only a failure with cause "slip" is retried, at most ``tree.max_lost_object_retries``
    times, and not when the object fell into the bin (``/motion/fell_into_bin``: there is
    nothing to pick again); any other failure passes through to the skip branch.
    """

    READS = (keys.OUTCOME_CAUSE, keys.MOTION_IN_BIN)

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, tree: TreeConfig) -> None:
        py_trees.decorators.Decorator.__init__(self, name=name, child=child)
        self._init_cell()
        self.max_retries = tree.max_lost_object_retries
        self.retries = 0

    def initialise(self) -> None:
        self.retries = 0

    def update(self) -> Status:
        status = self.decorated.status
        if status == Status.SUCCESS:
            return self.ok(self.decorated.feedback_message)
        if status == Status.RUNNING:
            return self.running(f"retries {self.retries}/{self.max_retries}")
        again = self.get(keys.OUTCOME_CAUSE) == CAUSE_SLIP and not self.get(keys.MOTION_IN_BIN)
        if again and self.retries < self.max_retries:
            self.retries += 1
            return self.running(
                f"object lost: re-perceiving and picking again ({self.retries}/{self.max_retries})"
            )
        self.feedback_message = f"not retried: {self.get(keys.OUTCOME_CAUSE)}"
        return Status.FAILURE


class RecordOutcome(CellBehaviour):
    """Build the attempt's AttemptRecord, write it to ``/outcome/record`` and to the sink.

    ``setup(planner=...)``: the session's planner, whose method the record names;
    ``on_attempt=callable`` (optional) receives each record (the runner passes a RecordWriter
    through it); ``describe_object=callable(x_m, y_m) -> (name, area)`` (optional) names the
    object (the simulated cell knows; a real cell leaves it empty).
    """

    READS = (
        keys.OUTCOME_RESULT,
        keys.OUTCOME_STARTED,
        keys.OUTCOME_CAUSE,
        keys.OUTCOME_REASON,
        keys.GRASP_CURRENT,
        keys.GRASP_PROBABILITY,
    )
    WRITES = (keys.OUTCOME_RECORD,)

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.method = ""
        self.on_attempt: Callable[[AttemptRecord], None] | None = None
        self.describe_object: DescribeObject | None = None

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        self.method = self.require(kwargs, "planner").method
        self.on_attempt = kwargs.get("on_attempt")
        self.describe_object = kwargs.get("describe_object")

    def update(self) -> Status:
        outcome = read_outcome(self.get)
        if outcome.result not in (RESULT_SUCCESS, RESULT_FAILURE):
            raise RuntimeError(
                f"{self.name}: the attempt ended undecided (/outcome/result={outcome.result!r}): "
                "the tree is miswired"
            )
        record = build_record(
            outcome,
            cell=self.cell.name,
            method=self.method,
            ended_s=time.time(),
            describe_object=self.describe_object,
        )
        self.set(keys.OUTCOME_RECORD, record)
        if self.on_attempt is not None:
            self.on_attempt(record)
        if record.succeeded:
            return self.ok("recorded: success")
        return self.ok(f"recorded: failure ({record.failure_cause})")


def read_outcome(get: Callable[[str, Any], Any]) -> AttemptOutcome:
    """The attempt as the blackboard holds it (``get(key, default)`` of a client that may read
    ``/outcome/result``, ``/outcome/cause``, ``/outcome/reason``, ``/grasp/current`` and
    ``/grasp/probability``)."""
    return AttemptOutcome(
        result=get(keys.OUTCOME_RESULT, None),
        cause=get(keys.OUTCOME_CAUSE, "") or "",
        grasp=get(keys.GRASP_CURRENT, None),
        probability=get(keys.GRASP_PROBABILITY, math.nan),
        reason=get(keys.OUTCOME_REASON, "") or "",
    )


class CauseIs(CellBehaviour):
    """Condition: SUCCESS when the last failure's cause is one of ``causes``."""

    READS = (keys.OUTCOME_CAUSE,)

    def __init__(self, name: str, *causes: str) -> None:
        super().__init__(name)
        self.causes = causes

    def update(self) -> Status:
        cause = self.get(keys.OUTCOME_CAUSE)
        if cause in self.causes:
            return self.ok(f"last failure: {cause}")
        return self.fail_quietly(f"last failure was {cause!r}, not {'/'.join(self.causes)}")
