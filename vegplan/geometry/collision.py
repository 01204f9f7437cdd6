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

__all__ = ["Footprint", "HUSKY", "CollisionWorld", "convex_parts", "convex_parts_all"]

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


def convex_parts_all(polygons: Sequence[Polygon] | np.ndarray) -> list[list[np.ndarray]]:
    """:func:`convex_parts` of every polygon, computed at once with shapely 2's array functions.

    Returns
    -------
    list of list of (k, 2) numpy.ndarray
        Per polygon, its convex parts' vertices (m), exactly those :func:`convex_parts` gives.
    """
    geoms = np.empty(len(polygons), dtype=object)
    geoms[:] = list(polygons)
    if not len(geoms):
        return []
    geoms = shapely.normalize(geoms)
    hulls = shapely.convex_hull(geoms)
    area = shapely.area(geoms)
    convex = (np.abs(shapely.area(hulls) - area) <= 1e-12 * np.maximum(1.0, area)) \
        & (shapely.get_type_id(hulls) == shapely.GeometryType.POLYGON)
    out: list[list[np.ndarray]] = [[] for _ in range(len(geoms))]
    ci = np.flatnonzero(convex)
    if len(ci):
        xy, idx = shapely.get_coordinates(shapely.get_exterior_ring(hulls[ci]), return_index=True)
        for k, ring in zip(ci, np.split(xy, np.flatnonzero(np.diff(idx)) + 1)):
            out[int(k)] = [ring[:-1]]
    ni = np.flatnonzero(~convex)
    if len(ni):
        tris, owner = shapely.get_parts(shapely.constrained_delaunay_triangles(geoms[ni]), return_index=True)
        if len(tris):
            xy, idx = shapely.get_coordinates(shapely.get_exterior_ring(tris), return_index=True)
            for k, ring in zip(owner, np.split(xy, np.flatnonzero(np.diff(idx)) + 1)):
                out[int(ni[k])].append(ring[:-1])
    for k in ni:  # a degenerate hull (not a polygon): the one-by-one path, which raises as before
        if not out[int(k)] and shapely.get_type_id(hulls[k]) != shapely.GeometryType.POLYGON:
            out[int(k)] = convex_parts(geoms[k])
    return out


_FACES: dict[int, np.ndarray] = {}


def _faces(n: int) -> np.ndarray:
    """The face list of an n-sided prism (bottom, top, then the sides), as FCL's ``Convex`` wants."""
    f = _FACES.get(n)
    if f is None:
        faces: list[int] = [n, *range(n - 1, -1, -1), n, *range(n, 2 * n)]
        for i in range(n):
            j = (i + 1) % n
            faces += [4, i, j, n + j, n + i]
        f = _FACES[n] = np.array(faces, dtype=np.int64)
    return f


def _prisms(parts: list[list[np.ndarray]]) -> list[tuple[int, fcl.Convex]]:
    """``(polygon index, prism)`` of every convex part, in order; the vertices of all the parts
    with the same number of sides are oriented and lifted at once (FCL's ``Convex`` itself, about
    10 us each, is what remains per part)."""
    flat = [(i, part) for i, ps in enumerate(parts) for part in ps]
    by_n: dict[int, list[int]] = {}
    for k, (_, part) in enumerate(flat):
        by_n.setdefault(len(part), []).append(k)
    out: list[tuple[int, fcl.Convex] | None] = [None] * len(flat)
    for n, ks in by_n.items():
        xy = np.stack([flat[k][1] for k in ks]).astype(float)  # (m, n, 2)
        x, y = xy[:, :, 0], xy[:, :, 1]
        area2 = np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1)
        xy[area2 < 0] = xy[area2 < 0, ::-1]  # counter-clockwise
        verts = np.empty((len(ks), 2 * n, 3))
        verts[:, :n, :2] = xy
        verts[:, n:, :2] = xy
        verts[:, :n, 2] = -_PRISM_HALF_HEIGHT
        verts[:, n:, 2] = _PRISM_HALF_HEIGHT
        faces = _faces(n)
        for j, k in enumerate(ks):
            out[k] = (flat[k][0], fcl.Convex(verts[j], n + 2, faces))
    return [o for o in out if o is not None]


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
        bad = next((i for i, p in enumerate(polygons) if not isinstance(p, Polygon)), None)
        if bad is None and len(polygons):  # the geometry tests at once, not a property call each
            geoms = np.empty(len(polygons), dtype=object)
            geoms[:] = list(polygons)
            wrong = np.flatnonzero(shapely.is_empty(geoms) | ~np.isfinite(shapely.bounds(geoms)).all(axis=1))
            bad = int(wrong[0]) if len(wrong) else None
        if bad is not None:
            p = polygons[bad]
            raise ValueError(f"polygon {bad} must be a non-empty shapely Polygon with finite coordinates, "
                             f"got {getattr(p, 'wkt', repr(p))[:80]}")
        self.footprint = footprint
        self._owner: dict[int, int] = {}
        self._objects: list[fcl.CollisionObject] = []
        for i, geom in _prisms(convex_parts_all(polygons)):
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

    def disk_overlapping(self, x: float, y: float, radius: float) -> tuple[int, ...]:
        """Indices of the obstacles a disk of ``radius`` (m) at ``(x, y)`` overlaps (an FCL
        cylinder against the prisms: the independent oracle for the grid raster)."""
        cyl = fcl.CollisionObject(fcl.Cylinder(radius, 0.5), fcl.Transform(np.array([x, y, 0.0])))
        return self._query(cyl)
