"""The costmap of a scenario, kept in step with the belief state.

:func:`costmap_for` rasterises a scenario's obstacles once (each obstacle's cell set, see
:func:`vegplan.geometry.obstacle_cells`) and builds a :class:`~vegplan.costs.GridCostField` whose
cell cost is the maximum current cost over the obstacles covering that cell (0 where none does).
:meth:`ScenarioCostmap.update` then applies new instance costs and reports exactly the cells whose
cost changed; the field's change record carries the same cells to incremental planners.

A costmap may stand on a :class:`StaticLayer` (for example the walls of a Nav2 map, read by
:func:`vegplan.bridges.nav2.read_nav2_map`): it is resampled once to the scenario's grid, with
each of its pixels treated as a small square obstacle rasterised the way the polygons are (a
cell takes the pixel's cost when its centre lies within ``footprint_radius`` of the pixel), and
every cell's cost is then ``max(static, obstacles)``. Updates stay exact: a repainted cell starts
from its static cost instead of 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numba import njit

from .beliefs import InstanceCosts
from .costs import LETHAL, GridCostField
from .geometry.raster import obstacle_cells_packed
from .scenario import Scenario

__all__ = ["ScenarioCostmap", "StaticLayer", "costmap_for"]


@dataclass(frozen=True, eq=False)
class StaticLayer:
    """A fixed grid of costs laid under a scenario's vegetation (walls, buildings, known ground).

    Parameters
    ----------
    costs : array_like
        ``(rows, cols)`` costs in costmap units ``[0, 254]``; ``costs[row, col]`` with rows along
        y (row 0 at the bottom), as in :class:`~vegplan.costs.GridCostField`. Copied, read-only.
    resolution : float
        Pixel side (m).
    origin : (float, float)
        World coordinates (m) of the lower-left corner of pixel ``(0, 0)``.
    outside_cost : float
        Cost (costmap units) of the ground outside the layer's extent (default 0, free).

    Examples
    --------
    >>> layer = StaticLayer(np.array([[0.0, 254.0]]), resolution=1.0, origin=(0.0, 0.0))
    >>> layer.shape, layer.bounds
    ((1, 2), (0.0, 0.0, 2.0, 1.0))
    """

    costs: np.ndarray
    resolution: float
    origin: tuple[float, float]
    outside_cost: float = 0.0

    def __post_init__(self) -> None:
        try:
            c = np.array(self.costs, dtype=float, copy=True)
        except (TypeError, ValueError):
            raise ValueError("static layer costs must be a 2-D numeric array (costmap units)") from None
        if c.ndim != 2 or c.size == 0:
            raise ValueError(f"static layer costs must be a non-empty 2-D array, got shape {c.shape}")
        if not np.all(np.isfinite(c)) or c.min() < 0 or c.max() > LETHAL:
            raise ValueError("static layer costs must be finite and in [0, 254] (costmap units)")
        c.setflags(write=False)
        res = float(self.resolution)
        if not math.isfinite(res) or res <= 0:
            raise ValueError(f"static layer resolution must be a positive number of metres, got {self.resolution!r}")
        ox, oy = (float(v) for v in self.origin)
        if not (math.isfinite(ox) and math.isfinite(oy)):
            raise ValueError(f"static layer origin must be finite (m), got {self.origin!r}")
        out = float(self.outside_cost)
        if not (0.0 <= out <= LETHAL):
            raise ValueError(f"static layer outside_cost must be in [0, 254] (costmap units), got {self.outside_cost!r}")
        object.__setattr__(self, "costs", c)
        object.__setattr__(self, "resolution", res)
        object.__setattr__(self, "origin", (ox, oy))
        object.__setattr__(self, "outside_cost", out)

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)`` of the layer."""
        return self.costs.shape  # type: ignore[return-value]

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of the layer's extent (m)."""
        rows, cols = self.shape
        return (self.origin[0], self.origin[1], self.origin[0] + cols * self.resolution,
                self.origin[1] + rows * self.resolution)

    def resample(self, shape: tuple[int, int], resolution: float, origin: tuple[float, float],
                 radius: float = 0.0) -> np.ndarray:
        """The layer on another grid: ``(rows, cols)`` costs (costmap units).

        Each pixel is a square obstacle of its cost, rasterised as the scenario's polygons are
        (:mod:`vegplan.geometry.raster`): a cell takes the largest cost of the pixels within
        ``radius`` (m) of its centre (the pixel containing the centre, at least). Cells whose
        centre lies within ``radius`` of the ground outside the layer take :attr:`outside_cost`.
        So a wall stays a wall whatever the two resolutions, grown by the robot's radius like
        every obstacle.
        """
        rows, cols = int(shape[0]), int(shape[1])
        flat = np.zeros(rows * cols)
        _paint_pixels(self.costs, self.resolution, self.origin[0], self.origin[1], rows, cols, float(resolution),
                      float(origin[0]), float(origin[1]), float(radius), flat)
        out = flat.reshape(rows, cols)
        if self.outside_cost > 0:
            xmin, ymin, xmax, ymax = self.bounds
            cx = origin[0] + (np.arange(cols) + 0.5) * resolution
            cy = origin[1] + (np.arange(rows) + 0.5) * resolution
            # distance from a centre to the outside region: 0 outside, else to the nearest edge
            dx = np.maximum(np.minimum(cx - xmin, xmax - cx), 0.0)
            dy = np.maximum(np.minimum(cy - ymin, ymax - cy), 0.0)
            near = np.minimum(dy[:, None], dx[None, :]) <= radius
            out[near] = np.maximum(out[near], self.outside_cost)
        return out


