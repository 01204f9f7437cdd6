"""Shared inputs and independent references for the grid planners' tests."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from vegplan.costs import LETHAL, GridCostField

MOVINGAI = Path(__file__).parent / "data" / "movingai"


def random_grid(seed: int, shape=(40, 50), lethal=0.2, res=0.5) -> GridCostField:
    rng = np.random.default_rng(seed)
    c = rng.uniform(0, 250, shape)
    c[rng.random(shape) < lethal] = LETHAL
    return GridCostField(c, res, (rng.uniform(-5, 5), rng.uniform(-5, 5)))


def scipy_costs(field: GridCostField, source: tuple[int, int]) -> np.ndarray:
    """Cost from ``source`` to every cell, by scipy's C Dijkstra over an explicitly built graph
    (edge weights written here from the DESIGN formula, not by vegplan's code)."""
    costs = field.costs
    nr, nc = costs.shape
    m = np.where(costs >= LETHAL, np.inf, LETHAL / (LETHAL - np.minimum(costs, LETHAL - 1e-12)))
    rows, cols, w = [], [], []
    idx = np.arange(nr * nc).reshape(nr, nc)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if dr == dc == 0:
                continue
            r0, r1 = max(0, -dr), nr - max(0, dr)
            c0, c1 = max(0, -dc), nc - max(0, dc)
            a = m[r0:r1, c0:c1]
            b = m[r0 + dr:r1 + dr, c0 + dc:c1 + dc]
            ok = np.isfinite(a) & np.isfinite(b)
            step = 1.0
            if dr and dc:
                ok &= np.isfinite(m[r0:r1, c0 + dc:c1 + dc]) & np.isfinite(m[r0 + dr:r1 + dr, c0:c1])
                step = math.sqrt(2.0)
            rows.append(idx[r0:r1, c0:c1][ok])
            cols.append(idx[r0 + dr:r1 + dr, c0 + dc:c1 + dc][ok])
            w.append((step * field.resolution * (a + b) / 2.0)[ok])
    g = coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))), shape=(nr * nc, nr * nc)).tocsr()
    return dijkstra(g, indices=source[0] * nc + source[1]).reshape(nr, nc)
