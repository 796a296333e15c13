"""Evidence for a grasp-stability model that can be trusted: no leaks, and the baselines beside it.

The thesis's procedure (:func:`bt_grasp.stability.train_stability_model`) splits attempts at
random. On a cell's own records that overstates a model twice: two runs with the same seed write
the same attempts (an exact twin of a test row sits in the training part), and attempts of one
trial share its object, area and belt position (the split puts a trial on both sides). And a
number alone says little: on records where 93% of the attempts succeed, "always success" scores
0.93 accuracy, and a one-feature rule (x below the reach limit) can score what the tree scores.

:func:`evaluate_stability` therefore

1. drops exact duplicates (the same features and outcome; the first is kept),
2. splits by groups: the attempts of one object at one belt area in one records file (a trial of
   ``bt-grasp experiment`` is one of these or part of one; rows without an object are their own
   group), so that no trial is on both sides; scikit-learn's StratifiedGroupKFold keeps both
   classes in every part, one fold of ``round(1 / test_fraction)`` held out, and the grid search
   folds grouped the same way,
3. reports the model's accuracy, balanced accuracy, precision, recall and F1 on the held-out part
   beside two baselines on the same part: ``always_success`` and ``best_single_feature`` (the
   threshold on one feature, and its side, with the best balanced accuracy on the training part).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from bt_grasp.stability import FAILURE, FEATURES, SUCCESS, StabilityModel, TrainingError

SPLIT_GROUPED = "grouped"
SPLIT_THESIS = "thesis"
SPLITS = (SPLIT_GROUPED, SPLIT_THESIS)


def scores(y_true: np.ndarray, y_pred: np.ndarray) -> dict[str, float]:
    """Accuracy, balanced accuracy and the success class's precision, recall and F1."""
    from sklearn.metrics import (
        accuracy_score,
        balanced_accuracy_score,
        f1_score,
        precision_score,
        recall_score,
    )

    kw: dict[str, Any] = dict(pos_label=SUCCESS, zero_division=0)
    return {
        "accuracy": float(accuracy_score(y_true, y_pred)),
        "balanced_accuracy": float(balanced_accuracy_score(y_true, y_pred)),
        "precision": float(precision_score(y_true, y_pred, **kw)),
        "recall": float(recall_score(y_true, y_pred, **kw)),
        "f1": float(f1_score(y_true, y_pred, **kw)),
    }


