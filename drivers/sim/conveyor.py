"""The simulated conveyor: a kinematic belt whose resting objects move along +x."""

from __future__ import annotations

from bt_grasp.datatypes import MotionStatus
from bt_grasp.drivers import checks
from bt_grasp.drivers.sim.world import SimWorld
from bt_grasp.errors import DriverError


class SimConveyor:
    """A kinematic belt: objects resting on it move along +x by the commanded distance."""

    def __init__(self, world: SimWorld) -> None:
        self._world = world
        self._status = MotionStatus.IDLE
        self._remaining = 0.0
        self._sign = 1.0
        self._running = False
        self.position_m = 0.0
        world.attach(reset=self._reset, control=self._control)

    def _reset(self) -> None:
        self._status = MotionStatus.IDLE
        self._remaining = 0.0
        self._running = False

    def connect(self) -> None:
        self._world.connect()

    def disconnect(self) -> None:
        if self._world.connected:
            self.stop()

    def advance(self, distance_m: float) -> None:
        self._world.require()
        self._world.compute.catch_up()
        if self._status is MotionStatus.RUNNING:
            raise DriverError("SimConveyor: the belt is moving; stop() it first")
        distance_m = checks.belt_distance_m("SimConveyor", distance_m)
        self._remaining = abs(float(distance_m))
        self._sign = 1.0 if distance_m >= 0 else -1.0
        self._running = self._remaining > 0
        self._status = MotionStatus.RUNNING if self._running else MotionStatus.SUCCEEDED

    def poll(self) -> MotionStatus:
        return self._status

    def stop(self) -> None:
        self._world.compute.catch_up()
        self._running = False
        self._remaining = 0.0
        self._status = MotionStatus.IDLE

    def _control(self, now: float, dt: float) -> None:
        if not self._running:
            return
        step = min(self._world.cfg.sim.belt_speed_m_s * dt, self._remaining)
        self._world.carry_resting_objects(self._sign * step)
        self._remaining -= step
        self.position_m += self._sign * step
        if self._remaining <= 1e-12:
            self._running = False
            self._status = MotionStatus.SUCCEEDED
