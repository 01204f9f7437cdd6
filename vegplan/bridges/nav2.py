"""Nav2 maps in and out: a costmap as a ``map_server`` map (8-bit PGM + YAML) with a ready Nav2
parameter file beside it, and a Nav2 map as a :class:`~vegplan.maps.static.StaticLayer` under a
scenario's vegetation (read in :mod:`vegplan.maps.nav2`).

What is exported (:func:`export_costs`)
---------------------------------------
The instance costs the robot would plan its first path on: the chosen learner's (default the
default learner, ``explore``) ``planned_costs`` right after ``start(beliefs, types, rng)``, with
every solid obstacle (a type whose true slowdown is 1) and every type the learner believes solid
at 254, so occupancy 100 (lethal) under either ``trinary_costmap``. ``learner="paper"`` gives the
seed paper's draws instead (each instance drawn from its type's belief with the seed, or with
``mean`` each type's belief mean), unchanged: nothing is forced lethal there.

Export (:func:`write_nav2_map`)
-------------------------------
Three files in the output folder: ``NAME.pgm``, ``NAME.yaml`` and ``nav2_params.yaml``
(:func:`write_nav2_params`: an overlay of Nav2 parameters to merge into nav2_bringup's
``nav2_params.yaml``, or, given a base parameter file, that file with the overlay merged in;
see :func:`nav2_params` and :func:`merge_nav2_params`). The map YAML says ``mode: scale``, ``negate: 0``,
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
   written beside the map sets it false. (Humble and Jazzy; newer Nav2 also reads an occupancy
   equal to ``inscribed_obstacle_cost_value``, 99 by default, as 253.)

Jazzy's ``map_io`` decodes in single precision, with ``>= occupied_thresh`` and ``<=
free_thresh`` and rounding half away from zero, Humble's in double precision with strict
comparisons and ``rint``: every pixel vegplan writes decodes to the same occupancy in both.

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
from typing import TYPE_CHECKING, Any, Mapping, NamedTuple

import numpy as np

from .._io import atomic_write, check_outputs, read_input
from ..costs import LETHAL, GridCostField
from ..scenario import HUSKY_HALF_WIDTH
from ..maps.nav2 import FREE_THRESH, OCCUPIED_THRESH, cost_from_occupancy, decode_pixels, read_nav2_map
from . import BridgeError

if TYPE_CHECKING:
    from ..beliefs import BeliefDB
    from ..scenario import Scenario

__all__ = ["FREE_THRESH", "OCCUPIED_THRESH", "DEFAULT_LETHAL_ABOVE", "GROWN_BY_KEY", "LETHAL_ABOVE_KEY",
           "PARAMS_FILE", "PAPER_LEARNER", "Nav2MapFiles", "export_costs", "export_costmap", "export_learner", "dropped_global_layers", "learnt_cells", "paint_learnt_cells", "exported_costs", "check_lethal_above", "check_map_name", "load_nav2_params",
           "merge_nav2_params", "occupancy_from_cost", "pixel_from_occupancy", "round_trip_cost",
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
PAPER_LEARNER = "paper"
"""The learner whose export is the seed paper's draws (or, with ``mean``, the belief means)."""
STOCK_LOCAL_PLUGINS: tuple[str, ...] = ("voxel_layer", "inflation_layer")
"""The local costmap's layers in nav2_bringup's ``params/nav2_params.yaml`` (Humble and Jazzy)."""
_INFLATION_PLUGINS = ("nav2_costmap_2d::InflationLayer", "nav2_costmap_2d/InflationLayer")


