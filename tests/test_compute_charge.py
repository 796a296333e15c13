"""The software's compute charged to the simulated cell's clock ([sim] compute_charge): the
config key and its profiles, what one tick costs of the cell's time (trees/pacing.py) on the
real SimCell, the simulator's own work left out, commands reaching the cell after the compute
before them, and what a session's summary and `bt-grasp run` say of it."""

from __future__ import annotations

import dataclasses
import os
import time

import py_trees
import pytest
from py_trees.common import Status

os.environ.setdefault("MUJOCO_GL", "osmesa")

from bt_grasp.cli.run import format_compute  # noqa: E402
from bt_grasp.config import CellConfig, SimConfig, config_from_dict, load_config  # noqa: E402
from bt_grasp.config.profile import (  # noqa: E402
    EFFECT_CHOICES,
    EFFECT_KEYS,
    EFFECT_RANGES,
    command_profile,
)
from bt_grasp.drivers.sim.cell import SimCell  # noqa: E402
from bt_grasp.drivers.testing import ManualClock  # noqa: E402
from bt_grasp.errors import ConfigError  # noqa: E402
from bt_grasp.trees.pacing import CHARGE_WALL, TickPacer, pacer_for  # noqa: E402
from bt_grasp.trees.runner import RunSummary, run_session  # noqa: E402

pytestmark = pytest.mark.usefixtures("clean_blackboard")

WORK_S = 0.05  # the deliberate work of one tick, wall seconds
PERIOD_S = CellConfig().tree.tick_period_s


def _cell(charge: str, seed: int = 0) -> SimCell:
    cell = SimCell(CellConfig().with_section("sim", compute_charge=charge), seed=seed)
    cell.connect()
    return cell


@pytest.fixture
def measured():
    cell = _cell("measured")
    yield cell
    cell.disconnect()


@pytest.fixture
def off():
    cell = _cell("off")
    yield cell
    cell.disconnect()


def _busy(seconds: float) -> None:
    """Work the CPU for ``seconds`` of wall time (what planning a pick does)."""
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


class Think(py_trees.behaviour.Behaviour):
    """A stand-in for a behaviour that computes: works for ``work_s``, then calls ``then()``
    (a command to the cell, say), and stays RUNNING. A test tool: real behaviours never
    block in update()."""

    def __init__(self, work_s: float, then=lambda: None) -> None:
        super().__init__("Think")
        self.work_s = work_s
        self.then = then
        self.results: list = []

    def update(self) -> Status:
        _busy(self.work_s)
        self.results.append(self.then())
        return Status.RUNNING


def _tree(behaviour: py_trees.behaviour.Behaviour) -> py_trees.trees.BehaviourTree:
    tree = py_trees.trees.BehaviourTree(behaviour)
    tree.setup()
    return tree


# --------------------------------------------------------------------------- the config
def test_the_realistic_profile_charges_compute_and_the_ideal_does_not():
    assert SimConfig(profile="realistic").effects.compute_charge == "measured"
    assert SimConfig(profile="ideal").effects.compute_charge == "off"
    assert SimConfig().effects.compute_charge == "off"  # no profile: the tests' exact cell
    # The key given wins over the profile, either way.
    assert SimConfig(profile="realistic", compute_charge="off").effects.compute_charge == "off"
    assert SimConfig(compute_charge="measured").effects.compute_charge == "measured"
    # `bt-grasp run`'s default profile charges; its --profile ideal does not.
    assert command_profile(CellConfig(), None).sim.effects.compute_charge == "measured"
    assert command_profile(CellConfig(), "ideal").sim.effects.compute_charge == "off"
    assert SimCell(CellConfig().with_section("sim", profile="realistic")).compute_charge == "measured"


def test_a_bad_compute_charge_is_refused_naming_the_key(tmp_path):
    with pytest.raises(
        ConfigError, match=r"^sim\.compute_charge: must be one of measured, off, got 'sometimes'$"
    ):
        config_from_dict({"sim": {"compute_charge": "sometimes"}})
    with pytest.raises(ConfigError, match=r"^sim\.compute_charge: must be a string, got 1$"):
        config_from_dict({"sim": {"compute_charge": 1}})
    with pytest.raises(ConfigError, match=r"^sim\.compute_charge: must be one of"):
        CellConfig().with_section("sim", compute_charge="Measured")
    f = tmp_path / "cell.toml"
    f.write_text('[sim]\nprofile = "realistic"\ncompute_charge = "off"\n')
    assert load_config(f).sim.effects.compute_charge == "off"


def test_every_effect_key_is_validated_as_a_number_or_a_word():
    assert set(EFFECT_RANGES) | set(EFFECT_CHOICES) == set(EFFECT_KEYS)
    assert not set(EFFECT_RANGES) & set(EFFECT_CHOICES)


