"""The learner contract on every registered learner, and campaigns converging."""

from __future__ import annotations

import pytest

from vegplan.generate import generate_site
from vegplan.learners.testing import LEARNER_CHECKS
from vegplan.registry import get_registry


@pytest.mark.parametrize("learner", get_registry().learner_names())
@pytest.mark.parametrize("check", sorted(LEARNER_CHECKS))
def test_learner_contract(check, learner):
    LEARNER_CHECKS[check](learner)


def test_a_campaigns_beliefs_converge_and_its_fourth_mission_is_no_slower_than_its_first():
    """Ten pessimistic sites (grass and bush believed near-lethal), four fields each: with the
    beliefs carried, explore's grass belief ends far nearer the truth than the prior, and the
    fourth missions (and missions 2 to 4) take no longer in all than the same fields driven as
    first missions. A sum over ten sites: with the value of information a first mission on a
    pessimistic field is often near the oracle's already, and one site's fourth mission scatters
    by as much as carrying the beliefs gains."""
    from vegplan.mission import MissionConfig, run_mission

    carried = fresh = carried4 = fresh4 = 0.0
    for site in range(2, 12):
        fields = generate_site(site, 4, size_m=(40.0, 30.0), density=9.0, priors="pessimistic", belts=3)
        beliefs = None
        for k, sc in enumerate(fields):
            rep = run_mission(MissionConfig(sc, simulator="kinematic", learner="explore", beliefs=beliefs))
            beliefs = rep.beliefs
            if k:
                first = run_mission(MissionConfig(sc, simulator="kinematic", learner="explore")).time_driven_s
                carried, fresh = carried + rep.time_driven_s, fresh + first
        carried4, fresh4 = carried4 + rep.time_driven_s, fresh4 + first
        prior, truth = fields[0].types["grass"].prior_mean, rep.true_costs["grass"]
        assert abs(beliefs["grass"].mean - truth) < 0.25 * abs(prior - truth), (site, beliefs["grass"], truth)
    assert carried4 <= fresh4, (carried4, fresh4)
    assert carried <= fresh, (carried, fresh)
