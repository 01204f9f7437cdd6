"""The grid planners' shared kernels against their independent oracles (``tests/oracles/``), on
generated inputs: random per-cell costs, and polygon costmaps (plateaus of equal costs) before and
after big redraws."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit
from oracles.lazyheap import LazyHeap
from oracles.moves import MOVES, move_costs

from grid_cases import random_grid, scipy_costs
from vegplan.beliefs import InstanceCosts
from vegplan.costmap import costmap_for
from vegplan.generate import random_scenario
from vegplan.plugins._gridkernels import (INF, MOVE_DC, MOVE_DR, NB_ORDER, SQRT2, cell_sides, lazy_key, lazy_pop,
                                         lazy_push, move, neighbours)
from vegplan.plugins.astar.planner import AStarPlanner
from vegplan.plugins.dstar_lite.planner import DStarLitePlanner


@njit(cache=False)
def _kernel_moves(m, res):
    """Every move of every cell through ``move``, as ``(8, rows, cols)``, and whether each target
    it names is the move's cell."""
    rows, cols = m.shape
    out = np.full((8, rows, cols), np.inf)
    targets_ok = True
    half = 0.5 * res
    diag = SQRT2 * half
    for r in range(rows):
        for c in range(cols):
            if m[r, c] == INF:
                continue
            sides = cell_sides(m, r, c)
            for k in range(8):
                w, v, vr, vc = move(m, r * cols + c, r, c, k, sides, half, diag)
                out[k, r, c] = w
                if w != INF and not (vr == r + MOVE_DR[k] and vc == c + MOVE_DC[k] and v == vr * cols + vc):
                    targets_ok = False
    return out, targets_ok


@njit(cache=False)
def _kernel_neighbours(m, res):
    rows, cols = m.shape
    n = rows * cols
    cells = np.full((n, 8), -1, dtype=np.int64)
    costs = np.full((n, 8), np.inf)
    nb_c = np.empty(8, dtype=np.int64)
    nb_w = np.empty(8)
    for u in range(n):
        cnt = neighbours(m, u, cols, res, nb_c, nb_w)
        cells[u, :cnt] = nb_c[:cnt]
        costs[u, :cnt] = nb_w[:cnt]
    return cells, costs


def _polygon_field(seed: int, redraws: int = 0):
    """A polygon costmap (every obstacle's cells share one cost: plateaus), optionally after
    ``redraws`` big redraws (every obstacle of one type re-priced)."""
    sc = random_scenario(seed, size_m=(24.0, 18.0), n_obstacles=40, resolution=0.2)
    state = InstanceCosts.draw(sc.prior_beliefs(), sc.obstacle_types(), np.random.default_rng(seed))
    cm = costmap_for(sc, state)
    costs = np.array(state.costs, dtype=float)
    types = np.array(sc.obstacle_types())
    rng = np.random.default_rng(seed + 100)
    for i in range(redraws):
        t = sorted(set(types))[i % len(set(types))]
        costs[types == t] = rng.choice([0.0, 80.0, 200.0, 254.0], int((types == t).sum()))
        cm.update(costs)
    return sc, cm.field


def _fields():
    yield "random", random_grid(3, (30, 40), lethal=0.25)
    yield "open", random_grid(4, (12, 9), lethal=0.0)
    for seed in (1, 2):
        for redraws in (0, 3):
            yield f"polygons{seed}-{redraws}", _polygon_field(seed, redraws)[1]


@pytest.mark.parametrize("name,field", list(_fields()), ids=lambda v: v if isinstance(v, str) else "")
def test_move_prices_every_move_as_the_numpy_oracle(name, field):
    m = np.ascontiguousarray(field.multipliers)
    want = move_costs(m, field.resolution)
    got, targets_ok = _kernel_moves(m, field.resolution)
    assert targets_ok
    assert np.array_equal(got, want)  # to the bit
    assert list(zip(MOVE_DR, MOVE_DC)) == list(MOVES)


@pytest.mark.parametrize("name,field", list(_fields())[:3], ids=lambda v: v if isinstance(v, str) else "")
def test_neighbours_lists_the_passable_moves_in_its_order(name, field):
    m = np.ascontiguousarray(field.multipliers)
    rows, cols = m.shape
    want = move_costs(m, field.resolution)
    cells, costs = _kernel_neighbours(m, field.resolution)
    for u in range(rows * cols):
        r, c = divmod(u, cols)
        exp = [((r + MOVES[k][0]) * cols + c + MOVES[k][1], want[k, r, c]) for k in NB_ORDER
               if want[k, r, c] != math.inf]
        got = [(int(v), w) for v, w in zip(cells[u], costs[u]) if v >= 0]
        assert got == exp


