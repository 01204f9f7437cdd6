"""Vegetation from GIS: a GeoJSON FeatureCollection in longitude/latitude (or any CRS it names)
projected with pyproj to the scenario's local metric frame.

Frames (:class:`LocalFrame`)
----------------------------
- ``local``: a transverse Mercator about ``origin_lonlat`` on the WGS 84 ellipsoid (scale 1 at
  the origin): the origin is ``(0, 0)``, x points east and y north there. Over a field of a few
  kilometres its scale error is below 1e-7, so lengths and areas are the ground's.
- ``utm``: a named UTM zone (``zone = "32N"``, WGS 84, EPSG 326xx/327xx); with ``origin_lonlat``
  the coordinates are shifted so that this point is ``(0, 0)`` (a false origin: the axes and the
  scale, 0.9996 at the central meridian, stay UTM's). UTM's scale error reaches 0.04 % near the
  central meridian and 0.1 % about 2.5 degrees of longitude away from it (mid-latitudes).
  Its y axis is *grid* north, which turns from true north by the grid convergence
  (:meth:`LocalFrame.grid_convergence_deg`: -0.29 degrees at 8.6 E, 47.4 N in zone 32N; logged
  at ``-v``), so a heading of ``pi/2`` in the frame is that much off true north.

What cannot land in the right place is refused, naming the file and the feature: positions that
are not numbers (strings, booleans, integers beyond a float), longitude/latitude outside
[-180, 180] x [-90, 90], a CRS that is unknown or not tied to the Earth (an engineering CRS),
vegetation more than :data:`MAX_DEGREES_FROM_MERIDIAN` degrees of longitude from the frame's
central meridian (a UTM zone far from the data folds the polygons), and coordinates that project
beyond +-1e7 m.

Scenario keys (:func:`vegetation_from_toml`, all optional; without ``vegetation_crs`` and
``[frame]`` the GeoJSON is taken as metres, as before)::

    vegetation_geojson = "field.geojson"
    vegetation_crs = "EPSG:4326"     # default: the file's "crs" member, else WGS 84 lon/lat (RFC 7946)
    [frame]
    kind = "local"                   # or "utm"
    origin_lonlat = [8.5417, 47.3769]  # local: required; utm: optional false origin
    zone = "32N"                     # utm: required, 1..60 and N or S

GeoJSON axis order is longitude, latitude (x, y) whatever the CRS's official order says
(``always_xy``).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .._io import short_repr as _short
from ..errors import BridgeError
from .static import MAX_COORDINATE_M

__all__ = ["LocalFrame", "ProjectedPolygon", "project_feature_collection", "read_projected_geojson",
           "frame_from_toml", "vegetation_from_toml", "WGS84"]

WGS84 = "EPSG:4326"
"""Longitude/latitude on WGS 84, the GeoJSON default (RFC 7946)."""

_ZONE = re.compile(r"^\s*(\d{1,2})\s*([NnSs])\s*$")


@dataclass(frozen=True)
class LocalFrame:
    """A local metric frame (metres, x east, y north).

    Attributes
    ----------
    kind : str
        ``"local"`` (transverse Mercator about ``origin_lonlat``) or ``"utm"``.
    origin_lonlat : (float, float) or None
        Longitude, latitude (degrees, WGS 84) of the frame's ``(0, 0)``.
    zone : str or None
        UTM zone, e.g. ``"32N"`` (``kind="utm"`` only).
    """

    kind: str
    origin_lonlat: tuple[float, float] | None = None
    zone: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("local", "utm"):
            raise BridgeError(f"frame kind must be 'local' or 'utm', got {self.kind!r}")
        if self.origin_lonlat is not None:
            lon, lat = (float(v) for v in self.origin_lonlat)
            if not (-180.0 <= lon <= 180.0 and -90.0 < lat < 90.0):
                raise BridgeError(f"frame origin_lonlat must be [lon, lat] in degrees, got {self.origin_lonlat!r}")
            object.__setattr__(self, "origin_lonlat", (lon, lat))
        if self.kind == "local":
            if self.origin_lonlat is None:
                raise BridgeError("a local frame needs origin_lonlat = [lon, lat]")
            if self.zone is not None:
                raise BridgeError("zone is for a utm frame only")
        else:
            m = _ZONE.match(self.zone or "")
            if not m or not 1 <= int(m.group(1)) <= 60:
                raise BridgeError(f"a utm frame needs zone = '<1..60><N|S>', e.g. '32N'; got {self.zone!r}")
            object.__setattr__(self, "zone", f"{int(m.group(1))}{m.group(2).upper()}")

    def crs(self) -> Any:
        """The frame as a ``pyproj.CRS``."""
        from pyproj import CRS

        if self.kind == "local":
            assert self.origin_lonlat is not None
            lon, lat = self.origin_lonlat
            return CRS.from_proj4(f"+proj=tmerc +lat_0={lat!r} +lon_0={lon!r} +k=1 +x_0=0 +y_0=0 "
                                  "+datum=WGS84 +units=m +no_defs")
        assert self.zone is not None
        number, hemi = int(self.zone[:-1]), self.zone[-1]
        return CRS.from_epsg((32600 if hemi == "N" else 32700) + number)

    def transformer(self, source_crs: Any = WGS84) -> Any:
        """A function ``(xs, ys) -> (x_m, y_m)`` from ``source_crs`` (axis order x/lon first) to
        this frame, the false origin applied."""
        from pyproj import CRS, Transformer

        to_frame = Transformer.from_crs(CRS.from_user_input(source_crs), self.crs(), always_xy=True)
        dx = dy = 0.0
        if self.kind == "utm" and self.origin_lonlat is not None:
            dx, dy = Transformer.from_crs(CRS.from_epsg(4326), self.crs(), always_xy=True).transform(
                *self.origin_lonlat)

        def forward(xs: Any, ys: Any) -> tuple[Any, Any]:
            x, y = to_frame.transform(np.asarray(xs, dtype=float), np.asarray(ys, dtype=float), errcheck=True)
            return np.asarray(x) - dx, np.asarray(y) - dy

        return forward

    def to_lonlat(self) -> Any:
        """The inverse of :meth:`transformer` to WGS 84: a function ``(x_m, y_m) -> (lon, lat)``
        (degrees) from this frame's metres (x east, y north, the false origin removed), for
        outputs such as a GeoJSON of a mission or a ``NavSatFix``.

        Examples
        --------
        >>> f = LocalFrame("local", (8.6012, 47.4120))
        >>> lon, lat = f.to_lonlat()([0.0], [0.0])
        >>> round(float(lon[0]), 6), round(float(lat[0]), 6)
        (8.6012, 47.412)
        """
        from pyproj import CRS, Transformer

        to_wgs84 = Transformer.from_crs(self.crs(), CRS.from_epsg(4326), always_xy=True)
        dx = dy = 0.0
        if self.kind == "utm" and self.origin_lonlat is not None:
            dx, dy = Transformer.from_crs(CRS.from_epsg(4326), self.crs(), always_xy=True).transform(
                *self.origin_lonlat)

        def inverse(xs: Any, ys: Any) -> tuple[Any, Any]:
            lon, lat = to_wgs84.transform(np.asarray(xs, dtype=float) + dx, np.asarray(ys, dtype=float) + dy,
                                          errcheck=True)
            return np.asarray(lon), np.asarray(lat)

        return inverse

    def grid_convergence_deg(self) -> float:
        """The grid convergence at the frame's origin: the angle (degrees) from true north to the
        frame's y axis (grid north), positive when grid north lies east of true north (pyproj's
        ``meridian_convergence``). 0 for a local frame, whose y is true north at its origin; for
        UTM about ``(lon - central meridian) x sin(lat)``: -0.29 degrees at (8.6 E, 47.4 N) in
        zone 32N. Without ``origin_lonlat`` a UTM frame's origin is taken on its central
        meridian at the equator (0)."""
        if self.kind == "local":
            return 0.0
        from pyproj import Proj

        lon, lat = self.origin_lonlat if self.origin_lonlat is not None else (_central_meridian(self), 0.0)
        return float(Proj(self.crs()).get_factors(lon, lat).meridian_convergence)


MAX_CRS_TEXT = 20_000
"""Longest CRS text read (a WKT of a few thousand characters at most)."""
MAX_DEGREES_FROM_MERIDIAN = 6.0
"""Farthest the vegetation may lie from the frame's central meridian (the UTM zone's, or a local
frame's origin longitude), in degrees of longitude: a UTM zone is 6 degrees wide (its scale error
reaches 0.1 % about 2.5 degrees out, 1 % about 8 degrees out), and far beyond it the transverse
Mercator folds (171 degrees away a polygon comes out mirrored)."""


def crs_member_name(data: Mapping[str, Any], where: str) -> str | None:
    """The CRS name a FeatureCollection's ``crs`` member (GeoJSON 2008) gives, or None without one.

    Raises
    ------
    BridgeError
        For a ``crs`` member that is not ``{"type": "name", "properties": {"name": "..."}}``.
    """
    crs = data.get("crs")
    if crs is None:
        return None
    props = crs.get("properties") if isinstance(crs, dict) else None
    name = props.get("name") if isinstance(props, dict) else None
    if not isinstance(name, str) or not name or len(name) > MAX_CRS_TEXT:
        raise BridgeError(f"{where}: crs: expected {{'type': 'name', 'properties': {{'name': 'EPSG:...'}}}}, "
                          f"got {_short(crs)}")
    return name


def _crs_of(data: Mapping[str, Any], where: str) -> str:
    """The CRS a FeatureCollection names (the 2008 GeoJSON ``crs`` member), else WGS 84."""
    name = crs_member_name(data, where)
    if name is None:
        return WGS84
    if name in ("urn:ogc:def:crs:OGC:1.3:CRS84", "urn:ogc:def:crs:OGC::CRS84"):
        return WGS84  # CRS84 is lon/lat WGS 84
    return name


def _number(v: Any) -> float | None:
    """``v`` as a finite float when it is a JSON number (not a bool, not a string), else None."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    try:
        f = float(v)
    except OverflowError:  # an integer of hundreds of digits
        return None
    return f if math.isfinite(f) else None


