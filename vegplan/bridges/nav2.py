"""Nav2 maps in and out: a costmap as a ``map_server`` map (8-bit PGM + YAML) with a ready Nav2
parameter file beside it, and a Nav2 map as a :class:`~vegplan.maps.static.StaticLayer` under a
scenario's vegetation (read in :mod:`vegplan.maps.nav2`).

Export (:func:`write_nav2_map`)
-------------------------------
Three files in the output folder: ``NAME.pgm``, ``NAME.yaml`` and ``nav2_params.yaml``
(:func:`write_nav2_params`). The map YAML says ``mode: scale``, ``negate: 0``,
``free_thresh: 0.196``, ``occupied_thresh: 0.65``, ``origin: [x, y, 0.0]`` (the pose of the
lower-left pixel, the costmap's origin) and the costmap's resolution, plus two keys that
``map_server`` ignores and vegplan writes for readers of the map (:data:`GROWN_BY_KEY`,
:data:`LETHAL_ABOVE_KEY`): by how much (m) the obstacles were already grown (the costmap's
``footprint_radius``; 0 for ``--no-inflate``) and the cost from which cells were exported as
lethal. The first image row is the top of the map (the costmap's last row).

The arithmetic, from Nav2's ``map_io`` (``loadMapFromFile``) and ``StaticLayer::interpretValue``:

1. costmap units to occupancy (:func:`occupancy_from_cost`): ``o = 100`` for a cell of cost
   ``c >= lethal_above`` (default :data:`DEFAULT_LETHAL_ABOVE`, 250; lethal cells, 254, always),
   otherwise ``o = min(99, ceil(c * 100 / 254))``: rounded up, so that Nav2 never sees vegetation
   cheaper than vegplan does;
2. occupancy to a pixel ``p``: ``map_server`` reads a grey pixel as ``occ = 1 - p / 255``
   (``negate: 0``) and, in scale mode, gives ``100`` if ``occ > occupied_thresh``, ``0`` if
   ``occ < free_thresh``, else ``rint((occ - free_thresh) / (occupied_thresh - free_thresh) *
   100)``. :func:`pixel_from_occupancy` picks, for every ``o``, the pixel that this decodes to
   exactly ``o`` (255 for 0, 0 for 100; the 115 grey levels between the thresholds carry 1..99);
3. Nav2's static layer then gives ``254`` for ``o >= lethal_cost_threshold`` (100) and, **only
   with** ``trinary_costmap: false``, ``floor(o / 100 * 254)`` below. With Nav2's default
   ``trinary_costmap: true`` every occupancy from 1 to 99 becomes FREE (0): all vegetation, and
   every tree or rock exported below ``lethal_above``, would be free space. The parameter file
   written beside the map sets it false.

Round trip (:func:`round_trip_cost`, tested for every cost): a cell of cost ``c`` comes back
from a Nav2 static layer (``trinary_costmap: false``) as

- ``254`` when ``c >= lethal_above`` (an error of ``+(254 - c)``, at most ``254 - lethal_above``);
- ``floor(2.54 * ceil(c / 2.54))``, within ``(c - 1, c + 2.54)``, when ``c <= 251.46`` (occupancy 99
  or less uncapped);
- ``251`` when ``251.46 < c < lethal_above`` (occupancy capped at 99; only when ``lethal_above``
  is above 251.46): an error of ``251 - c``, above ``251 - lethal_above`` (above -3 with
  ``lethal_above`` 254, only true lethal cells lethal).

With the default ``lethal_above`` of 250 the third case is empty: below 250 every cost is within
-1/+2.54, from 250 on it is lethal.

PGM has no alpha channel, so an exported map has no unknown cells (vegplan has none).

The reader (:func:`read_nav2_map`, a map as a static layer) lives in :mod:`vegplan.maps.nav2`,
below the scenario that uses it; it is re-exported here.
"""

from __future__ import annotations

import logging
import math
import os
from io import BytesIO
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .._io import atomic_write
from ..costs import LETHAL, GridCostField
from ..scenario import HUSKY_HALF_WIDTH
from ..maps.nav2 import FREE_THRESH, OCCUPIED_THRESH, cost_from_occupancy, decode_pixels, read_nav2_map
from . import BridgeError

