"""The contract every learner is held to, vegplan's own and third parties' alike (as
:mod:`vegplan.plugins.testing` is for planners and :mod:`vegplan.sim.testing` for simulators).

Each check takes a learner name (a registered learner) and raises ``AssertionError`` with a
message when the learner breaks the contract. They drive the learner itself, as Gymnasium's
``check_env`` steps an environment: a stream of evidence in, planned costs and beliefs out, in
milliseconds and without a mission (a learner in whole missions is tested by vegplan's own tests,
``tests/learners/test_learner_missions.py``, on every registered learner)::

    import pytest
    from vegplan.learners.testing import LEARNER_CHECKS

    @pytest.mark.parametrize("check", sorted(LEARNER_CHECKS))
    def test_learner_contract(check):
        LEARNER_CHECKS[check]("my-learner")
"""

from __future__ import annotations

import json
import pickle
from typing import Callable

import numpy as np

from ..beliefs import Belief, BeliefDB
from ..costs import LETHAL
from . import make_learner
from .base import PointEvidence

__all__ = ["LEARNER_CHECKS", "check_learner", "check_beliefs_move_towards_the_truth", "check_a_solid_stays_lethal",
           "check_same_seed_same_state", "check_beliefs_write_back", "check_consider_keeps_solids_lethal"]


def _evidence_stream() -> tuple[BeliefDB, tuple[str, ...], list[PointEvidence], dict[str, float]]:
    """Priors, the instances' types, a stream of measurements and the true cost of each type:
    grass believed cheaper and bush costlier than they are, both measured twice."""
    beliefs = BeliefDB({"grass": Belief(20.0, 15.0), "bush": Belief(150.0, 30.0)})
    types = ("grass", "bush", "grass", "bush", "grass")
    truth = {"grass": 60.0, "bush": 95.0}
    stream = [PointEvidence(0, 58.0, 5.0), PointEvidence(1, 97.0, 8.0), PointEvidence(2, 62.0, 5.0),
              PointEvidence(3, 93.0, 8.0)]
    return beliefs, types, stream, truth


def _drive(name: str, seed: int) -> list[tuple[np.ndarray, dict[str, tuple[float, float]]]]:
    """The planned costs and beliefs after each measurement of :func:`_evidence_stream`."""
    lrn = make_learner(name)
    beliefs, types, stream, _ = _evidence_stream()
    rng = np.random.default_rng(seed)
    s = lrn.start(beliefs, types, rng)
    out = []
    for ev in stream:
        s, _, _ = lrn.observe(s, ev, rng)
        out.append((np.array(lrn.planned_costs(s), dtype=float),
                    {t: (b.mean, b.std) for t, b in lrn.beliefs(s).items()}))
    return out


def check_beliefs_move_towards_the_truth(name: str) -> None:
    """Measurements of grass believed too cheap and of bush believed too costly move each type's
    belief towards its measured cost: every type ends closer to its true cost than its prior was."""
    beliefs, _, _, truth = _evidence_stream()
    final = _drive(name, 3)[-1][1]
    for t, true_cost in truth.items():
        prior = beliefs[t].mean
        assert abs(final[t][0] - true_cost) < abs(prior - true_cost), \
            f"learner {name!r}: {t} believed {final[t][0]:.1f} after two measurements near {true_cost:.0f}; " \
            f"prior {prior:.1f}"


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


def check_same_seed_same_state(name: str) -> None:
    """One seed and one stream of evidence give the same planned costs and beliefs after every
    measurement; the state pickles (bench workers carry it)."""
    a, b = _drive(name, 5), _drive(name, 5)
    for k, ((ca, ba), (cb, bb)) in enumerate(zip(a, b)):
        assert np.array_equal(ca, cb) and ba == bb, f"learner {name!r}: one seed gave two states at measurement {k}"
    lrn = make_learner(name)
    beliefs, types, stream, _ = _evidence_stream()
    rng = np.random.default_rng(0)
    s, _, _ = lrn.observe(lrn.start(beliefs, types, rng), stream[0], rng)
    back = pickle.loads(pickle.dumps(s))
    assert np.array_equal(lrn.planned_costs(back), lrn.planned_costs(s)), f"learner {name!r}: state does not pickle"


def check_beliefs_write_back(name: str) -> None:
    """``beliefs(state)`` covers every type it started with, survives the belief file's JSON, and
    a new start from it plans costs in [0, 254] for every instance."""
    lrn = make_learner(name)
    beliefs, types, stream, _ = _evidence_stream()
    rng = np.random.default_rng(1)
    s = lrn.start(beliefs, types, rng)
    for ev in stream:
        s, _, _ = lrn.observe(s, ev, rng)
    learnt = lrn.beliefs(s)
    assert set(beliefs) <= set(learnt), f"learner {name!r}: beliefs lack types {set(beliefs) - set(learnt)}"
    back = BeliefDB.from_json(json.loads(json.dumps(learnt.to_json())))
    again = lrn.planned_costs(lrn.start(back, types, np.random.default_rng(2)))
    assert len(again) == len(types) and np.all((again >= 0) & (again <= LETHAL)), \
        f"learner {name!r}: a start from the written-back beliefs planned {list(again)}"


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
    "same_seed_same_state": check_same_seed_same_state,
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
