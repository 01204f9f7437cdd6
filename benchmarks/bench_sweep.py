"""Sweeps at the speed of their missions: ``vegplan bench --mode mission`` against the same missions
run one after the other in this process through :func:`vegplan.mission.run_mission`.

Each repeat times, in this one process: the in-process reference (every mission of the sweep,
serially, no store), then the sweep with ``jobs=1`` and with ``jobs=2`` (``run_bench`` into a fresh
folder: worker processes, the SQLite store, the tables), and two plain forked processes running
half the missions each in-process (the most two processes get from the machine at that moment:
the ceiling of ``jobs=2``). The figures are the medians over the repeats of the ratios, and
missions per second. The machine's load average is printed with them.

Usage::

    python benchmarks/bench_sweep.py [--seeds 60] [--repeats 3] [--scenario field]
                                     [--planner dstar_lite] [--quick]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import tempfile
import time

import _results

from vegplan.bench import checked_request, load_scenarios, parse_planners, run_bench
from vegplan.learners.base import DEFAULT_LEARNER
from vegplan.mission import MissionConfig, run_mission


def in_process(request, scenarios, keys=None) -> float:
    """Seconds to run every mission of the request (or these keys of it) serially here, as the
    sweep's runs would."""
    import json

    t0 = time.perf_counter()
    for k in request.expand() if keys is None else keys:
        baseline, _, learner = k.baseline.partition(":")
        run_mission(MissionConfig(scenarios[k.scenario], planner=k.planner, planner_options=json.loads(k.options),
                                  simulator=k.simulator, baseline=baseline, seed=k.seed, time_limit_s=600.0,
                                  learner=learner or DEFAULT_LEARNER))
    return time.perf_counter() - t0


def two_plain_processes(request, scenarios) -> float:
    """Seconds for two forked processes to run half the missions each in-process: what this
    machine allows two processes at the moment (the ceiling of ``jobs=2``)."""
    keys = request.expand()
    t0 = time.perf_counter()
    pids = []
    for half in (keys[0::2], keys[1::2]):
        pid = os.fork()
        if pid == 0:
            code = 0
            try:
                in_process(request, scenarios, half)
            except BaseException:  # noqa: BLE001
                code = 1
            os._exit(code)
        pids.append(pid)
    for pid in pids:
        _, status = os.waitpid(pid, 0)
        assert os.waitstatus_to_exitcode(status) == 0
    return time.perf_counter() - t0


def swept(request, scenarios, jobs: int) -> float:
    """Seconds ``run_bench`` takes for the request with ``jobs`` workers, into a fresh folder."""
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        res = run_bench(request, d, scenarios=scenarios, jobs=jobs)
        wall = time.perf_counter() - t0
    assert res.complete and res.sweep.executed == len(request.expand()), res.sweep
    return wall


def cpu_s() -> float:
    """CPU seconds of this process and of its children reaped so far (the workers)."""
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + ch.ru_utime + ch.ru_stime


def timed(fn, *args) -> tuple[float, float]:
    """(wall seconds as ``fn`` reports them, CPU seconds of this process and its children)."""
    c0 = cpu_s()
    wall = fn(*args)
    return wall, cpu_s() - c0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=60)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scenario", default="field")
    ap.add_argument("--planner", default="dstar_lite")
    ap.add_argument("--quick", action="store_true", help="a smoke test: 4 seeds, 1 repeat (not recorded)")
    a = ap.parse_args()
    if a.quick:
        a.seeds, a.repeats = 4, 1
    scenarios = load_scenarios([a.scenario])
    request = checked_request(scenarios, parse_planners(a.planner), mode="mission", seeds=a.seeds)
    n = len(request.expand())
    small = checked_request(scenarios, parse_planners(a.planner), mode="mission", seeds=1)
    in_process(small, scenarios)  # compiled and cached before anything is timed
    swept(small, scenarios, 1)
    times: dict[str, list[float]] = {"in-process": [], "jobs 1": [], "jobs 2": [], "2 plain processes": []}
    cpu: dict[str, list[float]] = {k: [] for k in times}
    load0 = os.getloadavg()
    for _ in range(a.repeats):
        for name, fn, args in (("in-process", in_process, (request, scenarios)),
                               ("jobs 1", swept, (request, scenarios, 1)), ("jobs 2", swept, (request, scenarios, 2)),
                               ("2 plain processes", two_plain_processes, (request, scenarios))):
            wall, c = timed(fn, *args)
            times[name].append(wall)
            cpu[name].append(c)
    load1 = os.getloadavg()
    r1 = statistics.median(j / r for j, r in zip(times["jobs 1"], times["in-process"]))
    r2 = statistics.median(j2 / j1 for j1, j2 in zip(times["jobs 1"], times["jobs 2"]))
    ceiling = statistics.median(p / r for p, r in zip(times["2 plain processes"], times["in-process"]))
    print(f"{a.scenario}, {a.planner}, mission mode, {a.seeds} seeds: {n} missions per sweep, {a.repeats} repeats; "
          f"{len(os.sched_getaffinity(0))} CPUs, load average {load0[0]:.1f} before, {load1[0]:.1f} after\n")
    print("| how | median s | ms per mission | missions per s | CPU ms per mission (all processes) |")
    print("| --- | --- | --- | --- | --- |")
    for name, ts in times.items():
        m = statistics.median(ts)
        print(f"| {name} | {m:.2f} | {1000 * m / n:.1f} | {n / m:.1f} | {1000 * statistics.median(cpu[name]) / n:.1f} |")
    print(f"\njobs 1 / in-process: {r1:.2f}x (target <= 1.25x); jobs 2 / jobs 1: {r2:.2f}x (target <= 0.6x); "
          f"two plain processes / in-process (what the machine allows two processes now): {ceiling:.2f}x; "
          "medians of the per-repeat ratios")


if __name__ == "__main__":
    with _results.recorded("bench_sweep", markdown=True):
        main()
