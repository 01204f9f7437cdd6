"""A resistance map of cells: the slowdowns no mapped obstacle explains (seed paper, Figure 10).

A robot's map misses vegetation: a patch grew since the drone flew, or hid under a tree, or the
whole map is shifted. Driving through it, the robot is slowed where its map shows nothing. The
slowdown meter (:mod:`vegplan.mission.proprioception`) only measures mapped obstacles, so such a
slowdown would be dropped; :class:`ResistanceLearner` learns it instead, as a lumped cost per cell
of ``cell_m`` (1 m) square:

- **Samples.** A control sample counts when the footprint overlaps no mapped obstacle and has not
  for ``settle_s`` (the speed transient after leaving one is skipped), and the command is steady
  (the meter's own rule, :meth:`SlowdownMeter.steady`): its slowdown ``1 - achieved / commanded``,
  not clamped at 0 (only to ``[-1, 1]``), goes to the cell under the robot's centre, which keeps
  their count ``n``, mean ``m`` and sample standard deviation ``s``.
- **Kept or free.** Free ground's odometry noise makes slowdowns of mean 0, some negative; clamped
  at 0 they would average above 0 and every cell driven would read a small cost. So a cell with
  ``min_samples`` is *kept* (learnt, and written to the belief file) only when its mean is
  significantly above 0, ``m > noise_z s / sqrt(n)`` (a one-sided test), and at least
  ``min_slowdown``; it costs ``254 x min(m, 1)``. Any other cell with ``min_samples`` is measured
  *free*: it costs 0, takes no spread, and is not written to the belief file (what a later
  mission would read of it is noise).
- **Spread.** A kept cell spreads ``kernel`` of its cost to its unmeasured neighbours (the 8
  around it; a patch is larger than a cell), the most of any neighbour; a measured cell, kept or
  free, keeps its own.
- **Held.** Commanded forward (at least ``min_command_mps``) and moving less than
  ``held_progress_m`` over ``held_s`` with no mapped obstacle under it, the robot is held by a
  solid its map does not show: the cell just ahead of its front is lethal.
- **Kept.** The cells are a :class:`ResistanceCells` value, which a belief file of version 4
  keeps (:mod:`vegplan.beliefs`), so that a later mission on the same site starts with them.

Pure python and numpy; no simulator, no planner. Costs in costmap units, lengths in metres.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Iterator, Mapping

import numpy as np

__all__ = ["ResistanceCells", "ResistanceLearner", "LETHAL_CELL", "NOISE_Z", "significant"]

LETHAL_CELL = 254.0
"""The cost of a cell the robot was held in (costmap units)."""

NOISE_Z = 2.33
"""Default one-sided z of the test a cell's mean slowdown must pass to be kept (about 1 % of
free-ground cells of independent noise pass by chance)."""

_KEY = tuple[int, int]


@dataclass(frozen=True)
class ResistanceCells:
    """Learnt resistance cells (immutable).

    Attributes
    ----------
    cell_m : float
        Side of a cell (m).
    origin : (float, float)
        The corner of cell ``(0, 0)`` (m); cell ``(i, j)`` spans ``x in [ox + i c, ox + (i + 1) c)``.
    cells : mapping of (int, int) to (float, float)
        Each kept cell's mean slowdown in costmap units (``254 x``) and its samples (a count; a
        held cell has cost 254).
    kernel : float
        Fraction of a costly cell's cost spread to its unmeasured neighbours.
    min_cost : float
        Below this mean (costmap units) a measured cell costs 0.
    scenario : str
        The name of the scenario they were learnt on: a later mission reuses them only on a
        scenario of that name and the same cell grid.
    free : frozenset of (int, int)
        Cells measured free (cost 0, no spread onto them); not written to the belief file.
    """

    cell_m: float = 1.0
    origin: tuple[float, float] = (0.0, 0.0)
    cells: Mapping[_KEY, tuple[float, float]] = field(default_factory=dict)
    kernel: float = 0.5
    min_cost: float = 254.0 * 0.06
    scenario: str = ""
    free: frozenset[_KEY] = frozenset()

    def __len__(self) -> int:
        return len(self.cells)

    def key(self, x: float, y: float) -> _KEY:
        """The cell of point ``(x, y)`` (m)."""
        return (int(math.floor((x - self.origin[0]) / self.cell_m)), int(math.floor((y - self.origin[1]) / self.cell_m)))

    def centre(self, k: _KEY) -> tuple[float, float]:
        """The centre (m) of cell ``k``."""
        return (self.origin[0] + (k[0] + 0.5) * self.cell_m, self.origin[1] + (k[1] + 0.5) * self.cell_m)

    def own_cost(self, k: _KEY) -> float | None:
        """A measured cell's cost (0 below :attr:`min_cost` or measured free), None for a cell not
        measured."""
        c = self.cells.get(k)
        if c is None:
            return 0.0 if k in self.free else None
        return c[0] if c[0] >= self.min_cost else 0.0

    def planned(self) -> dict[_KEY, float]:
        """The cost (costmap units) to plan on of every cell that has one: the measured cells' own,
        their unmeasured neighbours ``kernel`` times the costliest measured neighbour."""
        out: dict[_KEY, float] = dict.fromkeys(self.free, 0.0)
        for k in self.cells:
            out[k] = self.own_cost(k) or 0.0
        for k in self.cells:
            c = out[k]
            if c <= 0.0:
                continue
            spread = min(self.kernel * c, 0.8 * LETHAL_CELL)
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    nb = (k[0] + di, k[1] + dj)
                    if nb not in self.cells and nb not in self.free and out.get(nb, 0.0) < spread:
                        out[nb] = spread
        return out

    def centres_and_costs(self) -> Iterator[tuple[tuple[float, float], float]]:
        """``((x, y), cost)`` of every kept cell: its centre (m) and its own cost."""
        for k in self.cells:
            yield self.centre(k), float(self.own_cost(k) or 0.0)

    def to_json(self) -> dict[str, Any]:
        """The kept cells as a belief file's ``site.resistance`` section (:mod:`vegplan.beliefs`;
        the free ones are not written)."""
        return {"cell_m": self.cell_m, "origin": list(self.origin), "kernel": self.kernel, "min_cost": self.min_cost,
                "scenario": self.scenario, "cells": [[k[0], k[1], c, n] for k, (c, n) in sorted(self.cells.items())]}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> "ResistanceCells":
        """The cells of a ``site.resistance`` section (checked by the belief file's loader)."""
        return cls(float(data["cell_m"]), (float(data["origin"][0]), float(data["origin"][1])),
                   {(int(i), int(j)): (float(c), float(n)) for i, j, c, n in data["cells"]}, float(data["kernel"]),
                   float(data["min_cost"]), str(data["scenario"]))


def significant(n: float, total: float, squares: float, z: float) -> bool:
    """Whether the mean of ``n`` samples (their sum ``total`` and sum of squares ``squares``) is
    significantly above 0: ``mean > z s / sqrt(n)``, ``s`` the sample standard deviation (a
    one-sided test at ``z``; samples all alike have ``s = 0``, and any mean above 0 passes)."""
    if n < 2:
        return False
    mean = total / n
    var = max(squares - n * mean * mean, 0.0) / (n - 1)
    return mean > z * math.sqrt(var / n)


class ResistanceLearner:
    """Learns :class:`ResistanceCells` from samples the mapped obstacles do not explain (module notes).

    Parameters
    ----------
    bounds : (float, float, float, float)
        The map's bounds (m): cells are anchored at its lower corner.
    scenario : str
        The scenario's name (kept with the cells).
    cell_m : float
        Side of a cell (m).
    min_samples : int
        Samples before a cell counts as measured.
    min_slowdown : float
        A cell's mean slowdown below this is free ground (slowdown units).
    noise_z : float
        A cell is kept only when its mean slowdown is more than ``noise_z`` standard errors
        above 0 (a one-sided test; module notes).
    kernel : float
        Fraction of a costly cell's cost its unmeasured neighbours are planned at.
    settle_s : float
        Seconds clear of mapped obstacles before samples count.
    held_s, held_progress_m, min_command_mps : float
        Held: moved less than ``held_progress_m`` (m) in ``held_s`` (s) while commanded at least
        ``min_command_mps`` (m/s) forward.
    front_m : float
        Distance (m) from the centre to just past the footprint's front, where a held robot's
        lethal cell is put.
    start : ResistanceCells, optional
        Cells learnt by earlier missions (a belief file's).
    """

    def __init__(self, bounds: tuple[float, float, float, float], scenario: str = "", *, cell_m: float = 1.0, min_samples: int = 8,
                 min_slowdown: float = 0.06, kernel: float = 0.5, noise_z: float = NOISE_Z, settle_s: float = 0.6,
                 held_s: float = 1.5, held_progress_m: float = 0.05, min_command_mps: float = 0.2, front_m: float = 0.7,
                 start: ResistanceCells | None = None) -> None:
        origin = (float(bounds[0]), float(bounds[1]))
        if start is not None and (start.cell_m != cell_m or start.origin != origin or start.scenario != scenario):
            start = None  # another scenario's cells (a belief file of another field): not reused
        self.min_samples, self.noise_z = int(min_samples), float(noise_z)
        self.settle_s, self.held_s, self.held_progress_m = float(settle_s), float(held_s), float(held_progress_m)
        self.min_command_mps, self.front_m = float(min_command_mps), float(front_m)
        self._sums: dict[_KEY, list[float]] = {}  # cell -> [samples, sum of slowdowns, sum of their squares]
        self.cells = start if start is not None else ResistanceCells(cell_m, origin, {}, kernel, 254.0 * min_slowdown,
                                                                     scenario)
        kept = {}
        for k, (c, n) in self.cells.cells.items():
            m = c / 254.0
            self._sums[k] = [n, m * n, m * m * n]  # a file keeps no spread: its samples count as all at the mean
            if c >= self.cells.min_cost:
                kept[k] = (c, n)
        if len(kept) < len(self.cells.cells):  # an older file's cells of free ground are measured free
            self.cells = dataclasses.replace(self.cells, cells=kept,
                                             free=self.cells.free | (self.cells.cells.keys() - kept.keys()))
        self._planned = self.cells.planned()
        self._clear_since: float | None = None
        self._track: deque[tuple[float, float, float, float]] = deque()
        self.samples = 0
        self.held_cells: list[_KEY] = []
        self.held_points: list[tuple[float, float]] = []
        """Where (m) the robot was held, just past its front, in order."""

    @property
    def planned(self) -> dict[_KEY, float]:
        """Every cell's cost to plan on (costmap units)."""
        return self._planned

    def feed(self, t_s: float, x: float, y: float, yaw: float, commanded_mps: float, slowdown: float | None,
             clear: bool) -> dict[_KEY, float]:
        """One control sample: the robot at ``(x, y, yaw)`` (m, rad), commanded ``commanded_mps``,
        its ``slowdown`` ``1 - achieved / commanded``, not clamped at 0 (None when the command
        was not steady), ``clear`` when its footprint overlaps no mapped obstacle. Returns the
        cells whose planned cost changed (their new costs)."""
        if not clear:
            self._clear_since = None
            self._track.clear()
            return {}
        if self._clear_since is None:
            self._clear_since = t_s
        changed = self._held(t_s, x, y, yaw, commanded_mps)
        if changed or slowdown is None or t_s - self._clear_since < self.settle_s:
            return changed
        k = self.cells.key(x, y)
        acc = self._sums.setdefault(k, [0, 0.0, 0.0])
        s = min(max(float(slowdown), -1.0), 1.0)
        acc[0] += 1
        acc[1] += s
        acc[2] += s * s
        self.samples += 1
        if acc[0] < self.min_samples:
            return {}
        old = self.cells.cells.get(k)
        if old is not None and old[0] >= LETHAL_CELL:
            return {}
        n, mean = acc[0], acc[1] / acc[0]
        if mean < self.cells.min_cost / 254.0 or not significant(n, acc[1], acc[2], self.noise_z):
            return {} if k in self.cells.free else self._set(k, None, n)
        cost = 254.0 * min(mean, 1.0)
        if old is not None and abs(old[0] - cost) < 5.0:
            return {}  # the cell's cost hardly moved: nothing to replan for
        return self._set(k, cost, n)

    def _held(self, t_s: float, x: float, y: float, yaw: float, commanded_mps: float) -> dict[_KEY, float]:
        """A held robot's lethal cell (see the module notes), or nothing."""
        if commanded_mps < self.min_command_mps:
            self._track.clear()
            return {}
        self._track.append((t_s, x, y, yaw))
        while self._track and t_s - self._track[0][0] > self.held_s:
            self._track.popleft()
        t0, x0, y0, _ = self._track[0]
        if t_s - t0 < self.held_s - 1e-9 or math.hypot(x - x0, y - y0) >= self.held_progress_m:
            return {}
        self._track.clear()
        front = (x + self.front_m * math.cos(yaw), y + self.front_m * math.sin(yaw))
        self.held_points.append(front)
        k = self.cells.key(*front)
        if self.cells.cells.get(k, (0.0, 0))[0] >= LETHAL_CELL:
            return {}
        self.held_cells.append(k)
        return self._set(k, LETHAL_CELL, max(self.min_samples, 1))

    def mark_held(self, x: float, y: float, yaw: float) -> dict[_KEY, float]:
        """The robot held at ``(x, y, yaw)`` (m, rad) by something its map does not explain (held
        again where a mapped solid was already grown round): the cell just past its front lethal.
        The cells whose planned cost changed."""
        front = (x + self.front_m * math.cos(yaw), y + self.front_m * math.sin(yaw))
        k = self.cells.key(*front)
        if self.cells.cells.get(k, (0.0, 0))[0] >= LETHAL_CELL:
            return {}
        self.held_points.append(front)
        self.held_cells.append(k)
        return self._set(k, LETHAL_CELL, max(self.min_samples, 1))

    def _set(self, k: _KEY, cost: float | None, n: float) -> dict[_KEY, float]:
        """Cell ``k`` kept at ``cost`` (costmap units) from ``n`` samples, or measured free (None);
        the cells whose planned cost changed."""
        cells = dict(self.cells.cells)
        if cost is None:
            cells.pop(k, None)
            free = self.cells.free | {k}
        else:
            cells[k] = (float(cost), float(n))
            free = self.cells.free - {k}
        self.cells = dataclasses.replace(self.cells, cells=cells, free=free)
        new = self.cells.planned()
        changed = {c: v for c, v in new.items() if self._planned.get(c, 0.0) != v}
        changed.update({c: 0.0 for c in self._planned if c not in new and self._planned[c] != 0.0})
        self._planned = new
        return changed

    def grid_cells(self, changed: Mapping[_KEY, float], shape: tuple[int, int], resolution: float,
                   origin: tuple[float, float], grow_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """The costmap cells (flat indices) whose centres lie in the ``changed`` cells, and their
        costs: what :meth:`vegplan.costmap.ScenarioCostmap.set_resistance` takes.

        With ``grow_m`` (m, the footprint radius the costmap grows the map's obstacles by) and a
        lethal cell planned (a held robot's), the cells within ``grow_m`` of a lethal cell are
        lethal too, as a mapped trunk's are: the robot's centre keeps its body off what held it.
        The changed cells are then given with their surroundings out to ``grow_m``, each costmap
        cell at its own resistance cell's cost, or lethal within ``grow_m`` of a lethal one."""
        lethal = [k for k, v in self._planned.items() if v >= LETHAL_CELL] if grow_m > 0.0 else []
        if not lethal:
            grow_m = 0.0
        rows, cols = shape
        idx, val = [], []
        c = self.cells.cell_m
        for (i, j), cost in changed.items():
            x0, y0 = self.cells.origin[0] + i * c - grow_m, self.cells.origin[1] + j * c - grow_m
            c0 = max(0, int(math.ceil((x0 - origin[0]) / resolution - 0.5)))
            c1 = min(cols, int(math.ceil((x0 + c + 2 * grow_m - origin[0]) / resolution - 0.5)))
            r0 = max(0, int(math.ceil((y0 - origin[1]) / resolution - 0.5)))
            r1 = min(rows, int(math.ceil((y0 + c + 2 * grow_m - origin[1]) / resolution - 0.5)))
            if c1 <= c0 or r1 <= r0:
                continue
            rr, cc = np.mgrid[r0:r1, c0:c1]
            flat = (rr * cols + cc).ravel()
            idx.append(flat)
            if not grow_m:
                val.append(np.full(flat.size, cost))
                continue
            xs = origin[0] + (cc.ravel() + 0.5) * resolution
            ys = origin[1] + (rr.ravel() + 0.5) * resolution
            own = np.array([self._planned.get(self.cells.key(x, y), 0.0) for x, y in zip(xs, ys)])
            near = np.zeros(flat.size, dtype=bool)
            for li, lj in lethal:  # distance from each centre to the lethal cell's square
                lx, ly = self.cells.origin[0] + li * c, self.cells.origin[1] + lj * c
                dx = np.maximum(np.maximum(lx - xs, xs - (lx + c)), 0.0)
                dy = np.maximum(np.maximum(ly - ys, ys - (ly + c)), 0.0)
                near |= np.hypot(dx, dy) <= grow_m
            val.append(np.where(near, LETHAL_CELL, own))
        if not idx:
            return np.empty(0, dtype=np.int64), np.empty(0)
        return np.concatenate(idx), np.concatenate(val)
