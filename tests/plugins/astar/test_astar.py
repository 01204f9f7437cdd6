import math

import numpy as np
import pytest

from grid_cases import random_grid, scipy_costs
from reference_dijkstra import ReferenceDijkstra
from vegplan import GridCostField, PlannerOptionError, make_planner
from vegplan.costs import LETHAL
from vegplan.plugins.astar.planner import AStarPlanner, astar_search


@pytest.mark.parametrize("seed", range(12))
def test_cost_equals_independent_references(seed):
    f = random_grid(seed)
    rng = np.random.default_rng(seed)
    free = np.argwhere(f.costs < LETHAL)
    ref = scipy_costs(f, tuple(free[0]))
    planner = AStarPlanner()
    for goal in free[rng.choice(len(free), 15, replace=False)]:
        r = planner.plan(f, f.cell_center(*free[0]), f.cell_center(*goal))
        want = ref[tuple(goal)]
        if math.isinf(want):
            assert r.status.value == "no_path"
        else:
            assert r.ok and math.isclose(r.cost, want, rel_tol=1e-9), (goal, r.cost, want)
            assert math.isclose(f.path_cost(r.path), want, rel_tol=1e-9)
    # and the plain Python Dijkstra agrees on one query
    goal = free[-1]
    a = planner.plan(f, f.cell_center(*free[0]), f.cell_center(*goal))
    b = ReferenceDijkstra().plan(f, f.cell_center(*free[0]), f.cell_center(*goal))
    assert a.status is b.status
    if a.ok:
        assert math.isclose(a.cost, b.cost, rel_tol=1e-9)


@pytest.mark.parametrize("weight", [1.5, 2.0, 5.0])
def test_weighted_heuristic_stays_within_the_factor(weight):
    for seed in range(8):
        f = random_grid(100 + seed, shape=(60, 60), lethal=0.1)
        s, g = f.cell_center(0, 0), f.cell_center(59, 59)
        if f.is_lethal(0, 0) or f.is_lethal(59, 59):
            continue
        opt = AStarPlanner().plan(f, s, g)
        w = AStarPlanner(heuristic_weight=weight).plan(f, s, g)
        assert opt.status is w.status
        if opt.ok:
            assert opt.cost - 1e-9 <= w.cost <= weight * opt.cost + 1e-9
            assert w.expansions <= opt.expansions


def test_weighted_search_expands_fewer_cells():
    f = random_grid(5, shape=(100, 100), lethal=0.0)
    a = AStarPlanner().plan(f, (0.0, 0.0), (40.0, 30.0))
    b = AStarPlanner(heuristic_weight=3.0).plan(f, (0.0, 0.0), (40.0, 30.0))
    assert b.expansions < a.expansions / 5 and a.cost <= b.cost <= 3 * a.cost


def test_open_ground_is_the_octile_distance():
    f = GridCostField(np.zeros((100, 100)))
    r = AStarPlanner().plan(f, (0.5, 0.5), (99.5, 60.5))
    assert r.cost == pytest.approx(39 + 60 * math.sqrt(2))


def test_pure_function_interface():
    m = np.ones((3, 3))
    m[1, 1] = np.inf
    cells, cost, exp = astar_search(m, 1.0, (0, 0), (2, 2))
    assert cost == pytest.approx(4.0) and cells[0].tolist() == [0, 0] and cells[-1].tolist() == [2, 2]
    assert astar_search(np.array([[1.0, np.inf, 1.0]]), 1.0, (0, 0), (0, 2))[0] is None


def test_options_validated():
    with pytest.raises(PlannerOptionError, match="heuristic_weight"):
        make_planner("astar", heuristic_weight=0.5)
    with pytest.raises(PlannerOptionError, match="accepted options: heuristic_weight"):
        make_planner("astar", radius=3)


def test_many_queries_on_one_planner_equal_fresh_planners():
    """A planner resets only the cells its previous search reached: interleaved queries (long and
    short, unreachable goals, two grids of one size) give what a fresh planner gives, bit for bit."""
    fields = [random_grid(40 + k, shape=(50, 70), lethal=0.25) for k in range(2)]
    fields.append(GridCostField(np.where(np.arange(50 * 70).reshape(50, 70) % 70 == 35, LETHAL, 0.0)))  # a wall
    rng = np.random.default_rng(9)
    shared = AStarPlanner()
    seen = {"exact": 0, "no_path": 0}
    for _ in range(150):
        f = fields[int(rng.integers(len(fields)))]
        free = np.argwhere(f.costs < LETHAL)
        a, b = free[rng.integers(len(free))], free[rng.integers(len(free))]
        if rng.random() < 0.3:  # a short query next to the start
            b = np.clip(a + rng.integers(-2, 3, 2), 0, np.array(f.shape) - 1)
            if f.costs[tuple(b)] >= LETHAL:
                continue
        s, g = f.cell_center(*a), f.cell_center(*b)
        got, want = shared.plan(f, s, g), AStarPlanner().plan(f, s, g)
        assert got.status is want.status and got.expansions == want.expansions
        if want.ok:
            assert got.cost == want.cost and np.array_equal(got.path, want.path)
        seen[want.status.value] = seen.get(want.status.value, 0) + 1
    assert seen["exact"] > 80 and seen["no_path"] > 5
