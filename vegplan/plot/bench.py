"""Pictures of benchmark sweeps (matplotlib, headless, PNG files written atomically).

- :func:`plot_boxes`: box plots per planner of planning time, states expanded and path cost;
- :func:`plot_paths`: the path of every planner over one costmap (the seed paper's Figure 5);
  in mission mode the driven trajectories;
- :func:`plot_regret`: mission regret (time driven / the oracle's) per planner and baseline;
- :func:`plot_beliefs`: each obstacle type's belief over the learning missions (mean +- sigma)
  against its true cost;
- :func:`plot_sweep`: whichever of these a sweep's records allow, into a folder.

An edge module, as :mod:`vegplan.plot.mission`: nothing in the core imports it.
"""

from __future__ import annotations

import logging
import math
import os
from collections import defaultdict
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from ..bench.report import regrets
from ..bench.run import RunRecord
from ..scenario import Scenario
from .mission import save_png

__all__ = ["plot_boxes", "plot_paths", "plot_regret", "plot_beliefs", "plot_sweep", "plot_campaign"]

log = logging.getLogger(__name__)


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: str | os.PathLike[str]) -> None:
    save_png(fig, path)


def _name(r: RunRecord) -> str:
    k = r.key
    return k.label if k.mode == "query" or k.baseline == "learning" else f"{k.label}\n[{k.baseline}]"


def _boxes(ax: Any, groups: Mapping[str, Sequence[float]], ylabel: str, log_scale: bool = False) -> None:
    names = list(groups)
    data = [[v for v in groups[n] if math.isfinite(v)] for n in names]
    pos = [i + 1 for i, d in enumerate(data) if d]
    if pos:
        ax.boxplot([d for d in data if d], positions=pos, widths=0.6, showmeans=True)
    for i, d in enumerate(data):
        if not d:  # say so rather than leave a gap: e.g. a baseline that never reached the goal
            ax.text(i + 1, 0.5, "no value", transform=ax.get_xaxis_transform(), ha="center", va="center",
                    fontsize=8, color="#888", rotation=90)
    ax.set_xticks(range(1, len(names) + 1), names, fontsize=8)
    ax.set_xlim(0.4, len(names) + 0.6)
    ax.set_ylabel(ylabel)
    if log_scale and any(v > 0 for d in data for v in d):
        ax.set_yscale("log")
    ax.grid(axis="y", alpha=0.3)


def plot_boxes(path: str | os.PathLike[str], records: Iterable[RunRecord], title: str = "") -> None:
    """Box plots per planner (and baseline, in mission mode) of planning time (ms), states
    expanded and path cost (query) or time driven (mission), over the runs that planned."""
    plt = _plt()
    recs = [r for r in records if r.status not in ("crashed", "timeout")]
    mission = any(r.key.mode == "mission" for r in recs)
    groups: dict[str, dict[str, list[float]]] = {"t": defaultdict(list), "e": defaultdict(list),
                                                  "c": defaultdict(list)}
    for r in recs:
        n = _name(r)
        groups["t"][n].append(r.time_s * 1e3)
        groups["e"][n].append(float(r.expansions))
        groups["c"][n].append(r.cost if r.success else math.nan)
    names = list(dict.fromkeys(_name(r) for r in recs))
    if len(names) <= 3:
        fig, axes = plt.subplots(1, 3, figsize=(11.0, 4.2), dpi=110)
    else:  # one panel per row, wide enough for every planner
        fig, axes = plt.subplots(3, 1, figsize=(max(7.0, 1.0 * len(names)), 10.0), dpi=110)
    for ax, (g, label, lg) in zip(axes, (("t", "planning time (ms)", True), ("e", "states expanded", True),
                                         ("c", "time driven (s)" if mission else "path cost (s at 1 m/s)", False))):
        _boxes(ax, {n: groups[g][n] for n in names}, label, lg)
    fig.suptitle(title or ("missions" if mission else "queries") + f": {len(recs)} runs")
    fig.tight_layout()
    _save(fig, path)


