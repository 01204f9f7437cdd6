"""Scenarios: the world a mission runs in, read from TOML (and GeoJSON for vegetation).

A scenario has rectangular bounds (m), a grid resolution (m), the radius of the disk footprint
used to rasterise obstacles into the costmap (m), start and goal poses (m, rad), obstacle types
(a prior belief in costmap units, and the true slowdown a simulator applies) and polygon
obstacles (vertices in metres, counter-clockwise or not, each of a known type).

TOML layout (every length in metres, every cost in costmap units)::

    name = "example"
    description = "free text"
    resolution = 0.2
    footprint_radius = 0.335        # optional, default: half the Husky's width
    vegetation_geojson = "veg.json" # optional, relative to this file (metres, or see [frame])
    vegetation_crs = "EPSG:4326"    # optional: the GeoJSON is in this CRS; needs [frame]
    static_map = "map.yaml"         # optional: a Nav2 map under the vegetation (walls lethal), or
                                    # [static_map] file = "map.yaml", unknown_cost = 100.0
    [frame]                         # optional: project GIS vegetation (vegplan.maps.gis)
    kind = "local"                  # transverse Mercator about origin_lonlat, or "utm" with zone
    origin_lonlat = [8.6, 47.4]
    [bounds]
    xmin = 0.0
    ymin = 0.0
    xmax = 20.0
    ymax = 10.0
    [start]
    x = 1.0
    y = 5.0
    yaw = 0.0                       # optional, rad
    [goal]
    x = 19.0
    y = 5.0
    [types.grass]
    prior_mean = 20.0
    prior_std = 15.0
    true_slowdown_mean = 0.1        # fraction of commanded speed lost, in [0, 1]
    true_slowdown_std = 0.03        # optional, default 0
    color = "#7cb342"               # optional, for plots
    [[obstacles]]
    id = "g1"                       # optional, default "<type>-<index>"
    type = "grass"
    polygon = [[4.0, 4.0], [6.0, 4.0], [6.0, 6.0], [4.0, 6.0]]
    [[obstacles]]
    type = "grass"
    circle = { center = [8.0, 5.0], radius = 1.0 }   # a 32-gon
    mapped_as = "bush"              # optional: what the robot's map calls it (its type is the truth)
    mapped = true                   # optional: false for vegetation the robot's map does not show
    [map]                           # optional: the robot's map is shifted from the world
    offset = [0.5, -0.3]            # (m): a mapped polygon lies at its vertices plus this

A type whose true slowdown mean is 1 is *solid* (a trunk, a rock, a wall). The simulators and the
oracle use the world (the obstacles as they are); the planner, the learners and the baselines that
plan on beliefs use the robot's map (:meth:`Scenario.map_view`).

Validation refuses, with a message naming the file and the field: unknown keys in any table,
wrong types, numbers that parse but cannot be used (not finite, integers too large for a float,
coordinates beyond +-1e7 m (:data:`MAX_COORDINATE_M`), a resolution below 0.1 mm or larger than the
map, a footprint radius larger than the map's diagonal, more than 5e7 cells), empty type names,
colours matplotlib cannot read, and files that cannot be scenario files (a FIFO, a device, more
than 256 MiB, nesting deeper than the parser's recursion limit).
"""

from __future__ import annotations

import json
import math
import re
import reprlib
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from types import MappingProxyType
from typing import Any, Collection, Mapping, Sequence

import numpy as np
import shapely
from shapely.geometry import Polygon

from ._io import read_input
from .beliefs import Belief, BeliefDB
from .errors import ScenarioError
from .geometry.footprint import HUSKY
from .geometry.polygons import polygons_of_vertices
from .types import Pose

__all__ = [
    "ObstacleType",
    "Obstacle",
    "Scenario",
    "load_scenario",
    "parse_scenario",
    "builtin_scenarios",
    "read_geojson_obstacles",
    "DEFAULT_SCENARIO",
    "HUSKY_HALF_WIDTH",
    "MAX_COORDINATE_M",
    "MIN_RESOLUTION_M",
    "MAX_CELLS",
]

DEFAULT_SCENARIO = "field"
HUSKY_HALF_WIDTH = HUSKY.inradius
"""Half the Husky's width, 0.335 m: the default raster disk radius (its inscribed circle)."""
_CIRCLE_VERTICES = 32
MAX_COORDINATE_M = 1e7
"""Largest absolute coordinate (m) in a scenario: beyond it cell centres lose their precision
(use a local frame, as for GeoJSON)."""
MIN_RESOLUTION_M = 1e-4
"""Smallest grid resolution (m)."""
MAX_CELLS = 5e7
"""Most cells a scenario's grid may have."""

_repr = reprlib.Repr()
_repr.maxstring = 60
_repr.maxother = 60
_repr.maxlist = _repr.maxtuple = _repr.maxdict = 6
_repr.maxlevel = 3


def _short(v: Any) -> str:
    """A bounded, one-line repr of a value for an error message."""
    try:
        return _repr.repr(v)
    except Exception:  # a value whose repr fails cannot be named in full
        return f"<{type(v).__name__}>"


def _key(name: Any) -> str:
    """A table key as it may appear in a message: itself when short and printable, else its repr."""
    return name if isinstance(name, str) and name.isprintable() and 0 < len(name) <= 60 else _short(name)


@dataclass(frozen=True, slots=True)
class ObstacleType:
    """An obstacle type and what is believed and true about it.

    Attributes
    ----------
    name : str
    prior_mean, prior_std : float
        Prior belief of the cost, costmap units.
    true_slowdown_mean, true_slowdown_std : float
        The fraction of commanded speed a simulator removes inside such an obstacle, in [0, 1];
        1 means solid.
    color : str or None
        A matplotlib colour for plots.
    """

    name: str
    prior_mean: float
    prior_std: float
    true_slowdown_mean: float
    true_slowdown_std: float = 0.0
    color: str | None = None

    @property
    def solid(self) -> bool:
        """True when the type stops the robot (true slowdown 1)."""
        return self.true_slowdown_mean >= 1.0

    @property
    def prior(self) -> Belief:
        return Belief(self.prior_mean, self.prior_std)


