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

import json
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import BridgeError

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


def _crs_of(data: Mapping[str, Any], where: str) -> str:
    """The CRS a FeatureCollection names (the 2008 GeoJSON ``crs`` member), else WGS 84."""
    crs = data.get("crs")
    if crs is None:
        return WGS84
    name = crs.get("properties", {}).get("name") if isinstance(crs, dict) else None
    if not isinstance(name, str):
        raise BridgeError(f"{where}: crs: expected {{'type': 'name', 'properties': {{'name': ...}}}}, got {crs!r}")
    if name in ("urn:ogc:def:crs:OGC:1.3:CRS84", "urn:ogc:def:crs:OGC::CRS84"):
        return WGS84  # CRS84 is lon/lat WGS 84
    return name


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
    from pyproj import CRS
    from pyproj.exceptions import CRSError, ProjError

    if not isinstance(data, dict) or data.get("type") != "FeatureCollection":
        raise BridgeError(f"{source}: expected a GeoJSON FeatureCollection")
    src_crs = crs if crs is not None else _crs_of(data, source)
    try:
        CRS.from_user_input(src_crs)
    except CRSError:
        raise BridgeError(f"{source}: crs: unknown coordinate reference system {src_crs!r}") from None
    forward = frame.transformer(src_crs)
    feats = data.get("features")
    if not isinstance(feats, list):
        raise BridgeError(f"{source}: features: must be a list")
    out_feats = []
    for i, f in enumerate(feats):
        where = f"{source}: features[{i}].geometry"
        geom = f.get("geometry") if isinstance(f, dict) else None
        if not isinstance(geom, dict) or geom.get("type") not in ("Polygon", "MultiPolygon"):
            raise BridgeError(f"{where}: must be a Polygon or MultiPolygon")
        polys = [geom.get("coordinates")] if geom["type"] == "Polygon" else geom.get("coordinates")
        if not isinstance(polys, list):
            raise BridgeError(f"{where}.coordinates: must be a list")
        new_polys = []
        for k, rings in enumerate(polys):
            if not isinstance(rings, list):
                raise BridgeError(f"{where}.coordinates[{k}]: must be a list of rings")
            new_rings = []
            for j, ring in enumerate(rings):
                try:
                    xs = [float(p[0]) for p in ring]
                    ys = [float(p[1]) for p in ring]
                except (TypeError, ValueError, IndexError, KeyError):
                    raise BridgeError(f"{where}: ring {j}: positions must be [x, y] numbers") from None
                if not all(map(math.isfinite, xs + ys)):
                    raise BridgeError(f"{where}: ring {j}: coordinates must be finite")
                try:
                    px, py = forward(xs, ys)
                except ProjError as e:
                    raise BridgeError(f"{where}: ring {j}: cannot project ({e})") from None
                new_rings.append([[float(a), float(b)] for a, b in zip(px, py)])
            new_polys.append(new_rings)
        g = {"type": geom["type"], "coordinates": new_polys[0] if geom["type"] == "Polygon" else new_polys}
        out_feats.append({**f, "geometry": g})
    out = {k: v for k, v in data.items() if k not in ("crs", "features", "bbox")}
    out["features"] = out_feats
    return out


