"""Each kind of motion takes its own scales of the Panda's limits: the free moves of the empty
gripper (``motion.velocity_scale`` & co.), its straight moves by the object (``near_``) and the
moves with the object in the fingers, the lift and the carry to the bin (``carry_``); a bring-up
slows them all."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from bt_grasp.config import CellConfig, MotionConfig
from bt_grasp.config.robot import ALL_SCALE_NAMES
from bt_grasp.datatypes import RobotGrasp
from bt_grasp.errors import ConfigError
from bt_grasp.joint_motion import JointLimits
from bt_grasp.kinematics import IKSolver
from bt_grasp.motion import plan_pick, plan_place
from bt_grasp.robot_model import ARM_LIMITS, load_panda_arm

CFG = CellConfig()
Q_READY = np.asarray(CFG.motion.home_q_rad)
GRASP = RobotGrasp(x_m=0.35, y_m=0.45, yaw_rad=0.0, oz_rad=math.pi, width_m=0.05)


@pytest.fixture(scope="module")
def solver():
    return IKSolver(load_panda_arm(), CFG.kinematics)


def pick_and_place(solver, mot):
    plan = plan_pick(solver, Q_READY, GRASP, CFG.kinematics, mot)
    assert plan.ok, plan.reason
    place = plan_place(solver, plan.lift.q_rad[-1], CFG.tree.place_position_m, 0.0, mot)
    assert place.ok, place.reason
    return {"approach": plan.approach, "descend": plan.descend, "lift": plan.lift, "carry": place.trajectory}


def scaled(kind: str, factor: float) -> MotionConfig:
    prefix = "" if kind == "free" else f"{kind}_"
    m = CFG.motion
    return dataclasses.replace(
        m,
        **{
            prefix + n: getattr(m, prefix + n) * factor
            for n in ("velocity_scale", "acceleration_scale", "jerk_scale")
        },
    )


@pytest.mark.parametrize(
    "kind, moves",
    [("free", ("approach",)), ("near", ("descend",)), ("carry", ("lift", "carry"))],
)
def test_each_kind_s_scales_time_its_own_motions_and_no_other(solver, kind, moves):
    base = pick_and_place(solver, CFG.motion)
    slower = pick_and_place(solver, scaled(kind, 0.5))
    for name, traj in base.items():
        if name in moves:
            # Half the joint speed, acceleration and jerk: the same path takes longer.
            assert slower[name].duration_s > 1.3 * traj.duration_s, name
        else:
            np.testing.assert_array_equal(slower[name].q_rad, traj.q_rad, err_msg=name)


@pytest.mark.parametrize("kind, move", [("near", "descend"), ("carry", "lift"), ("carry", "carry")])
def test_a_motion_keeps_the_joint_velocity_of_its_kind(solver, kind, move):
    traj = pick_and_place(solver, CFG.motion)[move]
    v_max = ARM_LIMITS["panda"].velocity_rad_s * CFG.motion.scales(kind)[0]
    assert np.all(np.abs(traj.dq_rad_s) <= v_max * (1 + 1e-9))


def test_the_moves_with_the_object_are_the_slowest_and_the_free_ones_the_fastest_by_default():
    free, near, carry = (CFG.motion.scales(k) for k in ("free", "near", "carry"))
    assert carry < near < free
    lim_free = JointLimits.panda(CFG.motion)
    lim_near = JointLimits.panda(CFG.motion, kind="near")
    assert np.all(lim_near.velocity_rad_s < lim_free.velocity_rad_s)


@pytest.mark.parametrize("name", ALL_SCALE_NAMES)
def test_every_scale_must_lie_in_0_1(name):
    with pytest.raises(ConfigError, match=name):
        MotionConfig(**{name: 1.5})
    with pytest.raises(ConfigError, match=name):
        MotionConfig(**{name: 0.0})


def test_an_unknown_kind_is_refused():
    with pytest.raises(ValueError, match="motion kind"):
        CFG.motion.scales("sprint")


def test_the_bring_up_slows_every_kind():
    from bt_grasp.drivers.real.bringup import BringupOptions, bringup_config

    slow = bringup_config(CFG, BringupOptions(speed_scale=0.1))
    for kind in ("free", "near", "carry"):
        assert slow.motion.scales(kind) == (0.1, 0.1, 0.1)
