"""The costmap of a scenario, kept in step with the belief state.

:func:`costmap_for` rasterises a scenario's obstacles once (each obstacle's cell set, see
:func:`vegplan.geometry.obstacle_cells`) and builds a :class:`~vegplan.costs.GridCostField` whose
cell cost is the maximum current cost over the obstacles covering that cell (0 where none does).
:meth:`ScenarioCostmap.update` then applies new instance costs and reports exactly the cells whose
cost changed; the field's change record carries the same cells to incremental planners.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .beliefs import InstanceCosts
from .costs import LETHAL, GridCostField
from .geometry.raster import obstacle_cells
from .scenario import Scenario

__all__ = ["ScenarioCostmap", "costmap_for"]


class ScenarioCostmap:
    """A scenario's grid costmap and the cell set of each obstacle.

    Parameters
    ----------
    scenario : Scenario
    obstacle_costs : array_like
        Current cost of every obstacle (costmap units), by index.

    Attributes
    ----------
    field : GridCostField
        The live field; planners read it, :meth:`update` writes it.
    cells : list of numpy.ndarray
        Flat cell indices of each obstacle.
    """

    def __init__(self, scenario: Scenario, obstacle_costs: Sequence[float] | np.ndarray) -> None:
        self.scenario = scenario
        shape = scenario.grid_shape
        self.cells = obstacle_cells([o.polygon for o in scenario.obstacles], shape, scenario.resolution,
                                    scenario.origin, scenario.footprint_radius)
        sizes = np.array([c.size for c in self.cells], dtype=np.int64)
        # (cell, obstacle) pairs sorted by cell, to recompute the max over a cell's obstacles
        self._pair_cell = np.concatenate(self.cells) if self.cells else np.empty(0, np.int64)
        self._pair_obs = np.repeat(np.arange(len(self.cells), dtype=np.int64), sizes)
        order = np.argsort(self._pair_cell, kind="stable")
        self._pair_cell, self._pair_obs = self._pair_cell[order], self._pair_obs[order]
        self._costs = self._check(obstacle_costs)
        flat = np.zeros(shape[0] * shape[1])
        if self._pair_cell.size:
            np.maximum.at(flat, self._pair_cell, self._costs[self._pair_obs])
        self.field = GridCostField(flat.reshape(shape), scenario.resolution, scenario.origin,
                                   [np.asarray(o.vertices) for o in scenario.obstacles], self._costs)

    def _check(self, costs: Sequence[float] | np.ndarray) -> np.ndarray:
        c = np.array(costs, dtype=float, copy=True).ravel()
        if c.shape != (len(self.cells),):
            raise ValueError(f"need one cost per obstacle ({len(self.cells)}), got {c.size}")
        if c.size and (not np.all(np.isfinite(c)) or c.min() < 0 or c.max() > LETHAL):
            raise ValueError("obstacle costs must be finite and in [0, 254] (costmap units)")
        return c

    @property
    def obstacle_costs(self) -> np.ndarray:
        """Current cost of each obstacle (read-only copy)."""
        return self._costs.copy()

    def update(self, obstacle_costs: Sequence[float] | np.ndarray | InstanceCosts,
               changed: Sequence[int] | np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Apply new obstacle costs and return the ``(rows, cols)`` of the cells that changed.

        Parameters
        ----------
        obstacle_costs : array_like or InstanceCosts
            The new cost of every obstacle.
        changed : array_like of int, optional
            Indices of the obstacles whose cost may have changed; computed when omitted.
        """
        new = self._check(obstacle_costs.costs if isinstance(obstacle_costs, InstanceCosts) else obstacle_costs)
        changed_idx = (np.nonzero(new != self._costs)[0] if changed is None
                       else np.asarray(changed, dtype=np.int64))
        self._costs = new
        self.field.set_polygon_costs(new)
        empty = (np.empty(0, np.int64), np.empty(0, np.int64))
        if changed_idx.size == 0:
            return empty
        affected = np.unique(np.concatenate([self.cells[i] for i in changed_idx]))
        if affected.size == 0:
            return empty
        lo = np.searchsorted(self._pair_cell, affected, side="left")
        hi = np.searchsorted(self._pair_cell, affected, side="right")
        counts = hi - lo
        idx = np.repeat(lo - np.cumsum(np.r_[0, counts[:-1]]), counts) + np.arange(counts.sum())
        vals = np.zeros(affected.size)
        np.maximum.at(vals, np.repeat(np.arange(affected.size), counts), new[self._pair_obs[idx]])
        ncols = self.field.shape[1]
        rows, cols = affected // ncols, affected % ncols
        before = self.field.costs[rows, cols]
        self.field.set_costs(rows, cols, vals)
        diff = before != vals
        return rows[diff], cols[diff]


def costmap_for(scenario: Scenario, state: InstanceCosts | Sequence[float] | np.ndarray) -> ScenarioCostmap:
    """Build the costmap of ``scenario`` for the obstacle costs in ``state``.

    Examples
    --------
    >>> import numpy as np
    >>> from vegplan import load_scenario
    >>> from vegplan.beliefs import InstanceCosts
    >>> s = load_scenario("boxed_in")
    >>> state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(0))
    >>> cm = costmap_for(s, state)
    >>> cm.field.shape == s.grid_shape
    True
    """
    costs = state.costs if isinstance(state, InstanceCosts) else state
    return ScenarioCostmap(scenario, costs)
