"""Every blackboard key of the pick-and-place tree, one namespace per concern.

Behaviours import these constants instead of writing string literals. :data:`KEYS` gives each
key's type and meaning; docs/blackboard.md is the table for people (with the writers and readers
collected from the behaviours' declarations) and tests/test_behaviour_keys.py keeps it in step.
"""

from __future__ import annotations

from dataclasses import dataclass

# --------------------------------------------------------------------------- /perception
PERCEPTION_SCENE = "/perception/scene"  # the newest frame's ScenePlan
PERCEPTION_FRAMES = "/perception/frames"  # frames processed in this attempt
PERCEPTION_SKIPPED = "/perception/skipped_xy_m"  # objects skipped: their (x, y) in the base frame
PERCEPTION_FAULTED = "/perception/faulted_xy_m"  # one (x, y) per attempt that ended in a fault
PERCEPTION_FAILED = "/perception/failed_xy_m"  # one (x, y) per attempt that failed transiently

# --------------------------------------------------------------------------- /grasp
GRASP_CONFIRMED = "/grasp/confirmed"  # the ScenePlan whose best grasp came back N times
GRASP_INDEX = "/grasp/index"  # which of confirmed.robot_candidates is being tried
GRASP_CURRENT = "/grasp/current"  # that candidate (RobotGrasp)
GRASP_PROBABILITY = "/grasp/probability"  # the stability model's P(success) for it
GRASP_AHEAD = "/grasp/ahead"  # the next object's plan (SeenAhead), confirmed during the carry

# --------------------------------------------------------------------------- /motion
MOTION_PICK = "/motion/pick"  # the PickPlan of the current grasp
MOTION_IK_TRIES = "/motion/ik_tries"  # PlanApproach calls for the current grasp
MOTION_RELEASES = "/motion/releases"  # objects released in the bin this session
MOTION_FELL = "/motion/fell_xy_m"  # where the object fell out of the fingers over the belt (None: it did not)
MOTION_IN_BIN = "/motion/fell_into_bin"  # the object is in the bin: released there, or fell out over it

# --------------------------------------------------------------------------- /gripper
GRIPPER_CONTACT = "/gripper/contact"  # both pads above the threshold at the last check
GRIPPER_PAD_FORCES = "/gripper/pad_forces_n"  # (pad 0, pad 1) at the last check
GRIPPER_HOLD_PROBABILITY = "/gripper/hold_probability"  # the tactile model's P(held) at the last check
GRIPPER_CLOSE_ATTEMPTS = "/gripper/close_attempts"  # closes in this attempt
GRIPPER_WIDTH_BEFORE = "/gripper/width_before_close_m"  # the fingers' width when the last close began
GRIPPER_HELD_WIDTH = "/gripper/held_width_m"  # the width at which the tactile check found the object
GRIPPER_SENSOR_FAULT = (
    "/gripper/sensor_fault"  # why the taxels are not trusted in this attempt ("" if they are)
)

# --------------------------------------------------------------------------- /cell
CELL_FAULT = "/cell/fault"  # latched driver fault (None: healthy), cleared after the recovery
CELL_STOP = "/cell/stop_requested"  # an external stop (Ctrl-C, an operator)
CELL_INJECTED = "/cell/injected_faults"  # simulated cell: faults injected in this attempt (the runner's)

# --------------------------------------------------------------------------- /outcome
OUTCOME_RESULT = "/outcome/result"  # "success" | "failure" | None while undecided
OUTCOME_CAUSE = "/outcome/cause"  # bt_grasp.vocabulary.FAILURE_CAUSES entry of the last failure
OUTCOME_REASON = "/outcome/reason"  # the same for a person
OUTCOME_STARTED = "/outcome/started_s"  # cell-clock time the attempt began
OUTCOME_RECORD = "/outcome/record"  # the AttemptRecord of the finished attempt
OUTCOME_LOST = "/outcome/lost"  # where the object was lost: "(x, y, z) m in STEP", "" when it was not

# What a behaviour that reports its failures writes (CellMixin.REPORTS_FAILURES).
FAILURE_REPORT = (OUTCOME_CAUSE, OUTCOME_REASON)


@dataclass(frozen=True)
class KeyInfo:
    name: str
    type: str
    meaning: str


