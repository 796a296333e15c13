"""Bring-up of a real cell (``bt-grasp doctor``, docs/real_cell.md): every configured device
connected and read through the very drivers a run uses, one row
(:class:`~bt_grasp.drivers.real.bringup_checks.Check`) per thing checked.

Without ``move`` nothing moves: the host's libraries and real time (bringup_checks.py); the arm
(connect, libfranka's robot mode, its active errors, the joints against the arm model's
limits); the camera and the gripper board (bringup_sensors.py). With ``move``, once every check
passed and ``confirm`` said yes: one joint out and back at ``speed_scale`` of the arm's limits,
then the gripper opens, closes and opens.

A device that is not there fails fast. The arm's host is first tried with a plain TCP connect
to libfranka's command port, bounded by ``connect_timeout_s``: libfranka alone waits 60 s for a
host that does not answer, and franky's ``Robot()`` holds the interpreter lock for much of that
wait, which would stall every check after it. Each driver's ``connect()`` then runs on a thread
of its own and is given up after ``connect_timeout_s``; everything after it is bounded by the
drivers' own timeouts. Every connected driver is disconnected at the end, whatever happened,
and a move that fails or is interrupted is stopped.
"""

from __future__ import annotations

import re
import socket
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from bt_grasp.config import CellConfig
from bt_grasp.config.robot import ALL_SCALE_NAMES
from bt_grasp.drivers.protocols import MotionStatus
from bt_grasp.drivers.real.bringup_checks import LIBRARIES, Check, Status, host_checks, verdict
from bt_grasp.drivers.real.bringup_sensors import (
    camera_checks,
    gripper_checks,
    gripper_move_checks,
    run_motion,
)
from bt_grasp.drivers.real.camera import WallClock, make_camera
from bt_grasp.drivers.real.cell import real_gripper
from bt_grasp.drivers.real.franka import make_franka_arm
from bt_grasp.errors import BtGraspError, DriverError, InputError

# A joint is moved only with this much room beyond the motion on the side it moves to.
MOVE_ROOM_MARGIN_RAD = 0.05
# libfranka's command connection (TCP); the robot state comes back over UDP.
FCI_COMMAND_PORT = 1337


@dataclass(frozen=True)
class BringupOptions:
    """How much a bring-up looks at, and what it moves (``bt-grasp doctor``'s options)."""

    connect_timeout_s: float = 5.0
    frames: int = 10  # camera frames grabbed
    sample_s: float = 1.0  # how long the taxel stream is sampled
    move: bool = False
    move_joint: int = 7  # 1..7; the last joint turns the hand in place
    move_rad: float = 0.2
    speed_scale: float = 0.1  # of the arm's published velocity, acceleration and jerk limits

    def __post_init__(self) -> None:
        if not self.connect_timeout_s > 0:
            raise InputError(f"--timeout: must be > 0 s, got {self.connect_timeout_s}")
        if self.frames < 1:
            raise InputError(f"--frames: must be >= 1, got {self.frames}")
        if not self.sample_s > 0:
            raise InputError(f"--sample: must be > 0 s, got {self.sample_s}")
        if not (1 <= self.move_joint <= 7 and 0 < self.move_rad <= 0.5 and 0 < self.speed_scale <= 0.3):
            raise InputError("move: a joint 1..7, at most 0.5 rad, at most 0.3 of the arm's limits")

    def move_text(self) -> str:
        return (
            f"joint {self.move_joint} turns {self.move_rad:.2f} rad and back at {self.speed_scale:.0%} "
            "of the arm's limits; then the gripper opens, closes and opens"
        )


# --------------------------------------------------------------------------- connecting
def connect_within(driver: Any, timeout_s: float) -> tuple[str | None, float]:
    """``driver.connect()`` on a thread of its own, given up after ``timeout_s``: (None, time
    taken) when connected, else (why, time): the driver's error, or "no answer within ...". A
    connect that ends after it was given up is disconnected at once. An error that is not a
    BtGraspError is a bug: raised here."""
    lock, done = threading.Lock(), threading.Event()
    state: dict[str, Any] = {"abandoned": False, "finished": False}

    def work() -> None:
        try:
            driver.connect()
        except BaseException as exc:  # handed to the caller below
            state["error"] = exc
        with lock:
            state["finished"] = True
            late = state["abandoned"] and "error" not in state
        if late:
            driver.disconnect()
        done.set()

    t0 = time.monotonic()
    threading.Thread(target=work, name=f"connect-{type(driver).__name__}", daemon=True).start()
    done.wait(timeout_s)
    took = time.monotonic() - t0
    with lock:
        if not state["finished"]:
            state["abandoned"] = True
            return f"no answer within {timeout_s:g} s", took
    exc = state.get("error")
    if exc is None:
        return None, took
    if isinstance(exc, BtGraspError):
        return str(exc), took
    raise exc


