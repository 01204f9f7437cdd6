"""OMPL cost-aware RRT* plugin (RRT*, Informed RRT*, SORRT*, BIT*) on vegplan's shared cost model."""

from __future__ import annotations

from vegplan.hookspecs import hookimpl
from vegplan.specs import PlannerSpec


@hookimpl
def vegplan_planners():
    return [PlannerSpec(
        name="ompl_rrtstar",
        factory="vegplan.plugins.ompl_rrtstar.planner:OMPLRRTStarPlanner",
        summary="OMPL RRT* / Informed RRT* / SORRT* / BIT* in SE2 (Husky footprint) or R^2, minimising the "
                "line integral of the time multiplier",
        capabilities=("anytime", "se2", "seeded"),
    )]
