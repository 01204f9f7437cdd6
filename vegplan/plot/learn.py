"""The picture of what was learnt from bags (``vegplan learn --plot``): matplotlib, headless; an
edge module, imported only when a picture is asked for."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from .mission import _draw_costmap, _draw_map_learning, _start_goal_axes, belief_panel, save_png

__all__ = ["plot_learning"]


def plot_learning(path_file: str | os.PathLike[str], learning: Any, title: str = "") -> None:
    """Save a PNG of a :class:`vegplan.bridges.bag.BagLearning`: the costmap of the learnt belief
    means, the obstacles by type, the driven path coloured by the measured slowdown
    (``1 - achieved / commanded`` where the command is at least 0.1 m/s forward), each measurement
    marked at the obstacle it measured, the resistance cells and instances learnt apart where the
    map was found wrong (as :func:`vegplan.plot.mission.plot_mission` draws them), and a panel per type with its belief (mean +- sigma,
    costmap units) over the campaign's time.

    Parameters
    ----------
    path_file : path
        Output file (written atomically).
    learning : BagLearning
    title : str
        The figure's title (default the scenario's name and the learner).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize

    from ..costmap import costmap_for

    scenario = learning.scenario
    costs = [learning.beliefs[t].mean if t in learning.beliefs else 0.0 for t in scenario.obstacle_types()]
    field = costmap_for(scenario, np.asarray(costs, dtype=float)).field
    types = [t for t in scenario.types if t in learning.history]
    fig = plt.figure(figsize=(14, max(7.0, 2.2 * max(1, len(types)) + 1.0)), dpi=100, layout="constrained")
    grid = fig.add_gridspec(max(1, len(types)), 2, width_ratios=[2.6, 1])
    ax = fig.add_subplot(grid[:, 0])
    colours = _draw_costmap(fig, ax, scenario, field, "learnt cost, belief mean (costmap units)", alpha=0.35)
    tr = learning.trajectory()
    if len(tr) > 1:
        cmd, ach = tr[:, 4], tr[:, 5]
        slow = np.where(cmd >= 0.1, np.clip(1.0 - ach / np.where(cmd >= 0.1, cmd, 1.0), 0.0, 1.0), np.nan)
        jump = np.hypot(*np.diff(tr[:, 1:3], axis=0).T) < 1.0  # no segment across a gap
        seg = np.stack([tr[:-1, 1:3], tr[1:, 1:3]], axis=1)[jump]
        lc = LineCollection(list(seg), cmap="viridis", norm=Normalize(0.0, 1.0), lw=3.0)
        lc.set_array(slow[1:][jump])
        ax.add_collection(lc)
        fig.colorbar(lc, ax=ax, fraction=0.03, pad=0.01, label="measured slowdown (1 - achieved / commanded)")
    if learning.measurements:
        cent = {m.obstacle: np.asarray(scenario.obstacles[m.obstacle].vertices, dtype=float).mean(axis=0)
                for m in learning.measurements}
        pts = np.array(list(cent.values()))
        ax.plot(pts[:, 0], pts[:, 1], "x", color="#e91e63", ms=9, mew=2.2, label="measured")
    _draw_map_learning(ax, scenario, learning)  # cells learnt where the map shows nothing, instances apart
    _start_goal_axes(ax, scenario, field)
    fig.suptitle(title or f"{scenario.name}: learnt with {learning.learner} from {len(learning.bags)} bag(s)",
                 fontsize=10, wrap=True)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.07), ncol=5, fontsize=8, frameon=False)
    t_end = max(float(tr[-1, 0]) if len(tr) else 0.0, 1.0)
    for k, name in enumerate(types):
        belief_panel(fig.add_subplot(grid[k, 1]), learning.history[name], t_end, colours[name],
                     f"{name}: {learning.measurements_of(name)} measurement(s)",
                     xlabel="campaign time (s)" if k == len(types) - 1 else None, legend=k == 0)
    save_png(fig, path_file)
