"""Grid A* plugin: 8-connected, no corner cutting, octile heuristic times ``heuristic_weight``."""

from __future__ import annotations

from vegplan.hookspecs import hookimpl
from vegplan.specs import MAX_HEURISTIC_WEIGHT, Option, PlannerSpec

HEURISTIC_WEIGHT = Option("heuristic_weight", "float", 1.0, "epsilon of f = g + epsilon h: 1 is optimal, more is "
                          "greedier (the cost within epsilon of the optimum)", low=1.0, high=MAX_HEURISTIC_WEIGHT)
"""The heuristic weight option both grid planners take."""

OPTIONS = (HEURISTIC_WEIGHT,)
"""The option table of ``astar``."""


@hookimpl
def vegplan_planners():
    return [PlannerSpec(
        name="astar",
        factory="vegplan.plugins.astar.planner:AStarPlanner",
        summary="grid A*, 8-connected, octile heuristic (optimal at heuristic_weight=1)",
        capabilities=("grid", "optimal"),
        option_table=OPTIONS,
    )]
