"""The pick-and-place tree's recovery branches, driven by scripted faults on mocked drivers.

The mocks share a ManualClock that the loop advances by tree.tick_period_s per tick, so every
motion, timeout and close happens in cell time. The IK, the trajectories, the perception and
the grasp planner are the real ones.
"""

from __future__ import annotations

import math

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from bt_grasp.behaviours import keys
from bt_grasp.behaviours.testing import belt_frame
from bt_grasp.config import CellConfig
from bt_grasp.drivers.protocols import Cell
from bt_grasp.drivers.testing import ManualClock, MockArm, MockCamera, MockConveyor, MockGripper, mock_cell
from bt_grasp.kinematics import IKResult, wrap_angle
from bt_grasp.trees.pick_and_place import create_root
from bt_grasp.trees.runner import run_session
from bt_grasp.trees.services import planning_services
from bt_grasp.vocabulary import METHOD_NOVEL, METHOD_THESIS

BB = py_trees.blackboard.Blackboard
# Few frames for the consistency check: the counter itself is tested in test_consistency.py.
CFG = CellConfig().with_section("consistency", required_count=3, max_frames=10)
BOX = ("box", (900, 1010), (60, 40), 20.0)  # x -0.07 m, y 0.44 m: well inside the reach
# The same box turned: its grasp yaw is -0.55 rad, whose twin (+2.59 rad) the wrist also reaches
# (the twin of +0.55 rad is beyond joint 7's limit).
TURNED_BOX = ("box", (900, 1010), (60, 40), -20.0)
MAX_TICKS = 20000


class FixedModel:
    def __init__(self, p: float) -> None:
        self.p = p

    def predict_proba_success(self, x_m: float, y_m: float, oz_rad: float) -> float:
        return self.p


class RefusingSolver:
    """A real IKSolver that cannot solve some yaws (as if a wrist limit were in the way), or
    any at all: an injected fake, not a patch."""

    def __init__(self, real, refuse=lambda yaw: True) -> None:
        self.real = real
        self.refuse = refuse
        self.calls = 0

    def __getattr__(self, name):
        return getattr(self.real, name)

    def solve(self, x_m, y_m, z_m, yaw_rad, q_seed, try_equivalent_yaw=True, rng_seed=None):
        self.calls += 1
        yaws = [yaw_rad] + ([wrap_angle(yaw_rad + math.pi)] if try_equivalent_yaw else [])
        for yaw in yaws:
            if not self.refuse(yaw):
                return self.real.solve(
                    x_m, y_m, z_m, yaw, q_seed, try_equivalent_yaw=False, rng_seed=rng_seed
                )
        return IKResult(
            ok=False,
            q_rad=np.asarray(q_seed, dtype=float),
            reason="no_convergence",
            position_error_m=0.01,
            yaw_error_rad=0.0,
            iterations=0,
            yaw_used_rad=yaw_rad,
        )


pytestmark = pytest.mark.usefixtures("clean_blackboard")


def cell_with(gripper_script=(), arm=None, frames=None):
    clock = ManualClock()
    img = belt_frame(CFG, [BOX])
    camera = MockCamera(frames if frames is not None else [img], clock=clock, repeat_last=True)
    gripper = MockGripper(clock=clock)
    gripper.contact_script(list(gripper_script))
    arm = arm if arm is not None else MockArm(clock=clock)
    arm.clock = clock
    return mock_cell(
        camera=camera, arm=arm, gripper=gripper, clock=clock, conveyor=MockConveyor(polls_to_finish=3)
    )


def node(root, name):
    return next(n for n in root.iterate() if n.name == name)


def drive(cell, solvers, model=FixedModel(0.9), cfg=CFG, hook=None, method=METHOD_NOVEL):
    """Tick one attempt to its end; returns the root, its status and the records."""
    records = []
    root = create_root(cfg)
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(cell=cell, model=model, on_attempt=records.append, **planning_services(cfg, method), **solvers)
    seen: dict[str, set] = {}
    for _ in range(MAX_TICKS):
        tree.tick()
        for n in root.iterate():
            seen.setdefault(n.name, set()).add(n.status)
        if hook is not None:
            hook(root, cell)
        if root.status in (Status.SUCCESS, Status.FAILURE):
            return root, records, seen
        cell.clock.sleep(cfg.tree.tick_period_s)
    raise AssertionError("the attempt did not end")


