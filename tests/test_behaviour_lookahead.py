"""LookAhead, GraspSeenAhead and TakeGraspSeenAhead with mocked drivers: the next grasp is
confirmed from frames taken only while no part of the arm is over the belt, and it serves the
next attempt only, after a success."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from bt_grasp.behaviours import keys
from bt_grasp.behaviours.lookahead import LookAhead, SeenAhead, SeenAheadOr
from bt_grasp.behaviours.outcome import StartAttempt
from bt_grasp.behaviours.testing import belt_frame, tick
from bt_grasp.config import CellConfig
from bt_grasp.drivers.testing import ManualClock, MockArm, MockCamera, mock_cell
from bt_grasp.trees.services import planning_services

CFG = CellConfig().with_section("consistency", required_count=3, max_frames=6)
BB = py_trees.blackboard.Blackboard
HOME = np.asarray(CFG.motion.home_q_rad)
BOX = [("box", (900, 1010), (60, 40), 20.0)]

pytestmark = pytest.mark.usefixtures("clean_blackboard")


@pytest.fixture(scope="module")
def services():
    return planning_services(CFG)


def over_the_belt(solver) -> np.ndarray:
    k = CFG.kinematics
    r = solver.solve(0.3, 0.45, k.belt_height_m + k.approach_height_m, 0.0, HOME)
    assert r.ok
    return r.q_rad


def look_ahead(services, solvers, q, frames):
    clock = ManualClock()
    arm = MockArm(q_rad=q, clock=clock)
    camera = MockCamera(frames, clock=clock, repeat_last=True)
    cell = mock_cell(arm=arm, camera=camera, clock=clock)
    b = LookAhead("Look ahead", CFG.tree, CFG.consistency)
    b.setup(cell=cell, **services, **solvers)
    BB.storage[keys.PERCEPTION_SKIPPED] = ()
    BB.storage[keys.OUTCOME_STARTED] = 5.0
    return b, arm, camera


def test_no_frame_is_taken_while_the_arm_is_over_the_belt(services, solvers):
    b, arm, camera = look_ahead(services, solvers, over_the_belt(solvers["solver"]), [belt_frame(CFG, BOX)])
    for _ in range(10):
        assert tick(b) == Status.RUNNING
    assert b.feedback_message == "waiting for the arm to leave the camera's view of the belt"
    assert len(camera.called("grab")) == 0 and BB.storage[keys.GRASP_AHEAD] is None


def test_once_the_arm_is_away_the_grasp_is_confirmed_on_its_frames(services, solvers):
    b, arm, camera = look_ahead(services, solvers, HOME, [belt_frame(CFG, BOX)])
    statuses = [tick(b) for _ in range(CFG.consistency.required_count)]
    assert statuses == [Status.RUNNING] * (CFG.consistency.required_count - 1) + [Status.SUCCESS]
    assert len(camera.called("grab")) == CFG.consistency.required_count
    ahead = BB.storage[keys.GRASP_AHEAD]
    assert isinstance(ahead, SeenAhead) and ahead.attempt_started_s == 5.0
    assert ahead.scene.robot is not None


def test_an_empty_belt_confirms_nothing_and_still_succeeds(services, solvers):
    empty = belt_frame(CFG, [])
    b, _, camera = look_ahead(services, solvers, HOME, [empty])
    statuses = [tick(b) for _ in range(CFG.consistency.max_frames)]
    assert statuses[-1] == Status.SUCCESS and Status.FAILURE not in statuses
    assert BB.storage[keys.GRASP_AHEAD] is None
    assert b.feedback_message.startswith("nothing confirmed ahead")


def seen(started_s: float) -> SeenAhead:
    scene = planning_services(CFG)["planner"].plan(belt_frame(CFG, BOX), (), CFG.tree.skip_radius_m)
    return SeenAhead(scene, started_s)


def test_a_grasp_seen_ahead_serves_the_next_attempt_only_and_skips_the_child(services):
    cell = mock_cell()
    skip_pose = SeenAheadOr("Ready pose unless seen ahead", py_trees.behaviours.Failure(name="Ready pose"))
    take = SeenAheadOr("Seen ahead, or confirm", py_trees.behaviours.Failure(name="Confirm"), take=True)
    for node in (skip_pose, take):
        node.setup(cell=cell)
    BB.storage[keys.GRASP_AHEAD] = seen(5.0)
    BB.storage[keys.OUTCOME_STARTED] = 5.0  # the attempt that saw it (a pick tried again after a slip)
    assert tick(skip_pose) == Status.FAILURE and tick(take) == Status.FAILURE  # the children decide
    BB.storage[keys.OUTCOME_STARTED] = 12.0  # the next attempt
    skip_pose, take = (
        SeenAheadOr(d.name, d.decorated.__class__(name="never ticked"), d.take) for d in (skip_pose, take)
    )
    for node in (skip_pose, take):
        node.setup(cell=cell)
    assert tick(skip_pose) == Status.SUCCESS and skip_pose.decorated.status == Status.INVALID
    assert BB.storage[keys.GRASP_AHEAD] is not None  # only the take uses it up
    assert tick(take) == Status.SUCCESS and take.decorated.status == Status.INVALID
    assert BB.storage[keys.GRASP_CONFIRMED] is BB.storage[keys.PERCEPTION_SCENE]
    assert BB.storage[keys.GRASP_CURRENT] is BB.storage[keys.GRASP_CONFIRMED].robot
    assert BB.storage[keys.GRASP_AHEAD] is None  # taken once
    assert tick(skip_pose) == Status.FAILURE


@pytest.mark.parametrize("last_result, kept", [("success", True), ("failure", False), (None, False)])
def test_start_attempt_keeps_the_grasp_seen_ahead_only_after_a_success(last_result, kept):
    cell = mock_cell()
    start = StartAttempt("Start attempt")
    start.setup(cell=cell)
    ahead = seen(1.0)
    BB.storage[keys.GRASP_AHEAD] = ahead
    BB.storage[keys.OUTCOME_RESULT] = last_result
    assert tick(start) == Status.SUCCESS
    assert (BB.storage[keys.GRASP_AHEAD] is ahead) == kept


def test_a_tick_before_the_cameras_next_frame_grabs_nothing_and_leaves_the_count(services, solvers):
    # A grab then would wait for the frame, and hold the whole tick (the guard beside it) to it.
    b, _, camera = look_ahead(services, solvers, HOME, [belt_frame(CFG, BOX)])
    camera.ready_results([True, False, False, True])
    assert tick(b) == Status.RUNNING and len(camera.called("grab")) == 1
    counted = b.state
    for _ in range(2):
        assert tick(b) == Status.RUNNING
        assert b.feedback_message.startswith("looking ahead: waiting for the camera's next frame")
        assert len(camera.called("grab")) == 1 and b.state is counted  # not a dropped frame
    assert "frame 1/" in b.feedback_message
    statuses = [tick(b) for _ in range(CFG.consistency.required_count - 1)]
    assert statuses[-1] == Status.SUCCESS and len(camera.called("grab")) == CFG.consistency.required_count
    assert BB.storage[keys.GRASP_AHEAD] is not None


class _GrabTimes:
    """The cell's camera, unchanged, with the cell-clock time of each grab noted (injected into
    the cell the runner gets)."""

    def __init__(self, camera, clock) -> None:
        self.camera, self.clock, self.grabs_s = camera, clock, []

    def connect(self) -> None:
        self.camera.connect()

    def ready(self) -> bool:
        return self.camera.ready()

    def grab(self):
        self.grabs_s.append(self.clock.now_s())
        return self.camera.grab()

    def disconnect(self) -> None:
        self.camera.disconnect()


class _Visits:
    """A tick sink: for each tick, its attempt, the cell time and the behaviours it ticked."""

    def __init__(self) -> None:
        self.names: list[str] = []
        self.ticks: list[tuple[int, float, frozenset[str]]] = []

    def start(self, nodes) -> None:
        self.names = [n.name for n in nodes]

    def on_tick(self, delta) -> None:
        if delta.visited is None:
            visited = self.ticks[-1][2]
        else:
            visited = frozenset(self.names[i] for i in delta.visited)
        self.ticks.append((delta.attempt, delta.t_s, visited))


def test_in_the_sim_the_tree_ticks_at_its_rate_between_the_frames_it_looks_ahead_on(solvers):
    """During the carry the look-ahead takes a frame only when one has come: the tree, the
    safety guard with it, goes on ticking every tick period, several times per camera frame,
    and the next grasp is still confirmed from the bin (the second pick perceives nothing)."""
    from bt_grasp.drivers.sim.cell import SimCell
    from bt_grasp.trees.runner import run_session

    cfg = CellConfig()
    sim = SimCell(cfg, seed=0)
    sim.connect()
    cell = sim.as_cell()
    camera = cell.camera = _GrabTimes(cell.camera, cell.clock)
    visits = _Visits()
    try:
        spawn = [("wood_block", 3), ("sponge", 4)]
        s = run_session(cell, cfg, picks=2, seed=0, spawn=spawn, solvers=solvers, sinks=[visits])
    finally:
        sim.disconnect()
    assert s.succeeded == 2 and s.phase_s[1].get("Acquire grasp", 0.0) < 0.05
    first_attempt = visits.ticks[0][0]
    looking = [t for a, t, names in visits.ticks if a == first_attempt and "Look ahead" in names]
    frames = [t for t in camera.grabs_s if looking[0] <= t <= looking[-1]]  # the look's grabs
    assert len(frames) >= cfg.consistency.required_count  # the next grasp confirmed on them
    guarded = [t for _, t, names in visits.ticks if frames[0] <= t <= frames[-1] and "Safe?" in names]
    assert len(guarded) > 2 * (frames[-1] - frames[0]) * cfg.sim.camera_fps  # ticks per frame
    assert max(np.diff(guarded)) <= cfg.tree.tick_period_s + 1e-6  # no tick waited for a frame


class _HeldFrames:
    """A camera of this project's protocol whose first ``held`` frames came ``age_s`` before
    they are grabbed (a live camera's reader hands out the frame it holds)."""

    def __init__(self, inner: MockCamera, clock: ManualClock, held: int, age_s: float) -> None:
        self.inner, self.clock, self.held, self.age_s = inner, clock, held, age_s

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def grab(self):
        import dataclasses

        frame = self.inner.grab()
        if frame is not None and self.held > 0:
            self.held -= 1
            return dataclasses.replace(frame, stamp_s=self.clock.now_s() - self.age_s)
        return frame


def test_a_frame_that_came_before_the_arm_left_the_view_is_not_counted(services, solvers):
    clock = ManualClock()
    clock.sleep(1.0)
    inner = MockCamera([belt_frame(CFG, BOX)], clock=clock, repeat_last=True)
    camera = _HeldFrames(inner, clock, held=1, age_s=0.03)
    cell = mock_cell(arm=MockArm(q_rad=HOME, clock=clock), camera=camera, clock=clock)
    b = LookAhead("Look ahead", CFG.tree, CFG.consistency)
    b.setup(cell=cell, **services, **solvers)
    BB.storage[keys.PERCEPTION_SKIPPED] = ()
    BB.storage[keys.OUTCOME_STARTED] = 5.0
    assert tick(b) == Status.RUNNING
    assert b.feedback_message.startswith("looking ahead: a frame from before the arm left the view")
    # The frames after it count: the grasp is confirmed on required_count of them.
    statuses = []
    for _ in range(CFG.consistency.required_count):
        clock.sleep(CFG.tree.tick_period_s)
        statuses.append(tick(b))
    assert statuses[-1] == Status.SUCCESS and Status.SUCCESS not in statuses[:-1]
    assert len(inner.called("grab")) == 1 + CFG.consistency.required_count
