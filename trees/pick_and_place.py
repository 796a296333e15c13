"""The pick-and-place tree: one tick of the root per control period, one root run per attempt.

Shape (recoveries are the later children of Selectors, in the order they are tried)::

    Pick and place                          Sequence (memory): one attempt
      Start attempt
      Attempt                               Selector (no memory)
        Guarded pick                        Sequence (no memory): the guard runs every tick
          Safe?                             driver faults, external stop -> halt at once
          Pick or skip                      Selector (memory)
            Re-perceive if lost             RetryOnLostObject (cause "slip" only)
              Pick object                   Sequence (memory): the normal path
                Ready pose unless ...       a grasp seen ahead (the last carry confirmed it):
                                            straight on from the bin; else Ready pose, Open
                                            gripper (the fingers open once the arm has stopped)
                Nothing lost?               (after a slip) every object seen before is seen, or "dropped"
                Acquire grasp               Selector (memory)
                  Best grasp                the grasp seen ahead, or Confirm grasp (15 hits; again
                                            up to 3 times) -> Stability gate -> Plan approach
                                            (yaw and yaw + pi from the current configuration)
                  Other IK seeds            (IK failed) -> Plan approach with random restarts
                  Next-best grasp           Retry over the candidates -> gate -> plan
                  Advance conveyor          (if it helps) advance, re-perceive, gate, plan
                Approach and pre-shape      Parallel: approach; open to the grasp's width + margins
                                            (the fingers, opened fully at the ready pose, hold nothing);
                                            the approach runs on into the descent where that is safe
                                            (bt_grasp.blend), the fingers checked pre-shaped first
                Descend                     (nothing left to do after a blended approach)
                Grip                        Selector (memory)
                  Close and check           close, tactile check, "Will it hold?" (the tactile model)
                  Re-close                  Retry: open, back off, re-descend, close, check
                  Give up on the gripper    open, fail with what the last check saw
                Lift (contact re-checked)   the descent and the lift as planned with the approach
                Place, looking ahead        Parallel: Place (contact watched, open at the bin);
                                            Look ahead (once the arm has left the camera's view of
                                            the belt, confirm the next grasp: behaviours/lookahead.py)
                Mark success
            Skip object                     safe?, open, retreat, say why (the last failure's cause);
                                            the object stays for another try after a transient one
        Arm fault recovery                  (fault latched) Retry: stop, recover, carry an object
                                            still held on to the bin and open there (else open
                                            where the arm stopped), retreat, clear the latch; an
                                            external stop halts it (an object the open lets fall
                                            off the belt: "dropped"; a new fault on the way: again)
      Record outcome

A failed pick is never a success: only Mark success, after Lift and Place, decides "success",
on the evidence of both witnesses of the grasp (the taxels and the fingers' width) that the
object was held to the bin and let go there (docs/outcomes.md).

Each behaviour gets the config section(s) it reads here; the drivers and the shared services
(the planner, the calibration, the IK solvers, the stability model: bt_grasp.trees.services)
come once, at ``setup()``.
"""

from __future__ import annotations

import py_trees
from py_trees.common import ParallelPolicy
from py_trees.composites import Parallel, Selector, Sequence
from py_trees.decorators import FailureIsSuccess

from bt_grasp.behaviours import keys
from bt_grasp.behaviours.base import CAUSE_ARM_FAULT, CAUSE_CONVEYOR, CAUSE_GRIPPER, CAUSE_IK, CellMixin
from bt_grasp.behaviours.belt_count import CheckNothingLost
from bt_grasp.behaviours.carry import Lift, Place, PlaceAfterFault, RiseHolding
from bt_grasp.behaviours.conveyor import AdvanceConveyor, ConveyorHelps
from bt_grasp.behaviours.gate import StabilityGate
from bt_grasp.behaviours.gripper import (
    CloseGripper,
    HoldingObject,
    OpenAndAccount,
    OpenGripper,
    TactileCheck,
    TactileStability,
)
from bt_grasp.behaviours.lookahead import LookAhead, SeenAheadOr
from bt_grasp.behaviours.motion import (
    Descend,
    Move,
    MoveToPose,
    MoveVertical,
    PlanApproach,
    RiseClear,
)
from bt_grasp.behaviours.outcome import (
    CauseIs,
    GiveUp,
    MarkFault,
    MarkSuccess,
    NoteFault,
    RecordOutcome,
    RetryOnLostObject,
    SkipObject,
    StartAttempt,
)
from bt_grasp.behaviours.perception import ConsistencyCheck, NextBestGrasp, Perceive
from bt_grasp.behaviours.safety import (
    ArmNotFaulted,
    ClearFault,
    FaultLatched,
    NotStopped,
    RecoverArm,
    SafetyGuard,
    StopArm,
)
from bt_grasp.behaviours.timing import ClockTimeout
from bt_grasp.config import CellConfig


