"""bt-grasp sim objects / render / grasp: the JSON contracts, the frame, the errors (exit 2)."""

import json
import math

import cv2
import numpy as np
import pytest

from bt_grasp.cli import main
from bt_grasp.drivers.sim.cell import OBJECT_NAMES

DETECTION_ATOL_M = 0.015


def test_sim_objects_json_lists_the_names(capsys):
    assert main(["sim", "objects", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == list(OBJECT_NAMES)
    assert main(["sim", "objects"]) == 0
    assert capsys.readouterr().out.split() == list(OBJECT_NAMES)


def test_sim_render_writes_a_frame_that_plan_finds_at_the_ground_truth(tmp_path, capsys):
    out = tmp_path / "frame.png"
    assert (
        main(
            ["sim", "render", "--object", "banana", "--area", "2", "--seed", "5", "--out", str(out), "--json"]
        )
        == 0
    )
    truth = json.loads(capsys.readouterr().out)
    assert set(truth) == {"object", "area", "x", "y", "yaw"}
    assert truth["object"] == "banana" and truth["area"] == 2
    assert -math.pi <= truth["yaw"] < math.pi
    image = cv2.imread(str(out), cv2.IMREAD_UNCHANGED)
    assert image.shape == (1216, 1936) and image.dtype == np.uint8
    # The frame goes through `bt-grasp plan` as it is.
    assert main(["plan", str(out), "--json"]) == 0
    plan = json.loads(capsys.readouterr().out)
    assert len(plan["objects"]) == 1
    u, v = plan["objects"][0]["centroid_px"]
    x = (u - 556) * 1.416 / 1195 - 0.481  # the default calibration (thesis 4.5.1)
    y = (v - 935) * 0.192 / 166 + 0.355
    assert math.hypot(x - truth["x"], y - truth["y"]) < DETECTION_ATOL_M
    assert plan["grasp"] is not None


def test_sim_render_is_seeded(tmp_path, capsys):
    runs = []
    for k in range(2):
        assert (
            main(
                [
                    "sim",
                    "render",
                    "--object",
                    "sponge",
                    "--area",
                    "4",
                    "--seed",
                    "9",
                    "--out",
                    str(tmp_path / f"f{k}.png"),
                    "--json",
                ]
            )
            == 0
        )
        runs.append(json.loads(capsys.readouterr().out))
    assert runs[0] == runs[1]
    assert np.array_equal(
        cv2.imread(str(tmp_path / "f0.png"), cv2.IMREAD_UNCHANGED),
        cv2.imread(str(tmp_path / "f1.png"), cv2.IMREAD_UNCHANGED),
    )


@pytest.mark.parametrize(
    "args, message",
    [
        (["--object", "apple", "--area", "1"], "unknown object 'apple' (valid: sponge, wood_block"),
        (["--object", "sponge", "--area", "5"], "unknown belt area 5 (valid: 1, 2, 3, 4)"),
        (["--object", "sponge", "--area", "far"], "unknown belt area 'far' (valid: 1, 2, 3, 4)"),
        (["--object", "sponge", "--area", "1", "--faults", "bogus=1"], "unknown fault 'bogus'"),
    ],
)
def test_sim_render_refuses_bad_input_with_exit_2(tmp_path, capsys, args, message):
    out = tmp_path / "f.png"
    assert main(["sim", "render", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_sim_render_reports_a_dropped_frame(tmp_path, capsys):
    out = tmp_path / "f.png"
    code = main(
        ["sim", "render", "--object", "sponge", "--area", "1", "--faults", "camera_drop=1", "--out", str(out)]
    )
    err = capsys.readouterr().err
    if out.exists():  # the black-frame mode of the drop
        assert code == 0 and cv2.imread(str(out), cv2.IMREAD_UNCHANGED).max() == 0
    else:
        assert code == 2 and "dropped" in err


GRASP_KEYS = {"lifted", "held_s", "slip_mm", "rotation_deg", "dropped", "cause", "pads"}


def test_sim_grasp_json_reports_what_the_physics_made_of_the_grasp(capsys):
    # The planner's grasp of the block in area 3 holds; the same contacts again, given by
    # hand, are the same grasp in the base frame and hold too (the given path pre-shapes by
    # the contacts' width and margin, the planned one by the planner's checked opening).
    args = ["sim", "grasp", "--object", "wood_block", "--seed", "2", "--hold", "0.5", "--json"]
    assert main([*args, "--plan", "novel"]) == 0
    planned = json.loads(capsys.readouterr().out)
    assert GRASP_KEYS <= set(planned)
    assert planned["lifted"] and planned["cause"] is None and not planned["dropped"]
    assert planned["held_s"] == pytest.approx(0.5)
    assert len(planned["pads"]["force_n"]) == 2 and len(planned["pads"]["taxels"]) == 14
    assert sum(planned["pads"]["taxels"]) == pytest.approx(sum(planned["pads"]["force_n"]))
    contacts = ",".join(str(v) for v in planned["grasp_px"])
    assert main([*args, "--grasp", contacts]) == 0
    given = json.loads(capsys.readouterr().out)
    assert given["robot"] == planned["robot"] and given["grasp_px"] == planned["grasp_px"]
    assert given["lifted"] and given["cause"] is None


@pytest.mark.parametrize(
    "args, message",
    [
        (["--object", "apple", "--plan", "novel"], "unknown object 'apple'"),
        (["--object", "sponge", "--grasp", "1,2,3"], "--grasp: '1,2,3' is not U1,V1,U2,V2"),
        (["--object", "sponge", "--grasp", "900,1000,1200,1000"], "the gripper opens to 0.12 m"),
        (["--object", "sponge", "--plan", "best"], "--plan: 'best' is not one of novel, thesis, baseline"),
        (["--object", "sponge", "--plan", "novel", "--hold", "-1"], "--hold"),
        (["--object", "sponge"], "one of the arguments --grasp --plan is required"),
        (["--object", "sponge", "--plan", "novel", "--grasp", "1,2,3,4"], "not allowed with"),
    ],
)
def test_sim_grasp_refuses_bad_input_with_exit_2(capsys, args, message):
    try:
        code = main(["sim", "grasp", *args])
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_sim_outcomes_writes_one_row_a_trial_and_keeps_what_exists(tmp_path, capsys):
    import csv

    from bt_grasp.drivers.sim.grasp_campaign import COLUMNS, SOURCES

    out = tmp_path / "outcomes.csv"
    args = ["sim", "outcomes", "--objects", "wood_block", "--areas", "3", "--per-area", "1", "--drawn", "2"]
    assert main([*args, "--hold", "0.5", "--out", str(out)]) == 0
    with open(out, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert rows and list(rows[0]) == list(COLUMNS)
    assert {r["source"] for r in rows} <= set(SOURCES) and rows[0]["source"] == "novel"
    # The planner's grasp of a block in the middle of the belt holds, with both pads pressed.
    assert rows[0]["outcome"] == "held" and float(rows[0]["pad_force_0"]) > 1.0
    before = out.read_bytes()
    assert main([*args, "--out", str(out)]) == 2  # exists: nothing is replaced without --force
    assert out.read_bytes() == before
    assert main(["sim", "outcomes", "--objects", "nope", "--out", str(tmp_path / "x.csv")]) == 2
    assert "--objects: unknown object 'nope'" in capsys.readouterr().err
