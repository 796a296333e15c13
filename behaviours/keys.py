"""Every blackboard key of the pick-and-place tree, one namespace per concern.

Behaviours import these constants instead of writing string literals. :data:`KEYS` describes
each key (type, writers, readers); docs/blackboard.md is the same table for people and
tests/test_behaviour_keys.py keeps the two in step.
"""
from __future__ import annotations

from dataclasses import dataclass

# --------------------------------------------------------------------------- /perception
PERCEPTION_SCENE = "/perception/scene"  # the newest frame's ScenePlan
PERCEPTION_FRAMES = "/perception/frames"  # frames processed in this attempt
PERCEPTION_SKIPPED = "/perception/skipped_xy_m"  # objects skipped: their (x, y) in the base frame

# --------------------------------------------------------------------------- /grasp
GRASP_CONFIRMED = "/grasp/confirmed"  # the ScenePlan whose best grasp came back N times
GRASP_INDEX = "/grasp/index"  # which of confirmed.robot_candidates is being tried
GRASP_CURRENT = "/grasp/current"  # that candidate (RobotGrasp)
GRASP_PROBABILITY = "/grasp/probability"  # the stability model's P(success) for it

# --------------------------------------------------------------------------- /motion
MOTION_PICK = "/motion/pick"  # the PickPlan of the current grasp
MOTION_IK_TRIES = "/motion/ik_tries"  # PlanApproach calls for the current grasp

# --------------------------------------------------------------------------- /gripper
GRIPPER_CONTACT = "/gripper/contact"  # both pads above the threshold at the last check
GRIPPER_PAD_FORCES = "/gripper/pad_forces_n"  # (pad 0, pad 1) at the last check
GRIPPER_CLOSE_ATTEMPTS = "/gripper/close_attempts"  # closes in this attempt

# --------------------------------------------------------------------------- /cell
CELL_FAULT = "/cell/fault"  # latched driver fault (None: healthy), cleared after the recovery
CELL_STOP = "/cell/stop_requested"  # an external stop (Ctrl-C, an operator)

# --------------------------------------------------------------------------- /outcome
OUTCOME_RESULT = "/outcome/result"  # "success" | "failure" | None while undecided
OUTCOME_CAUSE = "/outcome/cause"  # bt_grasp.records.FAILURE_CAUSES entry of the last failure
OUTCOME_REASON = "/outcome/reason"  # the same for a person
OUTCOME_STARTED = "/outcome/started_s"  # cell-clock time the attempt began
OUTCOME_RECORD = "/outcome/record"  # the AttemptRecord of the finished attempt


@dataclass(frozen=True)
class KeyInfo:
    name: str
    type: str
    writers: tuple[str, ...]
    readers: tuple[str, ...]
    meaning: str


KEYS: tuple[KeyInfo, ...] = (
    KeyInfo(PERCEPTION_SCENE, "ScenePlan | None", ("Perceive",), ("ConsistencyCheck",),
            "the newest frame's perception and grasp plan"),
    KeyInfo(PERCEPTION_FRAMES, "int", ("Perceive", "StartAttempt"), ("Perceive",),
            "frames processed in this attempt"),
    KeyInfo(PERCEPTION_SKIPPED, "tuple[tuple[float, float], ...]", ("SkipObject", "AdvanceConveyor", "StartAttempt"),
            ("Perceive", "AdvanceConveyor"), "base-frame (x, y) of skipped objects; Perceive ignores them"),
    KeyInfo(GRASP_CONFIRMED, "ScenePlan", ("ConsistencyCheck",),
            ("NextBestGrasp", "SkipObject"), "the plan whose best grasp came back N times"),
    KeyInfo(GRASP_INDEX, "int", ("ConsistencyCheck", "NextBestGrasp"), ("NextBestGrasp",),
            "index of the current candidate in confirmed.robot_candidates"),
    KeyInfo(GRASP_CURRENT, "RobotGrasp", ("ConsistencyCheck", "NextBestGrasp"),
            ("StabilityGate", "PlanApproach", "MoveVertical", "RecordOutcome"),
            "the grasp being tried, base frame"),
    KeyInfo(GRASP_PROBABILITY, "float", ("StabilityGate",), ("RecordOutcome",),
            "the stability model's success probability for the current grasp"),
    KeyInfo(MOTION_PICK, "PickPlan", ("PlanApproach",), ("Move", "MoveVertical", "RecordOutcome"),
            "approach / descend / lift trajectories of the current grasp"),
    KeyInfo(MOTION_IK_TRIES, "int", ("PlanApproach", "StartAttempt"), ("PlanApproach",),
            "IK plans tried in this attempt"),
    KeyInfo(GRIPPER_CONTACT, "bool", ("TactileCheck", "Lift", "Place"), ("RecordOutcome",),
            "both pads above contact_threshold_n at the last check"),
    KeyInfo(GRIPPER_PAD_FORCES, "tuple[float, float]", ("TactileCheck", "Lift", "Place"), (),
            "the pads' total forces (N) at the last check"),
    KeyInfo(GRIPPER_CLOSE_ATTEMPTS, "int", ("CloseGripper", "StartAttempt"), ("CloseGripper",),
            "closes commanded in this attempt"),
    KeyInfo(CELL_FAULT, "str | None", ("SafetyGuard", "ClearFault"), ("SafetyGuard", "MarkFailure"),
            "a latched driver fault; the guard fails while it is set"),
    KeyInfo(CELL_STOP, "bool", ("runner",), ("SafetyGuard", "NotStopped"),
            "an external stop was requested"),
    KeyInfo(OUTCOME_RESULT, "str | None", ("MarkSuccess", "MarkFailure", "StartAttempt"),
            ("RecordOutcome", "runner"), "\"success\" or \"failure\" once the attempt is decided"),
    KeyInfo(OUTCOME_CAUSE, "str", ("Perceive", "ConsistencyCheck", "StabilityGate", "PlanApproach",
                                   "Move", "TactileCheck", "Lift", "Place", "MarkFailure", "StartAttempt"),
            ("RetryOnLostObject", "MarkFailure", "RecordOutcome"),
            "failure cause of the last failed step (records.FAILURE_CAUSES)"),
    KeyInfo(OUTCOME_REASON, "str", ("the same as /outcome/cause",), ("MarkFailure", "RecordOutcome", "runner"),
            "the last failure's reason, for a person"),
    KeyInfo(OUTCOME_STARTED, "float", ("StartAttempt",), ("RecordOutcome", "runner"),
            "cell-clock time (s) the attempt began"),
    KeyInfo(OUTCOME_RECORD, "AttemptRecord", ("RecordOutcome",), ("runner",),
            "the finished attempt's record"),
)

ALL_KEYS: tuple[str, ...] = tuple(k.name for k in KEYS)


def markdown_table() -> str:
    """docs/blackboard.md's table, generated from :data:`KEYS`."""
    lines = ["| key | type | writers | readers | meaning |", "|---|---|---|---|---|"]
    for k in KEYS:
        lines.append(f"| `{k.name}` | `{k.type}` | {', '.join(k.writers)} | "
                     f"{', '.join(k.readers) or '-'} | {k.meaning} |")
    return "\n".join(lines)
