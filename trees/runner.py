"""Run pick-and-place attempts on a cell: tick the tree, log, render, count, summarise.

One attempt is one run of the root (``create_root``) from StartAttempt to RecordOutcome. The
runner ticks it every ``tree.tick_period_s`` of the cell's clock (``clock.sleep`` steps the
physics in the simulation), so every timeout is in cell time; on the simulated cell with
``[sim] compute_charge = "measured"`` each tick also costs the software's compute
(bt_grasp.trees.pacing). On the simulated cell the
ground truth is the judge (drivers/sim/truth.py, never read by the tree): an attempt the tree
called a success whose object did not reach the bin is a *false success*, and an object lost
(off the belt, not in the bin) in an attempt that did not report it lost ("dropped") is an
*unreported loss*; the tree is built so that there are none, and the counts prove it. The
simulation's injected faults that fired during an attempt are written into its record
(``injected``) and, as they fire, into the blackboard (``/cell/injected_faults``) the tick log
and the views show.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import IO, Any

import py_trees
from py_trees.common import Status

from bt_grasp.attempts import build_record
from bt_grasp.behaviours import keys
from bt_grasp.behaviours.outcome import read_outcome
from bt_grasp.cell_errors import believed_calibration, believed_config
from bt_grasp.config import CellConfig
from bt_grasp.config.profile import COMPUTE_OFF
from bt_grasp.drivers.protocols import Cell
from bt_grasp.drivers.sim.truth import lost_since, object_fates
from bt_grasp.records import AttemptRecord
from bt_grasp.trees.pacing import CHARGE_WALL, TickPacer, pacer_for
from bt_grasp.trees.phases import PhaseClock
from bt_grasp.trees.pick_and_place import RUNNER_READS, RUNNER_WRITES, create_root
from bt_grasp.trees.services import make_solvers, planning_services, tactile_services
from bt_grasp.trees.summary import AttemptTruth, RunSummary
from bt_grasp.trees.view.log import TickLogWriter
from bt_grasp.trees.view.record import TickRecorder, TickSink
from bt_grasp.vocabulary import CAUSE_ARM_FAULT, CAUSE_DROPPED, FAILURE_CAUSES, METHOD_NOVEL, RESULT_FAILURE

__all__ = ["AttemptTruth", "RunSummary", "halt", "run_session"]


@dataclass
class _Session:
    records: list[AttemptRecord] = field(default_factory=list)
    cycles: list[float] = field(default_factory=list)
    false_successes: int = 0
    lost: int = 0
    unreported_losses: int = 0
    truths: list[AttemptTruth] = field(default_factory=list)
    phases: list[dict[str, float]] = field(default_factory=list)
    computes: list[float] = field(default_factory=list)
    ticks: int = 0
    stopped: str = ""
    compute_charge: str = COMPUTE_OFF


class _FaultLog:
    """The simulation's fault log, read attempt by attempt (what fired since it began)."""

    def __init__(self, sim: Any) -> None:
        self.log = sim.faults.log if sim is not None else []
        self.start = len(self.log)
        self.seen = self.start

    def start_attempt(self) -> None:
        self.start = self.seen = len(self.log)

    def changed(self) -> bool:
        if len(self.log) == self.seen:
            return False
        self.seen = len(self.log)
        return True

    def events(self) -> tuple[Any, ...]:
        return tuple(self.log[self.start :])

    def injected(self) -> str:
        """The faults that fired in this attempt (the sim's own log), one ``;``-separated entry
        per fault in order of its first firing: ``name@t_s`` (cell clock), or ``name x N @t0-t1``
        when it fired N times (a camera drops many frames)."""
        times: dict[str, list[float]] = {}
        for e in self.log[self.start :]:
            if e.what == "fired":
                times.setdefault(e.name, []).append(e.t_s)
        return ";".join(
            f"{name}@{t[0]:.2f}" if len(t) == 1 else f"{name} x{len(t)} @{t[0]:.2f}-{t[-1]:.2f}"
            for name, t in times.items()
        )


def _sim_of(cell: Cell) -> Any:
    return cell.extras.get("sim") if cell.extras else None


