"""The simulated world: the MuJoCo model and data, the objects on the belt, time.

:class:`SimWorld` owns the compiled scene (drivers/sim/scene.py) and everything the drivers
share: the joint and actuator addresses, the object pool, the pending fault of a grasp. The
drivers (``arm.py``, ``gripper.py``, ``camera.py``, ``conveyor.py``) talk to it only through
its public methods, and attach to it two callbacks each: ``reset`` (after every connect) and
``control`` (before every physics step, in the order they attached). Nothing is built until
:meth:`SimWorld.connect`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from bt_grasp.cell_errors import SessionErrors, draw_session_errors
from bt_grasp.config import CellConfig
from bt_grasp.datatypes import PADS, TAXELS_PER_PAD
from bt_grasp.drivers.sim.compute import ComputeMeter
from bt_grasp.drivers.sim.faults import FaultInjector
from bt_grasp.drivers.sim.handles import Handles, Instance
from bt_grasp.drivers.sim.objects import object_spec
from bt_grasp.drivers.sim.placement import Footprint, SimError, check_area, check_object_name, draw_poses
from bt_grasp.drivers.sim.scene import (
    BIN_INNER_HALF_M,
    BIN_WALL_HEIGHT_M,
    CAMERA_NAME,
    OBJECT_AFFINITY,
    OBJECT_BIT,
    PAD_BIT,
    BuiltScene,
)
from bt_grasp.drivers.sim.spreads import Factors, apply_factors, draw_factors
from bt_grasp.errors import DriverError

# An object rests on the belt when its base is within this of the belt plane.
ON_BELT_TOLERANCE_M = 0.01
# Spawned objects start this far above the belt (so they settle instead of interpenetrating).
SPAWN_LIFT_M = 0.0005
# The object spreads' own random stream (docs/realistic_cell.md#object-spreads): apart from
# placement, faults and camera noise, so that turning them on changes no other draw.
SPREAD_STREAM = 3000

ResetHook = Callable[[], None]
ControlHook = Callable[[float, float], None]  # (physics time s, timestep s)


@dataclass(frozen=True)
class ObjectTruth:
    """Where one spawned object really is (robot base frame, m and rad).

    x, y: its footprint centroid; z: its base (the belt plane when it rests on the belt);
    yaw: its rotation about the vertical, in [-pi, pi). ``area``: the belt area its x lies in
    (None when it is off the belt). ``held``: touched by both pads. ``speed_m_s``: how fast its
    centre moves (a ball still rolling is not where it will end up).
    """

    name: str
    area: int | None
    x_m: float
    y_m: float
    z_m: float
    yaw_rad: float
    on_belt: bool
    in_bin: bool
    held: bool
    speed_m_s: float = 0.0


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class SimWorld:
    """The MuJoCo world of the simulated cell: physics, objects, time, the drivers' plumbing."""

    def __init__(self, cfg: CellConfig, seed: int) -> None:
        self.cfg = cfg
        self.seed = int(seed)
        self.faults = FaultInjector(cfg.faults, self.seed, clock=self._log_time_s)
        self._rng = np.random.default_rng([self.seed, 1000])
        self._spread_rng = np.random.default_rng([self.seed, SPREAD_STREAM])
        # The session's measurement errors: what the software will believe (bt_grasp.cell_errors).
        self.session_errors: SessionErrors = draw_session_errors(cfg.sim.effects, self.seed)
        self._h: Handles | None = None
        self._resets: list[ResetHook] = []
        self._controls: list[ControlHook] = []
        self._step_debt_s = 0.0
        # The simulator's own wall time, and the software's compute charged before each
        # command when a compute charge meters it (drivers/sim/compute.py); off, it changes
        # no physics.
        self.compute = ComputeMeter(self.step_for)
        # A slip fault drawn at a close, waiting for the next arm motion that carries the object.
        self._slip_pending = False

    def attach(self, reset: ResetHook, control: ControlHook | None = None) -> None:
        """A driver's hooks: ``reset()`` after every connect, ``control(t, dt)`` before every step."""
        self._resets.append(reset)
        if control is not None:
            self._controls.append(control)

    # ------------------------------------------------------------------ lifecycle
    @property
    def connected(self) -> bool:
        return self._h is not None

    def require(self) -> None:
        """Refuse (DriverError) a world that is not connected."""
        self._live()

    def _live(self) -> Handles:
        if self._h is None:
            raise DriverError("SimCell: not connected (call connect() first)")
        return self._h

    @property
    def model(self) -> mujoco.MjModel:
        return self._live().model

    @property
    def data(self) -> mujoco.MjData:
        return self._live().data

    @property
    def scene(self) -> BuiltScene:
        return self._live().scene

    def connect(self) -> None:
        """Build and compile the model; the arm at the home pose, the gripper open."""
        if self._h is not None:
            return
        self._h = Handles.build(self.cfg)
        self._start()

    def reset(self, seed: int | None = None) -> None:
        """Back to the state connect() leaves (every object parked, the arm at home, the
        gripper open, time 0) without rebuilding the model: what a run of many trials on one
        cell does between trials. With ``seed``, every random stream of the world and its
        drivers starts again from it, as in a world built with that seed."""
        h = self._live()
        if seed is not None:
            self.seed = int(seed)
        self.faults = FaultInjector(self.cfg.faults, self.seed, clock=self._log_time_s)
        self._rng = np.random.default_rng([self.seed, 1000])
        self._spread_rng = np.random.default_rng([self.seed, SPREAD_STREAM])
        self.session_errors = draw_session_errors(self.cfg.sim.effects, self.seed)
        self._step_debt_s = 0.0
        self._slip_pending = False
        mujoco.mj_resetData(h.model, h.data)
        self._start()

    def _start(self) -> None:
        h = self._live()
        for inst in h.instances:
            self._park(inst)
        h.data.qpos[h.arm_qadr] = np.asarray(self.cfg.motion.home_q_rad, dtype=float)
        h.data.qpos[h.finger_qadr] = self.cfg.gripper.max_opening_m / 2.0
        mujoco.mj_forward(h.model, h.data)
        for reset in self._resets:
            reset()

    def disconnect(self) -> None:
        self._h = None

    # ------------------------------------------------------------------ time
    def _log_time_s(self) -> float:
        """The fault log's clock: physics time, 0 before the world is built."""
        return self.time_s() if self._h is not None else 0.0

    def time_s(self) -> float:
        return float(self._live().data.time)

    def timestep_s(self) -> float:
        return float(self._live().model.opt.timestep)

    def step_for(self, duration_s: float) -> int:
        """Run the physics for duration_s (rounded to whole steps, the rest carried over)."""
        if duration_s < 0:
            raise ValueError(f"SimClock: cannot go back in time ({duration_s} s)")
        dt = self._live().model.opt.timestep
        self._step_debt_s += duration_s
        n = int(math.floor(self._step_debt_s / dt + 1e-9))
        self._step_debt_s -= n * dt
        self.step(n)
        return n

    def step(self, n: int = 1) -> None:
        """n physics steps, the drivers' control loops running before every one."""
        h = self._live()
        m, d = h.model, h.data
        dt = m.opt.timestep
        controls = tuple(self._controls)
        with self.compute.simulating:
            for _ in range(n):
                for control in controls:
                    control(d.time, dt)
                mujoco.mj_step(m, d)

    # ------------------------------------------------------------------ the arm's joints
    def arm_q(self) -> np.ndarray:
        h = self._live()
        return h.data.qpos[h.arm_qadr].copy()

    def arm_dq(self) -> np.ndarray:
        h = self._live()
        return h.data.qvel[h.arm_vadr].copy()

    def set_arm_target(self, q: np.ndarray) -> None:
        """The joint position servos' set points."""
        h = self._live()
        h.data.ctrl[h.arm_act] = q

    # ------------------------------------------------------------------ the fingers
    def finger_q(self) -> np.ndarray:
        """Each finger's distance from the TCP plane (m), pad 0 then pad 1."""
        h = self._live()
        return h.data.qpos[h.finger_qadr].copy()

    def finger_dq(self) -> np.ndarray:
        h = self._live()
        return h.data.qvel[h.finger_vadr].copy()

    def set_finger_target(self, half_opening_m: float) -> None:
        h = self._live()
        h.data.ctrl[h.finger_act] = half_opening_m

    def set_noslip(self, on: bool) -> None:
        """MuJoCo's no-slip pass on (``sim.noslip_iterations``) or off.

        The gripper turns it on from a close to the next open: a held object is the only one
        under a lasting tangential load (its weight along the pads), which the soft friction
        model lets creep. Objects resting on the flat belt or in the bin carry none, and the
        pass over their contacts would cost up to 5x in steps per second for nothing
        (docs/sim_physics.md#no-slip)."""
        self._live().model.opt.noslip_iterations = self.cfg.sim.noslip_iterations if on else 0

    def set_finger_force_limit(self, force_n: float) -> None:
        h = self._live()
        h.model.actuator_forcerange[h.finger_act] = (-force_n, force_n)

    def taxels_n(self) -> np.ndarray:
        """What the pads really feel (2, 7), newtons: each taxel the load of the contacts on its
        own geom along the pad's normal (what a pressure sensor under foam measures).

        Every contact belongs to one taxel, so a contact at the gap between two taxels is
        counted once; and a pad's sum is the force it presses with, whatever the contacts'
        own normals (an edge lodged between two taxels touches both at a slant).
        """
        h = self._live()
        d = h.data
        n = d.ncon
        if n == 0:
            return np.zeros((PADS, TAXELS_PER_PAD))
        c = d.contact
        t1, t2 = h.taxel_of_geom[c.geom1[:n]], h.taxel_of_geom[c.geom2[:n]]
        taxel = np.where(t1 >= 0, t1, t2)
        rows = c.efc_address[:n]
        use = (taxel >= 0) & (rows >= 0)  # a pad's contact, active in the solver
        if not np.any(use):
            return np.zeros((PADS, TAXELS_PER_PAD))
        taxel, rows = taxel[use], rows[use]
        # Elliptic cones (build_scene): a contact's rows are its normal, then its two tangent
        # forces, in the contact frame (frame rows: normal, tangent 1, tangent 2).
        frame = c.frame[:n][use].reshape(-1, 3, 3)
        local = np.stack([d.efc_force[rows], d.efc_force[rows + 1], d.efc_force[rows + 2]], axis=1)
        force = np.einsum("ci,cij->cj", local, frame)
        # Each pad's normal: its finger's sliding axis (world frame).
        axes = d.xmat[h.finger_body].reshape(PADS, 3, 3)[:, :, 1]
        load = np.abs(np.einsum("cj,cj->c", force, axes[taxel // TAXELS_PER_PAD]))
        sums = np.bincount(taxel, weights=load, minlength=PADS * TAXELS_PER_PAD)
        return sums.reshape(PADS, TAXELS_PER_PAD)

    def object_poses(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Every spawned object's body pose, position (3,) and rotation (3, 3), in the order of
        :meth:`ground_truth`."""
        h = self._live()
        d = h.data
        return [
            (d.xpos[i.body_id].copy(), d.xmat[i.body_id].reshape(3, 3).copy())
            for i in h.instances
            if i.active
        ]

    def tcp_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The simulated TCP (``panda_hand_tcp``): position (3,) and rotation (3, 3)."""
        h = self._live()
        return (h.data.xpos[h.tcp_body].copy(), h.data.xmat[h.tcp_body].reshape(3, 3).copy())

    # ------------------------------------------------------------------ the camera
    def new_renderer(self, width_px: int, height_px: int) -> mujoco.Renderer:
        return mujoco.Renderer(self._live().model, height=height_px, width=width_px)

    def render_camera(self, renderer: mujoco.Renderer) -> np.ndarray:
        """An RGB picture of the belt camera (rows as OpenGL reads them: bottom first)."""
        renderer.update_scene(self._live().data, camera=CAMERA_NAME)
        return renderer.render()

    # ------------------------------------------------------------------ the slip fault
    def set_slip_pending(self, pending: bool) -> None:
        """A close drew (or did not draw) the slip fault; an open clears it."""
        self._slip_pending = pending

    def take_pending_slip(self) -> bool:
        """At the start of an arm motion: whether a drawn slip strikes during it (it needs an
        object in the fingers). A slip taken is no longer pending."""
        if self._slip_pending and self._held_instances():
            self._slip_pending = False
            return True
        return False

    def slip_held_objects(self) -> None:
        """Every object in the fingers starts slipping out of them."""
        held = self._held_instances()
        self.faults.struck("slip", ", ".join(i.entry.name for i in held) or "nothing held")
        for inst in held:
            self._set_slipping(inst, True)

    def end_slips(self) -> None:
        """Slipping objects collide with the pads again (the fingers opened)."""
        for inst in self._live().instances:
            if inst.slipping:
                self._set_slipping(inst, False)

    # ------------------------------------------------------------------ the belt
    def carry_resting_objects(self, dx_m: float) -> None:
        """Move every object resting on the belt by dx_m along x (the belt's motion); an object
        in the fingers stays with the fingers."""
        h = self._live()
        d = h.data
        sim, zb = self.cfg.sim, self.cfg.kinematics.belt_height_m
        (x0, x1), (y0, y1) = sim.belt_x_range_m, sim.belt_y_range_m
        held = self._held_bodies()
        for inst in h.instances:
            if not inst.active or inst.body_id in held:
                continue
            x, y, z = d.qpos[inst.qpos_adr : inst.qpos_adr + 3]
            # Resting on the belt: the base near the belt plane, over the belt.
            if x0 <= x <= x1 and y0 <= y <= y1 and abs(z - zb) <= ON_BELT_TOLERANCE_M:
                d.qpos[inst.qpos_adr] += dx_m

    # ------------------------------------------------------------------ objects
    def _park(self, inst: Instance) -> None:
        h = self._live()
        m, d = h.model, h.data
        m.geom_contype[inst.geom_ids] = 0
        m.geom_conaffinity[inst.geom_ids] = 0
        m.body_gravcomp[inst.body_id] = 1.0
        d.qpos[inst.qpos_adr : inst.qpos_adr + 3] = inst.entry.park_xyz_m
        d.qpos[inst.qpos_adr + 3 : inst.qpos_adr + 7] = (1.0, 0.0, 0.0, 0.0)
        d.qvel[inst.qvel_adr : inst.qvel_adr + 6] = 0.0
        inst.active = False
        inst.slipping = False

    def _activate(self, inst: Instance, x: float, y: float, yaw: float) -> None:
        h = self._live()
        m, d = h.model, h.data
        m.geom_contype[inst.geom_ids] = OBJECT_BIT
        m.geom_conaffinity[inst.geom_ids] = OBJECT_AFFINITY
        m.body_gravcomp[inst.body_id] = 0.0
        z = self.cfg.kinematics.belt_height_m + SPAWN_LIFT_M
        d.qpos[inst.qpos_adr : inst.qpos_adr + 3] = (x, y, z)
        d.qpos[inst.qpos_adr + 3 : inst.qpos_adr + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        d.qvel[inst.qvel_adr : inst.qvel_adr + 6] = 0.0
        inst.active = True
        inst.slipping = False
        if self.cfg.sim.effects.object_spread:
            self._spread(inst)

    def _spread(self, inst: Instance) -> None:
        """This spawn's object with its own size, mass and friction (drivers/sim/spreads.py)."""
        inst.factors = draw_factors(self._spread_rng, self.cfg.sim.effects)
        apply_factors(self._live().model, inst.built, inst.factors)

    def object_factors(self) -> list[Factors]:
        """Every spawned object's (size, mass, friction) factors, in :meth:`ground_truth`'s
        order (all 1 unless the object spreads are on)."""
        return [i.factors for i in self._live().instances if i.active]

    def _set_slipping(self, inst: Instance, slipping: bool) -> None:
        """A slipping object does not collide with the pads (it falls out of the grasp)."""
        aff = OBJECT_AFFINITY & ~PAD_BIT if slipping else OBJECT_AFFINITY
        self._live().model.geom_conaffinity[inst.geom_ids] = aff
        inst.slipping = slipping

    def spawn(self, objects: list[tuple[str, int]], seed: int | None = None) -> list[ObjectTruth]:
        """Place objects by belt area with a seeded random pose, apart from each other.

        ``objects``: (name, area) pairs, area 1..4 (area 1 at the belt's far end). Raises
        :class:`SimError` for an unknown name or area, or when no free spot is found.
        """
        h = self._live()
        areas = self.cfg.sim.belt_areas_m
        for name, area in objects:
            check_object_name(name)
            check_area(area, len(areas))
        rng = np.random.default_rng(seed) if seed is not None else self._rng
        chosen: list[Instance] = []
        for name, _ in objects:
            inst = next(
                (i for i in h.instances if i.entry.name == name and not i.active and i not in chosen),
                None,
            )
            if inst is None:
                limit = self.cfg.sim.instances_per_object
                raise SimError(
                    f"no free {name}: at most {limit} of each object at once (sim.instances_per_object)"
                )
            chosen.append(inst)
        existing = [
            Footprint.of(t.name, t.x_m, t.y_m, t.yaw_rad, object_spec(t.name, self.cfg.sim))
            for t in self.ground_truth()
        ]
        poses = draw_poses(objects, existing, rng, self.cfg.sim)
        for inst, (x, y, yaw) in zip(chosen, poses):
            self._activate(inst, x, y, yaw)
        mujoco.mj_forward(h.model, h.data)
        self.step_for(self.cfg.sim.spawn_settle_s)
        held = self._held_bodies()
        return [self._truth(i, held) for i in chosen]

    def clear_objects(self) -> None:
        """Park every object (off the cell, no contacts)."""
        h = self._live()
        for inst in h.instances:
            self._park(inst)
        mujoco.mj_forward(h.model, h.data)

    def ground_truth(self) -> list[ObjectTruth]:
        """Every spawned object, in spawn-pool order."""
        held = self._held_bodies()
        return [self._truth(i, held) for i in self._live().instances if i.active]

    def _held_bodies(self) -> set[int]:
        """Bodies touched by both pads."""
        h = self._live()
        d, m = h.data, h.model
        touched: dict[int, set[int]] = {}
        pads = h.pad_of_geom
        for c in range(d.ncon):
            g1, g2 = int(d.contact.geom1[c]), int(d.contact.geom2[c])
            for ga, gb in ((g1, g2), (g2, g1)):
                if ga in pads:
                    touched.setdefault(int(m.geom_bodyid[gb]), set()).add(pads[ga])
        return {b for b, s in touched.items() if len(s) == PADS}

    def _truth(self, inst: Instance, held: set[int] | None = None) -> ObjectTruth:
        d = self._live().data
        held = self._held_bodies() if held is None else held
        x, y, z = (float(v) for v in d.xpos[inst.body_id])
        rot = d.xmat[inst.body_id].reshape(3, 3)
        yaw = _wrap(math.atan2(rot[1, 0], rot[0, 0]))
        is_held = inst.body_id in held
        sim, zb = self.cfg.sim, self.cfg.kinematics.belt_height_m
        on_belt = (
            not is_held
            and sim.belt_x_range_m[0] <= x <= sim.belt_x_range_m[1]
            and sim.belt_y_range_m[0] <= y <= sim.belt_y_range_m[1]
            and abs(z - zb) <= ON_BELT_TOLERANCE_M
        )
        area = None
        if on_belt:
            area = next((k + 1 for k, (lo, hi) in enumerate(sim.belt_areas_m) if lo <= x <= hi), None)
        px, py, _ = self.cfg.tree.place_position_m
        in_bin = (
            abs(x - px) <= BIN_INNER_HALF_M
            and abs(y - py) <= BIN_INNER_HALF_M
            and z <= zb + BIN_WALL_HEIGHT_M
        )
        speed = float(np.linalg.norm(d.qvel[inst.qvel_adr : inst.qvel_adr + 3]))
        return ObjectTruth(inst.entry.name, area, x, y, z, yaw, on_belt, in_bin, is_held, speed)

    def _held_instances(self) -> list[Instance]:
        held = self._held_bodies()
        return [i for i in self._live().instances if i.active and i.body_id in held]