@dataclass(frozen=True, slots=True)
class Obstacle:
    """A polygon obstacle instance.

    Attributes
    ----------
    id : str
        Unique within its scenario.
    type : str
        Name of its :class:`ObstacleType`.
    vertices : tuple of (float, float)
        Polygon vertices in metres, not closed (the first is not repeated).
    """

    id: str
    type: str
    vertices: tuple[tuple[float, float], ...]
    mapped_as: str | None = None
    """The type the robot's map calls it, when the map is wrong about it (None: its ``type``)."""
    mapped: bool = True
    """False for an obstacle in the world that the robot's map does not show."""

    @property
    def polygon(self) -> Polygon:
        """The obstacle as a shapely polygon."""
        return Polygon(self.vertices)

    @property
    def map_type(self) -> str:
        """The type the robot's map gives it (``mapped_as``, else ``type``)."""
        return self.type if self.mapped_as is None else self.mapped_as


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. Build one with :func:`load_scenario` or :func:`parse_scenario`."""

    name: str
    bounds: tuple[float, float, float, float]
    resolution: float
    start: Pose
    goal: Pose
    types: Mapping[str, ObstacleType]
    obstacles: tuple[Obstacle, ...]
    footprint_radius: float = HUSKY_HALF_WIDTH
    description: str = ""
    source: str = "<memory>"
    static_layer: Any = field(default=None, compare=False)
    """A :class:`vegplan.maps.static.StaticLayer` under the vegetation (walls and free ground from a Nav2
    map: the scenario key ``static_map``), or None."""
    map_offset: tuple[float, float] = (0.0, 0.0)
    """How far (m) the robot's map is shifted from the world (``[map] offset``): a mapped polygon
    lies at its world vertices plus this."""
    world_indices: tuple[int, ...] | None = field(default=None, compare=False)
    """In a map view (:meth:`map_view`), the world obstacle each obstacle is (by index); None in
    a scenario that is the world."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "types", MappingProxyType(dict(self.types)))
        object.__setattr__(self, "obstacles", tuple(self.obstacles))

    # a mappingproxy does not pickle; scenarios cross process boundaries (sweeps, workers)
    def __getstate__(self) -> dict[str, Any]:
        return {**{k: v for k, v in self.__dict__.items() if k != "_map_view"}, "types": dict(self.types)}

    def __setstate__(self, state: dict[str, Any]) -> None:
        for k, v in state.items():
            object.__setattr__(self, k, MappingProxyType(v) if k == "types" else v)

    @property
    def grid_shape(self) -> tuple[int, int]:
        """``(rows, cols)`` of the costmap covering the bounds at :attr:`resolution`."""
        xmin, ymin, xmax, ymax = self.bounds
        return (int(math.ceil((ymax - ymin) / self.resolution - 1e-9)),
                int(math.ceil((xmax - xmin) / self.resolution - 1e-9)))

    @property
    def origin(self) -> tuple[float, float]:
        return (self.bounds[0], self.bounds[1])

    @property
    def map_differs(self) -> bool:
        """True when the robot's map is not the world: an obstacle mislabelled (``mapped_as``) or
        missing (``mapped = false``), or the map shifted (``[map] offset``)."""
        return self.map_offset != (0.0, 0.0) or any(o.mapped_as is not None or not o.mapped
                                                     for o in self.obstacles)

    def map_view(self) -> Scenario:
        """The scenario as the robot's map shows it: the mapped obstacles only, each of the type the
        map calls it, shifted by :attr:`map_offset`; :attr:`world_indices` says which world
        obstacle each is. The simulators and the oracle use the world (this scenario); the planner,
        the learners and the baselines that plan on beliefs use the map. Without a map error, the
        scenario itself."""
        cached = self.__dict__.get("_map_view")
        if cached is not None:
            return cached  # type: ignore[no-any-return]
        if not self.map_differs:
            return self
        dx, dy = self.map_offset
        keep = [i for i, o in enumerate(self.obstacles) if o.mapped]
        obs = tuple(Obstacle(self.obstacles[i].id, self.obstacles[i].map_type,
                             tuple((x + dx, y + dy) for x, y in self.obstacles[i].vertices)) for i in keep)
        view = Scenario(self.name, self.bounds, self.resolution, self.start, self.goal, dict(self.types), obs,
                        self.footprint_radius, self.description, self.source, self.static_layer, (0.0, 0.0),
                        tuple(keep))
        object.__setattr__(self, "_map_view", view)
        return view

    def prior_beliefs(self) -> BeliefDB:
        """The prior belief of every type, as a :class:`~vegplan.beliefs.BeliefDB`."""
        return BeliefDB({n: t.prior for n, t in self.types.items()})

    def obstacle_types(self) -> tuple[str, ...]:
        """The type name of each obstacle, by index."""
        return tuple(o.type for o in self.obstacles)

    def true_slowdowns(self, rng: np.random.Generator) -> np.ndarray:
        """Draw the true slowdown of every obstacle (in [0, 1]) from its type, with ``rng``."""
        out = np.empty(len(self.obstacles))
        for i, o in enumerate(self.obstacles):
            t = self.types[o.type]
            out[i] = 1.0 if t.solid else float(np.clip(rng.normal(t.true_slowdown_mean, t.true_slowdown_std), 0.0, 1.0))
        return out


# -- parsing -------------------------------------------------------------------------------------

