import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from grid_cases import random_grid, scipy_costs
from vegplan import GridCostField, PlannerOptionError, make_planner
from vegplan.costs import LETHAL
from vegplan.plugins.astar.planner import AStarPlanner
from vegplan.plugins.dstar_lite.planner import DStarLitePlanner


@pytest.mark.parametrize("seed", range(8))
def test_first_search_equals_scipy(seed):
    f = random_grid(seed)
    free = np.argwhere(f.costs < LETHAL)
    goal = tuple(free[-1])
    ref = scipy_costs(f, goal)  # moves are symmetric: cost-to-go equals cost-from
    rng = np.random.default_rng(seed)
    for start in free[rng.choice(len(free), 6, replace=False)]:
        r = DStarLitePlanner().plan(f, f.cell_center(*start), f.cell_center(*goal))
        want = ref[tuple(start)]
        if math.isinf(want):
            assert r.status.value == "no_path"
        else:
            assert r.ok and math.isclose(r.cost, want, rel_tol=1e-9)
            assert math.isclose(f.path_cost(r.path), want, rel_tol=1e-9)


ops = st.lists(st.one_of(
    st.tuples(st.just("cost"), st.integers(0, 10**6), st.integers(1, 40), st.booleans()),
    st.tuples(st.just("move"), st.integers(0, 10**6), st.integers(1, 6), st.booleans()),
), min_size=1, max_size=12)


@pytest.mark.parametrize("settle", ["lazy", "eager", "none"])
@settings(max_examples=120, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10**6), operations=ops)
def test_repair_equals_fresh_astar(settle, seed, operations):
    """After any sequence of cost changes and start moves, D* Lite's repaired answer costs what a
    fresh A* on the same field costs."""
    f = random_grid(seed, shape=(18, 22), lethal=0.15)
    goal_cell = (17, 21)
    f.set_costs([goal_cell[0]], [goal_cell[1]], 0.0)
    start_cell = (0, 0)
    f.set_costs([0], [0], 0.0)
    d = DStarLitePlanner(restart_fraction=1.0, settle=settle)  # always repair: repair is under test
    goal = f.cell_center(*goal_cell)
    last = d.plan(f, f.cell_center(*start_cell), goal)
    for kind, s, k, flag in operations:
        r2 = np.random.default_rng(s)
        if kind == "cost":
            rows, cols = r2.integers(0, 18, k), r2.integers(0, 22, k)
            vals = np.where(r2.random(k) < (0.5 if flag else 0.1), LETHAL, r2.uniform(0, 250, k))
            keep = ~(((rows == goal_cell[0]) & (cols == goal_cell[1])))
            f.set_costs(rows[keep], cols[keep], vals[keep])
        elif last.ok and len(last.path) > 1:
            # the robot drives k cells along its current path
            x, y = last.path[min(k, len(last.path) - 1)]
            start_cell = f.world_to_cell(x, y)
        if f.is_lethal(*start_cell):
            f.set_costs([start_cell[0]], [start_cell[1]], 0.0)
        start = f.cell_center(*start_cell)
        last = d.plan(f, start, goal)
        fresh = AStarPlanner().plan(f, start, goal)
        assert last.status is fresh.status
        if fresh.ok:
            assert math.isclose(last.cost, fresh.cost, rel_tol=1e-9), (last.cost, fresh.cost)
            assert math.isclose(f.path_cost(last.path), last.cost, rel_tol=1e-9)
            assert last.extras["repaired"]


def test_settling_the_map_makes_raises_cheap():
    """After a settled first search, a cost increase near the robot is repaired with far fewer
    expansions than when the first search stopped at the start."""
    counts = {}
    for settle in (False, True):
        f = random_grid(8, shape=(200, 200), lethal=0.0)
        d = DStarLitePlanner(settle_all=settle)
        goal = f.cell_center(199, 199)
        first = d.plan(f, f.cell_center(0, 0), goal)
        r0, c0 = f.world_to_cell(*first.path[30])
        rr, cc = np.mgrid[0:200, 0:200]
        inside = (rr - r0) ** 2 + (cc - c0) ** 2 <= 20**2
        f.set_costs(rr[inside], cc[inside], np.minimum(f.costs[inside] + 40, 253))
        again = d.plan(f, first.path[5], goal)
        assert math.isclose(again.cost, AStarPlanner().plan(f, first.path[5], goal).cost, rel_tol=1e-9)
        counts[settle] = again.expansions
    assert counts[True] < counts[False] / 2, counts


def test_local_change_repairs_with_few_expansions():
    f = random_grid(3, shape=(200, 200), lethal=0.0)
    d = DStarLitePlanner()
    start, goal = f.cell_center(5, 5), f.cell_center(195, 195)
    first = d.plan(f, start, goal)
    # a bush of 5 x 5 cells appears on the path near the robot
    r, c = f.world_to_cell(*first.path[10])
    rr, cc = np.meshgrid(np.arange(r - 2, r + 3), np.arange(c - 2, c + 3), indexing="ij")
    f.set_costs(rr.ravel(), cc.ravel(), 200.0)
    again = d.plan(f, start, goal)
    fresh = AStarPlanner().plan(f, start, goal)
    assert again.extras["repaired"] and again.extras["changed_cells"] == 25
    assert math.isclose(again.cost, fresh.cost, rel_tol=1e-9)
    assert again.expansions < fresh.expansions / 3


