"""Contact sensing: which obstacles the oriented robot footprint overlaps, and by how much.

The simulators and the mission loop ask this every control step. FCL's broad phase (through
:class:`~vegplan.geometry.collision.CollisionWorld`) finds the candidate obstacles; shapely then
computes the exact overlap area for those few only.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import shapely
from shapely.geometry import Polygon

from ..types import Pose
from .collision import CollisionWorld
from .footprint import HUSKY, Footprint

__all__ = ["ContactSensor"]


class ContactSensor:
    """Overlap areas of the oriented robot footprint with polygon obstacles.

    Parameters
    ----------
    polygons : sequence of shapely.Polygon
        Obstacles (m); a result's keys are indices into this sequence.
    footprint : Footprint
        The robot's rectangular footprint (default :data:`~vegplan.geometry.HUSKY`).

    Notes
    -----
    Only obstacles with a strictly positive overlap area are reported: FCL may call a footprint
    that merely touches an obstacle's edge colliding; such zero-area contacts are dropped.

    Examples
    --------
    >>> from shapely.geometry import box
    >>> s = ContactSensor([box(0.0, -1.0, 1.0, 1.0), box(5, 5, 6, 6)])
    >>> {k: round(v, 3) for k, v in s.overlaps((0.0, 0.0, 0.0)).items()}  # 0.495 m x 0.67 m inside
    {0: 0.332}
    >>> s.overlaps((3.0, 0.0, 0.0))
    {}
    """

    def __init__(self, polygons: Sequence[Polygon], footprint: Footprint = HUSKY) -> None:
        self.footprint = footprint
        self._polygons = [shapely.normalize(Polygon(p)) for p in polygons]
        for p in self._polygons:
            shapely.prepare(p)
        self._world = CollisionWorld(self._polygons, footprint)

    def __len__(self) -> int:
        return len(self._polygons)

    @property
    def polygons(self) -> tuple[Polygon, ...]:
        return tuple(self._polygons)

    def footprint_polygon(self, pose: Pose | Sequence[float]) -> Polygon:
        """The footprint at ``pose`` (``Pose`` or ``(x, y, yaw)``, m and rad) as a polygon."""
        x, y, yaw = _xyyaw(pose)
        return Polygon(self.footprint.corners(x, y, yaw))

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
        x, y, yaw = _xyyaw(pose)
        cand = self._world.overlapping(x, y, yaw)
        if not cand:
            return {}
        fp = Polygon(self.footprint.corners(x, y, yaw))
        areas = shapely.area(shapely.intersection(fp, [self._polygons[i] for i in cand]))
        return {i: float(a) for i, a in zip(cand, np.atleast_1d(areas)) if a > 0.0}


def _xyyaw(pose: Pose | Sequence[float]) -> tuple[float, float, float]:
    if isinstance(pose, Pose):
        return pose.x, pose.y, pose.yaw
    x, y, yaw = (float(v) for v in pose)
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(yaw)):
        raise ValueError(f"pose must be finite, got {(x, y, yaw)}")
    return x, y, yaw
