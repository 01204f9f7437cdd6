"""The result store: a row per run, read back as written; resume skips finished keys; a sweep
killed midway (SIGKILL) and run again loses nothing and runs nothing twice."""

import json
import math
import os
import signal
import sqlite3
import subprocess
import time

import pytest

import vegplan
from bench_helpers import ROOT, bench_cmd, run_cmd
from vegplan.bench import BenchRequest, ResultStore, RunRecord, RunTask, parse_planners, run_sweep
from vegplan.bench.request import RunKey


def _rec(seed=0, **kw):
    key = RunKey("field", "astar", "astar", "{}", "query", seed)
    base = dict(status="ok", outcome="exact", success=True, time_s=0.01, expansions=10, length_m=3.5, cost=4.25,
                host="h", pid=1, finished_at="t", details={"path": [[0.0, 1.0], [2.0, 3.0]]})
    base.update(kw)
    return RunRecord(key, **base)


def test_records_read_back_as_written(tmp_path):
    a = _rec(0)
    b = _rec(1, status="crashed", outcome="crashed", success=False, cost=math.nan, length_m=math.nan,
             error="ValueError: x", details={})
    with ResultStore(tmp_path) as st:
        assert st.add(a) and st.add(b) and len(st) == 2
        assert not st.add(_rec(0, cost=99.0))  # a key is never written twice
        assert st.finished() == {a.key.id, b.key.id}
    with ResultStore(tmp_path) as st:  # reopened: the rows are on disk
        got = {r.key: r for r in st.records()}
    assert got[a.key] == a
    assert got[b.key].error == "ValueError: x" and math.isnan(got[b.key].cost) and not got[b.key].success
    row = sqlite3.connect(tmp_path / "results.sqlite").execute(
        "SELECT scenario, label, seed, status, cost FROM runs WHERE seed = 1").fetchone()
    assert row == ("field", "astar", 1, "crashed", None)  # plain SQL sees plain columns


def test_forget_removes_only_the_given_statuses(tmp_path):
    with ResultStore(tmp_path) as st:
        st.add(_rec(0))
        st.add(_rec(1, status="timeout", success=False))
        assert st.forget(["crashed", "timeout"]) == 1
        assert [r.key.seed for r in st.records()] == [0]


def test_resume_runs_only_the_missing_keys(tmp_path):
    s = vegplan.load_scenario("boxed_in")
    tasks = [RunTask(k, s) for k in BenchRequest((s.name,), parse_planners("astar"), seeds=4).expand()]
    with ResultStore(tmp_path) as st:
        first = run_sweep(tasks[:2], st)
        seen = []
        second = run_sweep(tasks, st, on_record=seen.append)
        assert (first.executed, second.skipped, second.executed) == (2, 2, 2)
        assert sorted(r.key.seed for r in seen) == [2, 3]
        assert run_sweep(tasks, st).executed == 0


def _rows(db):
    if not db.exists():
        return {}
    con = sqlite3.connect(db)
    try:
        return {r[0]: r[1:] for r in con.execute(
            "SELECT key, status, cost, expansions, length_m, pid, finished_at FROM runs")}
    except sqlite3.OperationalError:  # not created yet
        return {}
    finally:
        con.close()


SWEEP = ["field", "boxed_in", "--planners", "astar,dstar_lite", "--seeds", "40", "--jobs", "1", "-q", "--no-plot"]


def test_a_sweep_killed_midway_resumes_with_nothing_lost_and_nothing_run_twice(tmp_path):
    out = tmp_path / "killed"
    db = out / "results.sqlite"
    total = 2 * 2 * 40  # enough runs that the first batches are written before the sweep ends
    proc = subprocess.Popen(bench_cmd("bench", *SWEEP, "--out", str(out)), cwd=ROOT, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while len(_rows(db)) < 4 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # the run child it may have left
        except ProcessLookupError:
            pass
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read() if proc.stderr else ""
    before = _rows(db)
    assert 4 <= len(before) < total  # killed midway

    resumed = run_cmd("bench", *SWEEP, "--out", str(out), "--json")
    assert resumed.returncode == 0, resumed.stderr
    info = json.loads(resumed.stdout)["sweep"]
    after = _rows(db)
    assert len(after) == total
    assert info["skipped"] == len(before) and info["executed"] == total - len(before)  # nothing run twice
    assert {k: after[k] for k in before} == before  # nothing lost, nothing rewritten

    reference = run_cmd("bench", *SWEEP, "--out", str(tmp_path / "whole"))
    assert reference.returncode == 0, reference.stderr
    ref = _rows(tmp_path / "whole" / "results.sqlite")
    assert set(ref) == set(after)
    for k in ref:  # the same outcomes as an uninterrupted sweep (grid planners are deterministic)
        assert after[k][0] == ref[k][0] and after[k][1:4] == pytest.approx(ref[k][1:4], rel=1e-12), k
