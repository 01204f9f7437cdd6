"""Rasterising polygon obstacles onto the grid (DESIGN "Geometry", grid raster).

A cell belongs to an obstacle when a disk of radius ``radius`` (m) at the cell centre overlaps
the polygon, i.e. when the centre lies within ``radius`` of the polygon (inside counts as
distance 0). It is computed once per scenario, so that a change of one obstacle's cost touches
exactly its cells, by a numba kernel over each polygon's bounding box of cells: an even-odd
inside test along each row of cell centres, and for the centres outside, the squared distance to
the polygon's edges against ``radius ** 2``. This agrees with shapely's ``dwithin`` except for
centres whose distance rounds differently at exactly ``radius`` (the tests hold it to that).
"""

from __future__ import annotations

import math
from itertools import chain
from typing import NamedTuple, Sequence

import numpy as np
import shapely
from numba import njit

from ..costs import _empty_grid

__all__ = ["PackedRaster", "obstacle_cells", "obstacle_cells_packed", "pack_vertices", "rings_raster"]


def _edges(polygons: Sequence[shapely.Geometry]) -> tuple[np.ndarray, np.ndarray]:
    """Edges ``(E, 4)`` (x0, y0, x1, y1 in m) of every ring of every polygon, grouped by polygon,
    and the polygon offsets ``(n + 1,)`` into them."""
    n = len(polygons)
    geoms = np.asarray(list(polygons), dtype=object) if n else np.empty(0, dtype=object)
    parts, poly_of_part = shapely.get_parts(geoms, return_index=True)
    rings, part_of_ring = shapely.get_rings(parts, return_index=True)
    coords, ring_of_coord = shapely.get_coordinates(rings, return_index=True)
    same = ring_of_coord[:-1] == ring_of_coord[1:]  # rings are closed: consecutive points are edges
    edges = np.column_stack([coords[:-1][same], coords[1:][same]]) if coords.size else np.empty((0, 4))
    owner = poly_of_part[part_of_ring[ring_of_coord[:-1][same]]] if coords.size else np.empty(0, np.int64)
    order = np.argsort(owner, kind="stable")
    edges = np.ascontiguousarray(edges[order], dtype=np.float64)
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(owner, minlength=n), out=offsets[1:])
    return edges, offsets


@njit(cache=True, inline="always")
def _row_edges(edges: np.ndarray, e0: int, e1: int, y: float, r: float, xs: np.ndarray, near: np.ndarray,
               nlo: np.ndarray, nhi: np.ndarray, ndy: np.ndarray) -> tuple[int, int]:
    """For the row of centres at ``y``: the x of the edges' crossings of it into ``xs`` (NaN ones
    left out) and the edges within ``r`` of it into ``near`` (with their boxes: x from ``nlo`` to
    ``nhi``, ``ndy`` off the row); returns how many of each."""
    nx = 0
    nn = 0
    for e in range(e0, e1):
        xa, ya, xb, yb = edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
        if (ya > y) != (yb > y):
            xc = (xb - xa) * (y - ya) / (yb - ya) + xa
            if xc == xc:  # a NaN crossing is never to the right of a centre
                xs[nx] = xc
                nx += 1
        if min(ya, yb) - r <= y <= max(ya, yb) + r:
            near[nn] = e
            nlo[nn] = min(xa, xb)
            nhi[nn] = max(xa, xb)
            ndy[nn] = max(min(ya, yb) - y, y - max(ya, yb), 0.0)
            nn += 1
    return nx, nn


@njit(cache=True, inline="always")
def _sort_prefix(xs: np.ndarray, nx: int) -> None:
    """Insertion sort of ``xs[:nx]``: a row crosses few edges."""
    for a in range(1, nx):
        v = xs[a]
        b = a - 1
        while b >= 0 and xs[b] > v:
            xs[b + 1] = xs[b]
            b -= 1
        xs[b + 1] = v


@njit(cache=True, inline="always")
def _columns(nlo: np.ndarray, nhi: np.ndarray, nn: int, c0: int, c1: int, r: float, res: float, ox: float) -> tuple[int, int]:
    """The columns within ``r`` + a cell, along x, of some near edge's box (the others pass no
    test: inside centres lie between crossings, which are points of near edges), within
    ``c0..c1``; the whole box when a box is not finite."""
    lo_x, hi_x = nlo[0], nhi[0]
    for j in range(1, nn):
        lo_x = min(lo_x, nlo[j])
        hi_x = max(hi_x, nhi[j])
    if not (math.isfinite(lo_x) and math.isfinite(hi_x)):
        return c0, c1
    return (max(c0, int(math.floor((lo_x - r - res - ox) / res - 0.5))),
            min(c1, int(math.ceil((hi_x + r + res - ox) / res - 0.5))))


