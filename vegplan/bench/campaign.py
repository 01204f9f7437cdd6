"""Campaigns: a sequence of missions on the fields of one site, the beliefs carried from each
mission to the next (``vegplan bench --mode campaign``).

The scenarios of a campaign are one site's fields in order (``vegplan generate DIR --site S
--count N`` writes such fields: same obstacle types, true costs and priors, new layouts). For
each learner and seed, the missions run one after the other, each starting from the beliefs the
previous one learned; the oracle runs each mission on its own (it needs no beliefs). Regret is the
mission's time driven / the oracle's on the same world (same scenario and seed), reported by
mission index.

Each mission runs on its own in a worker process (:class:`~vegplan.bench.workers.WorkerPool`): a
mission that crashes, hangs or runs out of memory is a row with that ``status``, and the campaign
goes on. Each finished mission is recorded in ``--out DIR/campaign.sqlite`` as it ends
(:class:`CampaignStore`): a campaign interrupted or killed, run again, runs only the missions it
lacks.

Outputs in ``--out DIR``: ``campaign.csv`` (one row per mission), ``campaign.json`` (the rows and
the summary by learner and mission index) and ``campaign-regret.png`` (regret against mission
number per learner).
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import logging
import math
import statistics
from pathlib import Path
from typing import Any, Mapping, Sequence

from .._io import atomic_write
from .._json import strict_json
from .report import write_csv
from .request import PlannerEntry
from .workers import Job, Outcome, WorkerPool

__all__ = ["run_campaign", "summarize_campaign", "write_campaign", "InlineExecutor", "CampaignStore",
           "CAMPAIGN_COLUMNS", "CAMPAIGN_FILE"]

log = logging.getLogger(__name__)

CAMPAIGN_COLUMNS = ("learner", "planner", "seed", "mission", "scenario", "reached", "time_driven_s", "oracle_s",
                    "regret", "measurements", "bounds", "status", "error")

CAMPAIGN_FILE = "campaign.sqlite"


def _mission(args: tuple[Any, ...]) -> dict[str, Any]:
    """One mission's row values and learnt beliefs; an exception is a ``crashed`` mission."""
    from ..mission import MissionConfig, run_mission

    scenario, planner, options, sim, baseline, learner, learner_options, seed, beliefs, limit, meter = args
    try:
        r = run_mission(MissionConfig(scenario, planner=planner, planner_options=options, simulator=sim,
                                      baseline=baseline, learner=learner, learner_options=learner_options, seed=seed,
                                      beliefs=beliefs, time_limit_s=limit, meter=meter))
    except Exception as e:  # noqa: BLE001 - a crash is this mission's outcome, not the campaign's end
        log.debug("campaign mission on %s crashed", getattr(scenario, "name", "?"), exc_info=True)
        return _failed("crashed", f"{type(e).__name__}: {e}")
    return {"status": "ok", "error": "", "reached": r.reached, "time_driven_s": r.time_driven_s,
            "measurements": len(r.measurements), "bounds": len(r.bounds), "beliefs": r.beliefs}


def _failed(status: str, error: str) -> dict[str, Any]:
    return {"status": status, "error": error, "reached": False, "time_driven_s": math.nan, "measurements": 0,
            "bounds": 0, "beliefs": None}


def _chain(args: tuple[Any, ...]) -> list[dict[str, Any]]:
    """A learner's missions in a row (on an executor that is no worker pool), each from the beliefs
    of the last one that did not crash."""
    scenarios, planner, options, sim, learner, learner_options, seed, limit, meter = args
    beliefs = None
    out = []
    for sc in scenarios:
        r = _mission((sc, planner, options, sim, "learning", learner, learner_options, seed, beliefs, limit, meter))
        got = r.pop("beliefs")
        beliefs = beliefs if got is None else got
        out.append(r)
    return out


def _pooled_mission(args: tuple[Any, ...], scenario: Any) -> dict[str, Any]:
    """One mission in a pool's worker (the scenario sent once per worker)."""
    return _mission((scenario, *args[1:]))


