"""A static layer: a fixed grid of costs under a scenario's vegetation (the walls of a Nav2 map,
buildings, known ground), and its resampling to a scenario's grid."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..costs import LETHAL

__all__ = ["StaticLayer", "MAX_COORDINATE_M"]

MAX_COORDINATE_M = 1e7
"""Largest absolute coordinate (m) a map file may put anything at: the scenario's own bound
(:data:`vegplan.scenario.MAX_COORDINATE_M`), which the map readers below the scenario share."""


@dataclass(frozen=True, eq=False)
class StaticLayer:
    """A fixed grid of costs laid under a scenario's vegetation (walls, buildings, known ground).

    Parameters
    ----------
    costs : array_like
        ``(rows, cols)`` costs in costmap units ``[0, 254]``; ``costs[row, col]`` with rows along
        y (row 0 at the bottom), as in :class:`~vegplan.costs.GridCostField`. Copied, read-only.
    resolution : float
        Pixel side (m).
    origin : (float, float)
        World coordinates (m) of the lower-left corner of pixel ``(0, 0)``.
    outside_cost : float
        Cost (costmap units) of the ground outside the layer's extent (default 0, free).
    grown_by_m : float
        How far (m) the layer's obstacles are already grown by a robot's footprint (a map
        exported by vegplan says so: ``vegplan_grown_by_m``); a costmap grows them only by the
        rest of its ``footprint_radius``, so a re-import does not grow the walls twice.

    Examples
    --------
    >>> layer = StaticLayer(np.array([[0.0, 254.0]]), resolution=1.0, origin=(0.0, 0.0))
    >>> layer.shape, layer.bounds
    ((1, 2), (0.0, 0.0, 2.0, 1.0))
    """

    costs: np.ndarray
    resolution: float
    origin: tuple[float, float]
    outside_cost: float = 0.0
    grown_by_m: float = 0.0

    def __post_init__(self) -> None:
        try:
            c = np.array(self.costs, dtype=float, copy=True)
        except (TypeError, ValueError):
            raise ValueError("static layer costs must be a 2-D numeric array (costmap units)") from None
        if c.ndim != 2 or c.size == 0:
            raise ValueError(f"static layer costs must be a non-empty 2-D array, got shape {c.shape}")
        if not np.all(np.isfinite(c)) or c.min() < 0 or c.max() > LETHAL:
            raise ValueError("static layer costs must be finite and in [0, 254] (costmap units)")
        c.setflags(write=False)
        res = float(self.resolution)
        if not math.isfinite(res) or res <= 0:
            raise ValueError(f"static layer resolution must be a positive number of metres, got {self.resolution!r}")
        ox, oy = (float(v) for v in self.origin)
        if not (math.isfinite(ox) and math.isfinite(oy)):
            raise ValueError(f"static layer origin must be finite (m), got {self.origin!r}")
        out = float(self.outside_cost)
        if not (0.0 <= out <= LETHAL):
            raise ValueError(f"static layer outside_cost must be in [0, 254] (costmap units), got {self.outside_cost!r}")
        object.__setattr__(self, "costs", c)
        object.__setattr__(self, "resolution", res)
        object.__setattr__(self, "origin", (ox, oy))
        object.__setattr__(self, "outside_cost", out)
        g = float(self.grown_by_m)
        if not (math.isfinite(g) and g >= 0.0):
            raise ValueError(f"static layer grown_by_m must be a finite number of metres >= 0, got {self.grown_by_m!r}")
        object.__setattr__(self, "grown_by_m", g)

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)`` of the layer."""
        return (int(self.costs.shape[0]), int(self.costs.shape[1]))

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of the layer's extent (m)."""
        rows, cols = self.shape
        return (self.origin[0], self.origin[1], self.origin[0] + cols * self.resolution,
                self.origin[1] + rows * self.resolution)

    def resample(self, shape: tuple[int, int], resolution: float, origin: tuple[float, float],
                 radius: float = 0.0) -> np.ndarray:
        """The layer on another grid: ``(rows, cols)`` costs (costmap units).

        Each pixel is a square obstacle of its cost, rasterised as the scenario's polygons are
        (:mod:`vegplan.geometry.raster`): a cell takes the largest cost of the pixels within
        ``radius`` (m) of its centre (the pixel containing the centre, at least). Cells whose
        centre lies within ``radius`` of the ground outside the layer take :attr:`outside_cost`.
        So a wall stays a wall whatever the two resolutions, grown by the robot's radius like
        every obstacle.
        """
        rows, cols = int(shape[0]), int(shape[1])
        flat = np.zeros(rows * cols)
        _paint_pixels(self.costs, self.resolution, self.origin[0], self.origin[1], rows, cols, float(resolution),
                      float(origin[0]), float(origin[1]), float(radius), flat)
        out = flat.reshape(rows, cols)
        if self.outside_cost > 0:
            xmin, ymin, xmax, ymax = self.bounds
            cx = origin[0] + (np.arange(cols) + 0.5) * resolution
            cy = origin[1] + (np.arange(rows) + 0.5) * resolution
            # distance from a centre to the outside region: 0 outside, else to the nearest edge
            dx = np.maximum(np.minimum(cx - xmin, xmax - cx), 0.0)
            dy = np.maximum(np.minimum(cy - ymin, ymax - cy), 0.0)
            near = np.minimum(dy[:, None], dx[None, :]) <= radius
            out[near] = np.maximum(out[near], self.outside_cost)
        return out


@njit(cache=True)
def _paint_pixels(costs, pres, pox, poy, rows, cols, res, ox, oy, radius, out):
    """``out[cell] = max(out[cell], pixel cost)`` for every pixel within ``radius`` of the cell
    centre (the pixels as squares, distance 0 inside); a scatter over the non-zero pixels."""
    r2 = radius * radius
    prow, pcol = costs.shape
    for i in range(prow):
        y0 = poy + i * pres
        y1 = y0 + pres
        ra = max(0, int(math.ceil((y0 - radius - oy) / res - 0.5 - 1e-9)))
        rb = min(rows - 1, int(math.floor((y1 + radius - oy) / res - 0.5 + 1e-9)))
        if rb < ra:
            continue
        for j in range(pcol):
            v = costs[i, j]
            if v <= 0.0:
                continue
            x0 = pox + j * pres
            x1 = x0 + pres
            ca = max(0, int(math.ceil((x0 - radius - ox) / res - 0.5 - 1e-9)))
            cb = min(cols - 1, int(math.floor((x1 + radius - ox) / res - 0.5 + 1e-9)))
            for r in range(ra, rb + 1):
                cy = oy + (r + 0.5) * res
                dy = max(y0 - cy, 0.0, cy - y1)
                for c in range(ca, cb + 1):
                    cx = ox + (c + 0.5) * res
                    dx = max(x0 - cx, 0.0, cx - x1)
                    if dx * dx + dy * dy <= r2:
                        k = r * cols + c
                        if v > out[k]:
                            out[k] = v
