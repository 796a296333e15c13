"""The grasp planning sections: perception, grasp, calibration, baseline, consistency, stability.

Defaults are the thesis's values (docs/method.md); each section checks itself in
``__post_init__``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from bt_grasp.config.checks import CELL_EXTENT_M, MAX_FRAME_SIDE_PX, require, require_finite, require_in

# A records set larger than this is not one cell's (a cell records a few thousand attempts a day).
MAX_RECORDS = 10_000_000
# The thesis's grid has 3 x 9 x 12 = 324 combinations; 100 times that is hours of fitting.
MAX_GRID_COMBINATIONS = 32_400
MAX_CONSISTENCY_FRAMES = 10_000


# --------------------------------------------------------------------------- perception
@dataclass(frozen=True)
class PerceptionConfig:
    """Thesis 4.1-4.2: mask, blur, threshold, open, contours, grouping."""

    # Region of interest (the belt) in full-frame pixels: (u0, v0, width, height).
    # Default: the belt rectangle of thesis 4.5.1, (556, 935) and 1195 x 166 px.
    roi_px: tuple[int, int, int, int] = (556, 935, 1195, 166)
    frame_width_px: int = 1936
    frame_height_px: int = 1216
    blur_kernel_px: int = 5
    blur_sigma_px: float = 0.0  # 0: OpenCV derives sigma from the kernel size
    threshold: int = 30  # "close to zero": the belt is black, objects lighter
    erode_kernel_px: int = 3
    erode_iterations: int = 2
    dilate_kernel_px: int = 3
    dilate_iterations: int = 2
    min_contour_points: int = 100

    def __post_init__(self) -> None:
        require_finite(self)
        # A frame is allocated at this size (MAX_FRAME_SIDE_PX: the largest camera sensors).
        require_in(self.frame_width_px, "frame_width_px", 1, MAX_FRAME_SIDE_PX)
        require_in(self.frame_height_px, "frame_height_px", 1, MAX_FRAME_SIDE_PX)
        require(len(self.roi_px) == 4, "roi_px", "must be [u0, v0, width, height]")
        u0, v0, w, h = self.roi_px
        require(w > 0 and h > 0, "roi_px", "width and height must be > 0")
        require(u0 >= 0 and v0 >= 0, "roi_px", "origin must be >= 0")
        require(
            u0 + w <= self.frame_width_px and v0 + h <= self.frame_height_px,
            "roi_px",
            f"must lie inside the {self.frame_width_px} x {self.frame_height_px} px frame",
        )
        # The filters work on the ROI: a kernel or sigma larger than its shorter side blurs or
        # erodes the whole belt away (and OpenCV allocates the kernel).
        side = min(w, h)
        require(
            1 <= self.blur_kernel_px <= side and self.blur_kernel_px % 2 == 1,
            "blur_kernel_px",
            f"must be an odd integer in [1, {side}] (the ROI's shorter side)",
        )
        require_in(self.blur_sigma_px, "blur_sigma_px", 0, side)
        require(0 <= self.threshold <= 254, "threshold", "must be in [0, 254]")
        for name in ("erode_kernel_px", "dilate_kernel_px"):
            require_in(getattr(self, name), name, 1, side)
        # Each iteration erodes (dilates) by about half a kernel: more passes than the ROI's
        # side leaves nothing to find.
        for name in ("erode_iterations", "dilate_iterations"):
            require_in(getattr(self, name), name, 0, side)
        # A contour cannot have more points than the ROI has pixels.
        require_in(self.min_contour_points, "min_contour_points", 3, w * h)


# --------------------------------------------------------------------------- grasp
@dataclass(frozen=True)
class GraspConfig:
    """Thesis 4.3: the scored-pair search, plus the physical feasibility filter."""

    rotations: int = 9  # np.linspace(0, 180, rotations + 1)[:-1]
    max_points_per_row: int = 15  # a row with more contour points is a flat side: skipped
    min_width_px: float = 10.0
    max_width_px: float = 100.0  # the fingers' maximum opening in pixels
    tangent_offset: int = 5  # theta_i from the points 5 before and 5 after
    # The author's code rounded each tangent angle to 0.01 rad before converting it to
    # degrees: every angle of ball_slopes.csv is a multiple of 0.01 rad. Off: exact angles.
    round_tangent: bool = True
    tangent_decimals: int = 2  # decimals of the angle in radians when round_tangent
    weights_single: tuple[float, float, float] = (0.5, 0.3, 0.2)  # slope, centre, width
    weights_double: tuple[float, float, float] = (0.4, 0.4, 0.2)
    # Beyond the thesis: physical feasibility of each contact.
    friction_cone_deg: float = 30.0
    # Finger pad extent across the closing line: the pad is 4.1 cm x 3.05 cm; its 4.1 cm side
    # runs down the finger (vertical, unseen from above), so 30.5 mm = 26 px at ~1.185 mm/px.
    pad_length_px: float = 26.0
    pad_depth_px: float = 10.0  # room the finger needs beyond its contact, along the closing line
    # Gap between the pad's first touch and the start of the free-room box. It absorbs the
    # curvature of a hole's wall: a 26 px flat pad sits 3.6 px off a 25 px-radius hole's wall.
    pad_clearance_px: float = 4.0
    top_k: int = 5  # next-best grasps kept for the recoveries
    # Two candidates are the same grasp unless their midpoints are more than
    # distinct_center_px apart or their closing lines differ by more than distinct_angle_deg.
    distinct_center_px: float = 5.0
    distinct_angle_deg: float = 10.0
    # The novel planner's choice (docs/planner.md): the weights of its five terms (balance,
    # alignment, contact, margin, clearance), fitted on the simulated cell's grasp outcomes
    # by docs/planner_fit.py; a pad line lies on material within pad_flat_tol_px of the pad's
    # face; the clearance term looks finger_clearance_px beyond the finger's box.
    choice_weights: tuple[float, float, float, float, float] = (0.3, 0.15, 0.3, 0.15, 0.1)
    pad_flat_tol_px: float = 3.0  # the foam under the pads gives about 3.5 mm
    finger_clearance_px: float = 10.0
    choice_pool: int = 64  # pairs of best bound the novel planner sweeps (docs/planner.md)

    def __post_init__(self) -> None:
        require_finite(self)
        require(1 <= self.rotations <= 3600, "rotations", "must be in [1, 3600]")
        # Lengths in pixels: no grasp, pad or row is longer than a frame's side.
        require_in(self.max_points_per_row, "max_points_per_row", 2, MAX_FRAME_SIDE_PX)
        require_in(self.min_width_px, "min_width_px", 0, MAX_FRAME_SIDE_PX, low_open=True)
        require_in(self.max_width_px, "max_width_px", 0, MAX_FRAME_SIDE_PX, low_open=True)
        require(self.max_width_px > self.min_width_px, "max_width_px", "must be > min_width_px")
        require_in(self.tangent_offset, "tangent_offset", 1, MAX_FRAME_SIDE_PX)
        for name in ("weights_single", "weights_double"):
            w = getattr(self, name)
            require(len(w) == 3 and all(x >= 0 for x in w), name, "must be three weights >= 0")
            require(abs(sum(w) - 1.0) < 1e-6, name, "must sum to 1")
        require(0.0 <= self.friction_cone_deg < 90.0, "friction_cone_deg", "must be in [0, 90)")
        for name in ("pad_length_px", "pad_depth_px", "pad_clearance_px", "distinct_center_px"):
            require_in(getattr(self, name), name, 0, MAX_FRAME_SIDE_PX)
        # The candidates kept are sorted and walked per frame; the recoveries use the first few.
        require_in(self.top_k, "top_k", 1, 1000)
        require(0 <= self.tangent_decimals <= 12, "tangent_decimals", "must be in [0, 12]")
        require(0.0 <= self.distinct_angle_deg <= 90.0, "distinct_angle_deg", "must be in [0, 90]")
        w = self.choice_weights
        require(len(w) == 5 and all(x >= 0 for x in w), "choice_weights", "must be five weights >= 0")
        require(abs(sum(w) - 1.0) < 1e-6, "choice_weights", "must sum to 1")
        require(0.0 <= self.pad_flat_tol_px <= 100.0, "pad_flat_tol_px", "must be in [0, 100]")
        require(0.0 <= self.finger_clearance_px <= 1000.0, "finger_clearance_px", "must be in [0, 1000]")
        require(1 <= self.choice_pool <= 100000, "choice_pool", "must be in [1, 100000]")


# --------------------------------------------------------------------------- calibration
@dataclass(frozen=True)
class CalibrationConfig:
    """Thesis 4.5.1: pixel -> robot base frame on the belt plane.

    x_m = (u - belt_origin_u) * belt_length_m / belt_length_px + base_offset_x_m
    y_m = (v - belt_origin_v) * belt_width_m / belt_width_px + base_offset_y_m
    When ``homography`` is set (3 x 3, row-major, pixels -> metres) it replaces the constants.
    """

    belt_origin_px: tuple[float, float] = (556.0, 935.0)
    belt_length_px: float = 1195.0
    belt_width_px: float = 166.0
    belt_length_m: float = 1.416
    belt_width_m: float = 0.192
    base_offset_x_m: float = -0.481
    base_offset_y_m: float = 0.355
    homography: tuple[tuple[float, float, float], ...] | None = None
    idle_oz_rad: float = math.pi  # Oz of the gripper at yaw 0 (thesis 5.2.2)

    def __post_init__(self) -> None:
        require_finite(self)
        require(len(self.belt_origin_px) == 2, "belt_origin_px", "must be [u, v]")
        for name in ("belt_length_px", "belt_width_px"):
            require_in(getattr(self, name), name, 0, MAX_FRAME_SIDE_PX, low_open=True)
        for name in ("belt_length_m", "belt_width_m"):
            require_in(getattr(self, name), name, 0, CELL_EXTENT_M, low_open=True)
        for name in ("base_offset_x_m", "base_offset_y_m"):
            require_in(getattr(self, name), name, -CELL_EXTENT_M, CELL_EXTENT_M)
        require_in(self.idle_oz_rad, "idle_oz_rad", -2 * math.pi, 2 * math.pi)
        if self.homography is not None:
            ok = len(self.homography) == 3 and all(len(r) == 3 for r in self.homography)
            require(ok, "homography", "must be a 3 x 3 matrix")
            det = _det3(self.homography)
            require(abs(det) > 1e-15, "homography", "must be invertible")


def _det3(m: Any) -> float:
    a, b, c = m
    return (
        a[0] * (b[1] * c[2] - b[2] * c[1])
        - a[1] * (b[0] * c[2] - b[2] * c[0])
        + a[2] * (b[0] * c[1] - b[1] * c[0])
    )


# --------------------------------------------------------------------------- baseline
@dataclass(frozen=True)
class BaselineConfig:
    """Thesis 2.2.3, the previous work's planner (``--method baseline``): RDP shape class,
    centre of mass, PCA orientation.

    ``cv2.approxPolyDP`` runs with epsilon = ``rdp_epsilon_frac`` x the contour's perimeter; a
    contour that keeps at least ``circle_min_vertices`` vertices is a circle, fewer is a
    rectangle (PCA orientation). Measured at 0.02: filled discs of radius 15-60 px keep 8
    vertices, boxes of 25-100 px at any angle 4, so 7 splits them with a margin for noise.
    """

    rdp_epsilon_frac: float = 0.02
    circle_min_vertices: int = 7

    def __post_init__(self) -> None:
        require_finite(self)
        require(0.0 < self.rdp_epsilon_frac < 0.5, "rdp_epsilon_frac", "must be in (0, 0.5)")
        # A contour of MAX_FRAME_SIDE_PX points cannot keep more vertices than that.
        require_in(self.circle_min_vertices, "circle_min_vertices", 4, MAX_FRAME_SIDE_PX)


# --------------------------------------------------------------------------- consistency
@dataclass(frozen=True)
class ConsistencyConfig:
    """Thesis 4.3.1 end, figure 51: the same grasp must come back this many times."""

    required_count: int = 15
    tolerance_px: float = 3.0
    tolerance_rad: float = math.radians(5.0)
    max_frames: int = 60  # give up (FAILURE) after this many frames without a winner

    def __post_init__(self) -> None:
        require_finite(self)
        # Frames are a camera's (the sim renders one in about 50 ms): 10,000 frames is about
        # eight minutes of perception for one object, far beyond any useful wait.
        require_in(self.required_count, "required_count", 1, MAX_CONSISTENCY_FRAMES)
        require_in(self.tolerance_px, "tolerance_px", 0, MAX_FRAME_SIDE_PX)
        require_in(self.tolerance_rad, "tolerance_rad", 0, math.pi)
        require_in(self.max_frames, "max_frames", 1, MAX_CONSISTENCY_FRAMES)
        require(self.max_frames >= self.required_count, "max_frames", "must be >= required_count")


# --------------------------------------------------------------------------- stability
@dataclass(frozen=True)
class StabilityConfig:
    """Thesis 4.4: decision-tree grasp-stability model and the gate."""

    threshold: float = 0.5
    model_path: str | None = None  # None: the model bundled with the package
    # The post-close tactile model (docs/grasp_models.md): "off", "bundled" or a model file;
    # below tactile_threshold the tree re-grasps instead of lifting. Off by default: on the
    # campaign's held-out scenes the bundled model does not beat "always success" (the
    # taxels of a grasp resting on the belt do not yet feel the lever the lift will load).
    tactile_model: str = "off"
    tactile_threshold: float = 0.5
    test_fraction: float = 0.3
    max_depth: tuple[int, ...] = (2, 3, 4)
    min_samples_split: tuple[int, ...] = tuple(range(2, 11))
    min_samples_leaf: tuple[int, ...] = tuple(range(4, 16))
    # Not in the thesis (it used GridSearchCV's default): stratified folds of the grid search.
    cv_folds: int = 5
    # Fewer usable records than this (or fewer of either class than cv_folds after the
    # split) is refused: a grid search on a handful of attempts only fits noise.
    min_records: int = 20

    def __post_init__(self) -> None:
        require_finite(self)
        require(0.0 <= self.threshold <= 1.0, "threshold", "must be in [0, 1]")
        require(0.0 <= self.tactile_threshold <= 1.0, "tactile_threshold", "must be in [0, 1]")
        require(
            isinstance(self.tactile_model, str) and self.tactile_model.strip() != "",
            "tactile_model",
            'must be "bundled", "off" or a model file',
        )
        require(0.0 < self.test_fraction < 1.0, "test_fraction", "must be in (0, 1)")
        # Tree depths beyond 64 split nothing more on three features (and scikit-learn stores
        # depths as int32); sample counts are bounded by the largest records set trained on.
        for name, low, high in (
            ("max_depth", 1, 64),
            ("min_samples_split", 2, MAX_RECORDS),
            ("min_samples_leaf", 1, MAX_RECORDS),
        ):
            grid = getattr(self, name)
            require(
                len(grid) >= 1 and all(low <= v <= high for v in grid),
                name,
                f"must be a non-empty list of integers in [{low}, {high}]",
            )
        n_grid = len(self.max_depth) * len(self.min_samples_split) * len(self.min_samples_leaf)
        require(
            n_grid <= MAX_GRID_COMBINATIONS,
            "max_depth",
            f"the grid has {n_grid} combinations; at most {MAX_GRID_COMBINATIONS}"
            " (each is fitted cv_folds times)",
        )
        require_in(self.cv_folds, "cv_folds", 2, 100)
        require_in(self.min_records, "min_records", 2 * self.cv_folds, MAX_RECORDS)
