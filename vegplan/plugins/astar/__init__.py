"""Grid A* plugin: 8-connected, no corner cutting, octile heuristic times ``heuristic_weight``."""

from __future__ import annotations

from vegplan.hookspecs import hookimpl
from vegplan.specs import PlannerSpec


@hookimpl
def vegplan_planners():
    return [PlannerSpec(
        name="astar",
        factory="vegplan.plugins.astar.planner:AStarPlanner",
        summary="grid A*, 8-connected, octile heuristic (optimal at heuristic_weight=1)",
        capabilities=("grid", "optimal"),
    )]
