"""Inverse kinematics of the Panda for top-down grasps (Pinocchio, damped least squares).

A target is a TCP pose in the robot base frame. For a grasp on the belt it is top-down: the
position (x, y, z) and a yaw psi about the vertical, rotation ``Rz(psi) @ Rx(pi)`` (at yaw 0,
q_ready's pose, the TCP points down and the fingers close along the base y axis).

The solver is bounded and explains itself (:class:`IKResult`):
1. A quick reach test, from the model's geometry, classifies targets far beyond the arm as
   ``out_of_reach`` with no iteration at all (the thesis's failures at the belt's far end).
2. Damped least squares on ``log6(T_base_tcp^-1 T_target)`` with the frame Jacobian in the
   LOCAL frame through ``Jlog6`` (Pinocchio's own IK example), with Levenberg-Marquardt
   damping that fades near the target, a bounded step, and limit-aware steps: a joint that
   would leave its range stops at the limit and the others take over its share of the error
   in the same iteration. Every iterate is inside the limits, so a returned configuration
   never is outside them. A run that stops improving ends early (the next seed does better).
3. Seeds: the current configuration first, then at most ``max_restarts`` seeded random ones.
   The equivalent yaw psi + pi (a parallel gripper is symmetric) is tried too, and of the
   solutions found the one nearest the current configuration wins (the smallest motion,
   sum |dq_i|; a yaw that cannot beat a solution in hand is skipped, see ``_solve_targets``).
   A solution for one yaw gives one for the other free when joint 7 can turn by pi (its
   axis is the TCP's z axis).
Failures say why: ``out_of_reach``, ``joint_limits`` (the best attempt ended pinned against a
limit it was pushing into) or ``no_convergence``.

:meth:`IKSolver.toward_posture` moves a solution along the arm's self-motion (the null space
of the TCP Jacobian, the pose held) towards a preferred posture: the pick planner uses it to
offer the elbow-up posture beside the nearest one.

An :class:`IKSolver` owns a Pinocchio ``Data`` buffer: one solver per thread.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dposv  # a 6 x 6 SPD solve without numpy.linalg's overhead

from bt_grasp.config import KinematicsConfig
from bt_grasp.errors import PlanningError
from bt_grasp.robot_model import PandaArmModel

REASONS = ("", "out_of_reach", "joint_limits", "no_convergence")
# The shoulder and the wrist of the reach test: joint 2's origin (it lies on joint 1's axis)
# and joint 6's origin (it lies on joint 7's axis, at a fixed offset from the TCP).
SHOULDER_JOINT = "panda_joint2"
ELBOW_JOINT = "panda_joint4"
WRIST_JOINT = "panda_joint6"


def wrap_angle(a: float) -> float:
    """An angle wrapped into [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def equivalent_yaw(yaw_rad: float) -> float:
    """The yaw a parallel gripper cannot tell from ``yaw_rad``: yaw + pi, wrapped to [-pi, pi)."""
    return wrap_angle(yaw_rad + math.pi)


def top_down_pose(x_m: float, y_m: float, z_m: float, yaw_rad: float) -> pin.SE3:
    """T_base_tcp of a top-down grasp: rotation Rz(yaw) @ Rx(pi), translation (x, y, z)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    # Rz(yaw) @ Rx(pi) written out: x axis (c, s, 0), y axis (s, -c, 0), z axis down.
    rot = np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])
    return pin.SE3(rot, np.array([x_m, y_m, z_m], dtype=float))


def yaw_of(rot: np.ndarray) -> float:
    """Yaw of a TCP rotation: the heading of its x axis projected on the base xy plane."""
    return math.atan2(rot[1, 0], rot[0, 0])


@dataclass(frozen=True)
class IKResult:
    """Outcome of one IK query. On failure ``q_rad`` is the closest configuration found
    (inside the joint limits, never meant to be commanded) or the seed when nothing ran."""

    ok: bool
    q_rad: np.ndarray  # (7,)
    reason: str  # "" | "out_of_reach" | "joint_limits" | "no_convergence"
    position_error_m: float
    yaw_error_rad: float  # |yaw reached - yaw_used|, wrapped
    iterations: int  # DLS iterations over every attempt (0: classified before iterating)
    yaw_used_rad: float  # the yaw solved for: the asked one or its equivalent (+ pi)
    rotation_error_rad: float = 0.0  # full orientation error angle (yaw and tilt)
    attempts: int = 0  # DLS runs (seeds x yaws)

    def __post_init__(self) -> None:
        if self.reason not in REASONS:
            raise ValueError(f"IKResult.reason must be one of {REASONS}, got {self.reason!r}")
        if self.ok != (self.reason == ""):
            raise ValueError("IKResult: ok must be True exactly when reason is empty")
        if np.shape(self.q_rad) != (7,):
            raise ValueError(f"IKResult.q_rad must be (7,), got {np.shape(self.q_rad)}")

    def describe(self) -> str:
        """One line for a person (a behaviour's feedback_message)."""
        if self.ok:
            return (
                f"IK ok: {self.iterations} iterations, error {self.position_error_m * 1e3:.3f} mm,"
                f" yaw {self.yaw_used_rad:+.3f} rad"
            )
        return (
            f"IK {self.reason}: {self.attempts} attempts, {self.iterations} iterations, "
            f"best error {self.position_error_m * 1e3:.1f} mm"
        )


@dataclass(frozen=True)
class _Attempt:
    q: np.ndarray
    converged: bool
    iterations: int
    position_error_m: float
    rotation_error_rad: float
    pinned_at_limit: bool


@dataclass(frozen=True)
class ReachGeometry:
    """Rigid distances of the Panda's chain that bound where the TCP can be (from the model).

    The shoulder (joint 2's origin) is fixed in the base frame. The wrist point (joint 6's
    origin) is at most ``arm_reach_m`` from it: shoulder-elbow plus elbow-wrist, both rigid
    because each joint origin lies on the next joint's axis. Seen from the TCP, the wrist point
    lies on a circle of radius ``wrist_radius_m`` about the TCP's z axis (joint 7's axis),
    ``wrist_height_m`` along that axis (negative: behind the flange, away from the fingers).
    """

    shoulder_m: np.ndarray  # (3,) in the base frame
    arm_reach_m: float
    wrist_radius_m: float
    wrist_height_m: float

    def min_wrist_distance_m(self, T_base_tcp: pin.SE3) -> float:
        """The least shoulder-wrist distance any configuration reaching T_base_tcp needs."""
        axis = T_base_tcp.rotation[:, 2]
        centre = T_base_tcp.translation + self.wrist_height_m * axis
        w = self.shoulder_m - centre
        along = float(w @ axis)
        radial = float(np.linalg.norm(w - along * axis))
        return math.hypot(radial - self.wrist_radius_m, along)

    def may_reach(self, T_base_tcp: pin.SE3) -> bool:
        """False only when no configuration, whatever the joint limits, reaches the pose."""
        return self.min_wrist_distance_m(T_base_tcp) <= self.arm_reach_m


def reach_geometry(arm: PandaArmModel) -> ReachGeometry:
    """Measure the rigid distances of :class:`ReachGeometry` on the model at q = 0."""
    model = arm.model
    data = model.createData()
    q0 = np.zeros(model.nq)
    pin.forwardKinematics(model, data, q0)
    pin.updateFramePlacement(model, data, arm.tcp_frame_id)
    o = {
        name: data.oMi[model.getJointId(name)].translation.copy()
        for name in (SHOULDER_JOINT, ELBOW_JOINT, WRIST_JOINT)
    }
    reach = float(
        np.linalg.norm(o[ELBOW_JOINT] - o[SHOULDER_JOINT]) + np.linalg.norm(o[WRIST_JOINT] - o[ELBOW_JOINT])
    )
    wrist_in_tcp = data.oMf[arm.tcp_frame_id].actInv(o[WRIST_JOINT])
    return ReachGeometry(
        shoulder_m=o[SHOULDER_JOINT],
        arm_reach_m=reach,
        wrist_radius_m=float(math.hypot(wrist_in_tcp[0], wrist_in_tcp[1])),
        wrist_height_m=float(wrist_in_tcp[2]),
    )


class IKSolver:
    """Bounded damped-least-squares IK for the Panda's TCP (see the module docstring)."""

    def __init__(self, arm: PandaArmModel, cfg: KinematicsConfig) -> None:
        self.arm = arm
        self.cfg = cfg
        self._model = arm.model
        self._data = arm.new_data()
        self._frame_id = arm.tcp_frame_id
        if arm.model.frames[self._frame_id].name != cfg.tcp_frame:
            if not arm.model.existFrame(cfg.tcp_frame):
                raise PlanningError(f"kinematics.tcp_frame: the model has no frame {cfg.tcp_frame!r}")
            self._frame_id = arm.model.getFrameId(cfg.tcp_frame)
        self.q_lower_rad = np.asarray(arm.q_lower_rad, dtype=float)
        self.q_upper_rad = np.asarray(arm.q_upper_rad, dtype=float)
        self.geometry = reach_geometry(arm)
        self._eye6 = np.eye(6)
        self._flip_index = _wrist_flip_index(self._model, self._frame_id)

    # ------------------------------------------------------------------ forward kinematics
    def fk_pose(self, q: np.ndarray) -> pin.SE3:
        """T_base_tcp at configuration q (a copy)."""
        q = self._check_q(q, "q")
        pin.forwardKinematics(self._model, self._data, q)
        return pin.SE3(pin.updateFramePlacement(self._model, self._data, self._frame_id))

    def chain_points_m(self, q: np.ndarray) -> np.ndarray:
        """The arm's joint origins, base to wrist, then the TCP (base frame, (8, 3) for the
        Panda): the polyline the arm's links follow at configuration q."""
        T = self.fk_pose(q)  # forward kinematics of every joint, then the TCP frame
        joints = [self._data.oMi[j].translation for j in range(1, self._model.njoints)]
        return np.vstack([*joints, T.translation])

    def fk(self, q: np.ndarray) -> tuple[np.ndarray, float]:
        """TCP position (3,) and yaw at configuration q."""
        T = self.fk_pose(q)
        return T.translation.copy(), yaw_of(T.rotation)

    def tcp_speed_m_s(self, q: np.ndarray, dq: np.ndarray) -> float:
        """The TCP's linear speed (m/s, base frame) at configuration q moving at dq."""
        pin.forwardKinematics(self._model, self._data, np.asarray(q, float), np.asarray(dq, float))
        v = pin.getFrameVelocity(self._model, self._data, self._frame_id, pin.LOCAL_WORLD_ALIGNED)
        return float(np.linalg.norm(v.linear))

    def within_limits(self, q: np.ndarray) -> bool:
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.q_lower_rad) and np.all(q <= self.q_upper_rad))

    # ------------------------------------------------------------------ inverse kinematics
    def solve(
        self,
        x_m: float,
        y_m: float,
        z_m: float,
        yaw_rad: float,
        q_seed: np.ndarray,
        try_equivalent_yaw: bool = True,
        rng_seed: int | None = None,
    ) -> IKResult:
        """A configuration putting the TCP at (x, y, z) pointing down with the given yaw."""
        for name, v in (("x_m", x_m), ("y_m", y_m), ("z_m", z_m), ("yaw_rad", yaw_rad)):
            if not math.isfinite(v):
                raise PlanningError(f"IK target {name} must be finite, got {v!r}")
        yaws = [float(yaw_rad)]
        if try_equivalent_yaw:
            yaws.append(equivalent_yaw(yaw_rad))
        targets = [(y, top_down_pose(x_m, y_m, z_m, y)) for y in yaws]
        return self._solve_targets(targets, q_seed, rng_seed, flip_related=try_equivalent_yaw)

    def solve_pose(self, T_base_tcp: pin.SE3, q_seed: np.ndarray, rng_seed: int | None = None) -> IKResult:
        """A configuration reaching a full 6-D TCP pose (no yaw symmetry assumed)."""
        return self._solve_targets([(yaw_of(T_base_tcp.rotation), T_base_tcp)], q_seed, rng_seed)

    def _solve_targets(
        self,
        targets: list[tuple[float, pin.SE3]],
        q_seed: np.ndarray,
        rng_seed: int | None,
        flip_related: bool = False,
    ) -> IKResult:
        """Solve for any of the targets; ``flip_related``: there are two, the same pose
        turned by pi about the TCP's z axis (yaw and yaw + pi)."""
        q_seed = self._check_q(q_seed, "q_seed")
        # A seed outside the limits (a driver's reading a hair past one) is clipped: the
        # solver itself never leaves the box.
        q_start = np.clip(q_seed, self.q_lower_rad, self.q_upper_rad)
        reachable = [(y, T) for y, T in targets if self.geometry.may_reach(T)]
        if not reachable:
            yaw0, T0 = targets[0]
            gap = self.geometry.min_wrist_distance_m(T0) - self.geometry.arm_reach_m
            return IKResult(
                ok=False,
                q_rad=q_start.copy(),
                reason="out_of_reach",
                position_error_m=float(gap),
                yaw_error_rad=math.nan,
                iterations=0,
                yaw_used_rad=yaw0,
                rotation_error_rad=math.nan,
            )
        # Try first the yaw the TCP is nearest to now; it usually needs the smaller motion.
        R_start = self.fk_pose(q_start).rotation
        turn = {y: _angle_between(R_start, T.rotation) for y, T in reachable}
        reachable.sort(key=lambda yt: turn[yt[0]])
        rng = np.random.default_rng(self.cfg.seed if rng_seed is None else rng_seed)
        iterations = 0
        attempts = 0
        solutions: list[tuple[float, pin.SE3, _Attempt]] = []
        best: tuple[float, pin.SE3, _Attempt] | None = None
        for restart in range(self.cfg.max_restarts + 1):
            q0 = q_start if restart == 0 else rng.uniform(self.q_lower_rad, self.q_upper_rad)
            for yaw, T in reachable:
                # Pruning that cannot change the answer: turning the TCP by an angle a needs
                # sum |dq_i| >= a (each revolute joint turns it by at most |dq_i|), so a yaw
                # whose turn is already more than the motion of a solution in hand loses.
                if solutions and min(_motion(s[2].q, q_start) for s in solutions) <= turn[yaw]:
                    continue
                att = self._dls(T, q0)
                iterations += att.iterations
                attempts += 1
                if att.converged:
                    solutions.append((yaw, T, att))
                    if flip_related:
                        # The twin comes free as the wrist turned by pi; it still gets its own
                        # run (unless pruned): from the seed it may find a nearer posture.
                        other = next((yt for yt in reachable if yt[0] != yaw), None)
                        flipped = self._flipped(att.q, other[1]) if other else None
                        if other is not None and flipped is not None:
                            solutions.append((other[0], other[1], flipped))
                elif best is None or _worse(best[2], att):
                    best = (yaw, T, att)
            if solutions:
                break
        if solutions:
            # The smallest joint motion from where the arm is: a yaw + pi solution that needs
            # a wrist flip loses to a nearby one.
            yaw, T, att = min(solutions, key=lambda s: _motion(s[2].q, q_start))
            return self._result(True, "", yaw, T, att, iterations, attempts)
        assert best is not None
        yaw, T, att = best
        reason = "joint_limits" if att.pinned_at_limit else "no_convergence"
        return self._result(False, reason, yaw, T, att, iterations, attempts)

    def _result(
        self, ok: bool, reason: str, yaw: float, T: pin.SE3, att: _Attempt, iterations: int, attempts: int
    ) -> IKResult:
        reached = self.fk_pose(att.q)
        return IKResult(
            ok=ok,
            q_rad=att.q.copy(),
            reason=reason,
            position_error_m=att.position_error_m,
            yaw_error_rad=abs(wrap_angle(yaw_of(reached.rotation) - yaw)),
            iterations=iterations,
            yaw_used_rad=yaw,
            rotation_error_rad=att.rotation_error_rad,
            attempts=attempts,
        )

    def _flipped(self, q: np.ndarray, T_target: pin.SE3) -> _Attempt | None:
        """The solution for the pose turned by pi about the TCP's z axis, free: the same arm
        with the last joint (whose axis is that z axis) turned by pi, when the limits allow."""
        if self._flip_index is None:
            return None
        i = self._flip_index
        options = [q[i] + math.pi, q[i] - math.pi]
        options = [v for v in options if self.q_lower_rad[i] <= v <= self.q_upper_rad[i]]
        if not options:
            return None
        q_flip = q.copy()
        q_flip[i] = min(options, key=lambda v: abs(v - q[i]))
        cMd = self.fk_pose(q_flip).actInv(T_target)
        pos_err = float(np.linalg.norm(cMd.translation))
        rot_err = float(np.linalg.norm(pin.log3(cMd.rotation)))
        if pos_err > self.cfg.position_tolerance_m or rot_err > self.cfg.yaw_tolerance_rad:
            return None
        return _Attempt(q_flip, True, 0, pos_err, rot_err, False)

    def _dls(self, T_target: pin.SE3, q0: np.ndarray) -> _Attempt:
        """One damped-least-squares run from q0, clipped to the limits every step.

        The loop is written for speed (scalar maths where NumPy's per-call overhead would
        dominate a 6 x 7 problem): 15-20 us an iteration on this machine.
        """
        cfg = self.cfg
        model, data, fid = self._model, self._data, self._frame_id
        lo, hi = self.q_lower_rad, self.q_upper_rad
        eye6 = self._eye6
        pos_tol2, rot_tol2 = cfg.position_tolerance_m**2, cfg.yaw_tolerance_rad**2
        max_step2 = cfg.max_step_rad**2
        keep = 1.0 - cfg.stall_improvement
        q = q0.copy()
        pushing = False  # the last step wanted to take a joint past its limit
        best_err2, best_it = math.inf, 0
        it = 0
        while True:
            pin.computeJointJacobians(model, data, q)  # also the forward kinematics
            cMd = pin.updateFramePlacement(model, data, fid).actInv(T_target)  # target seen from the TCP
            err = pin.log6(cMd).vector
            t = cMd.translation
            pos_err2 = float(t @ t)
            w = err[3:]
            rot_err2 = float(w @ w)
            converged = pos_err2 <= pos_tol2 and rot_err2 <= rot_tol2
            # A run that stopped improving (pinned against a limit, or circling a local
            # minimum) will not converge: it hands the budget to the next seed.
            err2 = float(err @ err)
            if err2 < best_err2 * keep * keep:
                best_err2, best_it = err2, it
            stalled = it - best_it >= cfg.stall_iterations
            if converged or stalled or it == cfg.max_iterations:
                return _Attempt(
                    q,
                    converged,
                    it,
                    math.sqrt(pos_err2),
                    math.sqrt(rot_err2),
                    pinned_at_limit=pushing and not converged,
                )
            # d log6(cMd)/dq = -Jlog6(cMd^-1) J_local: the Gauss-Newton step on the error itself.
            J = pin.Jlog6(cMd.inverse()) @ pin.getFrameJacobian(model, data, fid, pin.LOCAL)
            # Levenberg-Marquardt damping: full far from the target (robust steps), fading
            # with the squared error so the last iterations are Gauss-Newton and converge
            # fast even near a singular configuration.
            damping_eye = max(min(cfg.damping, err2), cfg.min_damping) * eye6
            dq = J.T @ dposv(J @ J.T + damping_eye, err)[1]
            step2 = float(dq @ dq)
            if step2 > max_step2:  # far from the target the linearisation misleads
                dq *= math.sqrt(max_step2 / step2)
            q_prev = q
            q_unclipped = q_prev + dq
            q = np.minimum(np.maximum(q_unclipped, lo), hi)
            out = q != q_unclipped
            pushing = bool(out.any())
            if pushing:
                # Clipping alone wastes the step (the clipped joints' share of the error is
                # simply lost, and a run can sit against a limit for ever). Instead the joints
                # that would leave move only to their limit, and the others take over the
                # rest of the error in the same iteration.
                dq_fixed = np.where(out, q - q_prev, 0.0)  # up to the limit
                J_free = J.copy()
                J_free[:, out] = 0.0
                rest = err - J @ dq_fixed
                dq_free = J_free.T @ dposv(J_free @ J_free.T + damping_eye, rest)[1]
                step2 = float(dq_free @ dq_free)
                if step2 > max_step2:
                    dq_free *= math.sqrt(max_step2 / step2)
                q = np.minimum(np.maximum(q_prev + dq_fixed + dq_free, lo), hi)
            it += 1

    def toward_posture(self, q: np.ndarray, T_target: pin.SE3) -> np.ndarray:
        """q moved along the arm's self-motion towards the configured posture, the pose kept.

        A 7-joint arm reaches a pose along a one-parameter family of configurations (its
        self-motion: the elbow swinging about the shoulder-wrist line). Each step projects
        ``posture_gain * W (posture_target - q)`` into the null space of the TCP Jacobian
        (a motion that leaves the TCP where it is, to first order), then re-converges on
        ``T_target`` with the DLS run; it stops when the steps become negligible or a
        re-convergence fails, and returns the last configuration that reached the pose
        (``q`` itself when none did). Every configuration is within the joint limits.
        ``q`` must reach ``T_target``.
        """
        cfg = self.cfg
        q = self._check_q(q, "q")
        weights = np.asarray(cfg.posture_weights, dtype=float)
        target = np.asarray(cfg.posture_target_rad, dtype=float)
        if len(weights) != len(q) or len(target) != len(q):
            raise PlanningError(f"kinematics.posture_weights / posture_target_rad need {len(q)} joint values")
        model, data, fid = self._model, self._data, self._frame_id
        eye = np.eye(len(q))
        for _ in range(cfg.posture_steps):
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacement(model, data, fid)
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL)
            dq = (eye - np.linalg.pinv(J) @ J) @ (cfg.posture_gain * weights * (target - q))
            if float(np.max(np.abs(dq))) < 1e-4:
                break
            attempt = self._dls(T_target, np.minimum(np.maximum(q + dq, self.q_lower_rad), self.q_upper_rad))
            if not attempt.converged:
                break
            q = attempt.q
        return q

    def _check_q(self, q: np.ndarray, name: str) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self._model.nq,):
            raise PlanningError(f"{name} must have {self._model.nq} joint values, got shape {q.shape}")
        if not np.all(np.isfinite(q)):
            raise PlanningError(f"{name} must be finite")
        return q


