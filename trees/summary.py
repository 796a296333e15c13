"""What a session of the runner did (:class:`RunSummary`, the ``--summary`` file) and what the
simulated cell's judge says of each attempt (:class:`AttemptTruth`)."""

from __future__ import annotations

import statistics
from dataclasses import dataclass
from typing import Any

import numpy as np

from bt_grasp.config.profile import COMPUTE_OFF
from bt_grasp.records import AttemptRecord
from bt_grasp.trees.pacing import CHARGE_WALL
from bt_grasp.trees.phases import phase_medians


@dataclass(frozen=True)
class AttemptTruth:
    """What the simulated cell's ground truth and fault log say of one attempt (the judge's
    side of a record; the tree never sees it)."""

    landed: bool | None  # a success's object reached the bin (None: not a success)
    lost: tuple[Any, ...]  # the objects lost during it (drivers.sim.truth.ObjectFate)
    faults: tuple[Any, ...]  # the fault log's entries during it (drivers.sim.faults.FaultEvent)


@dataclass(frozen=True)
class RunSummary:
    """What a session did. :meth:`to_json` is the ``--summary`` file."""

    picks: int  # attempts made
    succeeded: int
    failures: dict[str, int]  # cause -> count
    cycle_s_median: float | None  # median attempt duration, cell clock
    false_successes: int | None  # None when there is no ground truth (a real cell)
    records: tuple[AttemptRecord, ...] = ()
    cycle_s: tuple[float, ...] = ()
    ticks: int = 0
    stopped: str = ""  # why the session ended early ("" when it made every pick)
    lost: int | None = None  # objects lost by the ground truth (None: a real cell)
    unreported_losses: int | None = None  # of those, lost in an attempt not reported "dropped"
    truths: tuple[AttemptTruth, ...] = ()  # simulated cell: one per record
    phase_s: tuple[dict[str, float], ...] = ()  # per attempt: cell-clock seconds of each phase
    # How the software's compute costs cell time: "measured", "off" (the simulated cell's
    # [sim] compute_charge) or "wall" (a cell without a simulator: its own clock runs while
    # the software computes); and per attempt, the seconds of it charged (none on "wall").
    compute_charge: str = COMPUTE_OFF
    compute_attempt_s: tuple[float, ...] = ()

    @property
    def compute_s(self) -> float | None:
        """Seconds of the software's compute charged to the cell's clock (0 when "off"; None
        on a cell whose clock charges it by itself, the real cell's wall clock)."""
        if self.compute_charge == CHARGE_WALL:
            return None
        return round(sum(self.compute_attempt_s), 3)

    @property
    def compute_s_median(self) -> float | None:
        """Seconds of compute charged in an attempt, the median (None as for compute_s)."""
        if self.compute_charge == CHARGE_WALL or not self.compute_attempt_s:
            return None
        return round(statistics.median(self.compute_attempt_s), 3)

    @property
    def cycle_s_p95(self) -> float | None:
        return round(float(np.percentile(self.cycle_s, 95)), 3) if self.cycle_s else None

    @property
    def picks_per_hour(self) -> float | None:
        """Successful picks per hour of the cell's clock (on the simulated cell that clock runs
        while the software computes only when its compute is charged: ``compute_charge``)."""
        total = sum(self.cycle_s)
        return round(3600.0 * self.succeeded / total, 1) if total > 0 else None

    @property
    def phase_s_median(self) -> dict[str, float]:
        return phase_medians(self.phase_s)

    def to_json(self) -> dict[str, Any]:
        """``picks``, ``succeeded``, ``failures`` (cause -> count), ``cycle_s_median``,
        ``cycle_s_p95``, ``picks_per_hour`` (cell clock), ``phase_s_median`` (phase -> the
        median seconds of it in an attempt, bt_grasp.trees.phases), ``compute_charge`` and
        ``compute_s`` (how the software's compute costs cell time, and the seconds of it
        charged: null on a real cell, whose clock runs by itself), ``false_successes``,
        ``lost`` and ``unreported_losses`` (null on a real cell), and ``failed``: one entry
        per failed attempt with its pick number, object, cause, message and the injected
        faults that fired in it."""
        return {
            "picks": self.picks,
            "succeeded": self.succeeded,
            "failures": dict(self.failures),
            "cycle_s_median": self.cycle_s_median,
            "cycle_s_p95": self.cycle_s_p95,
            "picks_per_hour": self.picks_per_hour,
            "phase_s_median": self.phase_s_median,
            "compute_charge": self.compute_charge,
            "compute_s": self.compute_s,
            "false_successes": self.false_successes,
            "lost": self.lost,
            "unreported_losses": self.unreported_losses,
            "failed": [
                {
                    "pick": i,
                    "object": r.object,
                    "cause": r.failure_cause,
                    "message": r.message,
                    "injected": r.injected,
                }
                for i, r in enumerate(self.records, start=1)
                if not r.succeeded
            ],
        }
