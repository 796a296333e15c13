"""AdvanceConveyor: move the belt to bring a new view of the objects (a recovery)."""
from __future__ import annotations

from py_trees.common import Status

from bt_grasp.behaviours import keys
from bt_grasp.behaviours.base import CAUSE_OTHER, CellBehaviour
from bt_grasp.drivers.protocols import MotionStatus


class AdvanceConveyor(CellBehaviour):
    """Advance the belt by ``tree.conveyor_advance_m`` (FAILURE at once when the cell has none).

    The skipped (and faulted) objects travel with the belt, so their remembered positions
    move too.
    """

    READS = (keys.PERCEPTION_SKIPPED, keys.PERCEPTION_FAULTED)
    WRITES = (keys.PERCEPTION_SKIPPED, keys.PERCEPTION_FAULTED)

    def initialise(self) -> None:
        self.started = False
        if self.cell.conveyor is not None:
            self.cell.conveyor.advance(self.cfg.tree.conveyor_advance_m)
            self.started = True

    def update(self) -> Status:
        if self.cell.conveyor is None:
            return self.fail_quietly("the cell has no conveyor")
        status = self.cell.conveyor.poll()
        if status is MotionStatus.RUNNING:
            return self.running(f"advancing the belt {self.cfg.tree.conveyor_advance_m:.2f} m")
        self.started = False
        if status is MotionStatus.SUCCEEDED:
            d = self.cfg.tree.conveyor_advance_m
            for key in (keys.PERCEPTION_SKIPPED, keys.PERCEPTION_FAULTED):
                self.set(key, tuple((x + d, y) for x, y in self.get(key, ())))
            return self.ok(f"belt advanced {d:.2f} m")
        return self.fail(CAUSE_OTHER, f"conveyor {status.value}")

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID and getattr(self, "started", False):
            self.cell.conveyor.stop()
        self.started = False


class ConveyorHelps(CellBehaviour):
    """Condition: the cell has a conveyor, and advancing it keeps the current target within
    the reach (x + advance <= ``tree.conveyor_max_target_x_m``). With no target at all (nothing
    seen) advancing brings new objects: SUCCESS too."""

    READS = (keys.GRASP_CURRENT,)

    def update(self) -> Status:
        if self.cell.conveyor is None:
            return self.fail_quietly("the cell has no conveyor")
        grasp = self.get(keys.GRASP_CURRENT)
        d, limit = self.cfg.tree.conveyor_advance_m, self.cfg.tree.conveyor_max_target_x_m
        if grasp is None:
            return self.ok("no target: advancing brings new objects")
        if grasp.x_m + d > limit:
            return self.fail_quietly(f"the target at x {grasp.x_m:.3f} m would move past "
                                     f"{limit:.3f} m: advancing would not help")
        return self.ok(f"the target moves to x {grasp.x_m + d:.3f} m")
