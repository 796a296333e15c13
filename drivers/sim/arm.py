"""The simulated Panda arm: joint position servos that track a JointTrajectory in sim time."""

from __future__ import annotations

import numpy as np

from bt_grasp.datatypes import ArmState, JointTrajectory, MotionStatus
from bt_grasp.drivers import checks
from bt_grasp.drivers.sim.world import SimWorld
from bt_grasp.errors import DriverError

# An arm "still" for poll(): joint speeds below this (rad/s) once at the trajectory's end.
ARM_STILL_RAD_S = 0.02


class SimArm:
    """The Panda's 7 joints behind position servos with gravity compensation, with velocity
    feed-forward; ``poll()`` is RUNNING until the trajectory's end and the arm within
    ``sim.arm_settle_tolerance_rad`` of it.

    The injected faults: ``arm_reflex`` (drawn per start: the arm faults somewhere in the
    motion) and ``slip`` (drawn by the gripper's close: the object slips out during the next
    motion that carries it).
    """

    def __init__(self, world: SimWorld) -> None:
        self._world = world
        self._status = MotionStatus.IDLE
        self._fault: str | None = None
        self._traj: JointTrajectory | None = None
        self._t0 = 0.0
        self._hold = np.zeros(7)
        self._ff = np.zeros(7)  # kv / kp: velocity feed-forward through a position servo
        self._reflex_at: float | None = None
        self._slip_at: float | None = None
        world.attach(reset=self._reset, control=self._control)

    def _reset(self) -> None:
        """At the home pose the world was connected in, holding it."""
        sim = self._world.cfg.sim
        q = self._world.arm_q()
        self._ff = np.asarray(sim.arm_kv_nms_rad) / np.asarray(sim.arm_kp_nm_rad)
        self._hold = q.copy()
        self._traj = None
        self._status = MotionStatus.IDLE
        self._fault = None
        self._reflex_at = self._slip_at = None
        self._world.set_arm_target(q)

    # -- Protocol
    def connect(self) -> None:
        self._world.connect()

    def disconnect(self) -> None:
        if self._world.connected:
            self.stop()

    def state(self) -> ArmState:
        w = self._world
        dq = w.arm_dq()
        moving = self._status is MotionStatus.RUNNING or bool(np.max(np.abs(dq)) > ARM_STILL_RAD_S)
        return ArmState(q_rad=w.arm_q(), dq_rad_s=dq, moving=moving, fault=self._fault)

    def start(self, trajectory: JointTrajectory) -> None:
        w = self._world
        w.compute.catch_up()
        q = w.arm_q()
        if self._status is MotionStatus.RUNNING:
            raise DriverError("SimArm: a motion is running; stop() it before starting another")
        checks.trajectory("SimArm", trajectory)
        gap = float(np.max(np.abs(trajectory.q_rad[0] - q)))
        tol = w.cfg.sim.arm_start_tolerance_rad
        if gap > tol:
            raise DriverError(
                f"SimArm: trajectory starts {gap:.4f} rad from the current "
                f"configuration (tolerance sim.arm_start_tolerance_rad = {tol})"
            )
        if self._fault is not None:
            self._status = MotionStatus.FAILED  # a faulted arm does not move
            return
        self._traj = trajectory
        self._t0 = w.time_s()
        self._status = MotionStatus.RUNNING
        dur = trajectory.duration_s
        faults = w.faults
        self._reflex_at = self._t0 + faults.when("arm_reflex", dur) if faults.draw("arm_reflex") else None
        self._slip_at = None
        if w.take_pending_slip():
            self._slip_at = self._t0 + faults.when("slip", dur)

    def poll(self) -> MotionStatus:
        w = self._world
        w.require()
        if self._status is MotionStatus.RUNNING and self._traj is not None:
            t = w.time_s() - self._t0
            if t >= self._traj.duration_s:
                settle = w.cfg.sim
                err = float(np.max(np.abs(w.arm_q() - self._traj.q_rad[-1])))
                # Arrived as the real drivers judge it: close enough at the trajectory's end
                # (not yet still: the servos hold the end and pull the arm onto it).
                if err <= settle.arm_settle_tolerance_rad:
                    self._status = MotionStatus.SUCCEEDED
                    self._hold = self._traj.q_rad[-1].copy()
                    self._traj = None
                elif t > self._traj.duration_s + settle.arm_settle_timeout_s:
                    self._fault = (
                        f"tracking: {err:.4f} rad from the trajectory's end "
                        f"{settle.arm_settle_timeout_s} s after it"
                    )
                    self._hold_here()
        return self._status

    def stop(self) -> None:
        self._world.require()
        self._world.compute.catch_up()
        if self._traj is not None:
            self._hold_here()
        if self._fault is None:
            self._status = MotionStatus.IDLE

    def recover(self) -> bool:
        self._world.require()
        self._world.compute.catch_up()
        self._fault = None
        self._traj = None
        self._status = MotionStatus.IDLE
        self._hold = self._world.arm_q()
        return True

    # -- internals
    def _hold_here(self) -> None:
        """Hold the current configuration at once (the servo's new set point)."""
        self._hold = self._world.arm_q()
        self._traj = None
        self._reflex_at = self._slip_at = None
        self._status = MotionStatus.FAILED if self._fault is not None else MotionStatus.IDLE

    def _control(self, now: float, dt: float) -> None:
        w = self._world
        traj = self._traj
        if traj is None:
            w.set_arm_target(self._hold)
            return
        if self._reflex_at is not None and now >= self._reflex_at:
            self._fault = "reflex: cartesian_reflex (injected)"
            w.faults.struck("arm_reflex", "the arm stopped")
            self._hold_here()
            w.set_arm_target(self._hold)
            return
        if self._slip_at is not None and now >= self._slip_at:
            self._slip_at = None
            w.slip_held_objects()
        q_ref, dq_ref = _sample(traj, now - self._t0)
        w.set_arm_target(q_ref + self._ff * dq_ref)


def _sample(traj: JointTrajectory, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity of a trajectory at time t (linear interpolation, held at the end).

    The velocity is JointTrajectory.sample_velocity. The position keeps the form
    q0 + a (q1 - q0), not JointTrajectory.sample's (1 - a) q0 + a q1: the two differ in the
    last bit, and the recorded simulation runs are reproduced bit-for-bit.
    """
    dq = traj.sample_velocity(t)
    n = len(traj.t_s)
    if t >= traj.t_s[-1] or n == 1:
        return traj.q_rad[-1], dq
    if t <= 0.0:
        return traj.q_rad[0], dq
    i = min(int(t / traj.dt_s), n - 2)
    a = (t - traj.t_s[i]) / (traj.t_s[i + 1] - traj.t_s[i])
    return traj.q_rad[i] + a * (traj.q_rad[i + 1] - traj.q_rad[i]), dq
