"""The tree against the simulated cell's injected faults, judged by the simulation's own fault
log and ground truth (bt_grasp.bench.faults.judge; the tree never reads either).

First the run that found the dishonest outcomes, as its command line gave it; then the matrix
(each fault at 0.3 and 0.6, and all at once), kept fast: one short session a row. The long
sweep (>= 60 attempts a row) is ``python -m bt_grasp.bench faults``.
"""

from __future__ import annotations

import pytest

from bt_grasp.bench.faults import judge, rows, run_row
from bt_grasp.cli.run import parse_objects
from bt_grasp.config import CellConfig, parse_faults
from bt_grasp.vocabulary import CAUSE_DROPPED, FAILURE_CAUSES

pytestmark = pytest.mark.usefixtures("clean_blackboard")

# bt-grasp run --objects ... --picks 16 --seed 4 --faults ... : pick 7 (a soft ball squeezed out
# of the fingers as they opened at the bin, off the cell) was called a success; a wood block the
# fault recovery's open let fall beside the belt was never reported; arm faults were "other".
# Run with the motion of that time, the approach stopping above the object: the faults are
# drawn per motion and tick, so the blended approach (one motion fewer a pick) meets others,
# and the run no longer drops the wood block.
ISSUE_OBJECTS = "sponge:4,tennis_ball:3,banana:2,wood_block:4,sponge:3,tennis_ball:4,wood_block:2,soft_ball:3"
ISSUE_FAULTS = "gripper_no_close=0.3,taxel_dropout=0.3,camera_drop=0.3,arm_reflex=0.3,slip=0.3"


@pytest.fixture(scope="module")
def issue_run(solvers):
    from bt_grasp.drivers.sim.cell import SimCell
    from bt_grasp.trees.runner import run_session

    cfg = (
        CellConfig()
        .with_section("faults", **parse_faults(ISSUE_FAULTS))
        .with_section("motion", blend_approach_descent=False)
    )
    sim = SimCell(cfg, seed=4)
    sim.connect()
    try:
        summary = run_session(
            sim.as_cell(),
            cfg,
            picks=16,
            seed=4,
            spawn=parse_objects(ISSUE_OBJECTS, len(cfg.sim.area_x_ranges_m)),
            solvers=solvers,
        )
    finally:
        sim.disconnect()
    return summary


def test_the_all_faults_run_has_no_false_success(issue_run):
    verdict = judge(issue_run.records, issue_run.truths)
    # 16 picks, or fewer when every object left on the belt was skipped
    assert verdict.attempts == 16 or (
        verdict.attempts >= 12 and issue_run.stopped == "every object left on the belt was skipped"
    )
    assert issue_run.false_successes == 0 and verdict.false_successes == 0
    # every success's object is in the bin, by the simulation's ground truth
    assert all(t.landed for r, t in zip(issue_run.records, issue_run.truths) if r.succeeded)


def test_the_all_faults_run_loses_nothing_and_says_where_each_object_went(issue_run):
    # Its losses were objects a fault recovery's open let fall where the arm stopped (a wood
    # block beside the belt, never reported). Now an object still in the fingers after a fault
    # is carried on to the bin and let go there; the pick stays a failure.
    assert issue_run.lost == 0 and issue_run.unreported_losses == 0
    carried = [r for r in issue_run.records if "still in the fingers, was let go in the bin" in r.message]
    assert carried and all(not r.succeeded and r.failure_cause == "arm_fault" for r in carried)
    dropped = [r for r in issue_run.records if r.failure_cause == CAUSE_DROPPED]
    assert len(dropped) == issue_run.lost
    assert all(" m in " in r.message for r in dropped)  # base-frame position and the step


def test_the_all_faults_run_names_causes_as_they_happened(issue_run):
    verdict = judge(issue_run.records, issue_run.truths)
    assert verdict.contradictions == []
    causes = {r.failure_cause for r in issue_run.records if not r.succeeded}
    assert "other" not in causes and causes <= set(FAILURE_CAUSES) and "arm_fault" in causes
    # injected faults are labelled in the records, from the simulation's own log
    reflex = [r for r in issue_run.records if r.failure_cause == "arm_fault"]
    assert all("arm_reflex" in r.injected and "(injected)" in r.message for r in reflex)


MATRIX = [(label, faults) for label, faults in rows((0.3, 0.6)) if label != "none"]
MATRIX_BELT = "sponge:4,tennis_ball:3"


@pytest.mark.parametrize(("label", "faults"), MATRIX, ids=[label for label, _ in MATRIX])
def test_fault_matrix_row(label, faults, solvers):
    v = run_row(faults, seeds=[7], belt=parse_objects(MATRIX_BELT, 4), solvers=solvers)
    # A session stops when the fault recovery gives up (a fault in each of its tries, which at
    # arm_reflex=0.6 can end it after its first attempt); otherwise it makes two picks an object.
    assert v.attempts >= (1 if "arm_reflex" in faults else 2)
    assert v.false_successes == 0, v.contradictions
    assert v.unreported_losses == 0, v.contradictions
    assert v.contradictions == []
