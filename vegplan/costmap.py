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
from numba import njit

from .beliefs import InstanceCosts
from .costs import LETHAL, GridCostField
from .geometry.raster import obstacle_cells_packed
from .scenario import Scenario

__all__ = ["ScenarioCostmap", "costmap_for"]


@njit(cache=True)
def _overlap_graph(cells, offsets, ncells):
    """Obstacles sharing a cell, as a symmetric adjacency in CSR form ``(nbr_offsets, nbrs)``.

    Each cell keeps a linked list of the obstacles seen so far that cover it (``head`` per cell,
    ``nxt`` per (cell, obstacle) pair); obstacle ``o`` meets every earlier one in its cells' lists
    and records each such pair once (``stamp``)."""
    n = offsets.size - 1
    head = np.full(ncells, -1, dtype=np.int32)
    nxt = np.empty(cells.size, dtype=np.int32)
    owner = np.empty(cells.size, dtype=np.int32)
    stamp = np.full(n, -1, dtype=np.int32)
    ea = np.empty(16, dtype=np.int32)
    eb = np.empty(16, dtype=np.int32)
    ne = 0
    for o in range(n):
        for p in range(offsets[o], offsets[o + 1]):
            c = cells[p]
            q = head[c]
            while q >= 0:
                w = owner[q]
                if stamp[w] != o:
                    stamp[w] = o
                    if ne == ea.size:
                        ea2 = np.empty(2 * ne, dtype=np.int32)
                        eb2 = np.empty(2 * ne, dtype=np.int32)
                        ea2[:ne] = ea
                        eb2[:ne] = eb
                        ea, eb = ea2, eb2
                    ea[ne] = w
                    eb[ne] = o
                    ne += 1
                q = nxt[q]
            owner[p] = o
            nxt[p] = head[c]
            head[c] = p
    deg = np.zeros(n + 1, dtype=np.int64)
    for k in range(ne):
        deg[ea[k] + 1] += 1
        deg[eb[k] + 1] += 1
    for i in range(n):
        deg[i + 1] += deg[i]
    fill = deg[:-1].copy()
    nbrs = np.empty(2 * ne, dtype=np.int32)
    for k in range(ne):
        nbrs[fill[ea[k]]] = eb[k]
        fill[ea[k]] += 1
        nbrs[fill[eb[k]]] = ea[k]
        fill[eb[k]] += 1
    return deg, nbrs


@njit(cache=True)
def _paint_all(cells, offsets, obs_costs, out):
    """``out[cell] = max(out[cell], cost)`` over every obstacle's cells."""
    for o in range(offsets.size - 1):
        v = obs_costs[o]
        for p in range(offsets[o], offsets[o + 1]):
            c = cells[p]
            if v > out[c]:
                out[c] = v


@njit(cache=True)
def _mark(changed, cells, offsets, mark):
    for o in changed:
        for p in range(offsets[o], offsets[o + 1]):
            mark[cells[p]] = True


@njit(cache=True)
def _marked(mark, out):
    """The indices of the marked cells, in order, into ``out`` (sized by a count beforehand)."""
    k = 0
    for c in range(mark.size):
        if mark[c]:
            out[k] = c
            k += 1


