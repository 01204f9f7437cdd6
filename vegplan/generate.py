"""Seeded random vegetation scenarios, for tests, benchmarks and sweeps beyond the built-ins.

:func:`random_scenario` scatters polygon patches of grass and bush, small trees and rocks over a
rectangle, keeping the start and goal clear, the way a user's mapped field looks: many obstacles
of one type (equal costs over whole patches), patches overlapping, solids inside vegetation.
:func:`generate_scenario` is its user-facing form (density per area, priors right or wrong, the
command ``vegplan generate``), and :func:`scenario_to_toml` / :func:`write_scenario` write any
scenario in the TOML format :func:`vegplan.load_scenario` reads (see :mod:`vegplan.scenario`).

Examples
--------
>>> s = generate_scenario(7, size_m=(20.0, 10.0), density=5.0, priors="swapped")
>>> len(s.obstacles), s.types["grass"].prior_mean == DEFAULT_TYPES["bush"].prior_mean
(10, True)
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import re
from typing import Any, Mapping

import numpy as np

from ._io import atomic_write
from .scenario import HUSKY_HALF_WIDTH, MAX_CELLS, MAX_COORDINATE_M, MIN_RESOLUTION_M, Obstacle, ObstacleType, Scenario
from .types import Pose

log = logging.getLogger(__name__)

__all__ = ["DEFAULT_TYPES", "PRIORS", "random_scenario", "generate_scenario", "generate_site", "wrong_priors",
           "scenario_to_toml", "write_scenario", "MapErrors", "parse_map_errors", "with_map_errors"]

DEFAULT_TYPES: Mapping[str, ObstacleType] = {
    "grass": ObstacleType("grass", 20.0, 15.0, 0.12, 0.03, "#8bc34a"),
    "bush": ObstacleType("bush", 140.0, 40.0, 0.35, 0.08, "#33691e"),
    "tree": ObstacleType("tree", 250.0, 6.0, 1.0, 0.0, "#5d4037"),
    "rock": ObstacleType("rock", 240.0, 10.0, 1.0, 0.0, "#757575"),
}
"""The built-in scenarios' types: priors in costmap units, true slowdowns as fractions."""

_MIX = {"grass": 0.55, "bush": 0.3, "tree": 0.1, "rock": 0.05}

MAX_OBSTACLES = 100_000
"""Most obstacles a generated scenario may have (density x area / 100), so that loading one stays
quick."""
MAX_DRAWS_PER_OBSTACLE = 200
"""A random field gives up (an error, not a hang) after this many draws per obstacle asked for, plus
10,000: where hardly any point keeps clear of the start and the goal, the field is too small."""
MAX_SEED = 2**63
"""Seeds are integers in ``[0, 2**63)``, as ``vegplan run --seed`` takes them."""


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
    draws_left = MAX_DRAWS_PER_OBSTACLE * int(n_obstacles) + 10_000
    while len(obstacles) < n_obstacles:
        draws_left -= 1
        if draws_left < 0:
            raise ValueError(f"only {len(obstacles)} of {n_obstacles} obstacles could be placed {clearance_m:g} m clear "
                             f"of the start and the goal on {w:g} m x {h:g} m: use a larger size, a lower density or "
                             "smaller patches")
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


PRIORS = ("right", "swapped", "pessimistic", "optimistic", "random")
"""How :func:`wrong_priors` sets the priors: ``right`` keeps the types' own (near the truth),
``swapped`` swaps the priors of grass and bush, ``pessimistic`` believes every traversable type
near-lethal (N(230, 15)), ``optimistic`` believes every traversable type free (N(5, 5)),
``random`` draws each traversable type's prior mean uniformly in [0, 250) (std 30), seeded."""