class _Ctx:
    """Where we are in a file, for error messages."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, where: str, msg: str) -> ScenarioError:
        return ScenarioError(f"{self.source}: {where}: {msg}" if where else f"{self.source}: {msg}")

    def number(self, d: Mapping[str, Any], key: str, where: str, default: float | None = None) -> float:
        full = f"{where}.{key}" if where else key
        if key not in d:
            if default is not None:
                return default
            raise self.fail(full, "missing")
        return self.value(d[key], full)

    def value(self, v: Any, full: str, limit: float | None = None) -> float:
        """``v`` as a finite float (within +-``limit`` if given), or an error naming ``full``."""
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(full, f"must be a number, got {_short(v)}")
        try:
            f = float(v)
        except OverflowError:
            raise self.fail(full, f"is too large for a float, got {_short(v)}") from None
        if not math.isfinite(f):
            raise self.fail(full, f"must be finite, got {_short(v)}")
        if limit is not None and abs(f) > limit:
            raise self.fail(full, f"must be within +-{limit:g}, got {f!r}")
        return f

    def keys(self, d: Mapping[str, Any], allowed: set[str], where: str) -> None:
        unknown = set(d) - allowed
        if unknown:
            raise self.fail(where, f"unknown keys {_short(sorted(unknown))}; allowed: {sorted(allowed)}")

    def coordinate(self, d: Mapping[str, Any], key: str, where: str) -> float:
        full = f"{where}.{key}" if where else key
        if key not in d:
            raise self.fail(full, "missing")
        return self.value(d[key], full, MAX_COORDINATE_M)

    def table(self, d: Mapping[str, Any], key: str, where: str = "") -> Mapping[str, Any]:
        full = f"{where}.{key}" if where else key
        if key not in d:
            raise self.fail(full, "missing")
        v = d[key]
        if not isinstance(v, dict):
            raise self.fail(full, f"must be a table, got {type(v).__name__}")
        return v

    def point(self, v: Any, where: str) -> tuple[float, float]:
        if not isinstance(v, (list, tuple)) or len(v) != 2:
            raise self.fail(where, f"must be a point [x, y] in metres, got {_short(v)}")
        out = []
        for c in v:
            if isinstance(c, bool) or not isinstance(c, (int, float)):
                raise self.fail(where, f"coordinates must be finite numbers, got {_short(v)}")
            try:
                f = float(c)
            except OverflowError:
                f = math.inf
            if not math.isfinite(f) or abs(f) > MAX_COORDINATE_M:
                raise self.fail(where, f"coordinates must be finite numbers within +-{MAX_COORDINATE_M:g} m, "
                                       f"got {_short(v)}")
            out.append(f)
        return (out[0], out[1])


def _pose(ctx: _Ctx, d: Mapping[str, Any], key: str) -> Pose:
    t = ctx.table(d, key)
    ctx.keys(t, {"x", "y", "yaw"}, key)
    return Pose(ctx.coordinate(t, "x", key), ctx.coordinate(t, "y", key), ctx.number(t, "yaw", key, 0.0))


def _obstacle_type(ctx: _Ctx, name: str, d: Any) -> ObstacleType:
    where = f"types.{_key(name)}"
    if not isinstance(name, str) or not name.strip():
        raise ctx.fail(where, "an obstacle type needs a non-empty name")
    if not isinstance(d, dict):
        raise ctx.fail(where, "must be a table")
    mean = ctx.number(d, "prior_mean", where)
    std = ctx.number(d, "prior_std", where)
    if not 0.0 <= mean <= 254.0:
        raise ctx.fail(f"{where}.prior_mean", f"must be in [0, 254] (costmap units), got {mean}")
    if std < 0.0:
        raise ctx.fail(f"{where}.prior_std", f"must be >= 0, got {std}")
    std += 0.0  # -0.0 is 0: numpy's normal refuses a negative-signed scale
    smean = ctx.number(d, "true_slowdown_mean", where)
    sstd = ctx.number(d, "true_slowdown_std", where, 0.0)
    if not 0.0 <= smean <= 1.0:
        raise ctx.fail(f"{where}.true_slowdown_mean", f"must be in [0, 1], got {smean}")
    if sstd < 0.0:
        raise ctx.fail(f"{where}.true_slowdown_std", f"must be >= 0, got {sstd}")
    sstd += 0.0
    color = d.get("color")
    if color is not None:
        from .colors import is_color  # matplotlib is imported only for a colour that is not hex

        if not isinstance(color, str):
            raise ctx.fail(f"{where}.color", f"must be a string, got {_short(color)}")
        if not is_color(color):
            raise ctx.fail(f"{where}.color", f"{_short(color)} is not a colour matplotlib reads (use '#rrggbb' "
                                             "or a name such as 'olivedrab')")
    ctx.keys(d, {"prior_mean", "prior_std", "true_slowdown_mean", "true_slowdown_std", "color"}, where)
    return ObstacleType(name, mean, std, smean, sstd, color)


def _check_polygon(ctx: _Ctx, where: str, verts: list[tuple[float, float]]) -> tuple[tuple[float, float], ...]:
    if len(verts) >= 2 and verts[0] == verts[-1]:
        verts = verts[:-1]
    if len(verts) < 3:
        raise ctx.fail(where, f"a polygon needs at least 3 distinct vertices, got {len(verts)}")
    problem = _polygon_problem(Polygon(verts))
    if problem is not None:
        raise ctx.fail(where, f"polygon is {problem}")
    return tuple(verts)


def _polygon_problem(poly: Polygon) -> str | None:
    """What makes ``poly`` unusable as an obstacle (degenerate, or not simple), or None; the
    vectorised twin is :func:`_check_polygons`."""
    if poly.convex_hull.area <= 1e-12:
        return "degenerate (zero area)"
    if not poly.is_valid:
        return f"not simple ({shapely.is_valid_reason(poly)})"
    if poly.area <= 1e-12:
        return "degenerate (zero area)"
    return None


def _circle(ctx: _Ctx, where: str, v: Any) -> tuple[tuple[float, float], ...]:
    if not isinstance(v, dict):
        raise ctx.fail(where, "circle must be a table {center = [x, y], radius = r}")
    ctx.keys(v, {"center", "radius"}, where)
    if "center" not in v:
        raise ctx.fail(f"{where}.center", "missing")
    cx, cy = ctx.point(v["center"], f"{where}.center")
    r = ctx.coordinate(v, "radius", where)
    if r <= 0:
        raise ctx.fail(f"{where}.radius", f"must be > 0, got {r}")
    if max(abs(cx), abs(cy)) + r > MAX_COORDINATE_M:
        raise ctx.fail(where, f"reaches beyond +-{MAX_COORDINATE_M:g} m")
    a = np.linspace(0.0, 2 * math.pi, _CIRCLE_VERTICES, endpoint=False)
    verts = tuple((cx + r * math.cos(t), cy + r * math.sin(t)) for t in a)
    # a radius of 5e-324, or tiny beside the centre, collapses the 32-gon
    if _polygon_problem(Polygon(verts)) is not None:
        raise ctx.fail(f"{where}.radius", f"{r!r} is too small: the circle's {_CIRCLE_VERTICES}-gon at "
                       f"({cx:g}, {cy:g}) is degenerate (zero area or vertices rounded together)")
    return verts


def _obstacle(ctx: _Ctx, i: int, d: Any, types: Mapping[str, ObstacleType]) -> Obstacle:
    where, oid, tname = _obstacle_head(ctx, i, d, types)
    if "polygon" in d:
        raw = d["polygon"]
        if not isinstance(raw, list):
            raise ctx.fail(f"{where}.polygon", "must be a list of [x, y] points")
        verts = [ctx.point(p, f"{where}.polygon[{j}]") for j, p in enumerate(raw)]
        verts_t = _check_polygon(ctx, f"{where}.polygon", verts)
    else:
        verts_t = _circle(ctx, f"{where}.circle", d["circle"])
    return Obstacle(oid or f"{tname}-{i}", tname, verts_t, *_map_fields(ctx, where, d, types))


def _map_fields(ctx: _Ctx, where: str, d: Mapping[str, Any], types: Collection[str]) -> tuple[str | None, bool]:
    """An obstacle's ``mapped_as`` (a known type, or None) and ``mapped`` (a boolean), checked."""
    mapped_as = d.get("mapped_as")
    if mapped_as is not None and (not isinstance(mapped_as, str) or mapped_as not in types):
        raise ctx.fail(f"{where}.mapped_as", f"unknown obstacle type {_short(mapped_as)}; known: "
                                             f"{_short(sorted(types))}")
    mapped = d.get("mapped", True)
    if not isinstance(mapped, bool):
        raise ctx.fail(f"{where}.mapped", f"must be true or false, got {_short(mapped)}")
    if not mapped and mapped_as is not None:
        raise ctx.fail(f"{where}.mapped_as", "an obstacle with mapped = false is not in the map, so the map "
                                             "cannot call it anything")
    return (None if mapped_as == d.get("type") else mapped_as), mapped