class _ObjectNamer:
    """Names the object of a grasp (sim only): the nearest one outside the bin when the attempt
    began (by the end of a successful attempt it is in the bin), with its belt area."""

    def __init__(self, sim: Any) -> None:
        self.sim = sim
        self.snapshot: list[Any] = []

    def start_attempt(self) -> None:
        # Everything not yet in the bin: an object knocked over (off the belt plane) can
        # still be the one the tree picks.
        self.snapshot = [o for o in self.sim.ground_truth() if not o.in_bin]

    def __call__(self, x_m: float, y_m: float) -> tuple[str, int | None]:
        if not self.snapshot:
            return "", None
        o = min(self.snapshot, key=lambda o: math.hypot(o.x_m - x_m, o.y_m - y_m))
        return o.name, o.area


def _in_bin(sim: Any) -> int:
    return sum(1 for o in sim.ground_truth() if o.in_bin)


def _landed(sim: Any, cell: Cell, cfg: CellConfig, in_bin_before: int) -> bool:
    """Whether one more object is in the bin, letting a released one fall for up to
    ``tree.judge_settle_s`` of cell time (the release is above the bin)."""
    waited = 0.0
    period = cfg.tree.tick_period_s
    while _in_bin(sim) <= in_bin_before:
        if waited >= cfg.tree.judge_settle_s:
            return False
        cell.clock.sleep(period)
        waited += period
    return True


def _on_belt(sim: Any, skipped: Any = (), radius_m: float = 0.0) -> int:
    """Objects on the belt, leaving out those near a skipped position."""
    return sum(
        1
        for o in sim.ground_truth()
        if o.on_belt and all(math.hypot(o.x_m - x, o.y_m - y) > radius_m for x, y in skipped)
    )


