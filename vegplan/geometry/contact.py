"""Contact sensing: which obstacles the oriented robot footprint overlaps, and by how much.

The simulators ask this every control step (and the mission loop reads their answer, through
:attr:`vegplan.sim.base.Proprioception.overlaps`). A spatial index finds the obstacles the
footprint may touch (a numpy grid and bounding boxes by default, or FCL's broad phase through
:class:`~vegplan.geometry.collision.CollisionWorld`); for those few, a compiled clip of the polygon
by the footprint (:func:`~vegplan.geometry.boxclip.box_overlap`) gives the overlap area and the
clearance between the two boundaries, and shapely (GEOS) decides only what that leaves in doubt
(a footprint touching an edge, a sliver, a polygon with holes).

Building a sensor costs about 10 us per obstacle (vectorised: shapely 2's array functions and a
numpy grid), so a process keeps the few it built last (:func:`shared_sensor`): the runs of one
scenario in a bench worker, or successive missions, share one.
"""

from __future__ import annotations

import logging
import math
from collections import OrderedDict
from typing import Callable, Literal, Sequence, Union

import numpy as np
import shapely
from shapely.geometry import Polygon

from ..types import Pose
from .boxclip import box_overlap
from .collision import CollisionWorld
from .footprint import HUSKY, Footprint
from .polygons import polygons_of_vertices

__all__ = ["ContactSensor", "LazyContactSensor", "shared_sensor", "polygon_array"]

log = logging.getLogger(__name__)

_CELL_M = 1.0  # m, side of the coarse grid that answers "nothing near" on open ground
_MAX_GRID_CELLS = 1 << 26  # bytes of the open-ground grid at most (64 MiB); coarser cells beyond
_EMPTY_HOLES = np.empty(0, dtype=object)
_SHARED_MAX = 4  # sensors kept by shared_sensor
_DOUBT = 1e-9  # of the largest coordinate (m), at least 1e-9: what float error cannot reach (see Notes)

PolygonLike = Union[Polygon, Sequence[Sequence[float]]]


def polygon_array(polygons: Sequence[PolygonLike]) -> np.ndarray:
    """Normalized shapely polygons (an object array) from polygons or vertex sequences.

    Parameters
    ----------
    polygons : sequence of shapely.Polygon or of ``[(x, y), ...]`` (m)
        Vertex sequences are not closed (the first vertex is not repeated); they are built with
        shapely 2's array functions (no per-polygon Python cost beyond reading the vertices).

    Returns
    -------
    numpy.ndarray of shapely.Polygon
        ``shapely.normalize`` of each, in the order given.

    Raises
    ------
    ValueError
        For an empty polygon or one with a non-finite coordinate (its index named).
    """
    if len(polygons) == 0:
        return np.empty(0, dtype=object)
    if all(isinstance(p, Polygon) for p in polygons):
        geoms = np.empty(len(polygons), dtype=object)
        geoms[:] = list(polygons)
    else:
        geoms = polygons_of_vertices([np.asarray(p.exterior.coords)[:-1] if isinstance(p, Polygon) else p
                                      for p in polygons])
    bounds = shapely.bounds(geoms).reshape(-1, 4)
    bad = np.flatnonzero(shapely.is_empty(geoms) | ~np.isfinite(bounds).all(axis=1))
    if len(bad):  # an empty polygon has NaN bounds, which no grid or tree can place
        raise ValueError(f"polygon {int(bad[0])} is empty or has a non-finite coordinate: {geoms[bad[0]].wkt[:80]}")
    return shapely.normalize(geoms)


