"""Where an attempt's time goes: each pass of the runner's loop charged to the pick's step the
tree's tip is in; the steps add up to the cycle; the summary's rate and p95 follow from it."""

from __future__ import annotations

import math

import numpy as np
import py_trees
import pytest

from bt_grasp.config import CellConfig
from bt_grasp.trees.phases import phase_medians, phase_of
from bt_grasp.trees.runner import RunSummary

pytestmark = pytest.mark.usefixtures("clean_blackboard")


def _tree():
    grip_close = py_trees.behaviours.Running(name="Close")
    grip = py_trees.composites.Sequence("Grip", memory=True, children=[grip_close])
    pick = py_trees.composites.Sequence("Pick object", memory=True, children=[grip])
    skip_open = py_trees.behaviours.Running(name="Open")
    skip = py_trees.composites.Sequence("Skip object", memory=True, children=[skip_open])
    pick_or_skip = py_trees.composites.Selector("Pick or skip", memory=True, children=[pick, skip])
    record = py_trees.behaviours.Success(name="Record outcome")
    root = py_trees.composites.Sequence("Pick and place", memory=True, children=[pick_or_skip, record])
    return root, grip_close, skip_open, record


def test_a_behaviour_belongs_to_the_step_of_the_pick_or_the_branch_it_is_in():
    root, close, skip_open, record = _tree()
    assert phase_of(close) == "Grip"
    assert phase_of(skip_open) == "Skip object"
    assert phase_of(record) == "Record outcome"
    assert phase_of(root) == "Pick and place"
    assert phase_of(None) == "other"


def test_medians_count_an_attempt_without_the_phase_as_zero():
    m = phase_medians([{"Grip": 1.0, "Lift": 2.0}, {"Grip": 3.0}, {"Grip": 2.0, "Skip object": 9.0}])
    assert m == {"Grip": 2.0, "Lift": 0.0, "Skip object": 0.0}


def test_rate_and_p95_come_from_the_cycles():
    s = RunSummary(
        picks=4,
        succeeded=3,
        failures={},
        cycle_s_median=None,
        false_successes=0,
        cycle_s=(10.0, 12.0, 14.0, 20.0),
    )
    assert s.picks_per_hour == pytest.approx(3600 * 3 / 56, abs=0.05)
    assert s.cycle_s_p95 == pytest.approx(float(np.percentile([10, 12, 14, 20], 95)), abs=1e-3)


def test_a_simulated_pick_s_phases_add_up_to_its_cycle(solvers):
    from bt_grasp.drivers.sim.cell import SimCell
    from bt_grasp.trees.runner import run_session

    cfg = CellConfig()
    sim = SimCell(cfg, seed=0)
    sim.connect()
    try:
        s = run_session(sim.as_cell(), cfg, picks=1, seed=0, spawn=[("wood_block", 3)], solvers=solvers)
    finally:
        sim.disconnect()
    assert s.succeeded == 1
    (phases,) = s.phase_s
    # Every pass of the loop is charged once; the cycle starts inside the first tick.
    assert sum(phases.values()) == pytest.approx(s.cycle_s[0], abs=2 * cfg.tree.tick_period_s)
    for step in ("Approach", "Grip", "Lift", "Place"):
        (name,) = [n for n in phases if n.startswith(step)]
        assert phases[name] > 0.1, name  # the arm and the gripper take time in each
    # The approach ran on into the descent: the descent has nothing left to do.
    assert sum(v for n, v in phases.items() if n.startswith("Descend")) <= 2 * cfg.tree.tick_period_s
    doc = s.to_json()
    assert doc["picks_per_hour"] == pytest.approx(3600 / s.cycle_s[0], abs=0.05)
    assert set(doc["phase_s_median"]) == set(phases)
    assert not math.isnan(doc["cycle_s_p95"])


def test_after_a_success_the_next_pick_goes_from_the_bin_to_the_approach(solvers):
    # The carry confirmed the next grasp: the second attempt has no ready pose and no perception
    # of its own, and still succeeds; with tree.look_ahead off every attempt has both.
    from bt_grasp.drivers.sim.cell import SimCell
    from bt_grasp.trees.runner import run_session

    def phases_of(cfg):
        sim = SimCell(cfg, seed=0)
        sim.connect()
        try:
            spawn = [("wood_block", 3), ("sponge", 4)]
            s = run_session(sim.as_cell(), cfg, picks=2, seed=0, spawn=spawn, solvers=solvers)
        finally:
            sim.disconnect()
        assert s.succeeded == 2 and not s.false_successes
        return s.phase_s

    # (The session starts at the ready pose: the first attempt only perceives.)
    first, second = phases_of(CellConfig())
    ready = "Ready pose unless a grasp was seen ahead"
    assert first["Acquire grasp"] > 0.1
    assert second.get(ready, 0.0) < 0.05 and second.get("Acquire grasp", 0.0) < 0.05
    _, second_without = phases_of(CellConfig().with_section("tree", look_ahead=False))
    assert second_without["Ready pose (<= 15 s)"] > 0.5 and second_without["Acquire grasp"] > 0.1
    assert sum(second.values()) < sum(second_without.values()) - 0.5