# Who writes and reads each key is not listed here: it is collected from the keys the tree's
# behaviours registered with py_trees (bt_grasp.trees.pick_and_place.blackboard_table), so it
# cannot drift.
KEYS: tuple[KeyInfo, ...] = (
    KeyInfo(PERCEPTION_SCENE, "ScenePlan or None", "the newest frame's perception and grasp plan"),
    KeyInfo(PERCEPTION_FRAMES, "int", "frames processed in this attempt"),
    KeyInfo(
        PERCEPTION_SKIPPED,
        "tuple[tuple[float, float], ...]",
        "base-frame (x, y) of objects given up on; perception ignores them (session-long)",
    ),
    KeyInfo(
        PERCEPTION_FAULTED,
        "tuple[tuple[float, float], ...]",
        "base-frame (x, y) of the object of each attempt that ended in a driver fault (session-long)",
    ),
    KeyInfo(
        PERCEPTION_FAILED,
        "tuple[tuple[float, float], ...]",
        "base-frame (x, y) of the object of each attempt that failed in a way that may not recur"
        " (session-long)",
    ),
    KeyInfo(GRASP_CONFIRMED, "ScenePlan", "the plan whose best grasp came back N times"),
    KeyInfo(GRASP_INDEX, "int", "index of the current candidate in confirmed.robot_candidates"),
    KeyInfo(GRASP_CURRENT, "RobotGrasp", "the grasp being tried, base frame"),
    KeyInfo(GRASP_PROBABILITY, "float", "the stability model's success probability for it"),
    KeyInfo(
        GRASP_AHEAD,
        "SeenAhead or None",
        "the next object's plan, confirmed while the arm carried the last one away, and the attempt"
        " that saw it (it serves the next attempt, after a success only)",
    ),
    KeyInfo(MOTION_PICK, "PickPlan or None", "approach / descend / lift trajectories of the current grasp"),
    KeyInfo(MOTION_IK_TRIES, "int", "pick plans tried in this attempt"),
    KeyInfo(
        MOTION_RELEASES, "int", "releases in the bin so far (session-long): picks the next release point"
    ),
    KeyInfo(
        MOTION_FELL,
        "tuple[float, float] or None",
        "base-frame (x, y) where the object fell out of the fingers over the belt, until it is seen again",
    ),
    KeyInfo(
        MOTION_IN_BIN,
        "bool",
        "the object is in the bin: released there, or it left the fingers over the bin (the count"
        " of the belt after a failure expects it gone)",
    ),
    KeyInfo(GRIPPER_CONTACT, "bool", "both pads above contact_threshold_n at the last check"),
    KeyInfo(GRIPPER_PAD_FORCES, "tuple[float, float]", "the pads' total forces (N) at the last check"),
    KeyInfo(GRIPPER_HOLD_PROBABILITY, "float", "the tactile model's P(held) after the last close"),
    KeyInfo(GRIPPER_CLOSE_ATTEMPTS, "int", "closes commanded in this attempt"),
    KeyInfo(GRIPPER_WIDTH_BEFORE, "float or None", "the fingers' width (m) when the last close began"),
    KeyInfo(
        GRIPPER_HELD_WIDTH,
        "float or None",
        "the fingers' width (m) when the tactile check found the object: the carry's witness",
    ),
    KeyInfo(
        GRIPPER_SENSOR_FAULT,
        "str",
        'why the taxels are not trusted in this attempt (silent on a held object); "" when they are',
    ),
    KeyInfo(
        CELL_FAULT, "str or None", "a latched driver fault; the guard fails while it is set (session-long)"
    ),
    KeyInfo(CELL_STOP, "bool", "an external stop was requested (the runner sets it on Ctrl-C)"),
    KeyInfo(
        CELL_INJECTED,
        "str",
        "simulated cell: the injected faults that fired in this attempt, for the log (no behaviour reads it)",
    ),
    KeyInfo(OUTCOME_RESULT, "str or None", '"success" or "failure" once the attempt is decided'),
    KeyInfo(OUTCOME_CAUSE, "str", "cause of the last failed step (bt_grasp.vocabulary.FAILURE_CAUSES)"),
    KeyInfo(OUTCOME_REASON, "str", "the last failure's reason, for a person"),
    KeyInfo(OUTCOME_STARTED, "float", "cell-clock time (s) the attempt began"),
    KeyInfo(OUTCOME_RECORD, "AttemptRecord or None", "the finished attempt's record"),
    KeyInfo(
        OUTCOME_LOST,
        "str",
        'where the object left the fingers away from the belt and the bin (base frame, the step); "" if not',
    ),
)

ALL_KEYS: tuple[str, ...] = tuple(k.name for k in KEYS)


def markdown_table(writers: dict[str, set[str]], readers: dict[str, set[str]]) -> str:
    """The table of docs/blackboard.md: one row per key, writers and readers by class name."""
    lines = ["| key | type | writers | readers | meaning |", "|---|---|---|---|---|"]
    for k in KEYS:
        w = ", ".join(sorted(writers.get(k.name, ()))) or "-"
        r = ", ".join(sorted(readers.get(k.name, ()))) or "-"
        lines.append(f"| `{k.name}` | `{k.type}` | {w} | {r} | {k.meaning} |")
    return "\n".join(lines)