def _wrist_flip_index(model: Any, frame_id: int) -> int | None:
    """Index in q of the TCP's parent joint when its axis is the TCP's z axis (the Panda's
    joint 7): turning it by pi turns the TCP by pi about its own z. None otherwise."""
    frame = model.frames[frame_id]
    joint = model.joints[frame.parentJoint]
    if joint.shortname() != "JointModelRZ":
        return None
    placement = frame.placement  # TCP in the joint's frame
    axis_in_joint = placement.rotation[:, 2]
    on_axis = np.allclose(placement.translation[:2], 0.0, atol=1e-12)
    if not (on_axis and np.allclose(axis_in_joint, [0.0, 0.0, 1.0], atol=1e-12)):
        return None
    return int(joint.idx_q)


def _motion(q: np.ndarray, q_from: np.ndarray) -> float:
    """Joint motion between two configurations: sum of |dq_i| (rad), the metric "nearest"
    uses (it bounds the TCP's turn, which makes the yaw pruning exact)."""
    return float(np.sum(np.abs(q - q_from)))


def _angle_between(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Geodesic angle between two rotations (rad)."""
    return float(np.linalg.norm(pin.log3(R_a.T @ R_b)))


def _worse(a: _Attempt, b: _Attempt) -> bool:
    """True when attempt b came closer than a (position first, the orientation as a tie)."""
    return (b.position_error_m, b.rotation_error_rad) < (a.position_error_m, a.rotation_error_rad)
