"""The contract every learner is held to, vegplan's own and third parties' alike (as
:mod:`vegplan.plugins.testing` is for planners and :mod:`vegplan.sim.testing` for simulators).

Each check takes a learner name (a registered learner) and raises ``AssertionError`` with a
message when the learner breaks the contract. They run whole missions on the kinematic simulator
(a few seconds in all)::

    import pytest
    from vegplan.learners.testing import LEARNER_CHECKS

    @pytest.mark.parametrize("check", sorted(LEARNER_CHECKS))
    def test_learner_contract(check):
        LEARNER_CHECKS[check]("my-learner")
"""

from __future__ import annotations

import pickle
from typing import Callable

import numpy as np

from ..beliefs import Belief, BeliefDB
from ..costs import LETHAL
from ..generate import generate_scenario
from ..mission import MissionConfig, run_mission
from . import make_learner
from ..scenario import Scenario
from .base import PointEvidence

__all__ = ["LEARNER_CHECKS", "check_learner", "check_beliefs_move_towards_the_truth", "check_a_solid_stays_lethal",
           "check_same_seed_same_mission", "check_beliefs_write_back", "check_consider_keeps_solids_lethal"]


def _world(prior: str = "swapped") -> Scenario:
    return generate_scenario(11, size_m=(30.0, 20.0), density=9.0, priors=prior, belts=2)


def check_beliefs_move_towards_the_truth(name: str) -> None:
    """Over a mission on a field with grass and bush priors swapped, every type measured (passable)
    ends closer to its true mean cost than its prior was."""
    sc = _world("swapped")
    r = run_mission(MissionConfig(sc, simulator="kinematic", learner=name, seed=3))
    counted = {t: sum(m["type"] == t and not m["blocked"] for m in r.measurements) for t in sc.types}
    moved = [t for t, n in counted.items() if n >= 1]
    assert moved, f"learner {name!r}: no type was measured on the test field ({counted})"
    for t in moved:
        prior, truth = sc.types[t].prior_mean, r.true_costs[t]
        assert abs(r.beliefs[t].mean - truth) < abs(prior - truth), \
            f"learner {name!r}: {t} believed {r.beliefs[t].mean:.1f} after {counted[t]} measurements; " \
            f"prior {prior:.1f}, true {truth:.1f}"


def check_a_solid_stays_lethal(name: str) -> None:
    """An instance measured blocked is planned lethal from then on, and no measurement of another
    type changes that."""
    lrn = make_learner(name)
    beliefs = BeliefDB({"grass": Belief(20.0, 15.0), "rock": Belief(200.0, 30.0)})
    types = ("grass", "rock", "grass", "rock")
    rng = np.random.default_rng(0)
    s = lrn.start(beliefs, types, rng)
    s, changed, _ = lrn.observe(s, PointEvidence(1, LETHAL, 5.0, blocked=True), rng)
    assert lrn.planned_costs(s)[1] >= LETHAL, f"learner {name!r}: an instance measured solid is not lethal"
    assert 1 in list(changed), f"learner {name!r}: the instance measured solid is not reported as changed"
    s, _, _ = lrn.observe(s, PointEvidence(0, 25.0, 5.0), rng)
    assert lrn.planned_costs(s)[1] >= LETHAL, f"learner {name!r}: a solid became passable after another measurement"
    assert np.all((lrn.planned_costs(s) >= 0) & (lrn.planned_costs(s) <= LETHAL))


def check_same_seed_same_mission(name: str) -> None:
    """Two missions with one seed are the same mission; the state pickles (bench workers)."""
    sc = _world("pessimistic")
    a = run_mission(MissionConfig(sc, simulator="kinematic", learner=name, seed=5))
    b = run_mission(MissionConfig(sc, simulator="kinematic", learner=name, seed=5))
    assert a.time_driven_s == b.time_driven_s and a.measurements == b.measurements and a.beliefs == b.beliefs, \
        f"learner {name!r}: one seed gave two missions"
    lrn = make_learner(name)
    s = lrn.start(sc.prior_beliefs(), sc.obstacle_types(), np.random.default_rng(0))
    back = pickle.loads(pickle.dumps(s))
    assert np.array_equal(lrn.planned_costs(back), lrn.planned_costs(s)), f"learner {name!r}: state does not pickle"


def check_beliefs_write_back(name: str) -> None:
    """``beliefs(state)`` covers every type it started with, and a second mission can start from it."""
    sc = _world("random")
    r = run_mission(MissionConfig(sc, simulator="kinematic", learner=name, seed=1))
    assert set(sc.types) <= set(r.beliefs), f"learner {name!r}: beliefs lack types {set(sc.types) - set(r.beliefs)}"
    again = run_mission(MissionConfig(sc, simulator="kinematic", learner=name, seed=2, beliefs=r.beliefs))
    assert again.end.value in ("goal", "no_path", "stuck", "time_limit")


def check_consider_keeps_solids_lethal(name: str) -> None:
    """A learner with the optional ``consider(state, route_cost)``: however much a route probe
    says trying would gain, an instance measured solid and a type believed solid stay lethal,
    planned costs stay in [0, 254], and the same probe gives the same state (a learner without
    ``consider`` passes)."""
    lrn = make_learner(name)
    consider = getattr(lrn, "consider", None)
    if consider is None:
        return
    beliefs = BeliefDB({"grass": Belief(230.0, 15.0), "rock": Belief(200.0, 30.0), "tree": Belief(250.0, 6.0)})
    types = ("grass", "rock", "grass", "rock", "tree")
    rng = np.random.default_rng(0)
    s = lrn.start(beliefs, types, rng)
    s, _, _ = lrn.observe(s, PointEvidence(1, LETHAL, 5.0, blocked=True), rng)
    calls: list[np.ndarray] = []

    def eager(costs: np.ndarray) -> float:  # every cost cut is a shorter route
        calls.append(np.array(costs, dtype=float))
        assert costs.shape == (len(types),), f"learner {name!r}: a route probe got {costs.shape} costs"
        return float(np.sum(costs)) + 1.0

    a = consider(s, eager)
    b = consider(s, eager)
    for costs in [lrn.planned_costs(a)] + calls:
        assert costs[1] >= LETHAL and costs[3] >= LETHAL and costs[4] >= LETHAL, \
            f"learner {name!r}: consider planned a solid passable (costs {list(costs)})"
        assert np.all((costs >= 0) & (costs <= LETHAL)), f"learner {name!r}: consider planned costs out of [0, 254]"
    assert np.array_equal(lrn.planned_costs(a), lrn.planned_costs(b)), \
        f"learner {name!r}: the same route probe gave two states"


LEARNER_CHECKS: dict[str, Callable[[str], None]] = {
    "beliefs_move_towards_the_truth": check_beliefs_move_towards_the_truth,
    "a_solid_stays_lethal": check_a_solid_stays_lethal,
    "same_seed_same_mission": check_same_seed_same_mission,
    "beliefs_write_back": check_beliefs_write_back,
    "consider_keeps_solids_lethal": check_consider_keeps_solids_lethal,
}
"""The learner contract: check name -> function of a learner name."""


def check_learner(name: str) -> None:
    """Run every check of :data:`LEARNER_CHECKS` on learner ``name``; raises ``AssertionError``
    naming the failed check."""
    for check_name, check in LEARNER_CHECKS.items():
        try:
            check(name)
        except AssertionError as e:
            raise AssertionError(f"learner contract check {check_name!r} failed: {e}") from e
