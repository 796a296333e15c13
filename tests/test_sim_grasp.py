"""One grasp in the simulated cell, decided by its physics (drivers/sim/grasp_trial.py).

Each test aims a grasp at an object by its ground truth, executes it through the tree's own
conversion and motion code, and checks an outcome that the contact physics decides; the
reason is written beside each (docs/sim_physics.md gives the parameters).
"""

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

from bt_grasp.config import CellConfig
from bt_grasp.drivers.sim.grasp_trial import GraspTrialRunner, PixelContacts
from bt_grasp.drivers.sim.objects import OBJECTS
from bt_grasp.drivers.sim.scene import PAD_LENGTH_M, TAXEL_GAP_M
from bt_grasp.errors import InputError
from bt_grasp.vocabulary import CAUSE_GRIPPER

AREA = 3  # the middle of the reach: no grasp here fails for want of IK
SEED = 1
CREEP_LIMIT_MM = 2.0  # a held object moves less than this in the fingers over 10 s
FORCE_RTOL = 0.02  # a pad's taxel sum vs its finger's motor force


@pytest.fixture(scope="module")
def runner():
    with GraspTrialRunner(CellConfig()) as r:
        yield r


def aim(runner, name, angle_rad, width_m, across_m=0.0, at_m=(0.0, 0.0)):
    """Pixel contacts of a grasp on the object as placed for the trial: the closing line at
    ``angle_rad`` from the object's x axis through the object-frame point ``at_m``, moved
    ``across_m`` to its left, the contacts ``width_m`` apart."""
    truth = runner.place(name, AREA, SEED)
    th = truth.yaw_rad
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    centre = np.array([truth.x_m, truth.y_m]) + rot @ np.asarray(at_m)
    u = np.array([math.cos(th + angle_rad), math.sin(th + angle_rad)])
    centre = centre + across_m * np.array([-u[1], u[0]])
    px = runner.calibration.base_to_px(np.array([centre - width_m / 2 * u, centre + width_m / 2 * u]))
    return truth, PixelContacts(tuple(px[0]), tuple(px[1]))


def trial(runner, name, contacts, hold_s=1.0):
    return runner.run(name, AREA, SEED, contacts=contacts, hold_s=hold_s)


@pytest.mark.parametrize(("name", "angle"), [("wood_block", math.pi / 2), ("tennis_ball", 0.0)])
def test_a_centred_grasp_holds_ten_seconds_without_creep(runner, name, angle):
    # The grip margin 2 mu F / (m g) is 25 (block) to 62 (ball), and with the no-slip pass a
    # held object does not creep: it stays within 2 mm of where the close left it.
    _, contacts = aim(runner, name, angle, 0.09)
    t = trial(runner, name, contacts, hold_s=10.0)
    assert t.cause is None and t.lifted and not t.dropped, t.detail
    assert t.held_s == pytest.approx(10.0)
    assert t.slip_mm < CREEP_LIMIT_MM
    assert t.rotation_deg < 2.0


def test_without_the_no_slip_pass_a_held_ball_creeps(runner):
    # MuJoCo's friction is soft: a constant tangential load (the ball's weight) makes the
    # contacts slide slowly. The no-slip pass is what keeps the same grasp still.
    _, contacts = aim(runner, "tennis_ball", 0.0, 0.09)
    cfg = CellConfig().with_section("sim", noslip_iterations=0)
    with GraspTrialRunner(cfg) as soft:
        creeping = soft.run("tennis_ball", AREA, SEED, contacts=contacts, hold_s=10.0)
    held = trial(runner, "tennis_ball", contacts, hold_s=10.0)
    assert creeping.slip_mm > 3.0 * CREEP_LIMIT_MM > 3.0 * held.slip_mm


def test_objects_resting_on_the_belt_do_not_creep_without_the_pass(runner):
    # The pass runs only while the fingers are closed: a resting object carries no tangential
    # load on the flat belt, so nothing creeps without it.
    cell = runner.cell
    cell.world.reset(SEED)
    before = cell.spawn([("wood_block", 3), ("tennis_ball", 2), ("banana", 4), ("sponge", 1)], seed=SEED)
    assert cell.model.opt.noslip_iterations == 0
    cell.step_for(5.0)
    after = {t.name: t for t in cell.ground_truth()}
    for b in before:
        a = after[b.name]
        assert math.hypot(a.x_m - b.x_m, a.y_m - b.y_m) < 1e-4, b.name