def _ring_xy(ring: Any, where: str) -> tuple[list[float], list[float]]:
    """The x and y of a GeoJSON ring's positions (``[x, y]`` or ``[x, y, z]``, numbers only)."""
    if not isinstance(ring, list):
        raise BridgeError(f"{where}: must be a list of positions [x, y]")
    xs: list[float] = []
    ys: list[float] = []
    for k, pt in enumerate(ring):
        if not isinstance(pt, list) or not 2 <= len(pt) <= 3:
            raise BridgeError(f"{where}[{k}]: a position must be [x, y] or [x, y, z], got {_short(pt)}")
        x, y = _number(pt[0]), _number(pt[1])
        if x is None or y is None:
            raise BridgeError(f"{where}[{k}]: coordinates must be finite numbers, got {_short(pt)}")
        xs.append(x)
        ys.append(y)
    return xs, ys


def _central_meridian(frame: "LocalFrame") -> float:
    if frame.kind == "utm":
        assert frame.zone is not None
        return -183.0 + 6.0 * int(frame.zone[:-1])
    assert frame.origin_lonlat is not None
    return frame.origin_lonlat[0]


def _utm_zone_of(lon: float, lat: float) -> str:
    return f"{int((lon + 180.0) % 360.0 // 6.0) + 1}{'N' if lat >= 0 else 'S'}"