def fci_network_check(host: str, timeout_s: float, port: int = FCI_COMMAND_PORT) -> Check:
    """Whether the control box takes a TCP connection on libfranka's command port (closed at
    once, before any request), within ``timeout_s``."""
    t0 = time.monotonic()
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            took = time.monotonic() - t0
    except ConnectionRefusedError:
        why = f"{host} refused port {port}: is FCI activated in Desk (and the joints unlocked)?"
        return verdict("arm", "network", False, why)
    except TimeoutError:
        why = (
            f"no answer from {host}:{port} within {timeout_s:g} s: is the robot on, its control box's "
            "LAN port cabled to this PC, this PC in the robot's subnet (real.robot_host)?"
        )
        return verdict("arm", "network", False, why)
    except OSError as exc:
        return verdict("arm", "network", False, f"{host}:{port}: {exc.strerror or exc}")
    return verdict("arm", "network", True, f"{host}:{port} answered in {took * 1e3:.1f} ms", {"took_s": took})


# --------------------------------------------------------------------------- the arm
ARM_MODE_ADVICE = {
    "Reflex": "stopped on a reflex (errors below): clear it in Desk, or a run's recovery does",
    "AutomaticErrorRecovery": "recovering from an error: wait, then run the doctor again",
    "UserStopped": "the user stop (external activation device) is pressed: release it",
    "Guiding": "in guiding mode (a pilot button is held): release it",
    "Move": "another controller is moving the arm: one FCI client at a time",
    "Other": "the joints are locked or FCI is off: unlock the brakes, activate FCI in Desk",
}


def arm_checks(arm: Any) -> list[Check]:
    """libfranka's robot mode, its active errors, the joints against the arm model's limits."""
    report = arm.report()  # a DriverError here is the arm's "read" row
    idle = report.mode == "Idle"
    mode = "Idle: ready for commands" if idle else f"{report.mode}: {ARM_MODE_ADVICE.get(report.mode, '')}"
    errors = ", ".join(report.errors) or "none"
    rows = [
        verdict("arm", "mode", idle, mode, {"mode": report.mode}),
        verdict("arm", "errors", not report.errors, errors, {"errors": list(report.errors)}),
    ]
    q = np.asarray(report.q_rad, float)
    lo, hi = arm.limits.q_lower_rad, arm.limits.q_upper_rad
    margin = np.minimum(q - lo, hi - q)
    values = {"q_rad": q.round(5).tolist(), "margin_rad": margin.round(5).tolist()}
    if not np.all(np.isfinite(q)):
        return rows + [verdict("arm", "joint limits", False, "the joint positions could not be read", values)]
    j = int(np.argmin(margin))
    side = "lower" if q[j] - lo[j] <= hi[j] - q[j] else "upper"
    inside = margin[j] >= -arm.motion_cfg.measured_limit_tolerance_rad
    if inside:
        closest = f"joint {j + 1}, {margin[j]:.3f} rad from its {side} limit"
        detail = f"all inside the {arm.cfg.arm}'s; the closest: {closest}"
    else:
        detail = (
            f"joint {j + 1} is {-margin[j]:.4f} rad beyond its {side} limit of the {arm.cfg.arm} "
            f"({lo[j]:.4f} .. {hi[j]:.4f} rad): is real.arm_model right? Else guide the joint back"
        )
    return rows + [verdict("arm", "joint limits", inside, detail, values)]


def arm_move_checks(arm: Any, opts: BringupOptions) -> list[Check]:
    """One joint out by ``move_rad``, to the side with more room, and back, slowly."""
    from bt_grasp.motion import plan_joint_motion

    j, joint = opts.move_joint - 1, f"joint {opts.move_joint}"
    q0 = arm.state().q_rad
    lo, hi = arm.limits.q_lower_rad[j], arm.limits.q_upper_rad[j]
    room = max(hi - q0[j], q0[j] - lo)
    if room < opts.move_rad + MOVE_ROOM_MARGIN_RAD:
        why = f"{room:.3f} rad of room, {opts.move_rad} rad asked for"
        return [verdict("arm", f"{joint} out", False, why)]
    goal = q0.copy()
    goal[j] += opts.move_rad if hi - q0[j] >= q0[j] - lo else -opts.move_rad
    rows: list[Check] = []
    for label, target in (("out", goal), ("back", q0)):
        if rows and rows[-1].status is not Status.PASS:
            rows.append(Check("arm", f"{joint} {label}", Status.SKIP, "the motion out did not succeed"))
            continue
        start = arm.state().q_rad
        traj = plan_joint_motion(start, target, arm.motion_cfg, limits=arm.limits)
        arm.start(traj)
        status, took, fault = run_motion(arm, traj.duration_s + arm.motion_cfg.motion_timeout_s)
        error = float(np.max(np.abs(arm.state().q_rad - target)))
        values = {"planned_s": round(traj.duration_s, 3), "took_s": round(took, 3), "goal_error_rad": error}
        if status is MotionStatus.SUCCEEDED:
            detail = (
                f"{target[j] - start[j]:+.2f} rad in {took:.2f} s (planned {traj.duration_s:.2f} s), "
                f"{error:.4f} rad from the goal"
            )
        else:
            arm.stop()
            detail = f"{status.name.lower()}: {fault}"
        rows.append(verdict("arm", f"{joint} {label}", status is MotionStatus.SUCCEEDED, detail, values))
    return rows


