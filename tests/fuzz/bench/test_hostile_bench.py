"""``vegplan bench`` on hostile input: bad counts, options and output folders refused in one line
before any run; result stores that are not vegplan's; a cluster peer that is not a Dask
scheduler or never answers; an executor that stops answering; ``kill -9`` of a sweep (no worker
outlives it); a store whose disk fills up. Anything that could block is bounded in time.
"""

from __future__ import annotations

import collections
import contextlib
import json
import os
import signal
import socket
import sys
import threading
import time
from pathlib import Path

import pytest

from vegplan.errors import VegplanError

from ..hostile import COUNTS, cli, user_error, within


def bench(tmp_path: Path, *argv: str) -> tuple[int, str, str]:
    return cli("bench", "boxed_in", "--planners", "astar", "--no-plot", "-q", "--out", str(tmp_path / "b"), *argv)


@pytest.mark.parametrize("argv, needle", [
    (["--seeds", "100000000000"], "--seeds"), (["--seeds", "1000000", "--pairs", "10000"], "runs"),
    (["--pairs", "-1"], "--pairs"), (["-o", "astar.heuristic_weight=-5"], "heuristic_weight"),
    (["-o", "astar.heuristic_weight=nan"], "heuristic_weight"), (["-o", "astar.bogus=1"], "bogus"),
    (["--out", "/dev/null/x"], "--out"), (["--out", "a\0b"], "NUL"), (["--out", "n" * 300], "longer"),
])
def test_bench_refuses_bad_counts_options_and_outputs_in_one_line_before_any_run(tmp_path, argv, needle):
    COUNTS["bench hostile command lines generated"] += 1
    t0 = time.perf_counter()
    with within(30):
        code, out, err = bench(tmp_path, *argv)
    assert user_error(code, out, err, needle), err
    assert time.perf_counter() - t0 < 10 and not (tmp_path / "b").exists()
    COUNTS["bench hostile command lines refused in one line"] += 1


def test_bench_jobs_are_capped_at_the_runs_and_the_cpus(tmp_path):
    code, out, err = bench(tmp_path, "--seeds", "3", "--jobs", "100000", "--json")
    assert code == 0, err
    jobs = json.loads(out)["sweep"]["executor"]
    n = int(jobs.split(" x ")[1])
    assert 1 <= n <= min(3, len(os.sched_getaffinity(0))), jobs


@pytest.mark.parametrize("kind", ["corrupt", "foreign", "foreign-runs", "folder", "empty"])
def test_a_results_file_that_is_not_a_result_store_is_one_line(tmp_path, kind):
    import sqlite3

    folder = tmp_path / "b"
    folder.mkdir()
    db = folder / "results.sqlite"
    if kind == "corrupt":
        db.write_bytes(b"SQLite format 3\0" + os.urandom(2000))
    elif kind == "folder":
        db.mkdir()
    elif kind == "empty":
        db.write_bytes(b"")
    else:
        con = sqlite3.connect(db)
        con.execute("CREATE TABLE runs (id INTEGER, what TEXT)" if kind == "foreign-runs"
                    else "CREATE TABLE invoices (id INTEGER, total REAL)")
        con.commit()
        con.close()
    COUNTS["bench foreign result stores generated"] += 1
    code, out, err = bench(tmp_path)
    if kind == "empty":  # an empty file is an empty SQLite database: the store is made in it
        assert code == 0, err
        COUNTS["bench foreign result stores used"] += 1
        return
    assert user_error(code, out, err, "results.sqlite"), err
    if kind in ("foreign", "foreign-runs"):
        con = sqlite3.connect(db)  # left as it was
        assert {r[0] for r in con.execute("SELECT name FROM sqlite_master")} == {"runs" if kind == "foreign-runs"
                                                                                else "invoices"}
        con.close()
    COUNTS["bench foreign result stores refused in one line"] += 1


@pytest.fixture
def silent_server():
    """A TCP server that accepts connections and never answers (or answers HTTP)."""
    servers = []

    def start(http: bool) -> str:
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        s.listen(8)
        conns: list = []

        def serve():
            while True:
                try:
                    c, _ = s.accept()
                except OSError:
                    return
                conns.append(c)
                if http:
                    c.sendall(b"HTTP/1.0 200 OK\r\nContent-Length: 5\r\n\r\nhello")

        threading.Thread(target=serve, daemon=True).start()
        servers.append((s, conns))
        return f"tcp://127.0.0.1:{s.getsockname()[1]}"

    yield start
    for s, conns in servers:
        s.close()
        for c in conns:
            c.close()


