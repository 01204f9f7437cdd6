"""Every registered learner in whole missions on the kinematic simulator: its beliefs move towards
the truth, one seed gives one mission, and a second mission starts from the first's beliefs.
(The shipped contract, :mod:`vegplan.learners.testing`, drives a learner without a mission.)"""

from __future__ import annotations

import pytest

from vegplan.generate import generate_scenario
from vegplan.mission import MissionConfig, run_mission
from vegplan.registry import get_registry
from vegplan.scenario import Scenario

LEARNERS = get_registry().learner_names()


def _world(prior: str) -> Scenario:
    return generate_scenario(11, size_m=(30.0, 20.0), density=9.0, priors=prior, belts=2)


@pytest.mark.parametrize("name", LEARNERS)
def test_beliefs_move_towards_the_truth_in_a_mission(name):
    """On a field with grass and bush priors swapped, every type measured (passable) ends closer
    to its true mean cost than its prior was."""
    sc = _world("swapped")
    r = run_mission(MissionConfig(sc, simulator="kinematic", learner=name, seed=3))
    counted = {t: sum(m["type"] == t and not m["blocked"] for m in r.measurements) for t in sc.types}
    moved = [t for t, n in counted.items() if n >= 1]
    assert moved, f"learner {name!r}: no type was measured on the test field ({counted})"
    for t in moved:
        prior, truth = sc.types[t].prior_mean, r.true_costs[t]
        assert abs(r.beliefs[t].mean - truth) < abs(prior - truth), (name, t, r.beliefs[t], prior, truth)


@pytest.mark.parametrize("name", LEARNERS)
def test_one_seed_one_mission(name):
    sc = _world("pessimistic")
    a = run_mission(MissionConfig(sc, simulator="kinematic", learner=name, seed=5))
    b = run_mission(MissionConfig(sc, simulator="kinematic", learner=name, seed=5))
    assert a.time_driven_s == b.time_driven_s and a.measurements == b.measurements and a.beliefs == b.beliefs


@pytest.mark.parametrize("name", LEARNERS)
def test_a_second_mission_starts_from_the_first_ones_beliefs(name):
    sc = _world("random")
    r = run_mission(MissionConfig(sc, simulator="kinematic", learner=name, seed=1))
    assert set(sc.types) <= set(r.beliefs), set(sc.types) - set(r.beliefs)
    again = run_mission(MissionConfig(sc, simulator="kinematic", learner=name, seed=2, beliefs=r.beliefs))
    assert again.end.value in ("goal", "no_path", "stuck", "time_limit")
