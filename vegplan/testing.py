"""Re-exports of :mod:`vegplan.plugins.testing`, the planner contract suite (this path keeps working)::

    from vegplan.testing import check_planner
"""

from __future__ import annotations

from .plugins.testing import (CONTRACT_CHECKS, CONTRACT_SEED, Factory, assert_valid_result, check_cost_matches_field,
                              check_deterministic, check_enclosed_goal, check_invalid_endpoints, check_open_ground,
                              check_planner, check_replan_after_change, check_start_is_goal, grid_graph,
                              planner_factory, random_field, reference_costs)

__all__ = ["check_planner", "planner_factory", "CONTRACT_CHECKS", "CONTRACT_SEED", "random_field",
           "assert_valid_result", "grid_graph", "reference_costs", "Factory", "check_open_ground",
           "check_enclosed_goal", "check_start_is_goal", "check_invalid_endpoints", "check_cost_matches_field",
           "check_deterministic", "check_replan_after_change"]