# --------------------------------------------------------------------------- the whole
def bringup_config(cfg: CellConfig, opts: BringupOptions) -> CellConfig:
    """The run's config with the motion slowed to ``speed_scale``: the arm driver then plans,
    and franky executes, the bring-up's motion that slowly."""
    m, s = cfg.motion, opts.speed_scale
    return cfg.with_section("motion", **{n: min(getattr(m, n), s) for n in ALL_SCALE_NAMES})


def run_bringup(
    cfg: CellConfig,
    opts: BringupOptions,
    emit: Callable[[Check], None] = lambda check: None,
    confirm: Callable[[str], bool] = lambda text: False,
    *,
    franka_module: Any = None,
    robot_factory: Callable[..., Any] | None = None,
    serial_factory: Callable[..., Any] | None = None,
    camera: Any = None,
) -> list[Check]:
    """Every check in order, each handed to ``emit`` as it is made; ``confirm(text)`` is asked
    before anything moves. The keyword arguments replace libraries as ``real_cell``'s do."""
    checks: list[Check] = []

    def add(rows: Iterable[Check]) -> None:
        for row in rows:
            checks.append(row)
            emit(row)

    add(host_checks(cfg))
    cfg, real = bringup_config(cfg, opts), cfg.real
    devices = _Devices(opts)
    try:
        arm_lib = LIBRARIES[real.franka_backend].distribution
        network = fci_network_check(real.robot_host, opts.connect_timeout_s)
        add([network])
        if not network.ok:
            add([Check("arm", "connect", Status.SKIP, "needs the network (above)")])
        elif not all(c.ok for c in checks if c.name == arm_lib):
            add([Check("arm", "connect", Status.SKIP, f"needs {arm_lib} (above)")])
        else:
            arm = make_franka_arm(cfg, module=franka_module, robot_factory=robot_factory)
            add(devices.connect("arm", arm, f"{real.franka_backend} to {real.robot_host}", arm_checks))
        try:
            cam = camera if camera is not None else make_camera(real, clock=WallClock())
        except DriverError as exc:
            add([verdict("camera", "connect", False, unprefixed(str(exc)))])
        else:
            source = f"{real.camera_kind} {real.camera_source}"
            add(devices.connect("camera", cam, source, lambda c: camera_checks(c, cfg, opts.frames)))
        gripper = real_gripper(cfg, serial_factory)
        board = f"board on {gripper.port}"
        add(devices.connect("gripper", gripper, board, lambda g: gripper_checks(g, cfg, opts.sample_s)))
        if opts.move:
            add(devices.moves(checks, cfg, confirm))
    finally:
        devices.disconnect()
    return checks


_DRIVER_PREFIX = re.compile(r"^(arm|camera|gripper)( \([a-z_]+\))?: ")


def unprefixed(message: str) -> str:
    """A driver's message without its "gripper: " or "arm (franky): ": the row names the part."""
    return _DRIVER_PREFIX.sub("", message)


class _Devices:
    """The drivers connected so far (disconnected at the end, the last first)."""

    def __init__(self, opts: BringupOptions) -> None:
        self.opts = opts
        self.connected: dict[str, Any] = {}

    def connect(self, part: str, driver: Any, target: str, then: Callable[[Any], list[Check]]) -> list[Check]:
        why, took = connect_within(driver, self.opts.connect_timeout_s)
        seconds = {"took_s": round(took, 3)}
        if why is not None:
            # The driver's own message names the host or port; a silence needs the target.
            why = why if why.startswith(part) else f"{target}: {why}"
            return [verdict(part, "connect", False, unprefixed(why), seconds)]
        self.connected[part] = driver
        try:
            rows = then(driver)
        except DriverError as exc:  # a device that fails while read: its row, then the next device
            rows = [verdict(part, "read", False, unprefixed(str(exc)))]
        return [verdict(part, "connect", True, f"{target} in {took:.2f} s", seconds), *rows]

    def moves(self, checks: list[Check], cfg: CellConfig, confirm: Callable[[str], bool]) -> list[Check]:
        """The moves, once every check so far passed and the user said yes; a failure or an
        interruption stops what was moving."""
        opts = self.opts
        first = [("arm", f"joint {opts.move_joint} out"), ("gripper", "open")]
        failed = sum(not c.ok for c in checks)
        if failed:
            return [Check(p, n, Status.SKIP, f"not moved: {failed} check(s) did not pass") for p, n in first]
        if not confirm(opts.move_text()):
            return [Check(p, n, Status.SKIP, "not moved: not confirmed") for p, n in first]
        arm, gripper = self.connected["arm"], self.connected["gripper"]
        try:
            return [*arm_move_checks(arm, opts), *gripper_move_checks(gripper, cfg)]
        except BtGraspError as exc:  # a plan or a start refused: stopped, and said why
            arm.stop()
            gripper.stop()
            return [verdict("arm", "move", False, str(exc))]
        except BaseException:  # Ctrl-C, or a bug: nothing is left moving
            arm.stop()
            gripper.stop()
            raise

    def disconnect(self) -> None:
        for driver in reversed(list(self.connected.values())):
            driver.disconnect()
        self.connected.clear()
