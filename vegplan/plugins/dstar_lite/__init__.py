"""Grid D* Lite plugin: incremental replanning after cost changes and start moves."""

from __future__ import annotations

from vegplan.hookspecs import hookimpl
from vegplan.specs import PlannerSpec


@hookimpl
def vegplan_planners():
    return [PlannerSpec(
        name="dstar_lite",
        factory="vegplan.plugins.dstar_lite.planner:DStarLitePlanner",
        summary="grid D* Lite (Koenig & Likhachev 2002, optimised): repairs its search after cost changes",
        capabilities=("grid", "optimal", "incremental"),
    )]
