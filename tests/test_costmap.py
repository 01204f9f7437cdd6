import dataclasses

import numpy as np
import pytest

from vegplan import costmap_for, load_scenario
from vegplan.beliefs import InstanceCosts
from vegplan.geometry import obstacle_cells


def brute_force_costmap(s, costs):
    cells = obstacle_cells([o.polygon for o in s.obstacles], s.grid_shape, s.resolution, s.origin, s.footprint_radius)
    out = np.zeros(s.grid_shape[0] * s.grid_shape[1])
    for c, v in zip(cells, costs):
        for k in c:
            out[k] = max(out[k], v)
    return out.reshape(s.grid_shape)


def test_costmap_is_max_over_overlapping_obstacles():
    s = load_scenario("field")
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(2))
    cm = costmap_for(s, state)
    np.testing.assert_array_equal(cm.field.costs, brute_force_costmap(s, state.costs))


def test_update_reports_exactly_the_changed_cells():
    s = load_scenario("field")
    rng = np.random.default_rng(0)
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), rng)
    cm = costmap_for(s, state)
    grass = s.obstacle_types().index("grass")
    for _ in range(4):
        before = cm.field.costs.copy()
        v0 = cm.field.version
        state, changed = state.observe(grass, 30.0, rng)
        rows, cols = cm.update(state, changed)
        after = cm.field.costs
        np.testing.assert_array_equal(after, brute_force_costmap(s, state.costs))
        diff = np.argwhere(before != after)
        assert sorted(map(tuple, diff.tolist())) == sorted(zip(rows.tolist(), cols.tolist()))
        fr, fc = cm.field.changes_since(v0)
        assert sorted(zip(fr.tolist(), fc.tolist())) == sorted(zip(rows.tolist(), cols.tolist()))
        assert len(rows) > 0
    # without the hint, the changed obstacles are found by comparison
    costs = state.costs.copy()
    costs[grass] = 1.0
    rows, _ = cm.update(costs)
    assert len(rows) > 0 and np.array_equal(cm.field.costs, brute_force_costmap(s, costs))
    assert len(cm.update(costs)) == 0


def test_field_carries_polygons_and_their_costs():
    s = load_scenario("resistance_zone")
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(0))
    cm = costmap_for(s, state)
    assert len(cm.field.polygons) == len(s.obstacles)
    np.testing.assert_array_equal(cm.field.polygon_costs, state.costs)
    walls = [i for i, o in enumerate(s.obstacles) if o.type == "wall"]
    lethal = cm.field.lethal_polygons()
    assert len(lethal) == int((state.costs >= 254).sum()) and len(lethal) >= len(walls)
    costs = state.costs.copy()
    costs[0] = 254.0
    cm.update(costs)
    assert cm.field.polygon_costs[0] == 254.0
    assert cm.field.copy().polygon_costs[0] == 254.0


def test_updates_equal_a_brute_force_max_on_a_random_field_with_big_redraws():
    """A random polygon field (many equal costs, overlapping patches, solids inside vegetation):
    after every observation (which redraws every untouched instance of the type) the costmap is
    the brute-force max over the covering obstacles, the reported cells are exactly those that
    differ, the multipliers follow, and the field's record and a cursor carry the same cells."""
    from vegplan.costs import time_multiplier
    from vegplan.generate import random_scenario

    s = random_scenario(11, (30.0, 20.0), 120, 0.1)
    rng = np.random.default_rng(5)
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), rng)
    cm = costmap_for(s, state)
    np.testing.assert_array_equal(cm.field.costs, brute_force_costmap(s, state.costs))
    cursor = cm.field.change_cursor()
    types = s.obstacle_types()
    big = 0
    for step in range(12):
        before = cm.field.costs.copy()
        v0 = cm.field.version
        if step % 4 == 3:  # a raw cost vector, no hint: some obstacles lethal, some free
            costs = state.costs.copy()
            pick = rng.choice(len(costs), 30, replace=False)
            costs[pick[:15]], costs[pick[15:]] = 254.0, 0.0
            rows, cols = cm.update(costs)
            want = brute_force_costmap(s, costs)
            state = dataclasses.replace(state, costs=costs)  # the hints below are relative to these
        else:
            i = int(rng.integers(len(types)))
            state, changed = state.observe(i, float(rng.uniform(0, 254)), rng)
            rows, cols = cm.update(state, changed)
            want = brute_force_costmap(s, state.costs)
        after = cm.field.costs
        np.testing.assert_array_equal(after, want)
        np.testing.assert_array_equal(cm.field.multipliers, time_multiplier(want))
        diff = np.argwhere(before != after)
        assert sorted(map(tuple, diff.tolist())) == list(zip(rows.tolist(), cols.tolist()))  # sorted, exact
        fr, fc = cm.field.changes_since(v0)
        np.testing.assert_array_equal(fr, rows)
        np.testing.assert_array_equal(fc, cols)
        cr, cc = cursor.read()
        np.testing.assert_array_equal(cr, rows)
        np.testing.assert_array_equal(cc, cols)
        big += rows.size > 0.1 * after.size
    assert big >= 3  # redraws of a whole type change a large part of the map