def test_the_normal_path_picks_and_places(solvers):
    cell = cell_with([True])
    root, records, seen = drive(cell, solvers)
    assert root.status == Status.SUCCESS
    assert [r.outcome for r in records] == ["success"]
    # open, pre-shape to the grasp's planned opening, grip, release at the bin
    assert cell.gripper.call_names() == ["open", "open", "close", "open"]
    width = BB.storage[keys.GRASP_CURRENT].opening_m
    assert cell.gripper.called("open")[1] == (pytest.approx(width),)
    # approach run on into the descent, lift, to the bin
    plan = BB.storage[keys.MOTION_PICK]
    assert cell.arm.trajectories[:2] == [plan.approach_descend, plan.lift]
    assert len(cell.arm.trajectories) == 3
    assert node(root, "Descend").feedback_message.startswith("at the grasp height")
    assert Status.SUCCESS not in seen["Skip and say why"]


def test_ik_fails_at_the_grasp_yaw_then_the_equivalent_yaw_works(solvers):
    yaw_seen = {}

    def refuse_first_yaw(yaw):
        first = yaw_seen.setdefault("first", yaw)
        return abs(wrap_angle(yaw - first)) < 1e-9

    direct = RefusingSolver(solvers["solver_direct"], refuse_first_yaw)
    cell = cell_with([True], frames=[belt_frame(CFG, [TURNED_BOX])])
    # The thesis's planner closes across the box's short side at -31 deg, where both yaws reach.
    root, records, _ = drive(cell, {**solvers, "solver_direct": direct}, method=METHOD_THESIS)
    assert records[0].outcome == "success"
    plan = BB.storage[keys.MOTION_PICK]
    assert abs(wrap_angle(plan.yaw_used_rad - yaw_seen["first"] - math.pi)) < 1e-9
    assert "yaw used" in node(root, "Plan approach").feedback_message


def test_ik_fails_from_the_current_seed_then_the_restarts_branch_plans_it(solvers):
    direct = RefusingSolver(solvers["solver_direct"])  # refuses everything
    cell = cell_with([True])
    root, records, seen = drive(cell, {**solvers, "solver_direct": direct})
    assert records[0].outcome == "success"
    assert Status.FAILURE in seen["Best grasp"]
    assert Status.SUCCESS in seen["Other IK seeds"]
    assert BB.storage[keys.MOTION_IK_TRIES] == 2


def test_unreachable_everywhere_skips_the_object_and_says_why(solvers):
    never = RefusingSolver(solvers["solver_direct"])
    cell = cell_with()
    root, records, seen = drive(cell, {"solver": never, "solver_direct": never})
    assert root.status == Status.SUCCESS  # the attempt ended, decided...
    assert (records[0].outcome, records[0].failure_cause) == ("failure", "ik")  # ...as a failure
    assert cell.conveyor.called("advance") == [(CFG.tree.conveyor_advance_m,)]
    skip = node(root, "Skip and say why")
    assert skip.feedback_message.startswith("skipping the object at (") and "(ik)" in skip.feedback_message
    assert len(BB.storage[keys.PERCEPTION_SKIPPED]) == 1
    assert cell.arm.trajectories == []  # nothing moved


def test_gate_failure_tries_next_best_then_conveyor_then_skips(solvers):
    cell = cell_with()
    root, records, seen = drive(cell, solvers, model=FixedModel(0.2))
    assert (records[0].outcome, records[0].failure_cause) == ("failure", "gate")
    assert records[0].predicted_probability == 0.2
    assert Status.FAILURE in seen["Next-best grasp (<= 4)"]
    assert cell.conveyor.called("advance") == [(CFG.tree.conveyor_advance_m,)]
    assert "P(success) 0.20 < 0.50" in BB.storage[keys.OUTCOME_REASON]
    assert cell.arm.trajectories == []


def test_gripper_fails_once_then_the_re_close_holds(solvers):
    cell = cell_with([False, True])
    root, records, seen = drive(cell, solvers)
    assert records[0].outcome == "success"
    assert BB.storage[keys.GRIPPER_CLOSE_ATTEMPTS] == 2
    assert cell.gripper.call_names() == ["open", "open", "close", "open", "close", "open"]
    assert Status.SUCCESS in seen["Re-close (<= 2)"]
    # back off and re-descend: two more vertical motions than the normal path
    assert len(cell.arm.trajectories) == 5


