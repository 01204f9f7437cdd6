import dataclasses

import numpy as np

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
    assert cm.update(costs)[0].size == 0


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