def plot_paths(path: str | os.PathLike[str], scenario: Scenario, records: Iterable[RunRecord], *, seed: int = 0,
               pair: int = 0, title: str = "") -> None:
    """The path of every planner over one costmap: query runs with ``seed`` and ``pair`` over
    the costmap they planned on (priors drawn with ``seed``), or the trajectories driven in the
    mission runs with ``seed`` over the costmap of the priors (the seed paper's Figure 5)."""
    from ..beliefs import InstanceCosts
    from ..costmap import costmap_for
    from .mission import plot_plan

    recs = [r for r in records if r.key.scenario == scenario.name and r.key.seed == seed
            and (r.key.mode == "mission" or r.key.pair == pair)]
    paths: list[tuple[str, np.ndarray]] = []
    for r in recs:
        pts = r.details.get("path") or r.details.get("trajectory") or []
        if len(pts):
            paths.append((_name(r).replace("\n", " "), np.asarray(pts, dtype=float)))
    state = InstanceCosts.draw(scenario.prior_beliefs(), scenario.obstacle_types(), np.random.default_rng(seed))
    cm = costmap_for(scenario, state)
    if recs and recs[0].key.mode == "query" and pair:
        import dataclasses

        from ..types import Pose

        d = recs[0].details
        scenario = dataclasses.replace(scenario, start=Pose(*d["start"]), goal=Pose(*d["goal"]))
    plot_plan(path, scenario, cm.field, paths, title=title or f"{scenario.name}, seed {seed}: every planner's path")


def plot_regret(path: str | os.PathLike[str], records: Iterable[RunRecord], title: str = "") -> None:
    """Box plot of mission regret (time driven / the oracle's on the same world) per planner and
    baseline, over the missions that reached the goal."""
    plt = _plt()
    recs = [r for r in records if r.key.mode == "mission"]
    reg = regrets(recs)
    groups: dict[str, list[float]] = defaultdict(list)
    for r in recs:
        groups[_name(r)].append(reg.get(r.key.id, math.nan))
    fig, ax = plt.subplots(figsize=(max(6.0, 1.2 * len(groups)), 4.2), dpi=110)
    _boxes(ax, groups, "regret (time driven / oracle's)")
    ax.axhline(1.0, color="#888", lw=1, ls="--")
    ax.set_title(title or "mission regret per planner and baseline")
    fig.tight_layout()
    _save(fig, path)


def plot_beliefs(path: str | os.PathLike[str], records: Iterable[RunRecord], scenario: str | None = None,
                 title: str = "") -> None:
    """Each obstacle type's belief (mean +- sigma, costmap units) over simulated time in the
    learning missions of ``scenario`` (default: the first), one panel per type, coloured by
    planner, against the type's true mean cost (dashed)."""
    plt = _plt()
    recs = [r for r in records if r.key.mode == "mission" and r.key.baseline.partition(":")[0] == "learning"
            and r.details.get("belief_history")]
    if scenario is None and recs:
        scenario = recs[0].key.scenario
    recs = [r for r in recs if r.key.scenario == scenario]
    types = list(dict.fromkeys(t for r in recs for t in r.details["belief_history"]))
    labels = list(dict.fromkeys(r.key.label for r in recs))
    colours = {lab: f"C{i % 10}" for i, lab in enumerate(labels)}
    n = max(1, len(types))
    ncol = min(n, 3)
    nrow = int(math.ceil(n / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.3 * nrow), dpi=110, squeeze=False)
    for ax, t in zip(axes.flat, types):
        shown: set[str] = set()
        for r in recs:
            h = np.asarray(r.details["belief_history"].get(t, []), dtype=float).reshape(-1, 3)
            if not len(h):
                continue
            end = r.time_driven_s if math.isfinite(r.time_driven_s) else h[-1, 0]
            ts = np.append(h[:, 0], max(end, h[-1, 0]))  # the belief holds until the mission ends
            mu, sd = np.append(h[:, 1], h[-1, 1]), np.append(h[:, 2], h[-1, 2])
            c = colours[r.key.label]
            ax.step(ts, mu, where="post", color=c, lw=1.2, label=None if r.key.label in shown else r.key.label)
            ax.fill_between(ts, mu - sd, mu + sd, step="post", color=c, alpha=0.12, lw=0)
            shown.add(r.key.label)
        true = next((r.details.get("true_costs", {}).get(t) for r in recs if t in r.details.get("true_costs", {})),
                    None)
        if true is not None:
            ax.axhline(true, color="k", ls="--", lw=1, label="true")
        ax.set_title(t)
        ax.set_xlabel("t (s, simulated)")
        ax.set_ylabel("cost (costmap units)")
        ax.set_ylim(-5, 260)
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(types):]:
        ax.set_visible(False)
    fig.suptitle(title or f"{scenario}: beliefs over the learning missions (mean +- sigma), {len(recs)} missions")
    fig.tight_layout()
    _save(fig, path)


