"""OMPL cost-aware RRT* plugin (RRT*, Informed RRT*, SORRT*, BIT*) on vegplan's shared cost model."""

from __future__ import annotations

from vegplan.hookspecs import hookimpl
from vegplan.specs import MAX_TIME_LIMIT_S, Option, PlannerSpec

ALGORITHMS = ("RRTstar", "InformedRRTstar", "SORRTstar", "BITstar")
"""The cost-aware OMPL planners this plugin drives (each tested in a mission)."""

MAX_ITERATIONS = 10**8
"""Most ``iterations`` one solve may be given (about an hour of RRT* here)."""

OPTIONS = (
    Option("time_limit", "float", None, "seconds of planning (default 1 without iterations, none with them)",
           low=0.0, low_open=True, high=MAX_TIME_LIMIT_S, optional=True),
    Option("iterations", "int", None, "stop after this many planner iterations (reproducible with seed)",
           low=1, high=MAX_ITERATIONS, optional=True),
    Option("range", "float", None, "longest motion added to the tree, m (default OMPL's)", low=0.0, low_open=True,
           high=1e6, optional=True),
    Option("goal_bias", "float", 0.05, "probability of sampling the goal", low=0.0, high=1.0),
    Option("goal_tolerance", "float", None, "distance within which the goal is reached, m (default half a cell; "
           "at most the field's diagonal, which plan() checks)", low=0.0, low_open=True, optional=True),
    Option("seed", "seed", None, "OMPL's random seed (default: OMPL seeds itself; vegplan run gives --seed)",
           optional=True),
    Option("simplify", "bool", False, "run OMPL's path simplifier, keeping its path only if cheaper"),
    Option("space", "str", "se2", "se2: oriented poses with the Husky footprint; r2: points", choices=("se2", "r2")),
    Option("algorithm", "str", "RRTstar", "the OMPL planner", choices=ALGORITHMS),
)
"""The option table of ``ompl_rrtstar``."""


@hookimpl
def vegplan_planners():
    return [PlannerSpec(
        name="ompl_rrtstar",
        factory="vegplan.plugins.ompl_rrtstar.planner:OMPLRRTStarPlanner",
        summary="OMPL RRT* / Informed RRT* / SORRT* / BIT* in SE2 (Husky footprint) or R^2, minimising the "
                "line integral of the time multiplier",
        capabilities=("anytime", "se2", "seeded"),
        option_table=OPTIONS,
    )]