@njit(cache=True)
def _repaint(affected, changed, cells, offsets, nbr_off, nbrs, obs_costs, flat, mult, mark, seen, ncols,
             rows, cols):
    """Recompute the live costs ``flat`` at the ``affected`` cells (sorted; marked by :func:`_mark`)
    as the max over the obstacles covering them: the changed obstacles and their neighbours in the
    overlap graph. Refreshes the multipliers ``mult`` (``time_multiplier``, bit for bit) and moves
    the cells whose cost changed, in order, to the front of ``affected`` (in place: no new memory),
    their rows and columns into ``rows`` and ``cols``; clears ``mark``. Returns their number."""
    for k in range(affected.size):
        c = affected[k]
        mult[c] = flat[c]  # a stash of the old cost: the multiplier is recomputed from the new one
        flat[c] = 0.0
    for o in changed:  # their cells are all affected: no test, a branch-free max
        if seen[o]:
            continue
        seen[o] = True
        v = obs_costs[o]
        for p in range(offsets[o], offsets[o + 1]):
            c = cells[p]
            flat[c] = max(flat[c], v)
    involved = np.empty(16, dtype=np.int64)
    ni = 0
    for o in changed:  # the unchanged obstacles sharing cells with them, each once
        for j in range(nbr_off[o], nbr_off[o + 1]):
            w = nbrs[j]
            if seen[w]:
                continue
            seen[w] = True
            if ni == involved.size:
                grown = np.empty(2 * ni, dtype=np.int64)
                grown[:ni] = involved
                involved = grown
            involved[ni] = w
            ni += 1
            v = obs_costs[w]
            # no need to test the mark: a cell of w that is not affected already holds at least w's
            # cost (the max over its obstacles, none of which changed), so only affected ones move
            for p in range(offsets[w], offsets[w + 1]):
                c = cells[p]
                if v > flat[c]:
                    flat[c] = v
    for o in changed:
        seen[o] = False
    for k in range(ni):
        seen[involved[k]] = False
    nout = 0
    for k in range(affected.size):
        c = affected[k]
        mark[c] = False
        old = mult[c]  # the stash
        v = flat[c]
        mult[c] = np.inf if v >= 254.0 else 254.0 / (254.0 - v)  # time_multiplier, bit for bit
        if v != old:
            affected[nout] = c
            r = c // ncols
            rows[nout] = r
            cols[nout] = c - r * ncols
            nout += 1
    return nout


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
        The live field; planners read it, :meth:`update` writes it (and only it: an update after a
        direct ``field.set_costs`` raises ``ValueError``).
    cells : list of numpy.ndarray
        Sorted flat cell indices (``row * cols + col``) of each obstacle: read-only slices of one
        array (``int32`` when the grid has fewer than 2**31 cells).

    Notes
    -----
    Memory, besides the field's costs and multipliers (16 bytes per cell): the obstacles' cells
    (4 bytes per (cell, obstacle) pair), a mask of 1 byte per cell, and the graph of obstacles
    that share cells. An update marks the cells of the changed obstacles, then recomputes the max
    over the obstacles covering them (the changed ones and their neighbours in that graph): its
    cost is linear in the cells of those obstacles.
    """

    def __init__(self, scenario: Scenario, obstacle_costs: Sequence[float] | np.ndarray) -> None:
        self.scenario = scenario
        shape = scenario.grid_shape
        ncells = shape[0] * shape[1]
        self._cells, self._offsets = obstacle_cells_packed([o.polygon for o in scenario.obstacles], shape,
                                                           scenario.resolution, scenario.origin,
                                                           scenario.footprint_radius)
        self._cells.setflags(write=False)
        n = self._offsets.size - 1
        self.cells = [self._cells[self._offsets[i]:self._offsets[i + 1]] for i in range(n)]
        self._nbr_off, self._nbrs = _overlap_graph(self._cells, self._offsets, ncells)
        self._mark = np.zeros(ncells, dtype=bool)
        self._seen = np.zeros(n, dtype=bool)
        self._costs = self._check(obstacle_costs)
        flat = np.zeros(ncells)
        _paint_all(self._cells, self._offsets, self._costs, flat)
        self.field = GridCostField._adopt(flat.reshape(shape), scenario.resolution, scenario.origin,
                                          [np.asarray(o.vertices) for o in scenario.obstacles], self._costs)
        self._version = self.field.version  # what update() last wrote: the field must not move on its own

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
            The new cost of every obstacle (costmap units).
        changed : array_like of int, optional
            Indices of the obstacles whose cost may have changed; computed when omitted.

        Returns
        -------
        (numpy.ndarray, numpy.ndarray)
            Rows and columns of the cells whose cost changed, sorted by flat index; the field's
            change record gets the same cells (one new version, or none if nothing changed).
        """
        if self.field.version != self._version:
            # the repaint trusts the field to hold the max over the obstacles: cells edited behind
            # its back would be overwritten without being reported or recorded
            raise ValueError("this costmap's field was changed directly (field.set_costs) since the last update; "
                             "a ScenarioCostmap's field is written by ScenarioCostmap.update only "
                             "(use field.copy() for a field of your own)")
        new = self._check(obstacle_costs.costs if isinstance(obstacle_costs, InstanceCosts) else obstacle_costs)
        n = len(self.cells)
        changed_idx = (np.nonzero(new != self._costs)[0] if changed is None
                       else np.asarray(changed, dtype=np.int64).ravel())
        if changed_idx.size and (changed_idx.min() < 0 or changed_idx.max() >= n):
            raise ValueError(f"changed obstacle indices out of range for {n} obstacles")
        self._costs = new
        self.field.set_polygon_costs(new)
        empty = (np.empty(0, np.int64), np.empty(0, np.int64))
        if changed_idx.size == 0:
            return empty
        f = self.field
        flat, mult = f._costs.reshape(-1), f._m.reshape(-1)  # the live arrays (views)
        _mark(changed_idx, self._cells, self._offsets, self._mark)
        # unique and sorted, linear (a scan of the mask rather than a sort), in the record's dtype;
        # every array here is new memory per update, which is costly on a fresh page: few of them
        affected = np.empty(int(np.count_nonzero(self._mark)), dtype=f._flat_dtype)
        _marked(self._mark, affected)
        rows, cols = np.empty(affected.size, dtype=np.int64), np.empty(affected.size, dtype=np.int64)
        k = _repaint(affected, changed_idx, self._cells, self._offsets, self._nbr_off, self._nbrs, new, flat, mult,
                     self._mark, self._seen, f.shape[1], rows, cols)
        if k:
            f._record(affected[:k] if 2 * k >= affected.size else affected[:k].copy())  # no slack kept alive
        self._version = f.version
        return rows[:k], cols[:k]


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
