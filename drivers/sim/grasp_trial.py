"""One grasp executed in the simulated cell, its outcome decided by the physics.

:class:`GraspTrialRunner` holds one connected :class:`~bt_grasp.drivers.sim.cell.SimCell`, its
IK solver and planners, and runs trial after trial on them (the MuJoCo model is built once;
:meth:`SimWorld.reset` puts the world back between trials), so that a campaign can measure
thousands of grasps. A trial takes a grasp as two contact points in the camera's pixels (or
asks the planner for one on a camera frame), and executes it as the tree does, through the
same drivers and the same code: the calibration's pixel -> base conversion
(:meth:`PixelCalibration.grasp_to_robot`), :func:`bt_grasp.motion.plan_pick` (IK and Ruckig),
the gripper's pre-shape, close and taxel check (the threshold of the tree's TactileCheck).
Then the arm lifts, carries the object ``sim.trial_carry_m`` towards the bin and holds still
for the hold time, while the object's pose in the fingers is watched.

What a trial reports (:class:`GraspTrial`): whether the object came up with the fingers, how
long it stayed in them during the hold, how far it slid and turned in them (from the end of
the close to the end of the trial, or to the moment it was lost), the pads' readings at the
taxel check, and the cause of a failure in the project's vocabulary.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from bt_grasp.calibration import PixelCalibration
from bt_grasp.cell_errors import believed_calibration, believed_config
from bt_grasp.config import CellConfig
from bt_grasp.datatypes import Grasp, JointTrajectory, MotionStatus, RobotGrasp
from bt_grasp.drivers.sim.cell import SimCell
from bt_grasp.drivers.sim.placement import check_area, check_object_name
from bt_grasp.drivers.sim.world import ObjectTruth
from bt_grasp.errors import InputError
from bt_grasp.motion import plan_pick, plan_place
from bt_grasp.vocabulary import CAUSE_GRIPPER, CAUSE_IK, CAUSE_OTHER, CAUSE_PERCEPTION, CAUSE_SLIP, METHODS

# A lifted object's base is at least this fraction of the lift height above the belt.
LIFTED_FRACTION = 0.5


@dataclass(frozen=True)
class PixelContacts:
    """Two contact points in full-frame camera pixels: what ``--grasp U1,V1,U2,V2`` gives.

    ``opening_px``: the pre-shape a planner asked for (``Grasp.opening_px``); None opens by the
    gripper's own margin, as for a grasp given by hand.
    """

    p1_px: tuple[float, float]
    p2_px: tuple[float, float]
    opening_px: float | None = None

    @property
    def center_px(self) -> tuple[float, float]:
        return ((self.p1_px[0] + self.p2_px[0]) / 2.0, (self.p1_px[1] + self.p2_px[1]) / 2.0)

    @classmethod
    def parse(cls, text: str) -> PixelContacts:
        """``U1,V1,U2,V2`` (pixels); InputError naming what is wrong."""
        parts = [p.strip() for p in text.split(",")]
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise InputError(f"--grasp: '{text}' is not U1,V1,U2,V2 (four numbers, pixels)") from None
        if len(values) != 4 or not all(math.isfinite(v) for v in values):
            raise InputError(f"--grasp: '{text}' is not U1,V1,U2,V2 (four finite numbers, pixels)")
        u1, v1, u2, v2 = values
        if (u1, v1) == (u2, v2):
            raise InputError("--grasp: the two contacts coincide, there is no closing direction")
        return cls((u1, v1), (u2, v2))

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (*self.p1_px, *self.p2_px)


@dataclass(frozen=True)
class PadReading:
    """The taxels at the check after the close: each pad's total (N) and the 14 taxels."""

    force_n: tuple[float, float]
    taxels_n: tuple[float, ...]  # pad 0's 7 taxels, then pad 1's

    @classmethod
    def of(cls, taxels: np.ndarray) -> PadReading:
        t = np.asarray(taxels, dtype=float)
        return cls(
            force_n=(float(t[0].sum()), float(t[1].sum())), taxels_n=tuple(float(v) for v in t.ravel())
        )


NO_READING = PadReading((0.0, 0.0), (0.0,) * 14)


