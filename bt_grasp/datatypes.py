"""The data types every layer shares: trajectories, grasps, camera frames, driver states.

The core's planners make them, the behaviours pass them on and the drivers consume them, so
they live here, apart from the code that computes them, with nothing heavier than NumPy
imported: the driver interfaces (:mod:`bt_grasp.drivers.protocols`) import this module and
not the planners (Pinocchio, SciPy, OpenCV).

Units: m, rad, s, N; poses in the robot base frame, pixels in the full camera frame.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

TAXELS_PER_PAD = 7
PADS = 2


# --------------------------------------------------------------------------- trajectories
@dataclass(frozen=True)
class JointTrajectory:
    """A sampled joint trajectory: N samples of 7 joints at a fixed period.

    ``planned_limits``: the (velocity, acceleration, jerk) limits per joint it was planned
    under (rad/s, rad/s^2, rad/s^3: the arm's published ones times its kind of motion's scales,
    slowed further where the tool's speed cap asked), for a driver whose robot re-plans the
    motion itself (franky) and must do it under the same limits; None when not planned so.

    ``profile_end_s``: when the trajectory begins with one joint-space Ruckig profile (from
    rest to a moving state) that another part follows on from, the time it ends (the approach
    run on into the descent: bt_grasp.blend); a driver that re-plans (franky) sends that part
    as one waypoint, its end state, rather than as knots. None: no such part.
    """

    t_s: np.ndarray  # (N,)
    q_rad: np.ndarray  # (N, 7)
    dq_rad_s: np.ndarray  # (N, 7)
    ddq_rad_s2: np.ndarray  # (N, 7)
    dt_s: float
    planned_limits: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    profile_end_s: float | None = None

    def __post_init__(self) -> None:
        n = len(self.t_s)
        if n < 1:
            raise ValueError("JointTrajectory needs at least one sample")
        for name in ("q_rad", "dq_rad_s", "ddq_rad_s2"):
            a = getattr(self, name)
            if a.shape != (n, 7):
                raise ValueError(f"JointTrajectory.{name} must be ({n}, 7), got {a.shape}")

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    def sample(self, t: float) -> np.ndarray:
        """Joint position at time t (held at the ends), linearly interpolated."""
        if t <= 0.0:
            return self.q_rad[0].copy()
        if t >= self.t_s[-1]:
            return self.q_rad[-1].copy()
        i = int(t / self.dt_s)
        i = min(max(i, 0), len(self.t_s) - 2)
        a = (t - self.t_s[i]) / (self.t_s[i + 1] - self.t_s[i])
        return (1 - a) * self.q_rad[i] + a * self.q_rad[i + 1]

    def sample_velocity(self, t: float) -> np.ndarray:
        """Joint velocity at time t, linearly interpolated: the first sample's before the
        start, zero from the end on (a trajectory ends at rest, and a follower holds there)."""
        n = len(self.t_s)
        if t >= self.t_s[-1] or n == 1:
            return np.zeros(self.dq_rad_s.shape[1])
        if t <= 0.0:
            return self.dq_rad_s[0].copy()
        i = min(int(t / self.dt_s), n - 2)
        a = (t - self.t_s[i]) / (self.t_s[i + 1] - self.t_s[i])
        return self.dq_rad_s[i] + a * (self.dq_rad_s[i + 1] - self.dq_rad_s[i])


# --------------------------------------------------------------------------- grasps
@dataclass(frozen=True)
class GraspTerms:
    slope: float
    centre: float
    width: float


@dataclass(frozen=True)
class ChoiceTerms:
    """The novel planner's terms of a feasible pair, each in [0, 1] (docs/planner.md)."""

    balance: float  # the closing line near the area centroid: little gravity torque about it
    alignment: float  # both contact normals along the closing line
    contact: float  # how much of each pad lies flat on material
    margin: float  # the width and the opening inside the gripper's range
    clearance: float  # free room beyond the fingers' boxes


@dataclass(frozen=True)
class Grasp:
    method: str  # one of bt_grasp.vocabulary.METHODS
    p1_px: tuple[float, float]
    p2_px: tuple[float, float]
    center_px: tuple[float, float]
    width_px: float
    angle_px_rad: float  # direction of the closing line p1 -> p2 in the image, atan2(dv, du)
    rotation_deg: float  # the search rotation that produced it
    score: float
    terms: GraspTerms
    # The opening the gripper is commanded to before it closes (the pre-shape), pixels along
    # the closing line: the contacts' distance plus each finger's verified free room beyond
    # its contact. None: the planner did not say (the tree then opens by its own margin).
    opening_px: float | None = None
    choice: ChoiceTerms | None = None  # the novel planner's terms (its score weighs them)


@dataclass(frozen=True)
class GraspPlan:
    best: Grasp | None
    candidates: tuple[Grasp, ...]  # best first, distinct, up to cfg.top_k, all feasible
    reason: str  # "" when best exists; else why none, for a person


@dataclass(frozen=True)
class RobotGrasp:
    """A grasp in the robot base frame, on the belt plane.

    ``yaw_rad`` is psi in ``[-pi/2, pi/2)`` (TCP rotation ``Rz(psi) @ Rx(pi)``); ``oz_rad`` is
    the thesis's command, ``idle_oz_rad + psi``; ``width_m`` is the contact distance and
    ``opening_m`` the pre-shape opening the planner checked room for (None: not given).
    """

    x_m: float
    y_m: float
    yaw_rad: float
    oz_rad: float
    width_m: float
    opening_m: float | None = None


# --------------------------------------------------------------------------- driver data
class MotionStatus(enum.Enum):
    """What a started motion is doing."""

    IDLE = "idle"  # nothing was started (or it was stopped)
    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"  # a fault ended it; the driver's state() says which


@dataclass(frozen=True)
class Frame:
    """One camera frame: mono8 image (H x W, uint8) and when it was taken."""

    image: np.ndarray
    stamp_s: float
    seq: int

    def __post_init__(self) -> None:
        if self.image.dtype != np.uint8 or self.image.ndim != 2:
            raise ValueError(
                f"Frame.image must be 2-D uint8 (mono8), got {self.image.dtype} {self.image.shape}"
            )


@dataclass(frozen=True)
class ArmState:
    q_rad: np.ndarray  # (7,)
    dq_rad_s: np.ndarray  # (7,)
    moving: bool
    fault: str | None = None  # e.g. "reflex: cartesian_reflex"; None when healthy


@dataclass(frozen=True)
class GripperState:
    width_m: float
    taxels_n: np.ndarray  # (2, 7): pad 0 and pad 1, newtons per taxel
    moving: bool
    fault: str | None = None

    def pad_forces_n(self) -> np.ndarray:
        """Total normal force per pad (2,)."""
        return np.asarray(self.taxels_n, dtype=float).sum(axis=1)
