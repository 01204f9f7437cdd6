"""MovingAI benchmark maps: the optimal lengths listed in the .scen files."""

import pytest

from grid_cases import MOVINGAI
from vegplan.movingai import read_map, read_scenarios
from vegplan.plugins.dstar_lite.planner import DStarLitePlanner


@pytest.mark.parametrize("name, tol, limit", [("arena", 1e-4, None), ("maze512-32-9", 1e-6, 500)])
def test_movingai_optimal_lengths(name, tol, limit):
    f = read_map(MOVINGAI / f"{name}.map")
    scen = read_scenarios(MOVINGAI / f"{name}.map.scen")
    if limit is not None:
        scen = scen[1::len(scen) // limit][:limit]
    planner = DStarLitePlanner()  # one planner: a new goal each query makes it start over
    bad = []
    for s in scen:
        r = planner.plan(f, f.cell_center(*s.start), f.cell_center(*s.goal))
        if not (r.ok and abs(r.cost - s.optimal) <= tol * max(1.0, s.optimal) + (5e-6 if name == "arena" else 0)):
            bad.append((s, r.status.value, r.cost))
    assert not bad, f"{len(bad)} of {len(scen)} differ, first: {bad[:3]}"
    assert len(scen) >= (160 if name == "arena" else 500)
