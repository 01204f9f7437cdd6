"""The learner contract on every registered learner, and campaigns converging."""

from __future__ import annotations

import pytest

from vegplan.generate import generate_site
from vegplan.mission.testing import LEARNER_CHECKS
from vegplan.registry import get_registry


@pytest.mark.parametrize("learner", get_registry().learner_names())
@pytest.mark.parametrize("check", sorted(LEARNER_CHECKS))
def test_learner_contract(check, learner):
    LEARNER_CHECKS[check](learner)


def test_a_campaigns_beliefs_converge_and_its_fourth_mission_is_no_slower_than_its_first():
    """A pessimistic site (grass and bush believed near-lethal): explore's fourth mission's regret is
    no worse than its first, and its grass belief ends within 15 units of the truth."""
    from vegplan.bench.campaign import run_campaign

    fields = generate_site(2, 4, size_m=(40.0, 30.0), density=9.0, priors="pessimistic", belts=3)
    rows = run_campaign(fields, ["explore"], seeds=1)
    regret = [r["regret"] for r in rows]
    assert len(regret) == 4 and regret[3] <= regret[0] + 1e-9
    from vegplan.mission import MissionConfig, run_mission

    beliefs = None
    for sc in fields:
        rep = run_mission(MissionConfig(sc, simulator="kinematic", learner="explore", beliefs=beliefs))
        beliefs = rep.beliefs
    assert abs(beliefs["grass"].mean - rep.true_costs["grass"]) < 15.0