@njit(cache=True, inline="always")
def _edge_within(edges: np.ndarray, near: np.ndarray, nlo: np.ndarray, nhi: np.ndarray, ndy: np.ndarray, j: int,
                 x: float, y: float, r2: float, reach2: float) -> bool:
    """Whether the centre ``(x, y)`` is within ``sqrt(r2)`` of near edge ``j`` (``False`` at once
    when the edge's box lies beyond ``sqrt(reach2)``)."""
    bx = max(nlo[j] - x, x - nhi[j], 0.0)
    if bx * bx + ndy[j] * ndy[j] > reach2:
        return False
    e = near[j]
    xa, ya, xb, yb = edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
    dx, dy = xb - xa, yb - ya
    px, py = x - xa, y - ya
    ll = dx * dx + dy * dy
    t = 0.0
    if ll > 0.0:
        t = (px * dx + py * dy) / ll
        t = min(max(t, 0.0), 1.0)
    qx, qy = px - t * dx, py - t * dy
    return bool(qx * qx + qy * qy <= r2)


@njit(cache=True)
def _raster(edges: np.ndarray, eoff: np.ndarray, boxes: np.ndarray, ncols: int, res: float, ox: float, oy: float,
            r2: float, out: np.ndarray, sstart: np.ndarray, slen: np.ndarray, sowner: np.ndarray) -> tuple[np.ndarray, int]:
    """Write each polygon's cells (sorted flat indices) into ``out``, and the same cells as row
    spans (runs of consecutive cells within one row, polygon by polygon, each polygon's in order)
    into ``sstart``, ``slen``, ``sowner`` (first cell, length, polygon); return the offsets per
    polygon and the number of spans. The arrays are long enough (see :func:`_packed`).
    ``boxes[i] = (r0, r1, c0, c1)`` (inclusive; empty if r1 < r0) bounds its candidates.

    Along each row of cell centres: the edges' crossings of the row (the even-odd rule, as PNPOLY:
    a centre is inside when an odd number of crossings lie to its right), sorted, are walked once
    left to right; a centre outside within ``r`` (less a rounding slack) of a crossing along the
    row is taken at once (the crossing is a point of an edge, which would pass the test); any
    other centre outside is tested against the edges within ``r`` of the row, skipping those whose
    bounding box lies farther than ``r`` (plus a rounding slack) from it (the segment lies in its
    box: the test could not pass), the edge that last passed first. Each test is the same
    arithmetic as the plain per-centre loop, so the cells are those of that loop, bit for bit."""
    n = boxes.shape[0]
    offsets = np.zeros(n + 1, dtype=np.int64)
    room = 64
    xs, near, nlo, nhi, ndy = (np.empty(room), np.empty(room, dtype=np.int64), np.empty(room), np.empty(room),
                               np.empty(room))
    k = 0
    ns = 0
    r = math.sqrt(r2)
    for i in range(n):
        e0, e1 = eoff[i], eoff[i + 1]
        if room < e1 - e0:
            room = 2 * (e1 - e0)
            xs, near, nlo, nhi, ndy = (np.empty(room), np.empty(room, dtype=np.int64), np.empty(room), np.empty(room),
                                       np.empty(room))
        c0, c1 = boxes[i, 2], boxes[i, 3]
        for row in range(boxes[i, 0], boxes[i, 1] + 1):
            y = oy + (row + 0.5) * res
            nx, nn = _row_edges(edges, e0, e1, y, r, xs, near, nlo, nhi, ndy)
            _sort_prefix(xs, nx)
            if nn == 0:  # no edge within r of the row (none crosses it): no cell
                continue
            ca, cb = _columns(nlo, nhi, nn, c0, c1, r, res, ox)
            p = 0
            last = 0
            prev = -2  # the column of the last cell written in this row
            for col in range(ca, cb + 1):
                x = ox + (col + 0.5) * res
                while p < nx and not x < xs[p]:
                    p += 1
                hit = (nx - p) % 2 == 1  # the crossings from p on lie to the right of x
                # rounding, in any distance computed here, stays far below this slack (m)
                slack = 1e-12 * (abs(x) + abs(y) + 1e3)
                if not hit and r > 0.0:
                    # a crossing is a point of an edge (within rounding): a centre that near one
                    # along the row is within r of that edge, which the test below would find
                    hit = (p < nx and xs[p] - x <= r - slack) or (p > 0 and x - xs[p - 1] <= r - slack)
                if not hit:
                    reach2 = (r + slack) * (r + slack)
                    for jj in range(nn):  # the edge that last passed first
                        j = jj + last
                        if j >= nn:
                            j -= nn
                        if _edge_within(edges, near, nlo, nhi, ndy, j, x, y, r2, reach2):
                            hit = True
                            last = j
                            break
                if hit:
                    c = row * ncols + col
                    out[k] = c
                    k += 1
                    if col == prev + 1:
                        slen[ns - 1] += 1
                    else:
                        sstart[ns] = c
                        slen[ns] = 1
                        sowner[ns] = i
                        ns += 1
                    prev = col

        offsets[i + 1] = k
    return offsets, ns