def run_session(
    cell: Cell,
    cfg: CellConfig,
    *,
    picks: int,
    method: str = METHOD_NOVEL,
    model: Any = None,
    seed: int = 0,
    spawn: list[tuple[str, int]] | None = None,
    on_attempt: Callable[[AttemptRecord], None] | None = None,
    tick_log: IO[str] | None = None,
    sinks: Sequence[TickSink] = (),
    progress: IO[str] | None = None,
    solvers: dict[str, Any] | None = None,
    planner: Any = None,
) -> RunSummary:
    """Make up to ``picks`` attempts on a connected cell and summarise them.

    ``method`` chooses the grasp planner handed to the tree (bt_grasp.trees.services).
    ``spawn`` (simulated cell only) puts those (name, area) objects on the belt first, placed
    with ``seed``. ``on_attempt`` gets each record as soon as the attempt ends (a RecordWriter
    flushes it). ``tick_log``: a text stream for the JSON-lines log. ``sinks`` get the node
    table, then one :class:`~bt_grasp.trees.view.record.TickDelta` per tick (the live views).
    ``planner``: a :class:`~bt_grasp.scene.ScenePlanner` to use instead of ``method``'s (a
    planner that forces chosen grasps, say). ``progress`` gets one line per attempt. On the
    simulated cell the session ends early once the belt is empty. Ctrl-C (KeyboardInterrupt)
    stops the tree and the arm and ends the session: the summary's ``stopped`` says so.
    """
    if picks < 0:
        raise ValueError(f"picks must be >= 0, got {picks}")
    if model is None:
        from bt_grasp.stability import default_model

        model = default_model()
    sim = _sim_of(cell)
    calibration = None
    if sim is not None:
        # The software plans with what the session measured, not with the cell's truth
        # (bt_grasp/cell_errors.py; the ideal profile measures exactly: the config itself).
        errors = sim.world.session_errors
        cfg = believed_config(cfg, errors)
        calibration = believed_calibration(cfg, errors)
    if spawn:
        if sim is None:
            raise ValueError("spawn needs the simulated cell")
        sim.spawn(list(spawn), seed=seed)

    py_trees.blackboard.Blackboard.clear()
    root = create_root(cfg)
    tree = py_trees.trees.BehaviourTree(root)
    state = _Session()

    faults = _FaultLog(sim)
    phases = PhaseClock()
    pacer = pacer_for(cell.clock, cfg.tree.tick_period_s, sim)
    state.compute_charge = pacer.charge

    def record(rec: AttemptRecord) -> None:
        if sim is not None:
            rec = dataclasses.replace(rec, injected=faults.injected())
        state.records.append(rec)
        if on_attempt is not None:
            on_attempt(rec)

    namer = _ObjectNamer(sim) if sim is not None else None
    tree.setup(
        cell=cell,
        model=model,
        on_attempt=record,
        describe_object=namer,
        **(
            planning_services(cfg, method, calibration)
            if planner is None
            else {"planner": planner, "calibration": planner.calibration, **tactile_services(cfg)}
        ),
        **(solvers if solvers is not None else make_solvers(cfg)),
    )
    bb = py_trees.blackboard.Client(name="runner")
    for key in RUNNER_READS:
        bb.register_key(key=key, access=py_trees.common.Access.READ)
    for key in RUNNER_WRITES:
        bb.register_key(key=key, access=py_trees.common.Access.WRITE)
    bb.set(keys.CELL_STOP, False)
    bb.set(keys.CELL_INJECTED, "")

    def after_tick() -> None:
        if faults.changed():
            bb.set(keys.CELL_INJECTED, faults.injected())

    def read(key: str, default: Any = None) -> Any:
        return bb.get(key) if bb.exists(key) else default

    all_sinks = [*sinks, *([TickLogWriter(tick_log)] if tick_log is not None else [])]
    recorder = TickRecorder(root, all_sinks) if all_sinks else None
    if recorder is not None:
        recorder.attach(tree)

    try:
        for attempt in range(1, picks + 1):
            if sim is not None:
                skipped = read(keys.PERCEPTION_SKIPPED, ())
                if _on_belt(sim) == 0:
                    state.stopped = "the belt is empty"
                    break
                if _on_belt(sim, skipped, cfg.tree.skip_radius_m) == 0:
                    state.stopped = "every object left on the belt was skipped"
                    break
            in_bin_before = _in_bin(sim) if sim is not None else 0
            fates_before = object_fates(sim) if sim is not None else []
            if namer is not None:
                namer.start_attempt()
            faults.start_attempt()
            bb.set(keys.CELL_INJECTED, "")
            phases.start()
            charged_before = pacer.charged_s
            status = _run_attempt(tree, cell, pacer, attempt, state, recorder, after_tick, phases)
            state.phases.append(phases.seconds)
            if pacer.charge != CHARGE_WALL:
                state.computes.append(pacer.charged_s - charged_before)
            started = read(keys.OUTCOME_STARTED)
            cycle = cell.clock.now_s() - started
            if status == Status.FAILURE:
                # The tree could not recover by itself (or an external stop): record the
                # attempt as a failure and stop the session.
                rec = _fallback_record(read, cell, method, namer)
                record(rec)
                state.cycles.append(cycle)
                if sim is not None:
                    _judge_losses(sim, cell, cfg, fates_before, rec, state, None, faults.events())
                state.stopped = f"attempt {attempt}: {read(keys.OUTCOME_REASON) or 'tree failed'}"
                _report(progress, attempt, picks, rec, cycle, read(keys.OUTCOME_REASON))
                break
            rec = state.records[-1]
            state.cycles.append(cycle)
            if sim is not None:
                landed = _landed(sim, cell, cfg, in_bin_before) if rec.succeeded else None
                if landed is False:
                    state.false_successes += 1
                _judge_losses(sim, cell, cfg, fates_before, rec, state, landed, faults.events())
            _report(progress, attempt, picks, rec, cycle, read(keys.OUTCOME_REASON))
    except KeyboardInterrupt:
        # Ctrl-C: the external stop. Preempt the tree (each running behaviour stops what it
        # started), stop the drivers, and report what was done.
        bb.set(keys.CELL_STOP, True)
        halt(tree, cell)
        state.stopped = "interrupted (Ctrl-C): arm stopped"
    except BaseException:
        # An error raised out of a tick (a driver's, or a bug): it propagates, but never with
        # the arm, the gripper or the belt still moving.
        halt(tree, cell)
        raise
    return _summary(state, sim is not None)


def _judge_losses(
    sim: Any,
    cell: Cell,
    cfg: CellConfig,
    before: list[Any],
    rec: AttemptRecord,
    state: _Session,
    landed: bool | None,
    events: tuple[Any, ...],
) -> None:
    """Count the objects the attempt lost (ground truth, once every loose object has come to
    rest) and those of them its record did not report ("dropped"); keep the attempt's truth."""
    fates = _at_rest(sim, cell, cfg)
    lost = lost_since(before, fates)
    if not lost and rec.failure_cause == CAUSE_DROPPED:
        # Reported lost: let it land before looking (it may still be falling).
        cell.clock.sleep(cfg.tree.judge_settle_s)
        lost = lost_since(before, _at_rest(sim, cell, cfg))
    state.lost += len(lost)
    if rec.failure_cause != CAUSE_DROPPED:
        state.unreported_losses += len(lost)
    state.truths.append(AttemptTruth(landed, tuple(lost), events))


