"""Oriented footprint queries against polygon obstacles with python-fcl.

Obstacles become FCL ``Convex`` prisms (a ``BVHModel`` is hollow, so a box inside it would not
collide). A non-convex polygon is split into triangles by a constrained Delaunay triangulation,
whose union is exactly the polygon, so that overlap stays exact. Queries go through a broad-phase
``DynamicAABBTreeCollisionManager``.
"""

from __future__ import annotations

import math
from typing import Sequence

import fcl
import numpy as np
import shapely
from shapely.geometry import Polygon

from .footprint import HUSKY, Footprint

__all__ = ["Footprint", "HUSKY", "CollisionWorld", "convex_parts"]

_PRISM_HALF_HEIGHT = 1.0  # m; the world is planar, the prism only has to contain the footprint
_MAX_CONTACTS = 100_000


def convex_parts(poly: Polygon) -> list[np.ndarray]:
    """Split a simple polygon into convex pieces whose union is the polygon.

    A convex polygon is returned whole; otherwise its constrained Delaunay triangles.
    """
    poly = shapely.normalize(poly)
    hull = poly.convex_hull
    if abs(hull.area - poly.area) <= 1e-12 * max(1.0, poly.area):
        return [np.asarray(hull.exterior.coords)[:-1]]
    tris = shapely.constrained_delaunay_triangles(poly)
    return [np.asarray(t.exterior.coords)[:-1] for t in shapely.get_parts(tris)]


def _prism(xy: np.ndarray) -> fcl.Convex:
    """An FCL convex prism over a convex polygon (counter-clockwise or not)."""
    xy = np.asarray(xy, dtype=float)
    if _signed_area(xy) < 0:
        xy = xy[::-1]
    n = len(xy)
    verts = np.vstack([np.column_stack([xy, np.full(n, -_PRISM_HALF_HEIGHT)]),
                       np.column_stack([xy, np.full(n, _PRISM_HALF_HEIGHT)])])
    faces: list[int] = [n, *range(n - 1, -1, -1), n, *range(n, 2 * n)]
    for i in range(n):
        j = (i + 1) % n
        faces += [4, i, j, n + j, n + i]
    return fcl.Convex(verts, n + 2, np.array(faces, dtype=np.int64))


def _signed_area(xy: np.ndarray) -> float:
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


class CollisionWorld:
    """Polygon obstacles as FCL prisms in a broad-phase manager.

    Parameters
    ----------
    polygons : sequence of shapely.Polygon
        Obstacles (m); their index in this sequence is what queries return.
    footprint : Footprint
        The robot's footprint (default :data:`HUSKY`).

    Examples
    --------
    >>> from shapely.geometry import box
    >>> w = CollisionWorld([box(1, -1, 2, 1), box(5, 5, 6, 6)])
    >>> w.overlapping(1.2, 0.0, 0.0)
    (0,)
    >>> w.overlapping(3.0, 0.0, 0.0)
    ()
    """

    def __init__(self, polygons: Sequence[Polygon], footprint: Footprint = HUSKY) -> None:
        self.footprint = footprint
        self._owner: dict[int, int] = {}
        self._objects: list[fcl.CollisionObject] = []
        for i, poly in enumerate(polygons):
            for part in convex_parts(poly):
                geom = _prism(part)
                self._owner[id(geom)] = i
                self._objects.append(fcl.CollisionObject(geom, fcl.Transform()))
        self._n = len(polygons)
        self._manager = fcl.DynamicAABBTreeCollisionManager()
        if self._objects:
            self._manager.registerObjects(self._objects)
        self._manager.setup()
        self._box = fcl.CollisionObject(fcl.Box(footprint.length, footprint.width, 0.5), fcl.Transform())

    def __len__(self) -> int:
        return self._n

    def _query(self, obj: fcl.CollisionObject) -> tuple[int, ...]:
        if not self._objects:
            return ()
        req = fcl.CollisionRequest(num_max_contacts=_MAX_CONTACTS, enable_contact=False)
        data = fcl.CollisionData(request=req)
        self._manager.collide(obj, data, fcl.defaultCollisionCallback)
        hits = set()
        for c in data.result.contacts:
            for g in (c.o1, c.o2):
                k = self._owner.get(id(g))
                if k is not None:
                    hits.add(k)
        return tuple(sorted(hits))

    def overlapping(self, x: float, y: float, yaw: float) -> tuple[int, ...]:
        """Indices of the obstacles the footprint at pose ``(x, y, yaw)`` (m, rad) overlaps."""
        half = 0.5 * yaw
        self._box.setTransform(fcl.Transform(np.array([math.cos(half), 0.0, 0.0, math.sin(half)]),
                                             np.array([x, y, 0.0])))
        return self._query(self._box)

    def collides(self, x: float, y: float, yaw: float, among: frozenset[int] | None = None) -> bool:
        """True if the footprint at ``(x, y, yaw)`` overlaps any obstacle (or any in ``among``)."""
        hits = self.overlapping(x, y, yaw)
        return bool(hits) if among is None else any(h in among for h in hits)

    def disk_overlapping(self, x: float, y: float, radius: float) -> tuple[int, ...]:
        """Indices of the obstacles a disk of ``radius`` (m) at ``(x, y)`` overlaps (an FCL
        cylinder against the prisms: the independent oracle for the grid raster)."""
        cyl = fcl.CollisionObject(fcl.Cylinder(radius, 0.5), fcl.Transform(np.array([x, y, 0.0])))
        return self._query(cyl)
