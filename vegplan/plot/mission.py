"""Pictures of costmaps, obstacles and paths (matplotlib, headless). An edge module: nothing in
the core imports it."""

from __future__ import annotations

import io
import os
from typing import Any, Sequence

import numpy as np

from .._io import atomic_write
from ..costs import GridCostField
from ..scenario import Scenario

__all__ = ["plot_plan", "plot_mission"]

_FALLBACK = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"]

NATURAL_COLOURS: dict[str, str] = {
    "grass": "#9ccc65",  # light green
    "bush": "#558b2f",   # olive green
    "tree": "#1b5e20",   # dark green
    "rock": "#8d8d8d",   # grey
    "hedge": "#33691e",  # deep green
    "reed": "#c5b358",   # straw
    "crop": "#e0b74c",   # ripe wheat
    "mud": "#6d4c41",    # brown
    "water": "#1e88e5",  # blue
    "wall": "#424242",   # dark grey
}
"""Default colours of obstacle types named in the common way (a scenario's ``color`` wins)."""

_SYNONYMS = {"shrub": "bush", "scrub": "bush", "trunk": "tree", "forest": "tree", "wood": "tree",
             "stone": "rock", "boulder": "rock", "pond": "water", "lake": "water", "puddle": "water",
             "river": "water", "stream": "water", "wheat": "crop", "corn": "crop", "maize": "crop",
             "field": "crop", "rush": "reed", "sedge": "reed", "bog": "mud", "marsh": "mud",
             "building": "wall", "fence": "wall", "lawn": "grass", "meadow": "grass"}


def natural_colour(name: str) -> str | None:
    """The natural colour of an obstacle type's name, or None: the name's words are tried from
    the last (``tall_grass`` is grass, ``hedges`` a hedge, ``Shrubs`` a bush).

    Examples
    --------
    >>> natural_colour("tall_grass") == NATURAL_COLOURS["grass"], natural_colour("gizmo")
    (True, None)
    """
    import re

    for word in reversed(re.findall(r"[a-z]+", name.lower())):
        for w in (word, word[:-1] if word.endswith("s") else "", word[:-2] if word.endswith("es") else ""):
            key = _SYNONYMS.get(w, w)
            if key in NATURAL_COLOURS:
                return NATURAL_COLOURS[key]
    return None


def _draw_costmap(fig: Any, ax: Any, scenario: Scenario, field: GridCostField, label: str,
                  alpha: float) -> dict[str, str]:
    """The costmap in grey with its colour bar, and the obstacles coloured by type (one legend entry
    per type); returns the colours by type."""
    from matplotlib.patches import Polygon as MplPolygon

    xmin, ymin, xmax, ymax = field.bounds
    im = ax.imshow(field.costs, origin="lower", extent=(xmin, xmax, ymin, ymax), cmap="Greys",
                   vmin=0, vmax=254, interpolation="nearest")
    fig.colorbar(im, ax=ax, fraction=0.03, pad=0.02, label=label)
    colours = _type_colours(scenario)
    shown: set[str] = set()
    for o in scenario.obstacles:
        ax.add_patch(MplPolygon(np.asarray(o.vertices), closed=True, facecolor=colours[o.type], alpha=alpha,
                                edgecolor=colours[o.type], lw=0.8, label=o.type if o.type not in shown else None))
        shown.add(o.type)
    return colours