def drop_duplicates(
    X: np.ndarray, y: np.ndarray, groups: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Rows whose features and outcome repeat an earlier row's are dropped: (X, y, groups, dropped)."""
    keyed = np.column_stack([X, y.astype(float)])
    _, first = np.unique(keyed, axis=0, return_index=True)
    keep = np.sort(first)
    return X[keep], y[keep], groups[keep], int(len(y) - len(keep))


@dataclass(frozen=True)
class ThresholdRule:
    """success when ``feature <= threshold`` (``below``) or ``feature > threshold`` (not);
    ``column``: the feature's column of X (None: its place in the gate's FEATURES)."""

    feature: str
    threshold: float
    below: bool
    column: int | None = None

    def predict(self, X: np.ndarray) -> np.ndarray:
        col = X[:, FEATURES.index(self.feature) if self.column is None else self.column]
        hit = col <= self.threshold if self.below else col > self.threshold
        return np.where(hit, SUCCESS, FAILURE)

    def to_dict(self) -> dict[str, Any]:
        return {
            "feature": self.feature,
            "threshold": self.threshold,
            "success_when": "<=" if self.below else ">",
        }


def best_single_feature(X: np.ndarray, y: np.ndarray, names: tuple[str, ...] = FEATURES) -> ThresholdRule:
    """The one-feature threshold (midway between neighbouring training values) and side with the
    best balanced accuracy on (X, y); ties go to the earlier feature, then the lower threshold.
    ``names``: the columns of X (default the gate's features)."""
    pos, neg = max(int(np.sum(y == SUCCESS)), 1), max(int(np.sum(y == FAILURE)), 1)
    best: tuple[float, ThresholdRule] | None = None
    column = None if names == FEATURES else 0
    for f, name in enumerate(names):
        order = np.argsort(X[:, f], kind="stable")
        col, lab = X[order, f], y[order]
        # Cumulative successes and failures at or below each cut (after the last equal value).
        succ_le = np.cumsum(lab == SUCCESS)
        fail_le = np.cumsum(lab == FAILURE)
        cut = np.flatnonzero(np.diff(col) > 0)  # index of the last row below each threshold
        for i in cut.tolist():
            thr = float((col[i] + col[i + 1]) / 2.0)
            tpr_below = succ_le[i] / pos  # success predicted at or below: recall of success
            tnr_below = (neg - fail_le[i]) / neg
            for below, bal in ((True, (tpr_below + tnr_below) / 2), (False, (2 - tpr_below - tnr_below) / 2)):
                if best is None or bal > best[0] + 1e-12:
                    best = (bal, ThresholdRule(name, thr, below, None if column is None else f))
    if best is None:  # every feature constant: no threshold separates anything
        return ThresholdRule(names[0], float(X[0, 0]) if len(X) else 0.0, True, column)
    return best[1]


@dataclass(frozen=True)
class StabilityEvaluation:
    """What ``bt-grasp train --json`` prints (:meth:`to_json`) and the model it trained."""

    model: StabilityModel
    metrics: dict[str, float]
    always_success: dict[str, float]
    best_rule: ThresholdRule
    best_rule_metrics: dict[str, float]
    split: str
    used: int
    duplicates_dropped: int
    n_train: int
    n_test: int
    n_test_failures: int
    best_params: dict[str, int]

    def to_json(self) -> dict[str, Any]:
        return {
            "metrics": self.metrics,
            "baselines": {
                "always_success": self.always_success,
                "best_single_feature": {**self.best_rule.to_dict(), **self.best_rule_metrics},
            },
            "split": self.split,
            "records": {"used": self.used, "duplicates_dropped": self.duplicates_dropped},
            "test": {"attempts": self.n_test, "failures": self.n_test_failures},
            "train": {"attempts": self.n_train, "best_params": self.best_params},
        }


def grouped_split(
    y: np.ndarray, groups: np.ndarray, test_fraction: float, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """(train, test) row indices: no group on both sides, both classes on each (one fold of
    StratifiedGroupKFold with round(1 / test_fraction) folds held out)."""
    from sklearn.model_selection import StratifiedGroupKFold

    n_splits = max(2, round(1.0 / test_fraction))
    if len(np.unique(groups)) < n_splits:
        raise TrainingError(
            f"too few groups to split without a leak: {len(np.unique(groups))} (object, area, file)"
            f" groups, need at least {n_splits}; use --split thesis for the thesis's random split"
        )
    folds = StratifiedGroupKFold(n_splits=n_splits, shuffle=True, random_state=seed)
    train, test = next(folds.split(np.zeros(len(y)), y, groups))
    return train, test


def grouped_grid_search(
    X: np.ndarray, y: np.ndarray, groups: np.ndarray, cfg: Any, seed: int
) -> tuple[np.ndarray, np.ndarray, dict[str, int], float]:
    """The grouped split and the grid search on its training part, folds grouped too:
    (train rows, test rows, best parameters, their mean balanced accuracy over the folds)."""
    from sklearn.model_selection import StratifiedGroupKFold

    from bt_grasp.stability import check_trainable, grid_search

    # Same refusals as the thesis's procedure (too few, one class), on what is left.
    check_trainable(len(y), int(np.sum(y == SUCCESS)), cfg)
    tr, te = grouped_split(y, groups, cfg.test_fraction, seed)
    if len(np.unique(y[tr])) < 2 or len(np.unique(y[te])) < 2:
        raise TrainingError("the grouped split left one class only on one side: too few failures to evaluate")
    # Every validation fold needs both classes: at most as many folds as there are groups
    # holding a failure (and a success).
    folds = min(
        cfg.cv_folds,
        len(np.unique(groups[tr][y[tr] == FAILURE])),
        len(np.unique(groups[tr][y[tr] == SUCCESS])),
    )
    if folds < 2:
        raise TrainingError("too few failures or groups in the training part for a grouped grid search")
    folded = StratifiedGroupKFold(n_splits=folds, shuffle=True, random_state=seed)
    search = grid_search(cfg, seed, folded, scoring="balanced_accuracy")
    search.fit(X[tr], y[tr], groups=groups[tr])
    best = {k: int(v) for k, v in search.best_params_.items()}
    return tr, te, best, float(search.best_score_)


def evaluation_info(
    source: str,
    seed: int,
    split: str,
    n_records: int,
    dropped: int,
    parts: tuple[np.ndarray, np.ndarray],
    best: dict[str, int],
    cv_score: float,
) -> dict[str, Any]:
    """What a model evaluated on a grouped split says about itself (its file's ``info``)."""
    return {
        "source": source,
        "seed": seed,
        "split": split,
        "n_records": int(n_records),
        "duplicates_dropped": dropped,
        "n_train": int(len(parts[0])),
        "n_test": int(len(parts[1])),
        "best_params": best,
        "cv_balanced_accuracy": cv_score,
    }


def evaluate_stability(
    X: Any, y: Any, groups: Any, cfg: Any, seed: int = 0, split: str = SPLIT_GROUPED, source: str = ""
) -> StabilityEvaluation:
    """Dedupe, split (``grouped``, or the thesis's ``thesis``), grid-search, fit, score beside
    the baselines. ``cfg`` is a StabilityConfig; ``groups`` one label per row."""
    from bt_grasp.stability import Metrics, train_stability_model

    if split not in SPLITS:
        raise ValueError(f"split must be one of {', '.join(SPLITS)}, got {split!r}")
    Xa = np.asarray(X, dtype=float).reshape(-1, len(FEATURES))
    ya = np.asarray(y, dtype=int).ravel()
    ga = np.asarray(groups).ravel()
    Xd, yd, gd, dropped = drop_duplicates(Xa, ya, ga)
    if split == SPLIT_THESIS:
        # The thesis's split on the deduplicated rows: train_stability_model's own checks apply.
        result = train_stability_model(Xd, yd, cfg, seed=seed, source=source)
        tr, te = result.train_index, result.test_index
        model, best = result.model, result.best_params
    else:
        tr, te, best, cv_score = grouped_grid_search(Xd, yd, gd, cfg, seed)
        model = StabilityModel(random_state=seed, **best).fit(Xd[tr], yd[tr])
        model.metrics = Metrics.compute(yd[te], model.predict(Xd[te]))
        model.info = evaluation_info(
            source or "records",
            seed,
            "grouped by (records file, object, area), duplicates dropped",
            len(yd),
            dropped,
            (tr, te),
            best,
            cv_score,
        )
    rule = best_single_feature(Xd[tr], yd[tr])
    y_te = yd[te]
    return StabilityEvaluation(
        model=model,
        metrics=scores(y_te, model.predict(Xd[te])),
        always_success=scores(y_te, np.full(len(y_te), SUCCESS)),
        best_rule=rule,
        best_rule_metrics=scores(y_te, rule.predict(Xd[te])),
        split=(
            "grouped by (records file, object, area), duplicates dropped"
            if split == SPLIT_GROUPED
            else "the thesis's seeded stratified random split, duplicates dropped"
        ),
        used=int(len(yd)),
        duplicates_dropped=dropped,
        n_train=int(len(tr)),
        n_test=int(len(te)),
        n_test_failures=int(np.sum(y_te == FAILURE)),
        best_params=best,
    )


def records_groups(records_by_file: list[list[Any]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(X, y, groups) from each file's AttemptRecords, the rows :func:`records_to_xy` keeps."""
    from bt_grasp.stability import records_to_xy
    from bt_grasp.vocabulary import NON_GRASP_CAUSES

    Xs: list[np.ndarray] = []
    ys: list[np.ndarray] = []
    gs: list[str] = []
    for f, records in enumerate(records_by_file):
        kept = [r for r in records if r.failure_cause not in NON_GRASP_CAUSES and r.has_grasp]
        X, y = records_to_xy(kept)
        Xs.append(X)
        ys.append(y)
        gs.extend(f"{f}/{r.object}/{r.area}" if r.object else f"{f}/row{i}" for i, r in enumerate(kept))
    X = np.concatenate(Xs) if Xs else np.zeros((0, len(FEATURES)))
    y = np.concatenate(ys) if ys else np.zeros(0, dtype=int)
    return X, y, np.asarray(gs, dtype=object)