def wrong_priors(types: Mapping[str, ObstacleType], how: str,
                 rng: np.random.Generator | None = None) -> dict[str, ObstacleType]:
    """The types with their prior beliefs set as ``how`` says (one of :data:`PRIORS`).

    Solid types (true slowdown 1) keep their priors; only what the robot can learn by driving
    through is made wrong. The true slowdowns never change.

    Raises
    ------
    ValueError
        For an unknown ``how``, or ``random`` without ``rng``.
    """
    if how not in PRIORS:
        raise ValueError(f"priors must be one of {', '.join(PRIORS)}, got {how!r}")
    out = dict(types)
    soft = [n for n, t in types.items() if not t.solid]
    if how == "swapped" and "grass" in types and "bush" in types:
        g, b = types["grass"], types["bush"]
        out["grass"] = dataclasses.replace(g, prior_mean=b.prior_mean, prior_std=b.prior_std)
        out["bush"] = dataclasses.replace(b, prior_mean=g.prior_mean, prior_std=g.prior_std)
    elif how in ("pessimistic", "optimistic"):
        mean, std = (230.0, 15.0) if how == "pessimistic" else (5.0, 5.0)
        for n in soft:
            out[n] = dataclasses.replace(types[n], prior_mean=mean, prior_std=std)
    elif how == "random":
        if rng is None:
            raise ValueError("priors='random' needs an rng")
        for n in soft:
            out[n] = dataclasses.replace(types[n], prior_mean=round(float(rng.uniform(0.0, 250.0)), 1),
                                         prior_std=30.0)
    return out


MIN_PATCH_RADIUS_M = 0.01
"""The smallest patch radius (m) :func:`generate_scenario` takes: below it a patch's polygon can
round to zero area, which the loader refuses."""