def _timed(
    child: py_trees.behaviour.Behaviour,
    cfg: CellConfig,
    duration_s: float | None = None,
    cause: str = CAUSE_ARM_FAULT,
) -> ClockTimeout:
    d = cfg.motion.motion_timeout_s if duration_s is None else duration_s
    return ClockTimeout(f"{child.name} (<= {d:g} s)", child, d, cause)


def _open(name: str, cfg: CellConfig, preshape: bool = False) -> ClockTimeout:
    return _timed(OpenGripper(name, cfg.gripper, preshape), cfg, cfg.gripper.close_timeout_s, CAUSE_GRIPPER)


def _close(name: str, cfg: CellConfig) -> ClockTimeout:
    return _timed(CloseGripper(name, cfg.gripper), cfg, cfg.gripper.close_timeout_s, CAUSE_GRIPPER)


def _vertical(name: str, cfg: CellConfig, target: str) -> ClockTimeout:
    return _timed(MoveVertical(name, target, cfg.kinematics, cfg.motion, cfg.gripper), cfg)


def _ready_pose(name: str, cfg: CellConfig) -> ClockTimeout:
    return _timed(MoveToPose(name, cfg.motion, cfg.tree), cfg)


def _together(name: str, *children: py_trees.behaviour.Behaviour) -> Parallel:
    """The children at once, SUCCESS when all succeed; the first failure stops the others (their
    terminate() holds the arm or the fingers where they are)."""
    return Parallel(name, policy=ParallelPolicy.SuccessOnAll(synchronise=True), children=list(children))


def _confirm(name: str, cfg: CellConfig) -> ConsistencyCheck:
    return ConsistencyCheck(name, Perceive("Perceive", cfg.tree), cfg.consistency)


def _gate_and_plan(cfg: CellConfig, recovery: bool) -> list[py_trees.behaviour.Behaviour]:
    return [
        StabilityGate("Stability gate", cfg.stability),
        PlanApproach("Plan approach", cfg.kinematics, cfg.motion, recovery=recovery, gripper=cfg.gripper),
    ]


def _retreat(name: str, cfg: CellConfig) -> Sequence:
    """Up to the approach height if below it (straight up, or else in joint space), then the
    ready pose: the safe pose."""
    return Sequence(
        name,
        memory=True,
        children=[
            Selector(
                "Clear the belt",
                memory=True,
                children=[
                    _vertical("Lift clear", cfg, "clear"),
                    _timed(RiseClear("Rise clear (joint space)", cfg.kinematics, cfg.motion), cfg),
                ],
            ),
            _ready_pose("Ready pose", cfg),
        ],
    )


