"""A shifted map, found from where the robot is slowed against where its map says vegetation is.

A whole map shifted by GNSS error puts every patch's edge a little off: the robot is slowed
before it reaches a mapped edge, or after, consistently, and held by trunks its map shows beside
it. :class:`OffsetEstimator` keeps the steady samples of a mission (the robot's pose and whether
it was slowed) and the places it was held, and scores candidate shifts ``d`` of the map by what
each leaves unexplained, with the robot's box footprint at each sample's pose:

- a run of consecutive slowed samples where the map shifted back by ``d`` has nothing under the
  footprint costs ``min(L, edge_cap) + edge_slope * (L - edge_cap)`` for ``L`` samples: a patch
  missing from the map explains such a run once, whatever its length, so it counts little;
- a run of unslowed samples where the shifted map has vegetation believed costly enough to feel
  (``feel`` times ``min_slowdown``) costs ``min(L, inside_cap) + inside_slope * (L - inside_cap)``:
  nothing in a wrong map but a shift explains vegetation that is not there;
- a run of samples whose footprint lies on a shifted mapped solid costs ``solid_weight`` times as
  much (a robot does not drive through a trunk), and a place where the robot was held with no
  shifted mapped solid within ``held_tol_m`` costs ``held_weight``.

A run goes on over ``gap`` samples or fewer that do not disagree (odometry noise). Candidates lie
on a grid of ``coarse_m`` up to ``reach_m``; each is first scored coarsely (the footprint grown
by the grid's half diagonal for the slowed runs, shrunk by it for the others), and the cells of the
best ``refine`` candidates are then scored exactly on the fine grid (``fine_m``). The estimate is a
shift that explains clearly more than the map as it stands: its cost plus ``per_m`` per metre of
shift is at least ``min_gain`` below the unshifted map's (a likelihood-ratio test, the penalty a
prior against large shifts), it is at least ``min_shift_m`` long, the samples it explains lie at
``min_obstacles`` mapped obstacles or more (``min_each`` samples at each: a missing patch is in one
place, a shift everywhere), and the scorings found it ``stable`` times in a row (within
``coarse_m``); a later one replaces it when it gains ``switch_gain`` over it. The mission moves
its map by the estimate (:meth:`vegplan.scenario.Scenario`
obstacles shifted, the same instances), and reports it.

The map is rasterised once on the fine grid (each cell the mapped obstacle its centre lies in;
where several overlap, a solid before any patch and a smaller patch before a larger one, so that
the order of the map's obstacles does not matter);
a footprint is the points of its outline at the fine step, so the test of a shift is an array
lookup. Lengths in metres, times in seconds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from ..geometry.footprint import HUSKY, Footprint
from ..geometry.raster import pack_vertices, rings_raster

__all__ = ["OffsetEstimator"]

_MAX_CELLS = 4_000_000  # the fine grid's cells at most: a larger map gets a coarser fine step


def _area(vertices: Sequence[tuple[float, float]]) -> float:
    """A polygon's signed area (m^2, shoelace)."""
    v = np.asarray(vertices, dtype=float).reshape(-1, 2)
    return 0.5 * float(np.dot(v[:, 0], np.roll(v[:, 1], -1)) - np.dot(v[:, 1], np.roll(v[:, 0], -1)))


def _outline(length: float, width: float, spacing: float) -> np.ndarray:
    """Points ``(P, 2)`` (m, the robot's frame) along a ``length`` x ``width`` rectangle's sides,
    at most ``spacing`` apart."""
    hl, hw = length / 2.0, width / 2.0
    xs = np.linspace(-hl, hl, max(1, math.ceil(length / spacing)) + 1)
    ys = np.linspace(-hw, hw, max(1, math.ceil(width / spacing)) + 1)[1:-1]
    return np.concatenate([np.stack([xs, np.full_like(xs, hw)], 1), np.stack([xs, np.full_like(xs, -hw)], 1),
                           np.stack([np.full_like(ys, hl), ys], 1), np.stack([np.full_like(ys, -hl), ys], 1)])