def _obstacle_head(ctx: _Ctx, i: int, d: Any, types: Mapping[str, ObstacleType]) -> tuple[str, str | None, str]:
    """An obstacle entry's checks but for its shape: where it is (for messages), id, type."""
    where = f"obstacles[{i}]"
    if not isinstance(d, dict):
        raise ctx.fail(where, "must be a table")
    oid = d.get("id", None)
    if oid is not None:
        if not isinstance(oid, str) or not oid:
            raise ctx.fail(f"{where}.id", f"must be a non-empty string, got {_short(oid)}")
        where = f"{where} (id {_short(oid)})"
    if "type" not in d:
        raise ctx.fail(f"{where}.type", "missing")
    tname = d["type"]
    if not isinstance(tname, str) or tname not in types:
        raise ctx.fail(f"{where}.type", f"unknown obstacle type {_short(tname)}; known: {_short(sorted(types))}")
    shapes = [k for k in ("polygon", "circle") if k in d]
    if len(shapes) != 1:
        raise ctx.fail(where, "needs exactly one of 'polygon' or 'circle'")
    ctx.keys(d, {"id", "type", "polygon", "circle", "mapped_as", "mapped"}, where)
    return where, oid, tname


_NUMBER_TYPES = (int, float)
_POLYGON_ENTRY_KEYS = frozenset({"id", "type", "polygon"})


def _fast_vertices(raw: Any) -> tuple[tuple[float, float], ...] | None:
    """The vertices of a ``polygon`` entry when every point is a ``[x, y]`` of plain ints or
    floats (no bool) and, closing vertex dropped, there are at least 3; else None (the checked
    path, :func:`_obstacle`, then reports what is wrong). Finiteness, the coordinate limit and the
    geometry are checked for all obstacles at once (:func:`_check_polygons`)."""
    if not isinstance(raw, list):
        return None
    try:
        verts = [(float(x), float(y)) for x, y in raw
                 if type(x) in _NUMBER_TYPES and type(y) in _NUMBER_TYPES]  # noqa: E721 - bool excluded
    except (TypeError, ValueError, OverflowError):  # not pairs, or an int too large for a float
        return None
    if len(verts) != len(raw) or any(type(p) not in (list, tuple) for p in raw):
        return None
    if len(verts) >= 2 and verts[0] == verts[-1]:
        verts = verts[:-1]
    return tuple(verts) if len(verts) >= 3 else None


def _check_polygons(vertices: Sequence[tuple[tuple[float, float], ...]]) -> tuple[int | None, np.ndarray]:
    """The first index whose vertices :func:`_obstacle` would refuse (coordinates beyond the
    limit or not finite, a degenerate or non-simple polygon), or None; and the polygons."""
    bad = np.zeros(len(vertices), dtype=bool)
    try:
        polys = polygons_of_vertices(vertices)
    except shapely.errors.GEOSException:  # a ring GEOS cannot close (a NaN first vertex): stand-ins for
        # the entries with coordinates beyond the limit or not finite (only on this rare path, per vertex)
        bad[:] = [not all(math.isfinite(c) and abs(c) <= MAX_COORDINATE_M for xy in v for c in xy)
                  for v in vertices]
        stand_in = ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0))
        polys = polygons_of_vertices([stand_in if b else v for v, b in zip(vertices, bad)])
    if not len(polys):
        return None, polys
    coords, idx = shapely.get_coordinates(polys, return_index=True)
    bad_xy = ~np.all(np.isfinite(coords) & (np.abs(coords) <= MAX_COORDINATE_M), axis=1)
    bad[idx[bad_xy]] = True
    ok = ~bad  # GEOS refuses infinite coordinates outright: the geometry checks see only finite ones
    with np.errstate(invalid="ignore"):
        geom_bad = shapely.area(shapely.convex_hull(polys[ok])) <= 1e-12
        geom_bad |= ~shapely.is_valid(polys[ok])
        geom_bad |= shapely.area(polys[ok]) <= 1e-12
    bad[np.flatnonzero(ok)[geom_bad]] = True
    first = np.flatnonzero(bad)
    return (int(first[0]) if len(first) else None), polys