def acquire_grasp(cfg: CellConfig) -> Selector:
    """A confirmed, stable, reachable grasp, with the IK and gate recoveries in order."""
    n = cfg.tree.max_perception_attempts
    confirm = _confirm("Confirm grasp", cfg)
    confirmed: py_trees.behaviour.Behaviour = (
        py_trees.decorators.Retry(f"Perceive again (<= {n})", confirm, num_failures=n) if n > 1 else confirm
    )
    if cfg.tree.look_ahead:
        confirmed = SeenAheadOr("Seen ahead, or confirm", confirmed, take=True)
    best = Sequence("Best grasp", memory=True, children=[confirmed, *_gate_and_plan(cfg, recovery=False)])
    # Both yaws (yaw, yaw + pi) are in every plan; this adds the other IK seeds.
    other_yaw = Sequence(
        "Other IK seeds",
        memory=True,
        children=[
            CauseIs("IK failed?", CAUSE_IK),
            PlanApproach(
                f"Plan approach ({cfg.kinematics.max_restarts} restarts)",
                cfg.kinematics,
                cfg.motion,
                recovery=True,
                gripper=cfg.gripper,
            ),
        ],
    )
    tries = max(cfg.grasp.top_k - 1, 1)
    next_best = py_trees.decorators.Retry(
        f"Next-best grasp (<= {tries})",
        Sequence(
            "Try the next candidate",
            memory=True,
            children=[NextBestGrasp("Next candidate"), *_gate_and_plan(cfg, recovery=True)],
        ),
        num_failures=tries,
    )
    conveyor = Sequence(
        "Advance conveyor and re-perceive",
        memory=True,
        children=[
            ConveyorHelps("Advancing helps?", cfg.tree),
            _timed(AdvanceConveyor("Advance conveyor", cfg.tree), cfg, cause=CAUSE_CONVEYOR),
            _confirm("Confirm grasp", cfg),
            *_gate_and_plan(cfg, recovery=True),
        ],
    )
    return Selector("Acquire grasp", memory=True, children=[best, other_yaw, next_best, conveyor])


def _checks(cfg: CellConfig) -> list[py_trees.behaviour.Behaviour]:
    """The tactile check and, unless ``stability.tactile_model = "off"``, the tactile model."""
    checks: list[py_trees.behaviour.Behaviour] = [TactileCheck("Tactile check", cfg.gripper)]
    if cfg.stability.tactile_model != "off":
        checks.append(TactileStability("Will it hold?", cfg.stability))
    return checks


def grip(cfg: CellConfig) -> Selector:
    """Close and verify by touch; on no contact (or a grasp the tactile model expects to fail):
    open, back off, re-close, then give up."""
    first = Sequence("Close and check", memory=True, children=[_close("Close gripper", cfg), *_checks(cfg)])
    retries = cfg.gripper.max_close_retries
    children: list[py_trees.behaviour.Behaviour] = [first]
    if retries > 0:
        children.append(
            py_trees.decorators.Retry(
                f"Re-close (<= {retries})",
                Sequence(
                    "Open, back off, re-close",
                    memory=True,
                    children=[
                        _open("Open gripper", cfg, preshape=True),
                        _vertical("Back off", cfg, "back_off"),
                        _vertical("Re-descend", cfg, "grasp"),
                        _close("Close gripper", cfg),
                        *_checks(cfg),
                    ],
                ),
                num_failures=retries,
            )
        )
    children.append(
        Sequence(
            "Give up on the gripper",
            memory=True,
            children=[
                _open("Open gripper", cfg),
                # The cause stays what the last tactile check saw (a missed close or a taxel fault).
                GiveUp("Flag gripper failure", None, f"no grasp after {retries + 1} close(s)"),
            ],
        )
    )
    return Selector("Grip", memory=True, children=children)


def _to_the_ready_pose(cfg: CellConfig) -> list[py_trees.behaviour.Behaviour]:
    """The ready pose, then the fingers fully open; skipped (the arm goes from the bin straight
    to the approach) when the last carry confirmed the next grasp (``tree.look_ahead``)."""
    steps: list[py_trees.behaviour.Behaviour] = [_ready_pose("Ready pose", cfg), _open("Open gripper", cfg)]
    if not cfg.tree.look_ahead:
        return steps
    return [
        SeenAheadOr(
            "Ready pose unless a grasp was seen ahead",
            Sequence("Ready pose and open", memory=True, children=steps),
        )
    ]


