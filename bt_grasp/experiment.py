"""The thesis's comparative experiment (5.3), as pure functions: plan the trials, judge each
trial from its attempt records, summarise (the report's text is :mod:`bt_grasp.experiment_report`).

A *trial* is one object spawned in one belt area and one pick by the tree (thesis 5.3: 5
simple objects x 4 areas x 5 attempts = 100 trials per method). A trial may hold several
attempt records (the tree's recoveries try the next-best grasp, the gate may refuse one
first); it succeeds when one of its attempts succeeds, otherwise its cause is the cause of
its last attempt ("other" when the tree ended without recording any attempt).

"Excluding IK errors" (thesis figures 44 and 46) drops the trials whose cause is ``ik`` from
the denominator: 85 of 100 trials for the baseline in the thesis, 87 for the novel method.

Rates are fractions in [0, 1]; a rate over zero trials is None (``null`` in summary.json).
No I/O here: the command (bt_grasp/cli/experiment.py) runs the cell and writes the files.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bt_grasp.errors import InputError
from bt_grasp.records import AttemptRecord
from bt_grasp.vocabulary import CAUSE_OTHER, METHOD_BASELINE, METHOD_NOVEL, METHODS, RECORDED_CAUSES

SIMPLE_OBJECTS = ("sponge", "wood_block", "christmas_ornament", "tennis_ball", "soft_ball")
COMPLEX_OBJECTS = ("banana", "metal_can", "u_shape", "o_shape")
ALL_OBJECTS = SIMPLE_OBJECTS + COMPLEX_OBJECTS
OBJECT_SETS = {"simple": SIMPLE_OBJECTS, "complex": COMPLEX_OBJECTS}
AREAS = (1, 2, 3, 4)

# Thesis 5.3 (docs/method.md#results-to-beat): overall and excluding-IK success rates with the
# number of trials behind each, and the banana (5.1).
THESIS_RESULTS = {
    "baseline": {
        "overall": 0.73,
        "trials": 100,
        "excluding_ik": 0.86,
        "trials_excluding_ik": 85,
        "banana": 0.18,
    },
    "novel": {
        "overall": 0.80,
        "trials": 100,
        "excluding_ik": 0.92,
        "trials_excluding_ik": 87,
        "banana": 0.90,
    },
}


def thesis_reported(method: str) -> dict[str, float]:
    """The thesis's reported figures a method is compared with: the thesis called its own
    planner "novel", so both the project's ``novel`` and ``thesis`` (the thesis's planner
    exactly) are set beside the thesis's own method, ``baseline`` beside its baseline."""
    return THESIS_RESULTS["baseline" if method == "baseline" else "novel"]


THESIS_STABILITY = {
    "accuracy": 0.7333,
    "precision": 0.75,
    "recall": 0.9375,
    "f1": 0.8333,
    "best_params": {"max_depth": 3, "min_samples_leaf": 5, "min_samples_split": 2},
    "records": 148,
}
# The targets the project set the novel method in the simulated cell.
TARGETS = {"simple": 0.95, "complex": 0.90}


# --------------------------------------------------------------------------- planning
def parse_objects(text: str) -> tuple[str, ...]:
    """``simple`` | ``complex`` | ``all`` | comma-separated object names."""
    key = text.strip().lower()
    if key in OBJECT_SETS:
        return OBJECT_SETS[key]
    if key == "all":
        return ALL_OBJECTS
    names = tuple(n.strip() for n in key.split(",") if n.strip())
    if not names:
        raise InputError("--objects: empty (give simple, complex, all or object names)")
    for n in names:
        if n not in ALL_OBJECTS:
            raise InputError(
                f"--objects: unknown object '{n}' (valid: simple, complex, all, {', '.join(ALL_OBJECTS)})"
            )
    if len(set(names)) != len(names):
        raise InputError("--objects: an object is listed twice")
    return names


def parse_areas(text: str) -> tuple[int, ...]:
    """Comma-separated belt areas (1-4)."""
    out = []
    for item in filter(None, (s.strip() for s in text.split(","))):
        try:
            a = int(item)
        except ValueError:
            raise InputError(f"--areas: '{item}' is not an area number") from None
        if a not in AREAS:
            raise InputError(f"--areas: area {a} does not exist (areas are 1-4)")
        out.append(a)
    if not out:
        raise InputError("--areas: empty")
    if len(set(out)) != len(out):
        raise InputError("--areas: an area is listed twice")
    return tuple(out)


def parse_methods(text: str) -> tuple[str, ...]:
    """One method, ``both`` (novel and the baseline, the thesis's comparison) or ``all``."""
    if text == "both":
        return (METHOD_NOVEL, METHOD_BASELINE)
    if text == "all":
        return METHODS
    if text not in METHODS:
        raise InputError(f"--method: '{text}' (valid: {', '.join(METHODS)}, both, all)")
    return (text,)