@pytest.mark.parametrize("http", [False, True])
def test_a_cluster_address_that_is_not_dask_is_refused_in_bounded_time(tmp_path, silent_server, http):
    pytest.importorskip("distributed")
    address = silent_server(http)
    COUNTS["bench foreign cluster peers generated"] += 1
    t0 = time.perf_counter()
    with within(40):
        code, out, err = bench(tmp_path, "--cluster", address, "--cluster-timeout", "1")
    assert user_error(code, out, err, "cannot reach the scheduler"), err
    assert time.perf_counter() - t0 < 20
    COUNTS["bench foreign cluster peers refused in bounded time"] += 1


def test_a_sweep_whose_executor_stops_answering_loses_the_runs_instead_of_waiting(tmp_path):
    import concurrent.futures as cf

    from vegplan import load_scenario
    from vegplan.bench import ResultStore, RunTask
    from vegplan.bench.request import BenchRequest, parse_planners
    from vegplan.bench.sweep import run_sweep

    class Silent(cf.Executor):  # a scheduler that took the runs and went quiet
        def submit(self, fn, *args, **kwargs):
            return cf.Future()

    s = load_scenario("boxed_in")
    tasks = [RunTask(k, s) for k in BenchRequest(("boxed_in",), parse_planners("astar"), seeds=3).expand()]
    with ResultStore(tmp_path) as store, within(10):
        res = run_sweep(tasks, store, Silent(), stall_timeout_s=0.5)
    assert res.lost == 3 and res.executed == 0


def descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = collections.defaultdict(list)
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = Path(f"/proc/{d}/stat").read_text()
            except OSError:
                continue
            children[int(stat.rsplit(")", 1)[1].split()[1])].append(int(d))
    out, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.add(c)
            todo.append(c)
    return out


def alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl(PR_SET_PDEATHSIG) is Linux's")
def test_kill_9_of_a_sweep_leaves_no_worker_running(tmp_path):
    """(Without the guard of vegplan.bench.sweep this fails: two workers and their runs outlive
    the sweep.)"""
    import subprocess

    cmd = [sys.executable, "-m", "vegplan.cli", "bench", "boxed_in", "field", "--mode", "mission",
           "--planners", "astar", "--seeds", "20", "--jobs", "2", "--no-plot", "-q", "--out", str(tmp_path / "b")]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        want = 2  # two long-lived workers (each runs its runs itself, no fork per run)
        while len(kids := descendants(p.pid)) < want and time.monotonic() < deadline:
            time.sleep(0.1)
        assert len(kids) >= want, "the sweep never started its workers"
        time.sleep(0.5)
        kids = descendants(p.pid)
        p.kill()
        p.wait(10)
        deadline = time.monotonic() + 10
        while any(alive(k) for k in kids) and time.monotonic() < deadline:
            time.sleep(0.1)
        COUNTS["bench kill -9 trials"] += 1
        assert not [k for k in kids if alive(k)], "workers outlived the killed sweep"
        COUNTS["bench kill -9 trials without an orphan"] += 1
    finally:
        for k in descendants(p.pid) | set(kids if "kids" in dir() else ()):
            with contextlib.suppress(OSError):
                os.kill(k, signal.SIGKILL)
        p.kill()


def test_a_run_the_store_cannot_record_is_a_user_error_and_keeps_what_is_recorded(tmp_path):
    import sqlite3

    from vegplan.bench import ResultStore

    code, out, err = bench(tmp_path, "--seeds", "2", "--jobs", "1")
    assert code == 0, err

    class FullDisk:  # the connection of a store whose disk filled up
        def __init__(self, db):
            self.db = db

        def __enter__(self):
            return self.db.__enter__()

        def __exit__(self, *exc):
            return self.db.__exit__(*exc)

        def execute(self, sql, *args):
            if sql.startswith("INSERT INTO runs"):
                raise sqlite3.OperationalError("database or disk is full")
            return self.db.execute(sql, *args)

    with ResultStore(tmp_path / "b") as st:
        rec = next(st.records())
        st.forget([rec.status])
        real, st._db = st._db, FullDisk(st._db)
        with pytest.raises(VegplanError, match="cannot record a run .*database or disk is full.* run the same"):
            st.add(rec)
        st._db = real
        assert len(st) == 0  # both runs were forgotten; the failed insert left no half-written row


@pytest.mark.parametrize("raw", ["9" * 5000, "[" * 5000])
def test_bench_planner_options_read_values_as_the_plan_command_does(raw):
    """``vegplan bench -o LABEL.key=value`` parses values like ``-o key=value`` of ``plan``: digits
    or nesting beyond the JSON decoder's limits stay a string, not a bare ValueError."""
    from vegplan.bench.request import parse_planners
    from vegplan.cli import parse_options

    (entry,) = parse_planners("astar", [f"astar.x={raw}"])
    assert entry.option_dict == parse_options([f"x={raw}"]) == {"x": raw}
