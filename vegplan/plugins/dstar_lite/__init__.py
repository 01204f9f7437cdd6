"""Grid D* Lite plugin: incremental replanning after cost changes and start moves."""

from __future__ import annotations

from vegplan.hookspecs import hookimpl
from vegplan.plugins.astar import HEURISTIC_WEIGHT
from vegplan.specs import Option, PlannerSpec

OPTIONS = (
    HEURISTIC_WEIGHT,
    Option("restart_fraction", "float", "auto", "search afresh instead of repairing when more than this fraction "
           "of the cells changed ('auto': measured)", low=0.0, high=1.0, also=("auto",), optional=True),
    Option("settle_all", "bool", None, "the old name of settle: true is settle=eager, false settle=none",
           optional=True),
    Option("settle", "str", None, "how much of the first search is settled: lazy (default), eager, none, or "
           "driving (lazy, then settled between plans as the robot drives)",
           choices=("lazy", "eager", "none", "driving"), fold_case=True, optional=True),
)
"""The option table of ``dstar_lite``."""


@hookimpl
def vegplan_planners():
    return [PlannerSpec(
        name="dstar_lite",
        factory="vegplan.plugins.dstar_lite.planner:DStarLitePlanner",
        summary="grid D* Lite (Koenig & Likhachev 2002, optimised): repairs its search after cost changes",
        capabilities=("grid", "optimal", "incremental"),
        option_table=OPTIONS,
    )]