def _at_rest(sim: Any, cell: Cell, cfg: CellConfig) -> list[Any]:
    """The objects' fates once none of them is moving (a ball rolling off the belt's end is
    lost by the attempt that let it go, not by the next), waiting at most
    ``tree.judge_rest_max_s`` of cell time."""
    waited, period = 0.0, cfg.tree.tick_period_s
    fates = object_fates(sim)
    while any(f.moving for f in fates) and waited < cfg.tree.judge_rest_max_s:
        cell.clock.sleep(period)
        waited += period
        fates = object_fates(sim)
    return fates


def halt(tree: py_trees.trees.BehaviourTree, cell: Cell) -> None:
    """Preempt the whole tree (each running behaviour stops what it started), then make sure."""
    tree.root.stop(Status.INVALID)
    cell.arm.stop()
    cell.gripper.stop()
    if cell.conveyor is not None:
        cell.conveyor.stop()


def _run_attempt(
    tree: py_trees.trees.BehaviourTree,
    cell: Cell,
    pacer: TickPacer,
    attempt: int,
    state: _Session,
    recorder: TickRecorder | None,
    after_tick: Callable[[], None] = lambda: None,
    phases: PhaseClock | None = None,
) -> Status:
    while True:
        began_s = cell.clock.now_s()
        pacer.tick(tree)  # timed when compute is charged: the tick alone, not the views below
        after_tick()
        state.ticks += 1
        if recorder is not None:
            recorder.on_tick(attempt, cell.clock.now_s())
        status = tree.root.status
        pacer.wait(running=status not in (Status.SUCCESS, Status.FAILURE))
        if phases is not None:  # the tick and the wait after it: the phase the tip is in
            phases.charge(tree, cell.clock.now_s() - began_s)
        if status in (Status.SUCCESS, Status.FAILURE):
            return status


def _fallback_record(read: Callable[[str, Any], Any], cell: Cell, method: str, namer: Any) -> AttemptRecord:
    """The record of an attempt the tree could not finish (its fault recovery gave up): a
    failure, with the cause the last failed step wrote ("arm_fault" when there is none: only
    the recovery of a latched fault can fail the whole tree)."""
    outcome = read_outcome(read)
    cause = outcome.cause if outcome.cause in FAILURE_CAUSES else CAUSE_ARM_FAULT
    reason = outcome.reason or "the fault recovery could not recover"
    outcome = dataclasses.replace(outcome, result=RESULT_FAILURE, cause=cause, reason=reason)
    return build_record(outcome, cell=cell.name, method=method, ended_s=time.time(), describe_object=namer)


def _report(
    stream: IO[str] | None, attempt: int, picks: int, rec: AttemptRecord, cycle_s: float, reason: str | None
) -> None:
    if stream is None:
        return
    what = rec.object or "object"
    if rec.succeeded:
        line = f"pick {attempt}/{picks}: {what}: success in {cycle_s:.1f} s"
    else:
        line = f"pick {attempt}/{picks}: {what}: failure ({rec.failure_cause}) in {cycle_s:.1f} s: {reason}"
    stream.write(line + "\n")
    stream.flush()


def _summary(state: _Session, has_truth: bool) -> RunSummary:
    records = tuple(state.records)
    failures = Counter(r.failure_cause for r in records if not r.succeeded)
    return RunSummary(
        picks=len(records),
        succeeded=sum(r.succeeded for r in records),
        failures={c: failures[c] for c in FAILURE_CAUSES if failures[c]},
        cycle_s_median=round(statistics.median(state.cycles), 3) if state.cycles else None,
        false_successes=state.false_successes if has_truth else None,
        lost=state.lost if has_truth else None,
        unreported_losses=state.unreported_losses if has_truth else None,
        truths=tuple(state.truths),
        phase_s=tuple(state.phases),
        records=records,
        cycle_s=tuple(state.cycles),
        ticks=state.ticks,
        stopped=state.stopped,
        compute_charge=state.compute_charge,
        compute_attempt_s=tuple(state.computes),
    )