def _obstacles(ctx: _Ctx, raw_obs: list[Any], types: Mapping[str, ObstacleType]) -> tuple[list[Obstacle], np.ndarray]:
    """:func:`_obstacle` for every entry, the polygons' checks vectorised (the same errors, for
    the same first offending entry), and their shapely polygons."""
    fast: list[tuple[tuple[float, float], ...]] = []
    out: list[Obstacle] = []
    error: ScenarioError | None = None
    for i, d in enumerate(raw_obs):
        verts = _fast_vertices(d.get("polygon")) if isinstance(d, dict) and "circle" not in d else None
        if verts is None:  # the checked path: a circle, or something to report
            try:
                o = _obstacle(ctx, i, d, types)
            except ScenarioError as e:
                error = e
                break
        else:
            oid, tname = d.get("id"), d.get("type")
            # what _obstacle_head accepts, without its message context (a polygon entry: no circle)
            if not (type(tname) is str and tname in types and (oid is None or (type(oid) is str and oid))
                    and d.keys() <= _POLYGON_ENTRY_KEYS):
                try:
                    where, oid, tname = _obstacle_head(ctx, i, d, types)
                    fields = _map_fields(ctx, where, d, types)
                except ScenarioError as e:
                    error = e
                    break
            else:
                fields = (None, True)
            o = Obstacle(oid or f"{tname}-{i}", tname, verts, *fields)
        fast.append(o.vertices)
        out.append(o)
    first, polys = _check_polygons(fast)
    if first is not None:  # the checked path raises what it would have raised
        _obstacle(ctx, first, raw_obs[first], types)
        raise AssertionError(f"obstacles[{first}]: refused by the vectorised check only")  # pragma: no cover
    if error is not None:
        raise error
    return out, polys


def read_geojson_obstacles(path: str | Path, types: Mapping[str, ObstacleType] | Sequence[str],
                           start_index: int = 0, scenario: str | None = None) -> list[Obstacle]:
    """Read vegetation polygons from a GeoJSON FeatureCollection.

    Each feature's geometry is a ``Polygon`` (outer ring only: holes are an error) or a
    ``MultiPolygon`` (one obstacle per part); its property ``type`` names the obstacle type and
    an optional property ``id`` its id. Coordinates are taken as metres in the scenario's local
    frame (project longitude/latitude to a local metric frame before, or give the scenario a
    ``[frame]``: :mod:`vegplan.maps.gis`). A collection with a ``crs`` member is refused here:
    its coordinates are in that CRS, not in metres of the frame (``scenario``, the scenario
    file, is named in the message). Coordinates that all look like longitude/latitude (within
    +-180 and +-90, every polygon smaller than 1 cm^2 as metres) give a warning.

    Raises
    ------
    ScenarioError
        Naming the file and the feature for every problem.
    """
    p = Path(path)
    ctx = _Ctx(str(p))
    data = _read_json(ctx, read_input(p, "GeoJSON file", error=ScenarioError))
    if not isinstance(data, dict) or data.get("type") != "FeatureCollection":
        raise ctx.fail("", "expected a GeoJSON FeatureCollection")
    if "crs" in data:
        _refuse_crs_member(ctx, data, str(p), scenario)
    feats = data.get("features")
    if not isinstance(feats, list):
        raise ctx.fail("features", "must be a list")
    known = set(types)
    out: list[Obstacle] = []
    for i, f in enumerate(feats):
        out += _feature_obstacles(ctx, f"features[{i}]", f, known, start_index + len(out))
    if out and all(abs(x) <= 180.0 and abs(y) <= 90.0 for o in out for x, y in o.vertices) \
            and max(o.polygon.area for o in out) < 1e-4:
        import warnings

        warnings.warn(f"{p}: the coordinates look like longitude/latitude (all within +-180 and +-90, every polygon "
                      f"smaller than 1 cm^2 as metres), but they are read as metres of the scenario's frame: give "
                      f"the scenario vegetation_crs = \"EPSG:4326\" and a [frame] to project them", UserWarning,
                      stacklevel=2)
    return out


def _read_json(ctx: _Ctx, raw: bytes) -> Any:
    """The JSON document in ``raw``, or a ScenarioError naming the file."""
    try:
        return json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise ctx.fail("", "not a UTF-8 text file (GeoJSON is JSON)") from None
    except json.JSONDecodeError as e:
        raise ctx.fail("", f"not valid JSON (line {e.lineno}: {e.msg})") from None
    except RecursionError:
        raise ctx.fail("", "JSON nested too deeply") from None
    except ValueError as e:  # e.g. an integer with more digits than Python converts
        raise ctx.fail("", f"not usable JSON ({_short(str(e))})") from None


def _refuse_crs_member(ctx: _Ctx, data: Mapping[str, Any], file: str, scenario: str | None) -> None:
    """A collection with a ``crs`` member, read as metres of a scenario without a frame: an error."""
    from .errors import BridgeError
    from .maps.gis import crs_member_name

    try:
        crs_name = crs_member_name(data, file)
    except BridgeError as e:
        raise ScenarioError(str(e)) from None
    raise ctx.fail("crs", f"names {_short(crs_name)}, but {scenario or 'the scenario'} has no [frame], so the "
                          "coordinates would be read as metres and land in the wrong place: add a [frame] "
                          "(kind = 'local' or 'utm') to project them, or remove the crs member if they are "
                          "metres of the scenario's frame")