def test_goal_change_or_big_change_starts_over():
    f = random_grid(4, shape=(30, 30), lethal=0.0)
    d = DStarLitePlanner(restart_fraction=0.1)
    s = f.cell_center(0, 0)
    d.plan(f, s, f.cell_center(29, 29))
    assert not d.plan(f, s, f.cell_center(29, 28)).extras["repaired"]
    f.set_costs(np.arange(30).repeat(4), np.tile(np.arange(4), 30), 100.0)  # 120 cells > 10 %
    assert not d.plan(f, s, f.cell_center(29, 28)).extras["repaired"]
    assert d.plan(f, s, f.cell_center(29, 28)).extras["repaired"]
    assert not d.plan(f.copy(), s, f.cell_center(29, 28)).extras["repaired"]  # another field


@pytest.mark.parametrize("weight", [1.5, 3.0])
def test_weighted_heuristic_within_factor_also_after_repair(weight):
    for seed in range(6):
        f = random_grid(50 + seed, shape=(50, 50), lethal=0.1)
        f.set_costs([0, 49], [0, 49], 0.0)
        d = DStarLitePlanner(heuristic_weight=weight, restart_fraction=1.0)
        s, g = f.cell_center(0, 0), f.cell_center(49, 49)
        rng = np.random.default_rng(seed)
        for _ in range(4):
            r = d.plan(f, s, g)
            opt = AStarPlanner().plan(f, s, g)
            assert r.status is opt.status
            if opt.ok:
                assert opt.cost - 1e-9 <= r.cost <= weight * opt.cost + 1e-9
            rows, cols = rng.integers(1, 49, 30), rng.integers(1, 49, 30)
            f.set_costs(rows, cols, rng.uniform(0, 254, 30))


def test_options_validated():
    with pytest.raises(PlannerOptionError, match="restart_fraction"):
        make_planner("dstar_lite", restart_fraction=2.0)
    with pytest.raises(PlannerOptionError, match="heuristic_weight"):
        make_planner("dstar_lite", heuristic_weight=float("nan"))


def test_warm_up_leaves_the_search_state_alone():
    f = random_grid(9, shape=(30, 30), lethal=0.0)
    d = DStarLitePlanner()
    d.plan(f, f.cell_center(0, 0), f.cell_center(29, 29))
    assert d.warm_up() >= 0.0
    f.set_costs([5], [5], 200.0)
    r = d.plan(f, f.cell_center(0, 0), f.cell_center(29, 29))
    assert r.extras["repaired"]
    assert math.isclose(r.cost, AStarPlanner().plan(f, f.cell_center(0, 0), f.cell_center(29, 29)).cost, rel_tol=1e-9)


@pytest.mark.parametrize("settle", ["lazy", "eager", "none"])
@pytest.mark.parametrize("delta", [40.0, 250.0, -60.0])
def test_obstacle_cost_change_near_the_robot(delta, settle):
    """A disk obstacle on the path near the robot changes cost: repaired answer equals A*, and
    a raise goes through the invalidation pass."""
    f = random_grid(21, shape=(150, 150), lethal=0.0)
    d = DStarLitePlanner(settle=settle)
    goal = f.cell_center(149, 149)
    first = d.plan(f, f.cell_center(0, 0), goal)
    robot = first.path[8]
    r0, c0 = f.world_to_cell(*first.path[25])
    rr, cc = np.mgrid[0:150, 0:150]
    inside = (rr - r0) ** 2 + (cc - c0) ** 2 <= 12**2  # 2 % of the cells: repaired, not restarted
    f.set_costs(rr[inside], cc[inside], np.clip(f.costs[inside] + delta, 0, 253))
    again = d.plan(f, robot, goal)
    fresh = AStarPlanner().plan(f, robot, goal)
    assert again.extras["repaired"] and math.isclose(again.cost, fresh.cost, rel_tol=1e-9)
    assert (again.extras["invalidated"] > 0) == (delta > 0)
    # and again, after the robot moved on
    robot2 = again.path[5]
    f.set_costs(rr[inside], cc[inside], np.clip(f.costs[inside] - delta / 2, 0, 253))
    third = d.plan(f, robot2, goal)
    assert math.isclose(third.cost, AStarPlanner().plan(f, robot2, goal).cost, rel_tol=1e-9)