def plot_sweep(folder: str | os.PathLike[str], records: Iterable[RunRecord],
               scenarios: Mapping[str, Scenario]) -> list[Path]:
    """Every picture the records allow, into ``folder``; returns the files written.

    ``boxes-<mode>.png``; ``paths-<scenario>.png`` per scenario (seed 0, the first pair);
    mission mode: ``regret.png`` and ``beliefs-<scenario>.png``.
    """
    recs = list(records)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out: list[Path] = []
    for mode in ("query", "mission"):
        rs = [r for r in recs if r.key.mode == mode]
        if not rs:
            continue
        p = folder / f"boxes-{mode}.png"
        plot_boxes(p, rs)
        out.append(p)
        for name, sc in scenarios.items():
            mine = [r for r in rs if r.key.scenario == name]
            if not mine:
                continue
            seed = min(r.key.seed for r in mine)
            pair = min(r.key.pair for r in mine if r.key.seed == seed)
            p = folder / f"paths-{name}{'' if mode == 'query' else '-mission'}.png"
            plot_paths(p, sc, mine, seed=seed, pair=pair)
            out.append(p)
        if mode == "mission":
            p = folder / "regret.png"
            plot_regret(p, rs)
            out.append(p)
            for name in scenarios:
                if any(r.key.scenario == name and r.key.baseline.partition(":")[0] == "learning" for r in rs):
                    p = folder / f"beliefs-{name}.png"
                    plot_beliefs(p, rs, name)
                    out.append(p)
    return out


def plot_campaign(path: str | os.PathLike[str], rows: Sequence[Mapping[str, Any]], title: str | None = None) -> None:
    """Regret (time driven / the oracle's) against mission number, per learner: the median over
    the campaigns as a line, the range as a band (``vegplan bench --mode campaign``)."""
    import math

    plt = _plt()
    learners = list(dict.fromkeys(r["learner"] for r in rows))
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=110)
    for learner in learners:
        ks = sorted({r["mission"] for r in rows if r["learner"] == learner})
        med, lo, hi = [], [], []
        for k in ks:
            reg = [r["regret"] for r in rows if r["learner"] == learner and r["mission"] == k
                   and not math.isnan(r["regret"]) and math.isfinite(r["regret"])]
            reg = reg or [math.nan]
            med.append(sorted(reg)[len(reg) // 2] if len(reg) % 2 else sum(sorted(reg)[len(reg) // 2 - 1:
                                                                                        len(reg) // 2 + 1]) / 2)
            lo.append(min(reg))
            hi.append(max(reg))
        line, = ax.plot(ks, med, marker="o", label=learner)
        ax.fill_between(ks, lo, hi, alpha=0.15, color=line.get_color())
    ax.axhline(1.0, color="0.5", lw=0.8, ls="--")
    ax.set_xlabel("mission of the campaign")
    ax.set_ylabel("regret (time driven / oracle's)")
    ax.set_xticks(sorted({r["mission"] for r in rows}))
    ax.set_title(title or "campaign regret per learner (median, range)")
    ax.legend()
    fig.tight_layout()
    _save(fig, path)
