"""The realistic profile (docs/realistic_cell.md): each effect does what it says, alone, from
the run's seed; the ideal profile is the exact cell."""

import dataclasses
import math

import cv2
import numpy as np
import pytest

from bt_grasp.calibration import PixelCalibration
from bt_grasp.cell_errors import SessionErrors, believed_calibration, believed_config, draw_session_errors
from bt_grasp.config import CellConfig, SimConfig, config_from_dict
from bt_grasp.config.profile import PROFILE_EFFECTS, CellEffects
from bt_grasp.drivers.sim.cell import SimCell
from bt_grasp.drivers.sim.lens import DistortedView, LensDistortion
from bt_grasp.drivers.sim.objects import OBJECTS, banana_spec, object_spec
from bt_grasp.errors import ConfigError
from bt_grasp.motion import pick_heights_m

EXACT_M = 1e-12  # float round-off of a 3 x 3 map over metres
DOT_ATOL_PX = 0.25  # a bright dot's centroid after bilinear resampling
BELT_TOLERANCE_M = 0.002  # a settled object's base on the belt plane


def _sim(**keys) -> CellConfig:
    return CellConfig().with_section("sim", **keys)


# --------------------------------------------------------------------------- the profile
def test_the_ideal_profile_turns_every_effect_off():
    sim = SimConfig()
    assert sim.profile is None  # left out: the command's default, ideal outside run/experiment
    assert sim.effects == CellEffects() == SimConfig(profile="ideal").effects
    assert sim.belt_areas_m == sim.area_x_ranges_m
    cfg = CellConfig()
    errors = draw_session_errors(sim.effects, seed=7)
    assert errors == SessionErrors()
    assert believed_config(cfg, errors) is cfg
    exact = PixelCalibration.from_config(cfg.calibration).H_base_px
    assert np.array_equal(believed_calibration(cfg, errors).H_base_px, exact)


def test_a_key_given_wins_over_the_profile_either_way():
    alone = SimConfig(lens_k1=-0.1).effects
    assert alone == CellEffects(lens_k1=-0.1)  # one effect on in the ideal cell
    off = SimConfig(profile="realistic", lens_k1=0.0).effects
    assert off.lens_k1 == 0.0 and off.lens_k2 == PROFILE_EFFECTS["realistic"].lens_k2
    # A copy with the other profile changes every effect that was not given.
    cfg = _sim(object_mass_spread=0.3).with_section("sim", profile="realistic")
    assert cfg.sim.effects == dataclasses.replace(PROFILE_EFFECTS["realistic"], object_mass_spread=0.3)


@pytest.mark.parametrize(
    "doc, key",
    [
        ({"profile": "real"}, "sim.profile"),
        ({"areas": "far"}, "sim.areas"),
        ({"calibration_offset_m": -0.001}, "sim.calibration_offset_m"),
        ({"object_size_spread": 0.5}, "sim.object_size_spread"),
        ({"belt_height_error_m": 0.01}, "sim.belt_height_error_m"),
        ({"banana_arc_radius_m": 0.01}, "sim.banana_arc_radius_m"),
        ({"profile": "realistic", "area_x_ranges_m": [[0.0, 0.2]]}, "sim.area_x_ranges_m"),
        # Seen from 0.5 m the belt's corner is at r = 1.43: this lens folds back before it.
        ({"camera_height_m": 0.5, "lens_k1": -0.5}, "sim.lens_k1"),
    ],
)
def test_a_bad_effect_key_is_refused_by_name(doc, key):
    with pytest.raises(ConfigError) as exc:
        config_from_dict({"sim": doc})
    assert str(exc.value).startswith(key + ":"), exc.value


