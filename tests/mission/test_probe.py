"""The route probe a learner weighs its value of information with: built at the first question,
A*'s route cost on the obstacle costs asked about."""

import dataclasses
import math

import numpy as np
import pytest

from vegplan import costmap_for, load_scenario
from vegplan.mission.probe import PROBE_CELLS, RouteProbe
from vegplan.registry import make_planner
from vegplan.scenario import Obstacle


def test_the_probe_is_built_at_the_first_question_and_answers_as_astar():
    s = load_scenario("field")
    costs = np.full(len(s.obstacles), 20.0)
    probe = RouteProbe(s, costs)
    assert probe.costmap_s == probe.planner_s == 0.0  # nothing built until asked
    want = make_planner("astar").plan(costmap_for(s, costs).field, s.start.xy, s.goal.xy)
    assert s.grid_shape[0] * s.grid_shape[1] <= PROBE_CELLS  # on the scenario's own cells
    assert probe(costs) == pytest.approx(want.cost, rel=1e-12)
    assert probe.costmap_s > 0.0 and probe.planner_s > 0.0
    dear = costs * 10.0
    assert probe(dear) > probe(costs)  # the same probe, other costs


def test_without_a_route_the_probe_says_inf():
    s = load_scenario("field")
    (x0, y0, x1, y1) = s.bounds
    wall = Obstacle("wall", "tree", ((20.0, y0 - 1.0), (20.5, y0 - 1.0), (20.5, y1 + 1.0), (20.0, y1 + 1.0)))
    s = dataclasses.replace(s, obstacles=(wall,))
    assert RouteProbe(s, np.array([254.0]))(np.array([254.0])) == math.inf
    assert math.isfinite(RouteProbe(s, np.array([254.0]))(np.array([100.0])))
