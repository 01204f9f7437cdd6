import math

import numpy as np
import pytest
from shapely.geometry import Polygon

from vegplan import GridCostField, InstanceCosts, PlannerOptionError, costmap_for, load_scenario, make_planner
from vegplan.costs import LETHAL
from vegplan.geometry import HUSKY
from vegplan.plugins.astar.planner import AStarPlanner
from vegplan.plugins.ompl_rrtstar.kernels import path_integral, segment_integral


def test_kernel_equals_the_field_line_integral():
    rng = np.random.default_rng(0)
    c = rng.uniform(0, 250, (30, 30))
    c[rng.random(c.shape) < 0.1] = LETHAL
    f = GridCostField(c, 0.5, (-2.0, 1.0))
    m = np.ascontiguousarray(f.multipliers)
    checked = 0
    for i in range(6000):
        if i % 3 == 0:  # anywhere, including outside the grid
            p, q = rng.uniform(-3, 14, 2) + (0, 3), rng.uniform(-3, 14, 2) + (0, 3)
        else:  # between cell centres and along grid lines and through corners
            a = rng.integers(0, 30, 2)
            b = a + rng.integers(-3, 4, 2)
            p, q = np.array(f.cell_center(*a)), np.array(f.cell_center(*b))
            if i % 3 == 2:
                p, q = p + 0.25, q + 0.25
        want = f.segment_cost(p, q)
        got = segment_integral(m, 0.5, -2.0, 1.0, p[0], p[1], q[0], q[1])
        assert (want == got == math.inf) or math.isclose(want, got, rel_tol=1e-12, abs_tol=1e-12), (p, q, want, got)
        checked += math.isfinite(want)
    assert checked > 1000
    path = np.array([f.cell_center(0, 0), f.cell_center(0, 3), f.cell_center(2, 5)])
    assert path_integral(m, 0.5, -2.0, 1.0, path) == pytest.approx(f.path_cost(path), rel=1e-12)


def scenario_field(name="field", seed=0):
    s = load_scenario(name)
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(seed))
    return s, costmap_for(s, state).field


def test_seed_and_iterations_reproduce_the_path():
    s, f = scenario_field()
    a = make_planner("ompl_rrtstar", iterations=400, seed=7, time_limit=30).plan(f, s.start, s.goal)
    b = make_planner("ompl_rrtstar", iterations=400, seed=7, time_limit=30).plan(f, s.start, s.goal)
    c = make_planner("ompl_rrtstar", iterations=400, seed=8, time_limit=30).plan(f, s.start, s.goal)
    assert a.ok and np.array_equal(a.path, b.path) and a.cost == b.cost
    assert not np.array_equal(a.path, c.path)


def test_se2_footprint_never_overlaps_lethal_polygons():
    s, f = scenario_field("field", seed=1)
    r = make_planner("ompl_rrtstar", iterations=1500, seed=2, time_limit=60).plan(f, s.start, s.goal)
    assert r.ok and math.isfinite(f.path_cost(r.path))
    lethal = [Polygon(p) for p in f.lethal_polygons()]
    assert lethal  # trees and rocks
    poses = r.extras["poses"]
    for (x0, y0, a0), (x1, y1, a1) in zip(poses[:-1], poses[1:]):
        da = math.remainder(a1 - a0, 2 * math.pi)
        for t in np.linspace(0, 1, 25):
            box = Polygon(HUSKY.corners(x0 + t * (x1 - x0), y0 + t * (y1 - y0), a0 + t * da))
            assert all(box.intersection(p).area < 1e-9 for p in lethal)


def test_start_footprint_overlapping_a_lethal_polygon_is_invalid():
    tree = [(5.0, 5.0), (5.4, 5.0), (5.4, 5.4), (5.0, 5.4)]
    f = GridCostField(np.zeros((20, 20)), 0.5, polygons=[tree], polygon_costs=[LETHAL])
    planner = make_planner("ompl_rrtstar", iterations=50, seed=1)
    # the cell at (5.75, 5.2) is free on this raster, but a Husky there touches the tree
    assert planner.plan(f, (5.75, 5.2, 0.0), (9.0, 9.0)).status.value == "invalid_start"
    assert planner.plan(f, (1.0, 1.0), (5.75, 5.2, 0.0)).status.value == "invalid_goal"
    r2 = make_planner("ompl_rrtstar", iterations=50, seed=1, space="r2").plan(f, (5.75, 5.2), (9.0, 9.0))
    assert r2.ok  # a point robot only sees the raster


@pytest.mark.parametrize("algorithm", ["RRTstar", "InformedRRTstar", "SORRTstar", "BITstar"])
def test_algorithms_within_reach_of_the_grid_optimum(algorithm):
    rng = np.random.default_rng(4)
    f = GridCostField(np.kron(rng.uniform(0, 200, (8, 8)), np.ones((5, 5))), 0.5)  # patches of 2.5 m
    start, goal = f.cell_center(1, 1), f.cell_center(38, 38)
    opt = AStarPlanner().plan(f, start, goal).cost
    r = make_planner("ompl_rrtstar", algorithm=algorithm, time_limit=3.0, iterations=3000, seed=3,
                     space="r2").plan(f, start, goal)
    assert r.ok and r.extras["algorithm"] == algorithm
    assert r.cost < 1.3 * opt, (r.cost, opt)


def test_progress_is_anytime_and_simplify_never_costs_more():
    s, f = scenario_field()
    kw = dict(iterations=600, seed=5, time_limit=60)
    plain = make_planner("ompl_rrtstar", **kw).plan(f, s.start, s.goal)
    simp = make_planner("ompl_rrtstar", simplify=True, **kw).plan(f, s.start, s.goal)
    prog = plain.extras["progress"]
    assert prog and all(b[2] < a[2] for a, b in zip(prog[:-1], prog[1:]))
    assert plain.extras["first_solution_s"] == prog[0][0]
    assert simp.cost <= plain.cost + 1e-9
    assert isinstance(simp.extras["simplified"], bool)
    assert plain.extras["motion_cost_calls"] > 0


def test_timeout_and_no_path():
    c = np.zeros((20, 20))
    c[8:13, 8:13] = LETHAL
    c[9:12, 9:12] = 0.0
    f = GridCostField(c, 0.5)
    t = make_planner("ompl_rrtstar", time_limit=0.3, space="r2").plan(f, (0.5, 0.5), (5.25, 5.25))
    assert t.status.value == "timeout" and len(t.path) == 0
    n = make_planner("ompl_rrtstar", iterations=200, seed=1, space="r2").plan(f, (0.5, 0.5), (5.25, 5.25))
    assert n.status.value == "no_path"


@pytest.mark.parametrize("opts, match", [
    ({"time_limit": 0}, "time_limit"), ({"iterations": 0}, "iterations"), ({"range": -1.0}, "range"),
    ({"goal_bias": 2.0}, "goal_bias"), ({"seed": -3}, "seed"), ({"space": "se3"}, "space"),
    ({"algorithm": "PRM"}, "algorithm"), ({"colour": 1}, "accepted options"),
])
def test_options_validated(opts, match):
    with pytest.raises(PlannerOptionError, match=match):
        make_planner("ompl_rrtstar", **opts)
