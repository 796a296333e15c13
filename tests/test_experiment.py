"""The experiment's planning, judging, summary, charts and report, on synthetic trials."""

import json
import math
import re

import numpy as np
import pytest

import bt_grasp.cli as cli
from bt_grasp.cli import experiment as exp_cli
from bt_grasp.errors import InputError
from bt_grasp.experiment import (
    COMPLEX_OBJECTS,
    SIMPLE_OBJECTS,
    RunSpec,
    Trial,
    gate_effect,
    judge_trial,
    parse_areas,
    parse_methods,
    parse_objects,
    plan_trials,
    summarise,
    summarise_method,
)
from bt_grasp.experiment_report import render_report, target_check
from bt_grasp.records import AttemptRecord, read_records


def _rec(trial, outcome, cause="", x=0.1, p=0.7):
    return AttemptRecord(
        time=float(trial.index),
        cell="sim",
        object=trial.object,
        area=trial.area,
        method=trial.method,
        calc_x=x,
        calc_y=0.45,
        calc_oz=math.pi,
        predicted_probability=p,
        outcome=outcome,
        failure_cause=cause,
    )


def test_plan_is_the_thesis_grid_and_pairs_the_methods():
    trials = plan_trials(("novel", "baseline"), SIMPLE_OBJECTS, (1, 2, 3, 4), 5, seed=0)
    assert len(trials) == 200
    assert [t.index for t in trials] == list(range(200))
    novel, base = trials[:100], trials[100:]
    assert {t.method for t in novel} == {"novel"} and {t.method for t in base} == {"baseline"}
    # Same object, area, repeat -> same seed for both methods; all 100 seeds distinct.
    assert [(t.object, t.area, t.repeat, t.seed) for t in novel] == [
        (t.object, t.area, t.repeat, t.seed) for t in base
    ]
    assert len({t.seed for t in novel}) == 100
    assert plan_trials(("novel",), SIMPLE_OBJECTS, (1, 2, 3, 4), 5, seed=0) == novel
    assert plan_trials(("novel",), SIMPLE_OBJECTS, (1, 2, 3, 4), 5, seed=1)[0].seed != novel[0].seed


def test_argument_parsers_accept_sets_and_names_and_refuse_the_rest():
    assert parse_objects("simple") == SIMPLE_OBJECTS
    assert parse_objects("complex") == COMPLEX_OBJECTS
    assert parse_objects("banana,o_shape") == ("banana", "o_shape")
    with pytest.raises(InputError, match="unknown object 'apple'"):
        parse_objects("banana,apple")
    assert parse_areas("1,3") == (1, 3)
    with pytest.raises(InputError, match="area 5 does not exist"):
        parse_areas("1,5")
    assert parse_methods("both") == ("novel", "baseline")
    with pytest.raises(InputError, match="--method"):
        parse_methods("random")
    with pytest.raises(InputError, match="trials-per-area"):
        plan_trials(("novel",), SIMPLE_OBJECTS, (1,), 0, 0)


def test_a_trial_succeeds_when_any_attempt_succeeds_else_takes_the_last_cause():
    t = Trial(0, "novel", "sponge", 1, 0, 42)
    assert judge_trial(t, [_rec(t, "failure", "ik"), _rec(t, "success")]).success
    o = judge_trial(t, [_rec(t, "failure", "gate", p=0.2), _rec(t, "failure", "ik")])
    assert (o.success, o.cause, o.attempts, o.gate_refusals) == (False, "ik", 2, 1)
    assert judge_trial(t, []).cause == "other"


def _synthetic_outcomes():
    """novel: 20 trials, 2 objects x 2 areas x 5. Area 1 of 'sponge': 2 IK failures, 1 gripper."""
    trials = plan_trials(("novel", "baseline"), ("sponge", "banana"), (1, 2), 5, seed=3)
    outs = []
    for t in trials:
        if t.method == "novel":
            fail = {("sponge", 1): {0: "ik", 1: "ik", 2: "gripper"}, ("banana", 2): {4: "slip"}}
        else:
            fail = {
                ("sponge", 1): {0: "ik"},
                ("banana", 1): {k: "gripper" for k in range(4)},
                ("banana", 2): {k: "slip" for k in range(3)},
            }
        cause = fail.get((t.object, t.area), {}).get(t.repeat)
        recs = [_rec(t, "failure", cause)] if cause else [_rec(t, "success")]
        outs.append(judge_trial(t, recs))
    return outs


