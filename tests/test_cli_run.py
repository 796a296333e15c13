"""bt-grasp run on the simulated cell (short runs), its files, its errors, and Ctrl-C."""

from __future__ import annotations

import csv
import json
import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "osmesa")

from bt_grasp.behaviours.testing import belt_frame  # noqa: E402
from bt_grasp.cli import main  # noqa: E402
from bt_grasp.config import CellConfig  # noqa: E402
from bt_grasp.drivers.testing import ManualClock, MockArm, MockCamera, MockGripper, mock_cell  # noqa: E402
from bt_grasp.errors import DriverError  # noqa: E402
from bt_grasp.records import RECORD_FIELDS  # noqa: E402
from bt_grasp.trees.runner import run_session  # noqa: E402

SUMMARY_KEYS = {
    "picks",
    "succeeded",
    "failures",
    "cycle_s_median",
    "cycle_s_p95",
    "picks_per_hour",
    "phase_s_median",
    "compute_charge",
    "compute_s",
    "false_successes",
    "lost",
    "unreported_losses",
    "failed",
}


pytestmark = pytest.mark.usefixtures("clean_blackboard")


def test_a_short_sim_run_picks_places_and_writes_its_files(tmp_path, capsys):
    s, r, log = tmp_path / "s.json", tmp_path / "r.csv", tmp_path / "t.jsonl"
    code = main(
        [
            "run",
            "--objects",
            "sponge:4,tennis_ball:3",
            "--seed",
            "1",
            "--summary",
            str(s),
            "--record",
            str(r),
            "--log",
            str(log),
        ]
    )
    assert code == 0
    summary = json.loads(s.read_text())
    assert set(summary) == SUMMARY_KEYS
    assert summary["picks"] == 2 and summary["succeeded"] == 2 and summary["failures"] == {}
    assert summary["false_successes"] == 0 and summary["cycle_s_median"] > 0
    with r.open() as f:
        rows = list(csv.DictReader(f))
    assert [(row["object"], row["outcome"]) for row in rows] == [
        ("sponge", "success"),
        ("tennis_ball", "success"),
    ]
    assert list(rows[0]) == list(RECORD_FIELDS)
    assert log.read_text().count("\n") > 100
    captured = capsys.readouterr()
    assert (
        "pick 1/4: sponge: success in " in captured.err and "pick 2/4: tennis_ball: success" in captured.err
    )
    assert "stopped: the belt is empty" in captured.out
    assert "picks 2, succeeded 2 (100%)" in captured.out and "false successes: 0" in captured.out


def test_a_gripper_that_never_closes_is_never_a_success(tmp_path, capsys):
    s = tmp_path / "s.json"
    assert (
        main(["run", "--objects", "wood_block:4", "--faults", "gripper_no_close=1.0", "--summary", str(s)])
        == 0
    )
    summary = json.loads(s.read_text())
    # The first give-up leaves the object for a second attempt (two per object); the second
    # skips it. Each failure says what the fingers did, and that the fault was injected.
    timing = ("cycle_s_median", "cycle_s_p95", "phase_s_median", "compute_s", "failed")
    assert summary["picks_per_hour"] == 0.0  # two attempts, no success
    assert summary["compute_s"] > 0.0  # the realistic profile, run's default, charges it
    assert {k: v for k, v in summary.items() if k not in (*timing, "picks_per_hour")} == {
        "picks": 2,
        "succeeded": 0,
        "failures": {"gripper": 2},
        "compute_charge": "measured",
        "false_successes": 0,
        "lost": 0,
        "unreported_losses": 0,
    }
    assert [f["cause"] for f in summary["failed"]] == ["gripper", "gripper"]
    assert all("the fingers did not close" in f["message"] for f in summary["failed"])
    assert all(f["injected"].startswith("gripper_no_close x3 @") for f in summary["failed"])
    assert "failure (gripper)" in capsys.readouterr().err


