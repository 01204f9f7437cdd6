"""Shared inputs and independent references for the grid planners' tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vegplan.costs import LETHAL, GridCostField
from vegplan.plugins.testing import reference_costs as scipy_costs  # noqa: F401  (the scipy oracle)

MOVINGAI = Path(__file__).parent / "data" / "movingai"


def random_grid(seed: int, shape=(40, 50), lethal=0.2, res=0.5) -> GridCostField:
    rng = np.random.default_rng(seed)
    c = rng.uniform(0, 250, shape)
    c[rng.random(shape) < lethal] = LETHAL
    return GridCostField(c, res, (rng.uniform(-5, 5), rng.uniform(-5, 5)))


def check_movingai(planner, name: str, tol: float, limit: int | None) -> None:
    """Every (or an evenly spread ``limit`` of the) queries of a MovingAI scenario file give the
    listed optimal length within ``tol`` (relative; the arena file rounds to 5 decimals)."""
    from vegplan.movingai import read_map, read_scenarios

    f = read_map(MOVINGAI / f"{name}.map")
    scen = read_scenarios(MOVINGAI / f"{name}.map.scen")
    if limit is not None:  # spread over all buckets, long paths included
        scen = scen[1::len(scen) // limit][:limit]
    rounding = 5e-6 if name == "arena" else 0.0
    bad = []
    for s in scen:
        r = planner.plan(f, f.cell_center(*s.start), f.cell_center(*s.goal))
        if not (r.ok and abs(r.cost - s.optimal) <= tol * max(1.0, s.optimal) + rounding):
            bad.append((s, r.status.value, r.cost))
    assert not bad, f"{len(bad)} of {len(scen)} differ, first: {bad[:3]}"
    assert len(scen) >= (160 if name == "arena" else 500)