class ContactSensor:
    """Overlap areas of the oriented robot footprint with polygon obstacles.

    Parameters
    ----------
    polygons : sequence of shapely.Polygon or of vertex sequences
        Obstacles (m); a result's keys are indices into this sequence.
    footprint : Footprint
        The robot's rectangular footprint (default :data:`~vegplan.geometry.HUSKY`).
    broad_phase : {"strtree", "fcl"}
        How the obstacles the footprint touches are found before their areas are computed:
        ``"strtree"`` (the default; the name is kept from the STRtree it replaced): the polygons
        listed by the grid cell of the footprint's centre whose bounding box meets the
        footprint's (padded by ``tol``, see the Notes), then the tests of the Notes; or ``"fcl"``, FCL's broad- and
        narrow-phase (through :class:`~vegplan.geometry.collision.CollisionWorld`, box against
        convex prisms: ~20 to 50 us). Both give the same result, that of the STRtree's exact
        ``intersects`` predicate before (``tests/sim/test_sensing.py``).

    Notes
    -----
    On open ground a query is one byte lookup: a coarse grid (1 m cells; coarser only beyond
    64 Mi cells) marks the cells within the footprint's circumradius of some obstacle's bounding
    box, built once with numpy whatever the number of obstacles, and lists those obstacles per
    cell. Only obstacles with a strictly positive overlap area are reported: a footprint that
    merely touches an obstacle's edge is not in contact. The result is shapely's: the obstacles
    whose exact intersection with the footprint has a positive area, each with that area (the
    footprint's own, ``length * width``, for an obstacle that contains it), as the sensor computed
    it before with prepared ``contains`` and ``intersects`` and ``intersection`` (the areas of
    partial overlaps now agree to about 1e-14 m^2, not bit for bit; ``tests/test_contact_fast.py``).

    Near obstacles, per candidate obstacle (about 1 to 3 us against about 10 to 20 us through
    GEOS), with ``tol`` 1e-9 of the obstacles' largest coordinate and at least 1e-9 (m or m^2:
    float error, about 1e-16 of the coordinates, cannot reach it):

    - **still inside or outside.** When a query found the footprint wholly inside or wholly
      outside a polygon with a clearance ``g`` (m) between their boundaries, that pose is kept for
      the polygon; a later footprint whose centre moved less than ``g - tol`` less
      ``circumradius * |yaw change|`` has no point that moved as far as ``g``, so it is inside or
      outside as well, and no geometry is computed.
    - **otherwise** the polygon's ring is clipped by the footprint in its frame
      (:func:`~vegplan.geometry.boxclip.box_overlap`: area and clearance). With the boundaries
      apart by more than ``tol`` the footprint is wholly inside (its own area), wholly outside,
      or holds the whole polygon (the clipped area); with them touching or crossing, an area
      more than ``tol`` from both 0 and the footprint's is a partial overlap beyond doubt.
    - **what is left** (boundaries within ``tol`` and an area within ``tol`` of 0 or of the
      footprint's, or a polygon that is invalid or has holes) goes to GEOS, as before.

    Examples
    --------
    >>> from shapely.geometry import box
    >>> s = ContactSensor([box(0.0, -1.0, 1.0, 1.0), box(5, 5, 6, 6)])
    >>> {k: round(v, 3) for k, v in s.overlaps((0.0, 0.0, 0.0)).items()}  # 0.495 m x 0.67 m inside
    {0: 0.332}
    >>> s.overlaps((3.0, 0.0, 0.0))
    {}
    """

    def __init__(self, polygons: Sequence[PolygonLike], footprint: Footprint = HUSKY,
                 broad_phase: Literal["strtree", "fcl"] = "strtree") -> None:
        if broad_phase not in ("strtree", "fcl"):
            raise ValueError(f"broad_phase must be 'strtree' or 'fcl', got {broad_phase!r}")
        self.footprint = footprint
        self.broad_phase = broad_phase
        geoms = polygon_array(polygons)
        shapely.prepare(geoms)
        self._polygons: list[Polygon] = geoms.tolist()
        self._world = CollisionWorld(self._polygons, footprint) if broad_phase == "fcl" else None
        self._hl, self._hw = 0.5 * footprint.length, 0.5 * footprint.width
        self._area = footprint.length * footprint.width
        self._cell = _CELL_M
        self._near, self._near_i0, self._near_j0, self._near_w, self._near_h = b"", 0, 0, 0, 0
        self._cand_start: list[int] = [0]
        self._cand: list[int] = []
        self._r = footprint.circumradius
        # the fast path's rings (valid polygons without holes; others take GEOS's path every time)
        xy, owner = shapely.get_coordinates(shapely.get_exterior_ring(geoms), return_index=True)
        keep = np.ones(len(xy), dtype=bool)  # drop each ring's closing vertex
        keep[np.flatnonzero(np.diff(owner, append=-1))] = False
        self._xs = np.ascontiguousarray(xy[keep, 0], dtype=np.float64)
        self._ys = np.ascontiguousarray(xy[keep, 1], dtype=np.float64)
        counts = np.bincount(owner[keep], minlength=len(geoms))
        self._ring_start: list[int] = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64).tolist()
        self._fast: list[bool] = (shapely.is_valid(geoms) & (shapely.get_num_interior_rings(geoms) == 0)
                                  & (counts >= 3)).tolist()
        # per polygon, a pose whose footprint was wholly inside or outside it, by a clearance
        self._anchors: list[tuple[float, float, float, float, bool] | None] = [None] * len(geoms)
        bounds = shapely.bounds(geoms).reshape(-1, 4)
        self._bounds: list[tuple[float, float, float, float]] = [tuple(b) for b in bounds.tolist()]
        # a clearance (m) or area (m^2) within this of a decision is left to GEOS: float error in the
        # footprint's corners and the clip is about 1e-16 of the coordinates, far below it
        extent = float(np.abs(bounds).max()) if len(geoms) else 1.0
        self._doubt = _DOUBT * max(1.0, extent)
        if len(geoms):
            self._build_near(bounds, footprint.circumradius)

    def _build_near(self, bounds: np.ndarray, r: float) -> None:
        """The grid of the cells within ``r`` (m) of some polygon's bounding box (``bounds``:
        ``(n, 4)`` xmin, ymin, xmax, ymax): a footprint centred elsewhere overlaps nothing. Each
        marked cell also lists those polygons (compressed rows: ``_cand_start``, ``_cand``), the
        only candidates of a footprint centred in it."""
        cell = _CELL_M
        while True:
            i0 = np.floor((bounds[:, 0] - r) / cell).astype(np.int64)
            j0 = np.floor((bounds[:, 1] - r) / cell).astype(np.int64)
            i1 = np.floor((bounds[:, 2] + r) / cell).astype(np.int64)
            j1 = np.floor((bounds[:, 3] + r) / cell).astype(np.int64)
            oi, oj = int(i0.min()), int(j0.min())
            w, h = int(i1.max()) - oi + 1, int(j1.max()) - oj + 1
            ni, nj = i1 - i0 + 1, j1 - j0 + 1
            if w * h <= _MAX_GRID_CELLS and int((ni * nj).sum()) <= _MAX_GRID_CELLS:
                break
            cell *= 2.0
        # every (cell, polygon) pair, vectorised: polygon k covers ni[k] x nj[k] cells
        per = ni * nj
        owner = np.repeat(np.arange(len(bounds)), per)
        local = np.arange(int(per.sum())) - np.repeat(np.cumsum(per) - per, per)
        ci = i0[owner] - oi + local % ni[owner]
        cj = j0[owner] - oj + local // ni[owner]
        flat = cj * w + ci
        order = np.argsort(flat, kind="stable")  # polygons in increasing index within a cell
        counts = np.bincount(flat, minlength=w * h)
        self._cand_start = np.concatenate([[0], np.cumsum(counts)]).tolist()
        self._cand = owner[order].tolist()
        self._cell = cell
        self._near, self._near_i0, self._near_j0, self._near_w, self._near_h = \
            (counts > 0).tobytes(), oi, oj, w, h

    def __len__(self) -> int:
        return len(self._polygons)

    @property
    def polygons(self) -> tuple[Polygon, ...]:
        return tuple(self._polygons)

    def near(self, x: float, y: float) -> bool:
        """False if a footprint centred at ``(x, y)`` (m) cannot overlap any obstacle."""
        i = math.floor(x / self._cell) - self._near_i0
        j = math.floor(y / self._cell) - self._near_j0
        return 0 <= i < self._near_w and 0 <= j < self._near_h and self._near[j * self._near_w + i] != 0

    def footprint_polygon(self, pose: Pose | Sequence[float]) -> Polygon:
        """The footprint at ``pose`` (``Pose`` or ``(x, y, yaw)``, m and rad) as a polygon."""
        x, y, yaw = _xyyaw(pose)
        return self._footprint(x, y, yaw)

    def _footprint(self, x: float, y: float, yaw: float) -> Polygon:
        c, s = math.cos(yaw), math.sin(yaw)
        hl, hw = self._hl, self._hw
        ring = shapely.lib.linearrings(np.array(
            [(x + c * hl - s * hw, y + s * hl + c * hw), (x - c * hl - s * hw, y - s * hl + c * hw),
             (x - c * hl + s * hw, y - s * hl - c * hw), (x + c * hl + s * hw, y + s * hl - c * hw)]), np.intc(0))
        return shapely.lib.polygons(ring, _EMPTY_HOLES)

    def overlaps(self, pose: Pose | Sequence[float]) -> dict[int, float]:
        """Obstacle index -> overlap area (m^2) of the footprint at ``pose`` with that obstacle.

        Parameters
        ----------
        pose : Pose or (x, y, yaw)
            Robot pose (m, m, rad).

        Returns
        -------
        dict of int to float
            Only the obstacles overlapped with a positive area, in increasing index order.
        """
        if not self._polygons:
            return {}
        x, y, yaw = _xyyaw(pose)
        return self.overlaps_xyyaw(x, y, yaw)

    def overlaps_xyyaw(self, x: float, y: float, yaw: float) -> dict[int, float]:
        """:meth:`overlaps` at the pose ``(x, y, yaw)`` (m, m, rad; finite floats, not checked)."""
        if not self._near:
            return {}
        i = math.floor(x / self._cell) - self._near_i0
        j = math.floor(y / self._cell) - self._near_j0
        if not (0 <= i < self._near_w and 0 <= j < self._near_h and self._near[j * self._near_w + i]):
            return {}
        c, s = math.cos(yaw), math.sin(yaw)
        hl, hw = self._hl, self._hw
        if self._world is not None:
            cand: Sequence[int] = self._world.overlapping(x, y, yaw)
        else:
            cand = self._box_candidates(j * self._near_w + i, x, y, c, s)
            if not cand:
                return {}
        out: dict[int, float] = {}
        anchors, fast, starts = self._anchors, self._fast, self._ring_start
        area, r, doubt = self._area, self._r, self._doubt
        fp = None
        for k in cand:
            an = anchors[k]
            if an is not None and math.hypot(x - an[0], y - an[1]) + r * abs(yaw - an[2]) < an[3]:
                # no point of the footprint moved as far as its clearance from the polygon's boundary
                if an[4]:
                    out[k] = area
                continue
            if fast[k]:
                a, gap, inner = box_overlap(self._xs, self._ys, starts[k], starts[k + 1], x, y, c, s, hl, hw)
                if gap > doubt:  # the boundaries apart: inside, outside, or the polygon within the footprint
                    if not inner:
                        inside = a > 0.5 * area
                        if inside:
                            out[k] = area
                        anchors[k] = (x, y, yaw, gap - doubt, inside)
                        continue
                    if a > doubt:
                        out[k] = a
                        continue
                elif doubt < a < area - doubt:  # a partial overlap, beyond doubt
                    out[k] = a
                    continue
            # touching, a sliver, or a polygon the fast path does not take: GEOS decides
            if fp is None:
                fp = self._footprint(x, y, yaw)
            p = self._polygons[k]
            if p.contains(fp):  # prepared
                out[k] = area
            elif p.intersects(fp):  # prepared: what the STRtree's predicate did
                a = fp.intersection(p).area
                if a > 0.0:
                    out[k] = float(a)
        return out


    def _box_candidates(self, cell: int, x: float, y: float, c: float, s: float) -> list[int]:
        """The polygons listed for broad-phase ``cell`` whose bounding box meets the footprint's at
        ``(x, y)`` heading ``(cos, sin) = (c, s)`` (padded: a superset of those meeting the bounding
        box of the footprint's rounded corners)."""
        ex = abs(c) * self._hl + abs(s) * self._hw + self._doubt
        ey = abs(s) * self._hl + abs(c) * self._hw + self._doubt
        fx0, fx1, fy0, fy1 = x - ex, x + ex, y - ey, y + ey
        bb = self._bounds
        return [k for k in self._cand[self._cand_start[cell]:self._cand_start[cell + 1]]
                if bb[k][0] <= fx1 and bb[k][2] >= fx0 and bb[k][1] <= fy1 and bb[k][3] >= fy0]


