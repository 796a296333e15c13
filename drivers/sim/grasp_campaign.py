"""Grasp-outcome campaigns: many grasps executed in the simulated cell, each a training record.

``bt-grasp sim outcomes`` (docs/grasp_models.md). A scene is one object placed in one belt area
with one seed, as :class:`~bt_grasp.drivers.sim.grasp_trial.GraspTrialRunner` places it; on its
camera frame every facing pair of the detected object gets its geometry
(:func:`bt_grasp.grasp.features.pair_features`), and these grasps are executed, each on the
scene put back to its seed:

* ``novel``: the novel planner's choice; ``thesis``: the thesis method's;
* ``drawn``: ``drawn`` pairs drawn uniformly (seeded) from all the facing pairs, feasible or
  not: grasps the planner would refuse are what a model of the grasp must learn to refuse.

Each trial is one row (:data:`COLUMNS`): the scene, the grasp's source and contacts, its
geometry, the 14 taxels and both pads' forces at the check after the close, and the outcome
the physics gave (:func:`outcome_of`), with the slip and turn in the fingers. Rows come in
scene order whatever ``jobs`` is: a campaign is reproducible from its seed.
"""

from __future__ import annotations

import hashlib
import multiprocessing
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from bt_grasp.config import CellConfig
from bt_grasp.errors import InputError
from bt_grasp.grasp.features import GEOMETRY_FEATURES, pair_features
from bt_grasp.scene import ScenePlanner, plan_object
from bt_grasp.vocabulary import (
    CAUSE_IK,
    CAUSE_OTHER,
    CAUSE_PERCEPTION,
    CAUSE_SLIP,
    METHOD_NOVEL,
    METHOD_THESIS,
)

SLIP_MM = 5.0  # a held object that slid further than this in the fingers "slipped"
TURN_DEG = 10.0  # one that turned further than this about the closing line "turned"
NOT_THE_GRASP = (CAUSE_IK, CAUSE_OTHER, CAUSE_PERCEPTION)  # failures the grasp does not decide
OUTCOMES = ("held", "slipped", "turned", "dropped", "missed", "not the grasp")
SOURCES = ("novel", "thesis", "drawn")
TAXEL_COLUMNS = tuple(f"taxel_{k}" for k in range(14))  # pad 0's 7 taxels, then pad 1's
COLUMNS = (
    "scene",
    "object",
    "area",
    "seed",
    "source",
    "u1",
    "v1",
    "u2",
    "v2",
    *GEOMETRY_FEATURES,
    *TAXEL_COLUMNS,
    "pad_force_0",
    "pad_force_1",
    "outcome",
    "held",  # 1: held to the end of the hold without slipping or turning; 0 otherwise
    "cause",
    "lifted",
    "slip_mm",
    "rotation_deg",
    "held_s",
)


def outcome_of(trial: Any) -> str:
    """held / slipped / turned (held, but moved in the fingers) / dropped / missed / not the grasp."""
    if trial.cause in NOT_THE_GRASP:
        return "not the grasp"
    if trial.cause is None:
        if trial.slip_mm > SLIP_MM:
            return "slipped"
        if trial.rotation_deg > TURN_DEG:
            return "turned"
        return "held"
    if trial.cause == CAUSE_SLIP:
        return "dropped" if trial.dropped else "slipped"  # lost in the carry or hold / in the lift
    return "missed"  # no contact on both pads after the close


def derived_seed(seed: int, *parts: object) -> int:
    """A 32-bit seed of (seed, parts): each scene's own, whatever else the campaign holds."""
    text = ":".join(str(p) for p in (seed, *parts))
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "little")


@dataclass(frozen=True)
class Scene:
    object: str
    area: int
    seed: int

    @property
    def key(self) -> str:
        return f"{self.object}:{self.area}:{self.seed}"


def campaign_scenes(objects: Sequence[str], areas: Sequence[int], per_area: int, seed: int) -> list[Scene]:
    """``per_area`` scenes of every object in every area, each with its derived seed."""
    return [Scene(o, a, derived_seed(seed, o, a, s)) for o in objects for a in areas for s in range(per_area)]


@dataclass(frozen=True)
class CampaignSpec:
    cfg: CellConfig
    drawn: int  # drawn pairs per scene
    hold_s: float
    rotations: int  # of the search the pairs are drawn from


