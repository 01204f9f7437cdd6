"""The library's value checks at its edges: poses, cost-field index lists and costmap updates refuse
what is not a finite number or a valid index (generated input), with one-line ValueErrors.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vegplan.beliefs import InstanceCosts

from ..hostile import COUNTS, examples, hostile_scalar, hostile_value


@examples(150)
@given(st.one_of(hostile_value, st.lists(hostile_scalar, min_size=2, max_size=3), st.sampled_from(["12", b"12"])))
def test_as_pose_accepts_only_two_or_three_finite_numbers(value):
    from vegplan.types import as_pose

    COUNTS["poses generated"] += 1
    try:
        p = as_pose(value)
    except ValueError as e:
        COUNTS["poses refused cleanly"] += 1
        assert "\n" not in str(e)
        return
    assert not isinstance(value, (str, bytes)) and len(value) in (2, 3)
    assert all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    assert all(math.isfinite(v) for v in (p.x, p.y, p.yaw))


@examples(150)
@given(st.one_of(st.lists(st.one_of(st.integers(-2**70, 2**70), st.integers(-1, 5), st.floats(-10, 10)),
                          min_size=1, max_size=4),
                 st.lists(st.booleans(), min_size=1, max_size=3)))
def test_set_costs_refuses_float_and_out_of_range_indices(rows):
    from vegplan.costs import GridCostField

    COUNTS["set_costs index lists generated"] += 1
    f = GridCostField(np.zeros((4, 4)))
    valid = all(type(r) is int and 0 <= r < 4 for r in rows)
    try:
        f.set_costs(rows, [0] * len(rows), 10.0)
    except ValueError:
        COUNTS["set_costs index lists refused cleanly"] += 1
        assert not valid
        return
    assert valid
    assert all(f.costs[r, 0] == 10.0 for r in rows)


def test_costmap_update_refuses_negative_obstacle_indices():
    import vegplan

    s = vegplan.load_scenario("boxed_in")
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(0))
    cm = vegplan.costmap_for(s, state)
    with pytest.raises(ValueError):
        cm.update(state, changed=[-1])
