"""Campaigns: a sequence of missions on the fields of one site, the beliefs carried from each
mission to the next (``vegplan bench --mode campaign``).

The scenarios of a campaign are one site's fields in order (``vegplan generate DIR --site S
--count N`` writes such fields: same obstacle types, true costs and priors, new layouts). For
each learner and seed, the missions run one after the other, each starting from the beliefs the
previous one learned; the oracle runs each mission on its own (it needs no beliefs). Regret is the
mission's time driven / the oracle's on the same world (same scenario and seed), reported by
mission index.

Outputs in ``--out DIR``: ``campaign.csv`` (one row per mission), ``campaign.json`` (the rows and
the summary by learner and mission index) and ``campaign-regret.png`` (regret against mission
number per learner). A campaign is not resumable: run it again to run it again.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import statistics
from pathlib import Path
from typing import Any, Mapping, Sequence

from .._io import atomic_write
from .._json import strict_json
from .report import write_csv
from .request import PlannerEntry

__all__ = ["run_campaign", "summarize_campaign", "write_campaign", "InlineExecutor", "CAMPAIGN_COLUMNS"]

CAMPAIGN_COLUMNS = ("learner", "planner", "seed", "mission", "scenario", "reached", "time_driven_s", "oracle_s",
                    "regret", "measurements", "bounds")


def _mission(args: tuple[Any, ...]) -> dict[str, Any]:
    from ..mission import MissionConfig, run_mission

    scenario, planner, options, sim, baseline, learner, learner_options, seed, beliefs, limit, meter = args
    r = run_mission(MissionConfig(scenario, planner=planner, planner_options=options, simulator=sim,
                                  baseline=baseline, learner=learner, learner_options=learner_options, seed=seed,
                                  beliefs=beliefs, time_limit_s=limit, meter=meter))
    return {"reached": r.reached, "time_driven_s": r.time_driven_s, "measurements": len(r.measurements),
            "bounds": len(r.bounds), "beliefs": r.beliefs}


def _chain(args: tuple[Any, ...]) -> list[dict[str, Any]]:
    scenarios, planner, options, sim, learner, learner_options, seed, limit, meter = args
    beliefs = None
    out = []
    for sc in scenarios:
        r = _mission((sc, planner, options, sim, "learning", learner, learner_options, seed, beliefs, limit, meter))
        beliefs = r.pop("beliefs")
        out.append(r)
    return out


def run_campaign(scenarios: Sequence[Any], learners: Sequence[str], *, seeds: int = 1,
                 planner: PlannerEntry | None = None, simulator: str = "kinematic", time_limit_s: float = 600.0,
                 executor: cf.Executor | None = None,
                 learner_options: Mapping[str, Mapping[str, Any]] | None = None,
                 meter: str = "proprioception") -> list[dict[str, Any]]:
    """Run every learner's campaign over ``scenarios`` (in order) for seeds ``0 .. seeds - 1``.

    Parameters
    ----------
    scenarios : sequence of Scenario
        One site's fields, in mission order.
    learners : sequence of str
        Registered learners.
    seeds : int
        Campaigns per learner (the seed of every mission of a campaign).
    planner : PlannerEntry, optional
        Default ``dstar_lite``.
    simulator : str
    time_limit_s : float
        Simulated seconds per mission.
    executor : concurrent.futures.Executor, optional
        Runs the chains and the oracle missions in parallel (default: in this process).
    learner_options : mapping of str to mapping, optional
        Options of each learner, by name.
    meter : str
        The learners' meter (:class:`~vegplan.mission.MissionConfig`'s ``meter``): ``proprioception``,
        or ``perfect`` for the perfect-instant-meter upper bound.

    Returns
    -------
    list of dict
        One row per (learner, seed, mission) with :data:`CAMPAIGN_COLUMNS`.
    """
    entry = planner or PlannerEntry("dstar_lite", "dstar_lite")
    opts = entry.option_dict
    scs = list(scenarios)
    lopts = dict(learner_options or {})
    no_options: dict[str, Any] = {}
    oracle_jobs = [(sc, entry.planner, opts, simulator, "oracle", "paper", no_options, seed, None, time_limit_s,
                    "proprioception") for seed in range(seeds) for sc in scs]
    chain_jobs = [(scs, entry.planner, opts, simulator, learner, dict(lopts.get(learner, {})), seed, time_limit_s,
                   meter) for learner in learners for seed in range(seeds)]
    run = executor.map if executor is not None else map
    oracle = list(run(_mission, oracle_jobs))
    chains = list(run(_chain, chain_jobs))
    rows = []
    for c, (_, _, _, _, learner, _, seed, _, _) in enumerate(chain_jobs):
        for k, r in enumerate(chains[c]):
            o = oracle[seed * len(scs) + k]
            regret = (r["time_driven_s"] / o["time_driven_s"] if r["reached"] else math.inf) if o["reached"] \
                else math.nan
            rows.append({"learner": learner, "planner": entry.label, "seed": seed, "mission": k + 1,
                         "scenario": scs[k].name, "reached": r["reached"], "time_driven_s": r["time_driven_s"],
                         "oracle_s": o["time_driven_s"], "regret": regret, "measurements": r["measurements"],
                         "bounds": r["bounds"]})
    return rows


def write_campaign(out: Path, rows: Sequence[Mapping[str, Any]], summary: Sequence[Mapping[str, Any]],
                   meta: Mapping[str, Any]) -> tuple[Path, Path]:
    """Write ``campaign.csv`` (the rows) and ``campaign.json`` (``meta``, the summary and the rows)
    into the folder ``out``, atomically; infinite regrets (goal not reached) are ``null`` in JSON."""
    write_csv(out / "campaign.csv", [dict(r) for r in rows])
    data = strict_json({**meta, "summary": list(summary), "rows": list(rows)}, indent=2)  # in the object, not the text
    atomic_write(out / "campaign.json", lambda fh: fh.write(data.encode()))
    return out / "campaign.csv", out / "campaign.json"


def summarize_campaign(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Median and worst regret, and mean measurements, per learner and mission index."""
    out = []
    keys = sorted({(r["learner"], r["mission"]) for r in rows}, key=lambda k: (k[0], k[1]))
    for learner, k in keys:
        rs = [r for r in rows if r["learner"] == learner and r["mission"] == k]
        reg = [r["regret"] for r in rs if not math.isnan(r["regret"])]
        out.append({"learner": learner, "mission": k, "campaigns": len(rs),
                    "median_regret": statistics.median(reg) if reg else math.nan,
                    "worst_regret": max(reg) if reg else math.nan,
                    "measurements": sum(r["measurements"] for r in rs) / len(rs),
                    "bounds": sum(r["bounds"] for r in rs) / len(rs)})
    return out


class InlineExecutor(cf.Executor):
    """An executor that runs in this process (one job)."""

    def map(self, fn: Any, *iterables: Any, timeout: float | None = None, chunksize: int = 1) -> Any:
        return map(fn, *iterables)