def export_costs(scenario: Scenario, *, learner: str | None = None, beliefs: BeliefDB | None = None,
                 seed: int = 0, mean: bool = False) -> np.ndarray:
    """The instance costs (costmap units, one per obstacle) that ``vegplan export`` writes.

    Parameters
    ----------
    scenario : Scenario
    learner : str, optional
        An installed learner (:func:`vegplan.registry.make_learner`); default the default learner
        (``explore``), or ``paper`` when ``mean`` is set. The costs are the learner's
        ``planned_costs`` after ``start(beliefs, types, default_rng(seed))``: what a mission plans
        its first path on. Every instance of a solid type (true slowdown 1) and every instance
        the learner plans lethal is 254. With ``paper`` they are the seed paper's draws, as
        ``vegplan plan --seed`` draws them, and nothing is forced lethal.
    beliefs : BeliefDB, optional
        The beliefs to start from; default the scenario's priors (types it lacks take them).
    seed : int
        Seed of the learner's generator (numpy ``default_rng``).
    mean : bool
        Each instance at its type's belief mean, clipped to ``[0, 254]`` (no draw). Only for the
        ``paper`` learner (another learner plans no draw).

    Returns
    -------
    numpy.ndarray
        ``float`` costs in ``[0, 254]``, in the scenario's obstacle order.

    Raises
    ------
    BridgeError
        ``mean`` with a learner other than ``paper``.
    UnknownPlannerError
        No learner of that name is installed (the message lists the installed ones).

    Examples
    --------
    >>> from vegplan import load_scenario
    >>> s = load_scenario("field")
    >>> c = export_costs(s)
    >>> bool(all(c[i] == 254 for i, o in enumerate(s.obstacles) if s.types[o.type].solid))
    True
    """
    from ..costs import FREE
    from ..learners import make_learner

    name = export_learner(learner, mean)
    if mean and name != PAPER_LEARNER:
        raise BridgeError(f"mean costs are the paper learner's (learner {name!r} plans no draw); "
                          f"use learner {PAPER_LEARNER!r} or leave mean out")
    made = make_learner(name)  # an unknown name lists the installed learners, before any work
    db = scenario.prior_beliefs()
    if beliefs is not None:
        db = db.merged(beliefs)
    types = scenario.obstacle_types()
    if mean:
        return np.array([min(max(db[t].mean, FREE), LETHAL) for t in types], dtype=float)
    solid = np.fromiter((scenario.types[t].solid for t in types), dtype=bool, count=len(types))
    return exported_costs(made.planned_costs(made.start(db, types, np.random.default_rng(seed))), solid, name)


def export_costmap(scenario: Scenario, *, learner: str | None = None, beliefs: BeliefDB | None = None,
                   seed: int = 0, mean: bool = False, inflate: bool = True) -> Any:
    """The costmap ``vegplan export`` writes: the robot's map (:meth:`Scenario.map_view`) at
    :func:`export_costs`, with the resistance cells the beliefs learnt painted in
    (:func:`paint_learnt_cells`).

    Parameters
    ----------
    scenario, learner, beliefs, seed, mean
        As :func:`export_costs`.
    inflate : bool
        Obstacles and lethal learnt cells grown by the scenario's ``footprint_radius`` (m), as a
        mission plans on them; False: as drawn (for Nav2's own inflation).

    Returns
    -------
    vegplan.costmap.ScenarioCostmap
    """
    import dataclasses

    from ..costmap import costmap_for

    view = scenario.map_view()
    costs = export_costs(view, learner=learner, beliefs=beliefs, seed=seed, mean=mean)
    raster = view if inflate else dataclasses.replace(view, footprint_radius=0.0)
    cm = costmap_for(raster, costs)
    paint_learnt_cells(cm, view, beliefs, export_learner(learner, mean), float(view.footprint_radius) if inflate else 0.0)
    return cm


def export_learner(learner: str | None, mean: bool = False) -> str:
    """The learner whose costs the export writes: ``learner``, else ``paper`` for belief means
    (``mean``), else the default learner."""
    from ..learners.base import DEFAULT_LEARNER

    return learner if learner is not None else (PAPER_LEARNER if mean else DEFAULT_LEARNER)


def learnt_cells(scenario: Scenario, beliefs: BeliefDB | None, learner: str | None) -> Any:
    """The resistance cells ``beliefs`` learnt on ``scenario`` that ``learner`` plans on (a
    :class:`vegplan.learners.resistance.ResistanceLearner` started from them), or None: no cells
    that cost, a learner that learns none (no ``resistance`` attribute; default the default
    learner), or cells learnt on another scenario or grid."""
    from ..learners import learns_resistance
    from ..learners.resistance import ResistanceCells, ResistanceLearner

    section = beliefs.site.get("resistance") if beliefs is not None else None
    if section is None or not learns_resistance(export_learner(learner)):
        return None
    res = ResistanceLearner(scenario.bounds, scenario.name, start=ResistanceCells.from_json(section))
    return res if any(v > 0.0 for v in res.planned.values()) else None


def paint_learnt_cells(cm: Any, scenario: Scenario, beliefs: BeliefDB | None, learner: str | None,
                       grow_m: float) -> int:
    """Paint the resistance cells ``beliefs`` learnt on ``scenario`` (its ``site.resistance``
    section, :mod:`vegplan.learners.resistance`) into the costmap ``cm``, as a mission paints
    them at its start: each costmap cell at its resistance cell's planned cost, and within
    ``grow_m`` (m) of a lethal cell lethal. Only for a learner that learns such cells (its
    ``resistance`` attribute; default the default learner) and cells learnt on a scenario of that
    name and grid. Returns the number of costmap cells whose cost changed."""
    res = learnt_cells(scenario, beliefs, learner)
    if res is None:
        return 0
    f = cm.field
    return len(cm.set_resistance(*res.grid_cells(res.planned, f.shape, f.resolution, tuple(f.origin), grow_m)))


