"""The shared cost model (DESIGN "Cost model").

Costs are in Nav2 costmap units: a float in ``[0, 254]``, ``0`` free, ``254`` lethal. The *time
multiplier* of a cell, ``m(c) = 254 / (254 - c)``, says how many times longer crossing it takes
than crossing open ground. The cost of a motion is the integral of ``m`` along it, in seconds at
1 m/s (metres of open ground). On the 8-connected grid, a move between neighbours ``a`` and ``b``
costs ``step * resolution * (m(a) + m(b)) / 2`` with ``step`` 1 or sqrt(2); a diagonal move needs
both side cells non-lethal. That grid cost is exactly the line integral between the two cell
centres (half of the segment lies in each cell), so grid and sampling planners compare directly.
"""

from __future__ import annotations

import math
import weakref
from typing import Any, Iterable, Sequence

import numpy as np

__all__ = ["LETHAL", "FREE", "time_multiplier", "GridCostField", "ChangeCursor", "SQRT2"]

LETHAL: float = 254.0
"""Costmap value of an impassable cell."""
FREE: float = 0.0
"""Costmap value of open ground."""
SQRT2: float = math.sqrt(2.0)


def time_multiplier(cost: float | np.ndarray) -> float | np.ndarray:
    """Time multiplier ``m(c) = 254 / (254 - c)`` of a costmap value, ``inf`` for ``c >= 254``.

    Parameters
    ----------
    cost : float or numpy.ndarray
        Costmap units in ``[0, 254]``.

    Examples
    --------
    >>> time_multiplier(0.0), time_multiplier(127.0)
    (1.0, 2.0)
    """
    c = np.asarray(cost, dtype=float)
    with np.errstate(divide="ignore"):
        m = np.where(c >= LETHAL, np.inf, LETHAL / (LETHAL - np.minimum(c, LETHAL)))
    return float(m) if m.ndim == 0 else m


def _multipliers_of(c: np.ndarray) -> np.ndarray:
    """``time_multiplier`` of validated costs (in ``[0, 254]``) without temporaries: ``254 / (254 - c)``,
    which is ``inf`` exactly at 254."""
    m = np.empty(c.shape)
    np.subtract(LETHAL, c, out=m)
    with np.errstate(divide="ignore"):
        np.divide(LETHAL, m, out=m)
    return m


def _empty_grid(n: int, dtype: Any = np.float64) -> np.ndarray:
    """``np.empty(n, dtype)`` without numpy's transparent-huge-page advice (``madvise``), for the
    grid-sized arrays a costmap build writes once: on a small VM the first touch of such an
    array was slower, and much more variable, advised huge than in 4 KiB pages. Falls
    back to a plain ``np.empty`` where numpy has no such switch."""
    switch = getattr(getattr(getattr(np, "_core", None), "multiarray", None), "_set_madvise_hugepage", None)
    if switch is None:
        return np.empty(n, dtype=dtype)
    before = switch(False)
    try:
        return np.empty(n, dtype=dtype)
    finally:
        switch(before)


