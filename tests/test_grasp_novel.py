"""The novel planner (docs/planner.md): holes, the pads' sweep, the choice, the opening."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_grasp import grasp
from bt_grasp.config import CellConfig, GraspConfig
from bt_grasp.errors import PlanningError
from bt_grasp.grasp import kernel, novel
from bt_grasp.grasp.choice import TERM_NAMES, choice_score, fit_choice_weights
from bt_grasp.grasp.footprint import touch_limit_px
from bt_grasp.perception import detect
from bt_grasp.testing_scenes import belt_centre, blank_frame, draw_box, draw_ring
from bt_grasp.testing_shapes import SHAPES, shape_frame

CFG = CellConfig()
GCFG = CFG.grasp


def _target(img):
    per = detect(img, CFG.perception)
    obj = per.target()
    assert obj is not None
    return obj, per


def _literal_sweep(p, outward, occ, cfg: GraspConfig):
    """The pad's sweep, one sample at a time from the docstring's definition (the frame)."""
    limit = touch_limit_px(cfg)
    far = limit + cfg.pad_clearance_px + cfg.pad_depth_px + cfg.finger_clearance_px
    ts = range(int(math.ceil(far)) + 1)
    n_a = int(math.ceil(cfg.pad_length_px)) + 1
    across = [-cfg.pad_length_px / 2 + cfg.pad_length_px * q / (n_a - 1) for q in range(n_a)]
    h, w = occ.shape

    def occupied(t, a):
        u = math.floor(p[0] + outward[0] * t - outward[1] * a + 0.5)
        v = math.floor(p[1] + outward[1] * t + outward[0] * a + 0.5)
        return 0 <= u < w and 0 <= v < h and occ[v, u] != 0

    touch = max([float(t) for t in ts if t <= limit and any(occupied(t, a) for a in across)], default=0.0)
    need = touch + cfg.pad_clearance_px + cfg.pad_depth_px
    free = not any(occupied(t, a) for t in ts if touch < t <= need for a in across)
    return touch, free


@pytest.mark.parametrize("name", ["ring_hole18", "ring_hole20", "ring_hole21"])
def test_a_ring_with_a_small_hole_gets_a_grasp_the_thesis_refuses(name):
    obj, per = _target(shape_frame(name))
    assert grasp.plan_grasp(obj, per.occupancy_box, GCFG).best is None  # the thesis's pad test
    plan = novel.plan_grasp_novel(obj, per.occupancy_box, GCFG)
    assert plan.best is not None
    # gripped whole from outside (about 70 px across) or pinched through its wall
    g = plan.best
    assert g.width_px <= GCFG.max_width_px and g.opening_px <= GCFG.max_width_px


def test_an_object_with_holes_gets_outer_outer_and_outer_inner_pairs():
    obj, _ = _target(shape_frame("ring_hole30"))
    pairs = novel.novel_pairs(obj, GCFG)
    label = pairs.table.label
    kinds = {(int(label[i] != 0), int(label[j] != 0)) for i, j in zip(pairs.table.i, pairs.table.j)}
    assert (0, 0) in kinds and ((0, 1) in kinds or (1, 0) in kinds)
    assert (1, 1) not in kinds
    keys = pairs.table.i * len(pairs.table.points) + pairs.table.j
    assert len(np.unique(keys)) == len(keys)  # a pair found at two rotations counts once


def test_a_finger_in_a_small_hole_touches_its_wall_early_and_still_has_room():
    # A pad of 26 px against a hole of radius 20: the wall's sagitta over half the pad.
    img = blank_frame()
    c = belt_centre(0.5, 0.5)
    draw_ring(img, c, 40, 20)
    per = detect(img, CFG.perception)
    occ = per.occupancy
    hole = per.target().holes_px[0].astype(float)
    # The hole's leftmost wall point, the finger inside moving left (into the wall): outward +u.
    left = hole[hole[:, 0] == hole[:, 0].min()]
    p = left[np.argmin(np.abs(left[:, 1] - c[1]))]  # on the hole's horizontal diameter
    fp = grasp.sweep_pads(p[None, :], np.array([[1.0, 0.0]]), per.occupancy_box, GCFG)
    r = (hole[:, 0].max() - hole[:, 0].min()) / 2.0
    sagitta = r - math.sqrt(r * r - (GCFG.pad_length_px / 2) ** 2)
    assert fp.touch_px[0] == pytest.approx(sagitta, abs=1.5)
    # the thesis-era test, with its fixed gap, calls the same pad blocked
    start = grasp.pad_start_px(np.array([1.0]), GCFG)
    assert not grasp.pads_free(p[None, :], np.array([[1.0, 0.0]]), start, occ, GCFG)[0]
    assert bool(fp.free[0])
    assert (fp.touch_px[0], bool(fp.free[0])) == _literal_sweep(p, (1.0, 0.0), occ, GCFG)


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_every_synthetic_shape_gets_a_feasible_grasp(name):
    obj, per = _target(shape_frame(name))
    plan = novel.plan_grasp_novel(obj, per.occupancy_box, GCFG)
    assert plan.best is not None, plan.reason
    occ = per.occupancy
    for g in plan.candidates:
        assert g.method == "novel"
        assert GCFG.min_width_px <= g.width_px and g.opening_px <= GCFG.max_width_px
        p1, p2 = np.array(g.p1_px), np.array(g.p2_px)
        e = (p2 - p1) / g.width_px
        t1, free1 = _literal_sweep(p1, -e, occ, GCFG)
        t2, free2 = _literal_sweep(p2, e, occ, GCFG)
        assert free1 and free2
        assert g.opening_px == pytest.approx(g.width_px + t1 + t2 + 2 * GCFG.pad_clearance_px)
        assert 0.0 <= min(vars(g.choice).values()) and max(vars(g.choice).values()) <= 1.0


def _plain_walk(obj, occupancy, cfg):
    """Every pair of the pool swept, then the plain best-first distinct walk."""
    pairs = novel.novel_pairs(obj, cfg)
    order = np.argsort(-novel._bounds(pairs, cfg), kind="stable")[: cfg.choice_pool]
    feasible, terms, _ = novel.swept_terms(pairs, order, occupancy, cfg)
    scores = choice_score(terms, cfg.choice_weights)
    ranked = sorted((-scores[x], int(order[x])) for x in np.flatnonzero(feasible))
    t = pairs.table
    mids = (t.points[t.i] + t.points[t.j]) / 2
    ang = np.arctan2(t.ev_px, t.eu_px)
    taken: list[int] = []
    for _, k in ranked:
        if taken and not grasp.distinct(mids[k], ang[k], mids[taken], ang[taken], cfg).all():
            continue
        taken.append(k)
        if len(taken) == cfg.top_k:
            break
    return [(float(t.points[t.i[k]][0]), float(t.points[t.i[k]][1]), float(t.d_px[k])) for k in taken]


@pytest.mark.parametrize("name", ["disc_large", "bar_30", "ring_hole30", "l_shape", "crescent_thick"])
def test_the_branch_and_bound_walk_is_the_plain_walk_over_the_pool(name):
    obj, per = _target(shape_frame(name))
    plan = novel.plan_grasp_novel(obj, per.occupancy_box, GCFG)
    got = [(g.p1_px[0], g.p1_px[1], g.width_px) for g in plan.candidates]
    assert got == _plain_walk(obj, per.occupancy_box, GCFG)


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_the_sweep_in_the_kernel_equals_numpy(name):
    if kernel.KERNEL is None:
        pytest.skip("the kernel is not built")
    obj, per = _target(shape_frame(name))
    pairs = novel.novel_pairs(obj, GCFG)
    t = pairs.table
    p1, p2 = t.points[t.i], t.points[t.j]
    e = (p2 - p1) / t.d_px[:, None]
    contacts, outward = np.concatenate([p1, p2]), np.concatenate([-e, e])
    for occ in (per.occupancy_box, per.occupancy):
        a = grasp.sweep_pads(contacts, outward, occ, GCFG)
        with kernel.numpy_search():
            b = grasp.sweep_pads(contacts, outward, occ, GCFG)
        for f in ("touch_px", "free", "contact", "clearance"):
            assert np.array_equal(getattr(a, f), getattr(b, f)), f


def test_a_bar_is_taken_across_its_body_not_at_its_narrow_tail():
    # A bar with a thin tail: the tail is the narrowest section, the body holds the mass.
    img = blank_frame()
    c = belt_centre(0.5, 0.5)
    draw_box(img, c, (70, 30), 0)
    draw_box(img, (c[0] + 50, c[1]), (40, 12), 0)
    obj, per = _target(img)
    best = novel.plan_grasp_novel(obj, per.occupancy_box, GCFG).best
    assert best is not None
    assert best.width_px > 25 and abs(best.center_px[0] - c[0]) < 25


def test_the_fit_recovers_which_term_decides_the_outcome():
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 1, (400, len(TERM_NAMES)))
    # success decided by the contact term alone (with noise)
    y = (x[:, 2] + rng.normal(0, 0.1, 400) > 0.5).astype(float)
    fit = fit_choice_weights(x, y)
    assert sum(fit.weights) == pytest.approx(1.0)
    assert max(range(5), key=lambda k: fit.weights[k]) == 2 and fit.weights[2] > 0.7
    assert fit.log_loss < fit.log_loss_constant
    with pytest.raises(PlanningError, match="both outcomes"):
        fit_choice_weights(x, np.ones(400))