def test_gripper_fails_every_time_then_gives_up_without_claiming_success(solvers):
    n = CFG.gripper.max_close_retries + 1
    cell = cell_with(["no_close"] * n)
    root, records, seen = drive(cell, solvers)
    assert (records[0].outcome, records[0].failure_cause) == ("failure", "gripper")
    assert BB.storage[keys.OUTCOME_RESULT] == "failure"
    assert BB.storage[keys.GRIPPER_CLOSE_ATTEMPTS] == n
    assert Status.SUCCESS not in seen["Mark success"] and Status.INVALID in seen["Lift"]
    assert f"no grasp after {n} close(s)" in BB.storage[keys.OUTCOME_REASON]
    assert "the fingers did not close" in records[0].message  # what the last check saw
    # A gripper give-up may not recur: the object stays for the next attempt (budget 2).
    assert BB.storage[keys.PERCEPTION_SKIPPED] == () and len(BB.storage[keys.PERCEPTION_FAILED]) == 1
    assert np.allclose(cell.arm.state().q_rad, CFG.motion.home_q_rad, atol=1e-6)  # retreated


def test_arm_faults_mid_motion_then_the_tree_recovers_to_the_safe_pose(solvers):
    clock = ManualClock()
    arm = MockArm(clock=clock)
    arm.fail_next("reflex: cartesian_reflex", after_polls=20)  # during the approach
    cell = cell_with([True], arm=arm)
    root, records, seen = drive(cell, solvers)
    assert (records[0].outcome, records[0].failure_cause) == ("failure", "arm_fault")
    assert "reflex: cartesian_reflex" in BB.storage[keys.OUTCOME_REASON]
    names = arm.call_names()
    assert names.index("stop") < names.index("recover")
    assert BB.storage[keys.CELL_FAULT] is None  # cleared after the retreat
    assert np.allclose(arm.state().q_rad, CFG.motion.home_q_rad, atol=1e-6)
    assert Status.SUCCESS in seen["Arm fault recovery"]
    # and the next attempt picks the object
    BB.storage.pop(keys.CELL_FAULT)
    root2, records2, _ = drive(cell, solvers)
    assert records2[0].outcome == "success"


def _fault_while(name: str, faults: int = 1, after_ticks: int = 5):
    """A hook that strikes the arm with a reflex ``after_ticks`` ticks into the run of the node
    ``name``, for the first ``faults`` runs of it (one a run)."""
    state = {"ticks": 0, "faults": 0, "struck": False}

    def hook(root, cell):
        running = node(root, name).status == Status.RUNNING
        if not running:
            state["ticks"], state["struck"] = 0, False
            return
        state["ticks"] += 1
        if state["faults"] < faults and not state["struck"] and state["ticks"] == after_ticks:
            cell.arm.inject_fault("reflex: cartesian_reflex")
            state["faults"] += 1
            state["struck"] = True

    return hook, state


def _opens_where(cell, solver):
    """Log the TCP's (x, y) at every gripper open (base frame)."""
    where = []
    real_open = cell.gripper.open

    def open_(*args, **kwargs):
        p, _ = solver.fk(cell.arm.state().q_rad)
        where.append((float(p[0]), float(p[1])))
        return real_open(*args, **kwargs)

    cell.gripper.open = open_
    return where


def _over_bin(xy) -> bool:
    bx, by, _ = CFG.tree.place_position_m
    return abs(xy[0] - bx) <= 2 * CFG.tree.place_spread_m and abs(xy[1] - by) <= 2 * CFG.tree.place_spread_m


def test_an_arm_fault_during_the_carry_takes_the_held_object_on_to_the_bin(solvers):
    cell = cell_with([True])
    hook, state = _fault_while("Place")
    opens = _opens_where(cell, solvers["solver"])
    root, records, seen = drive(cell, solvers, hook=hook)
    assert state["faults"] == 1
    # A failure (a fault struck the pick), but nothing lost: the fingers did not open where the
    # arm stopped between the belt and the bin, they opened over the bin.
    assert (records[0].outcome, records[0].failure_cause) == ("failure", "arm_fault")
    assert "the object, still in the fingers, was let go in the bin" in records[0].message
    assert BB.storage[keys.OUTCOME_LOST] == "" and BB.storage[keys.MOTION_IN_BIN] is True
    assert Status.SUCCESS in seen["Carry on to the bin"] and Status.SUCCESS not in seen["Mark success"]
    names = cell.arm.call_names()
    assert names.index("inject_fault") < names.index("stop") < names.index("recover")
    # The opens: the ready pose's and the pre-shape's (both at the ready pose), then the bin's.
    assert len(opens) == 3 and _over_bin(opens[-1]), opens
    assert not any(_over_bin(xy) for xy in opens[:-1])
    assert np.allclose(cell.arm.state().q_rad, CFG.motion.home_q_rad, atol=1e-6)