@dataclass(frozen=True)
class Trial:
    index: int  # 0-based position in the run
    method: str
    object: str
    area: int
    repeat: int  # 0 .. trials_per_area - 1
    seed: int  # spawn and session seed: the same for both methods (paired comparison)


def trial_seed(seed: int, obj: str, area: int, repeat: int) -> int:
    """A seed per (object, area, repeat), independent of the method, so that both methods
    meet the same object in the same pose: the comparison is paired."""
    ss = np.random.SeedSequence([seed, ALL_OBJECTS.index(obj), area, repeat])
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def plan_trials(
    methods: Sequence[str], objects: Sequence[str], areas: Sequence[int], trials_per_area: int, seed: int
) -> tuple[Trial, ...]:
    """Every trial of a run, in run order: method, then object, then area, then repeat."""
    if trials_per_area < 1:
        raise InputError(f"--trials-per-area: must be >= 1, got {trials_per_area}")
    out: list[Trial] = []
    for m in methods:
        for obj in objects:
            for area in areas:
                for k in range(trials_per_area):
                    out.append(Trial(len(out), m, obj, area, k, trial_seed(seed, obj, area, k)))
    return tuple(out)


# --------------------------------------------------------------------------- judging
@dataclass(frozen=True)
class TrialOutcome:
    trial: Trial
    success: bool
    cause: str  # "" on success, else one of RECORDED_CAUSES ("other": the session raised)
    attempts: int  # records in the trial (gate refusals included)
    gate_refusals: int
    duration_s: float = 0.0  # wall time of the trial (progress and the report only)
    error: str = ""  # the session raised instead of ending the attempt (a software defect)

    @property
    def ik_error(self) -> bool:
        return self.cause == "ik"


def judge_trial(
    trial: Trial, records: Sequence[AttemptRecord], duration_s: float = 0.0, error: str = ""
) -> TrialOutcome:
    """A trial's outcome from its attempt records (see the module docstring). An errored
    trial (``error``) is a failure with cause "other" whatever it recorded before."""
    success = not error and any(r.succeeded for r in records)
    if success:
        cause = ""
    elif records and not error:
        cause = records[-1].failure_cause
    else:
        cause = CAUSE_OTHER
    gate = sum(1 for r in records if r.failure_cause == "gate")
    return TrialOutcome(trial, success, cause, len(records), gate, duration_s, error)


# --------------------------------------------------------------------------- summary
def _rate(k: int, n: int) -> float | None:
    return None if n == 0 else k / n


@dataclass(frozen=True)
class MethodSummary:
    method: str
    trials: int
    successes: int
    trials_excluding_ik: int
    overall: float | None
    excluding_ik: float | None
    per_object: dict[str, float | None]
    per_area: dict[int, float | None]
    per_object_excluding_ik: dict[str, float | None]
    per_area_excluding_ik: dict[int, float | None]
    failure_causes: dict[str, int]
    failures: tuple[tuple[str, int, str], ...]  # (object, area, cause) of every failed trial
    attempts: int
    gate_refusals: int
    errors: tuple[str, ...] = ()  # "trial N (object, area A): message" of every errored trial

    def to_dict(self) -> dict[str, Any]:
        return {
            "overall": self.overall,
            "excluding_ik": self.excluding_ik,
            "trials": self.trials,
            "per_object": dict(self.per_object),
            "per_area": {str(a): r for a, r in self.per_area.items()},
            "successes": self.successes,
            "trials_excluding_ik": self.trials_excluding_ik,
            "per_object_excluding_ik": dict(self.per_object_excluding_ik),
            "per_area_excluding_ik": {str(a): r for a, r in self.per_area_excluding_ik.items()},
            "failure_causes": dict(self.failure_causes),
            "attempts": self.attempts,
            "gate_refusals": self.gate_refusals,
            "errors": list(self.errors),
        }


