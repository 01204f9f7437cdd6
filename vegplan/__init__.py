"""vegplan: plan a ground robot's path through vegetation, learning obstacle costs as it goes.

Every obstacle is assumed traversable at an estimated cost (a Gaussian belief per obstacle
type, in Nav2 costmap units). When the robot drives into an obstacle, its proprioception
(commanded minus achieved speed) measures the true cost, the type's belief is updated by Bayesian
fusion, and the planner replans.

Examples
--------
>>> import numpy as np
>>> import vegplan
>>> scenario = vegplan.load_scenario("field")
>>> state = vegplan.InstanceCosts.draw(scenario.prior_beliefs(), scenario.obstacle_types(),
...                                    np.random.default_rng(0))
>>> costmap = vegplan.costmap_for(scenario, state)
>>> result = vegplan.make_planner("astar").plan(costmap.field, scenario.start, scenario.goal)
>>> result.status.value, round(result.cost, 2)
('exact', 35.41)
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

from .beliefs import Belief, BeliefDB, InstanceCosts, bayes_update
from .costs import FREE, LETHAL, GridCostField, time_multiplier
from .errors import (BeliefFileError, PlannerOptionError, PluginError, ScenarioError,
                     UnknownPlannerError, VegplanError)
from .hookspecs import hookimpl
from .planner import Planner
from .registry import get_registry, make_planner, make_simulator
from .scenario import Obstacle, ObstacleType, Scenario, builtin_scenarios, load_scenario
from .specs import PlannerSpec, SimulatorSpec
from .types import PlanResult, PlanStatus, Pose

if TYPE_CHECKING:
    from .costmap import ScenarioCostmap, costmap_for

__version__ = "0.1.0"

# A library prints nothing: without this, Python's last-resort handler would show warnings on
# stderr when the application configured no logging.
logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = [
    "Belief", "BeliefDB", "InstanceCosts", "bayes_update",
    "ScenarioCostmap", "costmap_for",
    "FREE", "LETHAL", "GridCostField", "time_multiplier",
    "BeliefFileError", "PlannerOptionError", "PluginError", "ScenarioError", "UnknownPlannerError",
    "VegplanError",
    "hookimpl", "Planner", "get_registry", "make_planner", "make_simulator",
    "Obstacle", "ObstacleType", "Scenario", "builtin_scenarios", "load_scenario",
    "PlannerSpec", "SimulatorSpec", "PlanResult", "PlanStatus", "Pose",
]


def __getattr__(name: str):
    # the costmap's kernels are compiled (numba): loaded on first use, not with the registry
    if name in ("ScenarioCostmap", "costmap_for"):
        from . import costmap

        return getattr(costmap, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