def generate_scenario(seed: int, *, size_m: tuple[float, float] = (40.0, 30.0), density: float = 4.0,
                      mix: Mapping[str, float] | None = None, priors: str = "right", belts: int = 0,
                      resolution: float = 0.2, patch_radius_m: float = 2.0, clearance_m: float = 1.5,
                      name: str | None = None, prior_seed: int | None = None,
                      map_errors: MapErrors | None = None) -> Scenario:
    """A random vegetation scenario, as ``vegplan generate`` writes it.

    Parameters
    ----------
    seed : int
        Same seed and parameters, same scenario (the priors' draw included).
    size_m : (float, float)
        Width and height of the field (m).
    density : float
        Obstacles per 100 m^2 (``field`` has about 9).
    mix : mapping of str to float, optional
        Relative frequency of each of :data:`DEFAULT_TYPES` (default 55 % grass, 30 % bush,
        10 % tree, 5 % rock); types given 0 or left out do not appear.
    priors : str
        One of :data:`PRIORS`: the types' priors right (default) or wrong in a stated way.
    belts, resolution, patch_radius_m, clearance_m
        As in :func:`random_scenario` (m).
    name : str, optional
        Default ``random-<seed>``.
    prior_seed : int, optional
        Seed of the ``random`` priors' draw instead of ``seed`` (the fields of one site share it).
    map_errors : MapErrors, optional
        Make the robot's map wrong (:func:`with_map_errors`, drawn from ``seed``); the field
        itself is the one drawn without them.

    Raises
    ------
    ValueError
        Before anything is drawn, for what the scenario loader would refuse or what cannot be
        generated: a seed outside ``[0, 2**63)``, a size not finite, at most 4 m x 2 m or beyond
        5e6 m a side, a resolution below 0.1 mm, above the smaller side or giving more than
        :data:`vegplan.scenario.MAX_CELLS` cells, a negative density or more than
        :data:`MAX_OBSTACLES` obstacles, a patch radius above the smaller side, belts outside
        0..1000, an unknown type in ``mix`` or unknown ``priors``; and, after
        :data:`MAX_DRAWS_PER_OBSTACLE` draws per obstacle, when the obstacles cannot be placed
        clear of the start and the goal (the field is too small for them).
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) < MAX_SEED:
        raise ValueError(f"seed must be an integer in [0, 2**63), got {seed!r}")
    w, h = _check_size(size_m)
    resolution = _check_resolution(resolution, w, h)
    density = _check_density(density, w, h)
    patch_radius_m, clearance_m = _check_patch_and_clearance(patch_radius_m, clearance_m, w, h)
    _check_belts_and_name(belts, name)
    mix = _check_mix(mix)
    seq = np.random.SeedSequence(int(seed))
    field_seq, prior_seq = seq.spawn(2)
    used = {k: t for k, t in DEFAULT_TYPES.items() if mix is None or k in mix}
    if prior_seed is not None:
        prior_seq = np.random.SeedSequence([int(prior_seed), 0x517E])
    types = wrong_priors(used, priors, np.random.default_rng(prior_seq))
    n = int(round(density * w * h / 100.0))
    label = name or f"random-{seed}"
    s = random_scenario(np.random.default_rng(field_seq), (w, h), n, resolution, types=types, mix=mix,
                        patch_radius_m=patch_radius_m, clearance_m=clearance_m, belts=belts, name=label)
    _warn_if_mix_missed(s, mix or {k: v for k, v in _MIX.items() if k in used})
    desc = (f"random field {w:g} m x {h:g} m, {n} obstacles ({density:g} per 100 m^2), priors {priors}"
            + (f", {belts} belts" if belts else "") + f"; vegplan generate seed {seed}")
    if map_errors is not None and map_errors.any:
        s = with_map_errors(s, map_errors, np.random.default_rng(np.random.SeedSequence([int(seed), 0xE770])))
        desc += f"; map errors {map_errors}"
    return dataclasses.replace(s, description=desc)


@dataclasses.dataclass(frozen=True)
class MapErrors:
    """How wrong a generated field's map is (:func:`with_map_errors`).

    Attributes
    ----------
    mislabel : float
        Fraction of the passable patches (grass, bush) the map calls another passable type.
    unmapped : float
        Fraction of the passable patches the map does not show (of those left labelled right).
    offset : float
        How far (m) the whole map is shifted, in a random direction.
    """

    mislabel: float = 0.0
    unmapped: float = 0.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        for k in ("mislabel", "unmapped"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
                raise ValueError(f"map errors: {k} must be a fraction in [0, 1], got {v!r}")
        v = self.offset
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 100.0:
            raise ValueError(f"map errors: offset must be a distance in [0, 100] m, got {v!r}")

    @property
    def any(self) -> bool:
        """True when the map is wrong at all."""
        return bool(self.mislabel or self.unmapped or self.offset)

    def __str__(self) -> str:
        return f"mislabel={self.mislabel:g},unmapped={self.unmapped:g},offset={self.offset:g}"


def parse_map_errors(text: str) -> MapErrors:
    """``mislabel=0.2,unmapped=0.1,offset=1.0`` (any of the three, in any order) as :class:`MapErrors`.

    Raises
    ------
    ValueError
        For an unknown name, a value that is not a number, or one out of range.
    """
    kw: dict[str, float] = {}
    for item in str(text).split(","):
        k, sep, v = item.partition("=")
        k = k.strip()
        if not sep or k not in ("mislabel", "unmapped", "offset"):
            raise ValueError(f"map errors must look like mislabel=0.2,unmapped=0.1,offset=1.0, got {text!r}")
        try:
            f = float(v)
        except ValueError:
            raise ValueError(f"map errors: {k} must be a number, got {v.strip()!r}") from None
        if not math.isfinite(f):
            raise ValueError(f"map errors: {k} must be finite, got {v.strip()!r}")
        kw[k] = f
    return MapErrors(**kw)


def with_map_errors(scenario: Scenario, errors: MapErrors, rng: np.random.Generator) -> Scenario:
    """``scenario`` with its map made wrong, the world unchanged: ``round(mislabel * n)`` of its ``n``
    passable patches given another passable type in the map (``mapped_as``), ``round(unmapped * n)``
    others left out of it (``mapped = false``), and the map shifted by ``offset`` m in a direction
    drawn from ``rng`` (one that keeps the start and the goal clear of the shifted solids, if any of
    64 draws does). Solids stay in the map as what they are."""
    obs = list(scenario.obstacles)
    passable = [t for t, ty in scenario.types.items() if not ty.solid]
    cand = [i for i, o in enumerate(obs) if not scenario.types[o.type].solid]
    n = len(cand)
    order = [cand[int(k)] for k in rng.permutation(n)]
    k_mis = int(round(errors.mislabel * n)) if len(passable) > 1 else 0
    k_un = min(int(round(errors.unmapped * n)), n - k_mis)
    for i in order[:k_mis]:
        others = [t for t in passable if t != obs[i].type]
        obs[i] = dataclasses.replace(obs[i], mapped_as=others[int(rng.integers(len(others)))])
    for i in order[k_mis:k_mis + k_un]:
        obs[i] = dataclasses.replace(obs[i], mapped=False)
    offset = (0.0, 0.0)
    if errors.offset > 0:
        solids = [o.polygon for o in obs if o.mapped and scenario.types[o.type].solid]
        import shapely

        for _ in range(64):
            a = float(rng.uniform(0.0, 2.0 * math.pi))
            offset = (round(errors.offset * math.cos(a), 3), round(errors.offset * math.sin(a), 3))
            pts = [shapely.Point(p.x - offset[0], p.y - offset[1]) for p in (scenario.start, scenario.goal)]
            if not any(poly.intersects(pt) for poly in solids for pt in pts):
                break
    return dataclasses.replace(scenario, obstacles=tuple(obs), map_offset=offset, world_indices=None)


def _check_size(size_m: tuple[float, float]) -> tuple[float, float]:
    """The field's width and height (m), finite, above 4 m x 2 m and within the coordinate range."""
    w, h = (_finite(v, "size") for v in size_m)
    if not (w > 4.0 and h > 2.0):
        raise ValueError(f"size must be finite, wider than 4 m and taller than 2 m, got {w:g} x {h:g}")
    if max(w, h) > MAX_COORDINATE_M / 2:
        raise ValueError(f"size must be at most {MAX_COORDINATE_M / 2:g} m a side (scenario coordinates stay within "
                         f"+-{MAX_COORDINATE_M:g} m), got {w:g} x {h:g}")
    return w, h


