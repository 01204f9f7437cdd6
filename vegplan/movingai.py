"""Read MovingAI grid benchmark maps and scenarios (https://movingai.com/benchmarks/).

MovingAI's octile benchmark without corner cutting is vegplan's cost model with passable cells at
cost 0 and blocked ones lethal, at resolution 1: a scenario's optimal length is the optimal cost.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .costs import LETHAL, GridCostField
from .errors import VegplanError

__all__ = ["MovingAIScenario", "read_map", "read_scenarios"]

_PASSABLE = frozenset(".GS")


class MovingAIError(VegplanError, ValueError):
    """A malformed map or scenario file."""


@dataclass(frozen=True, slots=True)
class MovingAIScenario:
    """One benchmark query. Cells are ``(row, col)`` = MovingAI ``(y, x)``; ``optimal`` in cells."""

    bucket: int
    start: tuple[int, int]
    goal: tuple[int, int]
    optimal: float


def read_map(path: str | os.PathLike[str]) -> GridCostField:
    """A MovingAI ``.map`` as a field: ``.``, ``G`` and ``S`` free (0), anything else lethal.

    Row ``y`` of the file is grid row ``y`` (the picture is mirrored, lengths are not).
    """
    p = Path(path)
    lines = p.read_text().splitlines()
    try:
        header = dict(line.split(None, 1) for line in lines[:3])
        h, w = int(header["height"]), int(header["width"])
        if lines[3].strip() != "map":
            raise ValueError("line 4 must be 'map'")
    except (ValueError, KeyError, IndexError) as e:
        raise MovingAIError(f"{p}: not a MovingAI map header ({e})") from None
    rows = lines[4:4 + h]
    if len(rows) != h or any(len(r) < w for r in rows):
        raise MovingAIError(f"{p}: expected {h} rows of {w} cells")
    free = np.array([[ch in _PASSABLE for ch in r[:w]] for r in rows])
    return GridCostField(np.where(free, 0.0, LETHAL), 1.0)


def read_scenarios(path: str | os.PathLike[str]) -> list[MovingAIScenario]:
    """The queries of a MovingAI ``.scen`` file (version 1)."""
    p = Path(path)
    out = []
    for i, line in enumerate(p.read_text().splitlines()):
        if i == 0 or not line.strip():
            continue
        f = line.split("\t")
        if len(f) != 9:
            raise MovingAIError(f"{p}: line {i + 1}: expected 9 tab-separated fields, got {len(f)}")
        sx, sy, gx, gy = (int(v) for v in f[4:8])
        out.append(MovingAIScenario(int(f[0]), (sy, sx), (gy, gx), float(f[8])))
    return out