def test_a_chord_inside_the_friction_cone_holds(runner):
    # A chord 30 mm from the can's axis: the pad's end taxel (a 2.5 mm rounded ridge, its
    # axis 18 mm from the pad's centre) meets the 33 mm can where the surface leans
    # asin(12 / 35.5) = 20 deg from the closing line, inside the foam-on-steel cone
    # atan(0.45) = 24 deg: friction balances the push along the surface and the can holds.
    can = OBJECTS["metal_can"]
    d, r = 0.030, can.half_extent_m[0]
    lean = math.degrees(math.asin((d - 0.018) / (r + 0.0025)))
    assert lean < math.degrees(math.atan(can.friction))
    _, contacts = aim(runner, "metal_can", 0.0, 2 * math.sqrt(r**2 - (d - PAD_LENGTH_M / 2) ** 2), d)
    t = trial(runner, "metal_can", contacts, hold_s=2.0)
    assert t.cause is None and t.lifted, t.detail
    assert t.pads.taxels_n[0] > 0.9 * t.pads.force_n[0]  # on the end taxel


def test_a_chord_outside_the_friction_cone_squeezes_the_ring_out(runner):
    # A chord 64 mm from the ring's centre (the ring is 140 mm across): the pads meet its
    # outer wall on the facets that lean 45 deg from the closing line, outside the
    # foam-on-polystyrene cone atan(0.6) = 31 deg. The squeeze has a component along the wall
    # that friction cannot hold: the ring shoots out from between the closing pads.
    ring = OBJECTS["o_shape"]
    assert 45.0 > math.degrees(math.atan(ring.friction))
    d = 0.064
    reach = math.sqrt(0.0714**2 - (d - PAD_LENGTH_M / 2) ** 2)  # its widest within the pads' span
    truth, contacts = aim(runner, "o_shape", math.pi / 2, 2 * reach, d)
    t = trial(runner, "o_shape", contacts, hold_s=0.0)
    assert t.cause == CAUSE_GRIPPER and not t.lifted, t.detail
    assert max(t.pads.force_n) < 1.0
    after = runner.cell.ground_truth()[0]
    assert t.robot is not None
    before_m = math.hypot(truth.x_m - t.robot.x_m, truth.y_m - t.robot.y_m)
    after_m = math.hypot(after.x_m - t.robot.x_m, after.y_m - t.robot.y_m)
    assert after_m > before_m + 0.01  # pushed away from the closing line


def test_a_grasp_beside_the_object_closes_on_nothing(runner):
    # 80 mm to the side of a 50 mm wide block: the fingers meet only each other.
    truth, contacts = aim(runner, "wood_block", math.pi / 2, 0.07, across_m=0.08)
    t = trial(runner, "wood_block", contacts)
    assert t.cause == CAUSE_GRIPPER and not t.lifted and not t.dropped
    assert max(t.pads.force_n) < 0.1 and "no contact" in t.detail
    after = runner.cell.ground_truth()[0]
    assert math.hypot(after.x_m - truth.x_m, after.y_m - truth.y_m) < 1e-3  # never touched


def _banana_tip_grasp(runner):
    """Across the banana's end segment, 20 mm in from its tip (its mass centre 60 mm away)."""
    tip = OBJECTS["banana"].geoms[0]
    p0, p1 = np.array(tip.pos[:2]), np.array(tip.p1[:2])
    axis = (p1 - p0) / np.linalg.norm(p1 - p0)
    angle = math.atan2(axis[1], axis[0]) + math.pi / 2
    return aim(runner, "banana", angle, 0.04, at_m=p0 + 0.02 * axis)[1]


def test_an_object_held_far_from_its_centre_of_mass_turns_in_the_fingers(runner):
    # Held at its tip, the banana's weight (0.12 kg, 63 mm away) pulls with 0.07 N m about
    # the closing line. The pads meet the thin tip only with their end taxels, a patch a few
    # millimetres long, and the friction couple so short a patch resists (2 mu F times a few
    # mm, plus the contacts' torsional friction) is of the order of the weight's torque: the
    # banana swings down in the fingers, still held. Through its centroid the weight has no
    # lever and the banana stays level.
    tip = _banana_tip_grasp(runner)
    turned = trial(runner, "banana", tip, hold_s=2.0)
    assert turned.lifted and turned.rotation_deg > 30.0, turned.detail
    _, centred = aim(runner, "banana", math.pi / 2, 0.05)
    level = trial(runner, "banana", centred, hold_s=2.0)
    assert level.cause is None and level.rotation_deg < 2.0
    # The friction that resists the turn grows with the squeeze: at 3 N it turns further.
    weak_cfg = CellConfig().with_section("gripper", close_force_n=3.0)
    with GraspTrialRunner(weak_cfg) as weak:
        weaker = weak.run("banana", AREA, SEED, contacts=tip, hold_s=2.0)
    assert weaker.rotation_deg > turned.rotation_deg + 10.0