def test_direct_edits_of_the_field_are_refused_by_the_next_update():
    """The repaint trusts the field to hold the max over the obstacles; an edit behind its back
    would be overwritten unreported, so the next update says so instead."""
    import pytest

    s = load_scenario("field")
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(2))
    cm = costmap_for(s, state)
    cm.update(np.minimum(state.costs + 1.0, 254.0))  # updates are fine
    cm.field.set_costs([0], [0], 100.0)
    with pytest.raises(ValueError, match="changed directly"):
        cm.update(state.costs)


# -- a static layer under the obstacles ----------------------------------------------------------

def brute_force_static(layer, s):
    """Each non-zero pixel is a square; a cell takes the max over the pixels within the footprint
    radius of its centre (shapely), and the outside cost within that radius of the outside."""
    import shapely

    rows, cols = s.grid_shape
    cc, rr = np.meshgrid(np.arange(cols), np.arange(rows))
    pts = shapely.points(s.origin[0] + (cc.ravel() + 0.5) * s.resolution,
                         s.origin[1] + (rr.ravel() + 0.5) * s.resolution)
    out = np.zeros(rows * cols)
    for (i, j) in np.argwhere(layer.costs > 0):
        x0, y0 = layer.origin[0] + j * layer.resolution, layer.origin[1] + i * layer.resolution
        box = shapely.box(x0, y0, x0 + layer.resolution, y0 + layer.resolution)
        hit = shapely.dwithin(box, pts, s.footprint_radius)
        out[hit] = np.maximum(out[hit], layer.costs[i, j])
    if layer.outside_cost > 0:
        inner = shapely.box(*layer.bounds)
        outside = ~shapely.contains_xy(inner.buffer(-s.footprint_radius), shapely.get_x(pts), shapely.get_y(pts))
        out[outside] = np.maximum(out[outside], layer.outside_cost)
    return out.reshape(rows, cols)


def walls_layer(s, resolution, outside=0.0):
    """A static map a little larger than the scenario, offset from its grid: an outer wall with a
    gap, an interior wall of one pixel and a patch of graded ground."""
    from vegplan.costmap import StaticLayer

    xmin, ymin, xmax, ymax = s.bounds
    ox, oy = xmin - 1.03, ymin - 0.77
    rows, cols = int((ymax - oy + 1) / resolution), int((xmax - ox + 1) / resolution)
    c = np.zeros((rows, cols))
    c[int(1 / resolution), :] = 254.0           # a wall along the bottom
    c[:, int((xmax - xmin) / 2 / resolution)] = 254.0  # a thin wall across the middle...
    c[rows // 2: rows // 2 + int(2 / resolution), int((xmax - xmin) / 2 / resolution)] = 0.0  # ...with a door
    c[rows // 3: rows // 3 + 5, 5:15] = 90.0
    return StaticLayer(c, resolution, (ox, oy), outside_cost=outside)


def test_static_layer_is_a_base_under_the_obstacles_and_updates_stay_exact():
    s = load_scenario("field")
    rng = np.random.default_rng(4)
    for res, outside in ((0.05, 0.0), (0.5, 120.0)):  # finer and coarser than the scenario's 0.2 m
        layer = walls_layer(s, res, outside)
        base = brute_force_static(layer, s)
        assert (base >= 254).sum() > 100
        state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), rng)
        cm = costmap_for(s, state, layer)
        np.testing.assert_array_equal(cm.static_costs, base)
        np.testing.assert_array_equal(cm.field.costs, np.maximum(base, brute_force_costmap(s, state.costs)))
        types = s.obstacle_types()
        for _ in range(5):
            before = cm.field.costs.copy()
            state, changed = state.observe(int(rng.integers(len(types))), float(rng.uniform(0, 254)), rng)
            rows, cols = cm.update(state, changed)
            want = np.maximum(base, brute_force_costmap(s, state.costs))
            np.testing.assert_array_equal(cm.field.costs, want)
            diff = np.argwhere(before != want)
            assert sorted(map(tuple, diff.tolist())) == list(zip(rows.tolist(), cols.tolist()))
        free = np.zeros(len(s.obstacles))
        cm.update(free)  # every obstacle free: the static layer is what is left
        np.testing.assert_array_equal(cm.field.costs, base)


