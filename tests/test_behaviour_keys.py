"""The blackboard keys: one module of constants, declared by every behaviour, documented."""

from __future__ import annotations

import re
from pathlib import Path

import py_trees
import pytest

from bt_grasp.behaviours import base, keys
from bt_grasp.config import CellConfig
from bt_grasp.trees.pick_and_place import blackboard_table, create_root
from bt_grasp.vocabulary import FAILURE_CAUSES

ROOT = Path(__file__).resolve().parents[1]
NAMESPACES = ("/perception/", "/grasp/", "/motion/", "/gripper/", "/cell/", "/outcome/")


def test_every_key_constant_is_described_once_in_its_namespace():
    constants = {v for k, v in vars(keys).items() if k.isupper() and isinstance(v, str) and v.startswith("/")}
    assert constants == set(keys.ALL_KEYS)
    assert len(keys.ALL_KEYS) == len(set(keys.ALL_KEYS))
    assert all(k.startswith(NAMESPACES) for k in keys.ALL_KEYS)


def test_every_declared_key_is_a_known_constant():
    for node in create_root(CellConfig()).iterate():
        for key in getattr(node, "READS", ()) + getattr(node, "WRITES", ()):
            assert key in keys.ALL_KEYS, (type(node).__name__, key)


def test_behaviours_use_the_constants_not_literals():
    literal = re.compile(r"[\"'](/(perception|grasp|motion|gripper|cell|outcome)/\w+)[\"']")
    for path in sorted((ROOT / "behaviours").glob("*.py")):
        if path.name == "keys.py":
            continue
        assert not literal.findall(path.read_text(encoding="utf-8")), path.name


def test_the_docs_table_is_the_generated_one():
    doc = (ROOT / "docs" / "blackboard.md").read_text(encoding="utf-8")
    assert blackboard_table() in doc


def test_failure_causes_match_the_records():
    ours = {v for k, v in vars(base).items() if k.startswith("CAUSE_")}
    assert ours == set(FAILURE_CAUSES)


def test_the_tree_builds_from_the_default_config_where_py_trees_tools_look():
    import bt_grasp.trees

    default = [(type(n).__name__, n.name) for n in bt_grasp.trees.create_root().iterate()]
    assert default == [(type(n).__name__, n.name) for n in create_root(CellConfig()).iterate()]
    assert len(default) == 123  # with the Parallels of the approach and the place, the look-ahead


@pytest.mark.usefixtures("clean_blackboard")
def test_a_condition_cannot_write_a_failure_cause():
    from py_trees.common import Status

    from bt_grasp.behaviours.safety import SafetyGuard
    from bt_grasp.behaviours.timing import ClockTimeout

    guard = SafetyGuard("Safe?")
    assert keys.OUTCOME_CAUSE not in guard.bb.write
    # fail() reads /outcome/result first (a decided attempt keeps its cause): refused already.
    with pytest.raises(
        AttributeError, match="'Safe\\?' does not have read/write access to '/outcome/result'"
    ):
        guard.fail(base.CAUSE_ARM_FAULT, "a condition reporting a cause is a wiring mistake")
    timeout = ClockTimeout("t", py_trees.behaviours.Success("s"), 1.0, base.CAUSE_ARM_FAULT)
    assert {keys.OUTCOME_CAUSE, keys.OUTCOME_REASON} <= timeout.bb.write
    assert timeout.fail(base.CAUSE_ARM_FAULT, "timed out") == Status.FAILURE
    assert py_trees.blackboard.Blackboard.storage[keys.OUTCOME_CAUSE] == base.CAUSE_ARM_FAULT


def test_only_failure_reporting_behaviours_may_write_the_failure_cause():
    writers = {
        type(n).__name__ for n in create_root(CellConfig()).iterate() if keys.OUTCOME_CAUSE in _writes(n)
    }
    assert "SafetyGuard" not in writers and "CauseIs" not in writers and "ConveyorHelps" not in writers
    assert {
        "Perceive",
        "PlanApproach",
        "TactileCheck",
        "ClockTimeout",
        "MarkFault",
        "OpenAndAccount",
        "CheckNothingLost",
        "StartAttempt",
    } <= writers


def _writes(node) -> set[str]:
    bb = getattr(node, "bb", None)
    return set(bb.write) if bb is not None else set()