class LazyContactSensor:
    """A :class:`ContactSensor` built (through :func:`shared_sensor`) at its first query.

    Parameters
    ----------
    polygons : callable returning a sequence of vertex sequences
        The obstacles (m), asked for only when the first query comes.
    footprint : Footprint
    broad_phase : {"strtree", "fcl"}

    Examples
    --------
    >>> s = LazyContactSensor(lambda: [((0.0, -1.0), (1.0, -1.0), (1.0, 1.0), (0.0, 1.0))])
    >>> s.built
    False
    >>> sorted(s.overlaps((0.0, 0.0, 0.0)))
    [0]
    """

    def __init__(self, polygons: Callable[[], Sequence[Sequence[Sequence[float]]]], footprint: Footprint = HUSKY,
                 broad_phase: Literal["strtree", "fcl"] = "strtree") -> None:
        self._make = polygons
        self.footprint = footprint
        self.broad_phase = broad_phase
        self._sensor: ContactSensor | None = None

    @property
    def built(self) -> bool:
        """True once the sensor was built."""
        return self._sensor is not None

    def overlaps(self, pose: Pose | Sequence[float]) -> dict[int, float]:
        """As :meth:`ContactSensor.overlaps`."""
        if self._sensor is None:
            self._sensor = shared_sensor(self._make(), self.footprint, self.broad_phase)
        return self._sensor.overlaps(pose)


