"""vegplan.bench.run_bench from Python: the sweep and the campaign ``vegplan bench`` runs, its
files, resuming, progress, interrupts, and the checks made before anything runs."""

import csv
import json

import pytest

import vegplan
from vegplan.bench import (BenchError, BenchInterrupted, BenchRequest, ResultStore, checked_request, execute,
                           load_scenarios, parse_planners, run_bench)
from vegplan.bench.request import MODES, SWEEP_MODES
from vegplan.bench.run import RunTask


class Recorder:
    """A BenchProgress that keeps what it is told."""

    def __init__(self):
        self.calls = []

    def retrying(self, runs):
        self.calls.append(("retrying", runs))

    def started(self, todo, skipped, store):
        self.calls.append(("started", todo, skipped, store.name))

    def recorded(self, record):
        self.calls.append(("recorded", record.key.id))

    def stopped(self):
        self.calls.append(("stopped",))


def test_a_query_sweep_writes_the_files_and_gives_the_records_of_a_direct_execution(out):
    scenarios = load_scenarios(["boxed_in"])
    req = checked_request(scenarios, parse_planners("astar,w3=astar", ["w3.heuristic_weight=3"]), seeds=2)
    progress = Recorder()
    result = run_bench(req, out, scenarios=scenarios, progress=progress)
    assert result.complete and result.sweep.executed == 4 and result.sweep.skipped == 0
    assert [r.key for r in result.records] == req.expand()  # the request's order
    # each record is the one a run executed on its own gives (timings apart)
    for r in result.records:
        alone = execute(RunTask(r.key, scenarios["boxed_in"], 60.0))
        assert (alone.status, alone.cost, alone.expansions) == (r.status, r.cost, r.expansions)
    assert {p.name for p in result.tables} == {"summary.csv", "runs.csv", "summary.json"}
    assert all(p.exists() for p in result.tables + result.ompl_logs)
    assert result.store == out / "results.sqlite"
    doc = json.loads((out / "summary.json").read_text())
    assert doc["sweep"] == json.loads(json.dumps(result.info)) and doc["sweep"]["executor"] == "processes x 1"
    assert [r["planner"] for r in doc["summary"]] == [r["planner"] for r in result.summary] == ["astar", "w3"]
    assert len(list(csv.DictReader((out / "runs.csv").read_text().splitlines()))) == 4
    assert not list(out.glob("*.png"))  # pictures are vegplan.plot.bench's
    assert progress.calls[0] == ("started", 4, 0, "results.sqlite") and progress.calls[-1] == ("stopped",)
    assert [c[1] for c in progress.calls if c[0] == "recorded"] == [k.id for k in req.expand()]


def test_a_sweep_run_again_resumes_and_retries_what_failed(out, monkeypatch):
    import dataclasses

    import vegplan.bench.sweep as sweep_mod

    scenarios = load_scenarios(["boxed_in"])
    req = checked_request(scenarios, parse_planners("astar"), seeds=2)
    calls = out.parent / "calls"  # the runs execute in worker processes: the count is kept in a file

    def first_crashes(task):
        n = (len(calls.read_text()) if calls.exists() else 0) + 1
        calls.write_text("x" * n)
        rec = execute(task)
        return dataclasses.replace(rec, status="crashed", error="boom") if n == 1 else rec

    monkeypatch.setattr(sweep_mod, "execute", first_crashes)
    first = run_bench(req, out, scenarios=scenarios)
    assert (first.sweep.executed, first.sweep.failed) == (2, 1)
    again = run_bench(req, out, scenarios=scenarios)
    assert (again.sweep.executed, again.sweep.skipped) == (0, 2)
    progress = Recorder()
    retried = run_bench(req, out, scenarios=scenarios, retry_failed=True, progress=progress)
    assert (retried.sweep.executed, retried.sweep.skipped, retried.sweep.failed) == (1, 1, 0)
    assert progress.calls[:2] == [("retrying", 1), ("started", 1, 1, "results.sqlite")]
    assert {r.status for r in retried.records} == {"ok"}


