"""What every behaviour of the cell shares: declared keys, driver and service lookup, outcomes.

A behaviour is built with its name and the config section(s) it reads (never the whole cell
config), declares the blackboard keys it reads and writes (class attributes ``READS`` and
``WRITES``, constants of :mod:`bt_grasp.behaviours.keys`, registered with py_trees' key
access so that an undeclared access raises), takes its drivers and shared services in
``setup()`` (``setup(cell=Cell, planner=..., ...)``: a missing one is a KeyError naming the
behaviour and the key) and ends every ``update()`` through :meth:`ok`, :meth:`running` or
:meth:`fail`, so that the feedback message is always set and a FAILURE always names its cause.

Only a behaviour with ``REPORTS_FAILURES`` may write a failure's cause and reason
(``/outcome/cause``, ``/outcome/reason``) through :meth:`fail`; conditions end with
:meth:`fail_quietly`, which leaves them alone.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import py_trees
from py_trees.common import Access, Status

from bt_grasp.behaviours import keys
from bt_grasp.drivers.protocols import Cell

# Failure causes (docs/outcomes.md and bt_grasp.vocabulary), imported here for the behaviours.
from bt_grasp.vocabulary import (  # noqa: F401
    CAUSE_ARM_FAULT,
    CAUSE_CONVEYOR,
    CAUSE_DROPPED,
    CAUSE_GATE,
    CAUSE_GRIPPER,
    CAUSE_IK,
    CAUSE_PERCEPTION,
    CAUSE_SENSOR,
    CAUSE_SLIP,
)


class CellMixin:
    """The shared helpers, for leaves (:class:`CellBehaviour`) and decorators alike."""

    READS: tuple[str, ...] = ()
    WRITES: tuple[str, ...] = ()
    REPORTS_FAILURES = False  # fail() writes /outcome/cause and /outcome/reason
    name: str
    feedback_message: str

    if TYPE_CHECKING:  # py_trees.behaviour.Behaviour's, which every user of the mixin is

        def attach_blackboard_client(
            self, name: str | None = None, namespace: str | None = None
        ) -> py_trees.blackboard.Client: ...

    def _init_cell(self) -> None:
        """Call right after the py_trees base class's ``__init__``."""
        self.bb = self.attach_blackboard_client(name=self.name)
        reads, writes = self.declared_keys()
        for key in reads:
            self.bb.register_key(key=key, access=Access.READ)
        for key in writes:
            self.bb.register_key(key=key, access=Access.WRITE)
        self._cell: Cell | None = None

    @classmethod
    def declared_keys(cls) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """(reads, writes) as registered: READS and WRITES, plus the failure report's keys."""
        reads, writes = cls.READS, cls.WRITES
        if cls.REPORTS_FAILURES:
            reads = reads + (keys.OUTCOME_RESULT,)
            writes = writes + keys.FAILURE_REPORT
        return reads, writes

    # -- setup helpers
    def require(self, kwargs: dict[str, Any], key: str) -> Any:
        """``kwargs[key]``, or a KeyError that names this behaviour and the missing key."""
        try:
            value = kwargs[key]
        except KeyError:
            raise KeyError(f"{type(self).__name__} '{self.name}': setup() needs '{key}'") from None
        if value is None:
            raise KeyError(f"{type(self).__name__} '{self.name}': setup() got {key}=None")
        return value

    def setup(self, **kwargs: Any) -> None:
        self._cell = self.require(kwargs, "cell")

    @property
    def cell(self) -> Cell:
        """The drivers handed to ``setup()``."""
        if self._cell is None:
            raise RuntimeError(f"{type(self).__name__} '{self.name}': ticked before setup(cell=...)")
        return self._cell

    # -- blackboard helpers
    def get(self, key: str, default: Any = None) -> Any:
        return self.bb.get(key) if self.bb.exists(key) else default

    def set(self, key: str, value: Any) -> None:
        self.bb.set(key, value, overwrite=True)

    # -- outcomes: every return sets the feedback message
    def ok(self, message: str) -> Status:
        self.feedback_message = message
        return Status.SUCCESS

    def running(self, message: str) -> Status:
        self.feedback_message = message
        return Status.RUNNING

    def fail(self, cause: str, reason: str) -> Status:
        """FAILURE with the cause (a FAILURE_CAUSES entry) written for the fallbacks.

        Once the attempt is decided (``/outcome/result`` set, e.g. by the fault recovery's
        Mark failure) its cause stays: a step of the recovery that fails afterwards does not
        rewrite why the attempt failed. Only a behaviour with ``REPORTS_FAILURES`` has the
        keys' write access (py_trees refuses the others).
        """
        self.feedback_message = reason
        if self.get(keys.OUTCOME_RESULT) is None:
            self.set(keys.OUTCOME_CAUSE, cause)
            self.set(keys.OUTCOME_REASON, f"{self.name}: {reason}")
        return Status.FAILURE

    def fail_quietly(self, reason: str) -> Status:
        """FAILURE of a condition node, which is not a cause of its own (it leaves the cause)."""
        self.feedback_message = reason
        return Status.FAILURE


class CellBehaviour(CellMixin, py_trees.behaviour.Behaviour):
    """Base of the cell's leaf behaviours."""

    def __init__(self, name: str) -> None:
        py_trees.behaviour.Behaviour.__init__(self, name=name)
        self._init_cell()


# What reporting a lost object writes and reads (report_loss).
LOSS_WRITES = (keys.OUTCOME_LOST, *keys.FAILURE_REPORT)
LOSS_READS = (keys.OUTCOME_REASON,)


def report_loss(node: CellMixin, where: str, reason: str) -> None:
    """The object is lost (at ``where``): the attempt's cause becomes "dropped" whatever was
    decided before (a fault recovery's, a slip's), since that is what happened, and the reason
    adds this one. The node must declare LOSS_WRITES and LOSS_READS."""
    node.set(keys.OUTCOME_LOST, where)
    node.set(keys.OUTCOME_CAUSE, CAUSE_DROPPED)
    add_to_reason(node, reason)


def add_to_reason(node: CellMixin, text: str) -> None:
    """The failure's reason goes on with ``text``, named by the node (what happened after the
    failure was decided: a loss, a recovery's carry). The node must write the failure report
    and read ``/outcome/reason``."""
    before = node.get(keys.OUTCOME_REASON) or ""
    node.set(keys.OUTCOME_REASON, f"{before}; {node.name}: {text}" if before else f"{node.name}: {text}")
