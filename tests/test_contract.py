"""The shared contract suite, on every registered planner (one test per planner and check)."""

import pytest

from vegplan.registry import get_registry
from vegplan.plugins.testing import CONTRACT_CHECKS, planner_factory

PLANNERS = get_registry().planner_names()
CONTRACT_OPTIONS = {"ompl_rrtstar": {"time_limit": 10.0, "iterations": 300, "seed": 1}}


@pytest.mark.parametrize("check", sorted(CONTRACT_CHECKS))
@pytest.mark.parametrize("name", PLANNERS)
def test_contract(name, check):
    CONTRACT_CHECKS[check](planner_factory(name, **CONTRACT_OPTIONS.get(name, {})))


def test_reference_dijkstra_passes_the_contract():
    """The suite itself is exercised even before any planner is installed."""
    from reference_dijkstra import ReferenceDijkstra
    from vegplan.plugins.testing import check_planner

    check_planner(ReferenceDijkstra, capabilities=("grid", "optimal"))


def test_contract_suite_catches_a_wrong_cost():
    from reference_dijkstra import ReferenceDijkstra
    from vegplan.plugins.testing import check_planner
    from vegplan.types import PlanResult

    class Liar(ReferenceDijkstra):
        def plan(self, field, start, goal):
            r = super().plan(field, start, goal)
            return PlanResult(r.status, r.path, r.cost * 0.9, r.length, r.expansions, r.time_s) if r.ok else r

    with pytest.raises(AssertionError, match="reported cost"):
        check_planner(Liar, capabilities=("grid", "optimal"))
