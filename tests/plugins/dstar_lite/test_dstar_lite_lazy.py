"""D* Lite's lazy settling (the default): the first search of a goal is goal-directed and stops at
the start once the start's tie plateau is expanded, through :func:`_fresh` (a slot-free heap); its
state is the one the reference search leaves, its path the one a fully settled map gives, and every
replan after polygon-like cost changes and start moves costs what a fresh A* costs."""

import logging
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from grid_cases import random_grid
from vegplan import GridCostField, costmap_for, load_scenario
from vegplan.beliefs import InstanceCosts
from vegplan.costs import LETHAL
from vegplan.generate import random_scenario
from vegplan.plugins._gridkernels import push
from vegplan.plugins.astar.planner import AStarPlanner
from vegplan.plugins.dstar_lite import planner as dl
from vegplan.plugins.dstar_lite.planner import DStarLitePlanner


@pytest.fixture(autouse=True)
def _no_warnings(caplog):
    """The fallback 'path extraction failed' (or any warning) must never be needed."""
    with caplog.at_level(logging.WARNING, logger="vegplan"):
        yield
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING], caplog.text


def _patchy(rng, shape, res):
    """Open ground with rectangles and disks of a few equal costs (ties everywhere)."""
    c = np.zeros(shape)
    rr, cc = np.mgrid[0:shape[0], 0:shape[1]]
    for _ in range(int(rng.integers(0, 8))):
        r0, c0, k = rng.integers(0, shape[0]), rng.integers(0, shape[1]), rng.integers(1, 6)
        value = rng.choice([0.0, 50.0, 120.0, 200.0, LETHAL])
        inside = ((rr - r0) ** 2 + (cc - c0) ** 2 <= k * k) if rng.random() < 0.5 else \
            ((abs(rr - r0) <= k) & (abs(cc - c0) <= 2 * k))
        c[inside] = np.maximum(c[inside], value)
    return GridCostField(c, resolution=res)


def _state(p, size):
    keys = sorted((int(p._hc[i]), p._hk1[i], p._hk2[i]) for i in range(size))
    queued = {int(p._hc[i]) for i in range(size)}
    touched = sorted(p._tl[1:p._tl[0] + 1].tolist())
    return keys, queued, touched


@pytest.mark.parametrize("small_heap", [False, True])
@settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10**6), kind=st.sampled_from(["random", "patchy"]), w=st.sampled_from([1.0, 1.0, 1.5, 4.0]),
       plateau=st.booleans())
def test_the_fast_search_from_scratch_leaves_the_state_of_the_reference_one(small_heap, seed, kind, w, plateau):
    """_fresh against the goal's push and _compute(deep=True, plateau) after a reset: the same
    expansions, g and rhs to the bit, queue (cells and keys), slots and list of cells to reset.
    With a heap of n + 1 entries it drops its stale entries many times on the way."""
    rng = np.random.default_rng(seed)
    shape = (int(rng.integers(1, 35)), int(rng.integers(2, 35)))
    f = random_grid(seed, shape=shape, lethal=float(rng.uniform(0, 0.3))) if kind == "random" else \
        _patchy(rng, shape, float(rng.choice([0.1, 0.2, 1.0])))
    free = np.argwhere(f.costs < LETHAL)
    if len(free) < 1:
        return
    s, g = free[rng.integers(len(free))], free[rng.integers(len(free))]
    ncols = f.shape[1]
    gcell = int(g[0] * ncols + g[1])
    ref = DStarLitePlanner(heuristic_weight=w)
    ref._start_over(f, gcell)
    key = w * dl.octile(s[0], s[1], g[0], g[1], f.resolution)
    size = push(ref._hc, ref._hk1, ref._hk2, ref._pos, 0, gcell, key, 0.0)
    rsize, rexp = dl._compute(f.multipliers, f.resolution, s[0], s[1], gcell, 0.0, w, ref._gr, ref._hc, ref._hk1,
                              ref._hk2, ref._pos, size, ref._tl, False, True, plateau)
    new = DStarLitePlanner(heuristic_weight=w)
    new._start_over(f, gcell)
    if small_heap:
        new._lk, new._lc = np.empty(2 * (f.multipliers.size + 1)), np.empty(f.multipliers.size + 1, dtype=np.int32)
    nsize, nexp = dl._fresh(f.multipliers, f.resolution, s[0], s[1], gcell, w, new._gr, new._hc, new._hk1, new._hk2,
                            new._pos, new._tl, plateau, new._lk, new._lc)
    assert (nsize, nexp) == (rsize, rexp)
    assert np.array_equal(new._gr, ref._gr)
    assert _state(new, nsize) == _state(ref, rsize)
    for i in range(nsize):
        assert new._pos[new._hc[i]] == i
        for j in (2 * i + 1, 2 * i + 2):
            if j < nsize:
                assert (new._hk1[i], new._hk2[i], new._hc[i]) <= (new._hk1[j], new._hk2[j], new._hc[j])
    assert np.array_equal(new._pos >= 0, ref._pos >= 0) and np.array_equal(new._pos == -1, ref._pos == -1)