def _start_goal_axes(ax: Any, scenario: Scenario, field: GridCostField) -> None:
    """Start and goal markers, the map's limits (m), equal aspect and axis labels."""
    xmin, ymin, xmax, ymax = field.bounds
    ax.plot(*scenario.start.xy, "o", color="#1565c0", ms=9, label="start")
    ax.plot(*scenario.goal.xy, "*", color="#c62828", ms=14, label="goal")
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def plot_plan(path_file: str | os.PathLike[str], scenario: Scenario, field: GridCostField,
              paths: Sequence[tuple[str, np.ndarray]] = (), title: str = "",
              trajectory: np.ndarray | None = None, contacts: np.ndarray | None = None) -> None:
    """Save a PNG: the costmap, obstacles coloured by type, start, goal and paths.

    Parameters
    ----------
    path_file : path
        Output file (written atomically).
    scenario, field : Scenario, GridCostField
    paths : sequence of (label, (N, 2) array)
        Paths to draw, in metres.
    trajectory : (N, 2) array, optional
        The robot's driven trajectory (m).
    contacts : (K, 2) array, optional
        Points (m) where the robot measured an obstacle.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xmin, ymin, xmax, ymax = field.bounds
    fig, ax = plt.subplots(figsize=(9, min(9 * (ymax - ymin) / (xmax - xmin), 27.0) + 0.8), dpi=110)  # <= 9 x 28 in
    _draw_costmap(fig, ax, scenario, field, "cost (costmap units)", alpha=0.45)
    styles = ["-", "--", ":", "-."]
    for k, (label, p) in enumerate(paths):
        p = np.asarray(p)
        if len(p):
            ax.plot(p[:, 0], p[:, 1], styles[k % len(styles)], lw=2, label=label)
    if trajectory is not None and len(trajectory):
        ax.plot(trajectory[:, 0], trajectory[:, 1], color="#e91e63", lw=1.5, label="driven")
    if contacts is not None and len(contacts):
        ax.plot(contacts[:, 0], contacts[:, 1], "x", color="#e91e63", ms=8, mew=2, label="measured")
    _start_goal_axes(ax, scenario, field)
    ax.set_title(title or scenario.name)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=7, fontsize=8, frameon=False)  # never over the map
    save_png(fig, path_file)


def plot_mission(path_file: str | os.PathLike[str], scenario: Scenario, field: GridCostField, report: Any,
                 title: str = "") -> None:
    """Save a PNG of a mission: the final costmap, obstacles by type (as the robot's map shows them),
    every plan (faint), the driven path coloured by achieved speed, each measurement marked, where
    the map was wrong and what was learnt of it (vegetation not in the map, learnt resistance
    cells, instances learnt apart from their type), and a panel per obstacle type with its belief
    (mean +- sigma, costmap units) over the mission against the true value.

    Parameters
    ----------
    path_file : path
        Output file (written atomically).
    scenario, field : Scenario, GridCostField
        The mission's scenario and its costmap at the end.
    report : MissionReport
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize

    xmin, ymin, xmax, ymax = field.bounds
    types = [t for t in scenario.types if t in report.belief_history]
    aspect = (ymax - ymin) / (xmax - xmin)
    map_h = 9 * min(aspect, 3.0)  # the figure stays <= 13 x 40 in whatever the aspect ratio or the types
    # constrained layout keeps the colour bars, the title and the legend off each other and off the
    # map whatever its aspect ratio
    fig = plt.figure(figsize=(14, min(max(map_h + 2.0, 2.2 * max(1, len(types)) + 1.0), 40.0)), dpi=100,
                     layout="constrained")
    grid = fig.add_gridspec(max(1, len(types)), 2, width_ratios=[2.6, 1])
    ax = fig.add_subplot(grid[:, 0])
    # the robot's map (what it planned on); the world's differences drawn over it
    colours = _draw_costmap(fig, ax, scenario.map_view(), field, "cost at the end (costmap units)", alpha=0.35)
    _draw_map_learning(ax, scenario, report)
    tr = np.asarray(report.trajectory)
    if len(tr) > 1:
        seg = np.stack([tr[:-1, 1:3], tr[1:, 1:3]], axis=1)
        lc = LineCollection(list(seg), cmap="plasma", norm=Normalize(0.0, max(1e-6, float(tr[:, 4].max()))), lw=3.0)
        lc.set_array(tr[1:, 5])
        ax.add_collection(lc)
        fig.colorbar(lc, ax=ax, fraction=0.03, pad=0.01, label="achieved speed (m/s)")
    for k, p in enumerate(report.plans):  # over the driven path, thin: where they part, it replanned
        p = np.asarray(p)
        if len(p):
            ax.plot(p[:, 0], p[:, 1], "--", color="#0d47a1", lw=0.9, alpha=0.55, zorder=3,
                    label="plans" if k == 0 else None)
    if report.measurements:
        pos = {}
        for m in report.measurements:
            i = int(np.searchsorted(tr[:, 0], m["t_s"])) if len(tr) else 0
            pos[m["obstacle"]] = tr[min(i, len(tr) - 1), 1:3] if len(tr) else scenario.start.xy
        pts = np.array(list(pos.values()))
        ax.plot(pts[:, 0], pts[:, 1], "x", color="#e91e63", ms=9, mew=2.2, label="measured")
    _start_goal_axes(ax, scenario, field)
    shift = getattr(report, "map_offset", None)
    shifted = "" if shift is None else f" - map shifted by ({shift[0]:.2f}, {shift[1]:.2f}) m (estimated, moved back)"
    fig.suptitle((title or scenario.name) + shifted, fontsize=10, wrap=True)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.07), ncol=5, fontsize=8, frameon=False)
    t_end = max(float(report.time_driven_s), 1.0)  # a mission that never moved still gets a readable axis
    for k, name in enumerate(types):
        history = report.belief_history[name]
        belief_panel(fig.add_subplot(grid[k, 1]), history, t_end, colours[name],
                     f"{name}: {len(history) - 1} measurement(s)", truth=report.true_costs.get(name, np.nan),
                     xlabel="time (s)" if k == len(types) - 1 else None, legend=k == 0)
    save_png(fig, path_file)


