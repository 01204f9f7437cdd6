"""The OMPL benchmark log: the ompl_benchmark_statistics script shipped with the ompl wheel turns
it into a Planner Arena database, which reads back as the sweep's records."""

import math
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

import vegplan
from vegplan.bench import BenchRequest, ResultStore, RunTask, parse_planners, run_sweep
from vegplan.bench.ompl_log import OMPL_STATUS, write_ompl_logs


def _statistics_script() -> Path:
    p = Path(sys.executable).with_name("ompl_benchmark_statistics")
    if not p.exists():
        pytest.skip("ompl_benchmark_statistics is not installed (it comes with the ompl wheel)")
    return p


def _sweep(tmp_path, mode):
    scenarios = {n: vegplan.load_scenario(n) for n in ("boxed_in", "resistance_zone")}
    opts = ["w2.heuristic_weight=2"]
    if mode == "query":
        req = BenchRequest(tuple(scenarios), parse_planners("astar,w2=astar", opts), seeds=3)
    else:
        req = BenchRequest(("boxed_in",), parse_planners("astar,w2=astar", opts), "mission", seeds=2,
                           baselines=("learning", "obstacle-layer"))
    with ResultStore(tmp_path / "out") as st:
        run_sweep([RunTask(k, scenarios[k.scenario]) for k in req.expand()], st)
        return list(st.records())


def _arena(tmp_path, records):
    logs = write_ompl_logs(tmp_path / "logs", records, setup="a test sweep", time_limit_s=60)
    db = tmp_path / "arena.db"
    out = subprocess.run([str(_statistics_script()), *map(str, logs), "-d", str(db)], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    return logs, sqlite3.connect(db)


def test_query_logs_become_a_planner_arena_database(tmp_path):
    records = _sweep(tmp_path, "query")
    logs, con = _arena(tmp_path, records)
    assert sorted(p.name for p in logs) == ["boxed_in-query.log", "resistance_zone-query.log"]
    exps = dict(con.execute("SELECT id, name FROM experiments"))
    assert sorted(exps.values()) == ["boxed_in-query", "resistance_zone-query"]
    assert {r[0] for r in con.execute("SELECT setup FROM experiments")} == {"a test sweep\n"}
    planners = dict(con.execute("SELECT id, name FROM plannerConfigs"))
    assert sorted(set(planners.values())) == ["astar", "w2"]
    settings = {n: s for n, s in con.execute("SELECT name, settings FROM plannerConfigs")}
    assert "heuristic_weight = 2" in settings["w2"] and "planner = astar" in settings["w2"]
    rows = con.execute("SELECT experimentid, plannerid, time, solved, status, states_expanded, solution_length, "
                       "path_cost, seed FROM runs").fetchall()
    assert len(rows) == len(records) == 2 * 2 * 3
    want = {(r.key.scenario, r.key.label, r.key.seed): r for r in records}
    for exp, pid, t, solved, status, expanded, length, cost, seed in rows:
        r = want.pop((exps[exp].rsplit("-", 1)[0], planners[pid], seed))
        assert t == pytest.approx(r.time_s, rel=1e-12) and expanded == r.expansions
        assert bool(solved) == r.success and status == OMPL_STATUS["ok"]
        assert length == pytest.approx(r.length_m, rel=1e-12) and cost == pytest.approx(r.cost, rel=1e-12)
    assert not want
    # the views Planner Arena reads
    best = con.execute("SELECT plannerid, avg_solved FROM bestPlannerConfigs").fetchall()
    assert {planners[p] for p, _ in best} == {"astar", "w2"} and all(s == 1.0 for _, s in best)
    assert dict(con.execute("SELECT value, description FROM enums WHERE name = 'status'"))[6] == "Exact solution"


def test_mission_logs_carry_regret_and_failures(tmp_path):
    records = _sweep(tmp_path, "mission")
    _, con = _arena(tmp_path, records)
    planners = dict(con.execute("SELECT id, name FROM plannerConfigs"))
    assert sorted(planners.values()) == sorted(["astar", "astar[obstacle-layer]", "astar[oracle]", "w2",
                                                "w2[obstacle-layer]", "w2[oracle]"])
    rows = con.execute("SELECT plannerid, seed, solved, status, time_driven, regret FROM runs").fetchall()
    assert len(rows) == len(records) == 2 * 2 * 3
    by = {(r.key.label if r.key.baseline == "learning" else f"{r.key.label}[{r.key.baseline}]", r.key.seed): r
          for r in records}
    oracle = {(r.key.label, r.key.seed): r.time_driven_s for r in records if r.key.baseline == "oracle"}
    for pid, seed, solved, status, driven, regret in rows:
        r = by[(planners[pid], seed)]
        assert bool(solved) == r.success
        if r.success:
            assert driven == pytest.approx(r.time_driven_s) and status == 6
            assert regret == pytest.approx(r.time_driven_s / oracle[(r.key.label, seed)], rel=1e-12)
        else:  # boxed_in is walled off for a perception-only planner
            assert r.key.baseline == "obstacle-layer" and status == OMPL_STATUS["no_path"] and regret is None
    assert any(math.isclose(r, 1.0) for (r,) in con.execute("SELECT regret FROM runs WHERE regret IS NOT NULL"))


def _rrtstar_records(seeds=(1, 2)):
    """ompl_rrtstar query records as run.py makes them, with the planner's extras kept
    (``arena_details``), on boxed_in's own start and goal."""
    import json

    import numpy as np

    from vegplan.beliefs import InstanceCosts
    from vegplan.bench.ompl_log import arena_details
    from vegplan.bench.request import RunKey
    from vegplan.bench.run import RunRecord

    s = vegplan.load_scenario("boxed_in")
    out = []
    for seed in seeds:
        cm = vegplan.costmap_for(s, InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(),
                                                       np.random.default_rng(seed)))
        opts = {"iterations": 600, "seed": seed}
        p = vegplan.make_planner("ompl_rrtstar", **opts)
        try:
            r = p.plan(cm.field, s.start, s.goal)
        finally:
            p.close()
        key = RunKey("boxed_in", "rrt", "ompl_rrtstar", json.dumps({"iterations": 600}), "query", seed)
        out.append((RunRecord(key, "ok" if r.ok else "no_path", r.status.value, r.ok, time_s=r.time_s,
                              expansions=r.expansions, length_m=r.length if r.ok else math.nan,
                              cost=r.cost if r.ok else math.nan, wall_s=r.time_s,
                              details=arena_details(r)), r))
    return out


