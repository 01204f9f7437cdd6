"""Nav2 maps in and out: a costmap as a ``map_server`` map (8-bit PGM + YAML), and a Nav2 map as
a :class:`~vegplan.maps.static.StaticLayer` under a scenario's vegetation (read in :mod:`vegplan.maps.nav2`).

Export (:func:`write_nav2_map`)
-------------------------------
The YAML says ``mode: scale``, ``negate: 0``, ``free_thresh: 0.196``, ``occupied_thresh: 0.65``,
``origin: [x, y, 0.0]`` (the pose of the lower-left pixel, the costmap's origin) and the
costmap's resolution. The first image row is the top of the map (the costmap's last row).

The arithmetic, from Nav2's ``map_io`` (``loadMapFromFile``) and ``StaticLayer::interpretValue``:

1. costmap units to occupancy: ``o = 100`` for a lethal cell (``c >= 254``), otherwise
   ``o = min(99, ceil(c * 100 / 254))`` (:func:`occupancy_from_cost`): rounded up, so that Nav2
   never sees vegetation cheaper than vegplan does, and capped at 99 so that only lethal cells are
   lethal;
2. occupancy to a pixel ``p``: ``map_server`` reads a grey pixel as ``occ = 1 - p / 255``
   (``negate: 0``) and, in scale mode, gives ``100`` if ``occ > occupied_thresh``, ``0`` if
   ``occ < free_thresh``, else ``rint((occ - free_thresh) / (occupied_thresh - free_thresh) *
   100)``. :func:`pixel_from_occupancy` picks, for every ``o``, the pixel that this decodes to
   exactly ``o`` (255 for 0, 0 for 100; the 115 grey levels between the thresholds carry 1..99);
3. a costmap static layer, on a costmap with ``trinary_costmap: false``, then gives ``254`` for
   ``o >= 100`` (``lethal_cost_threshold``, default 100) and ``floor(o / 100 * 254)`` below:
   vegetation of cost ``c`` comes back as a cost in ``[c - 1, c + 2.54)`` (251 at most), lethal
   cells as 254. ``trinary_costmap`` is a parameter of the costmap node (for example
   ``global_costmap.global_costmap.ros__parameters.trinary_costmap``), true by default, which
   makes vegetation free: set it false. A reader in trinary mode still sees the walls black (occupied), open ground white
   (free) and vegetation grey (unknown: ``track_unknown_space``).

PGM has no alpha channel, so an exported map has no unknown cells (vegplan has none).

The reader (:func:`read_nav2_map`, a map as a static layer) lives in :mod:`vegplan.maps.nav2`,
below the scenario that uses it; it is re-exported here.
"""

from __future__ import annotations

import logging
import os
from io import BytesIO
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .._io import atomic_write
from ..costs import LETHAL, GridCostField
from ..maps.nav2 import FREE_THRESH, OCCUPIED_THRESH, cost_from_occupancy, decode_pixels, read_nav2_map
from . import BridgeError

__all__ = ["FREE_THRESH", "OCCUPIED_THRESH", "Nav2MapFiles", "occupancy_from_cost", "pixel_from_occupancy",
           "decode_pixels", "cost_from_occupancy", "write_nav2_map", "read_nav2_map"]

log = logging.getLogger(__name__)


class Nav2MapFiles(NamedTuple):
    """The two files of a written map."""

    yaml: Path
    image: Path


def occupancy_from_cost(costs: np.ndarray | float) -> np.ndarray:
    """Occupancy ``0..100`` (``int8``) of costs in costmap units: 100 for lethal (``>= 254``),
    else ``min(99, ceil(c * 100 / 254))``.

    Examples
    --------
    >>> occupancy_from_cost(np.array([0.0, 1.0, 127.0, 253.9, 254.0])).tolist()
    [0, 1, 50, 99, 100]
    """
    c = np.asarray(costs, dtype=float)
    o = np.minimum(99.0, np.ceil(c * (100.0 / LETHAL) - 1e-9))
    o = np.where(c >= LETHAL, 100.0, np.maximum(o, 0.0))
    return o.astype(np.int8)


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


def write_nav2_map(field: GridCostField, directory: str | os.PathLike[str], name: str = "map") -> Nav2MapFiles:
    """Write ``field`` as a Nav2 ``map_server`` map: ``DIR/NAME.pgm`` and ``DIR/NAME.yaml``.

    Parameters
    ----------
    field : GridCostField
        Costs in costmap units; its resolution (m) and origin (m, lower-left corner) go into
        the YAML.
    directory : path
        An existing folder.
    name : str
        File stem.

    Returns
    -------
    Nav2MapFiles
        The YAML and the image written (each atomically: the image first, so that a YAML never
        names a missing or partial image).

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
    img = pixel_from_occupancy(occupancy_from_cost(field.costs))[::-1]  # first image row = top of the map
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
    }
    text = yaml.safe_dump(meta, sort_keys=False, default_flow_style=None)
    image_path, yaml_path = folder / f"{name}.pgm", folder / f"{name}.yaml"
    atomic_write(image_path, lambda fh: fh.write(buf.getvalue()))
    atomic_write(yaml_path, lambda fh: fh.write(text.encode("utf-8")))
    log.info("wrote Nav2 map %s (%d x %d at %g m)", yaml_path, field.shape[1], field.shape[0], field.resolution)
    return Nav2MapFiles(yaml_path, image_path)
