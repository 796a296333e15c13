"""Lift: straight up with the object, contact watched every tick and re-checked at the top."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from bt_grasp.behaviours import keys
from bt_grasp.behaviours.carry import Lift
from bt_grasp.behaviours.motion import MoveVertical
from bt_grasp.behaviours.testing import tick, tick_until_done
from bt_grasp.config import CellConfig
from bt_grasp.drivers.testing import ManualClock, MockArm, MockGripper, contact_taxels, mock_cell
from bt_grasp.trees.services import planning_services

CFG = CellConfig()
ZONES = planning_services(CFG)["drop_zones"]
HELD_WIDTH_M = 0.05
BB = py_trees.blackboard.Blackboard
Z_ATOL_M = 2e-3


pytestmark = pytest.mark.usefixtures("clean_blackboard")


@pytest.fixture
def at_grasp(solvers):
    """A mocked cell with the TCP at the grasp height, holding (5 N per pad)."""
    clock = ManualClock()
    arm, gripper = MockArm(clock=clock), MockGripper(clock=clock)
    cell = mock_cell(arm=arm, gripper=gripper, clock=clock)
    down = MoveVertical("Descend", "grasp", CFG.kinematics, CFG.motion, CFG.gripper)
    down.setup(cell=cell, **solvers)
    assert tick_until_done(down, clock, max_ticks=5000)[0] == Status.SUCCESS
    gripper.set_state(width_m=HELD_WIDTH_M, taxels_n=contact_taxels(5.0))
    BB.storage[keys.GRIPPER_HELD_WIDTH] = HELD_WIDTH_M  # where the tactile check found it
    return cell


def lift(cell, solvers):
    b = Lift("Lift", CFG.kinematics, CFG.motion, CFG.gripper, CFG.tree)
    b.setup(cell=cell, drop_zones=ZONES, **solvers)
    return b


def test_lifts_to_the_lift_height_still_holding(at_grasp, solvers):
    b = lift(at_grasp, solvers)
    status, n = tick_until_done(b, at_grasp.clock, max_ticks=5000)
    assert status == Status.SUCCESS and n > 1
    k = CFG.kinematics
    p, _ = solvers["solver"].fk(at_grasp.arm.state().q_rad)
    assert p[2] == pytest.approx(k.belt_height_m + k.grasp_height_m + k.lift_height_m, abs=Z_ATOL_M)
    assert b.feedback_message == (
        "lifted, still holding: pads 5.0 N, 5.0 N (threshold 1.0 N), fingers at 50.0 mm"
    )
    assert BB.storage[keys.GRIPPER_CONTACT] is True


def test_an_object_lost_mid_lift_off_the_belt_stops_the_arm_and_is_reported_dropped(at_grasp, solvers):
    # The mock arm lifts at the ready pose's x, y (0.307, 0.0) m: beside the belt (y >= 0.35 m).
    b = lift(at_grasp, solvers)
    assert tick(b) == Status.RUNNING
    at_grasp.clock.advance(0.1)
    # The object falls out: the pads go silent and the force-limited fingers close through it.
    at_grasp.gripper.set_state(width_m=0.0, taxels_n=0.0)
    assert tick(b) == Status.FAILURE
    assert b.feedback_message.startswith(
        "object fell out of the fingers while moving, off the belt: lost at (0.307,"
    )
    assert BB.storage[keys.OUTCOME_CAUSE] == "dropped" and BB.storage[keys.GRIPPER_CONTACT] is False
    assert BB.storage[keys.OUTCOME_LOST].startswith("(0.307, ") and BB.storage[keys.OUTCOME_LOST].endswith(
        " m in Lift"
    )
    assert at_grasp.arm.call_names()[-1] == "stop" and not at_grasp.arm.state().moving


def test_silent_taxels_on_a_held_object_are_a_sensor_fault_and_the_lift_goes_on(at_grasp, solvers):
    b = lift(at_grasp, solvers)
    tick(b)
    taxels = contact_taxels(5.0)
    taxels[0] = 0.0  # one pad silent, the fingers still at the object's width
    at_grasp.gripper.set_state(taxels_n=taxels)
    status, _ = tick_until_done(b, at_grasp.clock, max_ticks=5000)
    assert status == Status.SUCCESS and "the taxels are silent" in b.feedback_message
    assert "stop" not in at_grasp.arm.call_names()
    assert BB.storage[keys.GRIPPER_SENSOR_FAULT].startswith(
        "Lift: taxels silent while the fingers hold the object"
    )
    assert BB.storage[keys.GRIPPER_CONTACT] is False


def test_preempted_lift_stops_the_arm(at_grasp, solvers):
    b = lift(at_grasp, solvers)
    tick(b)
    b.stop(Status.INVALID)
    assert at_grasp.arm.call_names()[-1] == "stop"
    q = at_grasp.arm.state().q_rad
    at_grasp.clock.advance(1.0)
    np.testing.assert_array_equal(at_grasp.arm.state().q_rad, q)


def test_an_object_lost_over_the_bin_fell_into_it_a_slip_not_a_loss(at_grasp, solvers):
    # The bin where the mock arm lifts (0.307, 0.0) m: the object falls into it. Not a success
    # (the opening fingers did not let it go), not lost, nothing to pick again.
    from bt_grasp.attempts import DropZones

    zones = DropZones(ZONES.belt_x_m, ZONES.belt_y_m, bin_xy_m=(0.307, 0.0), bin_half_m=0.14)
    b = Lift("Lift", CFG.kinematics, CFG.motion, CFG.gripper, CFG.tree)
    b.setup(cell=at_grasp, drop_zones=zones, **solvers)
    BB.storage[keys.MOTION_IN_BIN] = False
    assert tick(b) == Status.RUNNING
    at_grasp.gripper.set_state(width_m=0.0, taxels_n=0.0)
    assert tick(b) == Status.FAILURE
    assert BB.storage[keys.OUTCOME_CAUSE] == "slip" and BB.storage[keys.MOTION_IN_BIN] is True
    assert "over the bin at (0.307, " in b.feedback_message and "it fell into the bin" in b.feedback_message
    assert not BB.storage.get(keys.OUTCOME_LOST)
    assert at_grasp.arm.call_names()[-1] == "stop"


def _rise_holding(cell, solvers, motion=CFG.motion):
    from bt_grasp.behaviours.carry import RiseHolding

    b = RiseHolding("Rise holding", CFG.kinematics, motion, CFG.gripper, CFG.tree)
    b.setup(cell=cell, drop_zones=ZONES, **solvers)
    return b


def test_after_a_fault_the_held_object_rises_to_the_lift_height_in_joint_space_if_not_straight(
    at_grasp, solvers
):
    import dataclasses

    k = CFG.kinematics
    z_lift = k.belt_height_m + k.grasp_height_m + k.lift_height_m
    # A path tolerance no straight line meets: the rise goes in joint space, still watched.
    strict = dataclasses.replace(CFG.motion, path_tolerance_m=1e-9)
    b = _rise_holding(at_grasp, solvers, strict)
    assert b.make() is not None and not isinstance(b.make(), str)
    status, _ = tick_until_done(b, at_grasp.clock, max_ticks=5000)
    assert status == Status.SUCCESS and b.feedback_message.startswith("lifted, still holding")
    p, _ = solvers["solver"].fk(at_grasp.arm.state().q_rad)
    assert p[2] == pytest.approx(z_lift, abs=Z_ATOL_M)
    # At the lift height (or above it, on the way to the bin) there is nothing to do.
    assert _rise_holding(at_grasp, solvers, strict).make() is None