def project_feature_collection(data: Mapping[str, Any], frame: LocalFrame, crs: str | None = None,
                               source: str = "<geojson>") -> dict[str, Any]:
    """Project a GeoJSON FeatureCollection's Polygon and MultiPolygon coordinates to ``frame``.

    Parameters
    ----------
    data : mapping
        The FeatureCollection (decoded JSON); left unchanged.
    frame : LocalFrame
    crs : str, optional
        The coordinates' CRS (anything ``pyproj.CRS.from_user_input`` takes); default the
        collection's own ``crs`` member, else WGS 84 longitude/latitude.
    source : str
        Named in error messages.

    Returns
    -------
    dict
        A FeatureCollection with the same features and properties, coordinates in metres of the
        frame, and no ``crs`` member.
    """
    if not isinstance(data, dict) or data.get("type") != "FeatureCollection":
        raise BridgeError(f"{source}: expected a GeoJSON FeatureCollection")
    projection = _Projection.build(data, frame, crs, source)
    feats = data.get("features")
    if not isinstance(feats, list):
        raise BridgeError(f"{source}: features: must be a list")
    out_feats = [_project_feature(f, f"{source}: features[{i}].geometry", projection) for i, f in enumerate(feats)]
    out = {k: v for k, v in data.items() if k not in ("crs", "features", "bbox")}
    out["features"] = out_feats
    return out


