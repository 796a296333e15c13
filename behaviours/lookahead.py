"""Looking at the belt while the arm carries an object away: LookAhead and SeenAheadOr.

During the carry to the bin (a Parallel beside Place) :class:`LookAhead` waits until no part
of the arm hides the belt from the camera (:mod:`bt_grasp.occlusion`), then runs the
consistency check (the same grasp back ``consistency.required_count`` times) on the frames it
grabs, and keeps the confirmed plan in ``/grasp/ahead``. The next attempt then goes from the
bin straight to the approach: :class:`SeenAheadOr` skips the ready pose, and makes the plan the
confirmed one, for the stability gate and the IK as if it had just been confirmed. The plan
serves the next attempt only, and only after a success (StartAttempt drops it otherwise): a
failure may have moved objects on the belt, and a pick tried again within the same attempt
(after a slip) must look again.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import py_trees
from py_trees.common import Status

from bt_grasp import consistency
from bt_grasp.attempts import DropZones
from bt_grasp.behaviours import keys
from bt_grasp.behaviours.base import CellBehaviour, CellMixin
from bt_grasp.behaviours.perception import CONFIRM_WRITES, confirm_plan, grasp_observation
from bt_grasp.config import ConsistencyConfig, TreeConfig
from bt_grasp.occlusion import arm_clear_of_belt
from bt_grasp.scene import ScenePlan, ScenePlanner


@dataclass(frozen=True)
class SeenAhead:
    """A plan confirmed during a carry, and the start (cell clock) of the attempt that saw it."""

    scene: ScenePlan
    attempt_started_s: float


def usable_ahead(node: CellMixin) -> SeenAhead | None:
    """``/grasp/ahead`` when a previous attempt saw it (not this one), else None."""
    ahead: SeenAhead | None = node.get(keys.GRASP_AHEAD)
    if ahead is None or ahead.attempt_started_s >= node.get(keys.OUTCOME_STARTED, 0.0):
        return None
    return ahead


class LookAhead(CellBehaviour):
    """Confirm the next object's grasp once the arm has left the camera's view; never fails.

    ``setup(planner=..., solver=..., drop_zones=...)``: the session's planner, the IK solver
    (its forward kinematics says where the arm's links are) and the belt's rectangle. RUNNING
    while the arm hides the belt or the grasp is not yet confirmed (at most one frame a tick);
    SUCCESS with ``/grasp/ahead`` the confirmed plan, or None when ``consistency.max_frames``
    frames confirmed nothing (the next attempt then perceives from the ready pose, as without
    it). Its parent (a Parallel that does not tick a child again once it has succeeded) stops it
    when the place is done: what it has not confirmed by then is dropped.

    It grabs only when the camera says a frame has come (``camera.ready()``): a grab that waits
    for the next frame would hold the whole tick, the safety guard and the place's motion
    polling beside it, to the camera's frame rate (or to its timeout when a frame does not
    come). A tick without a frame is RUNNING and leaves the count as it is: a frame not yet come
    is not a dropped frame.
    """

    READS = (keys.PERCEPTION_SKIPPED, keys.OUTCOME_STARTED)
    WRITES = (keys.GRASP_AHEAD,)

    def __init__(self, name: str, tree: TreeConfig, consistency_cfg: ConsistencyConfig) -> None:
        super().__init__(name)
        self.skip_radius_m = tree.skip_radius_m
        self.margins_m = (tree.view_clear_link_margin_m, tree.view_clear_hand_margin_m)
        self.consistency_cfg = consistency_cfg
        self.planner: ScenePlanner | None = None
        self.solver: Any = None
        self.zones: DropZones | None = None
        self.state = consistency.ConsistencyState()

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        self.planner = self.require(kwargs, "planner")
        self.solver = self.require(kwargs, "solver")
        self.zones = self.require(kwargs, "drop_zones")

    def initialise(self) -> None:
        self.state = consistency.ConsistencyState()
        self.clear_since_s: float | None = None  # cell clock: since when the arm is out of view
        self.set(keys.GRASP_AHEAD, None)

    def arm_clear(self) -> bool:
        assert self.zones is not None, "setup() sets the drop zones"
        points = self.solver.chain_points_m(self.cell.arm.state().q_rad)
        return arm_clear_of_belt(points, self.zones.belt_x_m, self.zones.belt_y_m, *self.margins_m)

    def update(self) -> Status:
        assert self.planner is not None, "setup() sets the planner"
        if not self.arm_clear():
            # A frame with the arm in it could show a link as an object: the count restarts.
            self.state = consistency.ConsistencyState()
            self.clear_since_s = None
            return self.running("waiting for the arm to leave the camera's view of the belt")
        if self.clear_since_s is None:
            self.clear_since_s = self.cell.clock.now_s()
        if not self.cell.camera.ready():
            text = consistency.describe(self.state, self.consistency_cfg)
            return self.running(f"looking ahead: waiting for the camera's next frame ({text})")
        frame = self.cell.camera.grab()
        if frame is not None and frame.stamp_s < self.clear_since_s:
            # A live camera hands out the frame it holds: one that came before the arm was seen
            # out of the view may still show a link over the belt. Not a frame of the count.
            text = consistency.describe(self.state, self.consistency_cfg)
            return self.running(
                f"looking ahead: a frame from before the arm left the view, not counted ({text})"
            )
        scene = None
        if frame is not None:
            scene = self.planner.plan(frame.image, self.get(keys.PERCEPTION_SKIPPED, ()), self.skip_radius_m)
        self.state = consistency.update(self.state, grasp_observation(scene), self.consistency_cfg)
        text = consistency.describe(self.state, self.consistency_cfg)
        if self.state.winner is not None and self.state.winner_latest is not None:
            seen = SeenAhead(self.state.winner_latest.payload, self.get(keys.OUTCOME_STARTED, 0.0))
            self.set(keys.GRASP_AHEAD, seen)
            return self.ok(f"next object confirmed ahead: {text}")
        if self.state.exhausted:
            return self.ok(f"nothing confirmed ahead (the next attempt looks from the ready pose): {text}")
        return self.running(f"looking ahead: {text}")


class SeenAheadOr(CellMixin, py_trees.decorators.Decorator):
    """SUCCESS at once, without ticking its child, when the last carry confirmed the next grasp
    (``/grasp/ahead``, a previous attempt's); otherwise its child decides.

    Two of them in the pick: around the ready pose (the arm goes from the bin straight to the
    approach) and, with ``take``, around the consistency check: the plan seen ahead becomes the
    attempt's confirmed plan (as the check would write it) and leaves ``/grasp/ahead``. The
    choice is made once, when the decorator starts; on the usual path nothing fails (a failed
    condition would show in the tree's view as a failure of every pick).
    """

    READS = (keys.GRASP_AHEAD, keys.OUTCOME_STARTED)
    WRITES = (keys.GRASP_AHEAD, keys.PERCEPTION_SCENE) + CONFIRM_WRITES

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, take: bool = False) -> None:
        py_trees.decorators.Decorator.__init__(self, name=name, child=child)
        self._init_cell()
        self.take = take
        self.ahead: SeenAhead | None = None  # decided when the decorator starts

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        if self.status != Status.RUNNING:
            self.ahead = usable_ahead(self)
        if self.ahead is None:
            yield from super().tick()
            return
        if self.take:
            self.set(keys.GRASP_AHEAD, None)
            self.set(keys.PERCEPTION_SCENE, self.ahead.scene)
            confirm_plan(self, self.ahead.scene)
            self.feedback_message = "the grasp confirmed during the last carry"
        else:
            self.feedback_message = "a grasp was confirmed during the last carry: straight on"
        self.status = Status.SUCCESS
        yield self

    def update(self) -> Status:
        self.feedback_message = self.decorated.feedback_message
        return self.decorated.status