class PackedRaster(NamedTuple):
    """Every polygon's cells in one array, and the same cells as row spans.

    Attributes
    ----------
    cells : numpy.ndarray
        Sorted flat indices ``row * cols + col`` per polygon, concatenated: polygon ``i``'s are
        ``cells[offsets[i]:offsets[i + 1]]`` (``int32`` when the grid has fewer than 2**31 cells,
        else ``int64``).
    offsets : numpy.ndarray
        ``(n + 1,)`` ``int64``.
    span_start, span_length, span_owner : numpy.ndarray
        The cells as row spans (runs of consecutive cells within one row; a span never runs on
        into the next row), polygon by polygon and in order within each: first flat cell (the
        dtype of ``cells``), length in cells (``int32``) and polygon index (``int32``).
    """

    cells: np.ndarray
    offsets: np.ndarray
    span_start: np.ndarray
    span_length: np.ndarray
    span_owner: np.ndarray


def pack_vertices(vertices: Sequence[Sequence[Sequence[float]]]) -> tuple[np.ndarray, np.ndarray]:
    """Polygons' vertex sequences as one ``(N, 2)`` float array (m) and ``(n + 1,)`` ``int64``
    offsets into it: polygon ``i``'s vertices are ``coords[offsets[i]:offsets[i + 1]]``."""
    n = len(vertices)
    counts = np.fromiter((len(v) for v in vertices), dtype=np.int64, count=n)
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    total = int(offsets[-1])
    if total and set(map(len, chain.from_iterable(vertices))) != {2}:
        raise ValueError("polygon vertices must be (x, y) pairs (m)")
    flat = np.fromiter(chain.from_iterable(chain.from_iterable(vertices)), dtype=np.float64, count=2 * total)
    return flat.reshape(total, 2), offsets