def exported_costs(planned: Any, solid: np.ndarray, learner: str) -> np.ndarray:
    """A learner's planned instance costs as the export writes them (and the live node sends
    them): clipped to ``[0, 254]``; with a learner other than ``paper``, every instance of a solid
    type (``solid``, one bool per obstacle) and every instance planned lethal at 254."""
    from ..costs import FREE

    costs: np.ndarray = np.clip(np.asarray(planned, dtype=float), FREE, LETHAL)
    if learner == PAPER_LEARNER:
        return costs
    return np.where(solid | (costs >= LETHAL), LETHAL, costs)


def check_map_name(name: str, params: bool = True, what: str = "map name") -> str:
    """``name`` if it is a plain file stem whose files do not collide with :data:`PARAMS_FILE`.

    Raises
    ------
    BridgeError
        An empty name, one with a ``/`` or a leading dot, or (with ``params``) ``nav2_params``,
        whose map YAML would be the parameter file.
    """
    if not isinstance(name, str) or not name or "/" in name or name.startswith("."):
        raise BridgeError(f"{what} {name!r}: must be a plain file stem such as 'map'")
    if params and f"{name}.yaml" == PARAMS_FILE:
        raise BridgeError(f"{what} {name!r}: its YAML would be the parameter file {PARAMS_FILE}; "
                          "choose another name")
    return name


def map_outputs(directory: str | os.PathLike[str], name: str, params: bool = True) -> dict[str, Path]:
    """``{what: path}`` of the files :func:`write_nav2_map` writes (for
    :func:`vegplan._io.check_outputs`): the map image, the map YAML and the parameter file."""
    folder = Path(directory)
    out = {"the map image": folder / f"{name}.pgm", "the map YAML": folder / f"{name}.yaml"}
    if params:
        out["the parameter file"] = folder / PARAMS_FILE
    return out


