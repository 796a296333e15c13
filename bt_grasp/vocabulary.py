"""The project's vocabularies, each defined once: planners, attempt outcomes and their causes,
the simulated cell's faults.

Every module that checks or lists one of these imports it from here (the records, the
behaviours, the experiment, the command line), so a new entry is added in one place.
"""

from __future__ import annotations

# --------------------------------------------------------------------------- grasp planners
METHOD_NOVEL = "novel"  # the project's planner: the physical choice (docs/planner.md), the default
METHOD_THESIS = (
    "thesis"  # the thesis's scored-pair search, feasible pairs only (docs/method.md#optimal-grasp)
)
METHOD_BASELINE = "baseline"  # the previous work's centroid planner (docs/method.md#the-baseline-method)
METHODS = (METHOD_NOVEL, METHOD_THESIS, METHOD_BASELINE)

# --------------------------------------------------------------------------- attempt outcomes
RESULT_SUCCESS = "success"
RESULT_FAILURE = "failure"
OUTCOMES = (RESULT_SUCCESS, RESULT_FAILURE)

# Why an attempt failed: what happened, as the tree's evidence shows it (docs/outcomes.md).
CAUSE_IK = "ik"  # no reachable pose or path for the grasp
CAUSE_GRIPPER = "gripper"  # the fingers did not close, closed on nothing, or the gripper faulted
CAUSE_SENSOR = "sensor"  # the taxels contradict the fingers (silent on a held object, or pressed on nothing)
CAUSE_GATE = "gate"  # the stability model refused every grasp
CAUSE_SLIP = "slip"  # the object fell out of the fingers over the belt (it can be picked again) or the bin
CAUSE_DROPPED = "dropped"  # the object left the fingers away from the belt and the bin: lost
CAUSE_ARM_FAULT = "arm_fault"  # the arm faulted, or a motion did not finish in time
CAUSE_CONVEYOR = "conveyor"  # the belt did not advance
CAUSE_PERCEPTION = "perception"  # no frame, no object or no feasible grasp
FAILURE_CAUSES = (
    CAUSE_IK,
    CAUSE_GRIPPER,
    CAUSE_SENSOR,
    CAUSE_GATE,
    CAUSE_SLIP,
    CAUSE_DROPPED,
    CAUSE_ARM_FAULT,
    CAUSE_CONVEYOR,
    CAUSE_PERCEPTION,
)
# Causes that records written by earlier versions carry and that are still read (never written):
# "other" was every driver fault and timeout before the causes above named them.
CAUSE_OTHER = "other"
LEGACY_CAUSES = (CAUSE_OTHER,)
RECORDED_CAUSES = FAILURE_CAUSES + LEGACY_CAUSES

# Failures that say nothing about the grasp pose, kept out of the stability model's training
# data: a gate refusal was never tried, a perception failure had no grasp, and a sensor, arm,
# belt or (in old records) unnamed driver fault would have struck whatever the grasp.
NON_GRASP_CAUSES = (CAUSE_GATE, CAUSE_PERCEPTION, CAUSE_SENSOR, CAUSE_ARM_FAULT, CAUSE_CONVEYOR, CAUSE_OTHER)

# --------------------------------------------------------------------------- injected faults
# The simulated cell's faults, each a probability per opportunity ([faults] or --faults);
# drivers/sim/faults.py says where each one is drawn.
FAULT_NAMES = ("gripper_no_close", "taxel_dropout", "camera_drop", "arm_reflex", "slip")