@dataclass(frozen=True)
class _Projection:
    """What projecting one collection to a frame needs: the CRS as given (for messages), the
    transforms, and the frame's central meridian."""

    src_crs: str
    forward: Any
    to_lonlat: Any
    from_lonlat: Any
    geographic: bool
    meridian: float
    frame_name: str

    @classmethod
    def build(cls, data: Mapping[str, Any], frame: LocalFrame, crs: str | None, source: str) -> "_Projection":
        from pyproj import CRS, Transformer
        from pyproj.exceptions import CRSError, ProjError

        src_crs = crs if crs is not None else _crs_of(data, source)
        what = "vegetation_crs" if crs is not None else "crs"
        if not isinstance(src_crs, str) or len(src_crs) > MAX_CRS_TEXT:
            raise BridgeError(f"{source}: {what}: must be a CRS name such as 'EPSG:4326', got {_short(src_crs)}")
        try:
            source_crs = CRS.from_user_input(src_crs)
        except (CRSError, ValueError, TypeError):
            raise BridgeError(f"{source}: {what}: unknown coordinate reference system {_short(src_crs)}") from None
        try:
            forward = frame.transformer(source_crs)
            to_lonlat = Transformer.from_crs(source_crs, CRS.from_epsg(4326), always_xy=True)
            from_lonlat = Transformer.from_crs(CRS.from_epsg(4326), source_crs, always_xy=True)
        except (CRSError, ProjError) as e:
            raise BridgeError(f"{source}: {what}: cannot project {_short(src_crs)} to the scenario's frame "
                              f"({_short(str(e), 120)}); an engineering or local CRS has no tie to the Earth") from None
        frame_name = f"zone {frame.zone}" if frame.kind == "utm" else f"the local frame about {frame.origin_lonlat}"
        return cls(src_crs, forward, to_lonlat, from_lonlat, bool(source_crs.is_geographic),
                   _central_meridian(frame), frame_name)


def _project_feature(f: Any, where: str, projection: _Projection) -> dict[str, Any]:
    """One feature with its Polygon or MultiPolygon projected (:func:`_project_ring`)."""
    geom = f.get("geometry") if isinstance(f, dict) else None
    gtype = geom.get("type") if isinstance(geom, dict) else None
    if not isinstance(geom, dict) or not isinstance(gtype, str) or gtype not in ("Polygon", "MultiPolygon"):
        raise BridgeError(f"{where}: must be a Polygon or MultiPolygon, got type {_short(gtype)}")
    polys = [geom.get("coordinates")] if gtype == "Polygon" else geom.get("coordinates")
    if not isinstance(polys, list):
        raise BridgeError(f"{where}.coordinates: must be a list")
    new_polys = []
    for k, rings in enumerate(polys):
        if not isinstance(rings, list):
            raise BridgeError(f"{where}.coordinates[{k}]: must be a list of rings")
        part = f"{where}.coordinates" + (f"[{k}]" if gtype == "MultiPolygon" else "")
        new_polys.append([_project_ring(ring, f"{part}[{j}]", projection) for j, ring in enumerate(rings)])
    g = {"type": gtype, "coordinates": new_polys[0] if gtype == "Polygon" else new_polys}
    return {**f, "geometry": g}