def _draw_map_learning(ax: Any, scenario: Scenario, report: Any) -> None:
    """Where the map was wrong and what was learnt of it: the world's vegetation the map does not
    show (dotted), the learnt resistance cells (squares shaded by cost, costmap units) and the
    instances learnt apart from their type (outlined in red, with their learnt cost)."""
    from matplotlib.patches import Polygon as MplPolygon
    from matplotlib.patches import Rectangle

    if scenario.map_differs:
        first = True
        for o in scenario.obstacles:
            if not o.mapped:
                ax.add_patch(MplPolygon(np.asarray(o.vertices), closed=True, fill=False, ls=":", lw=1.2,
                                        edgecolor="#6d4c41", label="not in the map" if first else None))
                first = False
    site = getattr(getattr(report, "beliefs", None), "site", {}) or {}
    res = site.get("resistance")
    if res is not None:
        c, (ox, oy) = float(res["cell_m"]), res["origin"]
        first = True
        for i, j, cost, *_ in res["cells"]:
            if cost < float(res["min_cost"]):
                continue
            ax.add_patch(Rectangle((ox + i * c, oy + j * c), c, c, facecolor="#ff6f00", edgecolor="#e65100",
                                   alpha=0.25 + 0.6 * min(cost, 254.0) / 254.0, lw=0.8, zorder=4,
                                   label="learnt resistance cells" if first else None))
            first = False
    apart = site.get("apart") or {}
    view = {o.id: o for o in scenario.map_view().obstacles}
    first = True
    for oid, a in apart.items():
        if oid not in view:
            continue
        v = np.asarray(view[oid].vertices)
        ax.add_patch(MplPolygon(v, closed=True, fill=False, edgecolor="#d50000", lw=2.2, zorder=5,
                                label="learnt apart from its type" if first else None))
        ax.annotate(f"{a['cost']:.0f}", v.mean(axis=0), color="#d50000", fontsize=8, ha="center", zorder=6)
        first = False


def belief_panel(bx: Any, history: Sequence[tuple[float, float, float]], t_end: float, colour: str, title: str, *,
                 truth: float | None = None, xlabel: str | None = None, legend: bool = False) -> None:
    """One type's belief over time on the axes ``bx``: the mean (costmap units) as steps from each
    ``(t_s, mean, std)`` of ``history`` to ``t_end`` (s), +- sigma shaded, the true cost dashed
    when given."""
    h = np.array(history, dtype=float).reshape(-1, 3)
    t = np.append(h[:, 0], t_end)
    mean, std = np.append(h[:, 1], h[-1, 1]), np.append(h[:, 2], h[-1, 2])
    bx.step(t, mean, where="post", color=colour, lw=2, label="belief mean")
    bx.fill_between(t, mean - std, mean + std, step="post", color=colour, alpha=0.25, label="+- sigma")
    if truth is not None:
        bx.axhline(truth, color="k", ls="--", lw=1, label="true")
    bx.set_xlim(0, t_end)
    bx.ticklabel_format(axis="x", useOffset=False)
    bx.set_ylim(-5, 260)
    bx.set_title(title, fontsize=9)
    bx.set_ylabel("cost", fontsize=8)
    bx.tick_params(labelsize=7)
    if xlabel is not None:
        bx.set_xlabel(xlabel, fontsize=8)
    if legend:
        bx.legend(fontsize=7, loc="best")


def save_png(fig: Any, path_file: str | os.PathLike[str]) -> None:
    """Write ``fig`` as a PNG at ``path_file`` atomically (a failed write leaves no file) and close it."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    plt.close(fig)
    atomic_write(path_file, lambda fh: fh.write(buf.getvalue()))


def _type_colours(scenario: Scenario) -> dict[str, str]:
    """Each type's colour: the scenario's, else the natural one of its name, else the next of a
    fallback palette (skipping colours already taken)."""
    out: dict[str, str] = {}
    spare = iter(_FALLBACK * (1 + len(scenario.types) // len(_FALLBACK)))
    for name, t in scenario.types.items():
        out[name] = t.color or natural_colour(name) or ""
    taken = set(out.values())
    for name, c in out.items():
        if not c:
            c = next((f for f in spare if f not in taken), _FALLBACK[0])
            out[name] = c
            taken.add(c)
    return out
