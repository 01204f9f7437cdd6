"""A shifted map, found from where the robot is slowed against where its map says vegetation is.

A whole map shifted by GNSS error puts every patch's edge a little off: the robot is slowed
before it reaches a mapped edge, or after, consistently, and held by trunks its map shows beside
it. :class:`OffsetEstimator` keeps the steady samples of a mission (the robot's position and
whether it was slowed) and the places it was held, and scores candidate shifts ``d`` (on a grid of
``step_m`` up to ``reach_m``) by how many samples the map shifted back by ``d`` explains: a slowed
sample where the shifted map has vegetation under the footprint, an unslowed one where it has
none, a held robot at a shifted solid (weighted ``held_weight``).

The estimate is the best-scoring shift once it explains clearly more than the map as it stands:
at least ``min_disagreements`` samples disagree with the map, and the shift leaves at most
``keep`` of them disagreeing. Unmapped patches and mislabels disagree with every shift alike, so
they do not pull it. The mission moves its map by the estimate (:meth:`vegplan.scenario.Scenario`
obstacles shifted, the same instances), and reports it.

The map's footprint cover is the obstacles' cells as the costmap rasterises them (each cell whose
centre lies within the footprint radius of the polygon), so the test of a shift is an array
lookup. Lengths in metres.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

__all__ = ["OffsetEstimator"]


class OffsetEstimator:
    """Estimates the shift between a map and the world (module notes).

    Parameters
    ----------
    cells : sequence of numpy.ndarray
        Each map obstacle's flat cell indices within the footprint radius of it (as
        :attr:`vegplan.costmap.ScenarioCostmap.cells`).
    shape : (int, int)
        The grid's ``(rows, cols)``.
    solids : sequence of bool
        Which obstacles are solid.
    resolution : float
        Cell size (m).
    origin : (float, float)
        The grid's lower-left corner (m).
    reach_m, step_m : float
        Candidate shifts: every ``(i step, j step)`` within ``reach_m``.
    min_slowdown : float
        A sample slower than this is slowed (slowdown units).
    min_disagreements : int
        Samples the map as it stands must fail to explain before a shift is estimated.
    keep : float
        A shift is estimated when it leaves at most this fraction of those disagreements.
    every_s : float
        Seconds of samples between two scorings.
    held_weight : float
        What a held robot counts, in samples.
    min_obstacles, min_each : int
        A shift is taken only when the samples it explains lie at ``min_obstacles`` mapped
        obstacles or more, ``min_each`` at each, and are of both kinds (slowed before a mapped
        edge, unslowed inside one).
    slowed_obstacles : int
        Or, with slowed samples alone, at this many obstacles or more (0: never), when the shift
        leaves at most ``max_lost`` times as many samples newly unexplained as it explains.
    """

    def __init__(self, cells: Sequence[np.ndarray], shape: tuple[int, int], solids: Sequence[bool],
                 resolution: float, origin: tuple[float, float], *,
                 reach_m: float = 2.5, step_m: float = 0.125, min_slowdown: float = 0.06, min_disagreements: int = 25,
                 keep: float = 0.5, every_s: float = 2.0, held_weight: float = 10.0, min_obstacles: int = 3,
                 min_each: int = 3, slowed_obstacles: int = 4, max_lost: float = 0.15) -> None:
        self.cells, self.shape = list(cells), (int(shape[0]), int(shape[1]))
        self.solids = np.asarray(solids, dtype=bool)
        self.covered = self._cover(np.ones(len(self.cells), dtype=bool))
        owner = np.full(self.shape[0] * self.shape[1], -1, dtype=np.int64)
        for i, c in enumerate(self.cells):
            owner[c] = i
        self.owner = owner.reshape(self.shape)
        self.solid = self._cover(self.solids)
        self.costly = self.covered
        self.resolution, self.origin = float(resolution), (float(origin[0]), float(origin[1]))
        n = int(math.floor(reach_m / step_m))
        g = np.arange(-n, n + 1) * step_m
        dx, dy = np.meshgrid(g, g)
        keep_c = np.hypot(dx, dy) <= reach_m + 1e-9
        self.candidates = np.stack([dx[keep_c], dy[keep_c]], axis=1)
        self.min_slowdown, self.min_disagreements, self.keep = float(min_slowdown), int(min_disagreements), float(keep)
        self.every_s, self.held_weight = float(every_s), float(held_weight)
        self.min_obstacles, self.min_each = int(min_obstacles), int(min_each)
        self.slowed_obstacles, self.max_lost = int(slowed_obstacles), float(max_lost)
        self._xy: list[tuple[float, float]] = []
        self._slowed: list[bool] = []
        self._held: list[tuple[float, float]] = []
        self._next_s = self.every_s
        self.estimate: tuple[float, float] = (0.0, 0.0)
        """The shift found so far (m): the map lies at the world plus this."""

    def _cover(self, which: np.ndarray) -> np.ndarray:
        """The cells (``shape``) within the footprint radius of the obstacles ``which``."""
        flat = np.zeros(self.shape[0] * self.shape[1], dtype=bool)
        for i in np.flatnonzero(which):
            flat[self.cells[i]] = True
        return flat.reshape(self.shape)

    def _lookup(self, grid: np.ndarray, pts: np.ndarray) -> np.ndarray:
        """``grid`` at points ``(..., 2)`` (m); False outside it."""
        c = np.floor((pts[..., 0] - self.origin[0]) / self.resolution).astype(np.int64)
        r = np.floor((pts[..., 1] - self.origin[1]) / self.resolution).astype(np.int64)
        rows, cols = grid.shape
        inside = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
        out = np.zeros(pts.shape[:-1], dtype=bool)
        out[inside] = grid[r[inside], c[inside]]
        return out

    def add(self, x: float, y: float, slowdown: float) -> None:
        """A steady sample at ``(x, y)`` (m) with its slowdown."""
        self._xy.append((x, y))
        self._slowed.append(slowdown > self.min_slowdown)

    def add_held(self, x: float, y: float) -> None:
        """The robot held at the point ``(x, y)`` (m, just past its front)."""
        self._held.append((x, y))

    def disagreements(self, shift: np.ndarray) -> np.ndarray:
        """For each shift ``(k, 2)`` (m, the map at the world plus it): the samples it leaves
        unexplained, held places weighted."""
        shift = np.atleast_2d(shift)
        out = np.zeros(len(shift))
        if self._xy:
            pts = np.asarray(self._xy)[None, :, :] + shift[:, None, :]
            slowed = np.asarray(self._slowed)[None, :]
            # slowed where no obstacle is; not slowed where one believed costly enough to feel is
            out += (slowed & ~self._lookup(self.covered, pts)).sum(axis=1)
            out += (~slowed & self._lookup(self.costly, pts)).sum(axis=1)
        if self._held:
            hp = np.asarray(self._held)[None, :, :] + shift[:, None, :]
            out += self.held_weight * (~self._lookup(self.solid, hp)).sum(axis=1)
        return out

    def _consistent(self, d: np.ndarray) -> bool:
        """Whether the samples shift ``d`` explains and the current estimate does not lie at
        ``min_obstacles`` mapped obstacles or more (``min_each`` samples each): a shifted map is
        off everywhere, a patch missing from it in one place."""
        if not self._xy:
            return False
        xy = np.asarray(self._xy)
        slowed = np.asarray(self._slowed)
        cur = xy + np.asarray(self.estimate)
        new = xy + d
        bad_now = (slowed & ~self._lookup(self.covered, cur)) | (~slowed & self._lookup(self.costly, cur))
        bad_new = (slowed & ~self._lookup(self.covered, new)) | (~slowed & self._lookup(self.costly, new))
        gain = bad_now & ~bad_new
        # the obstacle each gained sample is about: under the shift for a slowed one, else as it stood
        at = np.where(slowed[:, None], new, cur)[gain]
        owners = self._owner_at(at)
        ids, counts = np.unique(owners[owners >= 0], return_counts=True)
        # and both kinds: slowed before a mapped edge and unslowed after one (a missing patch
        # only slows where the map shows nothing)
        both = (gain & slowed).sum() >= self.min_each * self.min_obstacles and \
            (gain & ~slowed).sum() >= self.min_each * self.min_obstacles
        at_enough = int((counts >= self.min_each).sum())
        if both:
            return at_enough >= self.min_obstacles
        # slowed early at many obstacles alone (a robot that keeps off patches believed costly
        # seldom drives the far side of a mapped edge), and the shift breaks little it explained
        if not self.slowed_obstacles or at_enough < self.slowed_obstacles:
            return False
        lost = (bad_new & ~bad_now).sum()
        return bool(lost <= self.max_lost * gain.sum())

    def _owner_at(self, pts: np.ndarray) -> np.ndarray:
        c = np.floor((pts[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        r = np.floor((pts[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        rows, cols = self.shape
        inside = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
        out = np.full(len(pts), -1, dtype=np.int64)
        out[inside] = self.owner[r[inside], c[inside]]
        return out

    def update(self, t_s: float, costs: np.ndarray | None = None) -> tuple[float, float] | None:
        """Score the shifts when ``every_s`` has passed; the new estimate (m) when it moved by a
        step or more, else None. ``costs`` (costmap units, per obstacle) are what the robot
        believes now: an unslowed sample says nothing against an obstacle believed cheaper than
        ``min_slowdown`` allows to feel."""
        if t_s < self._next_s:
            return None
        self._next_s = t_s + self.every_s
        if costs is not None:
            self.costly = self._cover(np.asarray(costs) >= 254.0 * 1.5 * self.min_slowdown)
        current = np.asarray([self.estimate])
        now = float(self.disagreements(current)[0])
        if now < self.min_disagreements:
            return None
        scores = self.disagreements(self.candidates)
        best = float(scores.min())
        first = self.estimate == (0.0, 0.0)
        if best > (self.keep * now if first else now - max(10.0, 0.25 * now)):
            return None
        # the shortest of the best shifts (ties: a plateau along an edge)
        ties = self.candidates[scores <= best + 1e-9]
        d = ties[np.argmin(np.hypot(ties[:, 0], ties[:, 1]))]
        if not self._consistent(d):
            return None
        est = (float(d[0]), float(d[1]))
        if math.hypot(est[0] - self.estimate[0], est[1] - self.estimate[1]) < 1e-9:
            return None
        self.estimate = est
        return est