def _check_resolution(resolution: float, w: float, h: float) -> float:
    """The cell side (m), between :data:`MIN_RESOLUTION_M` and the smaller side, within the cell cap."""
    resolution = _finite(resolution, "resolution")
    if not MIN_RESOLUTION_M <= resolution <= min(w, h):
        raise ValueError(f"resolution must be between {MIN_RESOLUTION_M:g} m and the field's smaller side "
                         f"({min(w, h):g} m), got {resolution:g}")
    cells = (w / resolution) * (h / resolution)
    if cells > MAX_CELLS:
        raise ValueError(f"{w:g} m x {h:g} m at {resolution:g} m is {cells:.3g} cells, more than the {MAX_CELLS:.3g} a "
                         "scenario may have: use a coarser resolution or a smaller size")
    return resolution


def _check_density(density: float, w: float, h: float) -> float:
    """Obstacles per 100 m^2, non-negative and giving at most :data:`MAX_OBSTACLES` obstacles."""
    density = _finite(density, "density")
    if density < 0:
        raise ValueError(f"density must be >= 0 obstacles per 100 m^2, got {density:g}")
    expected = density * w * h / 100.0
    if not expected <= MAX_OBSTACLES:
        raise ValueError(f"density {density:g} per 100 m^2 on {w:g} m x {h:g} m is {expected:.3g} obstacles, more than "
                         f"the {MAX_OBSTACLES:,} a generated scenario may have")
    return density


def _check_patch_and_clearance(patch_radius_m: float, clearance_m: float, w: float,
                               h: float) -> tuple[float, float]:
    """The patch radius and the clearance (m), as floats within the field's sides."""
    patch_radius_m = _finite(patch_radius_m, "patch radius")
    if not MIN_PATCH_RADIUS_M <= patch_radius_m <= min(w, h):  # smaller blobs come out degenerate
        raise ValueError(f"patch radius must be at least {MIN_PATCH_RADIUS_M:g} m and at most the field's smaller "
                         f"side ({min(w, h):g} m), got {patch_radius_m:g}")
    clearance_m = _finite(clearance_m, "clearance")
    if not 0 <= clearance_m <= max(w, h):
        raise ValueError(f"clearance must be between 0 and the field's larger side ({max(w, h):g} m), got {clearance_m:g}")
    return patch_radius_m, clearance_m