def read_projected_geojson(path: str | os.PathLike[str], frame: LocalFrame, crs: str | None = None) -> dict[str, Any]:
    """Read a GeoJSON file and project it (:func:`project_feature_collection`)."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BridgeError(f"{p}: GeoJSON file not found") from None
    except (OSError, UnicodeDecodeError) as e:
        raise BridgeError(f"{p}: cannot read file ({e})") from None
    except json.JSONDecodeError as e:
        raise BridgeError(f"{p}: not valid JSON (line {e.lineno}: {e.msg})") from None
    return project_feature_collection(data, frame, crs, str(p))


def frame_from_toml(data: Mapping[str, Any], source: str) -> tuple[LocalFrame, str | None] | None:
    """The frame and CRS a scenario's ``[frame]`` table and ``vegetation_crs`` key give, or None
    when it has neither (GeoJSON in metres).

    Raises
    ------
    ScenarioError
        Naming ``source`` and the field.
    """
    from ..errors import ScenarioError

    def fail(field: str, msg: str) -> ScenarioError:
        return ScenarioError(f"{source}: {field}: {msg}")

    has_crs, has_frame = "vegetation_crs" in data, "frame" in data
    if not (has_crs or has_frame):
        return None
    crs = data.get("vegetation_crs")
    if has_crs:
        from pyproj import CRS
        from pyproj.exceptions import CRSError

        if not isinstance(crs, str) or not crs:
            raise fail("vegetation_crs", f"must be a CRS name such as 'EPSG:4326', got {crs!r}")
        try:
            CRS.from_user_input(crs)
        except CRSError:
            raise fail("vegetation_crs", f"unknown coordinate reference system {crs!r}") from None
        if not has_frame:
            raise fail("frame", "missing: vegetation_crs needs a [frame] (kind = 'local' or 'utm') to project to")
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
    origin = t.get("origin_lonlat")
    if origin is not None:
        if not (isinstance(origin, list) and len(origin) == 2 and all(
                not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v) for v in origin)):
            raise fail("frame.origin_lonlat", f"must be [longitude, latitude] in degrees, got {origin!r}")
        if not (-180 <= origin[0] <= 180 and -90 < origin[1] < 90):
            raise fail("frame.origin_lonlat", f"longitude must be in [-180, 180] and latitude in (-90, 90), "
                                              f"got {origin!r}")
    elif kind == "local":
        raise fail("frame.origin_lonlat", "missing (a local frame is centred on it)")
    zone = t.get("zone")
    if kind == "utm":
        if not isinstance(zone, (str, int)) or isinstance(zone, bool):
            raise fail("frame.zone", f"must be a UTM zone such as '32N', got {zone!r}")
        m = _ZONE.match(str(zone))
        if not m or not 1 <= int(m.group(1)) <= 60:
            raise fail("frame.zone", f"must be 1..60 followed by N or S, such as '32N'; got {zone!r}")
    elif zone is not None:
        raise fail("frame.zone", "is for kind = 'utm' only")
    frame = LocalFrame(kind, tuple(origin) if origin is not None else None, str(zone) if kind == "utm" else None)
    return frame, crs


@dataclass(frozen=True)
class ProjectedPolygon:
    """A vegetation polygon in metres: its type, its id (or None) and its outer ring."""

    type: str
    id: str | None
    vertices: tuple[tuple[float, float], ...]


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
        props = f.get("properties") or {}
        where = f"{source}: vegetation_geojson: {gp}: features[{i}]"
        if not isinstance(props, dict) or props.get("type") not in known:
            raise ScenarioError(f"{where}.properties.type: unknown obstacle type "
                                f"{props.get('type') if isinstance(props, dict) else None!r}; known: {sorted(known)}")
        geom = f["geometry"]
        parts = [geom["coordinates"]] if geom["type"] == "Polygon" else geom["coordinates"]
        base_id = props.get("id")
        for k, rings in enumerate(parts):
            if len(rings) != 1:
                raise ScenarioError(f"{where}.geometry: polygons with holes are not supported; split the polygon")
            ring = [tuple(p) for p in rings[0]]
            if len(ring) >= 2 and ring[0] == ring[-1]:
                ring = ring[:-1]
            if len(ring) < 3:
                raise ScenarioError(f"{where}.geometry: a polygon needs at least 3 distinct vertices")
            oid = None if base_id is None else (str(base_id) if len(parts) == 1 else f"{base_id}.{k}")
            out.append(ProjectedPolygon(str(props["type"]), oid, tuple((float(x), float(y)) for x, y in ring)))
    return out
