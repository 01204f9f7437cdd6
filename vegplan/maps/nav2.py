"""Nav2 ``map_server`` maps in: a map (YAML + image) as a :class:`~vegplan.maps.static.StaticLayer`
under a scenario's vegetation (the scenario's ``static_map`` key). The writer is
:mod:`vegplan.bridges.nav2`; both share the decoding below.

Decoding, from Nav2's ``map_io`` (``loadMapFromFile``) and ``StaticLayer::interpretValue``:
a grey pixel ``p`` is ``occ = 1 - p / 255`` (``negate: 0``); scale mode gives ``100`` if
``occ > occupied_thresh``, ``0`` if ``occ < free_thresh``, else ``rint((occ - free_thresh) /
(occupied_thresh - free_thresh) * 100)`` (:func:`decode_pixels`); the static layer, with
``trinary_costmap: false``, gives ``254`` for ``o >= 100`` and ``floor(o / 100 * 254)`` below
(:func:`cost_from_occupancy`).

Import (:func:`read_nav2_map`)
------------------------------
Any ``map_server`` map: its YAML (``image`` relative to the YAML, ``resolution``, ``origin``
with yaw 0, ``negate``, ``occupied_thresh``, ``free_thresh``, ``mode`` trinary (default), scale
or raw) and an image pillow reads (PGM, PNG, BMP, ...; colours are averaged as ``map_server``
does). Each pixel's occupancy is decoded as above, then as the static layer does: occupied
(100) is lethal 254, free (0) is 0, graded occupancy ``floor(o / 100 * 254)``, unknown (-1) the
``unknown_cost`` given (default 0: unknown ground is traversable, as Nav2's planners do with
``allow_unknown``). The ground outside the map takes ``unknown_cost`` too.
"""

from __future__ import annotations

import logging
import math
import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .._io import short_repr as _short
from ..costs import LETHAL
from ..errors import BridgeError, ScenarioError
from .static import MAX_COORDINATE_M, StaticLayer

__all__ = ["FREE_THRESH", "OCCUPIED_THRESH", "decode_pixels", "cost_from_occupancy", "read_nav2_map",
           "static_layer_from_toml"]

log = logging.getLogger(__name__)

FREE_THRESH: float = 0.196
"""``free_thresh`` of exported maps (``map_server``'s customary value)."""
OCCUPIED_THRESH: float = 0.65
"""``occupied_thresh`` of exported maps (``map_server``'s customary value)."""

_MODES = ("trinary", "scale", "raw")



def decode_pixels(pixels: np.ndarray, mode: str = "scale", *, negate: bool = False,
                  free_thresh: float = FREE_THRESH, occupied_thresh: float = OCCUPIED_THRESH,
                  opaque: np.ndarray | None = None, shade: np.ndarray | None = None) -> np.ndarray:
    """Occupancy (``int8``: 0..100, -1 unknown) of grey pixels ``0..255`` the way Nav2's
    ``map_server`` decodes them (``shade = p / 255``, ``occ = shade`` if ``negate`` else
    ``1 - shade``). ``opaque`` (bool, per pixel) marks the pixels without transparency (scale
    mode makes the others unknown); ``shade`` overrides ``p / 255`` (averaged channels)."""
    p = np.asarray(pixels, dtype=float)
    s = p / 255.0 if shade is None else np.asarray(shade, dtype=float)
    occ = s if negate else 1.0 - s
    out = np.empty(p.shape, dtype=np.int8)
    if mode == "trinary":
        out[:] = -1
        out[occ < free_thresh] = 0
        out[occupied_thresh < occ] = 100
    elif mode == "scale":
        graded = np.rint((occ - free_thresh) / (occupied_thresh - free_thresh) * 100.0)
        out[:] = np.clip(graded, -128, 127).astype(np.int8)
        out[occ < free_thresh] = 0
        out[occupied_thresh < occ] = 100
        if opaque is not None:
            out[~np.asarray(opaque, dtype=bool)] = -1
    elif mode == "raw":
        v = np.round(s * 255.0)
        out[:] = np.where((v >= 0) & (v <= 100), v, -1).astype(np.int8)
    else:
        raise ValueError(f"map mode must be one of {_MODES}, got {mode!r}")
    return out


def cost_from_occupancy(occupancy: np.ndarray, unknown_cost: float = 0.0) -> np.ndarray:
    """Costs (costmap units) of occupancy values as Nav2's static layer gives them with
    ``trinary_costmap: false``: 254 for ``>= 100``, ``floor(o / 100 * 254)`` for 0..99, and
    ``unknown_cost`` for -1 (unknown)."""
    o = np.asarray(occupancy).astype(float)
    c = np.floor(o / 100.0 * LETHAL)
    c = np.where(o >= 100, LETHAL, c)
    return np.where(o < 0, float(unknown_cost), c)