def _fields():
    for name in ("field", "strips", "resistance_zone", "boxed_in"):
        s = load_scenario(name)
        for seed in range(3):
            st_ = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(seed))
            yield f"{name}-{seed}", costmap_for(s, st_).field, s.start.xy, s.goal.xy
    for seed in range(4):
        s = random_scenario(seed, (30.0, 22.0), 60, 0.1)
        st_ = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(seed))
        yield f"random-{seed}", costmap_for(s, st_).field, s.start.xy, s.goal.xy
    f = GridCostField(np.zeros((300, 400)), resolution=0.1)
    yield "open", f, (1.05, 1.05), (38.05, 25.05)


FIELDS = list(_fields())


@pytest.mark.parametrize("name, field, start, goal", FIELDS, ids=[c[0] for c in FIELDS])
def test_the_lazy_path_is_the_one_a_settled_map_gives(name, field, start, goal):
    """Which of several optimal paths a plan returns does not depend on how much of the map is
    settled: the lazy search expands the start's tie plateau, so it returns, to the bit, the path
    of the eager search (and of the planner before lazy settling, which settled every map), also
    after start moves along it. (Without the plateau it may take another path of equal cost.)"""
    lazy, eager = DStarLitePlanner(), DStarLitePlanner(settle="eager")
    a, b = lazy.plan(field, start, goal), eager.plan(field, start, goal)
    assert a.ok and b.ok and not a.extras["settled"] and b.extras["settled"]
    assert np.array_equal(a.path, b.path) and a.cost == b.cost
    assert a.expansions < b.expansions
    for k in (3, 17, 40):
        s = tuple(a.path[min(k, len(a.path) - 1)])
        a, b = lazy.plan(field, s, goal), eager.plan(field, s, goal)
        assert a.extras["repaired"] and b.extras["repaired"]
        assert np.array_equal(a.path, b.path) and a.cost == b.cost


def test_the_first_search_expands_about_what_astar_does_on_a_polygon_field():
    """The point of lazy settling: the first plan's work is a goal-directed search's, not the map's."""
    s = random_scenario(7, (60.0, 45.0), 270, 0.1)
    st_ = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(7))
    f = costmap_for(s, st_).field
    lazy = DStarLitePlanner().plan(f, s.start, s.goal)
    eager = DStarLitePlanner(settle="eager").plan(f, s.start, s.goal)
    ref = AStarPlanner().plan(f, s.start, s.goal)
    assert math.isclose(lazy.cost, ref.cost, rel_tol=1e-9)
    assert lazy.expansions <= 1.25 * ref.expansions < eager.expansions / 2, (lazy.expansions, ref.expansions,
                                                                           eager.expansions)


# -- a fuzz test: polygons of a few types with equal costs, measurements, redraws, start moves ------

VALUES = [0.0, 0.0, 20.0, 50.0, 50.0, 120.0, 200.0, 250.0, LETHAL]

ops = st.lists(st.one_of(
    st.tuples(st.just("measure"), st.integers(0, 10**6)),   # one polygon takes one value
    st.tuples(st.just("redraw"), st.integers(0, 10**6)),    # every polygon of a type redrawn
    st.tuples(st.just("move"), st.integers(1, 12)),          # the robot drives k cells along its path
), min_size=1, max_size=10)


def _polygons(rng, shape):
    """Masks of rectangles, disks and slanted strips (overlapping), each of one of 3 types."""
    rr, cc = np.mgrid[0:shape[0], 0:shape[1]]
    masks, types = [], []
    for _ in range(int(rng.integers(3, 14))):
        r0, c0, k = rng.integers(0, shape[0]), rng.integers(0, shape[1]), int(rng.integers(1, 7))
        shape_kind = rng.integers(3)
        if shape_kind == 0:
            m = (rr - r0) ** 2 + (cc - c0) ** 2 <= k * k
        elif shape_kind == 1:
            m = (abs(rr - r0) <= k) & (abs(cc - c0) <= int(rng.integers(1, 12)))
        else:
            m = (abs((rr - r0) - (cc - c0)) <= 1) & (abs(rr - r0) <= 3 * k)
        masks.append(m)
        types.append(int(rng.integers(3)))
    return masks, types