# --------------------------------------------------------------------------- the pacer alone
class _Tree:
    """Just what the pacer calls: ``tick()``, which works ``work_s``."""

    def __init__(self, work_s: float) -> None:
        self.work_s = work_s

    def tick(self) -> None:
        _busy(self.work_s)


def test_measured_a_tick_costs_the_longer_of_its_compute_and_the_period():
    clock = ManualClock()
    pacer = TickPacer(clock, PERIOD_S, "measured")
    pacer.tick(_Tree(WORK_S))
    pacer.wait(running=True)
    (long_tick,) = clock.called("sleep")
    assert long_tick[0] >= WORK_S and long_tick[0] == pytest.approx(pacer.charged_s, abs=1e-12)
    pacer.tick(_Tree(0.0))  # a tick shorter than the period: the period
    pacer.wait(running=True)
    assert clock.called("sleep")[-1] == (PERIOD_S,)
    charged = pacer.charged_s
    pacer.tick(_Tree(WORK_S))  # the last tick of an attempt: its compute, no period after it
    pacer.wait(running=False)
    last = clock.called("sleep")[-1][0]
    assert last >= WORK_S and last == pytest.approx(pacer.charged_s - charged, abs=1e-12)


@pytest.mark.parametrize("charge", ["off", CHARGE_WALL])
def test_uncharged_a_tick_costs_exactly_the_period_whatever_it_computes(charge):
    clock = ManualClock()
    pacer = TickPacer(clock, PERIOD_S, charge)
    pacer.tick(_Tree(WORK_S))
    pacer.wait(running=True)
    pacer.tick(_Tree(WORK_S))
    pacer.wait(running=False)  # nothing after an attempt's last tick, as the runner always did
    assert clock.called("sleep") == [(PERIOD_S,)] and pacer.charged_s == 0.0


class _ComputingTree:
    """A tree whose tick takes ``compute_s`` of a clock that runs by itself (the wall clock)."""

    def __init__(self, clock: ManualClock, compute_s: float) -> None:
        self.clock, self.compute_s = clock, compute_s

    def tick(self) -> None:
        self.clock.advance(self.compute_s)


def test_on_the_wall_clock_a_tick_sleeps_only_the_rest_of_its_period():
    # The real cell's loop runs at its rate: a tick that computed 30% of the period sleeps
    # the other 70%; one that computed longer than the period does not sleep at all.
    clock = ManualClock()
    pacer = TickPacer(clock, PERIOD_S, CHARGE_WALL)
    pacer.tick(_ComputingTree(clock, 0.3 * PERIOD_S))
    pacer.wait(running=True)
    assert clock.called("sleep") == [(pytest.approx(0.7 * PERIOD_S),)]
    assert clock.now_s() == pytest.approx(PERIOD_S)
    pacer.tick(_ComputingTree(clock, 1.5 * PERIOD_S))
    pacer.wait(running=True)
    assert len(clock.called("sleep")) == 1 and clock.now_s() == pytest.approx(2.5 * PERIOD_S)
    pacer.tick(_ComputingTree(clock, 0.1 * PERIOD_S))
    pacer.wait(running=False)  # nothing after an attempt's last tick
    assert len(clock.called("sleep")) == 1 and pacer.charged_s == 0.0


def test_a_cell_without_a_simulator_charges_nothing_its_clock_runs_by_itself():
    # The real cell's wall clock already ran while the software computed: nothing on top.
    pacer = pacer_for(ManualClock(), PERIOD_S, None)
    assert pacer.charge == CHARGE_WALL and not pacer.measured


# --------------------------------------------------------------------------- on the SimCell
def test_measured_the_world_runs_while_the_software_thinks(measured):
    cell = measured
    cell.conveyor.advance(0.2)  # the belt moves at sim.belt_speed_m_s meanwhile
    pacer = pacer_for(cell.clock, PERIOD_S, cell)
    t0, belt0 = cell.clock.now_s(), cell.conveyor.position_m
    pacer.tick(_tree(Think(WORK_S)))
    pacer.wait(running=True)
    dt = cell.clock.now_s() - t0
    step = cell.cfg.sim.timestep_s
    # Whole timesteps, the remainder carried over: within one step of what was charged.
    assert pacer.charged_s >= WORK_S
    assert dt >= WORK_S - step and dt == pytest.approx(max(PERIOD_S, pacer.charged_s), abs=step)
    assert cell.world.time_s() == cell.clock.now_s()
    moved = cell.conveyor.position_m - belt0
    assert moved == pytest.approx(cell.cfg.sim.belt_speed_m_s * dt, rel=1e-6)


