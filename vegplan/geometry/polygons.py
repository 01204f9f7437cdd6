"""Shapely polygons from vertex sequences, built at once (shapely and numpy only: the scenario
loader uses it, so it must not bring FCL or numba in)."""

from __future__ import annotations

from itertools import chain
from typing import Sequence

import numpy as np
import shapely

__all__ = ["polygons_of_vertices"]


def polygons_of_vertices(vertices: Sequence[Sequence[Sequence[float]] | np.ndarray]) -> np.ndarray:
    """Shapely polygons (an object array) of vertex sequences ``[(x, y), ...]`` (m, not closed:
    the first vertex is not repeated), in the order given, each ring closed as
    ``Polygon(vertices)`` closes it; no per-polygon Python cost beyond reading the vertices."""
    if not vertices:
        return np.empty(0, dtype=object)
    counts = np.fromiter((len(v) for v in vertices), dtype=np.intp, count=len(vertices))
    try:
        coords = np.fromiter(chain.from_iterable(chain.from_iterable(vertices)), dtype=float,
                             count=2 * int(counts.sum())).reshape(-1, 2)
    except ValueError:  # a vertex that is not a pair
        coords = np.asarray([xy for v in vertices for xy in v], dtype=float).reshape(-1, 2)
    starts = np.cumsum(counts) - counts
    closed = np.insert(coords, np.cumsum(counts), coords[starts], axis=0)
    if not np.isfinite(closed).all():  # a NaN ring reads as not closed to from_ragged_array
        return shapely.polygons(shapely.linearrings(closed, indices=np.repeat(np.arange(len(vertices)), counts + 1)))
    ring_offsets = np.zeros(len(vertices) + 1, dtype=np.int64)
    np.cumsum(counts + 1, out=ring_offsets[1:])
    # one exterior ring per polygon: the same polygons as linearrings + polygons, built in one call
    return shapely.from_ragged_array(shapely.GeometryType.POLYGON, closed,
                                     (ring_offsets, np.arange(len(vertices) + 1, dtype=np.int64)))
