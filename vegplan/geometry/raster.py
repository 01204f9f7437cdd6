"""Rasterising polygon obstacles onto the grid (DESIGN "Geometry", grid raster).

A cell belongs to an obstacle when a disk of radius ``radius`` (m) at the cell centre overlaps
the polygon, i.e. when the centre lies within ``radius`` of the polygon (inside counts as
distance 0). This is exact (shapely's point-polygon distance), vectorised, and computed once per
scenario, so that a change of one obstacle's cost touches exactly its cells.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import shapely

__all__ = ["obstacle_cells"]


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
        For each polygon, the sorted flat indices ``row * cols + col`` of the cells whose centre
        is within ``radius`` of it.
    """
    rows, cols = shape
    ox, oy = origin
    out: list[np.ndarray] = []
    for poly in polygons:
        xmin, ymin, xmax, ymax = poly.bounds
        c0 = max(0, int(math.floor((xmin - radius - ox) / resolution - 0.5)))
        c1 = min(cols - 1, int(math.ceil((xmax + radius - ox) / resolution - 0.5)))
        r0 = max(0, int(math.floor((ymin - radius - oy) / resolution - 0.5)))
        r1 = min(rows - 1, int(math.ceil((ymax + radius - oy) / resolution - 0.5)))
        if c1 < c0 or r1 < r0:
            out.append(np.empty(0, dtype=np.int64))
            continue
        rr, cc = np.mgrid[r0:r1 + 1, c0:c1 + 1]
        rr, cc = rr.ravel(), cc.ravel()
        xs = ox + (cc + 0.5) * resolution
        ys = oy + (rr + 0.5) * resolution
        pts = shapely.points(xs, ys)
        shapely.prepare(poly)
        if radius > 0:
            hit = shapely.dwithin(poly, pts, radius)
        else:
            hit = shapely.intersects(poly, pts)
        out.append(np.sort(rr[hit].astype(np.int64) * cols + cc[hit]))
    return out
