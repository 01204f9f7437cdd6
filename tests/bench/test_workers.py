"""Long-lived workers: a run that segfaults, hangs, runs out of memory or raises is an outcome and its
worker is replaced; ``kill -9`` of the sweep (or of a campaign) at random moments, run again, loses
and repeats nothing; ``kill -9`` of a worker is that run's crash; a crash in a campaign keeps every
finished row."""

import contextlib
import csv
import json
import os
import random
import signal
import sqlite3
import subprocess
import textwrap
import time

import pytest

import vegplan
from bench_helpers import ROOT, bench_cmd, run_cmd
from plugin_dist import activate, make_dist
from vegplan.bench import checked_request, load_scenarios, parse_planners, run_bench
from vegplan.bench.workers import Job, WorkerPool, _rss_mb

BAD = textwrap.dedent('''
    import os, signal, time
    from vegplan import PlannerSpec, hookimpl
    from vegplan.plugins.astar.planner import AStarPlanner

    def segv():
        import faulthandler
        faulthandler.disable()  # pytest's would print the stack of this deliberate crash
        os.kill(os.getpid(), signal.SIGSEGV)

    class Segfault:
        name = "segfault"
        def plan(self, field, start, goal):
            segv()

    class Sleeper:
        name = "sleeper"
        def plan(self, field, start, goal):
            time.sleep(60)

    class Hog:
        name = "hog"
        def plan(self, field, start, goal):
            keep = []
            for _ in range(64):
                keep.append(bytearray(os.urandom(1)) * (32 << 20))  # touched: resident
                time.sleep(0.02)

    class Picky(AStarPlanner):
        """A* that segfaults on maps of more than 25 000 cells (the field, not boxed_in)."""
        name = "picky"
        def plan(self, field, start, goal):
            if field.costs.size > 25_000:
                segv()
            return super().plan(field, start, goal)

    @hookimpl
    def vegplan_planners():
        return [PlannerSpec(name=n, factory=__name__ + ":" + c, summary="misbehaves (tests)")
                for n, c in (("segfault", "Segfault"), ("sleeper", "Sleeper"), ("hog", "Hog"), ("picky", "Picky"))]
    ''')


@pytest.fixture
def bad_planners(tmp_path, monkeypatch):
    folder = tmp_path / "plugins"
    folder.mkdir()
    make_dist(folder, "vp-test-workers", "vp_test_workers", BAD)
    activate(monkeypatch, folder)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(folder), os.environ.get("PYTHONPATH", "")]))
    vegplan.get_registry.cache_clear()
    yield
    vegplan.get_registry.cache_clear()


def _square(x, shared):
    if x == "segv":
        import faulthandler

        faulthandler.disable()  # pytest's would print the stack of this deliberate crash
        os.kill(os.getpid(), signal.SIGSEGV)
    if x == "exit":
        os._exit(3)
    if x == "raise":
        raise ValueError("no")
    return x * x, shared, os.getpid()


def test_a_pool_gives_each_job_its_outcome_and_replaces_dead_workers():
    jobs = [Job(x, limit_s=30.0, shared_key="k", shared="S") for x in (1, "segv", 2, "exit", 3, "raise", 4)]
    got = {}
    pool = WorkerPool(2)
    pool.run(_square, lambda: jobs.pop(0) if jobs else None, lambda j, o: got.__setitem__(j.payload, o))
    assert {k: o.kind for k, o in got.items()} == {1: "ok", 2: "ok", 3: "ok", 4: "ok", "segv": "died",
                                                    "exit": "died", "raise": "raised"}
    assert [got[k].value[:2] for k in (1, 2, 3, 4)] == [(1, "S"), (4, "S"), (9, "S"), (16, "S")]
    assert "signal 11 (SIGSEGV)" in got["segv"].error and "status 3" in got["exit"].error
    assert got["raise"].error.startswith("ValueError: no")
    assert pool.replaced == 2
    assert len({o.value[2] for o in got.values() if o.kind == "ok"}) <= 4  # workers reused, not one per job
    assert got[1].value[2] != os.getpid()