def _check_belts_and_name(belts: int, name: str | None) -> None:
    """Belts an integer in 0..1000; a name, when given, non-empty text that UTF-8 can encode."""
    if isinstance(belts, bool) or not isinstance(belts, (int, np.integer)) or not 0 <= belts <= 1000:
        raise ValueError(f"belts must be an integer in [0, 1000], got {belts!r}")
    if name is not None:
        if not isinstance(name, str) or not name:
            raise ValueError(f"name must be a non-empty string, got {name!r}")
        try:
            name.encode("utf-8")
        except UnicodeEncodeError:
            raise ValueError(f"name must be text that UTF-8 can encode, got {name!r}") from None


def _check_mix(mix: Mapping[str, float] | None) -> dict[str, float] | None:
    """The mix's positive weights of known types, or None for the default mix."""
    if mix is None:
        return None
    unknown = set(mix) - set(DEFAULT_TYPES)
    if unknown:
        raise ValueError(f"unknown types in the mix: {sorted(unknown)}; known: {', '.join(DEFAULT_TYPES)}")
    if any(not math.isfinite(v) or v < 0 for v in mix.values()) or not 0 < sum(mix.values()) < math.inf:
        raise ValueError(f"the mix needs non-negative weights, one at least positive, got {dict(mix)}")
    return {k: v for k, v in mix.items() if v > 0}


def _finite(v: object, what: str) -> float:
    """``v`` as a finite float, else a ValueError naming ``what``."""
    try:
        f = float(v)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{what} must be a number, got {v!r}") from None
    if not math.isfinite(f):
        raise ValueError(f"{what} must be finite, got {v!r}")
    return f


def _warn_if_mix_missed(s: Scenario, mix: Mapping[str, float]) -> None:
    """Patches that cannot keep clear of the start and goal are redrawn, so on a field too small for
    them the mix drifts towards the small solids: say so rather than write it silently."""
    n = len(s.obstacles)
    total = sum(mix.values())
    if n < 20 or total <= 0:
        return
    got = {t: sum(o.type == t for o in s.obstacles) / n for t in mix}
    off = {t: (got[t], mix[t] / total) for t in mix if abs(got[t] - mix[t] / total) > 0.15}
    if off:
        parts = ", ".join(f"{t} {a:.0%} (asked {b:.0%})" for t, (a, b) in sorted(off.items()))
        log.warning("the generated mix differs from the one asked: %s; the field is too small or too crowded for "
                    "its vegetation patches to keep clear of the start and goal (a larger --size or a lower "
                    "--density)", parts)


_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _str(v: str) -> str:
    # a JSON string is a TOML basic string, but for DEL, which TOML wants escaped
    return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007F")


def _key(k: str) -> str:
    return k if _BARE_KEY.match(k) else _str(k)


def _num(v: float) -> str:
    f = float(v)
    if math.isnan(f):
        return "nan"
    if math.isinf(f):
        return "inf" if f > 0 else "-inf"
    return repr(f)


