"""The bench command end to end: the table, CSV, JSON, pictures, exit codes and one-line errors."""

import csv
import json

import numpy as np
import pytest

import vegplan
from bench_helpers import run_cmd
from vegplan.cli.bench import main


def test_query_sweep_writes_table_csv_json_logs_and_pictures(out, capsys):
    rc = main(["bench", "boxed_in", "--planners", "astar,w3=astar", "-o", "w3.heuristic_weight=3", "--seeds", "2",
               "--pairs", "2", "--out", str(out), "-q"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "planner" in text and "w3" in text and "8 runs executed" in text
    runs = list(csv.DictReader((out / "runs.csv").read_text().splitlines()))
    assert len(runs) == 8 and {r["pair"] for r in runs} == {"1", "2"}
    summary = {r["planner"]: r for r in csv.DictReader((out / "summary.csv").read_text().splitlines())}
    # the summary's medians are the medians of the runs (an independent recomputation)
    for label in ("astar", "w3"):
        mine = [float(r["cost"]) for r in runs if r["label"] == label and r["status"] == "ok"]
        assert float(summary[label]["cost"]) == pytest.approx(float(np.median(mine)), rel=1e-12)
        assert summary[label]["runs"] == "4"
    # weighted A* is never cheaper than A* on the same query, and expands no more here
    by = {(r["label"], r["seed"], r["pair"]): r for r in runs}
    for (label, seed, pair), r in by.items():
        if label == "w3":
            assert float(r["cost"]) >= float(by[("astar", seed, pair)]["cost"]) - 1e-9
    doc = json.loads((out / "summary.json").read_text())
    assert doc["sweep"]["total"] == 8 and len(doc["runs"]) == 8 and len(doc["summary"]) == 2
    assert (out / "ompl" / "boxed_in-query.log").exists()
    assert {p.name for p in out.glob("*.png")} == {"boxes-query.png", "paths-boxed_in.png"}


def test_mission_regret_is_time_driven_over_the_oracles(out, capsys):
    from vegplan.mission import MissionConfig, run_mission

    rc = main(["bench", "field", "--mode", "mission", "--planners", "astar", "--baselines", "prior-only,learning",
               "--seeds", "2", "--out", str(out), "--json", "--no-plot"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    rows = {r["baseline"]: r for r in doc["summary"]}
    assert set(rows) == {"prior-only", "learning", "oracle"} and rows["oracle"]["regret"] == 1.0
    s = vegplan.load_scenario("field")
    want = []
    for seed in range(2):  # the reference: the missions run directly
        t = {b: run_mission(MissionConfig(s, planner="astar", simulator="kinematic", baseline=b, seed=seed)).time_driven_s
             for b in ("learning", "oracle")}
        want.append(t["learning"] / t["oracle"])
    assert rows["learning"]["regret"] == pytest.approx(float(np.median(want)), rel=1e-12)
    assert rows["learning"]["success"] == 1.0


def test_rerunning_a_finished_sweep_runs_nothing(out, capsys):
    args = ["bench", "boxed_in", "--planners", "astar", "--seeds", "3", "--out", str(out), "--json", "--no-plot"]
    assert main(args) == 0
    capsys.readouterr()
    assert main(args) == 0
    info = json.loads(capsys.readouterr().out)["sweep"]
    assert (info["skipped"], info["executed"]) == (3, 0)


def test_crashes_are_recorded_and_retried_on_request(out, capsys, monkeypatch):
    import vegplan.bench.run as run_mod

    real = run_mod._run_query

    def boom(task, t0):
        raise RuntimeError("boom")

    monkeypatch.setattr(run_mod, "_run_query", boom)
    args = ["bench", "boxed_in", "--planners", "astar", "--out", str(out), "--json", "--no-plot", "--jobs", "1"]
    assert main(args) == 0  # a crash is an outcome, not a failed command
    doc = json.loads(capsys.readouterr().out)
    assert doc["sweep"]["failed"] == 1 and doc["summary"][0]["failures"] == 1
    monkeypatch.setattr(run_mod, "_run_query", real)
    assert main(args + ["--retry-failed"]) == 0
    assert json.loads(capsys.readouterr().out)["sweep"]["executed"] == 1


def test_planner_options_run_refuses_are_refused_before_any_run(out):
    assert main(["bench", "boxed_in", "--planners", "bad=astar", "-o", "bad.heuristic_weight=0.5",
                 "--out", str(out)]) == 2
    assert not (out / "results.sqlite").exists()


@pytest.mark.parametrize("args, message", [
    (["nowhere"], "no built-in scenario"),
    (["field", "--planners", "astra"], "astra"),
    (["field", "--mode", "mission", "--pairs", "2"], "query mode"),
    (["field", "--mode", "mission", "--sim", "gazebo"], "gazebo"),
    (["field", "-o", "heuristic_weight=2"], "LABEL.key=value"),
    (["field", "--jobs", "0"], "--jobs"),
])
def test_user_errors_are_one_line_and_exit_2(tmp_path, args, message):
    res = run_cmd("bench", *args, "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and message in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1, res.stderr


def test_add_parsers_plugs_into_the_vegplan_command_line():
    """The two subcommands are vegplan's: they parse in its command line, with their functions."""
    from vegplan.cli import cmd_bench, cmd_generate
    from vegplan.cli import build_parser

    parser = build_parser()
    args = parser.parse_args(["bench", "field", "boxed_in", "--planners", "astar,w=astar", "-o", "w.heuristic_weight=2",
                              "--mode", "mission", "--seeds", "3", "--jobs", "2"])
    assert args.func is cmd_bench and args.scenario == ["field", "boxed_in"] and args.seeds == 3
    assert parser.parse_args(["generate", "x.toml", "--size", "20x10"]).func is cmd_generate