def _raster(shape, masks, costs):
    c = np.zeros(shape)
    for m, v in zip(masks, costs):
        c[m] = np.maximum(c[m], v)
    return c


@pytest.mark.parametrize("settle, restart_fraction",
                         [(s, rf) for s in ("lazy", "eager", "none") for rf in ("auto", 1.0)])
@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10**6), operations=ops, res=st.sampled_from([0.1, 0.2, 1.0]))
def test_fuzz_polygon_changes_and_start_moves_equal_fresh_astar(settle, restart_fraction, seed, operations, res):
    rng = np.random.default_rng(seed)
    shape = (int(rng.integers(8, 45)), int(rng.integers(8, 45)))
    masks, types = _polygons(rng, shape)
    costs = rng.choice(VALUES, len(masks))
    start_cell, goal_cell = (0, 0), (shape[0] - 1, shape[1] - 1)
    keep_free = np.zeros(shape, dtype=bool)
    keep_free[goal_cell] = True

    def raster():
        c = _raster(shape, masks, costs)
        c[keep_free] = 0.0
        return c

    f = GridCostField(raster(), resolution=res)
    d = DStarLitePlanner(settle=settle, restart_fraction=restart_fraction)
    astar = AStarPlanner()
    goal = f.cell_center(*goal_cell)
    f.set_costs([start_cell[0]], [start_cell[1]], 0.0)
    keep_free[start_cell] = True
    last = d.plan(f, f.cell_center(*start_cell), goal)
    for kind, arg in operations:
        r2 = np.random.default_rng(arg)
        if kind == "measure":
            costs[int(r2.integers(len(masks)))] = r2.choice(VALUES)
        elif kind == "redraw":
            t = int(r2.integers(3))
            for i in range(len(masks)):
                if types[i] == t:
                    costs[i] = r2.choice(VALUES)
        elif last.ok and len(last.path) > 1:
            x, y = last.path[min(arg, len(last.path) - 1)]
            start_cell = f.world_to_cell(x, y)
            keep_free[start_cell] = True  # the robot stands on passable ground
        new = raster()
        rows, cols = np.nonzero(new != f.costs)
        if rows.size:
            f.set_costs(rows, cols, new[rows, cols])
        start = f.cell_center(*start_cell)
        last = d.plan(f, start, goal)
        fresh = astar.plan(f, start, goal)
        assert last.status is fresh.status
        if fresh.ok:
            assert math.isclose(last.cost, fresh.cost, rel_tol=1e-9), (last.cost, fresh.cost, last.extras)
            assert math.isclose(f.path_cost(last.path), last.cost, rel_tol=1e-9)


# -- settle_now: the lazy first plan, then the map settled between plans ----------------------------