def test_appending_to_a_first_format_records_file_says_what_it_cannot_keep(tmp_path, capsys):
    from bt_grasp.records import RECORD_FIELDS_V1

    r = tmp_path / "old.csv"
    old = ",".join(RECORD_FIELDS_V1) + "\n1.5,sim,sponge,1,novel,0.1,0.4,3.4,0.8,success,\n"
    r.write_text(old)
    assert main(["run", "--objects", "wood_block:4", "--picks", "1", "--record", str(r)]) == 0
    err = capsys.readouterr().err
    assert f"--record {r}: a first-format records file: its rows have no message and injected columns" in err
    text = r.read_text()
    assert text.startswith(old) and text.count("\n") == 3 and text.splitlines()[-1].count(",") == 10


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--faults", "bogus=0.1"], "faults: unknown fault 'bogus'"),
        (["--faults", "slip=2"], "faults.slip: must be a probability in [0, 1]"),
        (["--objects", "unicorn"], "--objects: unknown object 'unicorn'"),
        (["--objects", "sponge:9"], "--objects: area 9 of sponge must be in 1..4"),
        (["--picks", "0"], "argument --picks: must be an integer in [1, 1000000], got 0"),
        (["--seed", "-1"], "argument --seed: must be an integer in [0, 4294967295], got -1"),
        (["--cell", "real", "--objects", "sponge"], "--objects and --faults are for the simulated cell"),
        (["--model", "/no/such/model.btgs"], "/no/such/model.btgs"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys):
    assert main(["run", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("bt-grasp run: error: ") and message in err[0]


class InterruptingClock(ManualClock):
    """Ctrl-C arrives after some ticks (as SIGINT would, between two ticks)."""

    def __init__(self, after: int) -> None:
        super().__init__()
        self.after = after

    def sleep(self, duration_s: float) -> None:
        super().sleep(duration_s)
        if len(self.called("sleep")) == self.after:
            raise KeyboardInterrupt


class FailingArmDriver(MockArm):
    """A driver whose state read raises mid-motion (a broken connection, a driver bug)."""

    def __init__(self, clock, fail_after_polls: int) -> None:
        super().__init__(clock=clock)
        self.polls_left = fail_after_polls

    def poll(self):
        status = super().poll()
        if self.state().moving:
            self.polls_left -= 1
            if self.polls_left < 0:
                raise DriverError("arm connection lost")
        return status


class FixedModel:
    def predict_proba_success(self, x_m, y_m, oz_rad):
        return 0.9


def test_ctrl_c_stops_the_arm_and_ends_the_session_cleanly():
    cfg = CellConfig().with_section("consistency", required_count=3, max_frames=10)
    clock = InterruptingClock(after=60)  # mid-approach
    img = belt_frame(cfg, [("box", (900, 1010), (60, 40), 20.0)])
    arm = MockArm(clock=clock)
    cell = mock_cell(
        camera=MockCamera([img], clock=clock, repeat_last=True),
        arm=arm,
        gripper=MockGripper(clock=clock),
        clock=clock,
    )
    summary = run_session(cell, cfg, picks=3, model=FixedModel())
    assert summary.stopped == "interrupted (Ctrl-C): arm stopped"
    assert summary.picks == 0 and summary.succeeded == 0
    assert arm.call_names()[-1] == "stop" and not arm.state().moving
    q = arm.state().q_rad
    clock.advance(5.0)
    np.testing.assert_array_equal(arm.state().q_rad, q)


def test_an_error_raised_out_of_a_tick_propagates_with_the_arm_stopped():
    cfg = CellConfig().with_section("consistency", required_count=3, max_frames=10)
    clock = ManualClock()
    img = belt_frame(cfg, [("box", (900, 1010), (60, 40), 20.0)])
    arm = FailingArmDriver(clock, fail_after_polls=5)
    cell = mock_cell(
        camera=MockCamera([img], clock=clock, repeat_last=True),
        arm=arm,
        gripper=MockGripper(clock=clock),
        clock=clock,
    )
    with pytest.raises(DriverError, match="arm connection lost"):
        run_session(cell, cfg, picks=1, model=FixedModel())
    assert arm.call_names()[-1] == "stop" and not arm.state().moving
