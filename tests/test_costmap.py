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
