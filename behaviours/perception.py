"""Perceive (frame -> objects -> target -> grasp) and ConsistencyCheck (figure 51's 15 hits)."""

from __future__ import annotations

import math
from typing import Any

import py_trees
from py_trees.common import Status

from bt_grasp import consistency
from bt_grasp.behaviours import keys
from bt_grasp.behaviours.base import CAUSE_PERCEPTION, CellBehaviour, CellMixin
from bt_grasp.calibration import PixelCalibration
from bt_grasp.config import ConsistencyConfig, TreeConfig
from bt_grasp.scene import ScenePlan, ScenePlanner
from bt_grasp.skipping import target_centre_m

# What the object being tried is read from (target_centre).
TARGET_READS = (keys.GRASP_CURRENT, keys.GRASP_CONFIRMED, keys.PERCEPTION_SCENE, keys.PERCEPTION_SKIPPED)


def target_centre(
    node: CellMixin, calibration: PixelCalibration, skip_radius_m: float
) -> tuple[float, float] | None:
    """The centre (base frame) of the object being tried (:func:`bt_grasp.skipping.target_centre_m`
    of the blackboard's current grasp, plans and skipped objects)."""
    return target_centre_m(
        node.get(keys.GRASP_CURRENT),
        node.get(keys.GRASP_CONFIRMED),
        node.get(keys.PERCEPTION_SCENE),
        node.get(keys.PERCEPTION_SKIPPED, ()),
        calibration,
        skip_radius_m,
    )


class CurrentTarget(CellBehaviour):
    """Base of the behaviours that act on the object being tried: ``setup(calibration=...)``."""

    READS: tuple[str, ...] = TARGET_READS

    def __init__(self, name: str, tree: TreeConfig) -> None:
        super().__init__(name)
        self.skip_radius_m = tree.skip_radius_m
        self.calibration: PixelCalibration | None = None

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        self.calibration = self.require(kwargs, "calibration")

    def target_centre(self) -> tuple[float, float] | None:
        assert self.calibration is not None, "setup() sets the calibration"
        return target_centre(self, self.calibration, self.skip_radius_m)


class Perceive(CellBehaviour):
    """Grab one frame and plan the target's grasps (one frame per tick; never waits).

    ``setup(planner=...)``: the session's :class:`~bt_grasp.scene.ScenePlanner` (it holds the
    method). The target is the leftmost object (docs/method.md#perception), skipping objects
    the tree gave up on (``/perception/skipped_xy_m``, base frame, within
    ``tree.skip_radius_m``). SUCCESS: ``/perception/scene`` holds a plan with a best grasp.
    FAILURE (cause "perception"): no frame, no object, or no feasible grasp; the scene is
    still written when there is one, for the display.
    """

    READS = (keys.PERCEPTION_SKIPPED, keys.PERCEPTION_FRAMES)
    WRITES = (keys.PERCEPTION_SCENE, keys.PERCEPTION_FRAMES)
    REPORTS_FAILURES = True

    def __init__(self, name: str, tree: TreeConfig) -> None:
        super().__init__(name)
        self.skip_radius_m = tree.skip_radius_m
        self.planner: ScenePlanner | None = None

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        self.planner = self.require(kwargs, "planner")

    def update(self) -> Status:
        assert self.planner is not None, "setup() sets the planner"
        # A grab that may wait for the camera's next frame (not gated on camera.ready(), as
        # LookAhead's is): the arm is at rest at the ready pose (the belt stopped, after an
        # advance), so a tick held to the frame rate, or to camera_timeout_s when a frame does
        # not come, delays the guard's look at nothing that moves.
        frame = self.cell.camera.grab()
        self.set(keys.PERCEPTION_FRAMES, self.get(keys.PERCEPTION_FRAMES, 0) + 1)
        if frame is None:
            self.set(keys.PERCEPTION_SCENE, None)
            return self.fail(CAUSE_PERCEPTION, "no frame from the camera")
        scene = self.planner.plan(frame.image, self.get(keys.PERCEPTION_SKIPPED, ()), self.skip_radius_m)
        self.set(keys.PERCEPTION_SCENE, scene)
        n = len(scene.perception.objects)
        if scene.plan is None:
            skipped = "" if n == 0 else f" ({n} seen, all skipped)"
            return self.fail(CAUSE_PERCEPTION, f"no object on the belt{skipped}")
        if scene.robot is None or scene.plan.best is None:
            return self.fail(CAUSE_PERCEPTION, f"no feasible grasp: {scene.plan.reason}")
        g, r = scene.plan.best, scene.robot
        return self.ok(
            f"{n} object(s); target grasp at ({g.center_px[0]:.0f}, {g.center_px[1]:.0f}) px"
            f" = ({r.x_m:.3f}, {r.y_m:.3f}) m, yaw {math.degrees(r.yaw_rad):.0f} deg,"
            f" score {g.score:.3f}"
        )


