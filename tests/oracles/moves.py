"""The 8-neighbour moves of the grid planners in numpy: the oracle of ``_gridkernels.move``.

Every move of every cell at once, from padded shifts of the multiplier grid: ``step * res *
(m(a) + m(b)) / 2``, refused (``inf``) off the grid, onto a lethal cell, or for a diagonal with a
lethal side cell (no corner cutting).
"""

from __future__ import annotations

import math

import numpy as np

# (dr, dc) of the moves, in the order of vegplan.plugins._gridkernels.MOVE_DR / MOVE_DC
MOVES = ((-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1))


def move_costs(m: np.ndarray, res: float) -> np.ndarray:
    """``(8, rows, cols)``: the cost of each move out of each passable cell (``inf`` where it is
    refused, and for every move out of a lethal cell)."""
    rows, cols = m.shape
    pad = np.full((rows + 2, cols + 2), math.inf)
    pad[1:-1, 1:-1] = m

    def at(dr: int, dc: int) -> np.ndarray:
        return pad[1 + dr:1 + dr + rows, 1 + dc:1 + dc + cols]

    out = np.full((8, rows, cols), math.inf)
    for k, (dr, dc) in enumerate(MOVES):
        target = at(dr, dc)
        ok = np.isfinite(m) & np.isfinite(target)
        step = 1.0
        if dr and dc:
            ok &= np.isfinite(at(dr, 0)) & np.isfinite(at(0, dc))
            step = math.sqrt(2.0)
        with np.errstate(invalid="ignore"):
            out[k] = np.where(ok, step * (0.5 * res) * (m + target), math.inf)
    return out
