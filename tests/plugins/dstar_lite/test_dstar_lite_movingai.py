"""MovingAI benchmark maps: the optimal lengths listed in the .scen files."""

import pytest

from grid_cases import check_movingai
from vegplan.plugins.dstar_lite.planner import DStarLitePlanner


@pytest.mark.parametrize("name, tol, limit", [("arena", 1e-4, None), ("maze512-32-9", 1e-6, 500)])
def test_movingai_optimal_lengths(name, tol, limit):
    check_movingai(DStarLitePlanner(), name, tol, limit)  # one planner for all queries