@njit(cache=True)
def _owners(ids: np.ndarray, pts: np.ndarray, offs: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """For each sample ``i`` (its footprint's cells ``pts[i]``, ``(P, 2)`` column, row) and each
    shift ``offs[c]`` (cells): the highest obstacle rank under the shifted footprint, -1 none."""
    n, p_n, c_n = pts.shape[0], pts.shape[1], offs.shape[0]
    rows, cols = ids.shape
    out = np.full((n, c_n), -1, np.int32)
    for i in range(n):
        for c in range(c_n):
            best = -1
            for p in range(p_n):
                col = pts[i, p, 0] + offs[c, 0]
                row = pts[i, p, 1] + offs[c, 1]
                if 0 <= col < cols and 0 <= row < rows and ids[row, col] > best:
                    best = ids[row, col]
            out[i, c] = best
    return out


@njit(cache=True)
def _run_costs(bad: np.ndarray, cap: float, slope: float, gap: int) -> np.ndarray:  # pragma: no cover - compiled
    """Per column of ``bad`` ``(N, C)``: the sum over its runs of True (going on over ``gap``
    False or fewer) of ``min(L, cap) + slope * max(L - cap, 0)``, ``L`` the run's True count."""
    n, c_n = bad.shape
    out = np.zeros(c_n)
    for c in range(c_n):
        run = 0
        quiet = 0
        for i in range(n):
            if bad[i, c]:
                run += 1
                quiet = 0
            elif run:
                quiet += 1
                if quiet > gap:
                    out[c] += min(run, cap) + slope * max(run - cap, 0.0)
                    run = 0
                    quiet = 0
        if run:
            out[c] += min(run, cap) + slope * max(run - cap, 0.0)
    return out


class OffsetEstimator:
    """Estimates the shift between a map and the world (module notes).

    Parameters
    ----------
    polygons : sequence of sequence of (float, float)
        Each map obstacle's vertices (m), as the robot's map has them.
    solids : sequence of bool
        Which obstacles are solid.
    bounds : (float, float, float, float)
        The map's ``(xmin, ymin, xmax, ymax)`` (m).
    footprint : Footprint
        The robot's box (m).
    reach_m, coarse_m, fine_m : float
        Candidate shifts: every ``(i coarse_m, j coarse_m)`` within ``reach_m``, refined on a
        grid of ``fine_m`` (coarser on a map too large for it).
    min_slowdown : float
        A sample slower than this is slowed (slowdown units).
    feel : float
        An obstacle is felt when its planned cost is at least ``254 feel min_slowdown``.
    every_s : float
        Seconds of samples between two scorings.
    edge_cap, edge_slope, inside_cap, inside_slope : float
        What runs of disagreeing samples cost (module notes), in samples.
    gap : int
        Samples a run goes on over.
    solid_weight, held_weight, held_tol_m : float
        What a footprint on a solid counts (times a run), what a held place counts (samples),
        and how near a solid it must be (m).
    per_m, min_gain : float
        The penalty per metre of shift and the gain over the unshifted map a shift needs
        (samples).
    min_obstacles, min_each : int
        The samples a shift explains must lie at ``min_obstacles`` mapped obstacles or more,
        ``min_each`` at each.
    stable : int
        Scorings in a row that must find the shift.
    min_shift_m, move_m : float
        The shortest shift estimated, and the least change of the estimate reported (m).
    switch_gain : float
        What a later estimate must gain over the current one, penalties included (samples).
    refine : int
        Candidates refined on the fine grid per scoring.
    """

    def __init__(self, polygons: Sequence[Sequence[tuple[float, float]]], solids: Sequence[bool],
                 bounds: tuple[float, float, float, float], *, footprint: Footprint = HUSKY,
                 reach_m: float = 2.5, coarse_m: float = 0.25, fine_m: float = 0.05, min_slowdown: float = 0.06,
                 feel: float = 1.5, every_s: float = 2.0, edge_cap: float = 5.0, edge_slope: float = 0.05,
                 inside_cap: float = 40.0, inside_slope: float = 0.1, gap: int = 3, solid_weight: float = 3.0,
                 held_weight: float = 8.0, held_tol_m: float = 0.2, per_m: float = 3.0, min_gain: float = 10.0,
                 min_obstacles: int = 2, min_each: int = 3, stable: int = 2, min_shift_m: float = 0.2,
                 move_m: float = 0.1, switch_gain: float = 5.0, refine: int = 4) -> None:
        xmin, ymin, xmax, ymax = (float(v) for v in bounds)
        margin = reach_m + footprint.circumradius + 1.0
        width, height = xmax - xmin + 2 * margin, ymax - ymin + 2 * margin
        self.fine_m = max(float(fine_m), math.sqrt(width * height / _MAX_CELLS))
        self.origin = (xmin - margin, ymin - margin)
        self.shape = (math.ceil(height / self.fine_m), math.ceil(width / self.fine_m))
        n = len(polygons)
        self.solids = np.asarray(solids, dtype=bool).reshape(n)
        self._area = np.array([abs(_area(p)) for p in polygons], dtype=float)
        self._rings = None
        if n:
            coords, voff = pack_vertices(polygons)
            self._rings = rings_raster(coords, voff, self.shape, self.fine_m, self.origin, 0.0)
        self._felt_now = np.zeros(n, dtype=bool)  # which obstacles are felt (by index)
        self._rank()
        k = max(1, round(coarse_m / self.fine_m))
        self.coarse_m = k * self.fine_m
        half = self.coarse_m / math.sqrt(2.0)  # a coarse cell's half diagonal
        solid_polys = [p for p, s in zip(polygons, self.solids) if s]
        self.held_tol_m = float(held_tol_m)
        self._near_solid = self._raster(solid_polys, held_tol_m)
        self._near_solid_bound = self._raster(solid_polys, held_tol_m + half)
        step = self.fine_m
        self._box = _outline(footprint.length, footprint.width, step)
        self._grown = _outline(footprint.length + 2 * half, footprint.width + 2 * half, 2 * step)
        self._shrunk = _outline(max(footprint.length - 2 * half, step), max(footprint.width - 2 * half, step), 2 * step)
        m = math.floor(reach_m / self.coarse_m + 1e-9)
        g = np.arange(-m, m + 1)
        gi, gj = np.meshgrid(g, g)
        keep = np.hypot(gi, gj) * self.coarse_m <= reach_m + 1e-9
        self._coarse = np.stack([gi[keep], gj[keep]], 1).astype(np.int64) * k  # in fine cells
        self.candidates = self._coarse * self.fine_m
        """The coarse candidate shifts ``(C, 2)`` (m)."""
        h = k // 2
        li, lj = np.meshgrid(np.arange(-h, h + 1), np.arange(-h, h + 1))
        self._local = np.stack([li.ravel(), lj.ravel()], 1).astype(np.int64)
        self.min_slowdown, self.feel_cost = float(min_slowdown), 254.0 * float(feel) * float(min_slowdown)
        self.every_s = float(every_s)
        self.edge = (float(edge_cap), float(edge_slope))
        self.inside = (float(inside_cap), float(inside_slope))
        self.gap, self.solid_weight, self.held_weight = int(gap), float(solid_weight), float(held_weight)
        self.per_m, self.min_gain = float(per_m), float(min_gain)
        self.min_obstacles, self.min_each, self.stable = int(min_obstacles), int(min_each), int(stable)
        self.min_shift_m, self.move_m, self.refine = float(min_shift_m), float(move_m), int(refine)
        self.switch_gain = float(switch_gain)
        self._cost0 = 0.0  # the unshifted map's cost at the last scoring
        self._pending: list[tuple[float, float, float, float]] = []
        self._poses = np.zeros((0, 3))  # each sample's pose (m, rad)
        self._cells = np.zeros((0, len(self._box), 2), np.int64)  # each sample's footprint cells
        self._slowed = np.zeros(0, dtype=bool)
        self._bound_cover = np.zeros((0, len(self._coarse)), np.int32)  # grown footprint, per candidate
        self._bound_inside = np.zeros((0, len(self._coarse)), np.int32)  # shrunk footprint
        self.held: list[tuple[float, float]] = []
        """Where (m) the robot was held, in order."""
        self._next_s = self.every_s
        self._found: list[tuple[float, float]] = []
        self.estimate: tuple[float, float] = (0.0, 0.0)
        """The shift found so far (m): the map lies at the world plus this."""
        self.gain = 0.0
        """The last scoring's gain of its best shift over the unshifted map (samples)."""

    def _raster(self, polygons: Sequence[Sequence[tuple[float, float]]], radius: float) -> np.ndarray:
        """The fine cells (``shape``) within ``radius`` (m) of ``polygons``."""
        out = np.zeros(self.shape[0] * self.shape[1], dtype=bool)
        if polygons:
            coords, voff = pack_vertices(polygons)
            out[rings_raster(coords, voff, self.shape, self.fine_m, self.origin, radius).cells] = True
        return out.reshape(self.shape)

    def _to_cells(self, pts: np.ndarray) -> np.ndarray:
        """Points ``(..., 2)`` (m) as fine cells ``(..., 2)`` (column, row)."""
        return np.floor((pts - np.asarray(self.origin)) / self.fine_m).astype(np.int64)

    def _footprints(self, outline: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """``outline`` at each pose ``(N, 3)`` (m, rad) as fine cells ``(N, P, 2)``."""
        c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
        x = outline[None, :, 0] * c - outline[None, :, 1] * s + poses[:, :1]
        y = outline[None, :, 0] * s + outline[None, :, 1] * c + poses[:, 1:2]
        return self._to_cells(np.stack([x, y], -1))

    def add(self, x: float, y: float, yaw: float, slowdown: float) -> None:
        """A steady sample at the pose ``(x, y, yaw)`` (m, rad) with its slowdown; one with a
        value that is not finite says nothing and is dropped."""
        v = (float(x), float(y), float(yaw), float(slowdown))
        if all(map(math.isfinite, v)):
            self._pending.append(v)

    def add_held(self, x: float, y: float) -> None:
        """The robot held at the point ``(x, y)`` (m, just past its front); dropped unless finite."""
        if math.isfinite(x) and math.isfinite(y):
            self.held.append((float(x), float(y)))

    def _ingest(self) -> None:
        """The pending samples' footprints, and their bounds at every coarse candidate."""
        if not self._pending:
            return
        poses = np.asarray(self._pending)
        self._pending = []
        self._poses = np.concatenate([self._poses, poses[:, :3]])
        self._cells = np.concatenate([self._cells, self._footprints(self._box, poses)])
        self._slowed = np.concatenate([self._slowed, poses[:, 3] > self.min_slowdown])
        cover, inside = self._bounds(poses)
        self._bound_cover = np.concatenate([self._bound_cover, cover])
        self._bound_inside = np.concatenate([self._bound_inside, inside])

    def _bounds(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The obstacle ranks under the grown and the shrunk footprints at ``poses`` ``(N, >=3)``,
        at every coarse candidate ``(N, C)``."""
        return (_owners(self.ids, self._footprints(self._grown, poses), self._coarse),
                _owners(self.ids, self._footprints(self._shrunk, poses), self._coarse))

    def _rank(self) -> None:
        """Rank the obstacles and rasterise the ranks (:attr:`ids`): where several overlap, the
        footprint is about a solid before a felt patch before any other, and among those a smaller
        before a larger one it lies in (ties by index), whatever the map's order."""
        n = len(self.solids)
        key = [(bool(self.solids[i]), bool(self._felt_now[i]), -float(self._area[i]), -i) for i in range(n)]
        self._by_rank = np.array(sorted(range(n), key=key.__getitem__), dtype=np.int64)
        ids = np.full(self.shape[0] * self.shape[1], -1, np.int32)
        if self._rings is not None:
            r = self._rings
            for rank, i in enumerate(self._by_rank):
                ids[r.cells[r.offsets[i]:r.offsets[i + 1]]] = rank
        self.ids = ids.reshape(self.shape)
        """Each fine cell's obstacle rank (-1: none); ``_by_rank[rank]`` is the obstacle's index."""
        self._felt = np.concatenate([self._felt_now[self._by_rank], [False]])  # by rank; last: no obstacle
        self._solid_at = np.concatenate([self.solids[self._by_rank], [False]])

    def _held_costs(self, shifts: np.ndarray, near: np.ndarray) -> np.ndarray:
        """``held_weight`` per held place with no shifted solid near it, per shift ``(K, 2)`` (m)."""
        if not self.held:
            return np.zeros(len(shifts))
        cells = self._to_cells(np.asarray(self.held)[:, None, :] + shifts[None, :, :])
        col, row = cells[..., 0], cells[..., 1]
        inside = (col >= 0) & (col < self.shape[1]) & (row >= 0) & (row < self.shape[0])
        hit = np.zeros(cells.shape[:2], dtype=bool)
        hit[inside] = near[row[inside], col[inside]]
        return self.held_weight * (~hit).sum(axis=0)

    def _costs(self, cover: np.ndarray, inside: np.ndarray, shifts: np.ndarray,
               near: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per shift: the cost (samples) of what it leaves unexplained, given the obstacle under
        each sample's footprint (``(N, K)``, -1 none) for the slowed test (``cover``) and for the
        others (``inside``); and the slowed and unslowed disagreements ``(N, K)``."""
        slowed = self._slowed[:, None]
        early = slowed & (cover < 0)
        felt = ~slowed & self._felt[inside]
        on_solid = self._solid_at[inside]
        cost = (_run_costs(early, *self.edge, self.gap) + _run_costs(felt, *self.inside, self.gap)
                + self.solid_weight * _run_costs(on_solid, *self.inside, self.gap) + self._held_costs(shifts, near))
        return cost, early, felt

    def _believe(self, costs: np.ndarray | None) -> None:
        """Which obstacles are felt, from their planned ``costs`` (costmap units); None: as before."""
        if costs is None:
            return
        felt = (np.asarray(costs, dtype=float) >= self.feel_cost) & ~self.solids
        if np.array_equal(felt, self._felt_now):
            return
        self._felt_now = felt
        self._rank()
        if len(self._poses):  # the ranks under the samples' footprints, again
            self._bound_cover, self._bound_inside = self._bounds(self._poses)

    def score(self, shifts: ArrayLike, costs: np.ndarray | None = None) -> np.ndarray:
        """The exact cost (samples) of what each shift ``(K, 2)`` (m, the map at the world plus
        it, rounded to the fine grid) leaves unexplained (module notes), without the penalty;
        ``costs`` as in :meth:`update` (None: the last ones given, none felt before any)."""
        self._believe(costs)
        self._ingest()
        shifts = np.atleast_2d(np.asarray(shifts, dtype=float))
        if not len(self._slowed):
            return self._held_costs(shifts, self._near_solid)
        offs = np.round(shifts / self.fine_m).astype(np.int64)
        owners = _owners(self.ids, self._cells, offs)
        return self._costs(owners, owners, offs * self.fine_m, self._near_solid)[0]

    def _explained_at(self, zero: tuple[np.ndarray, np.ndarray, np.ndarray], best: tuple[np.ndarray, ...]) -> int:
        """How many mapped obstacles ``min_each`` samples or more that the best shift explains
        (and the unshifted map does not) lie at: a slowed one at the obstacle under the shifted
        footprint, an unslowed one at the obstacle under the footprint as it stands."""
        owner0, early0, felt0 = zero
        owner, early, felt = best
        at = np.concatenate([owner[early0 & ~early], owner0[felt0 & ~felt]])
        _, counts = np.unique(at[at >= 0], return_counts=True)
        return int((counts >= self.min_each).sum())

    def _best(self) -> tuple[tuple[float, float], float, int] | None:
        """The best shift (m), its gain over the unshifted map (samples) and the obstacles it
        explains samples at; None when no candidate can gain ``min_gain``."""
        zero_off = np.zeros((1, 2), np.int64)
        owner0 = _owners(self.ids, self._cells, zero_off)
        cost0, early0, felt0 = self._costs(owner0, owner0, zero_off * 0.0, self._near_solid)
        self._cost0 = float(cost0[0])
        bound = self._costs(self._bound_cover, self._bound_inside, self.candidates, self._near_solid_bound)[0]
        bound += self.per_m * np.hypot(self.candidates[:, 0], self.candidates[:, 1])
        order = np.argsort(bound, kind="stable")[:self.refine]
        hopeful = [int(c) for c in order if bound[c] <= cost0[0] - self.min_gain]
        if not hopeful:
            self.gain = float(cost0[0] - bound[order[0]]) if len(order) else 0.0
            return None
        offs = np.unique(np.concatenate([self._coarse[c] + self._local for c in hopeful]), axis=0)
        shifts = offs * self.fine_m
        owner = _owners(self.ids, self._cells, offs)
        cost, early, felt = self._costs(owner, owner, shifts, self._near_solid)
        cost += self.per_m * np.hypot(shifts[:, 0], shifts[:, 1])
        b = int(np.argmin(cost))
        nob = self._explained_at((owner0[:, 0], early0[:, 0], felt0[:, 0]), (owner[:, b], early[:, b], felt[:, b]))
        return (float(shifts[b, 0]), float(shifts[b, 1])), float(cost0[0] - cost[b]), nob

    def update(self, t_s: float, costs: np.ndarray | None = None) -> tuple[float, float] | None:
        """Score the shifts when ``every_s`` has passed; the new estimate (m) when it moved by
        ``move_m`` or more, else None. ``costs`` (costmap units, per obstacle) are what the robot
        believes now: an unslowed sample says nothing against an obstacle believed cheaper than
        it can feel."""
        if t_s < self._next_s:
            return None
        self._next_s = t_s + self.every_s
        self._believe(costs)
        self._ingest()
        found = self._best() if len(self._slowed) else None
        if found is not None:
            self.gain = found[1]
        ok = (found is not None and found[1] >= self.min_gain and found[2] >= self.min_obstacles
              and math.hypot(*found[0]) >= self.min_shift_m)
        if not ok:
            self._found = []
            return None
        assert found is not None
        d = found[0]
        self._found = (self._found + [d])[-self.stable:]
        if len(self._found) < self.stable or any(math.hypot(p[0] - d[0], p[1] - d[1]) > self.coarse_m + 1e-9
                                                 for p in self._found):
            return None
        if math.hypot(d[0] - self.estimate[0], d[1] - self.estimate[1]) < self.move_m - 1e-9:
            return None
        if self.estimate != (0.0, 0.0):  # a later estimate must explain clearly more than this one
            now = float(self.score([self.estimate])[0]) + self.per_m * math.hypot(*self.estimate)
            if now - (self._cost0 - found[1]) < self.switch_gain:
                return None
        self.estimate = d
        return d