def _ring_edges(coords: np.ndarray, voff: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_edges` of ``Polygon(v)`` for open rings of at least 3 vertices each (the caller
    checks): edge ``j`` of a polygon joins its vertices ``j`` and ``j + 1``, the last one back
    to the first, as shapely closes the ring."""
    nxt = np.arange(1, coords.shape[0] + 1, dtype=np.int64)
    if voff.size > 1:
        nxt[voff[1:] - 1] = voff[:-1]
    edges = np.empty((coords.shape[0], 4))
    edges[:, :2] = coords
    edges[:, 2:] = coords[nxt] if coords.shape[0] else coords
    return edges, voff


def _boxes(bounds: np.ndarray, shape: tuple[int, int], res: float, ox: float, oy: float,
           rad: float) -> np.ndarray:
    """The candidate cells of each polygon: centres within its bounds +- ``rad``, as
    ``(r0, r1, c0, c1)`` (inclusive; ``r1 = -1`` when none)."""
    rows, cols = shape
    n = bounds.shape[0]
    boxes = np.empty((n, 4), dtype=np.int64)
    with np.errstate(invalid="ignore"):
        ok = np.all(np.isfinite(bounds), axis=1)
        b = np.where(ok[:, None], bounds, 0.0)
        # the candidate cells as the shapely raster had them: centres within the bounds +- radius
        boxes[:, 2] = np.maximum(0, np.floor((b[:, 0] - rad - ox) / res - 0.5)).astype(np.int64)
        boxes[:, 3] = np.minimum(cols - 1, np.ceil((b[:, 2] + rad - ox) / res - 0.5)).astype(np.int64)
        boxes[:, 0] = np.maximum(0, np.floor((b[:, 1] - rad - oy) / res - 0.5)).astype(np.int64)
        boxes[:, 1] = np.minimum(rows - 1, np.ceil((b[:, 3] + rad - oy) / res - 0.5)).astype(np.int64)
    boxes[~ok, 1] = -1
    empty = (boxes[:, 1] < boxes[:, 0]) | (boxes[:, 3] < boxes[:, 2])
    boxes[empty, 0], boxes[empty, 1] = 0, -1
    return boxes


def _packed(edges: np.ndarray, eoff: np.ndarray, bounds: np.ndarray, shape: tuple[int, int], resolution: float,
            origin: tuple[float, float], radius: float) -> PackedRaster:
    rows, cols = shape
    ox, oy = float(origin[0]), float(origin[1])
    res = float(resolution)
    rad = float(radius)
    boxes = _boxes(bounds, shape, res, ox, oy, rad)
    nrow = boxes[:, 1] - boxes[:, 0] + 1  # 0 for an empty box
    width = boxes[:, 3] - boxes[:, 2] + 1
    room = int(np.sum(nrow * width))
    span_room = int(np.sum(nrow * ((width + 1) // 2)))  # a span and the gap after it: 2 cells
    dtype = np.int32 if rows * cols < 2**31 else np.int64
    # upper bounds: only the pages written become resident
    buf = _empty_grid(room, dtype)
    start, length, owner = _empty_grid(span_room, dtype), _empty_grid(span_room, np.int32), _empty_grid(span_room, np.int32)
    offsets, ns = _raster(edges, eoff, boxes, cols, res, ox, oy, rad * rad, buf, start, length, owner)
    for a, k in ((buf, int(offsets[-1])), (start, ns), (length, ns), (owner, ns)):
        a.resize(k, refcheck=False)  # in place (a realloc: no copy); nothing else refers to them
    return PackedRaster(buf, offsets, start, length, owner)


def rings_raster(coords: np.ndarray, vertex_offsets: np.ndarray, shape: tuple[int, int], resolution: float,
                 origin: tuple[float, float], radius: float) -> PackedRaster:
    """:func:`obstacle_cells_packed` of the polygons ``Polygon(coords[vertex_offsets[i]:vertex_offsets[i + 1]])``,
    and their row spans, without building shapely polygons.

    Parameters
    ----------
    coords : numpy.ndarray
        ``(N, 2)`` vertices (m) of every polygon, concatenated; each ring open (its first vertex
        not repeated), as :func:`pack_vertices` gives them.
    vertex_offsets : numpy.ndarray
        ``(n + 1,)`` offsets of each polygon's vertices in ``coords``.
    shape, resolution, origin, radius
        As in :func:`obstacle_cells` (cells, m, m, m).

    Returns
    -------
    PackedRaster
        The cells, bit for bit those of :func:`obstacle_cells_packed` on the shapely polygons.
    """
    coords = np.ascontiguousarray(coords, dtype=np.float64).reshape(-1, 2)
    voff = np.asarray(vertex_offsets, dtype=np.int64)
    n = voff.size - 1
    starts = voff[:-1]
    plain = not n or (int(np.diff(voff).min()) >= 3 and not np.all(coords[starts] == coords[voff[1:] - 1], axis=1).any())
    if not plain:  # a short or closed ring: shapely's rules (and errors) decide
        polys = [shapely.Polygon(coords[voff[i]:voff[i + 1]]) for i in range(n)]
        edges, eoff = _edges(polys)
        bounds = shapely.bounds(np.asarray(polys, dtype=object)).reshape(n, 4)
    else:
        edges, eoff = _ring_edges(coords, voff)
        bounds = np.empty((n, 4))
        if n:
            bounds[:, :2] = np.minimum.reduceat(coords, starts, axis=0)
            bounds[:, 2:] = np.maximum.reduceat(coords, starts, axis=0)
    return _packed(edges, eoff, bounds, shape, resolution, origin, radius)


def obstacle_cells_packed(polygons: Sequence[shapely.Geometry], shape: tuple[int, int], resolution: float,
                          origin: tuple[float, float], radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The cells of every polygon in one array: ``cells[offsets[i]:offsets[i + 1]]`` are polygon
    ``i``'s.

    Parameters are those of :func:`obstacle_cells`.

    Returns
    -------
    (cells, offsets) : (numpy.ndarray, numpy.ndarray)
        Sorted flat indices ``row * cols + col`` per polygon, concatenated (``int32`` when the grid
        has fewer than 2**31 cells, else ``int64``), and ``int64`` offsets ``(n + 1,)``.
    """
    n = len(polygons)
    edges, eoff = _edges(polygons)
    bounds = shapely.bounds(np.asarray(list(polygons), dtype=object)).reshape(n, 4) if n else np.empty((0, 4))
    packed = _packed(edges, eoff, bounds, shape, resolution, origin, radius)
    return packed.cells, packed.offsets


def obstacle_cells(polygons: Sequence[shapely.Polygon], shape: tuple[int, int], resolution: float,
                   origin: tuple[float, float], radius: float) -> list[np.ndarray]:
    """Flat cell indices covered by each polygon.

    Parameters
    ----------
    polygons : sequence of shapely.Polygon
        Obstacles in metres.
    shape : (int, int)
        ``(rows, cols)`` of the grid.
    resolution : float
        Cell side (m).
    origin : (float, float)
        Lower-left corner of the grid (m).
    radius : float
        Disk footprint radius (m), ``>= 0``.

    Returns
    -------
    list of numpy.ndarray
        For each polygon, the sorted flat indices ``row * cols + col`` (``int64``) of the cells
        whose centre is within ``radius`` of it.
    """
    cells, offsets = obstacle_cells_packed(polygons, shape, resolution, origin, radius)
    cells = cells.astype(np.int64)
    return [cells[offsets[i]:offsets[i + 1]] for i in range(len(offsets) - 1)]