@dataclass(frozen=True)
class GraspTrial:
    """The outcome of one grasp trial (SI units; the contacts in pixels)."""

    object: str
    area: int
    seed: int
    contacts_px: tuple[float, float, float, float] | None
    robot: RobotGrasp | None
    lifted: bool
    held_s: float
    slip_mm: float
    rotation_deg: float
    dropped: bool
    cause: str | None  # None: held to the end; else a cause of bt_grasp.vocabulary
    detail: str
    pads: PadReading = NO_READING
    cell_time_s: float = 0.0

    @property
    def held(self) -> bool:
        return self.cause is None

    def to_json(self) -> dict[str, Any]:
        robot = None
        if self.robot is not None:
            r = self.robot
            robot = {"x": r.x_m, "y": r.y_m, "yaw": r.yaw_rad, "width_m": r.width_m}
        return {
            "object": self.object,
            "area": self.area,
            "seed": self.seed,
            "grasp_px": list(self.contacts_px) if self.contacts_px is not None else None,
            "robot": robot,
            "lifted": self.lifted,
            "held_s": self.held_s,
            "slip_mm": self.slip_mm,
            "rotation_deg": self.rotation_deg,
            "dropped": self.dropped,
            "cause": self.cause,
            "detail": self.detail,
            "pads": {"force_n": list(self.pads.force_n), "taxels": list(self.pads.taxels_n)},
            "cell_time_s": self.cell_time_s,
        }


@dataclass
class _Watch:
    """The object's pose in the TCP frame at the end of the close, and how it has moved since."""

    p_ref: np.ndarray
    R_ref: np.ndarray
    slip_m: float = 0.0
    rotation_rad: float = 0.0
    lost: bool = False
    lost_at_s: float | None = None
    untouched_since_s: float | None = None