def _feature_head(ctx: _Ctx, where: str, f: Any, known: set[str]) -> tuple[str, str, list[Any], Any]:
    """A feature's checks but for its rings: its type name, geometry type, parts and id."""
    if not isinstance(f, dict):
        raise ctx.fail(where, "must be a Feature object")
    props = f.get("properties") or {}
    if not isinstance(props, dict):
        raise ctx.fail(f"{where}.properties", "must be an object")
    tname = props.get("type")
    if not isinstance(tname, str) or tname not in known:
        raise ctx.fail(f"{where}.properties.type",
                       f"unknown obstacle type {_short(tname)}; known: {_short(sorted(known))}")
    geom = f.get("geometry")
    if not isinstance(geom, dict) or geom.get("type") not in ("Polygon", "MultiPolygon"):
        raise ctx.fail(f"{where}.geometry", "must be a Polygon or MultiPolygon")
    coords = geom.get("coordinates")
    parts = [coords] if geom["type"] == "Polygon" else coords
    if not isinstance(parts, list):
        raise ctx.fail(f"{where}.geometry.coordinates", "must be a list")
    base_id = props.get("id")
    if base_id is not None and (isinstance(base_id, bool) or not isinstance(base_id, (str, int))
                                or base_id == ""):
        raise ctx.fail(f"{where}.properties.id", f"must be a non-empty string or an integer, got {_short(base_id)}")
    return tname, geom["type"], parts, base_id


def _outer_ring(ctx: _Ctx, pw: str, rings: Any) -> tuple[tuple[float, float], ...]:
    """The checked vertices of a GeoJSON polygon's rings, which must be its outer ring alone."""
    if not isinstance(rings, list) or not rings:
        raise ctx.fail(pw, "must be a list of linear rings")
    if len(rings) > 1:
        raise ctx.fail(pw, "polygons with holes are not supported; split the polygon")
    ring = rings[0]
    if not isinstance(ring, list):
        raise ctx.fail(pw, "ring must be a list of positions")
    verts = [ctx.point(pt[:2] if isinstance(pt, list) else pt, f"{pw}[{j}]") for j, pt in enumerate(ring)]
    return _check_polygon(ctx, pw, verts)


def _feature_obstacles(ctx: _Ctx, where: str, f: Any, known: set[str], index: int) -> list[Obstacle]:
    """The obstacles of one feature (one per polygon part); unnamed ones numbered from ``index``."""
    tname, gtype, parts, base_id = _feature_head(ctx, where, f, known)
    fields = _map_fields(ctx, f"{where}.properties", f.get("properties") or {}, known)
    out: list[Obstacle] = []
    for k, rings in enumerate(parts):
        pw = f"{where}.geometry" + (f".coordinates[{k}]" if gtype == "MultiPolygon" else "")
        verts_t = _outer_ring(ctx, pw, rings)
        oid = (f"{base_id}" if len(parts) == 1 else f"{base_id}.{k}") if base_id is not None \
            else f"{tname}-{index + len(out)}"
        out.append(Obstacle(str(oid), tname, verts_t, *fields))
    return out


def _warn_misplaced(obstacles: Sequence[Obstacle], bounds: tuple[float, ...], res: float, file: str) -> None:
    """Warn, naming them, of vegetation read from ``file`` that lies entirely outside the bounds
    or is smaller than a cell (a file in the wrong units or frame, most likely)."""
    import warnings

    box = shapely.box(*bounds)
    outside = [o.id for o in obstacles if not o.polygon.intersects(box)]
    small = [o.id for o in obstacles if o.polygon.area < res * res]

    def names(ids: list[str]) -> str:
        shown = ", ".join(_short(i) for i in ids[:3])
        return shown + (f" and {len(ids) - 3} more" if len(ids) > 3 else "")

    if outside:
        warnings.warn(f"{file}: {len(outside)} of {len(obstacles)} vegetation polygons lie entirely outside the "
                      f"bounds {tuple(bounds)} ({names(outside)}); are the coordinates in the scenario's frame?",
                      UserWarning, stacklevel=3)
    if small:
        warnings.warn(f"{file}: {len(small)} of {len(obstacles)} vegetation polygons are smaller than a cell "
                      f"({res:g} m x {res:g} m: {names(small)}); are the coordinates metres?", UserWarning,
                      stacklevel=3)


def parse_scenario(data: Mapping[str, Any], source: str = "<data>", base_dir: Path | None = None) -> Scenario:
    """Validate a scenario given as the dictionary its TOML file decodes to.

    Raises
    ------
    ScenarioError
        With a message naming ``source`` and the offending item.
    """
    ctx = _Ctx(source)
    name, desc = _name_and_description(ctx, data, source)
    bounds, res = _grid_checks(ctx, data)  # the cell cap before any obstacle is built
    width, height = bounds[2] - bounds[0], bounds[3] - bounds[1]
    radius = ctx.number(data, "footprint_radius", "", HUSKY_HALF_WIDTH)
    diagonal = math.hypot(width, height)
    if not 0 <= radius <= diagonal:
        raise ctx.fail("footprint_radius", f"must be between 0 and the map's diagonal ({diagonal:.6g} m), "
                                           f"got {radius!r}")
    start = _pose(ctx, data, "start")
    goal = _pose(ctx, data, "goal")
    raw_types = ctx.table(data, "types")
    if not raw_types:
        raise ctx.fail("types", "at least one obstacle type is needed")
    types = {n: _obstacle_type(ctx, n, d) for n, d in raw_types.items()}
    raw_obs = data.get("obstacles", [])
    if not isinstance(raw_obs, list):
        raise ctx.fail("obstacles", "must be an array of tables ([[obstacles]])")
    obstacles, polys = _obstacles(ctx, raw_obs, types)
    obstacles = list(obstacles)
    static = None
    if "static_map" in data:  # a Nav2 map under the vegetation
        from .maps.nav2 import static_layer_from_toml

        static = static_layer_from_toml(data["static_map"], base_dir, source)
    vegetation = _file_vegetation(ctx, data, base_dir, source, types, len(obstacles))
    if vegetation is not None:
        geo, file = vegetation
        _warn_misplaced(geo, bounds, res, file)
        obstacles += geo
    _check_ids(ctx, obstacles)
    if len(polys) < len(obstacles):  # the file's vegetation after its own obstacles
        polys = np.concatenate([polys, polygons_of_vertices([o.vertices for o in obstacles[len(polys):]])])
    for key, pose in (("start", start), ("goal", goal)):
        _check_pose_clear(ctx, key, pose, bounds, types, obstacles, polys)
    offset = _map_offset(ctx, data, diagonal)
    out = Scenario(name, bounds, res, start, goal, types, tuple(obstacles), radius, desc, source,  # type: ignore[arg-type]
                   static, offset)
    if out.map_differs:  # the robot plans on its map: its start and goal must be clear there too
        view = out.map_view()
        vpolys = polygons_of_vertices([o.vertices for o in view.obstacles])
        for key, pose in (("start", start), ("goal", goal)):
            try:
                _check_pose_clear(ctx, key, pose, bounds, types, view.obstacles, vpolys)
            except ScenarioError as e:
                raise ScenarioError(f"{e} in the robot's map (mapped_as, [map] offset)") from None
    return out