def _place(cfg: CellConfig) -> py_trees.behaviour.Behaviour:
    """The carry to the bin and the release; with ``tree.look_ahead`` the camera meanwhile
    confirms the next grasp (the Parallel succeeds with the place and stops the look)."""
    place = _timed(Place("Place", cfg.kinematics, cfg.motion, cfg.gripper, cfg.tree), cfg)
    if not cfg.tree.look_ahead:
        return place
    return Parallel(
        "Place, looking ahead",
        policy=ParallelPolicy.SuccessOnSelected(children=[place], synchronise=True),
        children=[place, LookAhead("Look ahead", cfg.tree, cfg.consistency)],
    )


def pick_object(cfg: CellConfig) -> Sequence:
    return Sequence(
        "Pick object",
        memory=True,
        children=[
            # Open only once the arm has stopped at the ready pose: after a slip the object may
            # still be wedged between the fingers, and fingers that open while the arm moves
            # throw it with the arm's speed (the fault matrix's slip row lost objects off the
            # belt that way); at rest it falls where the camera sees it.
            *_to_the_ready_pose(cfg),
            # Picking again (after a slip): every object seen before must still be on the belt.
            CheckNothingLost("Nothing lost?", cfg.tree, cfg.consistency),
            acquire_grasp(cfg),
            _together(
                "Approach and pre-shape",
                _timed(Move("Approach", "approach", cfg.motion, cfg.tree, cfg.gripper), cfg),
                _open("Pre-shape gripper", cfg, preshape=True),
            ),
            _timed(Descend("Descend", cfg.kinematics, cfg.motion, cfg.gripper, cfg.tree), cfg),
            grip(cfg),
            _timed(Lift("Lift", cfg.kinematics, cfg.motion, cfg.gripper, cfg.tree), cfg),
            _place(cfg),
            MarkSuccess("Mark success"),
        ],
    )


def _release_here(name: str, cfg: CellConfig) -> ClockTimeout:
    """A recovery's open where the arm stopped, which reports an object it lets fall off the
    belt and the bin as lost (OpenAndAccount)."""
    return _timed(OpenAndAccount(name, cfg.gripper), cfg, cfg.gripper.close_timeout_s, CAUSE_GRIPPER)


def _look_for_fallen(name: str, cfg: CellConfig) -> FailureIsSuccess:
    """Before a failed attempt ends: every object seen when its grasp was confirmed is seen
    again, or the one missing is reported lost (the attempt's outcome says so; the branch goes
    on either way)."""
    return FailureIsSuccess(name, CheckNothingLost("Nothing lost?", cfg.tree, cfg.consistency))


def _carry_or_release(cfg: CellConfig) -> Selector:
    """After a fault: an object still in the fingers goes on to the bin (straight up to the lift
    height first, where the fault stopped the arm below it) and is let go there; without one,
    or when the bin cannot be reached, the fingers open where the arm stopped. A fault that
    strikes again on the way fails this step instead of opening: the recovery's Retry stops
    and recovers the arm, and comes back with the object still held."""
    carry = Sequence(
        "Carry it to the bin",
        memory=True,
        children=[
            HoldingObject("Still holding?", cfg.gripper),
            _timed(RiseHolding("Rise holding", cfg.kinematics, cfg.motion, cfg.gripper, cfg.tree), cfg),
            _timed(
                PlaceAfterFault("Carry on to the bin", cfg.kinematics, cfg.motion, cfg.gripper, cfg.tree), cfg
            ),
        ],
    )
    release = Sequence(
        "Or open here",
        memory=True,
        children=[ArmNotFaulted("Arm not faulted?"), _release_here("Open gripper", cfg)],
    )
    return Selector("Carry on or open", memory=True, children=[carry, release])


