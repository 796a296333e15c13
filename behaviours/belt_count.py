"""Counting the belt after a failure: CheckNothingLost, every object seen when the attempt's
grasp was confirmed still there, or the one that left reported lost with where.
"""

from __future__ import annotations

import math
from typing import Any

from py_trees.common import Status

from bt_grasp.attempts import describe_loss
from bt_grasp.behaviours import keys
from bt_grasp.behaviours.base import LOSS_READS, LOSS_WRITES, CellBehaviour, report_loss
from bt_grasp.config import ConsistencyConfig, TreeConfig
from bt_grasp.perception import all_there_area_px

# The belt is at rest when this many frames in a row show their objects where the first of
# them did (every centroid within REST_PX): over six frames at 30 fps (0.17 s) a ball rolling at
# 1 cm/s moves 1.4 px (1.2 mm a pixel), more than a still object's centroid wanders in noise.
REST_FRAMES = 6
REST_PX = 1.0


def same_places(a: list[tuple[float, float]], b: list[tuple[float, float]], tol_px: float) -> bool:
    """Two frames' object centroids are the same objects in the same places."""
    if len(a) != len(b) or not a:
        return False
    return all(min(math.hypot(u - x, v - y) for x, y in b) <= tol_px for u, v in a)


class CheckNothingLost(CellBehaviour):
    """The belt must still hold every object the camera saw when this attempt's grasp was
    confirmed (the attempt has not put one in the bin): SUCCESS once the belt is at rest
    (:data:`REST_FRAMES` frames with the objects in the same places) and shows as many. Otherwise, after
    ``consistency.max_frames`` frames (the most objects any frame showed counts, so a dropped
    frame is not a lost object), one left the belt (it fell out of the fingers and bounced off,
    or was knocked off): it is reported lost (:func:`~bt_grasp.behaviours.base.report_loss`,
    cause "dropped"; where it fell when the fingers lost it over the belt,
    ``/motion/fell_xy_m``) and the node FAILS. Nothing to check before a grasp was confirmed.
    One frame a tick. ``setup(planner=...)``.

    At rest, because an object that fell can knock another one rolling, off the belt a second
    later: while all are seen but something still moves the count goes on, up to
    ``tree.belt_rest_max_s`` (cell clock), then all seen is all there.

    Counting contours alone would call two objects that came to touch a lost one: a frame with
    fewer contours but as much object area (:func:`~bt_grasp.perception.all_there_area_px`)
    holds all of them. Area alone would call an object that fell onto the belt on another face
    lost: after a fall from the fingers (``/motion/fell_xy_m``), as many contours as before
    hold all of them too.
    """

    READS = (keys.MOTION_FELL, keys.MOTION_IN_BIN, keys.GRASP_CONFIRMED) + LOSS_READS
    WRITES = (keys.MOTION_FELL,) + LOSS_WRITES

    def __init__(self, name: str, tree: TreeConfig, consistency_cfg: ConsistencyConfig) -> None:
        super().__init__(name)
        self.skip_radius_m = tree.skip_radius_m
        self.rest_max_s = tree.belt_rest_max_s
        self.max_frames = consistency_cfg.max_frames
        self.planner: Any = None
        self.frames = 0
        self.most_seen = 0
        self.most_area_px = 0.0

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        self.planner = self.require(kwargs, "planner")

    def initialise(self) -> None:
        self.frames = 0
        self.started_s = self.cell.clock.now_s()
        self.moved = False  # some frame showed the objects elsewhere than the one before
        self._new_run([])

    def _new_run(self, centroids: list[tuple[float, float]]) -> None:
        """A run of frames starts: the objects where ``centroids`` are (the first frame's)."""
        self.rest_centroids_px = centroids
        self.alike = 0  # frames of the run after its first, the objects where they were then
        self.most_seen = 0  # the most objects and object area a frame of the run showed
        self.most_area_px = 0.0
        self.best_centroids_px: list[tuple[float, float]] = []

    def all_there(self, area_px: float, seen: int, objects: Any) -> str | None:
        """Why ``area_px`` in ``seen`` contours holds all of ``objects`` (None: it does not)."""
        before = len(objects)
        if area_px >= all_there_area_px(objects):
            # As much object as before, in as many contours or fewer (two objects that came to
            # touch are seen as one); a count alone would also miss a lost object while two
            # that touched before are seen apart now.
            return "" if seen >= before else f", seen as {seen} (some touch)"
        if self.get(keys.MOTION_FELL) is not None and seen >= before:
            # The object the fingers lost over the belt lies there, on another face (a sponge
            # on its side shows less of itself from above): as many objects, less area.
            return " (the one that fell shows another face)"
        return None

    def update(self) -> Status:
        confirmed = self.get(keys.GRASP_CONFIRMED)
        if confirmed is None:
            return self.ok("no grasp confirmed yet: nothing to count")
        objects = confirmed.perception.objects
        if self.get(keys.MOTION_IN_BIN):  # the target fell into the bin: the belt holds the rest
            objects = tuple(o for o in objects if o.id != confirmed.perception.target_id)
            if not objects:
                return self.ok("the object fell into the bin; nothing else was on the belt")
        before = len(objects)
        # A grab that may wait for the camera's next frame (not gated on camera.ready(), as
        # LookAhead's is): the count runs with the arm at rest, at the ready pose or after a
        # recovery's retreat, so a tick held to the camera delays the guard's look at nothing
        # that moves.
        frame = self.cell.camera.grab()
        self.frames += 1
        scene = None if frame is None else self.planner.plan(frame.image, (), self.skip_radius_m)
        # A frame without any object is taken for a dropped one (a camera that hands out a black
        # frame), not for a belt at rest with nothing on it: a loss still shows once the frames
        # run out, as no run of frames then held every object.
        if scene is not None and scene.perception.objects:
            centroids = [o.centroid_px for o in scene.perception.objects]
            if same_places(centroids, self.rest_centroids_px, REST_PX):
                self.alike += 1
            else:  # something moved: what this run counted may have left since
                self.moved = self.moved or bool(self.rest_centroids_px)
                self._new_run(centroids)
            self.most_seen = max(self.most_seen, len(centroids))
            area = sum(o.area_px for o in scene.perception.objects)
            if area > self.most_area_px:
                self.most_area_px = area
                self.best_centroids_px = centroids
        at_rest = self.alike >= REST_FRAMES - 1
        most = self.all_there(self.most_area_px, self.most_seen, objects)
        if most is not None and at_rest:
            self.set(keys.MOTION_FELL, None)
            return self.ok(f"all {before} object(s) still on the belt{most}")
        waited_s = self.cell.clock.now_s() - self.started_s
        # Past max_frames it waits only for what it saw move, and not longer than rest_max_s.
        moving = self.moved and not at_rest
        if self.frames < self.max_frames or (moving and waited_s < self.rest_max_s):
            wait = ", waiting for the belt to come to rest" if moving else ""
            return self.running(
                f"counting the objects: at most {self.most_seen}/{before} in {self.frames} frame(s){wait}"
            )
        fell = self.get(keys.MOTION_FELL)
        self.set(keys.MOTION_FELL, None)
        if most is not None:
            rest = f" (not at rest after {waited_s:.1f} s)" if moving else ""
            return self.ok(f"all {before} object(s) still on the belt{most}{rest}")
        if fell is not None:
            where = describe_loss((fell[0], fell[1], math.nan), "a fall onto the belt")
            what = f"the object that fell at ({fell[0]:.3f}, {fell[1]:.3f}) m is not on the belt"
        else:
            x, y = self._missing_xy_m(objects)
            where = describe_loss((x, y, math.nan), "the attempt (where it was last seen)")
            what = f"the object last seen at ({x:.3f}, {y:.3f}) m left the belt"
        seen = f"{self.most_area_px:.0f} of {sum(o.area_px for o in objects):.0f} px"
        report_loss(
            self,
            where,
            f"{what} (at most {self.most_seen} object(s), {seen} in {self.frames} frames; "
            f"{before} before): lost at {where}",
        )
        return self.fail_quietly(f"{what}: lost")

    def _missing_xy_m(self, objects: Any) -> tuple[float, float]:
        """Where (base frame) the object of ``objects`` farthest from every object still seen
        was: the one that left."""

        def gap(o: Any) -> float:
            u, v = o.centroid_px
            return min((math.hypot(u - a, v - b) for a, b in self.best_centroids_px), default=math.inf)

        missing = max(objects, key=gap)
        x, y = self.planner.calibration.px_to_base(missing.centroid_px)
        return float(x), float(y)