def test_a_fault_again_on_the_way_to_the_bin_recovers_and_carries_on(solvers):
    cell = cell_with([True])
    first, _ = _fault_while("Place")
    again, state = _fault_while("Carry on to the bin", after_ticks=3)
    opens = _opens_where(cell, solvers["solver"])

    def hook(root, cell):
        first(root, cell)
        again(root, cell)

    root, records, seen = drive(cell, solvers, hook=hook)
    assert state["faults"] == 1
    assert cell.arm.call_names().count("recover") == 2
    # The second fault failed the carry, not into the fallback's open where the arm stopped:
    # the recovery began again and the object went into the bin.
    assert Status.FAILURE in seen["Carry on to the bin"] and Status.SUCCESS in seen["Carry on to the bin"]
    assert Status.FAILURE in seen["Arm not faulted?"]
    assert len(opens) == 3 and _over_bin(opens[-1]), opens  # the ready pose's, the pre-shape's, the bin's
    assert "let go in the bin" in records[0].message and BB.storage[keys.OUTCOME_LOST] == ""


def test_after_an_arm_fault_with_nothing_in_the_fingers_they_open_where_the_arm_stopped(solvers):
    cell = cell_with([True])
    hook, _ = _fault_while("Place")

    def slip_then_fault(root, c):
        if node(root, "Place").status == Status.RUNNING and c.gripper.state().width_m > 0.0:
            # The object slipped out as the fault struck: silent pads, closed fingers.
            hook(root, c)
            if c.arm.state().fault:
                c.gripper.set_state(width_m=0.0, taxels_n=0.0)

    root, records, seen = drive(cell, solvers, hook=slip_then_fault)
    assert records[0].outcome == "failure"
    assert Status.FAILURE in seen["Still holding?"] and Status.SUCCESS in seen["Or open here"]
    assert "let go in the bin" not in records[0].message


class BinOutOfReach:
    """A real IKSolver that, once ``shut`` is set, cannot solve at the bin (as if something
    stood in the way there): an injected fake, not a patch."""

    def __init__(self, real) -> None:
        self.real = real
        self.shut = False

    def __getattr__(self, name):
        return getattr(self.real, name)

    def solve(self, x_m, y_m, z_m, yaw_rad, q_seed, **kwargs):
        if self.shut and _over_bin((x_m, y_m)):
            return IKResult(False, np.asarray(q_seed, dtype=float), "no_convergence", 0.01, 0.0, 0, yaw_rad)
        return self.real.solve(x_m, y_m, z_m, yaw_rad, q_seed, **kwargs)


def test_when_the_bin_is_out_of_reach_after_a_fault_the_open_where_the_arm_stopped_is_a_loss(solvers):
    # Half-way to the bin (1.2 s into a carry of about 2.9 s), over neither the belt nor the bin.
    cell = cell_with([True])
    solver = BinOutOfReach(solvers["solver"])
    fault, state = _fault_while("Place", after_ticks=120)

    def hook(root, c):
        fault(root, c)
        solver.shut = solver.shut or state["faults"] > 0

    opens = _opens_where(cell, solvers["solver"])
    root, records, seen = drive(cell, {**solvers, "solver": solver}, hook=hook)
    assert Status.FAILURE in seen["Carry it to the bin"] and Status.SUCCESS in seen["Or open here"]
    assert (records[0].outcome, records[0].failure_cause) == ("failure", "dropped")
    x, y = opens[-1]
    assert not _over_bin((x, y))
    assert "the fingers opened on the object away from the belt" in records[0].message
    assert f"({x:.3f}, {y:.3f}" in records[0].message  # where, in the base frame


def test_object_lost_during_lift_stops_and_re_perceives(solvers):
    cell = cell_with([True, True])
    dropped = []

    def drop_during_lift(root, cell):
        if not dropped and node(root, "Lift").status == Status.RUNNING:
            # The object slips out: the pads go silent and the force-limited fingers close.
            cell.gripper.set_state(width_m=0.0, taxels_n=0.0)
            dropped.append(True)

    root, records, seen = drive(cell, solvers, hook=drop_during_lift)
    assert dropped and records[0].outcome == "success"  # the second try held
    assert Status.FAILURE in seen["Lift"]
    assert BB.storage[keys.GRIPPER_CLOSE_ATTEMPTS] == 2
    assert "stop" in cell.arm.call_names()
    # over the belt (the box lies on it): it fell back and the camera sees it again
    assert Status.SUCCESS in seen["Nothing lost?"]