def _map_offset(ctx: _Ctx, data: Mapping[str, Any], diagonal: float) -> tuple[float, float]:
    """The ``[map] offset`` (m), checked: within the map's diagonal; (0, 0) without one."""
    if "map" not in data:
        return (0.0, 0.0)
    m = ctx.table(data, "map")
    ctx.keys(m, {"offset"}, "map")
    if "offset" not in m:
        return (0.0, 0.0)
    dx, dy = ctx.point(m["offset"], "map.offset")
    if math.hypot(dx, dy) > diagonal:
        raise ctx.fail("map.offset", f"shifts the map by {math.hypot(dx, dy):.6g} m, more than its diagonal "
                                     f"({diagonal:.6g} m), got {_short(m['offset'])}")
    return (dx + 0.0, dy + 0.0)


_TOP_LEVEL_KEYS = frozenset({"name", "description", "resolution", "footprint_radius", "bounds", "start", "goal",
                             "types", "obstacles", "vegetation_geojson", "vegetation_crs", "frame", "static_map",
                             "map"})


def _name_and_description(ctx: _Ctx, data: Any, source: str) -> tuple[str, str]:
    """The top-level keys checked (a table, no unknown key); the scenario's name and description."""
    if not isinstance(data, Mapping):
        raise ctx.fail("", f"a scenario is a table of keys, got {type(data).__name__}")
    unknown = set(data) - _TOP_LEVEL_KEYS
    if unknown:
        raise ctx.fail("", f"unknown top-level keys {_short(sorted(unknown))}")
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise ctx.fail("name", f"must be a non-empty string, got {_short(name)}")
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise ctx.fail("description", "must be a string")
    return name, desc


def _file_vegetation(ctx: _Ctx, data: Mapping[str, Any], base_dir: Path | None, source: str,
                     types: Mapping[str, ObstacleType], index: int) -> tuple[list[Obstacle], str] | None:
    """The vegetation of the ``vegetation_geojson`` file (projected from its CRS when the scenario
    has a ``[frame]``), unnamed polygons numbered from ``index``, and how to name the file in a
    warning; None without such vegetation."""
    if "vegetation_crs" in data or "frame" in data:  # GIS vegetation, projected to metres
        from .maps.gis import vegetation_from_toml

        projected = vegetation_from_toml(data, base_dir, source, types)  # validates the frame first
        if projected is not None:
            geo: list[Obstacle] = []
            for p in projected:
                where = f"vegetation_geojson: {p.id or p.type}"
                verts = _check_polygon(ctx, where, list(p.vertices))
                fields = _map_fields(ctx, f"{where}.properties", getattr(p, "properties", {}), types)
                geo.append(Obstacle(p.id or f"{p.type}-{index + len(geo)}", p.type, verts, *fields))
            return geo, f"{source}: vegetation_geojson {data['vegetation_geojson']}"
    if "vegetation_geojson" not in data:
        return None
    g = data["vegetation_geojson"]
    if not isinstance(g, str) or not g:
        raise ctx.fail("vegetation_geojson", "must be a file path")
    gp = Path(g)
    if not gp.is_absolute() and base_dir is not None:
        gp = base_dir / gp
    return read_geojson_obstacles(gp, types, start_index=index, scenario=source), str(gp)


def _check_ids(ctx: _Ctx, obstacles: Sequence[Obstacle]) -> None:
    """Every obstacle id once only."""
    seen: dict[str, int] = {}
    for i, o in enumerate(obstacles):
        if o.id in seen:
            raise ctx.fail(f"obstacles[{i}]", f"duplicate id {_short(o.id)} (also obstacles[{seen[o.id]}])")
        seen[o.id] = i


def _check_pose_clear(ctx: _Ctx, key: str, pose: Pose, bounds: tuple[float, ...], types: Mapping[str, ObstacleType],
                      obstacles: Sequence[Obstacle], polys: np.ndarray) -> None:
    """The start or the goal (``key``) inside the bounds and outside every solid obstacle."""
    if not (bounds[0] <= pose.x < bounds[2] and bounds[1] <= pose.y < bounds[3]):
        raise ctx.fail(key, f"({pose.x}, {pose.y}) is outside the bounds {bounds}")
    if not obstacles:
        return
    solid = np.fromiter((types[o.type].solid for o in obstacles), dtype=bool, count=len(obstacles))
    hit = np.flatnonzero(solid & shapely.intersects(polys, shapely.Point(pose.x, pose.y)))
    if len(hit):
        o = obstacles[int(hit[0])]
        raise ctx.fail(key, f"({pose.x}, {pose.y}) is inside solid obstacle {_short(o.id)} ({_key(o.type)})")


def _builtin_dir() -> Traversable:
    return resources.files("vegplan") / "scenarios"


def builtin_scenarios() -> list[str]:
    """Names of the scenarios shipped with vegplan (sorted)."""
    return sorted(p.name[:-5] for p in _builtin_dir().iterdir() if p.name.endswith(".toml"))