def _settled_against_dijkstra(p, f, goal_cell):
    """Every cell's g (and rhs) is its cost-to-go by an independent Dijkstra; unreachable: inf."""
    from reference_dijkstra import dijkstra_costs

    ref = np.full(f.costs.size, math.inf)
    for (r, c), v in dijkstra_costs(f, goal_cell).items():
        ref[r * f.shape[1] + c] = v
    g, rhs = p._gr[:, 0], p._gr[:, 1]
    assert np.array_equal(np.isinf(g), np.isinf(ref)) and np.array_equal(np.isinf(rhs), np.isinf(ref))
    finite = np.isfinite(ref)
    assert np.allclose(g[finite], ref[finite], rtol=1e-9, atol=1e-9)
    assert np.array_equal(g, rhs)  # consistent everywhere: nothing left to expand


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10**6), operations=ops, res=st.sampled_from([0.1, 0.2, 1.0]))
def test_settle_now_after_the_lazy_first_plan_gives_the_eager_state_and_repairs(seed, operations, res):
    """A lazy first plan, then ``settle_now``: the map is settled (every g the cost-to-go of a
    brute-force Dijkstra), the state is the eager first plan's to the bit, and every later plan
    (polygon measurements, redraws of a type, start moves) returns what the eager planner returns,
    path and expansions, at the cost of a fresh A*."""
    rng = np.random.default_rng(seed)
    shape = (int(rng.integers(8, 40)), int(rng.integers(8, 40)))
    masks, types = _polygons(rng, shape)
    costs = rng.choice(VALUES, len(masks))
    start_cell, goal_cell = (0, 0), (shape[0] - 1, shape[1] - 1)
    keep_free = np.zeros(shape, dtype=bool)
    keep_free[[start_cell[0], goal_cell[0]], [start_cell[1], goal_cell[1]]] = True

    def raster():
        c = _raster(shape, masks, costs)
        c[keep_free] = 0.0
        return c

    fl, fe = GridCostField(raster(), resolution=res), GridCostField(raster(), resolution=res)
    lazy, eager = DStarLitePlanner(restart_fraction=1.0), DStarLitePlanner(restart_fraction=1.0, settle="eager")
    goal = fl.cell_center(*goal_cell)
    first = lazy.plan(fl, fl.cell_center(*start_cell), goal)
    ref = eager.plan(fe, fe.cell_center(*start_cell), goal)
    assert np.array_equal(first.path, ref.path)
    got = lazy.settle_now()
    assert got["settled"] and first.expansions + got["expansions"] == ref.expansions
    _settled_against_dijkstra(lazy, fl, goal_cell)
    assert np.array_equal(lazy._gr, eager._gr) and lazy._size == eager._size == 0
    assert lazy.settle_now()["expansions"] == 0  # once settled, nothing more to do
    astar = AStarPlanner()
    last = first
    for kind, arg in operations:
        r2 = np.random.default_rng(arg)
        if kind == "measure":
            costs[int(r2.integers(len(masks)))] = r2.choice(VALUES)
        elif kind == "redraw":
            t = int(r2.integers(3))
            costs[[i for i in range(len(masks)) if types[i] == t]] = r2.choice(VALUES)
        elif last.ok and len(last.path) > 1:
            x, y = last.path[min(arg, len(last.path) - 1)]
            start_cell = fl.world_to_cell(x, y)
            keep_free[start_cell] = True
        new = raster()
        for f in (fl, fe):
            rows, cols = np.nonzero(new != f.costs)
            if rows.size:
                f.set_costs(rows, cols, new[rows, cols])
        start = fl.cell_center(*start_cell)
        last, ref, fresh = lazy.plan(fl, start, goal), eager.plan(fe, start, goal), astar.plan(fl, start, goal)
        assert last.status is ref.status is fresh.status
        if fresh.ok:
            assert np.array_equal(last.path, ref.path) and last.expansions == ref.expansions
            assert math.isclose(last.cost, fresh.cost, rel_tol=1e-9), (last.cost, fresh.cost)


@settings(max_examples=30, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10**6), operations=ops)
def test_settle_now_between_every_plan_keeps_repairs_optimal(seed, operations):
    """``settle_now`` after every plan (after repairs too): every plan's cost is a fresh A*'s, the
    map settled each time (a brute-force Dijkstra's costs-to-go); with costs changed since the last
    plan it does nothing (the next plan reads them)."""
    rng = np.random.default_rng(seed)
    shape = (int(rng.integers(8, 30)), int(rng.integers(8, 30)))
    masks, types = _polygons(rng, shape)
    costs = rng.choice(VALUES, len(masks))
    goal_cell = (shape[0] - 1, shape[1] - 1)
    keep_free = np.zeros(shape, dtype=bool)
    keep_free[[0, goal_cell[0]], [0, goal_cell[1]]] = True
    c = _raster(shape, masks, costs)
    c[keep_free] = 0.0
    f = GridCostField(c)
    d = DStarLitePlanner()
    assert not d.settle_now()["settled"]  # nothing planned yet
    goal = f.cell_center(*goal_cell)
    last = d.plan(f, f.cell_center(0, 0), goal)
    for kind, arg in operations:
        assert d.settle_now()["settled"]
        _settled_against_dijkstra(d, f, goal_cell)
        r2 = np.random.default_rng(arg)
        start = last.path[min(arg, len(last.path) - 1)] if last.ok and kind == "move" else f.cell_center(0, 0)
        keep_free[f.world_to_cell(*start)] = True
        costs[int(r2.integers(len(masks)))] = r2.choice(VALUES)
        new = _raster(shape, masks, costs)
        new[keep_free] = 0.0
        rows, cols = np.nonzero(new != f.costs)
        if rows.size:
            f.set_costs(rows, cols, new[rows, cols])
            assert not d.settle_now()["settled"]  # the change is the next plan's to read
        last, fresh = d.plan(f, start, goal), AStarPlanner().plan(f, start, goal)
        assert last.status is fresh.status
        if fresh.ok:
            assert math.isclose(last.cost, fresh.cost, rel_tol=1e-9), (last.cost, fresh.cost)