@njit(cache=True)
def _paint_pixels(costs, pres, pox, poy, rows, cols, res, ox, oy, radius, out):
    """``out[cell] = max(out[cell], pixel cost)`` for every pixel within ``radius`` of the cell
    centre (the pixels as squares, distance 0 inside); a scatter over the non-zero pixels."""
    r2 = radius * radius
    prow, pcol = costs.shape
    for i in range(prow):
        y0 = poy + i * pres
        y1 = y0 + pres
        ra = max(0, int(math.ceil((y0 - radius - oy) / res - 0.5 - 1e-9)))
        rb = min(rows - 1, int(math.floor((y1 + radius - oy) / res - 0.5 + 1e-9)))
        if rb < ra:
            continue
        for j in range(pcol):
            v = costs[i, j]
            if v <= 0.0:
                continue
            x0 = pox + j * pres
            x1 = x0 + pres
            ca = max(0, int(math.ceil((x0 - radius - ox) / res - 0.5 - 1e-9)))
            cb = min(cols - 1, int(math.floor((x1 + radius - ox) / res - 0.5 + 1e-9)))
            for r in range(ra, rb + 1):
                cy = oy + (r + 0.5) * res
                dy = max(y0 - cy, 0.0, cy - y1)
                for c in range(ca, cb + 1):
                    cx = ox + (c + 0.5) * res
                    dx = max(x0 - cx, 0.0, cx - x1)
                    if dx * dx + dy * dy <= r2:
                        k = r * cols + c
                        if v > out[k]:
                            out[k] = v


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
def _paint_changed(changed, cells, offsets, obs_costs, flat, mult, mark, seen, base):
    """First pass of an update, over the changed obstacles' cells (all of them affected): a cell met
    for the first time is marked, its old cost stashed in ``mult`` (its multiplier is recomputed
    from the new cost at the end) and its cost restarted from the base (static layer, or 0) and
    this obstacle's; later ones take the max. Leaves ``seen`` set for the changed obstacles.
    Returns the number of cells marked."""
    has_base = base.size > 0
    count = 0
    for o in changed:
        if seen[o]:
            continue
        seen[o] = True
        v = obs_costs[o]
        for p in range(offsets[o], offsets[o + 1]):
            c = cells[p]
            if mark[c]:
                if v > flat[c]:
                    flat[c] = v
            else:
                mark[c] = True
                count += 1
                mult[c] = flat[c]
                b = base[c] if has_base else 0.0
                flat[c] = v if v > b else b
    return count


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
    """Finish an update after :func:`_paint_changed`: the live costs ``flat`` at the ``affected``
    cells (sorted, marked) become the max over every obstacle covering them, the changed ones (done)
    and their neighbours in the overlap graph (painted here). Refreshes the multipliers ``mult``
    (``time_multiplier``, bit for bit, from the stash) and moves the cells whose cost changed, in
    order, to the front of ``affected`` (in place: no new memory), their rows and columns into
    ``rows`` and ``cols``; clears ``mark`` and ``seen``. Returns their number."""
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
    # painted in map order (by first cell), as the changed ones: neighbouring obstacles share rows
    # that are then still in the cache
    first = np.empty(ni, dtype=np.int64)
    for k in range(ni):
        w = involved[k]
        first[k] = cells[offsets[w]] if offsets[w + 1] > offsets[w] else 0
    for k in np.argsort(first):
        w = involved[k]
        v = obs_costs[w]
        # no need to test the mark: a cell of w that is not affected already holds at least w's
        # cost (the max over its obstacles and the base, none of which changed), so only affected
        # ones move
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
    static : StaticLayer, optional
        A base layer under the obstacles (cell cost = max(static, obstacles)); by default the
        scenario's own ``static_layer`` attribute when it has one, else none.

    Attributes
    ----------
    field : GridCostField
        The live field; planners read it, :meth:`update` writes it (and only it: an update after a
        direct ``field.set_costs`` raises ``ValueError``).
    cells : list of numpy.ndarray
        Sorted flat cell indices (``row * cols + col``) of each obstacle: read-only slices of one
        array (``int32`` when the grid has fewer than 2**31 cells).
    static : StaticLayer or None
        The base layer in use.

    Notes
    -----
    Memory, besides the field's costs and multipliers (16 bytes per cell): the obstacles' cells
    (4 bytes per (cell, obstacle) pair), a mask of 1 byte per cell, and the graph of obstacles
    that share cells; with a static layer, its costs resampled to the grid (8 bytes per cell).
    An update marks the cells of the changed obstacles, then recomputes the max
    over the obstacles covering them (the changed ones and their neighbours in that graph): its
    cost is linear in the cells of those obstacles.
    """

    def __init__(self, scenario: Scenario, obstacle_costs: Sequence[float] | np.ndarray,
                 static: StaticLayer | None = None) -> None:
        self.scenario = scenario
        shape = scenario.grid_shape
        ncells = shape[0] * shape[1]
        if static is None:
            static = getattr(scenario, "static_layer", None)
        if static is not None and not isinstance(static, StaticLayer):
            raise TypeError(f"static must be a StaticLayer, got {type(static).__name__}")
        self.static = static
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
        if static is not None:
            self._base = static.resample(shape, scenario.resolution, scenario.origin,
                                         scenario.footprint_radius).reshape(-1)
            self._base.setflags(write=False)
            flat = self._base.copy()
        else:
            self._base = np.empty(0)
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
    def static_costs(self) -> np.ndarray | None:
        """The static layer on this grid, ``(rows, cols)`` costmap units (read-only), or None."""
        return self._base.reshape(self.field.shape) if self._base.size else None

    @property
    def obstacle_costs(self) -> np.ndarray:
        """Current cost of each obstacle (read-only copy)."""
        return self._costs.copy()

    def obstacle_cost(self, index: int) -> float:
        """Current cost of obstacle ``index`` (costmap units), without a copy of them all."""
        return float(self._costs[index])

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
        if changed is None:
            changed_idx = np.nonzero(new != self._costs)[0]
        else:
            raw = np.asarray(changed).ravel()
            if raw.size and (raw.dtype == bool or not np.issubdtype(raw.dtype, np.integer)):
                raise ValueError(f"changed obstacle indices must be integers, got {raw.dtype} values")
            changed_idx = raw.astype(np.int64)
        if changed_idx.size and (changed_idx.min() < 0 or changed_idx.max() >= n):
            raise ValueError(f"changed obstacle indices out of range for {n} obstacles")
        self._costs = new
        self.field.set_polygon_costs(new)
        empty = (np.empty(0, np.int64), np.empty(0, np.int64))
        if changed_idx.size == 0:
            return empty
        f = self.field
        flat, mult = f._costs.reshape(-1), f._m.reshape(-1)  # the live arrays (views)
        if changed_idx.size > 1:
            # in map order (by first cell): obstacles painted one after the other then share rows
            # that are still in the cache (16 % faster on a redraw of 2,000 patches over 4M cells)
            lo, hi = self._offsets[changed_idx], self._offsets[changed_idx + 1]
            first = np.where(hi > lo, self._cells[np.minimum(lo, max(self._cells.size - 1, 0))], 0)
            changed_idx = changed_idx[np.argsort(first, kind="stable")]
        naff = _paint_changed(changed_idx, self._cells, self._offsets, new, flat, mult, self._mark, self._seen,
                              self._base)
        # unique and sorted, linear (a scan of the mask rather than a sort), in the record's dtype;
        # every array here is new memory per update, which is costly on a fresh page: few of them
        affected = np.empty(naff, dtype=f._flat_dtype)
        _marked(self._mark, affected)
        rows, cols = np.empty(affected.size, dtype=np.int64), np.empty(affected.size, dtype=np.int64)
        k = _repaint(affected, changed_idx, self._cells, self._offsets, self._nbr_off, self._nbrs, new, flat, mult,
                     self._mark, self._seen, f.shape[1], rows, cols)
        if k:
            f._record(affected[:k] if 2 * k >= affected.size else affected[:k].copy())  # no slack kept alive
        self._version = f.version
        return rows[:k], cols[:k]


def costmap_for(scenario: Scenario, state: InstanceCosts | Sequence[float] | np.ndarray,
                static: StaticLayer | None = None) -> ScenarioCostmap:
    """Build the costmap of ``scenario`` for the obstacle costs in ``state``, on ``static`` (or
    the scenario's ``static_layer``) when given.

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
    return ScenarioCostmap(scenario, costs, static)
