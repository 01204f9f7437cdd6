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
from typing import Sequence

import numpy as np
import shapely
from numba import njit

__all__ = ["obstacle_cells", "obstacle_cells_packed"]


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


@njit(cache=True)
def _raster(edges, eoff, boxes, ncols, res, ox, oy, r2, out):
    """Write each polygon's cells (sorted flat indices) into ``out``; return the offsets per
    polygon. ``boxes[i] = (r0, r1, c0, c1)`` (inclusive; empty if r1 < r0) bounds its candidates."""
    n = boxes.shape[0]
    offsets = np.zeros(n + 1, dtype=np.int64)
    xs = np.empty(64)
    near = np.empty(64, dtype=np.int64)
    k = 0
    r = math.sqrt(r2)
    for i in range(n):
        e0, e1 = eoff[i], eoff[i + 1]
        ne = e1 - e0
        if xs.size < ne:
            xs = np.empty(2 * ne)
            near = np.empty(2 * ne, dtype=np.int64)
        r0, r1, c0, c1 = boxes[i, 0], boxes[i, 1], boxes[i, 2], boxes[i, 3]
        for row in range(r0, r1 + 1):
            y = oy + (row + 0.5) * res
            # crossings of the row of centres (even-odd rule, as PNPOLY) and the edges within reach
            nx = 0
            nn = 0
            for e in range(e0, e1):
                xa, ya, xb, yb = edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
                if (ya > y) != (yb > y):
                    xs[nx] = (xb - xa) * (y - ya) / (yb - ya) + xa
                    nx += 1
                if min(ya, yb) - r <= y <= max(ya, yb) + r:
                    near[nn] = e
                    nn += 1
            for col in range(c0, c1 + 1):
                x = ox + (col + 0.5) * res
                inside = False
                for j in range(nx):
                    if x < xs[j]:
                        inside = not inside
                hit = inside
                if not hit:
                    for j in range(nn):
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
                        if qx * qx + qy * qy <= r2:
                            hit = True
                            break
                if hit:
                    out[k] = row * ncols + col
                    k += 1
        offsets[i + 1] = k
    return offsets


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
    rows, cols = shape
    ox, oy = origin
    res = float(resolution)
    rad = float(radius)
    n = len(polygons)
    edges, eoff = _edges(polygons)
    bounds = shapely.bounds(np.asarray(list(polygons), dtype=object)).reshape(n, 4) if n else np.empty((0, 4))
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
    room = int(np.sum(np.where(empty, 0, (boxes[:, 1] - boxes[:, 0] + 1) * (boxes[:, 3] - boxes[:, 2] + 1))))
    dtype = np.int32 if rows * cols < 2**31 else np.int64
    buf = np.empty(room, dtype=dtype)  # an upper bound: only the pages written become resident
    offsets = _raster(edges, eoff, boxes, cols, res, float(ox), float(oy), rad * rad, buf)
    return buf[:offsets[-1]].copy(), offsets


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