def _project_ring(ring: Any, rw: str, projection: _Projection) -> list[list[float]]:
    """One ring's positions in metres of the frame, refused (naming ``rw``) where they cannot land
    in the right place."""
    from pyproj.exceptions import ProjError

    src_crs = projection.src_crs
    xs, ys = _ring_xy(ring, rw)
    if projection.geographic and xs and not (all(-180.0 <= v <= 180.0 for v in xs)
                                             and all(-90.0 <= v <= 90.0 for v in ys)):
        raise BridgeError(f"{rw}: {_short(src_crs)} is longitude/latitude: longitudes must be in "
                          f"[-180, 180] and latitudes in [-90, 90], got x in [{min(xs):g}, {max(xs):g}], "
                          f"y in [{min(ys):g}, {max(ys):g}]")
    try:
        lon, lat = projection.to_lonlat.transform(np.asarray(xs, dtype=float), np.asarray(ys, dtype=float),
                                                  errcheck=True)
        px, py = projection.forward(xs, ys)
    except ProjError as e:
        raise BridgeError(f"{rw}: cannot project ({_short(str(e), 120)})") from None
    lon, lat = np.atleast_1d(lon), np.atleast_1d(lat)
    px, py = np.atleast_1d(px), np.atleast_1d(py)
    if lon.size and not projection.geographic:  # outside a projection's domain, the inverse does not come back
        _check_round_trip(xs, ys, lon, lat, rw, projection)
    if lon.size:
        _check_meridian(lon, lat, rw, projection)
    if px.size and not (np.all(np.isfinite(px)) and np.all(np.isfinite(py))
                        and max(np.abs(px).max(), np.abs(py).max()) <= MAX_COORDINATE_M):
        raise BridgeError(f"{rw}: projected to the frame, the coordinates reach beyond "
                          f"+-{MAX_COORDINATE_M:g} m (the scenario's limit)")
    return [[float(a), float(b)] for a, b in zip(px, py)]


def _check_round_trip(xs: list[float], ys: list[float], lon: np.ndarray, lat: np.ndarray, rw: str,
                      projection: _Projection) -> None:
    """Positions of a projected CRS that do not come back from longitude/latitude: an error."""
    with np.errstate(invalid="ignore"):
        bx, by = (np.atleast_1d(v) for v in projection.from_lonlat.transform(lon, lat))
    ax, ay = np.asarray(xs), np.asarray(ys)
    tol = 1e-3 + 1e-9 * np.maximum(np.abs(ax), np.abs(ay))
    bad = ~((np.abs(bx - ax) <= tol) & (np.abs(by - ay) <= tol))
    if bad.any():
        m = int(np.argmax(bad))
        raise BridgeError(f"{rw}[{m}]: ({xs[m]:g}, {ys[m]:g}) lies outside the domain of "
                          f"{_short(projection.src_crs)} (it does not project to a place on the Earth and back)")


def _check_meridian(lon: np.ndarray, lat: np.ndarray, rw: str, projection: _Projection) -> None:
    """Longitudes farther than :data:`MAX_DEGREES_FROM_MERIDIAN` from the frame's meridian: an error."""
    meridian = projection.meridian
    off = np.abs((lon - meridian + 180.0) % 360.0 - 180.0)
    m = int(np.argmax(off))
    if not np.all(np.isfinite(off)) or off[m] > MAX_DEGREES_FROM_MERIDIAN:
        raise BridgeError(
            f"{rw}: longitude {float(lon[m]):.6g} lies {float(off[m]):.4g} degrees from the central "
            f"meridian ({meridian:g}) of {projection.frame_name}, more than the {MAX_DEGREES_FROM_MERIDIAN:g} "
            f"a transverse Mercator stays true over (the polygon would come out distorted or "
            f"mirrored); this point is in UTM zone {_utm_zone_of(float(lon[m]), float(lat[m]))}")


def read_projected_geojson(path: str | os.PathLike[str], frame: LocalFrame, crs: str | None = None) -> dict[str, Any]:
    """Read a GeoJSON file (through :func:`vegplan._io.read_json_input`: a regular file, size
    capped, nesting bounded) and project it (:func:`project_feature_collection`)."""
    from .._io import read_json_input

    data = read_json_input(path, "GeoJSON file", error=BridgeError)
    return project_feature_collection(data, frame, crs, str(path))


class _Fail:
    """Builds the ScenarioError ``<source>: <field>: <msg>``."""

    def __init__(self, source: str) -> None:
        self.source = source

    def __call__(self, field: str, msg: str) -> Exception:
        from ..errors import ScenarioError

        return ScenarioError(f"{self.source}: {field}: {msg}")