__all__ = ["FREE_THRESH", "OCCUPIED_THRESH", "DEFAULT_LETHAL_ABOVE", "GROWN_BY_KEY", "LETHAL_ABOVE_KEY",
           "PARAMS_FILE", "Nav2MapFiles", "occupancy_from_cost", "pixel_from_occupancy", "round_trip_cost",
           "decode_pixels", "cost_from_occupancy", "write_nav2_map", "write_nav2_params", "nav2_params",
           "read_nav2_map"]

log = logging.getLogger(__name__)

DEFAULT_LETHAL_ABOVE: float = 250.0
"""Cells of at least this cost (costmap units) are exported as occupancy 100 (lethal): solid
obstacles, walls, and vegetation believed near-lethal (a tree believed N(250, 6); its time
multiplier at 250 is 63.5)."""
GROWN_BY_KEY = "vegplan_grown_by_m"
"""Map YAML key: by how much (m) the obstacles in the image were already grown (the exporting
costmap's ``footprint_radius``; 0 when exported with ``--no-inflate``). ``map_server`` ignores it;
a reader that grows the map by a footprint should grow it only by what is left."""
LETHAL_ABOVE_KEY = "vegplan_lethal_above"
"""Map YAML key: the cost (costmap units) from which cells were exported as lethal."""
PARAMS_FILE = "nav2_params.yaml"
"""The Nav2 parameter file written beside an exported map."""


class Nav2MapFiles(NamedTuple):
    """The files of a written map: its YAML, its image and the Nav2 parameter file (None when
    not written)."""

    yaml: Path
    image: Path
    params: Path | None = None


def _check_lethal_above(lethal_above: float) -> float:
    if isinstance(lethal_above, bool) or not isinstance(lethal_above, (int, float)) \
            or not 0.0 < float(lethal_above) <= LETHAL:
        raise BridgeError(f"lethal_above must be a cost in (0, 254] (costmap units), got {lethal_above!r}")
    return float(lethal_above)


def occupancy_from_cost(costs: np.ndarray | float, lethal_above: float = DEFAULT_LETHAL_ABOVE) -> np.ndarray:
    """Occupancy ``0..100`` (``int8``) of costs in costmap units.

    Parameters
    ----------
    costs : array_like
        Costs in costmap units ``[0, 254]``.
    lethal_above : float
        Costs at or above it (costmap units, in ``(0, 254]``) are occupancy 100 (lethal); 254 is
        always lethal.

    Returns
    -------
    numpy.ndarray
        ``100`` where ``c >= lethal_above``, else ``min(99, ceil(c * 100 / 254))``.

    Examples
    --------
    >>> occupancy_from_cost(np.array([0.0, 1.0, 127.0, 249.9, 250.0, 254.0])).tolist()
    [0, 1, 50, 99, 100, 100]
    >>> occupancy_from_cost(np.array([252.0, 253.9, 254.0]), lethal_above=254).tolist()
    [99, 99, 100]
    """
    limit = _check_lethal_above(lethal_above)
    c = np.asarray(costs, dtype=float)
    o = np.minimum(99.0, np.ceil(c * (100.0 / LETHAL) - 1e-9))
    o = np.where((c >= limit) | (c >= LETHAL), 100.0, np.maximum(o, 0.0))
    return o.astype(np.int8)


def round_trip_cost(costs: np.ndarray | float, lethal_above: float = DEFAULT_LETHAL_ABOVE) -> np.ndarray:
    """The cost (costmap units) a Nav2 static layer with ``trinary_costmap: false`` gives back
    for cells exported at ``costs``: 254 from ``lethal_above`` on, else
    ``floor(occupancy / 100 * 254)`` (see the module notes for the bounds).

    Examples
    --------
    >>> round_trip_cost(np.array([0.0, 100.0, 249.0, 250.0])).tolist()
    [0.0, 101.0, 251.0, 254.0]
    """
    return cost_from_occupancy(occupancy_from_cost(costs, lethal_above))


def _pixel_table(free_thresh: float = FREE_THRESH, occupied_thresh: float = OCCUPIED_THRESH) -> np.ndarray:
    """For each occupancy 0..100, the grey pixel that scale mode decodes to it, nearest the ideal."""
    levels = np.arange(256)
    decoded = decode_pixels(levels, "scale", free_thresh=free_thresh, occupied_thresh=occupied_thresh)
    table = np.empty(101, dtype=np.uint8)
    for o in range(101):
        hits = levels[decoded == o]
        if hits.size == 0:  # pragma: no cover - the thresholds above leave 115 levels for 99 values
            raise ValueError(f"no pixel decodes to occupancy {o} with thresholds {free_thresh}, {occupied_thresh}")
        ideal = 255.0 * (1.0 - (free_thresh + o / 100.0 * (occupied_thresh - free_thresh)))
        if o == 0:
            ideal = 255.0
        elif o == 100:
            ideal = 0.0
        table[o] = hits[np.argmin(np.abs(hits - ideal))]
    return table


