"""bt_grasp.drivers.testing: stand-ins for tests and dry runs, kept out of the drivers proper.

Nothing in the cell's normal path imports this package. Scriptable mocks of the driver
Protocols, one module each (:mod:`.mock_arm`, :mod:`.mock_gripper`, :mod:`.mock_camera`,
:mod:`.mock_conveyor`, a whole cell in :mod:`.mock_cell`, the call log and the manual clock in
:mod:`.recording`), and stand-ins for the real robot libraries' network objects
(:mod:`.franka_standins`) and for a live camera's device, its reads paced by the test
(:mod:`.camera_standins`).

Each mock follows its Protocol in :mod:`bt_grasp.drivers.protocols` exactly (the contract suite,
tests/test_driver_contract.py, runs over them), is deterministic, and records every call in
``.calls`` as ``(name, args)`` tuples so a test can assert what a behaviour asked for::

    clock = ManualClock()
    arm = MockArm(clock=clock)                # follows trajectories in the clock's time
    arm.fail_next("reflex: cartesian_reflex", after_polls=2)
    gripper = MockGripper(clock=clock)
    gripper.contact_script([False, True])     # first close: nothing; second: an object
    camera = MockCamera([img, None, img])     # None is a dropped frame
    cell = mock_cell(camera=camera, arm=arm, gripper=gripper, clock=clock)

Common rules (the same as the real drivers'):

* ``poll()`` of a motion returns RUNNING until it ends, then SUCCEEDED; it keeps returning the
  last outcome until the next start or ``stop()``. ``stop()`` ends a motion where it is and
  makes ``poll()`` IDLE; it is safe at any time and repeatedly.
* A fault is visible in ``state().fault`` and makes ``poll()`` FAILED until it is cleared
  (``MockArm.recover()``; for the gripper and conveyor, which have no recover in their
  Protocol, ``clear_fault()`` or the next command).
* Starting a motion while one runs raises :class:`~bt_grasp.errors.DriverError` (a wiring
  mistake: stop first). Starting while faulted does not move and polls FAILED (a domain outcome
  the tree's recovery handles).

Nothing here sleeps or blocks: time only passes when the test (or the runner) calls
``ManualClock.sleep``/``advance``.
"""

from bt_grasp.drivers.testing.mock_arm import DEFAULT_START_TOLERANCE_RAD, Q_READY_RAD, MockArm
from bt_grasp.drivers.testing.mock_camera import MockCamera
from bt_grasp.drivers.testing.mock_cell import mock_cell
from bt_grasp.drivers.testing.mock_conveyor import MockConveyor
from bt_grasp.drivers.testing.mock_gripper import (
    DEFAULT_CONTACT_FORCE_N,
    DEFAULT_MAX_OPENING_M,
    DEFAULT_OBJECT_WIDTH_M,
    CloseOutcome,
    MockGripper,
    contact_taxels,
)
from bt_grasp.drivers.testing.recording import ManualClock

__all__ = [
    "CloseOutcome",
    "DEFAULT_CONTACT_FORCE_N",
    "DEFAULT_MAX_OPENING_M",
    "DEFAULT_OBJECT_WIDTH_M",
    "DEFAULT_START_TOLERANCE_RAD",
    "ManualClock",
    "MockArm",
    "MockCamera",
    "MockConveyor",
    "MockGripper",
    "Q_READY_RAD",
    "contact_taxels",
    "mock_cell",
]