def test_a_sweep_records_segfaults_hangs_and_memory_hogs_and_goes_on(bad_planners, tmp_path):
    scenarios = load_scenarios(["boxed_in"])
    req = checked_request(scenarios, parse_planners("astar,segfault,sleeper,hog"), seeds=2)
    limit = _rss_mb(os.getpid()) + 400  # a fork starts at this process's size; the hog grows 2 GB
    res = run_bench(req, tmp_path / "out", scenarios=scenarios, time_limit_s=2.0, memory_limit_mb=limit)
    by = {(r.key.planner, r.key.seed): r for r in res.records}
    assert res.complete and res.sweep.executed == 8 and res.sweep.failed == 6
    assert [by["astar", s].status for s in (0, 1)] == ["ok", "ok"]
    for s in (0, 1):
        assert by["segfault", s].status == "crashed" and "SIGSEGV" in by["segfault", s].error
        assert by["sleeper", s].status == "timeout" and "time limit of 2 s" in by["sleeper", s].error
        assert by["hog", s].status == "crashed" and "over the memory limit" in by["hog", s].error
        assert 1.9 <= by["sleeper", s].wall_s < 10


def _rows(db):
    with sqlite3.connect(db) as c:
        return {k: (s, t, n) for k, s, t, n in c.execute("SELECT key, status, time_driven_s, measurements FROM runs")}


MISSIONS = ["field", "boxed_in", "--mode", "mission", "--planners", "dstar_lite", "--seeds", "6", "-q", "--no-plot"]


