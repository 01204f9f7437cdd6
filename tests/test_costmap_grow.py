"""ScenarioCostmap.grow: solids planned wider after the robot's box was held by them."""

import numpy as np
import pytest
import shapely

from vegplan import costmap_for, load_scenario
from vegplan.beliefs import InstanceCosts
from vegplan.generate import generate_scenario
from vegplan.geometry import obstacle_cells
from vegplan.registry import make_planner


def reference(s, costs, radius_of):
    """The costmap built from scratch: each obstacle's cells (shapely's raster) at its own radius."""
    out = np.zeros(s.grid_shape[0] * s.grid_shape[1])
    for i, o in enumerate(s.obstacles):
        (c,) = obstacle_cells([o.polygon], s.grid_shape, s.resolution, s.origin, radius_of(i))
        np.maximum.at(out, c, costs[i])
    return out.reshape(s.grid_shape)


@pytest.mark.parametrize("name", ["field", "generated"])
def test_grow_then_updates_equal_a_build_from_scratch_and_report_exactly_the_changed_cells(name):
    s = load_scenario("field") if name == "field" else generate_scenario(3, size_m=(30.0, 20.0), density=9.0,
                                                                           belts=2)
    rng = np.random.default_rng(1)
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), rng)
    costs = np.round(state.costs / 50.0) * 50.0  # many equal costs, as beliefs of one type give
    solids = [i for i, o in enumerate(s.obstacles) if s.types[o.type].solid]
    costs[solids] = 254.0
    cm = costmap_for(s, costs)
    grown: set[int] = set()
    radius = lambda i: 0.6 if i in grown else s.footprint_radius  # noqa: E731
    for step in range(3):
        pick = [int(j) for j in rng.choice(solids, size=min(3, len(solids)), replace=False)]
        before, v0 = cm.field.costs.copy(), cm.field.version
        rows, cols = cm.grow(pick, 0.6)
        grown.update(pick)
        after = cm.field.costs
        np.testing.assert_array_equal(after, reference(s, costs, radius))
        assert sorted(map(tuple, np.argwhere(before != after).tolist())) == sorted(zip(rows.tolist(), cols.tolist()))
        fr, fc = cm.field.changes_since(v0)
        assert sorted(zip(fr.tolist(), fc.tolist())) == sorted(zip(rows.tolist(), cols.tolist()))
        if step == 0:
            assert len(rows) > 0
        # a big redraw after the growth: the grown cells follow their obstacle's cost
        costs = costs.copy()
        veg = [i for i in range(len(costs)) if i not in solids]
        costs[veg] = np.round(rng.uniform(0, 250, len(veg)) / 50.0) * 50.0
        costs[pick[0]] = 100.0  # a grown obstacle keeps its grown cells at its new cost
        cm.update(costs)
        np.testing.assert_array_equal(cm.field.costs, reference(s, costs, radius))


def test_grow_by_no_more_than_the_footprint_changes_nothing_and_bad_arguments_are_refused():
    s = load_scenario("field")
    cm = costmap_for(s, np.full(len(s.obstacles), 254.0))
    v = cm.field.version
    assert len(cm.grow([0, 1], s.footprint_radius)) == 0 and len(cm.grow([], 1.0)) == 0
    assert cm.field.version == v
    with pytest.raises(ValueError, match="out of range"):
        cm.grow([len(s.obstacles)], 0.6)
    with pytest.raises(ValueError, match="radius_m"):
        cm.grow([0], float("nan"))


def test_dstar_lite_repairs_a_growth_to_a_fresh_astar_cost():
    s = load_scenario("field")
    costs = np.array([254.0 if s.types[o.type].solid else 40.0 for o in s.obstacles])
    cm = costmap_for(s, costs)
    d = make_planner("dstar_lite")
    first = d.plan(cm.field, s.start, s.goal)
    assert first.ok
    # grow the solids nearest the path: the repair must route round them as a fresh search does
    path = np.asarray(first.path)
    near = [i for i, o in enumerate(s.obstacles) if costs[i] >= 254
            and min(o.polygon.distance(shapely.Point(*p)) for p in path[::4]) < 1.0]
    assert near
    assert len(cm.grow(near, 0.8)) > 0
    again = d.plan(cm.field, s.start, s.goal)
    fresh = make_planner("astar").plan(cm.field, s.start, s.goal)
    assert again.ok and fresh.ok
    assert again.cost == pytest.approx(fresh.cost, rel=1e-9) and again.cost > first.cost


def test_grow_stays_exact_for_obstacles_across_the_grid_edges_on_a_static_layer():
    """Obstacles crossing the grid's edges, one just off it (cells only once grown) and one far
    off it (never any), on a static layer."""
    import dataclasses

    from vegplan.maps.static import StaticLayer
    from vegplan.scenario import Obstacle

    base = generate_scenario(5, size_m=(24.0, 16.0), density=9.0, belts=2)
    s = dataclasses.replace(base, bounds=(2.0, 1.5, 22.0, 14.5), obstacles=base.obstacles + (
        Obstacle("off-near", "tree", ((22.2, 5.0), (22.6, 5.0), (22.6, 5.4))),
        Obstacle("off-far", "tree", ((40.0, 5.0), (41.0, 5.0), (41.0, 6.0)))))
    rng = np.random.default_rng(7)
    rows, cols = s.grid_shape
    layer = StaticLayer(np.where(rng.random((rows, cols)) < 0.05, 120.0, 0.0), s.resolution, s.origin)
    costs = np.round(rng.uniform(0, 254, len(s.obstacles)) / 60.0) * 60.0
    costs[-2:] = 254.0
    cm = costmap_for(s, costs, static=layer)
    radii = {i: s.footprint_radius for i in range(len(s.obstacles))}

    def expect():
        out = np.asarray(layer.resample((rows, cols), s.resolution, s.origin, s.footprint_radius), float).reshape(-1)
        for i, o in enumerate(s.obstacles):
            (c,) = obstacle_cells([o.polygon], s.grid_shape, s.resolution, s.origin, radii[i])
            np.maximum.at(out, c, costs[i])
        return out.reshape(s.grid_shape)

    np.testing.assert_array_equal(cm.field.costs, expect())
    edge = [i for i, o in enumerate(s.obstacles[:-2]) if not shapely.box(*s.bounds).contains(o.polygon)]
    assert edge
    for pick, r in ((edge[:3], 0.6), ([len(s.obstacles) - 2, len(s.obstacles) - 1], 0.5), (edge[1:5], 0.9)):
        before = cm.field.costs.copy()
        got_r, got_c = cm.grow(pick, r)
        for i in pick:
            radii[i] = max(radii[i], r)
        np.testing.assert_array_equal(cm.field.costs, expect())
        assert sorted(map(tuple, np.argwhere(before != cm.field.costs).tolist())) == sorted(
            zip(got_r.tolist(), got_c.tolist()))
        costs = costs.copy()
        costs[rng.choice(len(costs) - 2, size=20, replace=False)] = rng.uniform(0, 254, 20).round(-1)
        cm.update(costs)
        np.testing.assert_array_equal(cm.field.costs, expect())
    assert len(cm.cells[-2]) > 0 and len(cm.cells[-1]) == 0


def test_grow_refuses_indices_that_are_not_integers():
    s = load_scenario("field")
    cm = costmap_for(s, np.full(len(s.obstacles), 254.0))
    for bad in ([True, False], [2.7]):
        with pytest.raises(ValueError, match="integers"):
            cm.grow(bad, 0.6)