def test_a_bad_profile_in_a_config_file_is_one_line_and_exit_2(tmp_path, capsys):
    from bt_grasp.cli import main

    path = tmp_path / "cell.toml"
    path.write_text('[sim]\nprofile = "realistc"\n')
    assert main(["tree", "--config", str(path)]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and "sim.profile" in lines[0], lines


# --------------------------------------------------------------------------- calibration
def test_the_calibration_error_moves_the_believed_position_by_the_drawn_offset():
    cfg = _sim(calibration_offset_m=0.003)
    errors = draw_session_errors(cfg.sim.effects, seed=11)
    assert 0 < abs(errors.offset_x_m) <= 0.003 and 0 < abs(errors.offset_y_m) <= 0.003
    assert errors.scale == errors.yaw_rad == errors.belt_height_m == 0.0
    u0, v0, w, h = cfg.perception.roi_px
    px = np.array([[u0, v0], [u0 + w, v0 + h], [u0 + 300.5, v0 + 40.25]])
    truth = PixelCalibration.from_config(cfg.calibration).px_to_base(px)
    believed = believed_calibration(cfg, errors).px_to_base(px)
    np.testing.assert_allclose(believed - truth, [[errors.offset_x_m, errors.offset_y_m]] * 3, atol=EXACT_M)


def test_the_scale_and_yaw_errors_turn_and_stretch_about_the_belt_centre():
    cfg = CellConfig()
    errors = SessionErrors(scale=0.002, yaw_rad=0.0025)
    true_map = PixelCalibration.from_config(cfg.calibration)
    u0, v0, w, h = cfg.perception.roi_px
    centre_px = np.array([u0 + w / 2, v0 + h / 2])
    c = true_map.px_to_base(centre_px)
    far_end = true_map.px_to_base(np.array([u0 + w, v0 + h / 2]))
    believed = believed_calibration(cfg, errors)
    np.testing.assert_allclose(believed.px_to_base(centre_px), c, atol=EXACT_M)  # the centre stays
    d = far_end - c
    k, cy, sy = 1.002, math.cos(0.0025), math.sin(0.0025)
    expected = c + k * np.array([cy * d[0] - sy * d[1], sy * d[0] + cy * d[1]])
    np.testing.assert_allclose(believed.px_to_base(np.array([u0 + w, v0 + h / 2])), expected, atol=EXACT_M)


def test_the_session_errors_come_from_the_seed_and_leave_the_truth(ik_free_cell_pair):
    exact, measured = ik_free_cell_pair
    assert exact.world.session_errors == SessionErrors()
    e = measured.world.session_errors
    assert e == draw_session_errors(measured.cfg.sim.effects, 5)  # reproducible from the seed
    assert e.offset_x_m != 0.0 and e.belt_height_m != 0.0
    # Where the objects really are does not depend on what the software believes.
    spawn = [("wood_block", 2), ("tennis_ball", 3)]
    assert exact.spawn(spawn, seed=5) == measured.spawn(spawn, seed=5)
    measured.world.reset(6)
    assert measured.world.session_errors == draw_session_errors(measured.cfg.sim.effects, 6) != e


@pytest.fixture(scope="module")
def ik_free_cell_pair():
    """The ideal cell and one with only the setup's measurement errors, both seed 5."""
    cells = (
        SimCell(CellConfig(), seed=5),
        SimCell(_sim(calibration_offset_m=0.003, calibration_yaw_rad=0.0025, belt_height_error_m=0.002), 5),
    )
    for c in cells:
        c.connect()
    yield cells
    for c in cells:
        c.disconnect()


# --------------------------------------------------------------------------- grasp height
def test_the_grasp_height_error_moves_every_grasp_by_the_drawn_belt_error():
    cfg = _sim(belt_height_error_m=0.002)
    errors = draw_session_errors(cfg.sim.effects, seed=3)
    assert 0 < abs(errors.belt_height_m) <= 0.002
    believed = believed_config(cfg, errors)
    assert believed.kinematics.belt_height_m == cfg.kinematics.belt_height_m + errors.belt_height_m
    moved = np.array(pick_heights_m(believed.kinematics)) - np.array(pick_heights_m(cfg.kinematics))
    np.testing.assert_allclose(moved, [errors.belt_height_m] * 3, atol=EXACT_M)
    # Only the software's belief changes: every other section is the config's own.
    assert believed.sim == cfg.sim and believed.calibration == cfg.calibration


# --------------------------------------------------------------------------- lens distortion
def _dot_centroid(image: np.ndarray) -> np.ndarray:
    m = cv2.moments(image.astype(np.float32))
    return np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]])


