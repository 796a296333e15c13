"""The cell's driver interfaces: small Protocols every implementation (sim, mock, real) follows.

Every driver has ``connect()`` (open ports, load models: never in ``__init__``) and
``disconnect()``. Motions are non-blocking: ``start``/``close``/``advance`` begin one, ``poll()``
says how it is going, ``stop()`` halts it at once. Nothing here blocks for longer than one
bounded I/O read; the camera's ``ready()`` says when a ``grab()`` would not block at all.

Units: m, rad, s, N; poses in the robot base frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

# The data the drivers exchange live in bt_grasp.datatypes (NumPy only): importing the
# interfaces does not load the planners (Pinocchio, SciPy). Re-exported from here.
from bt_grasp.datatypes import (
    PADS,
    TAXELS_PER_PAD,
    ArmState,
    Frame,
    GripperState,
    JointTrajectory,
    MotionStatus,
)

__all__ = [
    "PADS",
    "TAXELS_PER_PAD",
    "Arm",
    "ArmState",
    "Camera",
    "Cell",
    "Clock",
    "Conveyor",
    "Frame",
    "Gripper",
    "GripperState",
    "JointTrajectory",
    "MotionStatus",
]


# --------------------------------------------------------------------------- camera
@runtime_checkable
class Camera(Protocol):
    def connect(self) -> None: ...

    def grab(self) -> Frame | None:
        """The newest frame, or None when no frame came (a dropped frame, a timeout).

        When :meth:`ready` is False it waits for the next one (bounded: one device read or
        timeout)."""
        ...

    def ready(self) -> bool:
        """Whether a grab() now returns at once: a frame (or a dropped frame) has come since the
        last grab(). Never blocks; a behaviour that must not wait grabs only when it is True."""
        ...

    def disconnect(self) -> None: ...


# --------------------------------------------------------------------------- arm
@runtime_checkable
class Arm(Protocol):
    def connect(self) -> None: ...

    def state(self) -> ArmState: ...

    def start(self, trajectory: JointTrajectory) -> None:
        """Begin following a joint trajectory; it must start at the current configuration."""
        ...

    def poll(self) -> MotionStatus: ...

    def stop(self) -> None:
        """Halt at once (decelerate within limits); safe to call at any time, repeatedly."""
        ...

    def recover(self) -> bool:
        """Clear a fault; True when the arm is ready again."""
        ...

    def disconnect(self) -> None: ...


# --------------------------------------------------------------------------- gripper
@runtime_checkable
class Gripper(Protocol):
    def connect(self) -> None: ...

    def open(self, width_m: float | None = None) -> None:
        """Begin opening (to the widest opening when width_m is None)."""
        ...

    def close(self, force_n: float, width_m: float = 0.0) -> None:
        """Begin closing towards width_m with at most force_n."""
        ...

    def poll(self) -> MotionStatus: ...

    def state(self) -> GripperState: ...

    def stop(self) -> None: ...

    def disconnect(self) -> None: ...


# --------------------------------------------------------------------------- conveyor
@runtime_checkable
class Conveyor(Protocol):
    def advance(self, distance_m: float) -> None:
        """Begin moving the belt by distance_m (positive: objects move towards +x)."""
        ...

    def poll(self) -> MotionStatus: ...

    def stop(self) -> None: ...


# --------------------------------------------------------------------------- clock
@runtime_checkable
class Clock(Protocol):
    """Time as the cell sees it: wall time on the real cell, physics time in the simulation."""

    def now_s(self) -> float: ...

    def sleep(self, duration_s: float) -> None:
        """Let the cell run for duration_s (the simulation steps its physics)."""
        ...


@dataclass
class Cell:
    """The drivers of one cell, handed to the tree's ``setup()``."""

    camera: Camera
    arm: Arm
    gripper: Gripper
    clock: Clock
    conveyor: Conveyor | None = None
    name: str = "cell"
    extras: dict[str, Any] = field(default_factory=dict)  # e.g. the sim's ground truth oracle