_shared: "OrderedDict[tuple, ContactSensor]" = OrderedDict()


def shared_sensor(polygons: Sequence[Sequence[Sequence[float]]], footprint: Footprint = HUSKY,
                  broad_phase: Literal["strtree", "fcl"] = "strtree") -> ContactSensor:
    """A :class:`ContactSensor` over these obstacles, the one built before in this process if any.

    The process keeps the last few sensors (4), keyed by the obstacles' vertices (compared by
    value, so a scenario unpickled afresh finds its sensor), the footprint and the broad phase.
    A forked child (a bench run) inherits its parent's.

    Parameters
    ----------
    polygons : sequence of vertex sequences
        Each obstacle's vertices ``[(x, y), ...]`` (m), not closed, e.g. ``Obstacle.vertices``.
    footprint : Footprint
    broad_phase : {"strtree", "fcl"}

    Returns
    -------
    ContactSensor
        Shared: do not mutate it.
    """
    verts = tuple(p if isinstance(p, tuple) and all(isinstance(xy, tuple) for xy in p)
                  else tuple(tuple(float(v) for v in xy) for xy in p) for p in polygons)
    key = (verts, footprint, broad_phase)
    sensor = _shared.get(key)
    if sensor is not None:
        _shared.move_to_end(key)
        return sensor
    sensor = ContactSensor(verts, footprint, broad_phase)
    _shared[key] = sensor
    while len(_shared) > _SHARED_MAX:
        _shared.popitem(last=False)
    log.debug("contact sensor built: %d obstacles, broad phase %s", len(verts), broad_phase)
    return sensor


def _xyyaw(pose: Pose | Sequence[float]) -> tuple[float, float, float]:
    if isinstance(pose, Pose):
        return pose.x, pose.y, pose.yaw
    x, y, yaw = (float(v) for v in pose)
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(yaw)):
        raise ValueError(f"pose must be finite, got {(x, y, yaw)}")
    return x, y, yaw