@pytest.mark.parametrize("settle_all", [False, True])
def test_a_search_from_scratch_dives_through_open_ground_like_astar(settle_all):
    """On open ground every octile path between two cells costs the same, so the cells whose key
    ties with the start's fill a parallelogram; a search from scratch goes through it as A* does
    (ties towards the start), not cell by cell over all of it, and a repair after it (re-keyed to
    the standard order) stays exact."""
    f = GridCostField(np.zeros((500, 500)), resolution=0.1)
    start, goal = (1.05, 1.05), (40.05, 30.05)
    ref = make_planner("astar").plan(f, start, goal)
    d = make_planner("dstar_lite", settle_all=settle_all, restart_fraction=1.0)
    r = d.plan(f, start, goal)
    assert math.isclose(r.cost, ref.cost, rel_tol=1e-12)
    if not settle_all:
        assert r.expansions <= 2 * ref.expansions  # 391 against 391 here; the plateau is ~52,000 cells
    # a wall across the way, with a gap, then a start move: repaired, and as A* finds it
    rows = np.arange(100, 400)
    f.set_costs(rows, np.full(rows.size, 200), 254.0)
    for s in (start, (3.05, 2.05)):
        r = d.plan(f, s, goal)
        ref = make_planner("astar").plan(f, s, goal)
        assert r.extras["repaired"] and math.isclose(r.cost, ref.cost, rel_tol=1e-9)
        assert math.isclose(f.path_cost(r.path), r.cost, rel_tol=1e-9)


def test_the_queue_of_a_search_from_scratch_is_re_keyed_to_the_standard_order_before_a_repair():
    """After a search from scratch (deep tie-break), the queue's keys are replaced by those of the
    standard order, for the start and km of that search, and the heap order holds for them."""
    from vegplan.plugins.dstar_lite import planner as dl

    f = random_grid(3, (60, 80), lethal=0.05)
    (x0, y0, x1, y1) = f.bounds
    d = DStarLitePlanner(settle_all=False, restart_fraction=1.0)
    assert d.plan(f, (x0 + 1, y0 + 1), (x1 - 1, y1 - 1)).ok
    assert d._deep and d._size > 100
    size, (sr, sc) = d._size, d._last
    before = set(d._hc[:size].tolist())
    dl._standard_keys(d._gr, d._hc, d._hk1, d._hk2, d._pos, size, sr, sc, f.shape[1], d._km, f.resolution,
                      d.heuristic_weight)
    assert set(d._hc[:size].tolist()) == before
    for i in range(size):
        c = int(d._hc[i])
        assert d._pos[c] == i
        assert (d._hk1[i], d._hk2[i]) == dl._key(d._gr, c, sr, sc, f.shape[1], d._km, f.resolution,
                                                 d.heuristic_weight, 1.0)
        for j in (2 * i + 1, 2 * i + 2):
            if j < size:
                assert (d._hk1[i], d._hk2[i], d._hc[i]) <= (d._hk1[j], d._hk2[j], d._hc[j])


def test_a_start_move_after_a_search_from_scratch_continues_it_without_the_plateau():
    """With nothing changed but the start (moved along the path), the search from scratch goes on
    in its own order: the tie plateau it dived through is not expanded afterwards either."""
    f = GridCostField(np.zeros((290, 390)), resolution=0.1)
    goal = (38.95, 28.95)
    for rf in (1.0, "auto"):
        d = make_planner("dstar_lite", settle_all=False, restart_fraction=rf)
        r1 = d.plan(f, (0.05, 0.05), goal)
        ref1 = make_planner("astar").plan(f, (0.05, 0.05), goal)
        r2 = d.plan(f, tuple(r1.path[3]), goal)
        ref2 = make_planner("astar").plan(f, tuple(r1.path[3]), goal)
        assert r2.extras["repaired"] and math.isclose(r2.cost, ref2.cost, rel_tol=1e-9)
        assert r1.expansions + r2.expansions <= 2 * (ref1.expansions + ref2.expansions)  # not ~43,000


@pytest.mark.parametrize("case", ["bound", "extraction"])
def test_a_weighted_search_starts_over_when_costs_change(case, caplog):
    """An inflated heuristic bounds a search, not D* Lite's repair of one: a repair once returned
    1.6x the optimum at w = 1.5 and, at w = 3, a start whose path could not be followed (found by
    a fuzzing review). A weighted planner searches afresh after a cost change."""
    import logging

    if case == "bound":
        f = GridCostField(np.array([[0.0, 50.0], [0.0, 0.0]]))
        d = make_planner("dstar_lite", heuristic_weight=1.5, restart_fraction=1.0, settle_all=False)
        d.plan(f, (1.5, 0.5), (0.5, 0.5))
        f.set_costs([0], [0], 200.0)
        start, w = (0.5, 1.5), 1.5
    else:
        f = GridCostField(np.zeros((2, 2)))
        d = make_planner("dstar_lite", heuristic_weight=3.0, restart_fraction=1.0, settle_all=True)
        d.plan(f, (1.5, 1.5), (1.5, 1.5))
        f.set_costs([1], [1], 253.0)
        start, w = (0.5, 0.5), 3.0
    with caplog.at_level(logging.WARNING, logger="vegplan"):
        r = d.plan(f, start, (0.5, 0.5) if case == "bound" else (1.5, 1.5))
    ref = make_planner("astar").plan(f, start, (0.5, 0.5) if case == "bound" else (1.5, 1.5))
    assert not caplog.records
    assert not r.extras["repaired"] and r.cost <= w * ref.cost * (1 + 1e-12)
