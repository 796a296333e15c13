"""The grasp models (bt_grasp.grasp_models, bt_grasp.grasp.features): what they read from a
grasp and a close, how they are evaluated, and how the tree uses the tactile one."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from bt_grasp.behaviours import keys
from bt_grasp.behaviours.gripper import TactileStability
from bt_grasp.behaviours.testing import belt_frame, tick
from bt_grasp.config import CellConfig
from bt_grasp.drivers.testing import MockGripper, contact_taxels, mock_cell
from bt_grasp.errors import InputError
from bt_grasp.grasp.features import GEOMETRY_FEATURES, pair_features
from bt_grasp.grasp_models import (
    KIND_GEOMETRY,
    KIND_TACTILE,
    TACTILE_FEATURES,
    GraspModel,
    GraspModelError,
    bundled_tactile_model,
    calibration_bins,
    evaluate_grasp_model,
    outcome_rows,
    tactile_features,
)
from bt_grasp.perception import detect

CFG = CellConfig()
BB = py_trees.blackboard.Blackboard
F = {n: i for i, n in enumerate(TACTILE_FEATURES)}
G = {n: i for i, n in enumerate(GEOMETRY_FEATURES)}


# --------------------------------------------------------------------------- tactile features
def test_an_even_press_is_centred_balanced_and_spread_over_the_pad():
    f = tactile_features(contact_taxels(10.0))
    assert f[F["total_n"]] == pytest.approx(20.0)
    assert f[F["balance"]] == pytest.approx(1.0)
    assert f[F["centroid_0"]] == pytest.approx(0.0, abs=1e-12)
    # Seven taxels at -1, -2/3, ..., 1 evenly loaded: the spread is their standard deviation.
    assert f[F["spread_0"]] == pytest.approx(np.std(np.linspace(-1, 1, 7)))
    assert f[F["active_0"]] == 7 and f[F["peak_share"]] == pytest.approx(1 / 14)


def test_a_press_on_one_end_taxel_sits_at_the_pad_s_end():
    taxels = np.zeros((2, 7))
    taxels[0, 0] = 6.0  # pad 0: only its first end taxel
    taxels[1, :] = 2.0  # pad 1: 14 N spread evenly
    f = tactile_features(taxels)
    assert f[F["centroid_0"]] == pytest.approx(-1.0)
    assert f[F["spread_0"]] == pytest.approx(0.0)
    assert f[F["active_0"]] == 1
    assert f[F["balance"]] == pytest.approx(6.0 / 14.0)
    assert f[F["peak_share"]] == pytest.approx(6.0 / 20.0)


def test_no_contact_reads_zero_everywhere():
    assert np.all(tactile_features(np.zeros(14)) == 0.0)


# --------------------------------------------------------------------------- geometry features
def _bar_object():
    """A 200 x 40 px bar on the belt, axis along u, centred at (900, 1010)."""
    per = detect(belt_frame(CFG, [("box", (900, 1010), (200, 40), 0.0)]), CFG.perception)
    return per.target(), per.occupancy_box


def test_a_chord_across_the_middle_of_a_bar_has_no_lever_and_square_contacts():
    obj, occ = _bar_object()
    pf = pair_features(obj, occ, CFG.grasp, rotations=18)  # 10 deg steps: 90 deg among them
    k = pf.nearest((900.0, 990.0), (900.0, 1030.0))
    row = pf.row(k)
    # Across the bar at its middle: the closing line runs through the area centroid and
    # both pads push straight into the flat sides.
    assert row["com_arm_px"] < 2.0
    assert row["normal_worst_deg"] < 3.0
    # fillPoly fills both edge rows of the 40 px box: its contour lies 41-42 px apart.
    assert 40.0 <= row["width_px"] <= 42.0
    assert row["feasible"] == 1.0


def test_a_chord_near_the_bar_s_end_has_the_lever_of_its_distance_from_the_centre():
    obj, occ = _bar_object()
    pf = pair_features(obj, occ, CFG.grasp, rotations=18)
    k = pf.nearest((980.0, 990.0), (980.0, 1030.0))
    assert pf.p1_px[k][0] == pytest.approx(980.0, abs=3.0)
    # 80 px from the centroid along the axis: gravity's lever about the closing line.
    assert pf.row(k)["com_arm_px"] == pytest.approx(80.0, abs=3.0)
    assert pf.row(k)["balance"] < pf.row(pf.nearest((900.0, 990.0), (900.0, 1030.0)))["balance"]


def test_the_novel_planner_s_choice_is_among_the_facing_pairs():
    from bt_grasp.grasp import plan_grasp_novel

    obj, occ = _bar_object()
    best = plan_grasp_novel(obj, occ, CFG.grasp).best
    pf = pair_features(obj, occ, CFG.grasp)
    k = pf.nearest(best.p1_px, best.p2_px)
    got = sorted([tuple(pf.p1_px[k]), tuple(pf.p2_px[k])])
    assert got == sorted([best.p1_px, best.p2_px])
    assert pf.row(k)["balance"] == pytest.approx(best.choice.balance)
    assert pf.row(k)["contact"] == pytest.approx(best.choice.contact)


# --------------------------------------------------------------------------- rows and evaluation
def _row(scene, outcome, held, taxels, **geometry):
    row = {"scene": scene, "outcome": outcome, "held": str(held)}
    row.update({n: str(geometry.get(n, 0.5)) for n in GEOMETRY_FEATURES})
    row.update({f"taxel_{k}": str(v) for k, v in enumerate(np.ravel(taxels))})
    return row


def test_the_models_leave_out_what_the_grasp_did_not_decide():
    rows = [
        _row("a:1:1", "held", 1, contact_taxels(10.0)),
        _row("a:1:1", "not the grasp", 0, np.zeros(14)),  # IK: planning catches it
        _row("a:1:2", "missed", 0, np.zeros(14)),  # the taxel check refuses it already
        _row("a:1:2", "turned", 0, contact_taxels(10.0)),
    ]
    geometry = outcome_rows(KIND_GEOMETRY, [rows], 1.0, ["f"])
    tactile = outcome_rows(KIND_TACTILE, [rows], 1.0, ["f"])
    assert list(geometry.y) == [1, 0, 0] and geometry.left_out == 1
    assert list(tactile.y) == [1, 0] and tactile.left_out == 2
    assert list(tactile.groups) == ["0/a:1:1", "0/a:1:2"]


def test_a_bad_number_in_the_records_is_named():
    rows = [_row("a:1:1", "held", 1, contact_taxels(10.0))]
    rows[0]["taxel_3"] = "nan"
    with pytest.raises(InputError, match="row 2: column 'taxel_3' is not finite"):
        outcome_rows(KIND_TACTILE, [rows], 1.0, ["f"])


def _separable_rows(n_scenes=40):
    """Scenes where an off-centre press (centroid beyond 0.5) always turns, a centred one holds."""
    rng = np.random.default_rng(0)
    rows = []
    for s in range(n_scenes):
        for _ in range(4):
            taxels = np.zeros((2, 7))
            at = int(rng.integers(0, 7))
            taxels[:, at] = 10.0 + rng.random()
            taxels[:, 3] += 1.0 + rng.random()
            centroid = tactile_features(taxels)[F["centroid_0"]]
            rows.append(
                _row(
                    f"o:1:{s}", "held" if abs(centroid) < 0.5 else "turned", int(abs(centroid) < 0.5), taxels
                )
            )
    return rows


def test_a_model_of_a_rule_the_taxels_decide_finds_it_on_held_out_scenes():
    rows = outcome_rows(KIND_TACTILE, [_separable_rows()], 1.0, ["f"])
    ev = evaluate_grasp_model(KIND_TACTILE, rows, CFG.stability, seed=0)
    assert ev.metrics["balanced_accuracy"] == pytest.approx(1.0)
    assert ev.metrics["balanced_accuracy"] >= ev.best_rule_metrics["balanced_accuracy"]
    assert ev.always_success["balanced_accuracy"] == pytest.approx(0.5)
    doc = ev.to_json()
    assert set(doc) >= {"metrics", "baselines", "split", "records", "calibration"}
    assert set(doc["baselines"]["best_single_feature"]) >= {"feature", "threshold", "balanced_accuracy"}
    assert sum(doc["calibration"]["count"]) == ev.n_test


def test_calibration_bins_count_the_share_held_per_bin():
    y = np.array([1, 1, 0, 0, 1])
    p = np.array([0.9, 0.95, 0.1, 0.15, 0.1])
    bins = calibration_bins(y, p, bins=5)
    assert bins["count"] == [3.0, 2.0]
    assert bins["observed"] == pytest.approx([1 / 3, 1.0])
    assert bins["predicted"] == pytest.approx([(0.1 + 0.15 + 0.1) / 3, 0.925])


def test_a_saved_model_loads_as_its_kind_only(tmp_path: Path):
    rows = outcome_rows(KIND_TACTILE, [_separable_rows(20)], 1.0, ["f"])
    model = GraspModel.fit(KIND_TACTILE, rows.X, rows.y, {"max_depth": 3}, seed=0)
    path = tmp_path / "tactile.btgs"
    model.save(path)
    loaded = GraspModel.load(path, KIND_TACTILE)
    assert np.array_equal(loaded.predict_proba(rows.X), model.predict_proba(rows.X))
    with pytest.raises(GraspModelError, match="not a geometry grasp model"):
        GraspModel.load(path, KIND_GEOMETRY)


# --------------------------------------------------------------------------- the tree's use
pytestmark = pytest.mark.usefixtures("clean_blackboard")


def _judge(taxels, model) -> tuple[Status, TactileStability]:
    gripper = MockGripper()
    gripper.set_state(width_m=0.05, taxels_n=taxels)
    BB.storage[keys.GRIPPER_CONTACT] = True
    b = TactileStability("Will it hold?", CFG.stability)
    b.setup(cell=mock_cell(gripper=gripper), tactile_model=model)
    return tick(b), b


def test_the_tree_lifts_what_the_tactile_model_expects_to_hold_and_re_grasps_the_rest():
    rows = outcome_rows(KIND_TACTILE, [_separable_rows()], 1.0, ["f"])
    model = GraspModel.fit(KIND_TACTILE, rows.X, rows.y, {"max_depth": 4}, seed=0)
    centred = np.zeros((2, 7))
    centred[:, 3] = 11.0
    status, _ = _judge(centred, model)
    assert status == Status.SUCCESS
    assert BB.storage[keys.GRIPPER_HOLD_PROBABILITY] == pytest.approx(1.0)
    at_the_end = np.zeros((2, 7))
    at_the_end[:, 0] = 10.0
    at_the_end[:, 3] = 1.0
    status, b = _judge(at_the_end, model)
    assert status == Status.FAILURE
    assert "re-grasp" in b.feedback_message
    assert BB.storage[keys.GRIPPER_HOLD_PROBABILITY] == pytest.approx(0.0)


def test_the_bundled_tactile_model_loads_and_lifts_an_even_firm_press():
    model = bundled_tactile_model()
    assert model.feature_names == TACTILE_FEATURES
    status, _ = _judge(contact_taxels(20.0), model)
    assert status == Status.SUCCESS


def test_with_the_tactile_model_off_the_tree_has_no_such_check():
    from bt_grasp.trees.pick_and_place import create_root

    on = [n.name for n in create_root(CFG.with_section("stability", tactile_model="bundled")).iterate()]
    off = [n.name for n in create_root(CFG).iterate()]  # off by default (docs/grasp_models.md)
    assert "Will it hold?" in on and "Will it hold?" not in off
    assert math.isclose(len(on) - len(off), on.count("Will it hold?"))


def test_the_campaign_records_train_a_tactile_model_from_the_command_line(tmp_path: Path, capsys):
    import json

    from bt_grasp.cli import main

    records = tmp_path / "outcomes.csv"
    rows = _separable_rows()
    with open(records, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    out = tmp_path / "tactile.btgs"
    assert main(["train", str(records), "--model", "tactile", "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["metrics"]["balanced_accuracy"] == pytest.approx(1.0)
    assert out.exists() and out.with_suffix(".png").exists() and out.with_suffix(".calibration.png").exists()
    assert main(["train", str(records), "--model", "tactile", "--out", str(out)]) == 2  # exists
