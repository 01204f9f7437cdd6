"""Compiled motion costs of the sampling planner: the cost model's line integral
(:mod:`vegplan._costkernels`), re-exported under the path the plugin has always used."""

from __future__ import annotations

from vegplan._costkernels import INF, path_integral, segment_integral, warm_up

__all__ = ["INF", "path_integral", "segment_integral", "warm_up"]