@njit(cache=False)
def _run_heap(ops, cells, k1s, k2s, ties):
    """Push (op 1) or pop (op 0) on the shared lazy heap; returns the popped entries."""
    n = ops.size
    lk = np.empty(2 * n if ties else n)
    lc = np.empty(n, dtype=np.int32)
    out = np.full((n, 3), np.nan)
    size = 0
    npop = 0
    for i in range(n):
        if ops[i] == 1:
            size = lazy_push(lk, lc, size, cells[i], k1s[i], k2s[i], ties)
        elif size > 0:
            a, b = lazy_key(lk, 0, ties)
            out[npop, 0] = a
            out[npop, 1] = b
            out[npop, 2] = lc[0]
            npop += 1
            size = lazy_pop(lk, lc, size, ties)
    while size > 0:
        a, b = lazy_key(lk, 0, ties)
        out[npop, 0] = a
        out[npop, 1] = b
        out[npop, 2] = lc[0]
        npop += 1
        size = lazy_pop(lk, lc, size, ties)
    return out[:npop]


@pytest.mark.parametrize("ties", [True, False])
@pytest.mark.parametrize("seed", range(6))
def test_the_lazy_heap_pops_what_heapq_pops(ties, seed):
    """Keys drawn from a handful of values (plateaus): many exact ties, in both keys and cells."""
    rng = np.random.default_rng(seed)
    n = 3000
    ops = (rng.random(n) < 0.6).astype(np.int64)
    cells = rng.integers(0, 50, n)
    k1s = rng.choice([0.0, 1.0, 1.5, 2.0, math.sqrt(2.0)], n) + (0.0 if seed % 2 else rng.random(n))
    k2s = -rng.choice([0.0, 1.0, 3.0], n)
    got = _run_heap(ops, cells, k1s, k2s, ties)
    ref = LazyHeap(ties)
    want = []
    for i in range(n):
        if ops[i] == 1:
            ref.push(int(cells[i]), float(k1s[i]), float(k2s[i]))
        elif len(ref):
            want.append(ref.pop())
    while len(ref):
        want.append(ref.pop())
    assert len(got) == len(want)
    if ties:
        assert [(a, b, int(c)) for a, b, c in got] == want
    else:
        assert [(a,) for a in got[:, 0]] == want


@pytest.mark.parametrize("seed", [1, 2])
def test_planners_on_polygon_costmaps_after_big_redraws_match_scipy(seed):
    """A*, D* Lite from scratch and D* Lite repairing, through redraws of whole obstacle types:
    each cost the optimum of scipy's Dijkstra on the same field (plateaus give many ties)."""
    sc, field = _polygon_field(seed)
    s, g = (sc.start.x, sc.start.y), (sc.goal.x, sc.goal.y)
    astar, repairing = AStarPlanner(), DStarLitePlanner(restart_fraction=1.0)
    state = InstanceCosts.draw(sc.prior_beliefs(), sc.obstacle_types(), np.random.default_rng(seed))
    cm = costmap_for(sc, state)
    field = cm.field
    costs = np.array(state.costs, dtype=float)
    types = np.array(sc.obstacle_types())
    rng = np.random.default_rng(seed)
    checked = 0
    for step in range(5):
        gcell = field.world_to_cell(*g)
        ref = scipy_costs(field, gcell)
        want = ref[field.world_to_cell(*s)]
        for p in (astar, DStarLitePlanner(), repairing):
            r = p.plan(field, s, g)
            if math.isfinite(want):
                assert r.ok and math.isclose(r.cost, want, rel_tol=1e-9), (step, type(p).__name__)
                assert math.isclose(field.path_cost(r.path), r.cost, rel_tol=1e-9)
                checked += 1
            else:
                assert not r.ok
        t = sorted(set(types))[step % len(set(types))]
        costs[types == t] = rng.choice([0.0, 60.0, 180.0, 254.0], int((types == t).sum()))
        cm.update(costs)
    assert checked >= 6
