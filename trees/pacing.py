"""What one tick of the tree costs of the cell's clock: the tick period, and the software's own
compute when the simulated cell charges it.

The runner ticks the tree, then lets the cell run until the next tick (``clock.sleep``). On
the real cell the clock is the wall clock: it runs while the software computes, so compute
costs cell time by nature and the runner adds nothing (:data:`CHARGE_WALL`); it sleeps only
what is left of the period since the tick began, so the tree ticks at its rate and a tick costs
``max(period, compute)`` there too (a fixed-rate loop; sleeping a whole period after each
tick made it period plus compute, and slowed the guard's checks by the compute). The simulated
cell's clock is physics time, which stops while the software computes; with
``[sim] compute_charge = "measured"`` (the realistic profile) each tick is timed and the
physics advanced by that time before the rest of the period, so the world keeps going while the
software thinks (the arm along its trajectory, the belt, the camera's frames) and one tick
costs ``max(period, compute)`` of cell time. With ``"off"`` (the ideal profile) a tick costs
exactly the period, bit for bit as the runner always did.

What is timed is ``tree.tick()`` alone, less the simulator's own work inside it (stepping the
physics while a grab waits for its frame, rendering the frame: ``SimCell.simulator_s``), which
is not the cell software's. Not timed: the views and the tick log, debugging aids that run
after the tick; the ground truth's judging between attempts (the simulator's). The session's
bookkeeping between ticks is microseconds and costs nothing.

Inside a tick, the compute is charged where it happens as far as the cell can tell: before
each command to the simulated drivers (drivers/sim/compute.py), the rest after the tick. The
tick that plans the approach also starts it: the plan's compute runs the physics before the arm
sets off, not while it moves.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from bt_grasp.config.profile import COMPUTE_MEASURED, COMPUTE_OFF
from bt_grasp.drivers.protocols import Clock

# A cell without a simulator (the real cell, the mocks): its own clock, which the runner leaves
# to itself; nothing is charged or counted.
CHARGE_WALL = "wall"


class TickPacer:
    """Ticks the tree and waits out the tick, charging the tick's compute when ``charge`` is
    "measured"; :attr:`charged_s` is what it has charged so far.

    ``simulator_s()``: the simulator's own wall seconds so far (left out of the compute);
    ``meter(uncharged)``: hands the simulated cell, for the length of a tick, the function it
    calls before each command to charge the compute so far (None takes it back)."""

    def __init__(
        self,
        clock: Clock,
        period_s: float,
        charge: str = COMPUTE_OFF,
        simulator_s: Callable[[], float] = lambda: 0.0,
        meter: Callable[[Callable[[], float] | None], None] = lambda uncharged: None,
    ) -> None:
        if charge not in (COMPUTE_MEASURED, COMPUTE_OFF, CHARGE_WALL):
            raise ValueError(f"TickPacer: unknown charge {charge!r}")
        self.clock = clock
        self.period_s = period_s
        self.charge = charge
        self.simulator_s = simulator_s
        self.meter = meter
        self.charged_s = 0.0
        self._tick_s = 0.0  # the last tick's compute
        self._pending_s = 0.0  # of it, what no command inside the tick has charged yet
        self._since_s = (0.0, 0.0)  # (perf_counter, simulator_s) when compute was last charged
        self._started_s = 0.0  # the clock when the last tick began (wall: the rest is slept)

    @property
    def measured(self) -> bool:
        return self.charge == COMPUTE_MEASURED

    def tick(self, tree: Any) -> None:
        if not self.measured:
            self._started_s = self.clock.now_s()
            tree.tick()
            return
        self._tick_s = 0.0
        self._since_s = (time.perf_counter(), self.simulator_s())
        self.meter(self._uncharged)
        try:
            tree.tick()
        finally:
            self.meter(None)
        self._pending_s = self._uncharged()

    def _uncharged(self) -> float:
        """The software's compute since it was last charged (wall time less the simulator's),
        counted as charged from now."""
        now, simulated = time.perf_counter(), self.simulator_s()
        t0, simulated0 = self._since_s
        self._since_s = (now, simulated)
        # The simulator's time is measured inside the same interval: >= 0 but for the last bits.
        compute = max((now - t0) - (simulated - simulated0), 0.0)
        self._tick_s += compute
        return compute

    def wait(self, running: bool) -> None:
        """Let the cell run after a tick: the period while the tree is running (nothing after
        its last tick, as always), and when compute is measured, the tick's compute first.

        Measured, a tick costs ``max(period, compute)``: what its commands already charged,
        then one ``sleep`` of the rest of its compute and of the period. The simulation steps
        whole timesteps and carries the remainder over to the next run of the physics
        (``SimWorld.step_for``), so over a session the physics runs what was charged to within
        one timestep."""
        if not self.measured:
            if not running:
                return
            if self.charge == CHARGE_WALL:
                # What is left of the period: the clock ran through the tick. A clock that
                # stands still while the software computes (a test's) sleeps the whole period.
                rest = self.period_s - (self.clock.now_s() - self._started_s)
                if rest > 0.0:
                    self.clock.sleep(rest)
                return
            self.clock.sleep(self.period_s)
            return
        compute, pending = self._tick_s, self._pending_s
        self._tick_s = self._pending_s = 0.0
        self.charged_s += compute
        cost = max(self.period_s, compute) if running else compute
        rest = cost - (compute - pending)  # less what the tick's commands charged
        if rest > 0.0:
            self.clock.sleep(rest)


def pacer_for(clock: Clock, period_s: float, sim: Any) -> TickPacer:
    """The pacer of a cell: ``sim`` (the simulated cell, None on any other) says whether it
    charges compute, how much of a tick was its own work, and takes the meter."""
    if sim is None:
        return TickPacer(clock, period_s, CHARGE_WALL)
    return TickPacer(clock, period_s, sim.compute_charge, sim.simulator_s, sim.meter_compute)