def summarise_method(
    outcomes: Sequence[TrialOutcome],
    method: str,
    objects: Sequence[str] | None = None,
    areas: Sequence[int] | None = None,
) -> MethodSummary:
    """Rates of one method; objects/areas fix the keys' order (and keep empty ones)."""
    mine = [o for o in outcomes if o.trial.method == method]
    objects = tuple(objects) if objects is not None else tuple(dict.fromkeys(o.trial.object for o in mine))
    areas = tuple(areas) if areas is not None else tuple(sorted({o.trial.area for o in mine}))

    def rates(key, values, exclude_ik):
        out = {}
        for v in values:
            group = [o for o in mine if key(o) == v and not (exclude_ik and o.ik_error)]
            out[v] = _rate(sum(o.success for o in group), len(group))
        return out

    no_ik = [o for o in mine if not o.ik_error]
    causes = Counter(o.cause for o in mine if not o.success)
    return MethodSummary(
        method=method,
        trials=len(mine),
        successes=sum(o.success for o in mine),
        trials_excluding_ik=len(no_ik),
        overall=_rate(sum(o.success for o in mine), len(mine)),
        excluding_ik=_rate(sum(o.success for o in no_ik), len(no_ik)),
        per_object=rates(lambda o: o.trial.object, objects, False),
        per_area=rates(lambda o: o.trial.area, areas, False),
        per_object_excluding_ik=rates(lambda o: o.trial.object, objects, True),
        per_area_excluding_ik=rates(lambda o: o.trial.area, areas, True),
        failure_causes={c: causes[c] for c in RECORDED_CAUSES if causes[c]},
        failures=tuple((o.trial.object, o.trial.area, o.cause) for o in mine if not o.success),
        attempts=sum(o.attempts for o in mine),
        gate_refusals=sum(o.gate_refusals for o in mine),
        errors=tuple(
            f"trial {o.trial.index + 1} ({o.trial.object}, area {o.trial.area}): {o.error}"
            for o in mine
            if o.error
        ),
    )


@dataclass(frozen=True)
class GateEffect:
    """What a stability gate would have done to a set of attempts that were all tried.

    Counterfactual on ungated attempts (each has a true outcome): ``avoided`` failures the
    gate would have refused, ``lost`` successes it would have refused.
    """

    threshold: float
    attempts: int
    successes: int
    failures: int
    refused: int
    avoided: int
    lost: int

    @property
    def success_rate_before(self) -> float | None:
        return _rate(self.successes, self.attempts)

    @property
    def success_rate_after(self) -> float | None:
        """Success share of the attempts the gate lets through."""
        return _rate(self.successes - self.lost, self.attempts - self.refused)

    def to_dict(self) -> dict[str, Any]:
        return {
            "threshold": self.threshold,
            "attempts": self.attempts,
            "successes": self.successes,
            "failures": self.failures,
            "refused": self.refused,
            "attempts_avoided": self.avoided,
            "good_grasps_lost": self.lost,
            "success_rate_of_attempts_before": self.success_rate_before,
            "success_rate_of_attempts_after": self.success_rate_after,
        }


def gate_effect(
    records: Iterable[AttemptRecord], probabilities: Sequence[float], threshold: float
) -> GateEffect:
    """Count what a gate at ``threshold`` does to tried attempts with these predicted
    success probabilities (one per record, same order). Records that never tried a grasp
    (gate, perception) must be filtered out by the caller."""
    recs = list(records)
    p = np.asarray(probabilities, dtype=float)
    if len(p) != len(recs):
        raise InputError(f"gate effect: {len(recs)} attempts but {len(p)} probabilities")
    ok = np.array([r.succeeded for r in recs], dtype=bool)
    refused = p < threshold  # the gate: below the threshold, do not attempt (thesis 4.4)
    return GateEffect(
        threshold=threshold,
        attempts=len(recs),
        successes=int(ok.sum()),
        failures=int((~ok).sum()),
        refused=int(refused.sum()),
        avoided=int((refused & ~ok).sum()),
        lost=int((refused & ok).sum()),
    )


@dataclass(frozen=True)
class RunSpec:
    """What a run was asked to do (written into summary.json and the report)."""

    methods: tuple[str, ...]
    objects: tuple[str, ...]
    areas: tuple[int, ...]
    trials_per_area: int
    seed: int
    faults: dict[str, float] = field(default_factory=dict)
    gate: str = ""  # which model gated the attempts ("" = none)
    command: str = ""
    profile: str = "ideal"  # the simulated cell's profile (docs/realistic_cell.md)

    @property
    def object_set(self) -> str:
        for name, objs in OBJECT_SETS.items():
            if tuple(self.objects) == objs:
                return name
        return "custom"


def summarise(
    outcomes: Sequence[TrialOutcome], spec: RunSpec, extra: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The summary.json document: {"methods": {m: {...}}, "run": {...}} (+ extra sections)."""
    doc: dict[str, Any] = {"methods": {}}
    for m in spec.methods:
        doc["methods"][m] = summarise_method(outcomes, m, spec.objects, spec.areas).to_dict()
    doc["run"] = {
        "methods": list(spec.methods),
        "objects": list(spec.objects),
        "object_set": spec.object_set,
        "areas": list(spec.areas),
        "trials_per_area": spec.trials_per_area,
        "seed": spec.seed,
        "faults": dict(spec.faults),
        "gate": spec.gate,
        "command": spec.command,
        "profile": spec.profile,
    }
    if extra:
        doc.update(extra)
    return doc


# --------------------------------------------------------------------------- report