def test_a_scenario_carrying_a_static_layer_uses_it():
    """A scenario's ``static_layer`` attribute (what scenario.py's ``static_map`` key will set)
    is the default base; without one there is none."""
    import dataclasses as dc

    s = load_scenario("boxed_in")
    layer = walls_layer(s, 0.1)
    sc = dc.replace(s)
    object.__setattr__(sc, "static_layer", layer)
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(0))
    cm = costmap_for(sc, state)
    assert cm.static is layer
    np.testing.assert_array_equal(cm.static_costs, brute_force_static(layer, s))
    assert costmap_for(s, state).static_costs is None


def test_changed_indices_must_be_integers_in_range():
    import pytest

    s = load_scenario("field")
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(2))
    cm = costmap_for(s, state)
    for bad in ([1.5], [True], [-1], [len(s.obstacles)]):
        with pytest.raises(ValueError, match="changed obstacle indices"):
            cm.update(state.costs, bad)


def test_updates_stay_exact_for_obstacles_across_the_grid_edges_and_each_other():
    """Obstacles cut by every edge of the grid (a row span that ends at the right edge must not
    run on into the next row), one wholly outside it, long strips crossing many patches in one
    row, a static layer under them; random updates with repeated and empty hints, checked against
    the brute-force max after each. The result unpacks as rows and columns and its flat indices
    are what the field's record holds."""
    import dataclasses as dc

    from vegplan.costs import time_multiplier
    from vegplan.generate import random_scenario
    from vegplan.scenario import Obstacle

    s = random_scenario(3, (12.0, 8.0), 40, 0.1)
    xmin, ymin, xmax, ymax = s.bounds
    rng = np.random.default_rng(9)
    extra = []
    for k in range(24):  # squares centred on the edges, corners included
        x = float(rng.choice([xmin, xmax, rng.uniform(xmin, xmax)]))
        y = float(rng.choice([ymin, ymax])) if x not in (xmin, xmax) else float(rng.uniform(ymin, ymax))
        h = float(rng.uniform(0.2, 1.5))
        extra.append(Obstacle(f"edge-{k}", "grass" if k % 2 else "bush",
                              ((x - h, y - h), (x + h, y - h), (x + h, y + h), (x - h, y + h))))
    y0 = (ymin + ymax) / 2
    extra.append(Obstacle("strip", "bush", ((xmin - 1, y0), (xmax + 1, y0), (xmax + 1, y0 + 0.3), (xmin - 1, y0 + 0.3))))
    extra.append(Obstacle("outside", "grass", ((xmax + 5, ymax + 5), (xmax + 6, ymax + 5), (xmax + 6, ymax + 6))))
    s = dc.replace(s, obstacles=s.obstacles + tuple(extra))
    layer = walls_layer(s, 0.25, 0.0)
    base = brute_force_static(layer, s)
    cells = obstacle_cells([o.polygon for o in s.obstacles], s.grid_shape, s.resolution, s.origin, s.footprint_radius)
    ncols = s.grid_shape[1]
    assert any(c.size and (c % ncols == ncols - 1).any() and (c % ncols == 0).any() for c in cells)  # reach
    assert cells[-1].size == 0
    costs = rng.uniform(0, 254, len(s.obstacles))
    cm = costmap_for(s, costs, layer)
    record = cm.field.change_cursor()
    for step in range(40):
        before = cm.field.costs.copy()
        new = costs.copy()
        pick = rng.choice(len(costs), int(rng.integers(1, len(costs))), replace=False)
        # equal costs are common (whole types redrawn to one value, solids at 254)
        new[pick] = rng.choice([0.0, 40.0, 40.0, 254.0, float(rng.uniform(0, 254))], pick.size)
        hint = None if step % 3 == 0 else np.concatenate([pick, pick[: pick.size // 2]])  # repeats allowed
        ch = cm.update(new, hint)
        costs = new
        want = np.maximum(base, brute_force_costmap(s, costs))
        np.testing.assert_array_equal(cm.field.costs, want)
        np.testing.assert_array_equal(cm.field.multipliers, time_multiplier(want))
        flat = np.flatnonzero(before != want)
        np.testing.assert_array_equal(ch.flat, flat)
        assert len(ch) == flat.size and not ch.flat.flags.writeable
        rows, cols = ch
        assert rows.dtype == cols.dtype == np.int64
        np.testing.assert_array_equal(rows * ncols + cols, flat)
        cr, cc = record.read()
        np.testing.assert_array_equal(cr * ncols + cc, flat)
    assert len(cm.update(costs, [])) == 0 and len(cm.update(costs)) == 0


def test_obstacles_off_the_grid_or_none_at_all():
    """A costmap whose obstacles all lie off the grid (no cells), or that has none, builds and
    updates to nothing."""
    import dataclasses as dc

    from vegplan.scenario import Obstacle

    s = load_scenario("boxed_in")
    xmax, ymax = s.bounds[2], s.bounds[3]
    off = dc.replace(s, obstacles=(Obstacle("far", s.obstacles[0].type, ((xmax + 5, ymax + 5), (xmax + 6, ymax + 5),
                                                                          (xmax + 6, ymax + 6))),))
    cm = costmap_for(off, [10.0])
    assert cm.cells[0].size == 0 and not cm.field.costs.any()
    assert len(cm.update([20.0])) == 0 and cm.field.version == 0
    none = dc.replace(s, obstacles=())
    cm = costmap_for(none, [])
    assert len(cm.update([])) == 0 and not cm.field.costs.any()


def test_nearest_free_and_lethal_near_are_costmap_queries():
    """The queries the mission asks of its costmap: the passable cell nearest to a point (a cell
    centre), and the obstacles planned lethal near one (by their polygons, increasing)."""
    import dataclasses

    from vegplan.scenario import Obstacle

    s = load_scenario("field")
    sq = lambda i, x, y, h: Obstacle(i, "tree", ((x - h, y - h), (x + h, y - h), (x + h, y + h), (x - h, y + h)))  # noqa: E731
    s = dataclasses.replace(s, obstacles=(sq("a", 10.0, 10.0, 0.5), sq("b", 12.0, 10.0, 0.5), sq("c", 20.0, 10.0, 0.5)))
    cm = costmap_for(s, np.array([254.0, 254.0, 100.0]))
    f = cm.field
    got = cm.nearest_free(10.0, 10.0)
    assert got is not None and not f.is_lethal(*f.world_to_cell(*got))
    r, c = f.world_to_cell(*got)
    assert np.allclose(f.cell_centers(np.array([r]), np.array([c]))[0], got)  # a cell centre
    # nearest: no passable cell centre is closer
    rr, cc = np.nonzero(f.costs < 254.0)
    pts = f.cell_centers(rr, cc)
    assert np.hypot(got[0] - 10.0, got[1] - 10.0) == pytest.approx(np.hypot(pts[:, 0] - 10.0, pts[:, 1] - 10.0).min())
    assert cm.nearest_free(10.0, 10.0, reach_m=0.1) is None  # nothing passable so near
    on_open = cm.nearest_free(5.1, 5.1)  # open ground: the point's own cell
    assert on_open == pytest.approx((5.1, 5.1))
    assert cm.lethal_near(11.0, 10.0, 0.6) == [0, 1]
    assert cm.lethal_near(11.0, 10.0, 0.4) == []
    assert cm.lethal_near(20.0, 10.0, 5.0) == []  # obstacle c is planned at 100, not lethal
    cm.update(np.array([254.0, 254.0, 254.0]))
    assert cm.lethal_near(20.0, 10.0, 5.0) == [2]
    assert costmap_for(s, np.zeros(3)).lethal_near(11.0, 10.0, 5.0) == []