class GraspTrialRunner:
    """Grasp trials on one simulated cell, built once (``with GraspTrialRunner(cfg) as r:``).

    ``run`` is reproducible from its arguments: the world and its random streams are reset
    to the trial's seed before each trial, whatever ran before on the same runner.
    """

    def __init__(self, cfg: CellConfig | None = None) -> None:
        from bt_grasp.kinematics import IKSolver
        from bt_grasp.robot_model import load_panda_arm

        self.cfg = cfg if cfg is not None else CellConfig()
        self.cell = SimCell(self.cfg, seed=0)
        self.cell.connect()
        self.solver = IKSolver(load_panda_arm(self.cfg.real.arm), self.cfg.kinematics)
        self.calibration = PixelCalibration.from_config(self.cfg.calibration)
        self._planners: dict[tuple[str, Any], Any] = {}

    def close(self) -> None:
        self.cell.disconnect()

    def __enter__(self) -> GraspTrialRunner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ one trial
    def place(self, object_name: str, area: int, seed: int = 0) -> ObjectTruth:
        """The world reset to ``seed`` with the object placed as :meth:`run` places it: where a
        trial's object will be (to aim a grasp at it)."""
        check_object_name(object_name)
        check_area(area, len(self.cfg.sim.belt_areas_m))
        self.cell.world.reset(seed)
        return self.cell.spawn([(object_name, area)], seed=seed)[0]

    def run(
        self,
        object_name: str,
        area: int,
        seed: int = 0,
        contacts: PixelContacts | None = None,
        method: str | None = None,
        hold_s: float | None = None,
    ) -> GraspTrial:
        """Spawn ``object_name`` in belt ``area`` (pose drawn from ``seed``) and execute one grasp:
        the given ``contacts``, or the plan of ``method`` ("novel" | "baseline") on a frame."""
        check_object_name(object_name)
        check_area(area, len(self.cfg.sim.belt_areas_m))
        if (contacts is None) == (method is None):
            raise InputError("a grasp trial takes either contacts (--grasp) or a planner (--plan)")
        if method is not None and method not in METHODS:
            raise InputError(f"--plan: '{method}' is not one of {', '.join(METHODS)}")
        hold = self.cfg.sim.trial_hold_s if hold_s is None else float(hold_s)
        if not (math.isfinite(hold) and 0.0 <= hold <= 600.0):
            raise InputError(f"--hold: {hold_s} s must be in [0, 600]")
        cell = self.cell
        self.place(object_name, area, seed)
        try:
            return self._execute(object_name, area, seed, contacts, method, hold)
        finally:
            # Whatever happened, nothing keeps moving after the trial.
            cell.arm.stop()
            cell.gripper.stop()

    def _execute(
        self,
        name: str,
        area: int,
        seed: int,
        contacts: PixelContacts | None,
        method: str | None,
        hold_s: float,
    ) -> GraspTrial:
        cfg, cell = self.cfg, self.cell

        def outcome(cause: str | None, detail: str, **kw: Any) -> GraspTrial:
            return GraspTrial(
                object=name,
                area=area,
                seed=seed,
                contacts_px=None if contacts is None else contacts.as_tuple(),
                robot=robot,
                cause=cause,
                detail=detail,
                cell_time_s=round(cell.clock.now_s(), 9),
                **{
                    "lifted": False,
                    "held_s": 0.0,
                    "slip_mm": 0.0,
                    "rotation_deg": 0.0,
                    "dropped": False,
                    **kw,
                },
            )

        robot: RobotGrasp | None = None
        if method is not None:
            found = self._plan(method)
            if isinstance(found, str):
                return outcome(CAUSE_PERCEPTION, found)
            contacts, robot = found  # the planner's grasp as the tree gets it (ScenePlan.robot)
        else:
            assert contacts is not None
            # grasp_to_robot reads only the contacts, their centre and the opening: PixelContacts's.
            calibration = believed_calibration(self.cfg, self.cell.world.session_errors)
            robot = calibration.grasp_to_robot(cast(Grasp, contacts))
        g = cfg.gripper
        if robot.width_m > g.max_opening_m:
            raise InputError(
                f"--grasp: the contacts are {robot.width_m:.3f} m apart, the gripper opens to "
                f"{g.max_opening_m} m (gripper.max_opening_m)"
            )
        # Pre-shape as the tree's OpenGripper(preshape=True): the planner's opening, else the
        # contacts' width and a margin each side; never wider than fully open.
        opening = (
            robot.opening_m if robot.opening_m is not None else robot.width_m + 2.0 * g.preshape_margin_m
        )
        cell.gripper.open(min(g.max_opening_m, opening))
        if self._wait(cell.gripper.poll, g.close_timeout_s) is not MotionStatus.SUCCEEDED:
            return outcome(CAUSE_GRIPPER, f"pre-shape failed: {cell.gripper.state().fault}")
        # At the grasp height measured from the belt where the session believes it is.
        believed_kin = believed_config(cfg, cell.world.session_errors).kinematics
        pick = plan_pick(self.solver, cell.arm.state().q_rad, robot, believed_kin, cfg.motion)
        if not pick.ok or pick.approach is None or pick.descend is None or pick.lift is None:
            return outcome(CAUSE_IK, f"IK at ({robot.x_m:.3f}, {robot.y_m:.3f}) m: {pick.reason}")
        for segment, traj in (("approach", pick.approach), ("descend", pick.descend)):
            problem = self._move(traj)
            if problem:
                return outcome(CAUSE_OTHER, f"{segment}: {problem}")
        cell.gripper.close(g.close_force_n, 0.0)
        if self._wait(cell.gripper.poll, g.close_timeout_s) is not MotionStatus.SUCCEEDED:
            return outcome(CAUSE_GRIPPER, f"close failed: {cell.gripper.state().fault}")
        taxels = cell.gripper.state().taxels_n
        pads = PadReading.of(taxels)
        if not all(f > g.contact_threshold_n for f in pads.force_n):
            forces = ", ".join(f"{f:.1f}" for f in pads.force_n)
            return outcome(
                CAUSE_GRIPPER,
                f"no contact after closing: pads {forces} N (threshold {g.contact_threshold_n} N)",
                pads=pads,
            )
        watch = self._start_watch()
        problem = self._move(pick.lift, watch)
        z_base = cell.world.ground_truth()[0].z_m
        lifted = z_base > cfg.kinematics.belt_height_m + LIFTED_FRACTION * cfg.kinematics.lift_height_m
        if not lifted or watch.lost:
            return outcome(
                CAUSE_SLIP,
                "the object stayed behind in the lift (squeezed out or slid out of the pads)",
                pads=pads,
                **_moved(watch),
            )
        if problem:
            return outcome(CAUSE_OTHER, f"lift: {problem}", pads=pads, lifted=True, **_moved(watch))
        carry = self._carry_trajectory()
        if isinstance(carry, str):
            return outcome(CAUSE_IK, f"carry: {carry}", pads=pads, lifted=True, **_moved(watch))
        problem = self._move(carry, watch)
        if watch.lost:
            return outcome(
                CAUSE_SLIP, "lost while carried", pads=pads, lifted=True, dropped=True, **_moved(watch)
            )
        if problem:
            return outcome(CAUSE_OTHER, f"carry: {problem}", pads=pads, lifted=True, **_moved(watch))
        t_hold = cell.clock.now_s()
        tick = cfg.tree.tick_period_s
        while cell.clock.now_s() - t_hold < hold_s - 1e-9 and not watch.lost:
            cell.clock.sleep(tick)
            self._observe(watch)
        held_s = round((watch.lost_at_s if watch.lost_at_s is not None else cell.clock.now_s()) - t_hold, 9)
        if watch.lost:
            return outcome(
                CAUSE_SLIP,
                f"dropped {held_s:.2f} s into the hold",
                pads=pads,
                lifted=True,
                dropped=True,
                held_s=held_s,
                **_moved(watch),
            )
        return outcome(None, f"held {held_s:.2f} s", pads=pads, lifted=True, held_s=held_s, **_moved(watch))

    # ------------------------------------------------------------------ steps
    def _plan(self, method: str) -> tuple[PixelContacts, RobotGrasp] | str:
        """The planner's grasp on one camera frame (pixels and base frame), or why there is none."""
        from bt_grasp.scene import ScenePlanner

        # The session's believed calibration (bt_grasp/cell_errors.py): one planner per
        # method and session errors (the ideal cell's are all 0: one per method).
        errors = self.cell.world.session_errors
        planner = self._planners.get((method, errors))
        if planner is None:
            calibration = believed_calibration(self.cfg, errors)
            planner = self._planners[(method, errors)] = ScenePlanner(self.cfg, method, calibration)
        frame = self.cell.camera.grab()
        if frame is None:
            return "the camera dropped the frame"
        scene = planner.plan(frame.image)
        if scene.plan is None or scene.plan.best is None or scene.robot is None:
            return f"no grasp: {scene.plan.reason if scene.plan is not None else 'no object seen'}"
        best = scene.plan.best
        return PixelContacts(best.p1_px, best.p2_px), scene.robot

    def _wait(self, poll: Any, timeout_s: float, watch: _Watch | None = None) -> MotionStatus:
        """Poll every tick (the tree's period) until the motion ends or ``timeout_s`` passes."""
        clock, tick = self.cell.clock, self.cfg.tree.tick_period_s
        t0 = clock.now_s()
        status = poll()
        while status is MotionStatus.RUNNING:
            if clock.now_s() - t0 > timeout_s:
                return MotionStatus.FAILED
            clock.sleep(tick)
            if watch is not None:
                self._observe(watch)
            status = poll()
        return status

    def _move(self, traj: JointTrajectory, watch: _Watch | None = None) -> str:
        """Run one arm trajectory; "" when it arrived, else what went wrong."""
        arm = self.cell.arm
        arm.start(traj)
        status = self._wait(arm.poll, traj.duration_s + self.cfg.motion.motion_timeout_s, watch)
        if status is MotionStatus.SUCCEEDED:
            return ""
        arm.stop()
        return f"arm {status.value}: {arm.state().fault or 'timed out'}"

    def _carry_trajectory(self) -> JointTrajectory | str:
        """A joint motion ``sim.trial_carry_m`` horizontally towards the bin, at the lift height."""
        q = self.cell.arm.state().q_rad
        p, yaw = self.solver.fk(q)
        towards = np.asarray(self.cfg.tree.place_position_m[:2], dtype=float) - p[:2]
        dist = float(np.linalg.norm(towards))
        step = min(self.cfg.sim.trial_carry_m, dist)
        target = np.array([*(p[:2] + towards / max(dist, 1e-9) * step), p[2]])
        mp = plan_place(self.solver, q, target, yaw, self.cfg.motion)
        if not mp.ok or mp.trajectory is None:
            return mp.reason
        return mp.trajectory

    def _relative_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The object's pose in the TCP frame."""
        p_tcp, R_tcp = self.cell.tcp_pose()
        p_obj, R_obj = self.cell.world.object_poses()[0]
        return R_tcp.T @ (p_obj - p_tcp), R_tcp.T @ R_obj

    def _start_watch(self) -> _Watch:
        p, R = self._relative_pose()
        return _Watch(p_ref=p, R_ref=R)

    def _observe(self, watch: _Watch) -> None:
        """Update the slip and turn of the object in the fingers; lost once both pads have not
        touched it for ``sim.trial_lost_s`` (from when they stopped)."""
        if watch.lost:
            return
        now = self.cell.clock.now_s()
        if not self.cell.world.ground_truth()[0].held:
            if watch.untouched_since_s is None:
                watch.untouched_since_s = now
            if now - watch.untouched_since_s >= self.cfg.sim.trial_lost_s - 1e-9:
                watch.lost = True
                watch.lost_at_s = watch.untouched_since_s
            return
        watch.untouched_since_s = None
        p, R = self._relative_pose()
        # The slip: how far the material point that was at the TCP at the close has moved in
        # the fingers (a turn about the closing line through the TCP moves it little).
        point = R @ (watch.R_ref.T @ -watch.p_ref) + p
        watch.slip_m = float(np.linalg.norm(point))
        cos = (float(np.trace(watch.R_ref.T @ R)) - 1.0) / 2.0
        watch.rotation_rad = math.acos(max(-1.0, min(1.0, cos)))


def _moved(watch: _Watch) -> dict[str, float]:
    return {"slip_mm": watch.slip_m * 1e3, "rotation_deg": math.degrees(watch.rotation_rad)}


__all__ = ["GraspTrial", "GraspTrialRunner", "PadReading", "PixelContacts"]