def arm_fault_recovery(cfg: CellConfig) -> Sequence:
    """Stop, recover, carry a held object on to the bin (or open where the arm stopped), retreat
    to the safe pose, clear the latch; again if a new fault strikes during the recovery itself
    (up to ``tree.max_recover_attempts`` times). An external stop, checked every tick, halts the
    recovery too."""
    n = cfg.tree.max_recover_attempts
    steps = Sequence(
        "Stop, recover, retreat",
        memory=True,
        children=[
            StopArm("Stop arm"),
            RecoverArm("Recover arm", cfg.tree),
            _carry_or_release(cfg),
            _retreat("Retreat to the safe pose", cfg),
            _look_for_fallen("Count the objects (best effort)", cfg),
            ClearFault("Clear fault"),
        ],
    )
    guarded = Sequence("Unless stopped", memory=False, children=[NotStopped("Not stopped?"), steps])
    return Sequence(
        "Arm fault recovery",
        memory=True,
        children=[
            FaultLatched("Fault latched?"),
            MarkFault("Mark failure (fault)"),
            NoteFault("Count the fault against the object", cfg.tree),
            py_trees.decorators.Retry(f"Recover (<= {n})", guarded, num_failures=n),
        ],
    )


def create_root(cfg: CellConfig | None = None) -> py_trees.behaviour.Behaviour:
    """The whole tree for one attempt (default: the default config); builds nothing that
    touches hardware, so it renders anywhere (``py-trees-render bt_grasp.trees.create_root``).

    The grasp planner, and with it the method, is a service handed to ``setup()``
    (bt_grasp.trees.services.planning_services), not part of the tree.
    """
    cfg = cfg if cfg is not None else CellConfig()
    pick_or_skip = Selector(
        "Pick or skip",
        memory=True,
        children=[
            RetryOnLostObject("Re-perceive if lost", pick_object(cfg), cfg.tree),
            # The skip must always decide the attempt: a failed open or retreat here is noted in
            # the display and left to the next attempt's ready pose. But a step that failed
            # because a driver faulted (in this very tick, before the guard could see it) goes to
            # the fault recovery instead: the guard is checked again first.
            Sequence(
                "Skip object",
                memory=True,
                children=[
                    SafetyGuard("Still safe?"),
                    FailureIsSuccess("Open (best effort)", _release_here("Open gripper", cfg)),
                    FailureIsSuccess("Retreat (best effort)", _retreat("Retreat", cfg)),
                    _look_for_fallen("Count the objects (best effort)", cfg),
                    SkipObject("Skip and say why", cfg.tree),
                ],
            ),
        ],
    )
    guarded = Sequence(
        "Guarded pick",
        memory=False,
        children=[
            SafetyGuard("Safe?"),
            pick_or_skip,
        ],
    )
    attempt = Selector("Attempt", memory=False, children=[guarded, arm_fault_recovery(cfg)])
    return Sequence(
        "Pick and place",
        memory=True,
        children=[
            StartAttempt("Start attempt"),
            attempt,
            RecordOutcome("Record outcome"),
        ],
    )


# The runner's own blackboard client (trees/runner.py) reads and writes these.
RUNNER_WRITES = (keys.CELL_STOP, keys.CELL_INJECTED)
RUNNER_READS = (
    keys.OUTCOME_LOST,
    keys.OUTCOME_RESULT,
    keys.OUTCOME_STARTED,
    keys.OUTCOME_CAUSE,
    keys.OUTCOME_REASON,
    keys.OUTCOME_RECORD,
    keys.GRASP_CURRENT,
    keys.GRASP_PROBABILITY,
    keys.PERCEPTION_SKIPPED,
)


def blackboard_table(cfg: CellConfig | None = None) -> str:
    """docs/blackboard.md's table: the keys each behaviour of the tree declared (and py_trees
    enforces: an undeclared read or write raises), and the runner's. By default the tree with
    every optional check on (the tactile model's), so that every key has its writers."""
    writers: dict[str, set[str]] = {}
    readers: dict[str, set[str]] = {}
    if cfg is None:
        cfg = CellConfig().with_section("stability", tactile_model="bundled")
    for node in create_root(cfg).iterate():
        if not isinstance(node, CellMixin):
            continue
        name = type(node).__name__
        reads, writes = node.declared_keys()
        for key in writes:
            writers.setdefault(key, set()).add(name)
        for key in reads:
            readers.setdefault(key, set()).add(name)
    for key in RUNNER_WRITES:
        writers.setdefault(key, set()).add("runner")
    for key in RUNNER_READS:
        readers.setdefault(key, set()).add("runner")
    return keys.markdown_table(writers, readers)