def test_the_taxels_read_the_force_the_pads_carry(runner):
    # At rest, each finger's motor force is what its pad presses with (Newton's third law on
    # the finger): the pad's taxel sum must equal it, on a flat face and at a taxel gap.
    _, contacts = aim(runner, "wood_block", math.pi / 2, 0.07)
    flat = trial(runner, "wood_block", contacts, hold_s=0.0)
    motor = np.abs(runner.cell.data.actuator_force[-2:])  # the fingers' actuators
    np.testing.assert_allclose(flat.pads.force_n, motor, rtol=FORCE_RTOL)
    np.testing.assert_allclose(flat.pads.force_n, runner.cfg.gripper.close_force_n, rtol=FORCE_RTOL)
    assert min(flat.pads.taxels_n) > 0.5 * max(flat.pads.taxels_n)  # the face loads every taxel
    # The ball's contact 3 mm off the pad's centre: in the 1 mm gap between taxels 2 and 3
    # (or 3 and 4). Both neighbours share the load and it is counted once.
    pitch = (PAD_LENGTH_M + TAXEL_GAP_M) / 7
    _, contacts = aim(runner, "tennis_ball", 0.0, 0.09, across_m=pitch / 2)
    gap = trial(runner, "tennis_ball", contacts, hold_s=0.0)
    motor = np.abs(runner.cell.data.actuator_force[-2:])
    np.testing.assert_allclose(gap.pads.force_n, motor, rtol=FORCE_RTOL)
    for pad in range(2):
        taxels = np.array(gap.pads.taxels_n[pad * 7 : pad * 7 + 7])
        two = np.sort(taxels)[-2:]
        assert np.all(two > 0.3 * taxels.sum()), taxels


def test_trials_on_one_runner_repeat_exactly_as_on_a_fresh_one(runner):
    # The world is reset to the trial's seed: what ran before leaves no trace.
    _, contacts = aim(runner, "sponge", math.pi / 2, 0.08)
    trial(runner, "wood_block", aim(runner, "wood_block", math.pi / 2, 0.07)[1])
    again = trial(runner, "sponge", contacts)
    with GraspTrialRunner(CellConfig()) as fresh:
        first = fresh.run("sponge", AREA, SEED, contacts=contacts, hold_s=1.0)
    assert again.to_json() == first.to_json()


def test_a_planned_grasp_is_the_planner_s_on_a_camera_frame(runner):
    t = runner.run("wood_block", AREA, SEED, method="novel", hold_s=0.5)
    assert t.contacts_px is not None and t.robot is not None
    assert t.cause is None, t.detail
    truth = runner.cell.ground_truth()[0]
    assert truth.held


def test_the_physics_page_has_every_section_the_code_cites():
    root = Path(__file__).resolve().parents[1]
    heads = re.findall(r"^#+ (.+)$", (root / "docs" / "sim_physics.md").read_text(encoding="utf-8"), re.M)
    anchors = {re.sub(r"[^a-z0-9 -]", "", h.lower()).strip().replace(" ", "-") for h in heads}
    cited = set()
    for folder in ("drivers", "bt_grasp", "tests"):
        for path in (root / folder).rglob("*.py"):
            cited |= set(re.findall(r"docs/sim_physics\.md#([a-z0-9-]+)", path.read_text(encoding="utf-8")))
    assert cited and cited <= anchors, sorted(cited - anchors)


def test_bad_grasp_requests_are_refused():
    with pytest.raises(InputError, match="U1,V1,U2,V2"):
        PixelContacts.parse("1,2,3")
    with pytest.raises(InputError, match="coincide"):
        PixelContacts.parse("5,5,5,5")
    assert dataclasses.astuple(PixelContacts.parse("1, 2,3,4.5")) == ((1.0, 2.0), (3.0, 4.5), None)