def load_nav2_params(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a Nav2 parameter file (such as nav2_bringup's ``params/nav2_params.yaml``) to merge
    an export's parameters into (:func:`merge_nav2_params`).

    Raises
    ------
    BridgeError
        One line naming the file: it cannot be read, is not YAML, or is not a mapping of node
        names.
    """
    import yaml

    p = Path(path)
    if not os.path.lexists(p):
        raise BridgeError(f"{p}: cannot read the Nav2 parameter file (No such file or directory)")
    raw = read_input(p, "Nav2 parameter file", error=BridgeError)  # a FIFO, a device: refused, never waited on
    try:
        doc = yaml.safe_load(raw.decode("utf-8"))
    except RecursionError:
        raise BridgeError(f"{p}: not a YAML Nav2 parameter file (nested too deeply)") from None
    except (yaml.YAMLError, UnicodeDecodeError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise BridgeError(f"{p}: not a YAML Nav2 parameter file ({first})") from None
    if not isinstance(doc, dict) or not all(isinstance(k, str) for k in doc):
        raise BridgeError(f"{p}: a Nav2 parameter file is a YAML mapping of node names, got "
                          f"{'an empty file' if doc is None else type(doc).__name__}")
    return doc


def merge_nav2_params(base: Mapping[str, Any], overlay: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``overlay`` merged in: mappings merged key by key (recursively), anything
    else (values, lists such as ``plugins``) taken from ``overlay``. Neither input is changed.

    Examples
    --------
    >>> merge_nav2_params({"a": {"x": 1, "y": [1]}, "b": 2}, {"a": {"y": [3], "z": 4}})
    {'a': {'x': 1, 'y': [3], 'z': 4}, 'b': 2}
    """
    out = dict(base)
    for key, value in overlay.items():
        old = out.get(key)
        out[key] = (merge_nav2_params(old, value) if isinstance(old, Mapping) and isinstance(value, Mapping)
                    else _copy_tree(value))
    return out


def _copy_tree(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _copy_tree(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_copy_tree(v) for v in value]
    return value


class Nav2MapFiles(NamedTuple):
    """The files of a written map: its YAML, its image and the Nav2 parameter file (None when
    not written)."""

    yaml: Path
    image: Path
    params: Path | None = None


def check_lethal_above(lethal_above: float) -> float:
    """``lethal_above`` (costmap units) if it is a cost in ``(0, 254]``; else :class:`BridgeError`."""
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
    limit = check_lethal_above(lethal_above)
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
                   params: bool = True, robot_radius_m: float = HUSKY_HALF_WIDTH,
                   base_params: Mapping[str, Any] | None = None) -> Nav2MapFiles:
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
        File stem (:func:`check_map_name`: not ``nav2_params`` when ``params`` is set).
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
    base_params : mapping, optional
        A Nav2 parameter file's contents (:func:`load_nav2_params`) to merge the parameters
        into: the parameter file is then ``base_params`` with vegplan's keys winning.

    Returns
    -------
    Nav2MapFiles
        The files written (each atomically: the image first, so that a YAML never names a
        missing or partial image; every argument is checked before the first is written).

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
    check_map_name(name, params)
    limit = check_lethal_above(lethal_above)
    if grown_by_m is not None and (isinstance(grown_by_m, bool) or not isinstance(grown_by_m, (int, float))
                                   or not math.isfinite(grown_by_m) or grown_by_m < 0):
        raise BridgeError(f"grown_by_m must be a length >= 0 (m), got {grown_by_m!r}")
    if base_params is not None and not isinstance(base_params, Mapping):
        raise BridgeError(f"base_params must be a mapping of Nav2 node names, got {type(base_params).__name__}")
    check_outputs(map_outputs(folder, name, params), error=BridgeError)  # one file each, regular or new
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
    params_path = (write_nav2_params(folder, str(yaml_path.resolve()), field.resolution, grown_by_m, robot_radius_m,
                                     base=base_params)
                   if params else None)
    return Nav2MapFiles(yaml_path, image_path, params_path)


def _static_layer() -> dict[str, Any]:
    return {"plugin": "nav2_costmap_2d::StaticLayer", "map_subscribe_transient_local": True}


def _local_plugins(base: Mapping[str, Any] | None, grown: bool) -> list[str]:
    """The local costmap's layers: the base file's (or nav2_bringup's) with ``static_layer`` added
    last (a grown map, merged by maximum after the inflation layer, so that it is not grown a
    second time) or first (an ungrown map, which the inflation layer then grows)."""
    layers: list[str] = list(STOCK_LOCAL_PLUGINS)
    try:
        got = base["local_costmap"]["local_costmap"]["ros__parameters"]["plugins"]  # type: ignore[index]
        if isinstance(got, list) and all(isinstance(n, str) for n in got):
            layers = list(got)
    except (KeyError, TypeError):
        pass
    layers = [n for n in layers if n != "static_layer"]
    return layers + ["static_layer"] if grown else ["static_layer"] + layers


def dropped_global_layers(base: Mapping[str, Any] | None, grown: bool) -> list[str]:
    """The layers of ``base``'s global costmap ``plugins`` that :func:`nav2_params` does not keep
    (it sets ``[static_layer]``, or ``[static_layer, inflation_layer]`` for a map as drawn), in
    their order; empty without a base or a readable list."""
    try:
        got = base["global_costmap"]["global_costmap"]["ros__parameters"]["plugins"]  # type: ignore[index]
    except (KeyError, TypeError):
        return []
    if not isinstance(got, list) or not all(isinstance(n, str) for n in got):
        return []
    kept = {"static_layer"} if grown else {"static_layer", "inflation_layer"}
    return [n for n in got if n not in kept]


def nav2_params(map_yaml: str, resolution: float, grown_by_m: float | None = None,
                robot_radius_m: float = HUSKY_HALF_WIDTH, base: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The Nav2 parameters (``ros__parameters`` trees) under which both costmaps read an exported
    map as vegplan does: an overlay for nav2_bringup's ``params/nav2_params.yaml`` (Humble, Jazzy).

    Parameters
    ----------
    map_yaml : str
        The map's YAML, as ``map_server``'s ``yaml_filename`` (an absolute path: a relative one
        resolves from wherever ``map_server`` runs).
    resolution : float
        The map's resolution (m), the global costmap's.
    grown_by_m : float, optional
        By how much (m) the exported obstacles are already grown. 0: obstacles as drawn, so the
        global costmap gets Nav2's inflation layer (``inflation_radius`` = ``robot_radius``) and
        the local costmap's inflation layer grows the map's lethal cells too. Otherwise (or
        None) the map is already the robot's configuration space: the global costmap has only
        the static layer, and the local one merges the map after its inflation layer; an
        inflation layer would grow the trees a second time.
    robot_radius_m : float
        The global costmap's ``robot_radius`` (m), the Husky's half width by default.
    base : mapping, optional
        The parameter file it is merged into; its local costmap ``plugins`` are kept (the
        static layer added), otherwise nav2_bringup's (:data:`STOCK_LOCAL_PLUGINS`).

    Returns
    -------
    dict
        ``map_server`` (``yaml_filename``), ``global_costmap`` and ``local_costmap``. Both
        costmaps: ``trinary_costmap: false`` (Nav2's default, true, makes every occupancy 1..99
        free), ``lethal_cost_threshold: 100``, ``track_unknown_space: false`` and a static layer
        with ``map_subscribe_transient_local``; the local (rolling) one also ``use_maximum:
        true``, so that the map never clears what its sensors' layers mark.
    """
    grown = grown_by_m is None or grown_by_m > 0
    common: dict[str, Any] = {"track_unknown_space": False, "trinary_costmap": False, "lethal_cost_threshold": 100}
    costmap: dict[str, Any] = {
        "global_frame": "map",
        "robot_base_frame": "base_link",
        "resolution": float(resolution),
        "robot_radius": float(robot_radius_m),
        **common,
        "plugins": ["static_layer"] if grown else ["static_layer", "inflation_layer"],
        "static_layer": _static_layer(),
    }
    if not grown:
        costmap["inflation_layer"] = {"plugin": "nav2_costmap_2d::InflationLayer",
                                      "inflation_radius": float(robot_radius_m), "cost_scaling_factor": 10.0}
    local: dict[str, Any] = {**common, "use_maximum": True, "plugins": _local_plugins(base, grown),
                             "static_layer": _static_layer()}
    return {"map_server": {"ros__parameters": {"yaml_filename": map_yaml}},
            "global_costmap": {"global_costmap": {"ros__parameters": costmap}},
            "local_costmap": {"local_costmap": {"ros__parameters": local}}}


def _params_header(map_yaml: str, grown: bool, grown_by_m: float | None, merged: bool) -> str:
    note = ("# the map's obstacles are already grown by the robot's radius"
            + (f" ({grown_by_m:g} m)" if grown_by_m else "")
            + ": the global costmap has no inflation\n# layer (it would grow the trees a second time), "
              "and the local costmap merges the map\n# after its inflation layer (use_maximum), which then "
              "grows only what its sensors mark." if grown else
            "# the map's obstacles are as drawn (vegplan export --no-inflate): Nav2's inflation layers grow the\n"
            "# lethal cells by the robot's radius. Graded vegetation is not grown (the inflation layer\n"
            "# starts from lethal cells only).")
    use = ("# This is your parameter file with vegplan's keys merged in (vegplan's win); pass it as the\n"
           "# params_file of nav2_bringup's launch files.\n" if merged else
           "# An overlay: merge it into nav2_bringup's params/nav2_params.yaml (or your copy of it), for\n"
           "# example with vegplan export --nav2-params YOUR_FILE, and pass the result as params_file.\n"
           "# Alone it is not a usable params_file (the controller, planner and BT navigator need theirs).\n")
    return ("# Nav2 parameters for " + map_yaml + ", written by vegplan export (Humble, Jazzy).\n" + use +
            "# trinary_costmap: false, on both costmaps, keeps vegetation graded. Nav2's default (true) maps\n"
            "# every occupancy from 1 to 99 to FREE: all vegetation, and every tree exported below\n"
            "# vegplan_lethal_above, would read as free space. Only occupancy 100 is lethal.\n" + note + "\n")


def write_nav2_params(directory: str | os.PathLike[str], map_yaml: str, resolution: float,
                      grown_by_m: float | None = None, robot_radius_m: float = HUSKY_HALF_WIDTH, *,
                      base: Mapping[str, Any] | None = None) -> Path:
    """Write :data:`PARAMS_FILE` in ``directory`` (atomically): :func:`nav2_params`, merged into
    ``base`` when given (:func:`merge_nav2_params`), with a comment saying why each setting
    matters. Returns its path."""
    import yaml

    grown = grown_by_m is None or grown_by_m > 0
    overlay = nav2_params(map_yaml, resolution, grown_by_m, robot_radius_m, base=base)
    doc = merge_nav2_params(base, overlay) if base is not None else overlay
    text = _params_header(map_yaml, grown, grown_by_m, base is not None) + yaml.safe_dump(doc, sort_keys=False)
    path = Path(directory) / PARAMS_FILE
    atomic_write(path, lambda fh: fh.write(text.encode("utf-8")))
    return path