_WORKER: dict[str, Any] = {}  # one runner and planners per worker process


def _runner(spec: CampaignSpec) -> dict[str, Any]:
    from bt_grasp.drivers.sim.grasp_trial import GraspTrialRunner

    if _WORKER.get("spec") != spec:
        if "runner" in _WORKER:
            _WORKER["runner"].close()
        _WORKER.update(
            spec=spec,
            runner=GraspTrialRunner(spec.cfg).__enter__(),
            novel=ScenePlanner(spec.cfg, METHOD_NOVEL),
        )
    return _WORKER


def run_scene(spec: CampaignSpec, scene: Scene) -> list[dict[str, Any]]:
    """The rows of one scene (none if the camera shows no object to grasp)."""
    from bt_grasp.drivers.sim.grasp_trial import PixelContacts

    w = _runner(spec)
    runner = w["runner"]
    runner.place(scene.object, scene.area, scene.seed)
    frame = runner.cell.camera.grab()
    if frame is None:
        return []
    # One detection: the novel planner's, whose target the thesis method plans too.
    novel = w["novel"].plan(frame.image)
    perception = novel.perception
    target = perception.target()
    if target is None:
        return []
    pairs = pair_features(target, perception.occupancy_box, spec.cfg.grasp, spec.rotations)
    if len(pairs) == 0:
        return []
    todo: list[tuple[str, int, float | None]] = []
    thesis = plan_object(target, perception, spec.cfg, METHOD_THESIS)
    for source, plan in (("novel", novel.plan), ("thesis", thesis)):
        if plan is not None and plan.best is not None:
            g = plan.best
            todo.append((source, pairs.nearest(g.p1_px, g.p2_px), g.opening_px))
    rng = np.random.default_rng(derived_seed(scene.seed, "drawn"))
    for k in rng.choice(len(pairs), size=min(spec.drawn, len(pairs)), replace=False):
        todo.append(("drawn", int(k), float(pairs.values[k, GEOMETRY_FEATURES.index("opening_px")])))
    rows = []
    for source, k, opening in todo:
        p1, p2 = tuple(map(float, pairs.p1_px[k])), tuple(map(float, pairs.p2_px[k]))
        contacts = PixelContacts(p1, p2, opening)  # type: ignore[arg-type]
        try:
            trial = runner.run(scene.object, scene.area, scene.seed, contacts=contacts, hold_s=spec.hold_s)
        except InputError:
            continue  # wider than the gripper opens: not a grasp it can try (no planner asks it)
        out = outcome_of(trial)
        rows.append(
            dict(
                zip(
                    COLUMNS,
                    (
                        scene.key,
                        scene.object,
                        scene.area,
                        scene.seed,
                        source,
                        *p1,
                        *p2,
                        *(round(float(v), 6) for v in pairs.values[k]),
                        *(round(v, 6) for v in trial.pads.taxels_n),
                        *(round(v, 6) for v in trial.pads.force_n),
                        out,
                        int(out == "held"),
                        trial.cause or "",
                        int(trial.lifted),
                        round(trial.slip_mm, 3),
                        round(trial.rotation_deg, 3),
                        trial.held_s,
                    ),
                )
            )
        )
    return rows


def _run_one(args: tuple[CampaignSpec, Scene]) -> list[dict[str, Any]]:
    return run_scene(*args)


def run_campaign(
    spec: CampaignSpec,
    scenes: Iterable[Scene],
    jobs: int = 1,
    on_scene: Callable[[Scene, list[dict[str, Any]]], None] | None = None,
) -> list[dict[str, Any]]:
    """Every scene's rows, in scene order; ``on_scene`` after each (for progress)."""
    scenes = list(scenes)
    rows: list[dict[str, Any]] = []
    if jobs <= 1:
        for scene in scenes:
            got = run_scene(spec, scene)
            rows += got
            if on_scene:
                on_scene(scene, got)
        return rows
    # fork would copy a MuJoCo context and the renderer's GL state: each worker builds its own.
    with multiprocessing.get_context("spawn").Pool(jobs) as pool:
        for scene, got in zip(scenes, pool.imap(_run_one, [(spec, s) for s in scenes])):
            rows += got
            if on_scene:
                on_scene(scene, got)
    return rows