_TABLE = _pixel_table()


def pixel_from_occupancy(occupancy: np.ndarray) -> np.ndarray:
    """Grey pixels (``uint8``) that Nav2's scale mode, with :data:`FREE_THRESH` and
    :data:`OCCUPIED_THRESH` and ``negate: 0``, decodes to exactly ``occupancy`` (0..100)."""
    o = np.asarray(occupancy)
    if o.size and (o.min() < 0 or o.max() > 100):
        raise ValueError("occupancy must be in 0..100")
    return _TABLE[o.astype(np.intp)]


def write_nav2_map(field: GridCostField, directory: str | os.PathLike[str], name: str = "map", *,
                   lethal_above: float = DEFAULT_LETHAL_ABOVE, grown_by_m: float | None = None,
                   params: bool = True, robot_radius_m: float = HUSKY_HALF_WIDTH) -> Nav2MapFiles:
    """Write ``field`` as a Nav2 ``map_server`` map: ``DIR/NAME.pgm``, ``DIR/NAME.yaml`` and
    ``DIR/nav2_params.yaml``.

    Parameters
    ----------
    field : GridCostField
        Costs in costmap units; its resolution (m) and origin (m, lower-left corner) go into
        the YAML.
    directory : path
        An existing folder.
    name : str
        File stem.
    lethal_above : float
        Cells of at least this cost (costmap units) are exported lethal (occupancy 100).
    grown_by_m : float, optional
        By how much (m) the costmap's obstacles are already grown (its raster's
        ``footprint_radius``; 0 for obstacles as drawn). Written as :data:`GROWN_BY_KEY` and
        decides the inflation advice of the parameter file; None leaves the key out and writes
        the advice for a grown map.
    params : bool
        Also write :data:`PARAMS_FILE` (:func:`write_nav2_params`).
    robot_radius_m : float
        The parameter file's ``robot_radius`` (m; the inflation radius of an ungrown map).

    Returns
    -------
    Nav2MapFiles
        The files written (each atomically: the image first, so that a YAML never names a
        missing or partial image).

    Examples
    --------
    >>> import tempfile
    >>> f = GridCostField(np.array([[0.0, 254.0]]), resolution=0.5, origin=(1.0, 2.0))
    >>> files = write_nav2_map(f, tempfile.mkdtemp())
    >>> files.yaml.read_text().splitlines()[:3]
    ['image: map.pgm', 'mode: scale', 'resolution: 0.5']
    """
    import yaml
    from PIL import Image

    folder = Path(directory)
    if not folder.is_dir():
        raise BridgeError(f"{folder}: output folder does not exist")
    if not name or "/" in name or name in (".", ".."):
        raise BridgeError(f"map name must be a plain file stem, got {name!r}")
    limit = _check_lethal_above(lethal_above)
    if grown_by_m is not None and (isinstance(grown_by_m, bool) or not isinstance(grown_by_m, (int, float))
                                   or not math.isfinite(grown_by_m) or grown_by_m < 0):
        raise BridgeError(f"grown_by_m must be a length >= 0 (m), got {grown_by_m!r}")
    img = pixel_from_occupancy(occupancy_from_cost(field.costs, limit))[::-1]  # first image row = top of the map
    buf = BytesIO()
    Image.fromarray(np.ascontiguousarray(img), mode="L").save(buf, format="PPM")  # binary P5 PGM for mode L
    meta: dict[str, Any] = {
        "image": f"{name}.pgm",
        "mode": "scale",
        "resolution": float(field.resolution),
        "origin": [float(field.origin[0]), float(field.origin[1]), 0.0],
        "negate": 0,
        "occupied_thresh": OCCUPIED_THRESH,
        "free_thresh": FREE_THRESH,
        LETHAL_ABOVE_KEY: limit,
    }
    if grown_by_m is not None:
        meta[GROWN_BY_KEY] = float(grown_by_m)
    text = yaml.safe_dump(meta, sort_keys=False, default_flow_style=None)
    image_path, yaml_path = folder / f"{name}.pgm", folder / f"{name}.yaml"
    atomic_write(image_path, lambda fh: fh.write(buf.getvalue()))
    atomic_write(yaml_path, lambda fh: fh.write(text.encode("utf-8")))
    log.info("wrote Nav2 map %s (%d x %d at %g m)", yaml_path, field.shape[1], field.shape[0], field.resolution)
    params_path = (write_nav2_params(folder, yaml_path.name, field.resolution, grown_by_m, robot_radius_m)
                   if params else None)
    return Nav2MapFiles(yaml_path, image_path, params_path)


