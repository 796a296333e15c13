"""The simulated cell: MuJoCo physics behind the same driver Protocols as the real cell.

``SimCell(cfg, seed)`` builds nothing until ``connect()``. Time is physics time: nothing moves
until ``clock.sleep(dt)`` steps the physics, so a tree ticked against the sim is exactly
repeatable for a seed and runs as fast as the machine allows (unless the software's compute is
charged to the clock: ``compute_charge``, below).

The world (:class:`~bt_grasp.drivers.sim.world.SimWorld`: model, objects, time) and its drivers
(each follows :mod:`bt_grasp.drivers.protocols` and the common rules the mocks follow) are
modules of their own; this one puts them together:

- :class:`~bt_grasp.drivers.sim.arm.SimArm`: joint position servos track a JointTrajectory;
- :class:`~bt_grasp.drivers.sim.gripper.SimGripper`: the thesis's two parallel fingers, 2 x 7
  taxels from touch sensors, in newtons;
- :class:`~bt_grasp.drivers.sim.camera.SimCamera`: the fixed top-down mono camera;
- :class:`~bt_grasp.drivers.sim.conveyor.SimConveyor`: a kinematic belt;
- :class:`SimClock`: physics time. It stops while the software computes; with
  ``[sim] compute_charge = "measured"`` the runner charges that compute to it tick by tick
  (trees/pacing.py), the simulator's own work (:meth:`SimCell.simulator_s`) left out.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from bt_grasp.config import CellConfig
from bt_grasp.drivers.protocols import Cell
from bt_grasp.drivers.sim.arm import SimArm
from bt_grasp.drivers.sim.camera import SimCamera
from bt_grasp.drivers.sim.conveyor import SimConveyor
from bt_grasp.drivers.sim.faults import FaultInjector
from bt_grasp.drivers.sim.gripper import SimGripper
from bt_grasp.drivers.sim.objects import OBJECT_NAMES
from bt_grasp.drivers.sim.scene import BuiltScene
from bt_grasp.drivers.sim.world import ObjectTruth, SimError, SimWorld, check_area, check_object_name


class SimClock:
    """Physics time; ``sleep`` steps the physics."""

    def __init__(self, world: SimWorld) -> None:
        self._world = world

    def now_s(self) -> float:
        return self._world.time_s() if self._world.connected else 0.0

    def sleep(self, duration_s: float) -> None:
        self._world.step_for(duration_s)


class SimCell:
    """The MuJoCo cell and its drivers."""

    def __init__(self, cfg: CellConfig | None = None, seed: int = 0) -> None:
        self.cfg = cfg if cfg is not None else CellConfig()
        self.seed = int(seed)
        self.world = SimWorld(self.cfg, self.seed)
        # Built in this order: the world runs their control loops in it (arm, gripper, belt).
        self.camera = SimCamera(self.world)
        self.arm = SimArm(self.world)
        self.gripper = SimGripper(self.world)
        self.conveyor = SimConveyor(self.world)
        self.clock = SimClock(self.world)

    # ------------------------------------------------------------------ lifecycle
    @property
    def connected(self) -> bool:
        return self.world.connected

    def connect(self) -> None:
        """Build and compile the model; the arm at the home pose, the gripper open."""
        self.world.connect()

    def disconnect(self) -> None:
        self.camera.close_renderer()
        self.world.disconnect()

    def as_cell(self) -> Cell:
        """The drivers as a :class:`Cell` for the tree; ``extras["sim"]`` is this object."""
        return Cell(
            camera=self.camera,
            arm=self.arm,
            gripper=self.gripper,
            clock=self.clock,
            conveyor=self.conveyor,
            name="sim",
            extras={"sim": self},
        )

    # ------------------------------------------------------------------ the world's
    @property
    def model(self) -> mujoco.MjModel:
        return self.world.model

    @property
    def data(self) -> mujoco.MjData:
        return self.world.data

    @property
    def scene(self) -> BuiltScene:
        return self.world.scene

    @property
    def faults(self) -> FaultInjector:
        return self.world.faults

    @property
    def compute_charge(self) -> str:
        """Whether the software's compute costs this cell's time: "measured" or "off" (the
        ``[sim] compute_charge`` effect, bt_grasp/config/profile.py); the runner applies it."""
        return self.cfg.sim.effects.compute_charge

    def simulator_s(self) -> float:
        """Wall seconds the simulator has spent on its own work (physics, camera frames): the
        part of a tick's time that is not the software's."""
        return self.world.compute.simulating.total_s

    def meter_compute(self, uncharged: Callable[[], float] | None) -> None:
        """While set, every command to the drivers first runs the physics for ``uncharged()``
        seconds, the software's compute since the last (drivers/sim/compute.py)."""
        self.world.compute.meter(uncharged)

    def step_for(self, duration_s: float) -> int:
        """Run the physics for duration_s (rounded to whole steps, the rest carried over)."""
        return self.world.step_for(duration_s)

    def step(self, n: int = 1) -> None:
        """n physics steps, the drivers' servo loops running at every one."""
        self.world.step(n)

    def spawn(self, objects: list[tuple[str, int]], seed: int | None = None) -> list[ObjectTruth]:
        """Place objects by belt area with a seeded random pose (see SimWorld.spawn)."""
        return self.world.spawn(objects, seed)

    def clear_objects(self) -> None:
        """Park every object (off the cell, no contacts)."""
        self.world.clear_objects()

    def ground_truth(self) -> list[ObjectTruth]:
        """Every spawned object, in spawn-pool order."""
        return self.world.ground_truth()

    def tcp_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The simulated TCP (``panda_hand_tcp``): position (3,) and rotation (3, 3)."""
        return self.world.tcp_pose()


__all__ = [
    "OBJECT_NAMES",
    "ObjectTruth",
    "SimArm",
    "SimCamera",
    "SimCell",
    "SimClock",
    "SimConveyor",
    "SimError",
    "SimGripper",
    "check_area",
    "check_object_name",
]
