"""Seeded random vegetation scenarios, for tests, benchmarks and sweeps beyond the built-ins.

:func:`random_scenario` scatters polygon patches of grass and bush, small trees and rocks over a
rectangle, keeping the start and goal clear, the way a user's mapped field looks: many obstacles
of one type (equal costs over whole patches), patches overlapping, solids inside vegetation.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from .scenario import HUSKY_HALF_WIDTH, Obstacle, ObstacleType, Scenario
from .types import Pose

__all__ = ["DEFAULT_TYPES", "random_scenario"]

DEFAULT_TYPES: Mapping[str, ObstacleType] = {
    "grass": ObstacleType("grass", 20.0, 15.0, 0.12, 0.03, "#8bc34a"),
    "bush": ObstacleType("bush", 140.0, 40.0, 0.35, 0.08, "#33691e"),
    "tree": ObstacleType("tree", 250.0, 6.0, 1.0, 0.0, "#5d4037"),
    "rock": ObstacleType("rock", 240.0, 10.0, 1.0, 0.0, "#757575"),
}
"""The built-in scenarios' types: priors in costmap units, true slowdowns as fractions."""

_MIX = {"grass": 0.55, "bush": 0.3, "tree": 0.1, "rock": 0.05}


def _blob(rng: np.random.Generator, cx: float, cy: float, r: float, n: int) -> tuple[tuple[float, float], ...]:
    """A star-shaped polygon of ``n`` vertices about ``(cx, cy)`` with mean radius ``r`` (m)."""
    # jittered even angles: every gap below pi, so the star polygon is simple
    a = (np.arange(n) + rng.uniform(-0.35, 0.35, n)) * (2.0 * math.pi / n) + rng.uniform(0.0, 2.0 * math.pi)
    rad = r * rng.uniform(0.6, 1.15, n)
    if rng.random() < 0.25:  # a dented, non-convex patch
        rad[::2] *= 0.6
    ar = rng.uniform(0.6, 1.4)
    return tuple((round(float(cx + ar * q * math.cos(t)), 3), round(float(cy + q * math.sin(t) / ar), 3)) for t, q in zip(a, rad))


def random_scenario(seed: int | np.random.Generator, size_m: tuple[float, float] = (40.0, 30.0),
                    n_obstacles: int = 40, resolution: float = 0.2,
                    types: Mapping[str, ObstacleType] | None = None,
                    mix: Mapping[str, float] | None = None, patch_radius_m: float = 2.0,
                    clearance_m: float = 1.5, belts: int = 0, name: str | None = None) -> Scenario:
    """A random vegetation field.

    Parameters
    ----------
    seed : int or numpy.random.Generator
        Everything random comes from here: same seed, same scenario.
    size_m : (float, float)
        Width (x) and height (y) of the field (m); the origin is ``(0, 0)``.
    n_obstacles : int
        Number of obstacles.
    resolution : float
        Costmap cell side (m).
    types : mapping of str to ObstacleType, optional
        Obstacle types (default :data:`DEFAULT_TYPES`); pass your own to make priors wrong.
    mix : mapping of str to float, optional
        Relative frequency of each type (default 55 % grass, 30 % bush, 10 % tree, 5 % rock,
        restricted to the types given).
    patch_radius_m : float
        Mean radius of grass and bush patches (m); trees and rocks are 0.2 to 0.6 m.
    clearance_m : float
        No obstacle comes closer than this to the start or the goal (m).
    belts : int
        0 (default): obstacles anywhere. ``k > 0``: obstacles in ``k`` bands across the field
        (hedgerows, strips of crop), evenly spaced between start and goal, each about two patch
        radii wide, so that every way to the goal crosses each band.
    name : str, optional
        Scenario name (default ``random-<seed>``).

    Returns
    -------
    Scenario
        Start 2 m in from the left edge at mid-height heading +x, goal 2 m in from the right.
    """
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    types = dict(DEFAULT_TYPES if types is None else types)
    mix = {k: v for k, v in (mix or _MIX).items() if k in types}
    if not mix:
        mix = {k: 1.0 for k in types}
    names = list(mix)
    p = np.array([mix[k] for k in names], dtype=float)
    p /= p.sum()
    w, h = float(size_m[0]), float(size_m[1])
    start = Pose(min(2.0, w / 4), h / 2, 0.0)
    goal = Pose(max(w - 2.0, 3 * w / 4), h / 2, 0.0)
    obstacles: list[Obstacle] = []
    while len(obstacles) < n_obstacles:
        t = names[int(rng.choice(len(names), p=p))]
        solid = types[t].solid
        r = rng.uniform(0.2, 0.6) if solid else patch_radius_m * rng.uniform(0.5, 1.5)
        if belts > 0:
            band = int(rng.integers(belts))
            centre = start.x + (goal.x - start.x) * (band + 1) / (belts + 1)
            cx, cy = centre + rng.uniform(-1.0, 1.0) * patch_radius_m, rng.uniform(0.0, h)
        else:
            cx, cy = rng.uniform(0.0, w), rng.uniform(0.0, h)
        reach = 1.5 * 1.4 * r + clearance_m
        if math.hypot(cx - start.x, cy - start.y) < reach or math.hypot(cx - goal.x, cy - goal.y) < reach:
            continue
        verts = _blob(rng, cx, cy, r, 6 if solid else int(rng.integers(6, 12)))
        obstacles.append(Obstacle(f"{t}-{len(obstacles)}", t, verts))
    label = name or (f"random-{seed}" if not isinstance(seed, np.random.Generator) else "random")
    return Scenario(label, (0.0, 0.0, w, h), float(resolution), start, goal, types, tuple(obstacles),
                    HUSKY_HALF_WIDTH, f"random field {w:g} m x {h:g} m, {n_obstacles} obstacles", "<generated>")