def _kill_at(cmd, delay_s):
    proc = subprocess.Popen(cmd, cwd=ROOT, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    time.sleep(delay_s)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    time.sleep(0.2)  # the workers die with it (parent-death signal)
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


@pytest.mark.slow
def test_kill_9_of_a_mission_sweep_at_random_moments_then_resumed_loses_and_repeats_nothing(tmp_path):
    """(With one worker, tests/bench/test_store.py kills a query sweep.)"""
    jobs = "2"
    rng = random.Random(2)
    out = tmp_path / "killed"
    cmd = bench_cmd("bench", *MISSIONS, "--jobs", jobs, "--out", str(out))
    counts = []
    for _ in range(3):
        _kill_at(cmd, rng.uniform(1.0, 6.0))
        counts.append(len(_rows(out / "results.sqlite")) if (out / "results.sqlite").exists() else 0)
    resumed = run_cmd("bench", *MISSIONS, "--jobs", jobs, "--out", str(out), "--json")
    assert resumed.returncode == 0, resumed.stderr
    info = json.loads(resumed.stdout)["sweep"]
    assert info["skipped"] == counts[-1] and info["executed"] == info["total"] - counts[-1], (counts, info)
    assert counts == sorted(counts)  # nothing recorded was lost by a later kill
    whole = run_cmd("bench", *MISSIONS, "--jobs", jobs, "--out", str(tmp_path / "whole"))
    assert whole.returncode == 0, whole.stderr
    assert _rows(out / "results.sqlite") == _rows(tmp_path / "whole" / "results.sqlite")


def _children(pid):
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                if int(open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(d))
            except (OSError, IndexError, ValueError):
                pass
    return out


@pytest.mark.slow
def test_kill_9_of_a_worker_is_that_runs_crash_and_the_sweep_goes_on(tmp_path):
    out = tmp_path / "out"
    cmd = bench_cmd("bench", *MISSIONS, "--jobs", "1", "--out", str(out), "--json")
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not _children(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(random.Random(3).uniform(0.5, 1.5))
    for k in _children(proc.pid):
        os.kill(k, signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    info = json.loads(stdout)["sweep"]
    rows = _rows(out / "results.sqlite")
    crashed = [k for k, (s, _, _) in rows.items() if s == "crashed"]
    assert len(rows) == info["total"] and len(crashed) == 1 and info["failed"] == 1
    with sqlite3.connect(out / "results.sqlite") as c:
        assert "signal 9 (SIGKILL)" in c.execute("SELECT error FROM runs WHERE status = 'crashed'").fetchone()[0]
    again = run_cmd("bench", *MISSIONS, "--jobs", "1", "--out", str(out), "--retry-failed", "--json")
    assert again.returncode == 0 and json.loads(again.stdout)["sweep"]["executed"] == 1
    assert {s for s, _, _ in _rows(out / "results.sqlite").values()} == {"ok"}


def test_a_crash_in_one_campaign_mission_keeps_every_finished_row(bad_planners, tmp_path):
    scenarios = load_scenarios(["boxed_in", "field"])
    req = checked_request(scenarios, parse_planners("picky"), mode="campaign", learners=("paper",), seeds=2)
    res = run_bench(req, tmp_path / "c", scenarios=scenarios, jobs=2)
    rows = {(r["seed"], r["scenario"]): r for r in res.rows}
    assert len(res.rows) == 4
    for seed in (0, 1):
        assert rows[seed, "boxed_in"]["status"] == "ok" and rows[seed, "boxed_in"]["reached"]
        r = rows[seed, "boxed_in"]
        assert r["regret"] == pytest.approx(r["time_driven_s"] / r["oracle_s"]) and r["oracle_s"] > 0
        assert rows[seed, "field"]["status"] == "crashed" and "SIGSEGV" in rows[seed, "field"]["error"]
    with open(tmp_path / "c" / "campaign.csv") as fh:
        assert [r["status"] for r in csv.DictReader(fh)] == ["ok", "crashed", "ok", "crashed"]
    assert [s["crashed"] for s in res.summary] == [0, 2]


CAMPAIGN = ["boxed_in", "field", "--mode", "campaign", "--planners", "dstar_lite", "--learners", "paper,explore",
            "--seeds", "4", "-q", "--no-plot"]


@pytest.mark.slow
def test_kill_9_of_a_campaign_at_a_random_moment_then_resumed_gives_the_rows_of_a_whole_one(tmp_path):
    out = tmp_path / "killed"
    db = out / "campaign.sqlite"

    def recorded():
        try:
            with sqlite3.connect(db) as c:
                return c.execute("SELECT COUNT(*) FROM missions").fetchone()[0]
        except sqlite3.Error:
            return 0

    proc = subprocess.Popen(bench_cmd("bench", *CAMPAIGN, "--jobs", "2", "--out", str(out)), cwd=ROOT,
                            start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while recorded() < 2 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(random.Random(5).uniform(0.0, 0.3))  # a random moment once missions are finishing
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    time.sleep(0.2)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    before = recorded()
    assert 0 < before < 24  # 8 oracle missions and 2 learners x 4 seeds x 2 missions
    assert run_cmd("bench", *CAMPAIGN, "--jobs", "2", "--out", str(out)).returncode == 0
    assert run_cmd("bench", *CAMPAIGN, "--jobs", "2", "--out", str(tmp_path / "whole")).returncode == 0
    read = lambda p: list(csv.DictReader(open(p / "campaign.csv")))  # noqa: E731
    assert read(out) == read(tmp_path / "whole")


def test_ctrl_c_in_a_campaign_keeps_the_finished_missions_and_the_same_call_resumes(tmp_path, monkeypatch):
    import vegplan.bench.campaign as campaign_mod
    from vegplan.bench import BenchInterrupted

    scenarios = load_scenarios(["boxed_in", "field"])
    req = checked_request(scenarios, parse_planners("dstar_lite"), mode="campaign", learners=("paper",))
    whole = run_bench(req, tmp_path / "whole", scenarios=scenarios)
    calls = tmp_path / "calls"  # the missions run in a worker process: the count is kept in a file
    real = campaign_mod._pooled_job

    def third_interrupted(payload, scenario):
        n = (len(calls.read_text()) if calls.exists() else 0) + 1
        calls.write_text("x" * n)
        if n == 3:
            raise KeyboardInterrupt
        return real(payload, scenario)

    monkeypatch.setattr(campaign_mod, "_pooled_job", third_interrupted)
    with pytest.raises(BenchInterrupted) as info:
        run_bench(req, tmp_path / "c", scenarios=scenarios)
    assert info.value.recorded == 2 and info.value.store == tmp_path / "c" / "campaign.sqlite"
    monkeypatch.setattr(campaign_mod, "_pooled_job", real)
    resumed = run_bench(req, tmp_path / "c", scenarios=scenarios)
    assert resumed.rows == whole.rows and len(whole.rows) == 2
