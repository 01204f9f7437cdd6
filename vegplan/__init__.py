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

import importlib
import logging
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .beliefs import Belief, BeliefDB, InstanceCosts, bayes_update
    from .costmap import ScenarioCostmap, costmap_for
    from .costs import FREE, LETHAL, GridCostField, time_multiplier
    from .errors import (BeliefFileError, PlannerOptionError, PluginError, PluginOptionError, ScenarioError,
                         UnknownPlannerError, UnknownPluginError, VegplanError)
    from .hookspecs import hookimpl
    from .learners import make_learner
    from .learners.base import Learner
    from .plugins import make_planner
    from .plugins.planner import Planner
    from .registry import get_registry
    from .scenario import Obstacle, ObstacleType, Scenario, builtin_scenarios, load_scenario
    from .sim import make_simulator
    from .sim.base import Simulator
    from .specs import LearnerSpec, PlannerSpec, SimulatorSpec
    from .types import PlanResult, PlanStatus, Pose

# Every public name loads its module on first use: `import vegplan` (and `vegplan.cli`, which the
# `vegplan` command imports before it can catch Ctrl-C) stays cheap, and the costmap's compiled
# kernels load only with the costmap.
_WHERE = {
    **dict.fromkeys(("Belief", "BeliefDB", "InstanceCosts", "bayes_update"), "beliefs"),
    **dict.fromkeys(("ScenarioCostmap", "costmap_for"), "costmap"),
    **dict.fromkeys(("FREE", "LETHAL", "GridCostField", "time_multiplier"), "costs"),
    **dict.fromkeys(("BeliefFileError", "PlannerOptionError", "PluginError", "PluginOptionError", "ScenarioError",
                     "UnknownPlannerError", "UnknownPluginError", "VegplanError"), "errors"),
    "hookimpl": "hookspecs", "Planner": "plugins.planner", "make_planner": "plugins",
    "Simulator": "sim.base", "make_simulator": "sim", "Learner": "learners.base", "make_learner": "learners",
    "get_registry": "registry",
    **dict.fromkeys(("Obstacle", "ObstacleType", "Scenario", "builtin_scenarios", "load_scenario"), "scenario"),
    **dict.fromkeys(("LearnerSpec", "PlannerSpec", "SimulatorSpec"), "specs"),
    **dict.fromkeys(("PlanResult", "PlanStatus", "Pose"), "types"),
}

__version__ = "0.1.0"

# A library prints nothing: without this, Python's last-resort handler would show warnings on
# stderr when the application configured no logging.
logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = [
    "Belief", "BeliefDB", "InstanceCosts", "bayes_update",
    "ScenarioCostmap", "costmap_for",
    "FREE", "LETHAL", "GridCostField", "time_multiplier",
    "BeliefFileError", "PlannerOptionError", "PluginError", "PluginOptionError", "ScenarioError",
    "UnknownPlannerError", "UnknownPluginError", "VegplanError",
    "hookimpl", "Planner", "Simulator", "Learner", "get_registry", "make_planner", "make_simulator", "make_learner",
    "Obstacle", "ObstacleType", "Scenario", "builtin_scenarios", "load_scenario",
    "LearnerSpec", "PlannerSpec", "SimulatorSpec", "PlanResult", "PlanStatus", "Pose",
]


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
        globals()[name] = value  # once loaded, an ordinary attribute
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_WHERE))
