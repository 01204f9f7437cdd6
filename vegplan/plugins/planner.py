"""The planner interface shared by every planner plugin, and helpers for implementing it.

A planner is any object with ``plan(field, start, goal) -> PlanResult``. ``field`` is a
:class:`~vegplan.costs.GridCostField`; ``start`` and ``goal`` are ``(x, y)`` or ``(x, y, yaw)`` in
metres/rad. Calling ``plan`` again on the same planner and field after the field changed replans;
an incremental planner keeps a cursor on the field's change record (``field.change_cursor()``),
reads the cells changed since its last search with ``cursor.read()`` and repairs its search
(``field.changes_since(version)`` answers the same while the record, which is trimmed once every
cursor has read it, still reaches back to ``version``).

Grid planners return the centres of the cells they pass (start cell first, goal cell last), so
the reported cost is exactly ``field.path_cost(result.path)``.

Planners register through the ``vegplan_planners`` hook (:mod:`vegplan.hookspecs`) and are held to
the contract of :mod:`vegplan.plugins.testing`. This module was ``vegplan.planner``, which
re-exports it.
"""

from __future__ import annotations

from typing import Protocol, Sequence, runtime_checkable

import numpy as np

from ..costs import GridCostField
from ..types import PlanResult, PlanStatus, Pose, as_pose

__all__ = ["Planner", "resolve_endpoints", "polyline_length", "warm_up", "between_plans"]


@runtime_checkable
class Planner(Protocol):
    """What :func:`vegplan.make_planner` returns."""

    name: str

    def plan(self, field: GridCostField, start: Pose | Sequence[float],
             goal: Pose | Sequence[float]) -> PlanResult:
        """Plan from ``start`` to ``goal`` on ``field`` (see module docstring)."""
        ...


def warm_up(planner: object) -> float:
    """Call ``planner.warm_up()`` if it has one (JIT compilation, caches); returns its seconds.

    Planners may offer ``warm_up() -> float`` so that one-off compilation is not counted in
    ``PlanResult.time_s``; it is optional.
    """
    fn = getattr(planner, "warm_up", None)
    return float(fn()) if callable(fn) else 0.0


def between_plans(planner: object) -> None:
    """Call ``planner.between_plans()`` if it has one: work a planner does while the robot drives
    on the path it was given (a mission calls it after each plan found; D* Lite's
    ``settle="driving"`` settles its map there). Optional, as ``warm_up`` is."""
    fn = getattr(planner, "between_plans", None)
    if callable(fn):
        fn()


def resolve_endpoints(field: GridCostField, start: Pose | Sequence[float], goal: Pose | Sequence[float]
                      ) -> tuple[tuple[int, int], tuple[int, int]] | PlanResult:
    """Cells of ``start`` and ``goal``, or the ``invalid_start``/``invalid_goal`` result.

    A start or goal outside the grid or on a lethal cell is invalid (start checked first).
    """
    s, g = as_pose(start, "start"), as_pose(goal, "goal")
    sc = field.world_to_cell(s.x, s.y)
    gc = field.world_to_cell(g.x, g.y)
    if field.is_lethal(*sc):
        return PlanResult.failure(PlanStatus.INVALID_START)
    if field.is_lethal(*gc):
        return PlanResult.failure(PlanStatus.INVALID_GOAL)
    return sc, gc


def polyline_length(path: np.ndarray) -> float:
    """Euclidean length (m) of an ``(N, 2)`` polyline."""
    p = np.asarray(path, dtype=float).reshape(-1, 2)
    return float(np.hypot(*np.diff(p, axis=0).T).sum()) if len(p) > 1 else 0.0