def _image_with_dot(w: int, h: int, at: np.ndarray) -> np.ndarray:
    img = np.zeros((h, w), dtype=np.float32)
    cols, rows = np.meshgrid(np.arange(w), np.arange(h))
    img += 255.0 * np.exp(-((cols - at[0]) ** 2 + (rows - at[1]) ** 2) / (2 * 1.5**2))
    return np.clip(img, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("k1, k2", [(0.2, 0.0), (-0.2286, 0.1903)])
def test_distortion_moves_a_corner_point_by_the_radial_formula_and_leaves_the_centre(k1, k2):
    w, h, f = 1195, 166, 2532.0  # the ROI and the pinhole's focal length in pixels
    lens = LensDistortion(k1, k2, ((w - 1) / 2, (h - 1) / 2), (f, f))
    view = DistortedView(lens, w, h)
    centre = np.array(lens.centre_px)
    corner = np.array([30.0, 20.0])  # near the top-left corner, inside after distortion
    for point in (centre, corner):
        seen = _dot_centroid(view.apply(_image_with_dot(w, h, point)))
        d = (point - centre) / f
        r2 = d @ d
        expected = centre + d * (1 + k1 * r2 + k2 * r2 * r2) * f
        np.testing.assert_allclose(seen, expected, atol=DOT_ATOL_PX)
    moved = np.linalg.norm(lens.distort_px(corner) - centre) - np.linalg.norm(corner - centre)
    assert (moved > 0) == (k1 > 0)  # pincushion outwards, barrel inwards
    np.testing.assert_allclose(lens.undistort_px(lens.distort_px(corner)), corner, atol=1e-9)


def test_the_sim_camera_distorts_its_frames_only_when_the_lens_is_on():
    shots = {}
    for name, cfg in (("ideal", CellConfig()), ("lens", _sim(lens_k1=-0.2286, lens_k2=0.1903))):
        cell = SimCell(cfg.with_section("sim", camera_noise_std=0.0), seed=2)
        cell.connect()
        try:
            cell.spawn([("wood_block", 1)], seed=2)
            shots[name] = (cell.camera.render_roi(), cell.camera.lens())
        finally:
            cell.disconnect()
    (plain, _), (bent, lens) = shots["ideal"], shots["lens"]
    # Area 1 lies right of the centre: the barrel lens shows the block nearer the centre, by
    # what the formula says of the block's centroid (to a pixel: the outline is resampled).
    c_plain, c_bent = _dot_centroid(plain > 30), _dot_centroid(bent > 30)
    assert c_bent[0] < c_plain[0]
    np.testing.assert_allclose(c_bent, lens.distort_px(c_plain), atol=1.0)


# --------------------------------------------------------------------------- object spreads
SPREAD_KEYS = {"object_size_spread": 0.024, "object_mass_spread": 0.075, "object_friction_spread": 0.2}


def test_object_spreads_stay_within_their_bounds_and_repeat_for_a_seed():
    cell = SimCell(_sim(**SPREAD_KEYS), seed=4)
    cell.connect()
    try:
        spawn = [("wood_block", 2), ("tennis_ball", 3), ("banana", 4), ("sponge", 1)]
        truths = cell.spawn(spawn, seed=4)
        first = cell.world.object_factors()
        m = cell.model
        for (size, mass, friction), truth in zip(first, cell.ground_truth()):
            assert abs(size - 1) <= 0.024 and abs(mass - 1) <= 0.075 and abs(friction - 1) <= 0.2
            inst = next(i for i in cell.world._live().instances if i.active and i.entry.name == truth.name)
            assert m.body_mass[inst.body_id] == pytest.approx(inst.built.mass * mass, rel=1e-12)
            np.testing.assert_allclose(m.geom_size[inst.built.geom_ids], inst.built.geom_size * size)
            # The geoms' own friction is the pair's squared over the pads' (MuJoCo's geometric mix).
            own = m.geom_friction[inst.geom_ids[0], 0] / inst.built.geom_friction[0, 0]
            assert own == pytest.approx(friction**2, rel=1e-12)
            assert abs(truth.z_m - cell.cfg.kinematics.belt_height_m) <= BELT_TOLERANCE_M  # rests on the belt
        assert len(set(first)) == len(first) and all(f != (1.0, 1.0, 1.0) for f in first)
        cell.world.reset(4)
        assert cell.spawn(spawn, seed=4) and cell.world.object_factors() == first
        cell.world.reset(5)
        cell.spawn(spawn, seed=4)
        assert cell.world.object_factors() != first
        assert len(truths) == len(first)
    finally:
        cell.disconnect()


# --------------------------------------------------------------------------- the banana
def _centroid_inside_px(spec) -> float:
    """Signed distance (mm, > 0 inside) from the footprint's area centroid to its outline, on
    a 0.5 mm raster of the capsules' footprint."""
    res = 0.0005
    xs = np.arange(-0.12, 0.12, res)
    gx, gy = np.meshgrid(xs, xs)
    inside = np.zeros_like(gx, dtype=bool)
    for g in spec.geoms:
        a, b = np.array(g.pos[:2]), np.array(g.p1[:2])
        ab = b - a
        t = np.clip(((gx - a[0]) * ab[0] + (gy - a[1]) * ab[1]) / (ab @ ab), 0, 1)
        inside |= np.hypot(gx - (a[0] + t * ab[0]), gy - (a[1] + t * ab[1])) <= g.size[0]
    mask = inside.astype(np.uint8)
    m = cv2.moments(mask, binaryImage=True)
    c = (m["m10"] / m["m00"], m["m01"] / m["m00"])
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return cv2.pointPolygonTest(contours[0], c, True) * res * 1e3


def test_the_thesis_banana_bends_more_and_the_ideal_one_is_the_catalogues():
    assert banana_spec(0.16) is OBJECTS["banana"]
    assert object_spec("banana", SimConfig()) is OBJECTS["banana"]
    bent = object_spec("banana", SimConfig(profile="realistic"))
    chord = lambda s: math.dist(s.geoms[0].pos[:2], s.geoms[-1].p1[:2])  # noqa: E731
    # Tip to tip over the 170 mm midline: 0.95 as built, 0.86 bent on 0.09 m.
    assert chord(OBJECTS["banana"]) / 0.17 == pytest.approx(0.954, abs=0.001)
    assert chord(bent) / 0.17 == pytest.approx(0.858, abs=0.001)
    assert bent.mass_kg == OBJECTS["banana"].mass_kg
    # A finding, not a goal: even bent this far the footprint's centroid lies on the fruit
    # (docs/realistic_cell.md#the-banana), a few mm nearer its inner edge than before.
    assert 0 < _centroid_inside_px(bent) < _centroid_inside_px(OBJECTS["banana"])


# --------------------------------------------------------------------------- thesis areas
def test_the_thesis_area_1_reaches_past_the_arm():
    from bt_grasp.kinematics import IKSolver
    from bt_grasp.robot_model import load_panda_arm

    cfg = _sim(areas="thesis")
    areas = cfg.sim.belt_areas_m
    assert len(areas) == 4 and areas[0][1] == cfg.sim.belt_x_range_m[1]  # area 1 at the far end
    assert areas[3][0] == pytest.approx(cfg.sim.belt_x_range_m[0])
    kin = cfg.kinematics
    solver = IKSolver(load_panda_arm(), kin)
    z = kin.belt_height_m + kin.grasp_height_m
    y = sum(cfg.sim.belt_y_range_m) / 2
    q_home = np.array(cfg.motion.home_q_rad)
    lo, hi = areas[0]
    assert solver.solve(lo + 0.01, y, z, 0.0, q_home).ok  # its near end is in reach
    assert not solver.solve(hi - 0.01, y, z, 0.0, q_home).ok  # its far end is not


def test_objects_spawned_in_the_thesis_end_areas_stay_on_the_belt():
    """Areas 1 and 4 of the thesis's set end where the belt ends: the whole footprint is
    placed on the belt, not just its centre."""
    cfg = _sim(areas="thesis")
    (bx0, bx1) = cfg.sim.belt_x_range_m
    cell = SimCell(cfg, seed=0)
    cell.connect()
    try:
        for seed in range(8):
            cell.world.reset(seed)
            truths = cell.spawn([("u_shape", 1), ("o_shape", 4), ("banana", 1), ("wood_block", 4)], seed=seed)
            for t in truths:
                ex = object_spec(t.name, cfg.sim).extent_along_x_m(t.yaw_rad)
                assert bx0 + ex - BELT_TOLERANCE_M <= t.x_m <= bx1 - ex + BELT_TOLERANCE_M, (seed, t)
                assert t.on_belt and t.area in (1, 4)
    finally:
        cell.disconnect()


# --------------------------------------------------------------------------- the tree's belief
PLAN_ATOL_M = 0.004  # the planned grasp centre against the block's true centroid


def test_the_tree_plans_with_the_sessions_believed_map():
    """One pick on a cell whose session measured the map 22 mm off in x and y (seed 4): the
    recorded grasp (Calc_X, Calc_Y: where the software sent the arm) is off the block's true
    centre by that offset, which the ideal cell's planner would not be."""
    from bt_grasp.trees.runner import run_session

    cell = SimCell(_sim(calibration_offset_m=0.03), seed=4)
    cell.connect()
    try:
        e = cell.world.session_errors
        (truth,) = cell.spawn([("wood_block", 3)], seed=4)
        records = []
        run_session(cell.as_cell(), cell.cfg, picks=1, seed=4, on_attempt=records.append)
    finally:
        cell.disconnect()
    rec = records[0]
    calc = np.array([rec.calc_x, rec.calc_y])
    true_centre = np.array([truth.x_m, truth.y_m])
    offset = np.array([e.offset_x_m, e.offset_y_m])
    assert np.all(np.abs(offset) > 0.02)
    np.testing.assert_allclose(calc - offset, true_centre, atol=PLAN_ATOL_M)


class _LowestTcp:
    """The cell's clock, noting the lowest TCP height it has stepped through (injected into
    the tree's cell in place of the sim's clock)."""

    def __init__(self, cell: SimCell) -> None:
        self._cell = cell
        self.lowest_z_m = math.inf

    def now_s(self) -> float:
        return self._cell.clock.now_s()

    def sleep(self, duration_s: float) -> None:
        self._cell.clock.sleep(duration_s)
        self.lowest_z_m = min(self.lowest_z_m, float(self._cell.tcp_pose()[0][2]))


GRASP_Z_ATOL_M = 5e-4  # the arm settles within 3e-4 rad of the grasp pose (sim.arm_settle_tolerance_rad)


def test_the_tree_grasps_at_the_height_measured_from_the_believed_belt():
    """One pick on a cell whose session measured the belt 3.0 mm low (seed 0): the TCP's
    lowest point, at the grasp, is 3.0 mm below the ideal grasp height above the true belt."""
    from bt_grasp.trees.runner import run_session

    cell = SimCell(_sim(belt_height_error_m=0.004), seed=0)
    cell.connect()
    try:
        e = cell.world.session_errors.belt_height_m
        cell.spawn([("wood_block", 3)], seed=0)
        clock = _LowestTcp(cell)
        drivers = dataclasses.replace(cell.as_cell(), clock=clock)
        records = []
        run_session(drivers, cell.cfg, picks=1, seed=0, on_attempt=records.append)
    finally:
        cell.disconnect()
    kin = cell.cfg.kinematics
    assert e < -0.0025 and records[0].outcome == "success"
    assert clock.lowest_z_m == pytest.approx(kin.belt_height_m + kin.grasp_height_m + e, abs=GRASP_Z_ATOL_M)


def test_run_and_experiment_default_to_the_realistic_profile_and_say_so():
    from bt_grasp.config.profile import command_profile

    cfg = CellConfig()
    assert command_profile(cfg, None).sim.profile == "realistic"
    assert command_profile(cfg, "ideal").sim.profile == "ideal"  # --profile wins
    configured = cfg.with_section("sim", profile="ideal")
    assert command_profile(configured, None) is configured  # the config's [sim] profile next
    assert command_profile(configured, "realistic").sim.effects.lens_k1 != 0.0
