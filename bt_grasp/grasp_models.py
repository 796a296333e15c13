"""Grasp-stability models that learn the grasp, not the reach (docs/grasp_models.md).

Beside the thesis's gate on (x, y, oz) (:mod:`.stability`), two decision trees learn from a
grasp-outcome campaign (``bt-grasp sim outcomes``: grasps executed in the simulated cell, the
physics deciding):

* ``geometry``, before the grasp: the grasp's geometry on the contour
  (:data:`bt_grasp.grasp.features.GEOMETRY_FEATURES`: width and its margins, the contact
  normals' angles, the closing line's distance from the area centroid, the pads on material,
  the planner's terms);
* ``tactile``, after the close and before the lift: the 14 taxels (:data:`TACTILE_FEATURES`:
  total force, the pads' balance, each pad's contact centroid and spread). The tree lifts when
  it predicts a hold and re-grasps otherwise (behaviours/gripper.py, TactileStability).

Labels: 1 when the object was held to the end of the trial without slipping or turning in the
fingers. Trials the grasp does not decide (IK, an arm fault, perception) are left out of both;
the tactile model also leaves out the closes the taxel check already refuses (it decides only
among the grasps that would otherwise be lifted). The evaluation is
:mod:`.stability_evaluation`'s: duplicates dropped, split grouped by scene (one object placed
once: every grasp of it on one side), the baselines "always success" and the best one-feature
threshold beside the model, and a calibration curve of its probabilities.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bt_grasp.decision_tree import TreeArrays
from bt_grasp.errors import InputError
from bt_grasp.grasp.features import GEOMETRY_FEATURES
from bt_grasp.inputs import read_input_text
from bt_grasp.model_file import ModelDocument, read_model_file, write_model_file
from bt_grasp.stability import FAILURE, SUCCESS, TrainingError, _versions

KIND_GEOMETRY = "geometry"
KIND_TACTILE = "tactile"
KINDS = (KIND_GEOMETRY, KIND_TACTILE)
TAXELS_PER_PAD = 7
TACTILE_FEATURES = (
    "total_n",  # both pads' force
    "balance",  # the weaker pad's force over the stronger's
    "centroid_0",  # pad 0's force-weighted position along the pad, -1 .. 1 (its ends)
    "centroid_1",
    "spread_0",  # the force-weighted spread about it, in the same units
    "spread_1",
    "active_0",  # taxels carrying more than ACTIVE_SHARE of their pad's force
    "active_1",
    "peak_share",  # the most loaded taxel's share of both pads' force
)
FEATURES_OF = {KIND_GEOMETRY: GEOMETRY_FEATURES, KIND_TACTILE: TACTILE_FEATURES}
ACTIVE_SHARE = 0.05
NOT_THE_GRASP = "not the grasp"  # drivers/sim/grasp_campaign.py's outcome for IK, arm, perception
MISSED = "missed"
BUNDLED_TACTILE_MODEL = "tactile_model.btgs"
TAXEL_COLUMNS = tuple(f"taxel_{k}" for k in range(2 * TAXELS_PER_PAD))
REQUIRED_COLUMNS = ("scene", "outcome", "held", *GEOMETRY_FEATURES, *TAXEL_COLUMNS)
CALIBRATION_BINS = 5

_TAXEL_POS = np.linspace(-1.0, 1.0, TAXELS_PER_PAD)


class GraspModelError(InputError):
    """A grasp model file that is not a geometry or tactile model of these features."""


def tactile_features(taxels: Any) -> np.ndarray:
    """:data:`TACTILE_FEATURES` of one reading: 14 taxel forces (N), pad 0's 7 then pad 1's."""
    t = np.clip(np.asarray(taxels, dtype=float).reshape(2, TAXELS_PER_PAD), 0.0, None)
    if not np.all(np.isfinite(t)):
        raise InputError("taxels: every reading must be a finite number (N)")
    pad = t.sum(axis=1)
    total = float(pad.sum())
    out = [total, float(pad.min() / pad.max()) if pad.max() > 0 else 0.0]
    centroid, spread, active = [], [], []
    for k in range(2):
        if pad[k] > 0:
            w = t[k] / pad[k]
            c = float(w @ _TAXEL_POS)
            centroid.append(c)
            spread.append(float(math.sqrt(max(w @ (_TAXEL_POS - c) ** 2, 0.0))))
            active.append(float(np.count_nonzero(w > ACTIVE_SHARE)))
        else:
            centroid.append(0.0)
            spread.append(0.0)
            active.append(0.0)
    out += centroid + spread + active
    out.append(float(t.max() / total) if total > 0 else 0.0)
    return np.asarray(out)


# --------------------------------------------------------------------------- records
@dataclass(frozen=True)
class OutcomeRows:
    """A campaign's rows for one model: features, labels, the scene of each row."""

    X: np.ndarray
    y: np.ndarray
    groups: np.ndarray
    names: tuple[str, ...]
    left_out: int  # rows the model does not learn from (not decided by the grasp / refused)