def test_taxels_that_go_silent_on_a_held_object_are_a_sensor_fault_not_a_slip(solvers):
    cell = cell_with([True])
    silenced = []

    def silence_during_lift(root, cell):
        if not silenced and node(root, "Lift").status == Status.RUNNING:
            cell.gripper.set_state(taxels_n=0.0)  # the fingers still hold it at 50 mm
            silenced.append(True)

    root, records, seen = drive(cell, solvers, hook=silence_during_lift)
    assert silenced and (records[0].outcome, records[0].failure_cause) == ("failure", "sensor")
    # the carry went on (the fingers' width says the object is there): released in the bin,
    # not dropped over the floor, but without the taxels' evidence it is not a success
    assert Status.SUCCESS in seen["Place"] and Status.SUCCESS not in seen["Mark success"]
    assert "taxels silent while the fingers hold the object" in records[0].message


def test_external_stop_halts_the_arm_on_the_next_tick(solvers):
    cell = cell_with([True])
    state = {}

    def stop_during_approach(root, cell):
        if "stopped" not in state and node(root, "Approach").status == Status.RUNNING:
            BB.storage[keys.CELL_STOP] = True
            state["stopped"] = len(cell.arm.calls)

    root, records, seen = drive(cell, solvers, hook=stop_during_approach)
    assert root.status == Status.FAILURE and records == []  # not decided by the tree
    after = [n for n, _ in cell.arm.calls[state["stopped"] :]]
    assert "stop" in after and "start" not in after and "recover" not in after
    assert not cell.arm.state().moving


def test_the_runner_counts_each_outcome(solvers):
    m = cell_with([False, False, False])  # the first attempt gives up on the gripper
    # No conveyor: the mock camera's picture would not move with a mock belt.
    cell = Cell(camera=m.camera, arm=m.arm, gripper=m.gripper, clock=m.clock, conveyor=None)
    summary = run_session(cell, CFG, picks=2, model=FixedModel(0.9), solvers=solvers)
    # the give-up leaves the object (one failure of a budget of two): attempt 2 picks it
    assert summary.picks == 2 and summary.succeeded == 1
    assert summary.failures == {"gripper": 1}
    assert summary.false_successes is None and summary.lost is None  # no ground truth on mocks
    assert summary.compute_s is None  # no simulator: the cell's clock runs by itself
    out = summary.to_json()
    assert set(out) == {
        "picks",
        "succeeded",
        "failures",
        "cycle_s_median",
        "cycle_s_p95",
        "picks_per_hour",
        "phase_s_median",
        "compute_charge",
        "compute_s",
        "false_successes",
        "lost",
        "unreported_losses",
        "failed",
    }
    # one success in the two attempts' cell time
    assert out["picks_per_hour"] == pytest.approx(3600 / sum(summary.cycle_s), abs=0.05)
    assert [(f["pick"], f["cause"]) for f in out["failed"]] == [(1, "gripper")]
    assert out["failed"][0]["message"].startswith(
        "no grasp after 3 close(s); last: Tactile check: closed on nothing"
    )


def _tactile_model_file(tmp_path, hold_when) -> str:
    """A real tactile GraspModel file whose tree learned ``hold_when(total force)``."""
    from bt_grasp.grasp_models import KIND_TACTILE, TACTILE_FEATURES, GraspModel

    totals = np.linspace(2.0, 200.0, 100)
    X = np.zeros((len(totals), len(TACTILE_FEATURES)))
    X[:, TACTILE_FEATURES.index("total_n")] = totals
    y = np.array([int(hold_when(t)) for t in totals])
    path = tmp_path / "tactile.btgs"
    GraspModel.fit(KIND_TACTILE, X, y, {"max_depth": 2}, seed=0).save(path)
    return str(path)


def test_a_close_the_tactile_model_expects_to_fail_is_re_grasped_then_given_up(solvers, tmp_path):
    # The mock's pads read 2 x contact_force_n; this model expects no such close to hold.
    cfg = CFG.with_section("stability", tactile_model=_tactile_model_file(tmp_path, lambda t: t > 100.0))
    n = cfg.gripper.max_close_retries + 1
    cell = cell_with([True] * n)
    root, records, seen = drive(cell, solvers, cfg=cfg)
    assert (records[0].outcome, records[0].failure_cause) == ("failure", "gripper")
    assert cell.gripper.call_names().count("close") == n  # re-grasped, never lifted
    assert Status.INVALID in seen["Lift"] and Status.SUCCESS not in seen["Mark success"]
    assert "re-grasp instead of lifting" in records[0].message


def test_a_close_the_tactile_model_expects_to_hold_is_lifted(solvers, tmp_path):
    cfg = CFG.with_section("stability", tactile_model=_tactile_model_file(tmp_path, lambda t: t > 5.0))
    cell = cell_with([True])
    root, records, seen = drive(cell, solvers, cfg=cfg)
    assert records[0].outcome == "success"
    assert BB.storage[keys.GRIPPER_HOLD_PROBABILITY] == pytest.approx(1.0)