def _fail(where: str, field: str, msg: str) -> BridgeError:
    return BridgeError(f"{where}: {field}: {msg}" if field else f"{where}: {msg}")


def _finite(v: Any) -> bool:
    """``v`` is a number (not a bool) that converts to a finite float."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(float(v))
    except OverflowError:  # an integer beyond a float
        return False


def _number(meta: Mapping[str, Any], key: str, src: str) -> float:
    if key not in meta:
        raise _fail(src, key, "missing")
    v = meta[key]
    if not _finite(v):
        raise _fail(src, key, f"must be a finite number, got {_short(v)}")
    return float(v)


def read_nav2_map(yaml_path: str | os.PathLike[str], *, unknown_cost: float = 0.0) -> StaticLayer:
    """Read a Nav2 ``map_server`` map (YAML + image) as a static layer.

    Parameters
    ----------
    yaml_path : path
        The map's YAML file.
    unknown_cost : float
        Cost (costmap units, 0..254) of unknown cells and of the ground outside the map.

    Returns
    -------
    StaticLayer
        Occupied cells 254 (lethal), free cells 0, graded cells as Nav2's static layer
        (``trinary_costmap: false``) grades them, unknown cells ``unknown_cost``; rows along y.

    Raises
    ------
    BridgeError
        Naming the file, the field and the value for every problem.
    """
    from .files import open_image, read_yaml_input

    src = str(yaml_path)
    p = Path(yaml_path)
    if isinstance(unknown_cost, bool) or not isinstance(unknown_cost, (int, float)) \
            or not 0.0 <= float(unknown_cost) <= LETHAL:
        raise BridgeError(f"unknown_cost must be a number in [0, 254] (costmap units), got {unknown_cost!r}")
    meta = read_yaml_input(p, "map YAML file", error=BridgeError)
    if not isinstance(meta, dict):
        raise _fail(src, "", "a map YAML must be a mapping with image, resolution, origin, ...")
    image, res, origin = _map_placement(meta, src)
    occ_t, free_t, mode, negate, grown = _map_decoding(meta, src)
    ip = Path(image)
    if not ip.is_absolute():
        ip = p.parent / ip
    try:
        im = open_image(ip, "map image", error=BridgeError)
    except BridgeError as e:
        raise _fail(src, "image", str(e)) from None
    w, h = im.size
    if max(abs(origin[0]) + w * res, abs(origin[1]) + h * res) > MAX_COORDINATE_M:
        raise _fail(src, "resolution", f"{w} x {h} pixels of {res:g} m from origin {_short(meta['origin'])} reach "
                                       f"beyond +-{MAX_COORDINATE_M:g} m")
    grey, alpha, has_alpha = _grey_and_alpha(im, ip, src)
    if mode == "trinary" and has_alpha:  # map_server averages the opacity in, as a fourth channel
        grey = (3.0 * grey + alpha) / 4.0
    occ = decode_pixels(np.rint(grey * 255.0), mode, negate=bool(negate), free_thresh=free_t,
                        occupied_thresh=occ_t, opaque=alpha >= 1.0, shade=grey)
    costs = cost_from_occupancy(occ[::-1], float(unknown_cost))  # image rows run top-down
    log.info("read Nav2 map %s: %d x %d at %g m, %d lethal cells", src, costs.shape[1], costs.shape[0], res,
             int((costs >= LETHAL).sum()))
    return StaticLayer(costs, res, (float(origin[0]), float(origin[1])), outside_cost=float(unknown_cost),
                       grown_by_m=float(grown))


def _map_placement(meta: Mapping[str, Any], src: str) -> tuple[str, float, list[float]]:
    """A map YAML's ``image``, ``resolution`` (m per pixel) and ``origin`` ``[x, y, 0]``, checked."""
    image = meta.get("image")
    if not isinstance(image, str) or not image:
        raise _fail(src, "image", f"must be an image file name, got {_short(image)}")
    res = _number(meta, "resolution", src)
    if res <= 0:
        raise _fail(src, "resolution", f"must be > 0 (m per pixel), got {res}")
    origin = meta.get("origin")
    if not isinstance(origin, list) or len(origin) != 3 or not all(_finite(v) for v in origin):
        raise _fail(src, "origin", f"must be [x, y, yaw] (m, m, rad), got {_short(origin)}")
    origin = [float(v) for v in origin]
    if abs(origin[2]) > 1e-9:
        raise _fail(src, "origin", f"a rotated map (yaw {origin[2]}) is not supported; yaw must be 0")
    if max(abs(origin[0]), abs(origin[1])) > MAX_COORDINATE_M:
        raise _fail(src, "origin", f"must lie within +-{MAX_COORDINATE_M:g} m, got {_short(meta['origin'])}")
    return image, res, origin