def test_summary_rates_are_exact():
    outs = _synthetic_outcomes()
    s = summarise_method(outs, "novel", ("sponge", "banana"), (1, 2))
    assert (s.trials, s.successes, s.trials_excluding_ik) == (20, 16, 18)
    assert s.overall == 16 / 20 and s.excluding_ik == 16 / 18
    assert s.per_object == {"sponge": 7 / 10, "banana": 9 / 10}
    assert s.per_object_excluding_ik == {"sponge": 7 / 8, "banana": 9 / 10}
    assert s.per_area == {1: 7 / 10, 2: 9 / 10}
    assert s.per_area_excluding_ik == {1: 7 / 8, 2: 9 / 10}
    assert s.failure_causes == {"ik": 2, "gripper": 1, "slip": 1}
    b = summarise_method(outs, "baseline", ("sponge", "banana"), (1, 2))
    assert b.overall == 12 / 20 and b.per_object["banana"] == 3 / 10


def test_summary_json_has_the_issue_layout():
    spec = RunSpec(("novel", "baseline"), ("sponge", "banana"), (1, 2), 5, 3)
    doc = summarise(_synthetic_outcomes(), spec)
    json.dumps(doc)  # plain JSON
    for m in ("novel", "baseline"):
        d = doc["methods"][m]
        assert {"overall", "excluding_ik", "trials", "per_object", "per_area"} <= set(d)
        assert list(d["per_area"]) == ["1", "2"]
        assert list(d["per_object"]) == ["sponge", "banana"]
    assert doc["methods"]["novel"]["overall"] == 0.8
    assert doc["run"]["seed"] == 3 and doc["run"]["object_set"] == "custom"


def test_rate_over_no_trials_is_none():
    spec = RunSpec(("novel",), ("sponge",), (1, 2), 1, 0)
    t = plan_trials(("novel",), ("sponge",), (1,), 1, 0)[0]
    doc = summarise([judge_trial(t, [_rec(t, "failure", "ik")])], spec)
    d = doc["methods"]["novel"]
    assert d["excluding_ik"] is None and d["per_area"]["2"] is None and d["overall"] == 0.0


def test_gate_effect_counts_avoided_failures_and_lost_successes():
    t = Trial(0, "novel", "sponge", 1, 0, 1)
    recs = [
        _rec(t, "success"),
        _rec(t, "success"),
        _rec(t, "failure", "ik"),
        _rec(t, "failure", "gripper"),
        _rec(t, "success"),
    ]
    g = gate_effect(recs, [0.9, 0.3, 0.1, 0.6, 0.5], threshold=0.5)
    assert (g.attempts, g.successes, g.failures) == (5, 3, 2)
    assert (g.refused, g.avoided, g.lost) == (2, 1, 1)  # 0.5 is not below the threshold
    assert g.success_rate_before == 3 / 5 and g.success_rate_after == 2 / 3
    with pytest.raises(InputError, match="5 attempts but 4"):
        gate_effect(recs, [0.1] * 4, 0.5)


def test_report_shows_thesis_beside_ours_and_explains_missed_targets():
    outs = _synthetic_outcomes()
    assert RunSpec(("novel",), SIMPLE_OBJECTS, (1, 2), 5, 3).object_set == "simple"
    # Re-label the synthetic trials as the simple set so the thesis's comparison applies.
    doc = summarise(outs, RunSpec(("novel", "baseline"), ("sponge", "banana"), (1, 2), 5, 3))
    doc["run"]["object_set"] = "simple"
    failures = {m: summarise_method(outs, m).failures for m in ("novel", "baseline")}
    text = render_report(doc, failures, charts=["per_area_overall.png"])
    assert "| novel | 80% (20) | 89% (18) | 80% (100) | 92% (87) |" in text
    assert "| baseline | 60% (20) | 63% (19) | 73% (100) | 86% (85) |" in text
    assert "novel >= 95% on the simple set: MISSED (80% of 20 trials)" in text
    assert "- sponge, area 1: 2 x ik" in text
    assert "![per_area_overall.png](per_area_overall.png)" in text


def test_complex_targets_include_beating_the_baseline():
    doc = {
        "run": {"object_set": "complex"},
        "methods": {"novel": {"overall": 0.92, "trials": 80}, "baseline": {"overall": 0.5}},
    }
    assert target_check(doc) == [
        ("novel >= 90% on the complex set", True, "92% of 80 trials"),
        ("novel better than the baseline on the complex set", True, "92% vs 50%"),
    ]