def test_off_a_tick_costs_exactly_one_period_bit_for_bit(off):
    ideal = SimCell(CellConfig(), seed=0)  # the ideal profile, ticked as the runner always did
    ideal.connect()
    try:
        for cell in (off, ideal):
            cell.spawn([("tennis_ball", 3)], seed=0)
            cell.conveyor.advance(0.2)
        pacer = pacer_for(off.clock, PERIOD_S, off)
        tree = _tree(Think(0.02))
        t0 = off.clock.now_s()
        for _ in range(5):
            pacer.tick(tree)
            pacer.wait(running=True)
            ideal.clock.sleep(PERIOD_S)
        assert pacer.charged_s == 0.0
        assert off.clock.now_s() - t0 == pytest.approx(5 * PERIOD_S, abs=1e-12)
        assert off.clock.now_s() == ideal.clock.now_s()
        assert (off.data.qpos == ideal.data.qpos).all() and (off.data.qvel == ideal.data.qvel).all()
    finally:
        ideal.disconnect()


@pytest.mark.parametrize("charge", ["measured", "off"])
def test_a_frame_grabbed_after_the_work_is_exposed_after_it_only_when_measured(charge, request):
    cell = request.getfixturevalue(charge)
    pacer = pacer_for(cell.clock, PERIOD_S, cell)
    think = Think(WORK_S, then=cell.camera.grab)
    t0 = cell.clock.now_s()
    pacer.tick(_tree(think))
    (frame,) = think.results
    frame_period = 1.0 / cell.cfg.sim.camera_fps
    if charge == "measured":  # the command waited for the compute before it
        assert frame.stamp_s >= t0 + WORK_S - cell.cfg.sim.timestep_s
    else:  # the clock stood still: the next frame after the tick's start
        assert frame.stamp_s <= t0 + frame_period + cell.cfg.sim.timestep_s < t0 + WORK_S


def test_the_simulators_own_work_is_not_charged(measured):
    """Five grabs in one tick: waiting for each frame steps the physics and each is rendered,
    the simulator's work; what is charged is the behaviour's own (microseconds), far less."""
    cell = measured
    pacer = pacer_for(cell.clock, PERIOD_S, cell)
    think = Think(0.0, then=lambda: [cell.camera.grab() for _ in range(5)])
    simulated0 = cell.simulator_s()
    pacer.tick(_tree(think))
    simulated = cell.simulator_s() - simulated0
    pacer.wait(running=False)
    assert all(f is not None for f in think.results[0])
    assert simulated > 0.0 and pacer.charged_s < 0.5 * simulated


# --------------------------------------------------------------------------- a session
@pytest.fixture(scope="module")
def sessions(solvers):
    """One pick of a wood block per charge, on the real SimCell."""
    out = {}
    for charge in ("measured", "off"):
        py_trees.blackboard.Blackboard.clear()
        cell = _cell(charge)
        try:
            out[charge] = run_session(
                cell.as_cell(), cell.cfg, picks=1, seed=0, spawn=[("wood_block", 3)], solvers=solvers
            )
        finally:
            cell.disconnect()
    py_trees.blackboard.Blackboard.clear()
    return out


def test_a_session_states_its_charge_and_the_compute_it_charged(sessions):
    m, o = sessions["measured"], sessions["off"]
    assert m.succeeded == o.succeeded == 1
    assert m.compute_charge == "measured" and m.compute_s > 0.0 and m.compute_s_median == m.compute_s
    assert o.compute_charge == "off" and o.compute_s == 0.0
    doc = m.to_json()
    assert doc["compute_charge"] == "measured" and doc["compute_s"] == m.compute_s
    assert o.to_json()["compute_s"] == 0.0
    # The charged time is in the phases too: they still add up to the cycle.
    (phases,) = m.phase_s
    assert sum(phases.values()) == pytest.approx(m.cycle_s[0], abs=2 * PERIOD_S)


def test_a_summary_of_a_cell_without_a_simulator_has_no_compute_figure():
    s = RunSummary(picks=1, succeeded=1, failures={}, cycle_s_median=1.0, false_successes=None)
    assert s.compute_charge == "off" and s.compute_s == 0.0  # the default: nothing charged
    wall = dataclasses.replace(s, compute_charge=CHARGE_WALL)
    assert wall.compute_s is None and wall.compute_s_median is None
    assert wall.to_json()["compute_s"] is None


def test_the_run_prints_what_the_compute_cost_of_the_cell_clock():
    def summary(charge: str, compute: tuple[float, ...]) -> RunSummary:
        return RunSummary(
            picks=len(compute),
            succeeded=0,
            failures={},
            cycle_s_median=None,
            false_successes=0,
            compute_charge=charge,
            compute_attempt_s=compute,
        )

    measured = summary("measured", (4.0, 4.0, 4.3))
    assert format_compute(measured) == "compute charged to the cell clock: 12.3 s over 3 attempts (measured)"
    ideal = CellConfig().with_section("sim", profile="ideal").sim
    assert format_compute(summary("off", (0.0,)), ideal) == (
        "compute not charged (ideal profile: the clock stops while the software computes)"
    )
    given = SimConfig(profile="realistic", compute_charge="off")
    assert format_compute(summary("off", (0.0,)), given).startswith(
        'compute not charged (compute_charge = "off":'
    )
    assert "wall clock" in format_compute(summary(CHARGE_WALL, ()))