def read_outcome_records(path: str | Path) -> list[dict[str, str]]:
    """The rows of a ``bt-grasp sim outcomes`` file; InputError naming a missing column."""
    text = read_input_text(Path(path), "records")
    reader = csv.DictReader(io.StringIO(text))
    missing = [c for c in REQUIRED_COLUMNS if c not in (reader.fieldnames or ())]
    if missing:
        raise InputError(
            f"{path}: not a grasp-outcome file (bt-grasp sim outcomes): no column '{missing[0]}'"
        )
    return list(reader)


def _number(row: dict[str, str], column: str, where: str) -> float:
    try:
        v = float(row[column])
    except (TypeError, ValueError):
        raise InputError(f"{where}: column '{column}' is '{row.get(column)}', not a number") from None
    if not math.isfinite(v):
        raise InputError(f"{where}: column '{column}' is not finite")
    return v


def outcome_rows(
    kind: str, records_by_file: list[list[dict[str, str]]], contact_threshold_n: float, files: list[str]
) -> OutcomeRows:
    """The rows ``kind``'s model learns from (the module docstring), grouped by (file, scene)."""
    if kind not in KINDS:
        raise InputError(f"--model: '{kind}' is not one of {', '.join(KINDS)}")
    X: list[np.ndarray] = []
    y: list[int] = []
    groups: list[str] = []
    left = 0
    for f, (rows, name) in enumerate(zip(records_by_file, files)):
        for n, row in enumerate(rows):
            where = f"{name} row {n + 2}"
            outcome = row["outcome"]
            if outcome == NOT_THE_GRASP:
                left += 1
                continue
            taxels = [_number(row, c, where) for c in TAXEL_COLUMNS]
            if kind == KIND_TACTILE:
                forces = (sum(taxels[:TAXELS_PER_PAD]), sum(taxels[TAXELS_PER_PAD:]))
                if outcome == MISSED or min(forces) < contact_threshold_n:
                    left += 1  # the taxel check refuses it before any model is asked
                    continue
                X.append(tactile_features(taxels))
            else:
                X.append(np.array([_number(row, c, where) for c in GEOMETRY_FEATURES]))
            held = _number(row, "held", where)
            if held not in (0.0, 1.0):
                raise InputError(f"{where}: column 'held' must be 0 or 1, got {row['held']}")
            y.append(SUCCESS if held == 1.0 else FAILURE)
            groups.append(f"{f}/{row['scene']}")
    names = FEATURES_OF[kind]
    Xa = np.asarray(X, dtype=float).reshape(-1, len(names))
    return OutcomeRows(Xa, np.asarray(y, dtype=int), np.asarray(groups, dtype=object), names, left)


# --------------------------------------------------------------------------- the model
class GraspModel:
    """P(held | features) from a Gini decision tree over one kind's features."""

    def __init__(self, kind: str, tree: TreeArrays, params: dict[str, Any], info: dict[str, Any]) -> None:
        self.kind = kind
        self.feature_names = FEATURES_OF[kind]
        self.tree_ = tree
        self.params = params
        self.info = info
        self.estimator_: Any = None  # the DecisionTreeClassifier when fitted here (plot_tree)

    @classmethod
    def fit(cls, kind: str, X: np.ndarray, y: np.ndarray, params: dict[str, Any], seed: int) -> GraspModel:
        from sklearn.tree import DecisionTreeClassifier

        if len(np.unique(y)) < 2:
            raise TrainingError("the records hold one class only: a grasp model needs holds and failures")
        est = DecisionTreeClassifier(criterion="gini", random_state=seed, **params)
        est.fit(X, y)
        model = cls(kind, TreeArrays.from_estimator(est), {**params, "random_state": seed}, {})
        model.estimator_ = est
        return model

    def predict_proba(self, X: Any) -> np.ndarray:
        """P(held) of each row of X (N, n_features) -> (N,)."""
        Xa = np.asarray(X, dtype=float).reshape(-1, len(self.feature_names))
        proba = self.tree_.predict_proba(Xa)
        return proba[:, self.tree_.classes.index(SUCCESS)]

    def predict(self, X: Any) -> np.ndarray:
        Xa = np.asarray(X, dtype=float).reshape(-1, len(self.feature_names))
        return self.tree_.predict(Xa).astype(int)

    def save(self, path: str | Path) -> None:
        write_model_file(
            path,
            ModelDocument(
                kind=self.kind,
                feature_names=self.feature_names,
                tree=self.tree_,
                params=self.params,
                metrics=self.info.get("metrics"),
                info={k: v for k, v in self.info.items() if k != "metrics"},
                versions=_versions(),
            ),
        )

    @classmethod
    def load(cls, path: str | Path, kind: str) -> GraspModel:
        """A model file of ``kind``; GraspModelError naming what differs."""
        p = Path(path)
        doc = read_model_file(p, GraspModelError)
        if doc.kind != kind:
            raise GraspModelError(f"{p}: a '{doc.kind}' model, not a {kind} grasp model")
        if doc.feature_names != FEATURES_OF[kind]:
            raise GraspModelError(
                f"{p}: model features differ from the {kind} model's ({', '.join(FEATURES_OF[kind])})"
            )
        if doc.tree.classes != (FAILURE, SUCCESS):
            raise GraspModelError(f"{p}: model field 'tree': classes must be [0, 1]")
        info = dict(doc.info)
        info["metrics"] = doc.metrics
        info["path"] = str(p)
        return cls(kind, doc.tree, dict(doc.params), info)