def grasp_observation(scene: ScenePlan | None) -> consistency.GraspObservation | None:
    """A frame's best grasp for the consistency counter (the scene is its payload); None when
    the frame has no planned, reachable best grasp."""
    if scene is None or scene.plan is None or scene.plan.best is None or scene.robot is None:
        return None
    best = scene.plan.best
    return consistency.GraspObservation(
        center_px=(best.center_px[0], best.center_px[1]), angle_rad=best.angle_px_rad, payload=scene
    )


CONFIRM_WRITES = (keys.GRASP_CONFIRMED, keys.GRASP_INDEX, keys.GRASP_CURRENT)


def confirm_plan(node: CellMixin, scene: ScenePlan) -> None:
    """Make ``scene`` the attempt's confirmed plan, its best grasp the one tried first (the
    node must declare :data:`CONFIRM_WRITES`)."""
    node.set(keys.GRASP_CONFIRMED, scene)
    node.set(keys.GRASP_INDEX, 0)
    node.set(keys.GRASP_CURRENT, scene.robot)


class ConsistencyCheck(CellMixin, py_trees.decorators.Decorator):
    """RUNNING until the same best grasp has come back ``consistency.required_count`` times.

    Wraps :class:`Perceive` (its child ticks once per tick, one frame each) and feeds each
    frame's best grasp to the pure counter of :mod:`bt_grasp.consistency`. A frame without a
    grasp counts towards ``max_frames`` only. SUCCESS writes the confirmed plan (the newest
    frame matching the winner) and its best grasp as the current one; FAILURE after
    ``max_frames`` frames without a winner (cause "perception").
    """

    WRITES = CONFIRM_WRITES
    READS = (keys.PERCEPTION_SCENE,)
    REPORTS_FAILURES = True

    def __init__(
        self, name: str, child: py_trees.behaviour.Behaviour, consistency_cfg: ConsistencyConfig
    ) -> None:
        py_trees.decorators.Decorator.__init__(self, name=name, child=child)
        self._init_cell()
        self.consistency_cfg = consistency_cfg
        self.state = consistency.ConsistencyState()

    def initialise(self) -> None:
        self.state = consistency.ConsistencyState()

    def update(self) -> Status:
        observation = None
        if self.decorated.status == Status.SUCCESS:
            observation = grasp_observation(self.get(keys.PERCEPTION_SCENE))
            assert observation is not None, "Perceive succeeded: the scene has a best grasp"
        self.state = consistency.update(self.state, observation, self.consistency_cfg)
        text = consistency.describe(self.state, self.consistency_cfg)
        if self.state.winner is not None and self.state.winner_latest is not None:
            confirm_plan(self, self.state.winner_latest.payload)
            return self.ok(text)
        if self.state.exhausted:
            last = self.decorated.feedback_message
            return self.fail(CAUSE_PERCEPTION, f"{text}; last frame: {last}")
        return self.running(text)


class NextBestGrasp(CellBehaviour):
    """Make the next candidate of the confirmed plan current (candidates are best first).

    FAILURE when none is left; it leaves the cause of the failure that brought the tree here
    (the gate's or the IK's), so the skip reports what really went wrong.
    """

    READS = (keys.GRASP_CONFIRMED, keys.GRASP_INDEX)
    WRITES = (keys.GRASP_INDEX, keys.GRASP_CURRENT)

    def update(self) -> Status:
        scene: ScenePlan | None = self.get(keys.GRASP_CONFIRMED)
        if scene is None:
            return self.fail_quietly("no confirmed plan: nothing to fall back on")
        i = self.get(keys.GRASP_INDEX, 0) + 1
        n = len(scene.robot_candidates)
        if i >= n:
            return self.fail_quietly(f"all {n} candidate(s) tried")
        self.set(keys.GRASP_INDEX, i)
        g = scene.robot_candidates[i]
        self.set(keys.GRASP_CURRENT, g)
        return self.ok(
            f"candidate {i + 1}/{n}: ({g.x_m:.3f}, {g.y_m:.3f}) m, yaw {math.degrees(g.yaw_rad):.0f} deg"
        )