def test_a_mission_sweep_on_a_process_pool_matches_one_in_this_process(tmp_path):
    scenarios = load_scenarios(["field"])
    req = checked_request(scenarios, parse_planners("astar"), mode="mission", seeds=2,
                          baselines=("prior-only", "learning"))
    inline = run_bench(req, tmp_path / "a", scenarios=scenarios)
    pooled = run_bench(req, tmp_path / "b", jobs=2)  # the scenarios loaded by name
    assert pooled.info["executor"] == "processes x 2" and inline.info["executor"] == "processes x 1"
    assert [(r.key, r.time_driven_s, r.measurements) for r in inline.records] == \
        [(r.key, r.time_driven_s, r.measurements) for r in pooled.records]
    assert {r["baseline"] for r in inline.summary} == {"prior-only", "learning", "oracle"}


def test_a_campaign_runs_whole_and_writes_its_tables(out):
    scenarios = load_scenarios(["boxed_in", "field"])
    req = checked_request(scenarios, parse_planners("astar"), mode="campaign", learners=("paper",))
    result = run_bench(req, out, scenarios=scenarios)
    assert result.sweep is None and result.records == () and result.complete
    assert [(r["learner"], r["mission"], r["scenario"]) for r in result.rows] == \
        [("paper", 1, "boxed_in"), ("paper", 2, "field")]
    assert {p.name for p in result.tables} == {"campaign.csv", "campaign.json"}
    assert result.info == {"scenarios": ["boxed_in", "field"], "learners": ["paper"], "seeds": 1,
                           "simulator": "kinematic"}
    with pytest.raises(BenchError, match="chained"):
        req.expand()


def test_an_interrupt_keeps_what_finished_and_tells_how_many(out, monkeypatch):
    import vegplan.bench.sweep as sweep_mod

    calls = {"n": 0}

    def interrupted_second(task):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return execute(task)

    monkeypatch.setattr(sweep_mod, "execute", interrupted_second)
    scenarios = load_scenarios(["boxed_in"])
    req = checked_request(scenarios, parse_planners("astar"), seeds=3)
    progress = Recorder()
    with pytest.raises(BenchInterrupted) as info:
        run_bench(req, out, scenarios=scenarios, progress=progress)
    assert info.value.recorded == 1 and info.value.store == out / "results.sqlite"
    assert isinstance(info.value, KeyboardInterrupt) and progress.calls[-1] == ("stopped",)
    with ResultStore(out) as store:
        assert len(store) == 1


@pytest.mark.parametrize("kwargs, message", [
    ({"planners": "astra"}, "astra"),
    ({"mode": "mission", "simulator": "gazebo"}, "gazebo"),
    ({"learners": ("nobody",)}, "nobody"),
    ({"planners": "bad=astar", "options": ["bad.heuristic_weight=0.5"]}, "--planners bad"),
    ({"seeds": 2_000_000}, "--seeds must be in"),
    ({"mode": "campaign", "planners": "astar,dstar_lite"}, "one planner"),
])
def test_checked_request_refuses_before_anything_runs(kwargs, message):
    kwargs = dict(kwargs)
    planners = parse_planners(kwargs.pop("planners", "astar"), kwargs.pop("options", []))
    with pytest.raises(vegplan.VegplanError, match=message):
        checked_request(["boxed_in"], planners, **kwargs)


def test_run_bench_refuses_what_it_cannot_use(tmp_path):
    req = BenchRequest(("boxed_in",), parse_planners("astar"))
    with pytest.raises(BenchError, match="--jobs"):
        run_bench(req, tmp_path / "o", jobs=0)
    (tmp_path / "file").write_text("")
    with pytest.raises(BenchError):
        run_bench(req, tmp_path / "file" / "o")
    with pytest.raises(BenchError, match="not given"):
        run_bench(req, tmp_path / "o", scenarios=load_scenarios(["field"]))
    assert not (tmp_path / "o").exists()


def test_the_mode_type_lists_every_mode_the_request_accepts():
    import typing

    from vegplan.bench.request import Mode

    assert typing.get_args(Mode) == MODES == ("query", "mission", "campaign")
    assert set(SWEEP_MODES) < set(MODES)
    for mode in MODES:
        BenchRequest(("boxed_in",), parse_planners("astar"), mode=mode)
    with pytest.raises(BenchError, match="query or mission"):
        BenchRequest(("boxed_in",), parse_planners("astar"), mode="sweep")
