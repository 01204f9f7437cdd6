"""The costmap of a scenario, kept in step with the belief state.

:func:`costmap_for` rasterises a scenario's obstacles once (each obstacle's cell set, see
:func:`vegplan.geometry.obstacle_cells`) and builds a :class:`~vegplan.costs.GridCostField` whose
cell cost is the maximum current cost over the obstacles covering that cell (0 where none does).
:meth:`ScenarioCostmap.update` then applies new instance costs and reports exactly the cells whose
cost changed; the field's change record carries the same cells to incremental planners.

A costmap may stand on a :class:`StaticLayer` (for example the walls of a Nav2 map, read by
:func:`vegplan.maps.nav2.read_nav2_map`): it is resampled once to the scenario's grid, with
each of its pixels treated as a small square obstacle rasterised the way the polygons are (a
cell takes the pixel's cost when its centre lies within ``footprint_radius`` of the pixel), and
every cell's cost is then ``max(static, obstacles)``. Updates stay exact: a repainted cell starts
from its static cost instead of 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Iterator, Sequence

import numpy as np
from numba import njit

from .beliefs import InstanceCosts
from .costs import LETHAL, GridCostField, _check_costs, _empty_grid, _rows_cols_of
from .geometry.raster import pack_vertices, rings_raster
from .maps.static import StaticLayer
from .scenario import Scenario

__all__ = ["CellChanges", "ScenarioCostmap", "StaticLayer", "costmap_for"]


@njit(cache=True)
def _sort_spans(start: np.ndarray, length: np.ndarray, owner: np.ndarray, nrows: int, ncols: int
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The spans sorted by first cell, stably (a least-significant-digit radix sort: by column,
    then by row, each pass a stable counting sort), and the offsets ``(nrows + 1,)`` of each
    row's spans in them: the order ``np.argsort(start, kind="stable")`` gives, in linear time."""
    n = start.size
    cnt = np.zeros(max(ncols, nrows) + 1, dtype=np.int64)
    for k in range(n):
        cnt[start[k] % ncols + 1] += 1
    for j in range(ncols):
        cnt[j + 1] += cnt[j]
    by_col = np.empty(n, dtype=np.int64)
    for k in range(n):
        j = start[k] % ncols
        by_col[cnt[j]] = k
        cnt[j] += 1
    row_off = np.zeros(nrows + 1, dtype=np.int64)
    for k in range(n):
        row_off[start[k] // ncols + 1] += 1
    for r in range(nrows):
        row_off[r + 1] += row_off[r]
    pos = row_off[:-1].copy()
    s = np.empty(n, dtype=start.dtype)
    ln = np.empty(n, dtype=length.dtype)
    ow = np.empty(n, dtype=owner.dtype)
    for q in range(n):
        k = by_col[q]
        r = start[k] // ncols
        d = pos[r]
        pos[r] += 1
        s[d] = start[k]
        ln[d] = length[k]
        ow[d] = owner[k]
    return s, ln, ow, row_off


@njit(cache=True)
def _paint_rows(row_off: np.ndarray, sstart: np.ndarray, slen: np.ndarray, sowner: np.ndarray, obs_costs: np.ndarray,
                base: np.ndarray, ncols: int, flat: np.ndarray, mult: np.ndarray) -> None:
    """Fill ``flat`` (every cell) with the base (static layer, or 0) raised to the max cost over
    the obstacles covering each cell, and ``mult`` with its time multiplier (``time_multiplier``,
    bit for bit), row by row from the sorted spans: each cell is written once in each array, in
    order."""
    has_base = base.size > 0
    for r in range(row_off.size - 1):
        c0 = r * ncols
        if has_base:
            for c in range(c0, c0 + ncols):
                flat[c] = base[c]
        else:
            for c in range(c0, c0 + ncols):
                flat[c] = 0.0
        for k in range(row_off[r], row_off[r + 1]):
            v = obs_costs[sowner[k]]
            s = sstart[k]
            for c in range(s, s + slen[k]):
                if v > flat[c]:
                    flat[c] = v
        for c in range(c0, c0 + ncols):
            v = flat[c]
            mult[c] = np.inf if v >= 254.0 else 254.0 / (254.0 - v)


@njit(cache=True)
def _update_rows(changed: np.ndarray, row_lo: np.ndarray, row_hi: np.ndarray, row_off: np.ndarray,
                 sstart: np.ndarray, slen: np.ndarray, sowner: np.ndarray, obs_costs: np.ndarray, flat: np.ndarray,
                 mult: np.ndarray, base: np.ndarray, ncols: int, flag: np.ndarray, rowflag: np.ndarray,
                 rmark: np.ndarray, rnew: np.ndarray, aff: np.ndarray) -> int:
    """One update of the live costs ``flat`` and multipliers ``mult`` after the obstacles
    ``changed`` took their new costs ``obs_costs``, row by row over the rows they cover.

    In each such row (its spans ``row_off[r]:row_off[r + 1]``), over the columns from the first
    to the last changed span: the new costs are built in the row buffer ``rnew``, from the base
    (static layer, or 0), raised by the changed obstacles' spans (whose cells are marked in
    ``rmark``) and then by the unchanged ones' (on an unmarked cell the result is not used: its
    cost cannot have moved). Every loop but the last is branch-free. Last, each marked cell whose
    cost moved takes it, and its multiplier (``time_multiplier``, bit for bit), and its flat index
    is written, in order, to ``aff``. ``flag`` (per obstacle), ``rowflag`` (per row), ``rmark``
    (per column, a multiple of 8 long) and ``rnew`` are scratch; the first three are left cleared.
    Returns the number of cells written."""
    has_base = base.size > 0
    for o in changed:
        flag[o] = True
        for r in range(row_lo[o], row_hi[o] + 1):
            rowflag[r] = True
    words = rmark.view(np.uint64)
    nout = 0
    for r in range(rowflag.size):
        if not rowflag[r]:
            continue
        rowflag[r] = False
        lo, hi = row_off[r], row_off[r + 1]
        c0 = r * ncols
        cmin, cmax = c0 + ncols, c0  # the changed spans' columns [cmin, cmax), as flat indices
        for k in range(lo, hi):
            if flag[sowner[k]]:
                cmin = min(cmin, sstart[k])
                cmax = max(cmax, sstart[k] + slen[k])
        if cmax <= cmin:
            continue
        jmin, jmax = cmin - c0, cmax - c0
        if has_base:
            for j in range(jmin, jmax):
                rnew[j] = base[c0 + j]
        else:
            rnew[jmin:jmax] = 0.0
        for k in range(lo, hi):
            o = sowner[k]
            if not flag[o]:
                continue
            v = obs_costs[o]
            s = sstart[k] - c0
            for j in range(s, s + slen[k]):
                rnew[j] = max(rnew[j], v)
                rmark[j] = True
        for k in range(lo, hi):
            o = sowner[k]
            if flag[o]:
                continue
            v = obs_costs[o]
            s = max(sstart[k], cmin) - c0
            e = min(sstart[k] + slen[k], cmax) - c0
            for j in range(s, e):
                rnew[j] = max(rnew[j], v)
        for w in range(jmin >> 3, ((jmax - 1) >> 3) + 1):  # the marks eight at a time
            if words[w] == 0:
                continue
            for j in range(8 * w, 8 * w + 8):
                if rmark[j]:
                    rmark[j] = False
                    c = c0 + j
                    v = rnew[j]
                    if v != flat[c]:
                        flat[c] = v
                        mult[c] = np.inf if v >= 254.0 else 254.0 / (254.0 - v)  # time_multiplier, bit for bit
                        aff[nout] = c
                        nout += 1
    for o in changed:
        flag[o] = False
    return nout


@dataclass(frozen=True, eq=False)
class CellChanges:
    """The cells one :meth:`ScenarioCostmap.update` changed.

    Unpacks as ``rows, cols = changes`` (read-only ``int64`` arrays, computed on first use; it is
    not a tuple: ``changes[0]`` does not work); ``len()`` is the number of cells, and :attr:`flat`
    their flat indices ``row * cols + col``, sorted: the array the field's change record holds
    (read-only, ``int32`` below 2**31 cells). An update that changes a million cells need not
    also write two million row and column numbers that its caller may never read.

    Examples
    --------
    >>> ch = CellChanges(np.array([1, 5], dtype=np.int32), ncols=4)
    >>> len(ch), ch.rows.tolist(), ch.cols.tolist()
    (2, [0, 1], [1, 1])
    >>> rows, cols = ch
    """

    flat: np.ndarray
    ncols: int

    def __len__(self) -> int:
        return int(self.flat.size)

    def __iter__(self) -> Iterator[np.ndarray]:
        yield self.rows
        yield self.cols

    @cached_property
    def _rows_cols(self) -> tuple[np.ndarray, np.ndarray]:
        rows, cols = _rows_cols_of(self.flat, self.ncols)
        return _readonly(rows), _readonly(cols)  # shared by every reader of this result

    @property
    def rows(self) -> np.ndarray:
        """Rows of the changed cells (``int64``)."""
        return self._rows_cols[0]

    @property
    def cols(self) -> np.ndarray:
        """Columns of the changed cells (``int64``)."""
        return self._rows_cols[1]

    def __repr__(self) -> str:
        return f"CellChanges({len(self)} cells)"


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
    (4 bytes per (cell, obstacle) pair), the same cells as row spans sorted by position (12 bytes
    per span: a few per obstacle and row), and with a static layer its costs resampled to the grid
    (8 bytes per cell). An update goes row by row over the rows the changed obstacles cover: in
    each, their cells are repainted and the other obstacles' spans there raise them to the max
    over every obstacle covering them. Its cost is linear in those rows' spans and cells, and the
    data of a row stays in cache throughout (faster than painting obstacle by obstacle).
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
        coords, voff = pack_vertices([o.vertices for o in scenario.obstacles])
        raster = rings_raster(coords, voff, shape, scenario.resolution, scenario.origin, scenario.footprint_radius)
        self._cells, self._offsets = raster.cells, raster.offsets
        self._cells.setflags(write=False)
        n = self._offsets.size - 1
        self.cells = [self._cells[self._offsets[i]:self._offsets[i + 1]] for i in range(n)]
        # the same cells as row spans sorted by position, for the row-by-row update
        nrows, ncols = shape
        self._sstart, self._slen, self._sowner, self._row_off = _sort_spans(
            raster.span_start, raster.span_length, raster.span_owner, nrows, ncols)
        lo, hi = self._offsets[:-1], self._offsets[1:]
        full = hi > lo  # obstacles with cells on the grid; the others cover no row
        self._row_lo = np.zeros(n, dtype=np.int64)
        self._row_hi = np.full(n, -1, dtype=np.int64)
        self._row_lo[full] = self._cells[lo[full]] // ncols
        self._row_hi[full] = self._cells[hi[full] - 1] // ncols
        self._flag = np.zeros(n, dtype=bool)
        self._rowflag = np.zeros(nrows, dtype=bool)
        self._rmark = np.zeros(-(-ncols // 8) * 8, dtype=bool)  # read eight at a time
        self._rnew = np.zeros(ncols)
        self._costs = self._check(obstacle_costs)
        if static is not None:
            # a map already grown by a footprint (a vegplan export) is grown only by the rest
            self._base = static.resample(shape, scenario.resolution, scenario.origin,
                                         max(0.0, scenario.footprint_radius - static.grown_by_m)).reshape(-1)
            self._base.setflags(write=False)
        else:
            self._base = np.empty(0)
        # costs and multipliers each written once, row by row (no zeroed grid painted over, no
        # grid-sized temporaries): the first touch of a grid's pages is much of the cost
        flat, mult = _empty_grid(ncells), _empty_grid(ncells)
        _paint_rows(self._row_off, self._sstart, self._slen, self._sowner, self._costs, self._base, ncols, flat, mult)
        if static is not None:  # the obstacles' costs are checked; the layer's are not
            _check_costs(flat, "costs")
        self.field = GridCostField._adopt(flat.reshape(shape), scenario.resolution, scenario.origin,
                                          None, self._costs, packed_polygons=(coords, voff),
                                          multipliers=mult.reshape(shape))
        self._version = self.field.version  # what update() last wrote: the field must not move on its own

    def _check_written_here(self) -> None:
        if self.field.version != self._version:
            # a repaint trusts the field to hold the max over the obstacles: cells edited behind
            # its back would be overwritten without being reported or recorded
            raise ValueError("this costmap's field was changed directly (field.set_costs) since the last update; "
                             "a ScenarioCostmap's field is written by its update and grow only "
                             "(use field.copy() for a field of your own)")

    def _indices(self, raw_indices: Sequence[int] | np.ndarray, what: str) -> np.ndarray:
        """``raw_indices`` as int64 obstacle indices, checked: integers (not bools), in range."""
        raw = np.asarray(raw_indices).ravel()
        if raw.size and (raw.dtype == bool or not np.issubdtype(raw.dtype, np.integer)):
            raise ValueError(f"{what} must be integers, got {raw.dtype} values")
        idx = raw.astype(np.int64)
        n = len(self.cells)
        if idx.size and (idx.min() < 0 or idx.max() >= n):
            raise ValueError(f"{what} out of range for {n} obstacles")
        return idx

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
        base = getattr(self, "_static_base", self._base)
        return base.reshape(self.field.shape) if base.size else None

    @property
    def obstacle_costs(self) -> np.ndarray:
        """Current cost of each obstacle (read-only copy)."""
        return self._costs.copy()

    def obstacle_cost(self, index: int) -> float:
        """Current cost of obstacle ``index`` (costmap units), without a copy of them all."""
        return float(self._costs[index])

    def update(self, obstacle_costs: Sequence[float] | np.ndarray | InstanceCosts,
               changed: Sequence[int] | np.ndarray | None = None) -> CellChanges:
        """Apply new obstacle costs and return the ``(rows, cols)`` of the cells that changed.

        Parameters
        ----------
        obstacle_costs : array_like or InstanceCosts
            The new cost of every obstacle (costmap units).
        changed : array_like of int, optional
            Indices of the obstacles whose cost may have changed; computed when omitted.

        Returns
        -------
        CellChanges
            The cells whose cost changed, sorted by flat index (``rows, cols = costmap.update(...)``
            unpacks them); the field's change record gets the same cells (one new version, or none
            if nothing changed).
        """
        self._check_written_here()
        new = self._check(obstacle_costs.costs if isinstance(obstacle_costs, InstanceCosts) else obstacle_costs)
        changed_idx = (np.nonzero(new != self._costs)[0] if changed is None
                       else self._indices(changed, "changed obstacle indices"))
        f = self.field
        # sized by an upper bound (the changed obstacles' cells), filled by the kernel and shrunk
        # in place (a realloc, no copy: a copy of a million cells to fresh pages is slow);
        # allocated before anything changes, so that a MemoryError leaves the costmap as it was
        room = int((self._offsets[changed_idx + 1] - self._offsets[changed_idx]).sum())
        affected = np.empty(room, dtype=f._flat_dtype)
        self._costs = new
        f.set_polygon_costs(new)
        if changed_idx.size == 0:
            return CellChanges(_readonly(affected), f.shape[1])
        flat, mult = f._costs.reshape(-1), f._m.reshape(-1)  # the live arrays (views)
        k = _update_rows(changed_idx, self._row_lo, self._row_hi, self._row_off, self._sstart, self._slen,
                         self._sowner, new, flat, mult, self._base, f.shape[1], self._flag, self._rowflag,
                         self._rmark, self._rnew, affected)
        affected.resize(k, refcheck=False)  # it owns its memory and nothing else refers to it yet
        _readonly(affected)  # shared by the record and the caller
        if k:
            f._record(affected)
        self._version = f.version
        return CellChanges(affected, f.shape[1])

    @property
    def resistance(self) -> np.ndarray | None:
        """The learnt resistance layer on this grid (``(rows, cols)``, costmap units, read-only), or
        None before :meth:`set_resistance` was called."""
        extra = getattr(self, "_extra", None)
        if extra is None:
            return None
        v = extra.reshape(self.field.shape).view()
        v.setflags(write=False)
        return v

    def set_resistance(self, flat_cells: Sequence[int] | np.ndarray, costs: Sequence[float] | np.ndarray
                       ) -> CellChanges:
        """Set the learnt resistance of cells (flat indices ``row * cols + col``) to ``costs``
        (costmap units, ``[0, 254]``) and return the cells whose cost changed.

        The resistance is a layer like the static one: a cell's cost is the max of the static
        layer, the resistance and the obstacles covering it, in this repaint and in every later
        :meth:`update` (the slowdowns no mapped obstacle explains, :mod:`vegplan.learners.resistance`).
        A cell given twice takes its last value.
        """
        self._check_written_here()
        f = self.field
        n = f.shape[0] * f.shape[1]
        idx = np.asarray(flat_cells, dtype=np.int64).ravel()
        val = np.array(costs, dtype=float, copy=True).ravel()
        if idx.shape != val.shape:
            raise ValueError(f"need one cost per cell ({idx.size}), got {val.size}")
        if idx.size and (idx.min() < 0 or idx.max() >= n):
            raise ValueError(f"resistance cells out of range for {n} cells")
        if val.size and (not np.all(np.isfinite(val)) or val.min() < 0 or val.max() > LETHAL):
            raise ValueError("resistance costs must be finite and in [0, 254] (costmap units)")
        if getattr(self, "_extra", None) is None:
            self._static_base = self._base
            self._extra = np.zeros(n)
        self._extra[idx] = val
        base = self._extra.copy() if not self._static_base.size else np.maximum(self._static_base, self._extra)
        base.setflags(write=False)
        self._base = base
        cells = np.unique(idx)
        if not cells.size:
            return CellChanges(_readonly(np.empty(0, dtype=f._flat_dtype)), f.shape[1])
        # the obstacles' max over those cells: each obstacle's (sorted) cells searched for them
        omax = np.zeros(cells.size)
        hit = np.isin(self._cells, cells)
        if hit.any():
            pos = np.flatnonzero(hit)
            owners = np.searchsorted(self._offsets, pos, side="right") - 1
            np.maximum.at(omax, np.searchsorted(cells, self._cells[pos]), self._costs[owners])
        new = np.maximum(base[cells], omax)
        flat, mult = f._costs.reshape(-1), f._m.reshape(-1)
        moved = new != flat[cells]
        affected = cells[moved].astype(f._flat_dtype)
        if affected.size:
            v = new[moved]
            flat[affected] = v
            with np.errstate(divide="ignore"):
                mult[affected] = np.where(v >= LETHAL, np.inf, LETHAL / (LETHAL - np.minimum(v, LETHAL - 1e-12)))
            _readonly(affected)
            f._record(affected)
            self._version = f.version
        return CellChanges(_readonly(affected), f.shape[1])

    def grow(self, indices: Sequence[int] | np.ndarray, radius_m: float) -> CellChanges:
        """Rasterise the obstacles ``indices`` again with the disk ``radius_m`` (m) instead of the
        scenario's ``footprint_radius``, and return the cells whose cost changed.

        The mission loop grows a solid by the footprint's circumradius after the robot's box was
        held by it: the inscribed disk plans paths that the box's corners cannot follow past it.
        The obstacles keep their costs; from now on they cover their grown cells, in this call's
        repaint and in every later :meth:`update` (a grown cell's cost is the max over the obstacles
        covering it, as any other's). Cells are only added: a radius at or below the one an
        obstacle has changes nothing. The field's polygons (for planners that read them) are not
        grown.

        Parameters
        ----------
        indices : array_like of int
            Obstacle indices.
        radius_m : float
            Disk radius (m): a cell is covered when its centre lies within it of the polygon.

        Returns
        -------
        CellChanges
            The newly covered cells whose cost rose, as :meth:`update` reports them (and records
            them in the field's change record).
        """
        self._check_written_here()
        n = len(self.cells)
        idx = np.unique(self._indices(indices, "obstacle indices"))
        radius = float(radius_m)
        if not (math.isfinite(radius) and radius >= 0.0):
            raise ValueError(f"radius_m must be a finite number >= 0, got {radius_m!r}")
        f = self.field
        shape, ncols = f.shape, f.shape[1]
        coords, voff = pack_vertices([self.scenario.obstacles[int(i)].vertices for i in idx])
        raster = rings_raster(coords, voff, shape, self.scenario.resolution, self.scenario.origin, radius)
        grown = []  # (index, its new sorted cells) of the obstacles that gain cells
        for q, i in enumerate(idx):
            old = self.cells[i]
            new = np.union1d(old, raster.cells[raster.offsets[q]:raster.offsets[q + 1]]).astype(self._cells.dtype)
            if new.size > old.size:
                grown.append((int(i), new))
        if not grown:
            return CellChanges(_readonly(np.empty(0, dtype=f._flat_dtype)), ncols)
        # the cells, offsets and sorted spans rebuilt with the grown obstacles' cells (rare: a
        # few times in a mission; linear in the costmap's spans and cells), all in locals until
        # the repaint's output is allocated: a MemoryError leaves the costmap as it was
        sizes = np.diff(self._offsets)
        parts: list[np.ndarray] = []
        is_grown = np.zeros(n, dtype=bool)
        add_start, add_len, add_owner = [], [], []
        row_lo, row_hi = self._row_lo.copy(), self._row_hi.copy()
        prev = 0
        for i, new in grown:
            parts.append(self._cells[self._offsets[prev]:self._offsets[i]])
            parts.append(new)
            prev = i + 1
            sizes[i] = new.size
            is_grown[i] = True
            # the runs of consecutive cells within a row are its spans
            brk = np.nonzero((np.diff(new) != 1) | (np.diff(new // ncols) != 0))[0] + 1
            first = np.concatenate(([0], brk))
            add_start.append(new[first].astype(self._sstart.dtype))
            add_len.append(np.diff(np.concatenate((first, [new.size]))).astype(self._slen.dtype))
            add_owner.append(np.full(first.size, i, dtype=self._sowner.dtype))
            row_lo[i], row_hi[i] = int(new[0]) // ncols, int(new[-1]) // ncols
        parts.append(self._cells[self._offsets[prev]:])
        cells = np.concatenate(parts)
        cells.setflags(write=False)
        offsets = np.zeros(n + 1, dtype=self._offsets.dtype)
        np.cumsum(sizes, out=offsets[1:])
        keep = ~is_grown[self._sowner]
        spans = _sort_spans(np.concatenate([self._sstart[keep], *add_start]),
                            np.concatenate([self._slen[keep], *add_len]),
                            np.concatenate([self._sowner[keep], *add_owner]), shape[0], ncols)
        changed = np.array([i for i, _ in grown], dtype=np.int64)
        affected = np.empty(int(sizes[changed].sum()), dtype=f._flat_dtype)
        self._cells, self._offsets = cells, offsets
        self.cells = [cells[offsets[i]:offsets[i + 1]] for i in range(n)]
        self._sstart, self._slen, self._sowner, self._row_off = spans
        self._row_lo, self._row_hi = row_lo, row_hi
        flat, mult = f._costs.reshape(-1), f._m.reshape(-1)
        k = _update_rows(changed, self._row_lo, self._row_hi, self._row_off, self._sstart, self._slen,
                         self._sowner, self._costs, flat, mult, self._base, ncols, self._flag, self._rowflag,
                         self._rmark, self._rnew, affected)
        affected.resize(k, refcheck=False)
        _readonly(affected)
        if k:
            f._record(affected)
        self._version = f.version
        return CellChanges(affected, ncols)


    # -- queries ------------------------------------------------------------------------------

    def nearest_free(self, x: float, y: float, reach_m: float = 1.5,
                     goal: tuple[float, float] | None = None) -> tuple[float, float] | None:
        """The centre of the passable cell nearest to ``(x, y)`` within ``reach_m`` (m), or None.

        A cell in a pocket is passed over: one whose passable area, within ``reach_m`` + 2 m,
        neither reaches that window's edge (where it is not the grid's) nor holds ``goal``. The
        planners move 8-connected without cutting corners, so the cells connect as 4-neighbours.
        A solid grown by the box's circumradius can close such a pocket round a robot it held.
        Only when every cell within reach is in a pocket is the nearest of those returned.

        Parameters
        ----------
        x, y : float
            The point (m).
        reach_m : float
            How far (m) to look.
        goal : tuple of float, optional
            A point (m) whose cell counts as open (a pocket holding the goal is not one).

        Returns
        -------
        tuple of float or None
            The cell centre (m); None when no passable cell lies within reach (far off the grid).
        """
        f = self.field
        r0, c0 = f.world_to_cell(x, y)
        k = int(math.ceil(reach_m / f.resolution))
        w = k + int(math.ceil(2.0 / f.resolution))
        rows, cols = f.shape
        ra, rb, ca, cb = max(0, r0 - w), min(rows, r0 + w + 1), max(0, c0 - w), min(cols, c0 + w + 1)
        if ra >= rb or ca >= cb:  # far off the grid
            return None
        free = f.costs[ra:rb, ca:cb] < LETHAL
        rr, cc = np.mgrid[ra:rb, ca:cb]
        near = free & (np.abs(rr - r0) <= k) & (np.abs(cc - c0) <= k)
        if not near.any():
            return None
        seeds = _window_edges(free, (ra > 0, rb < rows, ca > 0, cb < cols))
        if goal is not None:
            gr, gc = f.world_to_cell(*goal)
            if ra <= gr < rb and ca <= gc < cb:
                seeds[gr - ra, gc - ca] = free[gr - ra, gc - ca]
        out = _flood4(seeds, free)
        pts = f.cell_centers(rr[near], cc[near])
        d = np.hypot(pts[:, 0] - x, pts[:, 1] - y)
        d[d > reach_m] = np.inf
        if not np.isfinite(d).any():
            return None
        d_open = np.where(out[near], d, np.inf)
        j = int(np.argmin(d_open)) if np.isfinite(d_open).any() else int(np.argmin(d))
        return (float(pts[j, 0]), float(pts[j, 1]))

    def lethal_near(self, x: float, y: float, reach_m: float,
                    spare: tuple[tuple[float, float], float] | None = None) -> list[int]:
        """Indices of the obstacles planned lethal (current cost 254) within ``reach_m`` (m) of
        ``(x, y)``, by their polygons; with ``spare = (point, radius_m)``, not those that, grown by
        ``radius_m`` (:meth:`grow`), would cover the point's cell (the goal: grown over, it
        could not be reached).

        Returns
        -------
        list of int
            Obstacle indices, increasing.
        """
        import shapely

        from .geometry.polygons import polygons_of_vertices

        lethal = np.nonzero(self._costs >= LETHAL)[0]
        if not lethal.size:
            return []
        polys = polygons_of_vertices([self.scenario.obstacles[int(j)].vertices for j in lethal])
        near = shapely.distance(polys, shapely.Point(x, y)) <= reach_m
        if spare is not None:
            (px, py), radius = spare
            # the point's cell centre lies within half a cell's diagonal of it
            near &= shapely.distance(polys, shapely.Point(px, py)) > radius + self.field.resolution / math.sqrt(2.0)
        return [int(j) for j in lethal[near]]


def _window_edges(free: np.ndarray, open_sides: tuple[bool, bool, bool, bool]) -> np.ndarray:
    """The free cells on the window's sides that are open (top, bottom, left, right: inside the
    grid, so that the free space goes on beyond them)."""
    out = np.zeros_like(free)
    top, bottom, left, right = open_sides
    if top:
        out[0] = free[0]
    if bottom:
        out[-1] |= free[-1]
    if left:
        out[:, 0] |= free[:, 0]
    if right:
        out[:, -1] |= free[:, -1]
    return out


def _flood4(seeds: np.ndarray, free: np.ndarray) -> np.ndarray:
    """The ``free`` cells 4-connected to ``seeds`` within ``free`` (a few window widths of steps)."""
    out = seeds
    while True:
        grown = out.copy()
        grown[1:] |= out[:-1]
        grown[:-1] |= out[1:]
        grown[:, 1:] |= out[:, :-1]
        grown[:, :-1] |= out[:, 1:]
        grown &= free
        if np.array_equal(grown, out):
            return out
        out = grown


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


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
