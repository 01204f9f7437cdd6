"""The robot footprint: a small value, free of FCL, so that anything may use its dimensions."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Footprint", "HUSKY"]


@dataclass(frozen=True, slots=True)
class Footprint:
    """A rectangular robot footprint centred on the robot's reference point.

    Attributes
    ----------
    length : float
        Along the heading (m).
    width : float
        Across the heading (m).
    """

    length: float
    width: float

    @property
    def circumradius(self) -> float:
        """Radius of the smallest disk containing the footprint (m)."""
        return 0.5 * math.hypot(self.length, self.width)

    @property
    def inradius(self) -> float:
        """Radius of the largest disk inside the footprint (m)."""
        return 0.5 * min(self.length, self.width)

    def corners(self, x: float, y: float, yaw: float) -> np.ndarray:
        """``(4, 2)`` world corners (m) of the footprint at pose ``(x, y, yaw)``."""
        hl, hw = self.length / 2, self.width / 2
        local = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
        c, s = math.cos(yaw), math.sin(yaw)
        return local @ np.array([[c, s], [-s, c]]) + (x, y)


HUSKY = Footprint(0.99, 0.67)
"""The Clearpath Husky's footprint: 0.99 m x 0.67 m."""