def nav2_params(map_yaml: str, resolution: float, grown_by_m: float | None = None,
                robot_radius_m: float = HUSKY_HALF_WIDTH) -> dict[str, Any]:
    """The Nav2 parameters (a ``ros__parameters`` tree) under which a static layer reads an
    exported map as vegplan does.

    Parameters
    ----------
    map_yaml : str
        The map's YAML, as ``map_server``'s ``yaml_filename`` (relative to where Nav2 runs).
    resolution : float
        The map's resolution (m), the global costmap's.
    grown_by_m : float, optional
        By how much (m) the exported obstacles are already grown. 0: obstacles as drawn, so the
        costmap gets Nav2's inflation layer (``inflation_radius`` = ``robot_radius``). Otherwise
        (or None) the map is already the robot's configuration space and the costmap has only
        the static layer: an inflation layer would grow the walls a second time.
    robot_radius_m : float
        ``robot_radius`` (m), the Husky's half width by default (vegplan's raster disk).

    Returns
    -------
    dict
        ``map_server`` and ``global_costmap`` parameters: ``trinary_costmap: false`` (Nav2's
        default, true, makes every occupancy 1..99 free), ``lethal_cost_threshold: 100``,
        ``track_unknown_space: false``, the static layer with ``map_subscribe_transient_local``.
    """
    grown = grown_by_m is None or grown_by_m > 0
    costmap: dict[str, Any] = {
        "global_frame": "map",
        "robot_base_frame": "base_link",
        "resolution": float(resolution),
        "robot_radius": float(robot_radius_m),
        "track_unknown_space": False,
        "trinary_costmap": False,
        "lethal_cost_threshold": 100,
        "plugins": ["static_layer"] if grown else ["static_layer", "inflation_layer"],
        "static_layer": {"plugin": "nav2_costmap_2d::StaticLayer", "map_subscribe_transient_local": True},
    }
    if not grown:
        costmap["inflation_layer"] = {"plugin": "nav2_costmap_2d::InflationLayer",
                                      "inflation_radius": float(robot_radius_m), "cost_scaling_factor": 10.0}
    return {"map_server": {"ros__parameters": {"yaml_filename": map_yaml}},
            "global_costmap": {"global_costmap": {"ros__parameters": costmap}}}


def write_nav2_params(directory: str | os.PathLike[str], map_yaml: str, resolution: float,
                      grown_by_m: float | None = None, robot_radius_m: float = HUSKY_HALF_WIDTH) -> Path:
    """Write :data:`PARAMS_FILE` in ``directory`` (atomically): :func:`nav2_params` with a
    comment saying why each setting matters. Returns its path."""
    import yaml

    grown = grown_by_m is None or grown_by_m > 0
    note = ("# the map's obstacles are already grown by the robot's radius"
            + (f" ({grown_by_m:g} m)" if grown_by_m else "")
            + ": no inflation layer,\n# which would grow the walls a second time." if grown else
            "# the map's obstacles are as drawn (vegplan export --no-inflate): Nav2's inflation layer grows the\n"
            "# lethal cells by the robot's radius. Graded vegetation is not grown (the inflation layer\n"
            "# starts from lethal cells only).")
    header = ("# Nav2 parameters for " + map_yaml + ", written by vegplan export. Merge them into your\n"
              "# nav2_params.yaml (or pass this file too: ros2 launch nav2_bringup ... params_file:=...).\n"
              "# trinary_costmap: false keeps vegetation graded. Nav2's default (true) maps every\n"
              "# occupancy from 1 to 99 to FREE: all vegetation, and every tree exported below\n"
              "# vegplan_lethal_above, would read as free space. Only occupancy 100 is lethal.\n" + note + "\n")
    text = header + yaml.safe_dump(nav2_params(map_yaml, resolution, grown_by_m, robot_radius_m), sort_keys=False)
    path = Path(directory) / PARAMS_FILE
    atomic_write(path, lambda fh: fh.write(text.encode("utf-8")))
    return path
