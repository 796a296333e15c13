"""The simulated cell's side of charging the software's compute to its clock.

The physics stops while the software computes. A compute charge (bt_grasp.trees.pacing, with
``[sim] compute_charge = "measured"``) times the software's work in each tick of the tree and
lets the physics run for it. Two things here keep that honest:

- ``simulating`` (a :class:`Stopwatch`): the wall time of the simulator's own work (physics
  steps, making a camera frame). It happens inside the tick, but it is not the software's,
  and the charge leaves it out.
- :meth:`ComputeMeter.catch_up`: while a charge meters a tick, every command the drivers take
  (an arm's start, stop or recover, a gripper's open, close or stop, the belt's advance or
  stop, a camera grab) first lets the physics run for the software's compute since the last
  one. A command so reaches the cell once the software has computed up to it: the arm does not
  set off along a trajectory during the planning that made it, and a frame grabbed after a
  long computation is exposed after it. A state read (a poll) sees the cell as of the last
  command or the tick's start.
"""

from __future__ import annotations

import time
from collections.abc import Callable


class Stopwatch:
    """The wall time spent inside ``with stopwatch:`` blocks; a block inside another counts
    once, and :attr:`total_s` includes the block running now."""

    def __init__(self) -> None:
        self._done_s = 0.0
        self._depth = 0
        self._t0 = 0.0

    @property
    def total_s(self) -> float:
        running = time.perf_counter() - self._t0 if self._depth else 0.0
        return self._done_s + running

    def __enter__(self) -> None:
        if self._depth == 0:
            self._t0 = time.perf_counter()
        self._depth += 1

    def __exit__(self, *exc: object) -> None:
        self._depth -= 1
        if self._depth == 0:
            self._done_s += time.perf_counter() - self._t0


class ComputeMeter:
    """The simulator's stopwatch, and the software's compute to charge before each command.

    ``step_for(duration_s)`` runs the physics (``SimWorld.step_for``). :meth:`meter` is given a
    function that returns the software's compute not yet charged (and counts it charged), or
    None when nothing is metered (outside a tick, or with the charge off)."""

    def __init__(self, step_for: Callable[[float], object]) -> None:
        self.simulating = Stopwatch()
        self._step_for = step_for
        self._uncharged: Callable[[], float] | None = None

    def meter(self, uncharged: Callable[[], float] | None) -> None:
        self._uncharged = uncharged

    def catch_up(self) -> None:
        """Run the physics for the compute not yet charged (nothing when nothing is metered)."""
        if self._uncharged is None:
            return
        duration_s = self._uncharged()
        if duration_s > 0.0:
            self._step_for(duration_s)