def test_rrtstar_progress_solve_time_and_memory_reach_planner_arena(tmp_path):
    rrt = _rrtstar_records()
    grid = [r for r in _sweep(tmp_path, "query") if r.key.scenario == "boxed_in" and r.key.label == "astar"]
    logs, con = _arena(tmp_path, [rec for rec, _ in rrt] + grid)
    planners = dict(con.execute("SELECT id, name FROM plannerConfigs"))
    runs = con.execute("SELECT id, plannerid, seed, time, setup_time, plan_time, memory, path_cost FROM runs").fetchall()
    by_seed = {res_seed: res for (rec, res), res_seed in zip(rrt, (1, 2))}
    seen = 0
    for rid, pid, seed, t, setup, plan, memory, cost in runs:
        if planners[pid] != "rrt":
            # a grid planner: its planning time, set-up and memory not reported
            assert setup is None and memory is None and t == plan
            continue
        seen += 1
        ex = by_seed[seed].extras
        # time is OMPL's solve alone; set-up apart; together the plan call
        assert t == pytest.approx(ex["solve_time_s"], rel=1e-12)
        assert setup == pytest.approx(ex["setup_time_s"], rel=1e-12)
        assert t + setup == pytest.approx(plan, rel=1e-9) and plan == pytest.approx(by_seed[seed].time_s)
        assert memory == pytest.approx(ex["memory_mb"]) and memory > 1.0
        # Planner Arena's progress query: best cost over time, as RRT* reported it
        prog = con.execute("SELECT time, best_cost, iterations FROM progress WHERE runid = ? ORDER BY time",
                           (rid,)).fetchall()
        want = [(a, c, it) for a, it, c in ex["progress"]]
        assert len(prog) == len(want) >= 2
        for (a, c, it), (wa, wc, wit) in zip(prog, want):
            assert a == pytest.approx(wa, rel=1e-12) and c == pytest.approx(wc, rel=1e-12) and it == wit
        costs = [c for _, c, _ in prog]
        assert costs == sorted(costs, reverse=True)  # the best cost only improves
    assert seen == 2
    # every planner has a progress curve (a grid planner: one sample at its planning time)
    curves = dict(con.execute("SELECT plannerConfigs.name, COUNT(*) FROM progress INNER JOIN runs ON "
                              "progress.runid = runs.id INNER JOIN plannerConfigs ON runs.plannerid = "
                              "plannerConfigs.id GROUP BY plannerConfigs.name"))
    assert set(curves) == {"rrt", "astar"} and curves["astar"] == 3
