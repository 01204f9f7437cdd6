"""The OMPL benchmark log: the ompl_benchmark_statistics script shipped with the ompl wheel turns
it into a Planner Arena database, which reads back as the sweep's records."""

import dataclasses
import math
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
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
    rows = con.execute("SELECT plannerid, seed, solved, status, time_driven, regret, distance_driven, time, "
                       "plan_time, replans, measurements FROM runs").fetchall()
    assert len(rows) == len(records) == 2 * 2 * 3
    by = {(r.key.label if r.key.baseline == "learning" else f"{r.key.label}[{r.key.baseline}]", r.key.seed): r
          for r in records}
    oracle = {(r.key.label, r.key.seed): r.time_driven_s for r in records if r.key.baseline == "oracle"}
    failed = 0
    for pid, seed, solved, status, driven, regret, distance, t, plan, replans, measurements in rows:
        r = by[(planners[pid], seed)]
        assert bool(solved) == r.success
        assert t == pytest.approx(r.time_s, rel=1e-12) and plan == pytest.approx(r.time_s, rel=1e-12)
        assert (replans, measurements) == (r.replans, r.measurements)
        if r.success:
            assert driven == pytest.approx(r.time_driven_s) and status == 6
            assert distance == pytest.approx(r.length_m, rel=1e-12)
            assert regret == pytest.approx(r.time_driven_s / oracle[(r.key.label, seed)], rel=1e-12)
        else:  # boxed_in is walled off for a perception-only planner
            failed += 1
            assert r.key.baseline == "obstacle-layer" and status == OMPL_STATUS["no_path"] and regret is None
            # it never arrived: no time or distance to the goal (the record has 0.0 driven), not 0.0
            assert r.time_driven_s == 0.0 and driven is None and distance is None
            assert t is not None and t > 0  # the planning time it spent, as OMPL keeps a failed run's
    assert failed == 4
    assert any(math.isclose(r, 1.0) for (r,) in con.execute("SELECT regret FROM runs WHERE regret IS NOT NULL"))
    # no column means something else in mission mode: a query's solution columns are not there
    columns = {c[1] for c in con.execute("PRAGMA table_info(runs)")}
    assert {"time_driven", "distance_driven", "regret", "replan_time_median", "replan_time_max"} <= columns
    assert not columns & {"path_cost", "solution_length", "setup_time", "memory"}
    # Planner Arena's views still rank by solved, then time
    best = {planners[p]: s for p, s in con.execute("SELECT plannerid, avg_solved FROM bestPlannerConfigs")}
    assert best["astar[obstacle-layer]"] == 0.0 and best["astar"] == 1.0
    # the Progress tab: each learning run's belief error and spread over simulated time
    progress = con.execute("SELECT runs.plannerid, runs.seed, progress.time, belief_error, belief_std FROM progress "
                           "INNER JOIN runs ON progress.runid = runs.id ORDER BY runs.id, progress.time").fetchall()
    curves = {}
    for pid, seed, t, err, std in progress:
        curves.setdefault((planners[pid], seed), []).append((t, err, std))
    assert set(curves) == {(p, seed) for p in ("astar", "w2") for seed in (0, 1)}  # baselines have none
    for (name, seed), curve in curves.items():
        r = by[(name, seed)]
        history, truth = r.details["belief_history"], r.details["true_costs"]
        times = sorted({p[0] for h in history.values() for p in h})
        assert [t for t, _, _ in curve] == pytest.approx(times, rel=1e-12) and times[0] == 0.0
        for t, err, std in curve:
            now = {n: [p for p in h if p[0] <= t][-1] for n, h in history.items()}
            assert err == pytest.approx(np.mean([abs(now[n][1] - truth[n]) for n in now]), rel=1e-12)
            assert std == pytest.approx(np.mean([now[n][2] for n in now]), rel=1e-12)


def test_a_failed_query_run_has_no_length_or_cost_whatever_its_record_holds(tmp_path):
    records = [r for r in _sweep(tmp_path, "query") if r.key.scenario == "boxed_in"]
    broken = [dataclasses.replace(r, status="no_path", outcome="no_path", success=False, length_m=0.0, cost=0.0)
              if r.key.seed == 0 else r for r in records]
    _, con = _arena(tmp_path, broken)
    rows = con.execute("SELECT seed, solved, status, time, solution_length, path_cost FROM runs").fetchall()
    assert len(rows) == len(records)
    for seed, solved, status, t, length, cost in rows:
        if seed == 0:
            assert not solved and status == OMPL_STATUS["no_path"] and length is None and cost is None
        else:
            assert solved and length > 0 and cost > 0
        assert t is not None
    assert {c[1] for c in con.execute("PRAGMA table_info(runs)")}.isdisjoint({"time_driven", "regret"})


def test_both_modes_in_one_database_keep_their_columns_apart(tmp_path):
    records = _sweep(tmp_path / "q", "query") + _sweep(tmp_path / "m", "mission")
    _, con = _arena(tmp_path, records)
    rows = con.execute("SELECT experiments.name, path_cost, solution_length, time_driven, distance_driven, time "
                       "FROM runs INNER JOIN experiments ON runs.experimentid = experiments.id").fetchall()
    assert len(rows) == len(records)
    for exp, cost, length, driven, distance, t in rows:
        assert t is not None
        if exp.endswith("-query"):
            assert cost is not None and length is not None and driven is None and distance is None
        else:
            assert cost is None and length is None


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