def _map_decoding(meta: Mapping[str, Any], src: str) -> tuple[float, float, str, Any, float]:
    """How a map YAML says its pixels decode: ``occupied_thresh``, ``free_thresh``, ``mode``,
    ``negate``, and the footprint radius vegplan's exporter grew it by (``vegplan_grown_by_m``)."""
    occ_t = _number(meta, "occupied_thresh", src)
    free_t = _number(meta, "free_thresh", src)
    if not (0.0 <= free_t < occ_t <= 1.0):
        raise _fail(src, "free_thresh", f"thresholds need 0 <= free_thresh < occupied_thresh <= 1, "
                                        f"got free_thresh {free_t}, occupied_thresh {occ_t}")
    mode = meta.get("mode", "trinary")
    if not isinstance(mode, str) or mode not in _MODES:
        raise _fail(src, "mode", f"must be one of {list(_MODES)}, got {_short(mode)}")
    negate = meta.get("negate", 0)
    if not (isinstance(negate, (bool, int)) and negate in (0, 1)):
        raise _fail(src, "negate", f"must be 0 or 1, got {_short(negate)}")
    grown = meta.get("vegplan_grown_by_m", 0.0)  # written by vegplan's exporter; map_server ignores it
    if isinstance(grown, bool) or not isinstance(grown, (int, float)) or not (math.isfinite(grown) and grown >= 0):
        raise _fail(src, "vegplan_grown_by_m", f"must be a number of metres >= 0, got {_short(grown)}")
    return occ_t, free_t, mode, negate, float(grown)


def _grey_and_alpha(im: Any, ip: Path, src: str) -> tuple[np.ndarray, np.ndarray, bool]:
    """The opened map image decoded: its grey level and opacity per pixel (0..1), and whether it
    has an alpha channel at all."""
    try:
        with im:
            im.load()
            has_alpha = im.mode in ("RGBA", "LA", "PA") or (im.mode == "P" and "transparency" in im.info)
            if im.mode in ("I;16", "I;16B", "I;16L", "I", "F"):
                arr = np.asarray(im, dtype=float)
                scale = 65535.0 if im.mode.startswith("I;16") else max(float(arr.max()), 1.0)
                grey = arr / scale
                alpha = np.ones_like(grey)
            else:
                rgba = np.asarray(im.convert("RGBA"))  # uint8; the channels averaged one at a time
                grey = (rgba[..., 0] / 255.0 + rgba[..., 1] / 255.0 + rgba[..., 2] / 255.0) / 3.0
                alpha = rgba[..., 3] / 255.0
                del rgba
    except MemoryError:
        raise _fail(src, "image", f"{ip}: not enough memory to decode {im.size[0]} x {im.size[1]} pixels") from None
    except Exception as e:  # noqa: BLE001 - pillow raises what its format plugins raise (truncated data, ...)
        raise _fail(src, "image", f"cannot decode image {ip} ({_short(str(e)) or type(e).__name__})") from None
    return grey, alpha, has_alpha


def static_layer_from_toml(value: Any, base_dir: str | os.PathLike[str] | None, source: str) -> StaticLayer:
    """The static layer a scenario file's ``static_map`` key names.

    Two forms::

        static_map = "map.yaml"          # relative to the scenario file

        [static_map]
        file = "map.yaml"
        unknown_cost = 100.0             # optional, costmap units 0..254, default 0

    Raises
    ------
    ScenarioError
        Naming ``source``, the field and the value (or the map file and its field).
    """
    def fail(field: str, msg: str) -> ScenarioError:
        return ScenarioError(f"{source}: {field}: {msg}")

    unknown: Any = 0.0
    if isinstance(value, str):
        file = value
    elif isinstance(value, dict):
        extra = set(value) - {"file", "unknown_cost"}
        if extra:
            raise fail("static_map", f"unknown keys {sorted(extra)}; known: ['file', 'unknown_cost']")
        if "file" not in value:
            raise fail("static_map.file", "missing (the Nav2 map's YAML file)")
        file = value["file"]
        if not isinstance(file, str):
            raise fail("static_map.file", f"must be a file path, got {file!r}")
        unknown = value.get("unknown_cost", 0.0)
        if isinstance(unknown, bool) or not isinstance(unknown, (int, float)) or not math.isfinite(unknown) \
                or not 0.0 <= unknown <= LETHAL:
            raise fail("static_map.unknown_cost", f"must be a number in [0, 254] (costmap units), got {unknown!r}")
    else:
        raise fail("static_map", f"must be a Nav2 map YAML path or a table {{file, unknown_cost}}, got {value!r}")
    if not file:
        raise fail("static_map" if isinstance(value, str) else "static_map.file", "must not be empty")
    path = Path(file)
    if not path.is_absolute() and base_dir is not None:
        path = Path(base_dir) / path
    where = "static_map" if isinstance(value, str) else "static_map.file"
    try:
        return read_nav2_map(path, unknown_cost=float(unknown))
    except BridgeError as e:
        raise fail(where, str(e)) from None