def frame_from_toml(data: Mapping[str, Any], source: str) -> tuple[LocalFrame, str | None] | None:
    """The frame and CRS a scenario's ``[frame]`` table and ``vegetation_crs`` key give, or None
    when it has neither (GeoJSON in metres).

    Raises
    ------
    ScenarioError
        Naming ``source`` and the field.
    """
    fail = _Fail(source)
    has_crs, has_frame = "vegetation_crs" in data, "frame" in data
    if not (has_crs or has_frame):
        return None
    crs = data.get("vegetation_crs")
    if has_crs:
        _check_vegetation_crs(crs, has_frame, fail)
    if "vegetation_geojson" not in data:
        raise fail("vegetation_crs" if has_crs else "frame", "given without vegetation_geojson")
    t = data["frame"]
    if not isinstance(t, dict):
        raise fail("frame", f"must be a table, got {type(t).__name__}")
    extra = set(t) - {"kind", "zone", "origin_lonlat"}
    if extra:
        raise fail("frame", f"unknown keys {sorted(extra)}; known: ['kind', 'origin_lonlat', 'zone']")
    kind = t.get("kind")
    if kind not in ("local", "utm"):
        raise fail("frame.kind", f"must be 'local' or 'utm', got {kind!r}")
    origin = _frame_origin(t.get("origin_lonlat"), kind, fail)
    zone = _frame_zone(t.get("zone"), kind, fail)
    frame = LocalFrame(kind, tuple(origin) if origin is not None else None, str(zone) if kind == "utm" else None)
    if kind == "utm":
        _check_utm_origin(frame, origin, fail)
        import logging

        logging.getLogger(__name__).info(
            "%s: frame: UTM zone %s: y is grid north, %+.4f degrees from true north at the origin", source,
            frame.zone, frame.grid_convergence_deg())
    return frame, crs


def _check_vegetation_crs(crs: Any, has_frame: bool, fail: _Fail) -> None:
    """``vegetation_crs`` a CRS pyproj knows, given with a ``[frame]``."""
    from pyproj import CRS
    from pyproj.exceptions import CRSError

    if not isinstance(crs, str) or not crs or len(crs) > MAX_CRS_TEXT:
        raise fail("vegetation_crs", f"must be a CRS name such as 'EPSG:4326', got {_short(crs)}")
    try:
        CRS.from_user_input(crs)
    except (CRSError, ValueError):
        raise fail("vegetation_crs", f"unknown coordinate reference system {crs!r}") from None
    if not has_frame:
        raise fail("frame", "missing: vegetation_crs needs a [frame] (kind = 'local' or 'utm') to project to")


def _frame_origin(origin: Any, kind: str, fail: _Fail) -> Any:
    """``frame.origin_lonlat``: [longitude, latitude] in degrees, required for a local frame."""
    if origin is not None:
        if not (isinstance(origin, list) and len(origin) == 2 and all(
                not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v) for v in origin)):
            raise fail("frame.origin_lonlat", f"must be [longitude, latitude] in degrees, got {origin!r}")
        if not (-180 <= origin[0] <= 180 and -90 < origin[1] < 90):
            raise fail("frame.origin_lonlat", f"longitude must be in [-180, 180] and latitude in (-90, 90), "
                                              f"got {origin!r}")
    elif kind == "local":
        raise fail("frame.origin_lonlat", "missing (a local frame is centred on it)")
    return origin


def _frame_zone(zone: Any, kind: str, fail: _Fail) -> Any:
    """``frame.zone``: a UTM zone such as '32N' for a utm frame, absent otherwise."""
    if kind == "utm":
        if not isinstance(zone, (str, int)) or isinstance(zone, bool):
            raise fail("frame.zone", f"must be a UTM zone such as '32N', got {zone!r}")
        m = _ZONE.match(str(zone))
        if not m or not 1 <= int(m.group(1)) <= 60:
            raise fail("frame.zone", f"must be 1..60 followed by N or S, such as '32N'; got {zone!r}")
    elif zone is not None:
        raise fail("frame.zone", "is for kind = 'utm' only")
    return zone