class CampaignStore:
    """The finished missions of campaigns in ``folder/campaign.sqlite``: each mission's row and
    the beliefs it learnt, committed as it ends, so that a campaign killed midway (or a crash)
    keeps them, and the same campaign run again runs only the missions it lacks (a chain resumes
    from the beliefs of its last recorded mission).

    A mission's key names everything it depends on (the learner and its options, the seed, the
    scenarios up to it in order, the planner, simulator, meter and time limit).
    """

    def __init__(self, folder: str | Path) -> None:
        import sqlite3

        from .request import BenchError

        self.path = Path(folder) / CAMPAIGN_FILE
        if self.path.exists() and not self.path.is_file():
            raise BenchError(f"{self.path}: is not a file; the campaign store must be an SQLite file of that name")
        try:
            self._db = sqlite3.connect(self.path, timeout=30.0)
            tables = {r[0] for r in self._db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
            if tables - {"missions"}:
                raise BenchError(f"{self.path}: not a vegplan campaign store (it holds the tables "
                                 f"{', '.join(sorted(tables - {'missions'})[:5])}); move it away or give another --out")
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            self._db.execute("CREATE TABLE IF NOT EXISTS missions (key TEXT PRIMARY KEY, row TEXT NOT NULL, "
                             "beliefs TEXT)")
            self._db.commit()
            self._rows = {k: (json.loads(r), b) for k, r, b in self._db.execute("SELECT key, row, beliefs FROM missions")}
        except sqlite3.Error as e:
            self._db.close()
            raise BenchError(f"{self.path}: not a usable campaign store ({e}); move it away or give another "
                             "--out") from None
        except BaseException:
            self._db.close()
            raise

    def __enter__(self) -> "CampaignStore":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._db.close()

    def __len__(self) -> int:
        return len(self._rows)

    def get(self, key: str) -> dict[str, Any] | None:
        """A recorded mission's values (``beliefs`` a BeliefDB or None), or None."""
        got = self._rows.get(key)
        if got is None:
            return None
        from ..beliefs import BeliefDB

        row, beliefs = got
        return {**row, "beliefs": None if beliefs is None else BeliefDB.from_json(json.loads(beliefs), str(self.path))}

    def put(self, key: str, values: Mapping[str, Any]) -> None:
        """Record a mission's values (its ``beliefs``, a BeliefDB or None, as the belief file's JSON)."""
        import sqlite3

        from .request import BenchError

        row = {k: v for k, v in values.items() if k != "beliefs"}
        b = values.get("beliefs")
        beliefs = None if b is None else json.dumps(b.to_json())
        text = json.dumps(row)
        try:
            with self._db:
                self._db.execute("INSERT OR REPLACE INTO missions (key, row, beliefs) VALUES (?, ?, ?)",
                                 (key, text, beliefs))
        except sqlite3.Error as e:
            raise BenchError(f"{self.path}: cannot record a mission ({e}); the missions recorded so far are kept: "
                             "run the same command again to resume") from None
        self._rows[key] = (json.loads(text), beliefs)


def _key(*parts: Any) -> str:
    return json.dumps(parts, sort_keys=True, default=str)


def run_campaign(scenarios: Sequence[Any], learners: Sequence[str], *, seeds: int = 1,
                 planner: PlannerEntry | None = None, simulator: str = "kinematic", time_limit_s: float = 600.0,
                 executor: cf.Executor | WorkerPool | None = None,
                 learner_options: Mapping[str, Mapping[str, Any]] | None = None,
                 meter: str = "proprioception", store: CampaignStore | None = None,
                 wall_limit_s: float = 600.0) -> list[dict[str, Any]]:
    """Run every learner's campaign over ``scenarios`` (in order) for seeds ``0 .. seeds - 1``.

    A mission that crashes (an exception; on a worker pool also a worker that dies, runs out of
    memory or passes ``wall_limit_s``) is a row with that ``status`` and ``error``, not the end
    of the campaign; its learner's next mission starts from the beliefs of the last mission
    that did not crash.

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
    executor : WorkerPool or concurrent.futures.Executor, optional
        Runs the missions in parallel (default: in this process). A
        :class:`~vegplan.bench.workers.WorkerPool` runs each mission on its own, isolated (a
        chain's next mission sent once the last one ended); another executor runs each chain
        whole.
    learner_options : mapping of str to mapping, optional
        Options of each learner, by name.
    meter : str
        The learners' meter (:class:`~vegplan.mission.MissionConfig`'s ``meter``): ``proprioception``,
        or ``perfect`` for the perfect-instant-meter upper bound.
    store : CampaignStore, optional
        Where each finished mission is recorded as it ends; the missions it has are not run again.
    wall_limit_s : float
        Wall-clock seconds a mission may take on a worker pool before it is killed (``timeout``).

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
    common = (entry.planner, opts, simulator, time_limit_s)
    oracle_keys = [_key("oracle", seed, sc.name, *common) for seed in range(seeds) for sc in scs]
    chain_keys = [[_key("chain", c[4], c[5], c[6], [s.name for s in scs[:k + 1]], *common, meter)
                   for k in range(len(scs))] for c in chain_jobs]
    if isinstance(executor, WorkerPool):
        oracle, chains = _run_pooled(executor, oracle_jobs, chain_jobs, oracle_keys, chain_keys, store, wall_limit_s)
    else:
        oracle, chains = _run_mapped(executor, oracle_jobs, chain_jobs, oracle_keys, chain_keys, store)
    rows = []
    for c, (_, _, _, _, learner, _, seed, _, _) in enumerate(chain_jobs):
        for k, r in enumerate(chains[c]):
            o = oracle[seed * len(scs) + k]
            regret = (r["time_driven_s"] / o["time_driven_s"] if r["reached"] else math.inf) if o["reached"] \
                else math.nan
            if r["status"] != "ok":
                regret = math.nan  # a crash says nothing of the learner
            rows.append({"learner": learner, "planner": entry.label, "seed": seed, "mission": k + 1,
                         "scenario": scs[k].name, "reached": r["reached"], "time_driven_s": r["time_driven_s"],
                         "oracle_s": o["time_driven_s"], "regret": regret, "measurements": r["measurements"],
                         "bounds": r["bounds"], "status": r["status"],
                         "error": r["error"] or (f"oracle: {o['error']}" if o["status"] != "ok" else "")})
    return rows


def _run_mapped(executor: cf.Executor | None, oracle_jobs: list[tuple[Any, ...]], chain_jobs: list[tuple[Any, ...]],
                oracle_keys: list[str], chain_keys: list[list[str]], store: CampaignStore | None
                ) -> tuple[list[dict[str, Any]], list[list[dict[str, Any]]]]:
    """The missions in this process or on a ``concurrent.futures`` executor (chains whole); the
    missions the store has are taken from it, the others recorded as they come back."""
    run = executor.map if executor is not None else map
    if store is None:
        return list(run(_mission, oracle_jobs)), list(run(_chain, chain_jobs))
    oracle: list[dict[str, Any] | None] = [store.get(k) for k in oracle_keys]
    todo = [i for i, o in enumerate(oracle) if o is None]
    for i, r in zip(todo, run(_mission, [oracle_jobs[i] for i in todo])):
        store.put(oracle_keys[i], r)
        oracle[i] = r
    chains = []
    for c, job in enumerate(chain_jobs):  # resumed in this process, from the last recorded beliefs
        out: list[dict[str, Any]] = []
        beliefs = None
        for k, sc in enumerate(job[0]):
            got_r = store.get(chain_keys[c][k])
            if got_r is not None:
                r = got_r
            else:
                r = _mission((sc, *job[1:4], "learning", job[4], job[5], job[6], beliefs, job[7], job[8]))
                store.put(chain_keys[c][k], r)
            got = r.pop("beliefs")
            beliefs = beliefs if got is None else got
            out.append(r)
        chains.append(out)
    return [o for o in oracle if o is not None], chains


def _run_pooled(pool: WorkerPool, oracle_jobs: list[tuple[Any, ...]], chain_jobs: list[tuple[Any, ...]],
                oracle_keys: list[str], chain_keys: list[list[str]], store: CampaignStore | None,
                wall_limit_s: float) -> tuple[list[dict[str, Any]], list[list[dict[str, Any]]]]:
    """Every mission a job of the pool: a chain's next mission is ready when its last one ended."""
    oracle: list[dict[str, Any] | None] = [None] * len(oracle_jobs)
    chains: list[list[dict[str, Any]]] = [[] for _ in chain_jobs]
    beliefs: list[Any] = [None] * len(chain_jobs)
    ready: list[tuple[str, int, tuple[Any, ...]]] = []

    def recorded(key: str) -> dict[str, Any] | None:
        return None if store is None else store.get(key)

    def advance(c: int) -> None:
        """Take chain ``c``'s recorded missions, then make its next one ready."""
        job = chain_jobs[c]
        while len(chains[c]) < len(job[0]):
            k = len(chains[c])
            r = recorded(chain_keys[c][k])
            if r is None:
                ready.append(("chain", c, (job[0][k], *job[1:4], "learning", job[4], job[5], job[6], beliefs[c],
                                           job[7], job[8])))
                return
            take(c, r)

    def take(c: int, r: dict[str, Any]) -> None:
        got = r.pop("beliefs")
        beliefs[c] = beliefs[c] if got is None else got
        chains[c].append(r)

    for i, key in enumerate(oracle_keys):
        oracle[i] = recorded(key)
        if oracle[i] is None:
            ready.append(("oracle", i, oracle_jobs[i]))
    for c in range(len(chain_jobs)):
        advance(c)
    ready.reverse()  # popped from the end: the chains first (the longest to run), each continued at once

    def next_job() -> Job | None:
        if not ready:
            return None
        kind, i, args = ready.pop()
        sc = args[0]
        return Job((kind, i, (None, *args[1:])), wall_limit_s, sc.name, sc)

    def done(job: Job, out: Outcome) -> None:
        kind, i, _ = job.payload
        if out.kind == "interrupted":
            raise KeyboardInterrupt
        r = out.value if out.kind == "ok" else _failed("timeout" if out.kind == "timeout" else "crashed", out.error)
        if kind == "oracle":
            if store is not None:
                store.put(oracle_keys[i], r)
            oracle[i] = r
            return
        if store is not None:
            store.put(chain_keys[i][len(chains[i])], r)
        take(i, r)
        advance(i)

    pool.run(_pooled_job, next_job, done)
    return [o for o in oracle if o is not None], chains


def _pooled_job(payload: tuple[str, int, tuple[Any, ...]], scenario: Any) -> dict[str, Any]:
    return _pooled_mission(payload[2], scenario)


def write_campaign(out: Path, rows: Sequence[Mapping[str, Any]], summary: Sequence[Mapping[str, Any]],
                   meta: Mapping[str, Any]) -> tuple[Path, Path]:
    """Write ``campaign.csv`` (the rows) and ``campaign.json`` (``meta``, the summary and the rows)
    into the folder ``out``, atomically; infinite regrets (goal not reached) are ``null`` in JSON."""
    write_csv(out / "campaign.csv", [dict(r) for r in rows])
    data = strict_json({**meta, "summary": list(summary), "rows": list(rows)}, indent=2)  # in the object, not the text
    atomic_write(out / "campaign.json", lambda fh: fh.write(data.encode()))
    return out / "campaign.csv", out / "campaign.json"


def summarize_campaign(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Median and worst regret, mean measurements and the missions that crashed or timed out, per
    learner and mission index."""
    out = []
    keys = sorted({(r["learner"], r["mission"]) for r in rows}, key=lambda k: (k[0], k[1]))
    for learner, k in keys:
        rs = [r for r in rows if r["learner"] == learner and r["mission"] == k]
        reg = [r["regret"] for r in rs if not math.isnan(r["regret"])]
        out.append({"learner": learner, "mission": k, "campaigns": len(rs),
                    "crashed": sum(r.get("status", "ok") != "ok" for r in rs),
                    "median_regret": statistics.median(reg) if reg else math.nan,
                    "worst_regret": max(reg) if reg else math.nan,
                    "measurements": sum(r["measurements"] for r in rs) / len(rs),
                    "bounds": sum(r["bounds"] for r in rs) / len(rs)})
    return out


class InlineExecutor(cf.Executor):
    """An executor that runs in this process (one job)."""

    def map(self, fn: Any, *iterables: Any, timeout: float | None = None, chunksize: int = 1) -> Any:
        return map(fn, *iterables)
