"""A mission as GeoJSON in longitude/latitude (RFC 7946), for a scenario with a ``[frame]``.

:func:`mission_geojson` turns a mission's report and final costmap into a FeatureCollection
(WGS 84 longitude, latitude in degrees, no ``crs`` member, exterior rings counter-clockwise):

- one ``LineString``, ``"kind": "driven"``: the path driven (``time_driven_s``, ``distance_m``,
  ``end``);
- one ``LineString`` per plan, ``"kind": "plan"``, ``"index"`` from 0 (the first plan);
- one ``Polygon`` per obstacle, ``"kind": "obstacle"``: ``id``, ``type``, ``cost`` (what the
  robot plans on at the end, costmap units 0 to 254), ``belief_mean`` and ``belief_std`` (the
  type's learned belief, costmap units), ``measured_slowdown`` (in [0, 1], or null when the
  instance was not measured) and ``true_cost`` (the type's true mean cost, costmap units).

:func:`scenario_frame` finds a scenario's ``[frame]`` (the :class:`~vegplan.scenario.Scenario`
does not keep it) by reading its TOML file again.
"""

from __future__ import annotations

import json
import logging
import math
import os
import tomllib
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._io import atomic_write, read_input
from ..errors import ScenarioError

if TYPE_CHECKING:
    from ..maps.gis import LocalFrame
    from ..mission import MissionReport
    from ..scenario import Scenario

__all__ = ["scenario_frame", "mission_geojson", "write_mission_geojson"]

log = logging.getLogger(__name__)


def scenario_frame(spec: str | os.PathLike[str] | Scenario) -> LocalFrame | None:
    """The ``[frame]`` of a scenario (a built-in name, a ``.toml`` path, or a loaded
    :class:`~vegplan.scenario.Scenario` whose ``source`` is its file), or None when it has none.

    Raises
    ------
    ScenarioError
        When the file cannot be read or its ``[frame]`` is malformed (naming the file and field).
    """
    from ..maps.gis import frame_from_toml
    from ..scenario import builtin_scenarios

    src = getattr(spec, "source", spec)
    text = os.fspath(src) if isinstance(src, (str, os.PathLike)) else ""
    name = text.removesuffix(" (built-in)")
    if name.endswith(".toml") and name[:-5] in builtin_scenarios() and not Path(name).is_file():
        name = name[:-5]
    if name in builtin_scenarios():
        from importlib import resources

        data = tomllib.loads((resources.files("vegplan") / "scenarios" / f"{name}.toml").read_text("utf-8"))
        text = f"{name}.toml (built-in)"
    elif Path(name).is_file():
        raw = read_input(name, "scenario file", error=ScenarioError)
        try:
            data = tomllib.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
            raise ScenarioError(f"{name}: not a TOML scenario ({e})") from None
    else:
        return None
    got = frame_from_toml(data, text)
    return None if got is None else got[0]


def _line(to_lonlat: Any, xy: np.ndarray) -> dict[str, Any]:
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    lon, lat = to_lonlat(xy[:, 0], xy[:, 1])
    coords = [[float(a), float(b)] for a, b in zip(np.atleast_1d(lon), np.atleast_1d(lat))]
    if len(coords) == 1:  # a LineString needs two positions
        coords.append(list(coords[0]))
    return {"type": "LineString", "coordinates": coords}


def _polygon(to_lonlat: Any, vertices: Any) -> dict[str, Any]:
    v = np.asarray(vertices, dtype=float).reshape(-1, 2)
    x, y = v[:, 0], v[:, 1]
    if 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) < 0:  # RFC 7946: exterior CCW
        v = v[::-1]
    v = np.vstack([v, v[:1]])
    lon, lat = to_lonlat(v[:, 0], v[:, 1])
    return {"type": "Polygon", "coordinates": [[[float(a), float(b)] for a, b in zip(lon, lat)]]}


def _num(v: Any) -> float | None:
    f = float(v)
    return f if math.isfinite(f) else None


def mission_geojson(report: MissionReport, scenario: Scenario, frame: LocalFrame,
                    obstacle_costs: Any = None) -> dict[str, Any]:
    """The mission as a GeoJSON FeatureCollection in lon/lat (see the module notes).

    Parameters
    ----------
    report : MissionReport
        The mission's report (trajectory, plans, measurements, beliefs).
    scenario : Scenario
        Its scenario (the obstacles, in metres of ``frame``).
    frame : LocalFrame
        The scenario's frame (:func:`scenario_frame`).
    obstacle_costs : sequence of float, optional
        The cost of each obstacle the robot plans on at the end (costmap units), e.g.
        ``[costmap.obstacle_cost(j) ...]`` of the final costmap; else each type's belief mean.

    Returns
    -------
    dict
        A FeatureCollection (``json.dumps`` it).
    """
    inv = frame.to_lonlat()
    feats: list[dict[str, Any]] = []
    tr = np.asarray(report.trajectory, dtype=float).reshape(-1, 6)
    if len(tr):
        feats.append({"type": "Feature", "geometry": _line(inv, tr[:, 1:3]),
                      "properties": {"kind": "driven", "time_driven_s": float(report.time_driven_s),
                                     "distance_m": float(report.distance_m), "end": str(report.end),
                                     "reached": bool(report.reached)}})
    for k, p in enumerate(report.plans):
        if p is not None and len(p):
            feats.append({"type": "Feature", "geometry": _line(inv, p),
                          "properties": {"kind": "plan", "index": k}})
    measured = {int(m["obstacle"]): float(m["measured_slowdown"]) for m in report.measurements}
    for j, o in enumerate(scenario.obstacles):
        b = report.beliefs[o.type] if o.type in set(report.beliefs) else None
        cost = obstacle_costs[j] if obstacle_costs is not None else (b.mean if b is not None else math.nan)
        feats.append({"type": "Feature", "geometry": _polygon(inv, o.vertices), "properties": {
            "kind": "obstacle", "id": o.id, "type": o.type, "cost": _num(cost),
            "belief_mean": _num(b.mean) if b is not None else None,
            "belief_std": _num(b.std) if b is not None else None,
            "measured_slowdown": measured.get(j),
            "true_cost": _num(report.true_costs.get(o.type, math.nan))}})
    return {"type": "FeatureCollection", "features": feats,
            "properties": {"scenario": report.scenario, "planner": report.planner, "simulator": report.simulator,
                           "seed": int(report.seed), "frame": frame.kind,
                           "frame_origin_lonlat": list(frame.origin_lonlat) if frame.origin_lonlat else None,
                           "units": {"cost": "costmap units (0 free ... 254 lethal)", "slowdown": "fraction"}}}


def write_mission_geojson(path: str | os.PathLike[str], report: MissionReport, scenario: Scenario,
                          frame: LocalFrame, obstacle_costs: Any = None) -> None:
    """Write :func:`mission_geojson` to ``path`` atomically (a rename); raises
    :class:`~vegplan.errors.OutputFileError` naming ``path`` when it cannot be written."""
    text = json.dumps(mission_geojson(report, scenario, frame, obstacle_costs), allow_nan=False).encode("utf-8")
    atomic_write(path, lambda out: out.write(text))
    log.info("wrote the mission's GeoJSON to %s", path)
