"""Pictures of costmaps, obstacles and paths (matplotlib, headless). An edge module: nothing in
the core imports it."""

from __future__ import annotations

import io
import os
from typing import Sequence

import numpy as np

from ._io import atomic_write
from .costs import GridCostField
from .scenario import Scenario

__all__ = ["plot_plan"]

_FALLBACK = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"]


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
    from matplotlib.patches import Polygon as MplPolygon

    xmin, ymin, xmax, ymax = field.bounds
    fig, ax = plt.subplots(figsize=(9, 9 * (ymax - ymin) / (xmax - xmin) + 0.8), dpi=110)
    im = ax.imshow(field.costs, origin="lower", extent=(xmin, xmax, ymin, ymax), cmap="Greys",
                   vmin=0, vmax=254, interpolation="nearest")
    fig.colorbar(im, ax=ax, fraction=0.03, pad=0.02, label="cost (costmap units)")
    colours = {}
    for i, (name, t) in enumerate(scenario.types.items()):
        colours[name] = t.color or _FALLBACK[i % len(_FALLBACK)]
    shown: set[str] = set()
    for o in scenario.obstacles:
        label = o.type if o.type not in shown else None
        shown.add(o.type)
        ax.add_patch(MplPolygon(np.asarray(o.vertices), closed=True, facecolor=colours[o.type], alpha=0.45,
                                edgecolor=colours[o.type], lw=0.8, label=label))
    styles = ["-", "--", ":", "-."]
    for k, (label, p) in enumerate(paths):
        p = np.asarray(p)
        if len(p):
            ax.plot(p[:, 0], p[:, 1], styles[k % len(styles)], lw=2, label=label)
    if trajectory is not None and len(trajectory):
        ax.plot(trajectory[:, 0], trajectory[:, 1], color="#e91e63", lw=1.5, label="driven")
    if contacts is not None and len(contacts):
        ax.plot(contacts[:, 0], contacts[:, 1], "x", color="#e91e63", ms=8, mew=2, label="measured")
    ax.plot(*scenario.start.xy, "o", color="#1565c0", ms=9, label="start")
    ax.plot(*scenario.goal.xy, "*", color="#c62828", ms=14, label="goal")
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or scenario.name)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=7, fontsize=8, frameon=False)  # never over the map
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    plt.close(fig)
    atomic_write(path_file, lambda fh: fh.write(buf.getvalue()))