def bundled_tactile_model() -> GraspModel:
    """The tactile model in ``bt_grasp/data/`` (trained on docs/results/grasp_outcomes)."""
    from bt_grasp.stability import bundled_path

    return GraspModel.load(bundled_path(BUNDLED_TACTILE_MODEL), KIND_TACTILE)


# --------------------------------------------------------------------------- evaluation
@dataclass(frozen=True)
class GraspModelEvaluation:
    """What ``bt-grasp train --model geometry|tactile --json`` prints, and the model."""

    model: GraspModel
    metrics: dict[str, float]
    always_success: dict[str, float]
    best_rule: Any  # stability_evaluation.ThresholdRule
    best_rule_metrics: dict[str, float]
    used: int
    duplicates_dropped: int
    left_out: int
    n_train: int
    n_test: int
    n_test_failures: int
    best_params: dict[str, int]
    calibration: dict[str, list[float]]  # per bin of predicted P(held): mean predicted, observed, count

    def to_json(self) -> dict[str, Any]:
        return {
            "model": self.model.kind,
            "metrics": self.metrics,
            "baselines": {
                "always_success": self.always_success,
                "best_single_feature": {**self.best_rule.to_dict(), **self.best_rule_metrics},
            },
            "split": "grouped by scene (one object placed once), duplicates dropped",
            "records": {
                "used": self.used,
                "duplicates_dropped": self.duplicates_dropped,
                "left_out": self.left_out,
            },
            "test": {"attempts": self.n_test, "failures": self.n_test_failures},
            "train": {"attempts": self.n_train, "best_params": self.best_params},
            "calibration": self.calibration,
        }


def calibration_bins(y: np.ndarray, p: np.ndarray, bins: int = CALIBRATION_BINS) -> dict[str, list[float]]:
    """Equal-width bins of predicted P(held) in [0, 1]: each non-empty bin's mean prediction,
    observed share held and count (a calibrated model's points lie on the diagonal)."""
    edges = np.linspace(0.0, 1.0, bins + 1)
    which = np.clip(np.digitize(p, edges[1:-1]), 0, bins - 1)
    out: dict[str, list[float]] = {"predicted": [], "observed": [], "count": []}
    for b in range(bins):
        m = which == b
        if np.any(m):
            out["predicted"].append(float(np.mean(p[m])))
            out["observed"].append(float(np.mean(y[m] == SUCCESS)))
            out["count"].append(float(np.count_nonzero(m)))
    return out


def evaluate_grasp_model(
    kind: str, rows: OutcomeRows, cfg: Any, seed: int = 0, source: str = ""
) -> GraspModelEvaluation:
    """Dedupe, split grouped by scene, grid-search (``cfg``: the [stability] grid), fit and score
    beside the baselines on the held-out scenes."""
    from bt_grasp.stability_evaluation import (
        best_single_feature,
        drop_duplicates,
        evaluation_info,
        grouped_grid_search,
        scores,
    )

    Xd, yd, gd, dropped = drop_duplicates(rows.X, rows.y, rows.groups)
    tr, te, best, cv_score = grouped_grid_search(Xd, yd, gd, cfg, seed)
    model = GraspModel.fit(kind, Xd[tr], yd[tr], best, seed)
    y_te = yd[te]
    metrics = scores(y_te, model.predict(Xd[te]))
    rule = best_single_feature(Xd[tr], yd[tr], rows.names)
    model.info = {
        **evaluation_info(
            source or "grasp-outcome records",
            seed,
            "grouped by scene, duplicates dropped",
            len(yd),
            dropped,
            (tr, te),
            best,
            cv_score,
        ),
        "metrics": metrics,
    }
    return GraspModelEvaluation(
        model=model,
        metrics=metrics,
        always_success=scores(y_te, np.full(len(y_te), SUCCESS)),
        best_rule=rule,
        best_rule_metrics=scores(y_te, rule.predict(Xd[te])),
        used=int(len(yd)),
        duplicates_dropped=dropped,
        left_out=rows.left_out,
        n_train=int(len(tr)),
        n_test=int(len(te)),
        n_test_failures=int(np.sum(y_te == FAILURE)),
        best_params=best,
        calibration=calibration_bins(y_te, model.predict_proba(Xd[te])),
    )
