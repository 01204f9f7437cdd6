"""Re-exports of :mod:`vegplan.plugins.planner`, the planner interface (this path keeps working)."""

from __future__ import annotations

from .plugins.planner import Planner, polyline_length, resolve_endpoints, warm_up

__all__ = ["Planner", "resolve_endpoints", "polyline_length", "warm_up"]
