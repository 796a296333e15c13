"""Joint trajectories (Ruckig, time-optimal and jerk-limited) for the Panda.

The :class:`JointTrajectory` dataclass is the contract between the planner and the arm
drivers: sampled at ``dt_s`` from ``t_s[0] == 0``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class JointTrajectory:
    """A sampled joint trajectory: N samples of 7 joints at a fixed period."""

    t_s: np.ndarray  # (N,)
    q_rad: np.ndarray  # (N, 7)
    dq_rad_s: np.ndarray  # (N, 7)
    ddq_rad_s2: np.ndarray  # (N, 7)
    dt_s: float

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
