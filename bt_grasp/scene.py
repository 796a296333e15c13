"""One belt frame to one grasp: perception -> target -> plan (novel, thesis or baseline) -> base frame.

The same pipeline serves ``bt-grasp plan``, the tree's perception behaviours (through a
:class:`ScenePlanner`, the service that holds the method the session plans with) and the
benchmarks, so that the two methods are always compared on identical input.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from bt_grasp.baseline import plan_grasp_baseline
from bt_grasp.calibration import PixelCalibration
from bt_grasp.config import CellConfig
from bt_grasp.datatypes import GraspPlan, RobotGrasp
from bt_grasp.errors import InputError
from bt_grasp.grasp import plan_grasp, plan_grasp_novel
from bt_grasp.perception import DetectedObject, PerceptionResult, detect
from bt_grasp.skipping import is_skipped
from bt_grasp.vocabulary import METHOD_BASELINE, METHOD_NOVEL, METHOD_THESIS, METHODS


@dataclass(frozen=True)
class ScenePlan:
    """The outcome for one frame. ``plan`` is None only when there is no target."""

    perception: PerceptionResult
    plan: GraspPlan | None
    robot: RobotGrasp | None
    robot_candidates: tuple[RobotGrasp, ...]
    timing_ms: dict[str, float] = field(default_factory=dict)  # "total", "plan"


def check_image(image: np.ndarray, cfg: CellConfig) -> None:
    """Refuse what is not a full mono8 frame (the perception's ROI is in full-frame pixels)."""
    if not isinstance(image, np.ndarray) or image.ndim != 2 or image.dtype != np.uint8:
        shape = getattr(image, "shape", None)
        dtype = getattr(image, "dtype", type(image).__name__)
        raise InputError(f"image: expected a 2-D uint8 (mono8) array, got {dtype} of shape {shape}")
    p = cfg.perception
    h, w = image.shape
    if (w, h) != (p.frame_width_px, p.frame_height_px):
        raise InputError(
            f"image: {w} x {h} px, the cell's frame is {p.frame_width_px} x "
            f"{p.frame_height_px} px (perception.frame_width_px / frame_height_px)"
        )


def plan_object(
    obj: DetectedObject, perception: PerceptionResult, cfg: CellConfig, method: str = METHOD_NOVEL
) -> GraspPlan:
    """Plan one detected object with the chosen method."""
    if method == METHOD_NOVEL:
        return plan_grasp_novel(obj, perception.occupancy_box, cfg.grasp)
    if method == METHOD_THESIS:
        return plan_grasp(obj, perception.occupancy_box, cfg.grasp)
    if method == METHOD_BASELINE:
        return plan_grasp_baseline(obj, perception.occupancy_box, cfg.grasp, cfg.baseline)
    raise InputError(f"method: '{method}' is not one of {', '.join(METHODS)}")


def robot_grasps(
    plan: GraspPlan | None, cal: PixelCalibration
) -> tuple[RobotGrasp | None, tuple[RobotGrasp, ...]]:
    """A plan's best grasp and its candidates in the base frame (None and () without a plan)."""
    candidates = tuple(cal.grasp_to_robot(g) for g in plan.candidates) if plan else ()
    robot = cal.grasp_to_robot(plan.best) if plan is not None and plan.best is not None else None
    return robot, candidates


def plan_scene(
    image: np.ndarray,
    cfg: CellConfig,
    method: str = METHOD_NOVEL,
    calibration: PixelCalibration | None = None,
) -> ScenePlan:
    """Detect the objects, plan the target (the leftmost object) and map the grasps to the base frame.

    ``timing_ms["plan"]`` is the grasp search alone; ``"total"`` adds perception and the mapping.
    """
    if method not in METHODS:
        raise InputError(f"method: '{method}' is not one of {', '.join(METHODS)}")
    check_image(image, cfg)
    t0 = time.perf_counter()
    perception = detect(image, cfg.perception)
    target = perception.target()
    plan: GraspPlan | None = None
    plan_ms = 0.0
    if target is not None:
        t1 = time.perf_counter()
        plan = plan_object(target, perception, cfg, method)
        plan_ms = (time.perf_counter() - t1) * 1e3
    cal = calibration if calibration is not None else PixelCalibration.from_config(cfg.calibration)
    robot, candidates = robot_grasps(plan, cal)
    total_ms = (time.perf_counter() - t0) * 1e3
    return ScenePlan(
        perception=perception,
        plan=plan,
        robot=robot,
        robot_candidates=candidates,
        timing_ms={"total": total_ms, "plan": plan_ms},
    )


class ScenePlanner:
    """The grasp planner the tree's perception uses: one method, one calibration, for a session.

    Built once from the config and the method (``bt-grasp run --method``) and handed to the
    behaviours at setup; every plan it makes is the method's.
    """

    def __init__(
        self, cfg: CellConfig, method: str = METHOD_NOVEL, calibration: PixelCalibration | None = None
    ) -> None:
        if method not in METHODS:
            raise InputError(f"method: '{method}' is not one of {', '.join(METHODS)}")
        self.cfg = cfg
        self.method = method
        # The config's map unless the session believes another (bt_grasp.cell_errors).
        self.calibration = (
            calibration if calibration is not None else PixelCalibration.from_config(cfg.calibration)
        )

    def plan(
        self, image: np.ndarray, skipped_xy: Sequence[tuple[float, float]] = (), skip_radius_m: float = 0.0
    ) -> ScenePlan:
        """:func:`plan_scene` of a frame, the target being the leftmost object not within
        ``skip_radius_m`` of a skipped one (base frame); ``plan`` None when every object is."""
        scene = plan_scene(image, self.cfg, self.method, self.calibration)
        target = scene.perception.target()
        if not skipped_xy or target is None or not self._is_skipped(target, skipped_xy, skip_radius_m):
            return scene
        # The leftmost object was given up on: plan the leftmost one that was not. The target
        # is then that one (the belt's count after a failure leaves out the object the attempt
        # put in the bin by this id).
        for obj in scene.perception.objects:  # sorted leftmost first
            if not self._is_skipped(obj, skipped_xy, skip_radius_m):
                perception = replace(scene.perception, target_id=obj.id)
                plan = plan_object(obj, perception, self.cfg, self.method)
                robot, candidates = robot_grasps(plan, self.calibration)
                return ScenePlan(
                    perception=perception,
                    plan=plan,
                    robot=robot,
                    robot_candidates=candidates,
                    timing_ms=scene.timing_ms,
                )
        return ScenePlan(
            perception=replace(scene.perception, target_id=None),
            plan=None,
            robot=None,
            robot_candidates=(),
            timing_ms=scene.timing_ms,
        )

    def _is_skipped(
        self, obj: DetectedObject, skipped_xy: Sequence[tuple[float, float]], radius_m: float
    ) -> bool:
        xy = self.calibration.px_to_base(np.asarray(obj.centroid_px, dtype=float))
        return is_skipped(xy, skipped_xy, radius_m)