# --------------------------------------------------------------------------- the command
class FakeCell:
    """A stand-in for the sim + tree: failures by area and cause, seeded by the trial."""

    def __init__(self):
        self.calls = []

    def __call__(self, trial):
        self.calls.append(trial)
        rng = np.random.default_rng(trial.seed)
        t = trial
        x = {1: 0.7, 2: 0.4, 3: 0.1, 4: -0.2}[t.area]
        if t.area == 1 and rng.random() < 0.6:
            return [_rec(t, "failure", "ik", x=x, p=0.1)]
        if rng.random() < (0.1 if t.method == "novel" else 0.3):
            return [_rec(t, "failure", "gripper", x=x), _rec(t, "success", x=x)][
                : 1 + int(rng.random() < 0.5)
            ]
        return [_rec(t, "success", x=x, p=0.9)]


def _args(tmp_path, *extra):
    import argparse

    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="command")
    exp_cli.add_parser(sub)
    if "--trials-per-area" not in extra:
        extra = ("--trials-per-area", "2", *extra)
    return p.parse_args(["experiment", "--out", str(tmp_path / "out"), *extra])


def test_experiment_command_writes_records_summary_charts_and_report(tmp_path, capsys):
    fake = FakeCell()
    args = _args(tmp_path, "--method", "both", "--objects", "simple", "--seed", "5")
    assert exp_cli.run(args, run_trial=fake) == 0
    out = tmp_path / "out"
    assert len(fake.calls) == 2 * 5 * 4 * 2
    records = read_records(out / "records.csv")
    assert len(records) == sum(len(fake(t)) for t in fake.calls[:80])  # every attempt, in order
    doc = json.loads((out / "summary.json").read_text())
    assert doc["methods"]["novel"]["trials"] == 40 and doc["run"]["seed"] == 5
    expected = summarise_method([judge_trial(t, fake(t)) for t in fake.calls[:80]], "novel")
    assert doc["methods"]["novel"]["overall"] == expected.overall
    for stem in (
        "per_object_overall",
        "per_object_excluding_ik",
        "per_area_overall",
        "per_area_excluding_ik",
    ):
        assert (out / f"{stem}.png").read_bytes()[:4] == b"\x89PNG"
    report = (out / "report.md").read_text()
    assert "80% (100)" in report and "--seed 5" in report
    err = capsys.readouterr().err
    assert err.count("\n") == 80 + 2 and "[80/80] baseline soft_ball area 4 #2" in err


def test_every_method_gets_its_report_beside_the_thesiss_own_method(tmp_path):
    # --method all: the thesis's planner too, whose figures the thesis reported as its "novel"
    # (the report once stopped on it with a KeyError after every trial had run).
    fake = FakeCell()
    args = _args(tmp_path, "--method", "all", "--objects", "simple", "--trials-per-area", "1")
    assert exp_cli.run(args, run_trial=fake) == 0
    report = (tmp_path / "out" / "report.md").read_text()
    for m in ("novel", "thesis"):
        assert re.search(rf"^\| {m} \| .* \| 80% \(100\) \| 92% \(87\) \|$", report, re.M), m
    assert re.search(r"^\| baseline \| .* \| 73% \(100\) \| 86% \(85\) \|$", report, re.M)


def test_experiment_refuses_to_replace_an_existing_run_unless_forced(tmp_path):
    fake = FakeCell()
    args = _args(tmp_path, "--method", "novel", "--objects", "sponge", "--areas", "2")
    assert exp_cli.run(args, run_trial=fake) == 0
    out = tmp_path / "out"
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with pytest.raises(InputError, match="records.csv: already exists .use --force"):
        exp_cli.run(args, run_trial=fake)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    (out / "records.csv").unlink()  # the summary and the report alone are refused too
    with pytest.raises(InputError, match="summary.json: already exists"):
        exp_cli.run(args, run_trial=fake)
    forced = _args(tmp_path, "--method", "novel", "--objects", "sponge", "--areas", "2", "--force")
    assert exp_cli.run(forced, run_trial=fake) == 0
    # The forced run's records replace the first run's (not appended to them).
    assert (out / "records.csv").read_bytes().count(b"\n") == before["records.csv"].count(b"\n")


