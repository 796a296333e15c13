"""The simulated gripper: the thesis's two parallel fingers with 7 taxels per pad."""

from __future__ import annotations

import math

import numpy as np

from bt_grasp.datatypes import GripperState, MotionStatus
from bt_grasp.drivers import checks
from bt_grasp.drivers.sim.world import SimWorld
from bt_grasp.errors import DriverError

_WHO = "SimGripper"
# The fingers "still": their opening changing slower than this (m/s), each closing at 2 mm/s.
# Judged on the opening, as a gripper's firmware judges it from its width encoder: the
# outstretched arm's last vibration moves both fingers together on their slides (each 1-3
# mm/s, the opening unchanged), which is not the close still going on.
OPENING_STILL_M_S = 4e-3


class SimGripper:
    """Two parallel fingers, force-limited, with 7 taxels per pad.

    A force-limited servo whose set point moves at ``sim.finger_speed_m_s``; the taxels are
    the touch sensors' readings in newtons. The injected faults drawn per ``close()``:
    ``gripper_no_close`` (the fingers stay put, the command completes), ``taxel_dropout``
    (zeros or noise until the next open) and ``slip`` (handed to the world for the arm's
    next motion).
    """

    def __init__(self, world: SimWorld) -> None:
        self._world = world
        self._status = MotionStatus.IDLE
        self._fault: str | None = None
        self._set = 0.0  # set point: half opening (each pad's distance from the TCP plane)
        self._goal = 0.0
        self._t_cmd = 0.0
        self._still_since = 0.0
        self._taxel_mode: str | None = None  # None, "zero" or "noise" (taxel_dropout)
        self._speed = 0.0
        # Closing: the time both pads have read contact with the fingers still (-1: not yet).
        self._closing = False
        self._contact_since = -1.0
        world.attach(reset=self._reset, control=self._control)

    def _reset(self) -> None:
        """Open, as the world was connected, with the configured closing force."""
        cfg = self._world.cfg
        half_open = cfg.gripper.max_opening_m / 2.0
        self._set = self._goal = half_open
        self._status = MotionStatus.IDLE
        self._fault = None
        self._taxel_mode = None
        self._closing = False
        self._world.set_slip_pending(False)
        self._speed = cfg.sim.finger_speed_m_s / 2.0
        self._world.set_finger_force_limit(cfg.gripper.close_force_n)
        self._world.set_noslip(False)

    # -- Protocol
    def connect(self) -> None:
        self._world.connect()

    def disconnect(self) -> None:
        if self._world.connected:
            self.stop()

    def open(self, width_m: float | None = None) -> None:
        w = self._world
        w.require()
        w.compute.catch_up()
        self._check_idle()
        max_w = w.cfg.gripper.max_opening_m
        # A width beyond the fingers' travel opens them fully (the servo's limit), as before.
        target = (
            max_w
            if width_m is None
            else min(checks.finger_width_m(_WHO, "open width", width_m, math.inf), max_w)
        )
        self._fault = None
        self._taxel_mode = None
        w.set_slip_pending(False)
        w.end_slips()
        w.set_finger_force_limit(w.cfg.gripper.close_force_n)
        w.set_noslip(False)
        # The move starts where the fingers are, as a gripper's firmware plans it from its width
        # encoder: after a close on an object the set point lies inside the object (the close's
        # goal, where the saturated servo presses from), and ramping it out from there would
        # press on at the grip force for width / speed seconds (0.8 s for an 80 mm object)
        # before the fingers moved at all.
        self._set = max(self._set, float(np.mean(w.finger_q())))
        self._begin(target / 2.0)
        self._closing = False

    def close(self, force_n: float, width_m: float = 0.0) -> None:
        w = self._world
        w.require()
        w.compute.catch_up()
        self._check_idle()
        force_n = checks.close_force_n(_WHO, force_n)
        width_m = checks.finger_width_m(_WHO, "close width", width_m, math.inf)
        self._fault = None
        faults = w.faults
        no_close = faults.draw("gripper_no_close")
        if no_close:
            faults.struck("gripper_no_close", "the fingers stay put")
        if faults.draw("taxel_dropout"):
            self._taxel_mode = "zero" if faults.rng("taxel_dropout").random() < 0.5 else "noise"
            faults.struck("taxel_dropout", f"the taxels read {self._taxel_mode} until the next open")
        w.set_slip_pending(faults.draw("slip"))
        w.set_finger_force_limit(float(force_n))
        w.set_noslip(True)  # from now until the next open, the fingers may hold an object
        # No close: the command completes but the fingers stay where they are.
        self._begin(self._set if no_close else min(float(width_m), w.cfg.gripper.max_opening_m) / 2)
        self._closing = not no_close

    def poll(self) -> MotionStatus:
        w = self._world
        now = w.time_s()
        if self._status is MotionStatus.RUNNING:
            settle = w.cfg.sim.finger_settle_s
            limit = w.cfg.gripper.close_timeout_s
            if self._set == self._goal and now - self._still_since >= settle:
                self._status = MotionStatus.SUCCEEDED
            elif now - self._t_cmd > limit:
                self._fault = f"timeout: fingers still moving after {limit} s"
                self._hold_here()
                self._status = MotionStatus.FAILED
        return self._status

    def state(self) -> GripperState:
        w = self._world
        width = float(np.sum(w.finger_q()))
        taxels = w.taxels_n()
        if self._taxel_mode == "zero":
            taxels[:] = 0.0
        elif self._taxel_mode == "noise":
            rng = w.faults.rng("taxel_dropout")
            taxels = np.abs(rng.normal(0.0, w.cfg.sim.taxel_noise_n, taxels.shape))
        return GripperState(
            width_m=width, taxels_n=taxels, moving=self._status is MotionStatus.RUNNING, fault=self._fault
        )

    def stop(self) -> None:
        self._world.require()
        self._world.compute.catch_up()
        if self._status is MotionStatus.RUNNING:
            self._hold_here()
        if self._fault is None:
            self._status = MotionStatus.IDLE

    # -- internals
    def _check_idle(self) -> None:
        if self._status is MotionStatus.RUNNING:
            raise DriverError("SimGripper: a motion is running; stop() it first")

    def _begin(self, goal_half: float) -> None:
        now = self._world.time_s()
        self._contact_since = -1.0
        self._goal = goal_half
        self._t_cmd = now
        self._still_since = now
        self._status = MotionStatus.RUNNING

    def _stop_on_contact(self, now: float) -> None:
        """The close ends on contact, as a grasping gripper's firmware ends it: once both pads
        read more than ``gripper.contact_threshold_n`` (through the taxels' faults, as the
        firmware would read them) with the fingers still for ``sim.finger_settle_s``, the set
        point goes to the goal at once: the force-limited servo then presses with its limit
        and holds it, as at the end of a full close, without ramping the set point through
        the object first (docs/sim_physics.md#the-gripper)."""
        w = self._world
        # The taxels are read (every physics step of a close) only once the fingers are still.
        still = self._opening_still()
        if not (still and float(np.min(self.state().pad_forces_n())) > w.cfg.gripper.contact_threshold_n):
            self._contact_since = -1.0
            return
        if self._contact_since < 0.0:
            self._contact_since = now
        elif now - self._contact_since >= w.cfg.sim.finger_settle_s:
            self._set = self._goal
            self._still_since = self._contact_since
            self._closing = False

    def _opening_still(self) -> bool:
        return abs(float(np.sum(self._world.finger_dq()))) <= OPENING_STILL_M_S

    def _hold_here(self) -> None:
        half = float(np.mean(self._world.finger_q()))
        self._set = self._goal = half

    def _control(self, now: float, dt: float) -> None:
        if self._closing and self._set != self._goal and self._status is MotionStatus.RUNNING:
            self._stop_on_contact(now)
        if self._set != self._goal:
            step = self._speed * dt
            delta = self._goal - self._set
            self._set = self._goal if abs(delta) <= step else self._set + math.copysign(step, delta)
            self._still_since = now
        elif self._status is MotionStatus.RUNNING:
            if not self._opening_still():
                self._still_since = now
        self._world.set_finger_target(self._set)