def load_scenario(name_or_path: str | Path = DEFAULT_SCENARIO) -> Scenario:
    """Load a built-in scenario by name, or a scenario file (``.toml``) by path.

    Raises
    ------
    ScenarioError
        If there is no such built-in scenario or file, or the file is malformed.

    Examples
    --------
    >>> load_scenario("resistance_zone").bounds
    (-10.5, -10.5, 10.5, 10.5)
    """
    s = str(name_or_path)
    p = Path(s)
    if not s.endswith(".toml") and not p.exists():
        res = _builtin_dir() / f"{s}.toml"
        if not res.is_file():
            import difflib

            close = difflib.get_close_matches(s, builtin_scenarios(), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ScenarioError(f"no built-in scenario {s!r} and no such file{hint}; built-in: {builtin_scenarios()}")
        with resources.as_file(res) as rp:
            return _load_file(rp, f"{s}.toml (built-in)")
    return _load_file(p, str(p))


def _grid_checks(ctx: _Ctx, data: Mapping[str, Any]) -> tuple[tuple[float, ...], float]:
    """The bounds and the resolution, checked (the cell cap included): ``(bounds, resolution)``."""
    b = ctx.table(data, "bounds")
    ctx.keys(b, {"xmin", "ymin", "xmax", "ymax"}, "bounds")
    bounds = tuple(ctx.coordinate(b, k, "bounds") for k in ("xmin", "ymin", "xmax", "ymax"))
    if not (bounds[2] > bounds[0] and bounds[3] > bounds[1]):
        raise ctx.fail("bounds", f"needs xmax > xmin and ymax > ymin, got {bounds}")
    width, height = bounds[2] - bounds[0], bounds[3] - bounds[1]
    res = ctx.number(data, "resolution", "")
    if not MIN_RESOLUTION_M <= res <= min(width, height):
        raise ctx.fail("resolution", f"must be between {MIN_RESOLUTION_M:g} m and the map's smaller side "
                                     f"({min(width, height):g} m), got {res!r}")
    cells = (width / res) * (height / res)
    if cells > MAX_CELLS:
        raise ctx.fail("resolution", f"{res} m gives {cells:.3g} cells (at most {MAX_CELLS:.3g}); "
                                     "use a coarser resolution")
    return bounds, res


def _head(text: str) -> tuple[dict[str, Any], int] | None:
    """The TOML before the first ``[[obstacles]]`` header, parsed, and where that header starts;
    None without such a header or when the head is not TOML by itself. The head is a document of
    its own (a table cannot be reopened later), so what it defines is the file's."""
    cut = text.find("\n[[obstacles]]\n")
    if cut < 0:
        return None
    try:
        return tomllib.loads(text[:cut + 1]), cut + 1
    except (tomllib.TOMLDecodeError, RecursionError, ValueError):
        return None


def _refuse_early(head: dict[str, Any] | None, source: str) -> None:
    """Refuse a file whose grid is over the cell cap from its head (:func:`_head`), before its
    obstacles are parsed. Anything unclear (no head, no bounds or resolution in it, another
    error) is left to the full parse."""
    if head is None or not isinstance(head.get("bounds"), dict) or "resolution" not in head:
        return
    try:
        _grid_checks(_Ctx(source), head)
    except ScenarioError as e:
        if "cells (at most" in str(e):
            raise


# the [[obstacles]] blocks as vegplan writes them (vegplan.generate.write_scenario): a strict
# subset of TOML whose meaning is plain; a file with anything else is parsed by tomllib
_NUM = r"-?(?:0|[1-9][0-9]{0,15})(?:\.[0-9]+)?(?:[eE][+-]?[0-9]{1,2})?"
_PAIR = rf"\[{_NUM}, {_NUM}\]"
_BLOCK = re.compile(rf'\[\[obstacles\]\]\n(?:id = "([A-Za-z0-9_.:-]*)"\n)?type = "([A-Za-z0-9_.:-]+)"\n'
                    rf'(?:mapped_as = "([A-Za-z0-9_.:-]+)"\n)?(mapped = false\n)?'
                    rf"polygon = \[({_PAIR}(?:, {_PAIR})*)\]\n\n*")
def _fast_obstacles(text: str, start: int) -> list[dict[str, Any]] | None:
    """The ``[[obstacles]]`` array of tables from ``start`` to the end of ``text``, what tomllib
    would give, when every block has the form vegplan writes (``id``, ``type``, optionally
    ``mapped_as`` and ``mapped = false``, ``polygon`` of numbers, in that order, one per line);
    else None.

    The polygons, once every block has matched, are read in one ``json.loads``: the numbers the
    blocks admit (``_NUM``) are JSON numbers, which json reads as tomllib does (an int without a
    fraction or exponent, else ``float`` of the text)."""
    out: list[dict[str, Any]] = []
    polygons: list[str] = []
    pos, end, match = start, len(text), _BLOCK.match
    while pos < end:
        m = match(text, pos)
        if m is None:
            return None
        oid, tname, mapped_as, unmapped, poly = m.group(1, 2, 3, 4, 5)
        d: dict[str, Any] = {"type": tname} if oid is None else {"id": oid, "type": tname}
        if mapped_as is not None:
            d["mapped_as"] = mapped_as
        if unmapped is not None:
            d["mapped"] = False
        out.append(d)
        polygons.append(poly)
        pos = m.end()
    if out:
        for d, p in zip(out, json.loads("[[" + "],[".join(polygons) + "]]")):
            d["polygon"] = p
    return out


def _load_file(p: Path, source: str) -> Scenario:
    if p.suffix.lower() in (".geojson", ".json"):
        raise ScenarioError(f"{source}: a scenario is a .toml file; GeoJSON vegetation goes into one with "
                            f"vegetation_geojson = \"{p.name}\" (it needs bounds, start, goal and types too)")
    if "\0" in source:
        raise ScenarioError(f"{source!r}: a scenario path cannot contain a NUL byte")
    raw = read_input(p, "scenario file", error=ScenarioError)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ScenarioError(f"{source}: not a UTF-8 text file") from None
    head = _head(text)
    _refuse_early(None if head is None else head[0], source)  # before any obstacle is read
    fast = None if head is None or "obstacles" in head[0] else _fast_obstacles(text, head[1])
    if fast is not None:  # vegplan's own layout: no tomllib over the obstacles
        return parse_scenario({**head[0], "obstacles": fast}, source, p.parent)  # type: ignore[index]
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{source}: not valid TOML ({e})") from None
    except RecursionError:
        raise ScenarioError(f"{source}: TOML nested too deeply") from None
    except ValueError as e:  # e.g. an integer with more digits than Python converts
        raise ScenarioError(f"{source}: not usable TOML ({_short(str(e))})") from None
    return parse_scenario(data, source, p.parent)