def test_experiment_evaluates_a_gate_on_its_attempts(tmp_path):
    from bt_grasp.stability import StabilityModel

    X = np.array([[x, 0.45, math.pi] for x in np.linspace(-0.3, 0.8, 40)])
    model = StabilityModel(max_depth=1).fit(X, (X[:, 0] < 0.6).astype(int))
    model.save(tmp_path / "m.btgs")
    fake = FakeCell()
    args = _args(
        tmp_path,
        "--method",
        "novel",
        "--objects",
        "sponge,banana",
        "--no-gate",
        "--evaluate-gate",
        str(tmp_path / "m.btgs"),
    )
    assert exp_cli.run(args, run_trial=fake) == 0
    doc = json.loads((tmp_path / "out" / "summary.json").read_text())
    g = doc["gate_effect"]["novel"]
    recs = read_records(tmp_path / "out" / "records.csv")
    far = [r for r in recs if r.calc_x > 0.6]  # area 1: the model refuses all of them
    assert g["refused"] == len(far)
    assert g["attempts_avoided"] == sum(not r.succeeded for r in far)
    assert g["good_grasps_lost"] == sum(r.succeeded for r in far)
    assert doc["run"]["gate"] == "off (threshold 0)"


def test_experiment_bad_arguments_exit_2_with_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cli, "COMMAND_MODULES", ("experiment",))
    for argv, words in (
        (["--objects", "apple"], "unknown object 'apple'"),
        (["--areas", "0"], "area 0 does not exist"),
        (["--faults", "gremlins=0.5"], "unknown fault 'gremlins'"),
        (["--model", str(tmp_path / "none.btgs")], "no such model file"),
    ):
        code = cli.main(["experiment", "--trials-per-area", "1", "--out", str(tmp_path / "o"), *argv])
        err = capsys.readouterr().err
        assert code == 2 and words in err and err.count("\n") == 1
    assert not (tmp_path / "o" / "records.csv").exists()


# --------------------------------------------------------------------------- the real cell
def test_small_experiment_in_the_simulated_cell(tmp_path, monkeypatch):
    """CI's small version of the reproduction: the real tree in the MuJoCo cell, 2 trials."""
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    args = _args(
        tmp_path,
        "--method",
        "both",
        "--objects",
        "tennis_ball",
        "--areas",
        "3",
        "--trials-per-area",
        "1",
        "--seed",
        "0",
    )
    assert exp_cli.run(args) == 0
    out = tmp_path / "out"
    records = read_records(out / "records.csv")
    assert [(r.cell, r.object, r.area, r.method) for r in records] == [
        ("sim", "tennis_ball", 3, "novel"),
        ("sim", "tennis_ball", 3, "baseline"),
    ]
    novel = records[0]
    # The grasp was computed in area 3 (x 0.05-0.25 m) on the belt (y 0.355-0.547 m), with the
    # thesis's fixed gripper range Oz in [pi/2, 3pi/2], and the bundled model's probability.
    assert 0.05 - 0.04 <= novel.calc_x <= 0.25 + 0.04 and 0.355 <= novel.calc_y <= 0.547
    assert math.pi / 2 <= novel.calc_oz <= 3 * math.pi / 2
    assert 0.0 <= novel.predicted_probability <= 1.0
    assert novel.succeeded, novel  # a ball in the middle of the belt: the novel method picks it
    doc = json.loads((out / "summary.json").read_text())
    for m, r in zip(("novel", "baseline"), records):
        assert doc["methods"][m]["trials"] == 1
        assert doc["methods"][m]["overall"] == (1.0 if r.succeeded else 0.0)
        assert doc["methods"][m]["per_area"] == {"3": doc["methods"][m]["overall"]}


def test_a_trial_whose_session_raises_is_kept_as_an_errored_failure(tmp_path):
    from bt_grasp.errors import PlanningError

    fake = FakeCell()

    def flaky(trial):
        if trial.index == 1:
            raise PlanningError("straight segment breaks a limit")
        return fake(trial)

    args = _args(
        tmp_path, "--method", "novel", "--objects", "sponge", "--areas", "3", "--trials-per-area", "3"
    )
    assert exp_cli.run(args, run_trial=flaky) == 0
    doc = json.loads((tmp_path / "out" / "summary.json").read_text())
    s = doc["methods"]["novel"]
    assert s["trials"] == 3 and s["failure_causes"].get("other") == 1
    assert s["errors"] == ["trial 2 (sponge, area 3): PlanningError: straight segment breaks a limit"]
    assert "PlanningError: straight segment breaks a limit" in (tmp_path / "out" / "report.md").read_text()

    def buggy(trial):
        raise KeyError("a wiring bug is not an outcome")

    with pytest.raises(KeyError):
        exp_cli.run(_args(tmp_path / "b", "--method", "novel", "--objects", "sponge"), run_trial=buggy)
