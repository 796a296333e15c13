"""The choice's ceiling on the silhouettes: every weighting of the five terms is tried, each scene's
pairs are all swept (the planner's choice is among them, with the same terms), and a scene's best
pair under given weights is the one the metric is asked about."""

from __future__ import annotations

import argparse
import math

import numpy as np
import pytest

from bt_grasp.bench import ceiling as ce
from bt_grasp.bench import silhouettes as sil
from bt_grasp.config import CellConfig
from bt_grasp.errors import InputError
from bt_grasp.grasp.choice import TERM_NAMES
from bt_grasp.perception import detect
from bt_grasp.scene import plan_object
from bt_grasp.vocabulary import METHOD_NOVEL

needs_font = pytest.mark.skipif(
    not (sil.FONT_PATH.exists() and sil.CSS_PATH.exists()),
    reason="no Font Awesome: apt-get install fonts-font-awesome (.ci/run does)",
)


def test_the_weight_grid_is_every_weighting_in_whole_steps_once():
    grid = ce.weight_grid(0.1)
    # Ten tenths among five terms: C(10 + 4, 4) weightings.
    assert grid.shape == (math.comb(14, 4), len(TERM_NAMES))
    assert np.all(grid >= 0) and np.allclose(grid.sum(axis=1), 1.0)
    tenths = np.round(grid * 10).astype(int)
    assert np.allclose(tenths / 10, grid) and len({tuple(r) for r in tenths}) == len(grid)
    assert ce.weight_grid(0.5).shape == (math.comb(6, 4), 5)
    for bad in (0.3, 0.0, 2.0):
        with pytest.raises(InputError, match="--step: must divide 1"):
            ce.weight_grid(bad)


def _scene(split: str, terms, correct) -> ce.SceneTerms:
    return ce.SceneTerms(split, np.array(terms, dtype=float), np.array(correct, dtype=bool), False)


def test_a_scene_counts_when_its_best_scored_pair_is_correct():
    # Scene a: the correct pair has the better contact, the wrong one the better balance.
    # Scene b: the correct pair has the better balance, the wrong one the better contact.
    # Scene c: no feasible pair.
    a = _scene("dev", [[1.0, 0, 0.2, 0, 0], [0.4, 0, 0.9, 0, 0]], [False, True])
    b = _scene("dev", [[0.9, 0, 0.4, 0, 0], [0.1, 0, 0.6, 0, 0]], [True, False])
    c = _scene("dev", np.zeros((0, 5)), [])
    weights = np.array([[1.0, 0, 0, 0, 0], [0, 0, 1.0, 0, 0], [0.5, 0, 0.5, 0, 0]])
    np.testing.assert_array_equal(ce.shares_correct([a, b, c], weights), [1 / 3, 1 / 3, 2 / 3])
    out = ce.ceiling([a, b, c], prior=(1.0, 0, 0, 0, 0), step=0.5)
    dev = out["splits"]["dev"]
    assert dev["feasible"] == pytest.approx(2 / 3)
    assert dev["every_pair"] == pytest.approx(1 / 3)  # the prior, balance alone, misses a
    assert dev["best_share"] == pytest.approx(2 / 3)
    assert dev["best_weights"]["balance"] == 0.5 and dev["best_weights"]["contact"] == 0.5
    assert out["splits"]["held-out"]["scenes"] == 0


@needs_font
def test_the_planners_choice_is_one_of_the_swept_pairs_with_its_terms():
    cfg = CellConfig()
    sections = {k: v for k, v in sil.bundled_sections().items() if k in ("wrench", "mug")}
    for scene in sil.build_scenes(sections, poses=2, seed=0, cfg=cfg):
        table = ce.scene_terms(scene, cfg)
        per = detect(scene.image, cfg.perception)
        best = plan_object(per.target(), per, cfg, METHOD_NOVEL).best
        assert best is not None and best.choice is not None
        mine = np.array([getattr(best.choice, n) for n in TERM_NAMES])
        assert np.any(np.all(table.terms == mine, axis=1)), scene.name
        # The pool's best is never better than the best over every pair by the same weights.
        scores = table.terms @ np.array(cfg.grasp.choice_weights)
        assert best.score <= scores.max() + 1e-12
        if table.planner_correct:
            assert table.correct.any()


def test_a_bad_step_is_one_line_and_exit_2(capsys):
    args = argparse.Namespace(poses=1, seed=0, step=0.3, json=False)
    assert ce.run(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: --step: must divide 1 into whole steps (0.1, 0.05, ...), got 0.3"]
