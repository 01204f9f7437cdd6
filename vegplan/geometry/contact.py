"""Contact sensing: which obstacles the oriented robot footprint overlaps, and by how much.

The simulators and the mission loop ask this every control step. A spatial index finds the
obstacles the footprint touches (shapely's STRtree by default, or FCL's broad phase through
:class:`~vegplan.geometry.collision.CollisionWorld`); shapely then computes the exact overlap area
for those few only.
"""

from __future__ import annotations

import math
from typing import Literal, Sequence

import shapely
from shapely.geometry import Polygon

from ..types import Pose
from .collision import CollisionWorld
from .footprint import HUSKY, Footprint

__all__ = ["ContactSensor"]

_CELL_M = 1.0  # m, side of the coarse grid that answers "nothing near" on open ground
_MAX_CELLS = 250_000


class ContactSensor:
    """Overlap areas of the oriented robot footprint with polygon obstacles.

    Parameters
    ----------
    polygons : sequence of shapely.Polygon
        Obstacles (m); a result's keys are indices into this sequence.
    footprint : Footprint
        The robot's rectangular footprint (default :data:`~vegplan.geometry.HUSKY`).
    broad_phase : {"strtree", "fcl"}
        How the obstacles the footprint touches are found before their areas are computed:
        shapely's STRtree with its exact ``intersects`` predicate (the default: ~5 us a query
        here), or FCL's broad- and narrow-phase (through
        :class:`~vegplan.geometry.collision.CollisionWorld`, box against convex prisms: ~20 to
        50 us). Both give the same result.

    Notes
    -----
    On open ground a query is a set lookup: a coarse 1 m grid of the cells within the footprint's
    circumradius of some obstacle's bounding box is built once. Only obstacles with a strictly positive overlap area are reported: a footprint that merely
    touches an obstacle's edge is not in contact. An obstacle that contains the whole footprint
    (the common case deep in a patch) is recognised by a prepared ``contains`` test and given the
    footprint's area without computing the intersection.

    Examples
    --------
    >>> from shapely.geometry import box
    >>> s = ContactSensor([box(0.0, -1.0, 1.0, 1.0), box(5, 5, 6, 6)])
    >>> {k: round(v, 3) for k, v in s.overlaps((0.0, 0.0, 0.0)).items()}  # 0.495 m x 0.67 m inside
    {0: 0.332}
    >>> s.overlaps((3.0, 0.0, 0.0))
    {}
    """

    def __init__(self, polygons: Sequence[Polygon], footprint: Footprint = HUSKY,
                 broad_phase: Literal["strtree", "fcl"] = "strtree") -> None:
        if broad_phase not in ("strtree", "fcl"):
            raise ValueError(f"broad_phase must be 'strtree' or 'fcl', got {broad_phase!r}")
        self.footprint = footprint
        self.broad_phase = broad_phase
        self._polygons = [shapely.normalize(Polygon(p)) for p in polygons]
        for p in self._polygons:
            shapely.prepare(p)
        self._tree = shapely.STRtree(self._polygons)
        self._world = CollisionWorld(self._polygons, footprint) if broad_phase == "fcl" else None
        self._hl, self._hw = 0.5 * footprint.length, 0.5 * footprint.width
        self._area = footprint.length * footprint.width
        self._near = _near_cells([p.bounds for p in self._polygons], footprint.circumradius)

    def __len__(self) -> int:
        return len(self._polygons)

    @property
    def polygons(self) -> tuple[Polygon, ...]:
        return tuple(self._polygons)

    def footprint_polygon(self, pose: Pose | Sequence[float]) -> Polygon:
        """The footprint at ``pose`` (``Pose`` or ``(x, y, yaw)``, m and rad) as a polygon."""
        x, y, yaw = _xyyaw(pose)
        c, s = math.cos(yaw), math.sin(yaw)
        hl, hw = self._hl, self._hw
        return Polygon([(x + c * hl - s * hw, y + s * hl + c * hw), (x - c * hl - s * hw, y - s * hl + c * hw),
                        (x - c * hl + s * hw, y - s * hl - c * hw), (x + c * hl + s * hw, y + s * hl - c * hw)])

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
        if self._near is not None:
            x, y, _ = _xyyaw(pose)
            if (math.floor(x / _CELL_M), math.floor(y / _CELL_M)) not in self._near:
                return {}
        fp = self.footprint_polygon(pose)
        if self._world is not None:
            x, y, yaw = _xyyaw(pose)
            cand: Sequence[int] = self._world.overlapping(x, y, yaw)
        else:
            cand = sorted(self._tree.query(fp, predicate="intersects").tolist())
        out: dict[int, float] = {}
        for i in cand:
            p = self._polygons[i]
            a = self._area if p.contains(fp) else fp.intersection(p).area
            if a > 0.0:
                out[int(i)] = float(a)
        return out


def _near_cells(bounds: Sequence[tuple[float, float, float, float]], r: float) -> set[tuple[int, int]] | None:
    """The ``_CELL_M`` grid cells within ``r`` of some polygon's bounding box (a footprint centred
    elsewhere overlaps nothing), or None when that set would be too large to be worth it."""
    ranges = []
    total = 0
    for xmin, ymin, xmax, ymax in bounds:
        i0, i1 = math.floor((xmin - r) / _CELL_M), math.floor((xmax + r) / _CELL_M)
        j0, j1 = math.floor((ymin - r) / _CELL_M), math.floor((ymax + r) / _CELL_M)
        total += (i1 - i0 + 1) * (j1 - j0 + 1)
        if total > _MAX_CELLS:
            return None
        ranges.append((i0, i1, j0, j1))
    return {(i, j) for i0, i1, j0, j1 in ranges for i in range(i0, i1 + 1) for j in range(j0, j1 + 1)}


def _xyyaw(pose: Pose | Sequence[float]) -> tuple[float, float, float]:
    if isinstance(pose, Pose):
        return pose.x, pose.y, pose.yaw
    x, y, yaw = (float(v) for v in pose)
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(yaw)):
        raise ValueError(f"pose must be finite, got {(x, y, yaw)}")
    return x, y, yaw