def scenario_to_toml(scenario: Scenario) -> str:
    """The scenario as the TOML text :func:`vegplan.load_scenario` reads back to an equal scenario.

    Obstacles are written as polygons (circles were turned into polygons when read; GeoJSON
    vegetation is written inline), every float exactly (``repr``).

    Raises
    ------
    ValueError
        For a scenario with a static map layer (``static_map``), which has no inline form.
    """
    s = scenario
    if getattr(s, "static_layer", None) is not None:
        raise ValueError(f"scenario {s.name!r} has a static map layer, which cannot be written inline as TOML")
    xmin, ymin, xmax, ymax = s.bounds
    out = [f"name = {_str(s.name)}", f"description = {_str(s.description)}", f"resolution = {_num(s.resolution)}",
           f"footprint_radius = {_num(s.footprint_radius)}", "", "[bounds]",
           f"xmin = {_num(xmin)}", f"ymin = {_num(ymin)}", f"xmax = {_num(xmax)}", f"ymax = {_num(ymax)}"]
    for key, p in (("start", s.start), ("goal", s.goal)):
        out += ["", f"[{key}]", f"x = {_num(p.x)}", f"y = {_num(p.y)}", f"yaw = {_num(p.yaw)}"]
    if tuple(s.map_offset) != (0.0, 0.0):
        out += ["", "[map]", f"offset = [{_num(s.map_offset[0])}, {_num(s.map_offset[1])}]"]
    for name, t in s.types.items():
        out += ["", f"[types.{_key(name)}]", f"prior_mean = {_num(t.prior_mean)}", f"prior_std = {_num(t.prior_std)}",
                f"true_slowdown_mean = {_num(t.true_slowdown_mean)}",
                f"true_slowdown_std = {_num(t.true_slowdown_std)}"]
        if t.color is not None:
            out.append(f"color = {_str(t.color)}")
    for o in s.obstacles:
        verts = ", ".join(f"[{_num(x)}, {_num(y)}]" for x, y in o.vertices)
        out += ["", "[[obstacles]]", f"id = {_str(o.id)}", f"type = {_str(o.type)}"]
        if o.mapped_as is not None:
            out.append(f"mapped_as = {_str(o.mapped_as)}")
        if not o.mapped:
            out.append("mapped = false")
        out.append(f"polygon = [{verts}]")
    return "\n".join(out) + "\n"


def write_scenario(path: str | os.PathLike[str], scenario: Scenario) -> None:
    """Write ``scenario`` to ``path`` as TOML (:func:`scenario_to_toml`), atomically.

    The text is read back by the scenario loader (:func:`vegplan.scenario.parse_scenario`) first,
    so that only what loads is written.

    Raises
    ------
    ValueError
        When the loader would refuse the text (its message); nothing is written.
    """
    import tomllib

    from .errors import ScenarioError
    from .scenario import parse_scenario

    text = scenario_to_toml(scenario)
    try:
        parse_scenario(tomllib.loads(text), str(path))
    except (ScenarioError, tomllib.TOMLDecodeError) as e:
        raise ValueError(f"not written, as the scenario loader would refuse it: {e}") from None
    data = text.encode("utf-8")
    atomic_write(path, lambda fh: fh.write(data))


def generate_site(site: int, missions: int = 4, **options: Any) -> list[Scenario]:
    """The fields of one site, for a campaign: ``missions`` new layouts with the same obstacle
    types, true costs and (right or wrong) priors, as a farm's next fields would be.

    Parameters
    ----------
    site : int
        The site's seed: same site, same fields. Mission ``k`` (1-based) is
        :func:`generate_scenario` with seed ``site * 1000 + k``, the priors drawn with the site's
        seed, and the name ``site-<site>-<k>``.
    missions : int
        How many fields (>= 1).
    **options
        Passed to :func:`generate_scenario` (``size_m``, ``density``, ``priors``, ``belts``, ...).

    Examples
    --------
    >>> a, b = generate_site(3, 2, priors="random", density=2.0)
    >>> a.name, b.name, a.types == b.types, len(a.obstacles) == len(b.obstacles), a.obstacles == b.obstacles
    ('site-3-1', 'site-3-2', True, True, False)
    """
    if isinstance(missions, bool) or not isinstance(missions, int) or not 1 <= missions <= 10_000:
        raise ValueError(f"a site needs 1 to 10000 missions, got {missions!r}")
    if isinstance(site, bool) or not isinstance(site, int) or not 0 <= site < 2**53:
        raise ValueError(f"a site's seed must be an integer in [0, 2**53), got {site!r}")
    opts = {k: v for k, v in options.items() if k not in ("name", "prior_seed")}
    return [generate_scenario(site * 1000 + k, name=f"site-{site}-{k}", prior_seed=site, **opts)
            for k in range(1, missions + 1)]