def _rows_cols_of(flat: np.ndarray, ncols: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns (``int64``) of flat cell indices ``row * ncols + col``."""
    return np.divmod(np.asarray(flat).astype(np.int64, copy=False), ncols)


def _cell_indices(idx: Iterable[int] | np.ndarray, what: str) -> np.ndarray:
    """Cell indices as int64, refusing floats, booleans and integers beyond int64 (no truncation)."""
    try:
        a = np.asarray(idx)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{what} must be integer cell indices") from None
    if a.size == 0:
        return np.empty(0, dtype=np.int64)
    if a.dtype.kind not in "iu":
        raise ValueError(f"{what} must be integer cell indices, got an array of {a.dtype}")
    if a.dtype.kind == "u" and a.size and int(a.max()) > np.iinfo(np.int64).max:
        raise ValueError(f"{what}: cells out of bounds")
    return a.astype(np.int64, copy=False).ravel()


def _check_costs(values: np.ndarray, what: str) -> None:
    if values.size == 0:
        return
    if not np.all(np.isfinite(values)):
        raise ValueError(f"{what} must be finite costmap values in [0, 254]; found NaN or inf")
    lo, hi = float(values.min()), float(values.max())
    if lo < FREE or hi > LETHAL:
        raise ValueError(f"{what} must lie in [0, 254] (costmap units); found values in [{lo}, {hi}]")


class GridCostField:
    """A 2-D costmap with world coordinates and a record of which cells changed.

    Parameters
    ----------
    costs : array_like
        ``(rows, cols)`` costmap values in ``[0, 254]``; ``costs[row, col]`` with rows along y
        and columns along x. The array is copied.
    resolution : float
        Cell side in metres (> 0).
    origin : (float, float)
        World coordinates (m) of the lower-left corner of cell ``(0, 0)``.

    Notes
    -----
    The centre of cell ``(row, col)`` is ``origin + ((col + 0.5) * res, (row + 0.5) * res)``.
    Everything outside the grid is impassable. :meth:`set_costs` is the only way to change
    costs; it bumps :attr:`version` and records the changed cells. An incremental planner reads
    them with a :class:`ChangeCursor` (:meth:`change_cursor`), which returns the cells changed
    since its last read; :meth:`changes_since` answers the same for any version the record still
    reaches back to.

    The record is trimmed so that it does not grow without bound: entries that every live cursor
    has read are dropped, and with no live cursor it keeps about one grid's worth of cells (the
    oldest entries beyond that are dropped). A cursor that is never read holds the record back.

    Examples
    --------
    >>> f = GridCostField(np.zeros((3, 4)), resolution=0.5)
    >>> f.cell_center(0, 0)
    (0.25, 0.25)
    >>> f.move_cost((0, 0), (0, 1))
    0.5
    """

    def __init__(self, costs: np.ndarray | Sequence[Sequence[float]], resolution: float = 1.0,
                 origin: tuple[float, float] = (0.0, 0.0),
                 polygons: Sequence[np.ndarray | Sequence[Sequence[float]]] | None = None,
                 polygon_costs: Sequence[float] | np.ndarray | None = None) -> None:
        try:
            arr = np.array(costs, dtype=float, copy=True)
        except (TypeError, ValueError):
            raise ValueError("costs must be a 2-D numeric array of costmap values") from None
        if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] < 1:
            raise ValueError(f"costs must be a non-empty 2-D array (rows, cols); got shape {arr.shape}")
        _check_costs(arr, "costs")
        try:
            res = float(resolution)
        except (TypeError, ValueError):
            raise ValueError(f"resolution must be a number of metres, got {resolution!r}") from None
        if not math.isfinite(res) or res <= 0:
            raise ValueError(f"resolution must be a positive, finite number of metres; got {resolution!r}")
        try:
            ox, oy = (float(v) for v in origin)
        except (TypeError, ValueError):
            raise ValueError(f"origin must be (x, y) in metres, got {origin!r}") from None
        if not (math.isfinite(ox) and math.isfinite(oy)):
            raise ValueError(f"origin must be finite, got {origin!r}")
        self._costs = arr
        self._m = _multipliers_of(arr)
        self._res = res
        self._origin = (ox, oy)
        self._version = 0
        # change record: (version, sorted unique flat cells changed by that version), oldest first;
        # it covers every change after version self._base
        self._log: list[tuple[int, np.ndarray]] = []
        self._base = 0
        self._logged = 0  # cells in the record
        self._flat_dtype = np.int32 if arr.size < 2**31 else np.int64
        self._cursors: weakref.WeakSet[ChangeCursor] = weakref.WeakSet()
        self._polygons: tuple[np.ndarray, ...] | None = None
        self._polygon_costs: np.ndarray | None = None
        if polygons is not None:
            self._polygons = tuple(np.array(p, dtype=float).reshape(-1, 2) for p in polygons)
            for i, p in enumerate(self._polygons):
                if len(p) < 3 or not np.all(np.isfinite(p)):
                    raise ValueError(f"polygons[{i}] needs at least 3 finite vertices (m)")
            self.set_polygon_costs(np.zeros(len(self._polygons)) if polygon_costs is None else polygon_costs)
        elif polygon_costs is not None:
            raise ValueError("polygon_costs given without polygons")

    @classmethod
    def _adopt(cls, costs: np.ndarray, resolution: float, origin: tuple[float, float],
               polygons: Sequence[np.ndarray] | None = None,
               polygon_costs: np.ndarray | None = None, *,
               packed_polygons: tuple[np.ndarray, np.ndarray] | None = None,
               multipliers: np.ndarray | None = None) -> "GridCostField":
        """Internal: a field that takes ``costs`` (float64, C-contiguous, validated by the caller's
        construction) without copying it; saves a grid-sized copy when building large costmaps.

        ``packed_polygons``, instead of ``polygons``: ``(coords, offsets)`` as
        :func:`vegplan.geometry.raster.pack_vertices` gives them; the field then holds views of
        ``coords`` (checked at once, with the constructor's error). ``multipliers``, when given,
        are ``time_multiplier(costs)`` computed by a caller that vouches for ``costs`` being in
        ``[0, 254]``: neither is checked or computed again."""
        if packed_polygons is not None and polygons is not None:
            raise ValueError("give polygons or packed_polygons, not both")
        packed = packed_polygons is not None
        obj = cls(np.zeros((1, 1)), resolution, origin, polygons, None if packed else polygon_costs)
        if packed_polygons is not None:
            coords, offsets = np.asarray(packed_polygons[0], dtype=float), np.asarray(packed_polygons[1])
            n = offsets.size - 1
            bad = np.diff(offsets) < 3
            if coords.size:
                nonfinite = ~np.all(np.isfinite(coords), axis=1)
                bad[np.searchsorted(offsets, np.flatnonzero(nonfinite), side="right") - 1] = True
            if bad.any():
                raise ValueError(f"polygons[{int(np.argmax(bad))}] needs at least 3 finite vertices (m)")
            obj._polygons = tuple(coords[offsets[i]:offsets[i + 1]] for i in range(n))
            obj.set_polygon_costs(np.zeros(n) if polygon_costs is None else polygon_costs)
        if multipliers is None:
            _check_costs(costs, "costs")
            multipliers = _multipliers_of(costs)
        obj._costs = costs
        obj._m = multipliers
        obj._flat_dtype = np.int32 if costs.size < 2**31 else np.int64
        return obj

    def __getstate__(self) -> dict:
        # cursors belong to this object: a pickled (or deep-copied) field starts with none
        state = self.__dict__.copy()
        del state["_cursors"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._cursors = weakref.WeakSet()

    # -- basic properties -------------------------------------------------------------------
    @property
    def costs(self) -> np.ndarray:
        """Read-only view of the costmap values ``(rows, cols)``."""
        v = self._costs.view()
        v.setflags(write=False)
        return v

    @property
    def multipliers(self) -> np.ndarray:
        """Read-only view of the time multipliers ``m(c)`` (``inf`` for lethal cells)."""
        v = self._m.view()
        v.setflags(write=False)
        return v

    @property
    def shape(self) -> tuple[int, int]:
        return self._costs.shape  # type: ignore[return-value]

    @property
    def resolution(self) -> float:
        """Cell side in metres."""
        return self._res

    @property
    def origin(self) -> tuple[float, float]:
        """World coordinates (m) of the grid's lower-left corner."""
        return self._origin

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of the grid in metres."""
        r, c = self.shape
        ox, oy = self._origin
        return (ox, oy, ox + c * self._res, oy + r * self._res)

    @property
    def version(self) -> int:
        """Incremented by every :meth:`set_costs` that changed at least one cell."""
        return self._version

    def copy(self) -> "GridCostField":
        """An independent copy with the same costs (and polygons) and an empty change record."""
        return GridCostField(self._costs, self._res, self._origin, self._polygons, self._polygon_costs)

    # -- polygons -----------------------------------------------------------------------------
    @property
    def polygons(self) -> tuple[np.ndarray, ...] | None:
        """The obstacle polygons behind the raster, ``(K, 2)`` vertices in metres each, or ``None``
        for a plain grid. Planners with an oriented footprint check it against the lethal ones."""
        return self._polygons

    @property
    def polygon_costs(self) -> np.ndarray | None:
        """Current cost of each polygon (costmap units, read-only), or ``None``."""
        if self._polygon_costs is None:
            return None
        v = self._polygon_costs.view()
        v.setflags(write=False)
        return v

    def set_polygon_costs(self, costs: Sequence[float] | np.ndarray) -> None:
        """Set the current cost of every polygon (costmap units); the raster is not touched."""
        if self._polygons is None:
            raise ValueError("this field carries no polygons")
        c = np.array(costs, dtype=float).ravel()
        if c.shape != (len(self._polygons),):
            raise ValueError(f"need one cost per polygon ({len(self._polygons)}), got {c.size}")
        _check_costs(c, "polygon costs")
        self._polygon_costs = c

    def lethal_polygons(self) -> tuple[np.ndarray, ...]:
        """The polygons whose current cost is lethal (empty when the field has none)."""
        if self._polygons is None or self._polygon_costs is None:
            return ()
        return tuple(p for p, c in zip(self._polygons, self._polygon_costs) if c >= LETHAL)

    # -- coordinates ------------------------------------------------------------------------
    def in_bounds(self, row: int, col: int) -> bool:
        r, c = self.shape
        return 0 <= row < r and 0 <= col < c

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        """The ``(row, col)`` containing world point ``(x, y)`` (m); may be out of bounds."""
        ox, oy = self._origin
        return (int(math.floor((y - oy) / self._res)), int(math.floor((x - ox) / self._res)))

    def cell_center(self, row: int, col: int) -> tuple[float, float]:
        """World coordinates (m) of the centre of cell ``(row, col)``."""
        ox, oy = self._origin
        return (ox + (col + 0.5) * self._res, oy + (row + 0.5) * self._res)

    def cell_centers(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """``(N, 2)`` world coordinates (m) of the centres of the given cells."""
        ox, oy = self._origin
        return np.column_stack([ox + (np.asarray(cols) + 0.5) * self._res,
                                oy + (np.asarray(rows) + 0.5) * self._res])

    def is_lethal(self, row: int, col: int) -> bool:
        """True for a lethal cell or a cell outside the grid."""
        return not self.in_bounds(row, col) or self._costs[row, col] >= LETHAL

    # -- costs ------------------------------------------------------------------------------
    def move_cost(self, a: tuple[int, int], b: tuple[int, int]) -> float:
        """Cost of the 8-neighbour move from cell ``a`` to cell ``b`` (``(row, col)`` each).

        Returns ``step * resolution * (m(a) + m(b)) / 2``; ``inf`` when either end is lethal or
        out of bounds, or when a diagonal move would cut a lethal corner.

        Raises
        ------
        ValueError
            If ``a`` and ``b`` are not 8-neighbours.
        """
        (ra, ca), (rb, cb) = a, b
        dr, dc = rb - ra, cb - ca
        if max(abs(dr), abs(dc)) != 1:
            raise ValueError(f"cells {a} and {b} are not 8-neighbours")
        if self.is_lethal(ra, ca) or self.is_lethal(rb, cb):
            return math.inf
        step = 1.0
        if dr != 0 and dc != 0:
            if self.is_lethal(ra, cb) or self.is_lethal(rb, ca):
                return math.inf
            step = SQRT2
        return float(step * self._res * (self._m[ra, ca] + self._m[rb, cb]) / 2.0)

    def segment_cost(self, p: Sequence[float], q: Sequence[float]) -> float:
        """Line integral of the time multiplier along the straight segment ``p -> q`` (m).

        The multiplier is piecewise constant over cells, so the integral is exact: the sum over
        the cells the segment crosses of (length inside the cell) * m(cell), computed by the
        compiled kernel that the sampling planner's motion costs use too
        (``vegplan._costkernels.segment_integral``). A segment that runs
        along a cell edge takes the larger multiplier of the two cells; one that passes through a
        cell corner is infinite if any of the four cells at that corner is lethal (no squeezing
        between diagonal obstacles, as on the grid). Leaving the grid is infinite.

        Returns
        -------
        float
            Seconds at 1 m/s (metres of open ground).
        """
        from vegplan._costkernels import segment_integral  # numba loads when a segment is first priced

        ox, oy = self._origin
        return float(segment_integral(self._m, self._res, float(ox), float(oy), float(p[0]), float(p[1]),
                                      float(q[0]), float(q[1])))

    def path_cost(self, path: np.ndarray | Sequence[Sequence[float]]) -> float:
        """Cost of a polyline ``(N, 2)`` (m): the sum of :meth:`segment_cost` over its segments.

        A single point costs 0 if it is on a passable cell, ``inf`` otherwise; an empty path
        costs ``inf``.
        """
        from vegplan._costkernels import path_integral

        pts = np.ascontiguousarray(np.asarray(path, dtype=float).reshape(-1, 2))
        if len(pts) == 0:
            return math.inf
        if len(pts) == 1:
            return self.segment_cost(pts[0], pts[0])
        ox, oy = self._origin
        return float(path_integral(self._m, self._res, float(ox), float(oy), pts))

    # -- changes ----------------------------------------------------------------------------
    def set_costs(self, rows: Iterable[int] | np.ndarray, cols: Iterable[int] | np.ndarray,
                  values: float | Iterable[float] | np.ndarray) -> int:
        """Set the cost of cells ``(rows[i], cols[i])`` to ``values[i]`` (costmap units).

        Records the cells whose value actually changed and bumps :attr:`version` if any did. A cell
        given more than once takes its last value, as in numpy assignment.

        Returns
        -------
        int
            The number of cells whose cost changed.

        Raises
        ------
        ValueError
            For cells out of bounds, indices that are not integers (floats are refused, not
            truncated), mismatched lengths, or values outside ``[0, 254]``/NaN.
        """
        r, c = _cell_indices(rows, "rows"), _cell_indices(cols, "cols")
        if r.shape != c.shape:
            raise ValueError(f"rows and cols must have the same length; got {r.size} and {c.size}")
        v = np.broadcast_to(np.asarray(values, dtype=float), r.shape).ravel()
        _check_costs(v, "values")
        nr, nc = self.shape
        if r.size and (r.min() < 0 or r.max() >= nr or c.min() < 0 or c.max() >= nc):
            raise ValueError(f"cells out of bounds of a {nr} x {nc} grid")
        flat = r * nc + c
        if flat.size > 1 and not bool(np.all(flat[1:] > flat[:-1])):  # not already unique and sorted
            flat, v = self._last_writes(flat, v)
        cur = self._costs.ravel()
        changed = cur[flat] != v
        flat, v = flat[changed], v[changed]
        if flat.size == 0:
            return 0
        cur[flat] = v
        self._m.ravel()[flat] = time_multiplier(v)
        self._record(flat)
        return int(flat.size)

    def _last_writes(self, flat: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The last write to each cell (as numpy assignment does), sorted by cell."""
        k = flat.size
        if k * 16 < self._costs.size:  # few cells: a sort of the input is cheaper than a grid scratch
            order = np.argsort(flat, kind="stable")
            f = flat[order]
            last = np.r_[f[1:] != f[:-1], True]
            return f[last], v[order[last]]
        # many cells: a grid-sized scratch (only its touched pages cost) holding the index of each
        # cell's last write, then the cells in order by a mask
        pos = np.empty(self._costs.size, dtype=np.int64)
        pos[flat] = np.arange(k)  # sequential: the last write of a repeated index wins
        mask = np.zeros(self._costs.size, dtype=bool)
        mask[flat] = True
        out = np.flatnonzero(mask)
        return out, v[pos[out]]

    # -- the change record --------------------------------------------------------------------
    def _record(self, flat: np.ndarray) -> None:
        """Internal (also for :class:`~vegplan.costmap.ScenarioCostmap`, which writes the costs and
        multipliers in place): a new version whose changed cells are ``flat`` (sorted, unique)."""
        self._version += 1
        self._log.append((self._version, flat.astype(self._flat_dtype, copy=False)))
        self._logged += flat.size
        self._trim()

    def _trim(self) -> None:
        """Drop the entries every live cursor has read; with no live cursor, the oldest beyond
        about one grid's worth of cells (the newest entry always stays)."""
        versions = [cur.version for cur in self._cursors]
        if versions:
            upto = min(versions)
            while self._log and self._log[0][0] <= upto:
                self._drop_oldest()
        else:
            while len(self._log) > 1 and self._logged > self._costs.size:
                self._drop_oldest()

    def _drop_oldest(self) -> None:
        v, f = self._log.pop(0)
        self._base = v
        self._logged -= f.size

    def _union_since(self, version: int) -> np.ndarray:
        """Sorted unique flat cells changed after ``version`` (which the record reaches back to)."""
        parts = [f for v, f in self._log if v > version]
        if not parts:
            return np.empty(0, dtype=np.int64)
        if len(parts) == 1:
            return parts[0].astype(np.int64)
        total = sum(p.size for p in parts)
        if total * 16 < self._costs.size:
            return np.unique(np.concatenate(parts)).astype(np.int64)
        mask = np.zeros(self._costs.size, dtype=bool)  # linear: a mask instead of a sort
        for p in parts:
            mask[p] = True
        return np.flatnonzero(mask)

    def _rows_cols(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return _rows_cols_of(flat, self.shape[1])

    @property
    def oldest_version(self) -> int:
        """The oldest version :meth:`changes_since` still answers for (the record reaches back to it)."""
        return self._base

    def changes_since(self, version: int) -> tuple[np.ndarray, np.ndarray]:
        """Cells changed after :attr:`version` was ``version``, as ``(rows, cols)`` (unique, sorted).

        Raises
        ------
        ValueError
            If the record no longer reaches back to ``version`` (it was trimmed, see the class
            notes); read changes with a :class:`ChangeCursor` to keep them.
        """
        version = int(version)
        if version < self._base:
            raise ValueError(f"the change record no longer reaches back to version {version}: the oldest "
                             f"version still recorded is {self._base} (current {self._version}); "
                             "read changes with change_cursor() to keep them")
        return self._rows_cols(self._union_since(version))

    def change_cursor(self) -> "ChangeCursor":
        """A reader of the change record positioned at the current :attr:`version`.

        The field holds its cursors weakly: a cursor that is dropped (or closed) no longer holds
        back the trimming of the record.
        """
        cur = ChangeCursor(self)
        self._cursors.add(cur)
        return cur

    def __repr__(self) -> str:
        r, c = self.shape
        return f"GridCostField({r} x {c}, resolution={self._res} m, origin={self._origin}, version={self._version})"


class ChangeCursor:
    """A reader of a :class:`GridCostField`'s change record (from :meth:`GridCostField.change_cursor`).

    Each :meth:`read` returns the cells changed since the previous read (or since the cursor was
    made) and moves the cursor to the field's current version; the field then drops the record's
    entries that every live cursor has read.

    Examples
    --------
    >>> f = GridCostField(np.zeros((3, 3)))
    >>> cur = f.change_cursor()
    >>> f.set_costs([2, 0], [1, 0], 50.0)
    2
    >>> cur.pending()
    2
    >>> rows, cols = cur.read()
    >>> rows.tolist(), cols.tolist(), cur.version, cur.pending()
    ([0, 2], [0, 1], 1, 0)
    """

    __slots__ = ("_field", "_version", "__weakref__")

    def __init__(self, field: GridCostField) -> None:
        self._field: GridCostField | None = field
        self._version = field.version

    @property
    def version(self) -> int:
        """The field version this cursor has read up to."""
        return self._version

    def _live(self) -> GridCostField:
        if self._field is None:
            raise ValueError("this change cursor is closed")
        return self._field

    def pending(self) -> int:
        """An upper bound of the number of cells changed since the last read (cheap: the sum of the
        sizes of the record's entries not read yet; a cell changed twice counts twice)."""
        f = self._live()
        return int(sum(fl.size for v, fl in f._log if v > self._version))

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """``(rows, cols)`` of the cells changed since the last read (unique, sorted by flat index
        ``row * cols + col``), then advance to the field's current version."""
        f = self._live()
        flat = f._union_since(self._version)
        self._version = f.version
        f._trim()
        return f._rows_cols(flat)

    def close(self) -> None:
        """Stop reading: the cursor no longer holds back the record's trimming (idempotent)."""
        f = self._field
        if f is not None:
            f._cursors.discard(self)
            self._field = None
            f._trim()

    def __repr__(self) -> str:
        state = "closed" if self._field is None else f"version={self._version}"
        return f"ChangeCursor({state})"