def _check_utm_origin(frame: LocalFrame, origin: Any, fail: _Fail) -> None:
    """A UTM frame's false origin within reach of its zone's central meridian."""
    if origin is None:
        return
    off = abs((origin[0] - _central_meridian(frame) + 180.0) % 360.0 - 180.0)
    if off > MAX_DEGREES_FROM_MERIDIAN:
        raise fail("frame.origin_lonlat", f"longitude {origin[0]:g} lies {off:.4g} degrees from the central "
                                          f"meridian of zone {frame.zone} ({_central_meridian(frame):g}); "
                                          f"it is in zone {_utm_zone_of(origin[0], origin[1])}")


@dataclass(frozen=True)
class ProjectedPolygon:
    """A vegetation polygon in metres: its type, its id (or None), its outer ring, and its
    feature's properties (``mapped_as`` and ``mapped`` are the scenario's to check)."""

    type: str
    id: str | None
    vertices: tuple[tuple[float, float], ...]
    properties: Mapping[str, Any] = field(default_factory=dict, compare=False)


def vegetation_from_toml(data: Mapping[str, Any], base_dir: str | os.PathLike[str] | None, source: str,
                         types: Sequence[str] | Mapping[str, Any]) -> list[ProjectedPolygon] | None:
    """The scenario's GeoJSON vegetation projected to its frame, or None when the scenario names
    no CRS and no frame (read the GeoJSON as metres, as before).

    Each feature's property ``type`` must name one of ``types`` and ``id`` is optional;
    MultiPolygons give one polygon per part (ids ``<id>.<k>``); holes are refused as in
    :func:`vegplan.scenario.read_geojson_obstacles`.

    Raises
    ------
    ScenarioError
        Naming ``source`` (and the GeoJSON file) and the field.
    """
    from ..errors import ScenarioError

    got = frame_from_toml(data, source)
    if got is None:
        return None
    frame, crs = got
    g = data["vegetation_geojson"]
    if not isinstance(g, str):
        raise ScenarioError(f"{source}: vegetation_geojson: must be a file path")
    gp = Path(g)
    if not gp.is_absolute() and base_dir is not None:
        gp = Path(base_dir) / gp
    try:
        fc = read_projected_geojson(gp, frame, crs)
    except BridgeError as e:
        raise ScenarioError(f"{source}: vegetation_geojson: {e}") from None
    known = set(types)
    out: list[ProjectedPolygon] = []
    for i, f in enumerate(fc["features"]):
        out += _projected_polygons(f, f"{source}: vegetation_geojson: {gp}: features[{i}]", known)
    return out


def _projected_polygons(f: Mapping[str, Any], where: str, known: set[str]) -> list[ProjectedPolygon]:
    """A projected feature's polygons (one per part), its type and id checked."""
    from ..errors import ScenarioError

    props = f.get("properties") or {}
    if not isinstance(props, dict):
        raise ScenarioError(f"{where}.properties: must be an object, got {_short(props)}")
    tname = props.get("type")
    if not isinstance(tname, str) or tname not in known:
        raise ScenarioError(f"{where}.properties.type: unknown obstacle type {_short(tname)}; "
                            f"known: {sorted(known)}")
    geom = f["geometry"]
    parts = [geom["coordinates"]] if geom["type"] == "Polygon" else geom["coordinates"]
    base_id = props.get("id")
    if base_id is not None and (isinstance(base_id, bool) or not isinstance(base_id, (str, int))
                                or base_id == ""):
        raise ScenarioError(f"{where}.properties.id: must be a non-empty string or an integer, "
                            f"got {_short(base_id)}")
    out: list[ProjectedPolygon] = []
    for k, rings in enumerate(parts):
        if len(rings) != 1:
            raise ScenarioError(f"{where}.geometry: polygons with holes are not supported; split the polygon")
        ring = [tuple(p) for p in rings[0]]
        if len(ring) >= 2 and ring[0] == ring[-1]:
            ring = ring[:-1]
        if len(ring) < 3:
            raise ScenarioError(f"{where}.geometry: a polygon needs at least 3 distinct vertices")
        oid = None if base_id is None else (str(base_id) if len(parts) == 1 else f"{base_id}.{k}")
        out.append(ProjectedPolygon(str(props["type"]), oid, tuple((float(x), float(y)) for x, y in ring), props))
    return out
