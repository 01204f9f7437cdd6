"""The option tables as the command line and the library's mission meet them: every entry point
refuses a bad option in one line (exit 2, nothing run, nothing written), campaigns make the checks
missions make, the JSON is strict without rewriting names, recorded topics are one per type name,
and every algorithm the OMPL plugin offers drives a mission."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from vegplan.bench.request import BenchError, BenchRequest, parse_planners
from vegplan.mission import MissionConfig

from fuzz.hostile import cli, user_error


@pytest.mark.parametrize("argv, needles", [
    (["run", "-o", "self=1"], ["no option 'self'"]),
    (["plan", "field", "-o", "self=1"], ["no option 'self'"]),
    (["plan", "field", "-o", "name=x"], ["no option 'name'"]),
    (["run", "--sim", "kinematic", "--sim-option", "max_substep_s=1e-12"], ["kinematic", "max_substep_s", "1e-12"]),
    (["run", "--sim-option", "physics_hz=1e12"], ["pybullet", "physics_hz", "1000000000000.0"]),
    (["run", "--baseline", "oracle", "--learner-option", "optimism=NaN"], ["explore", "optimism", "got nan"]),
    (["run", "--learner-option", "same_type=x"], ["explore", "same_type", "'x'"]),
    (["run", "--learner", "paper", "--learner-option", "window_s=1"], ["paper", "no option 'window_s'"]),
    (["run", "--planner", "ompl_rrtstar", "-o", "algorithm=PRM"], ["ompl_rrtstar", "algorithm", "'PRM'"]),
    (["run", "--planner", "ompl_rrtstar", "-o", "iterations=1e12"], ["iterations"]),
    (["run", "--live-hold", "5"], ["--live-hold needs --live"]),
    (["run", "--live-pace", "1"], ["--live-pace needs --live"]),
    (["run", "--live-host", "0.0.0.0"], ["--live-host needs --live"]),
    (["run", "--live", "0", "--live-hold", "-1"], ["--live-hold"]),
    (["run", "--live", "0", "--live-hold", "nan"], ["--live-hold"]),
    (["run", "--live", "0", "--live-hold", "1e300"], ["--live-hold"]),
    (["run", "--live", "0", "--live-pace", "1e-300"], ["--live-pace"]),
    (["run", "--live", "0", "--live-pace", "-1"], ["--live-pace"]),
    (["bench", "field", "--mode", "campaign", "--planners", "dstar_lite", "--learners", "explore,explore"],
     ["each learner once"]),
    (["bench", "field", "--mode", "campaign", "--planners", "dstar_lite", "--seeds", "0"], ["--seeds"]),
    (["bench", "field", "--mode", "campaign", "--planners", "dstar_lite", "--seeds", "100000000000"], ["--seeds"]),
    (["bench", "field", "--mode", "campaign", "--planners", "dstar_lite", "--pairs", "3"], ["--pairs"]),
    (["bench", "field", "--mode", "campaign", "--planners", "dstar_lite", "--baselines", "oracle"], ["--baselines"]),
    (["bench", "field", "--mode", "campaign", "--planners", "dstar_lite", "-o", "dstar_lite.settle=x"],
     ["dstar_lite", "settle", "'x'"]),
])
def test_a_bad_option_is_one_line_exit_2_and_nothing_is_written(tmp_path, monkeypatch, argv, needles):
    monkeypatch.chdir(tmp_path)
    extra = ["--no-plot"] if argv[0] in ("run", "bench") else []
    if argv[0] == "bench":
        extra += ["--out", str(tmp_path / "out")]
    code, out, err = cli(*argv, *extra)
    assert user_error(code, out, err, *needles), (code, err)
    assert list(tmp_path.iterdir()) == []


def test_an_unwritable_campaign_output_is_found_before_any_mission(tmp_path):
    (tmp_path / "campaign.json").mkdir()
    code, out, err = cli("bench", "field", "--mode", "campaign", "--planners", "dstar_lite", "--out", str(tmp_path),
                         "--no-plot", "-q")
    assert user_error(code, out, err, "campaign.json", "folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["campaign.json"]


def test_a_campaign_request_refuses_what_a_sweep_refuses():
    planners = parse_planners("dstar_lite")
    for bad in ({"seeds": 0}, {"seeds": True}, {"seeds": 10**11}, {"learners": ("explore", "explore")},
                {"learners": ("explore", "")}, {"pairs": 2}, {"baselines": ("prior-only",)}):
        with pytest.raises(BenchError):
            BenchRequest(("a", "b"), planners, mode="campaign", **bad)
    BenchRequest(("a", "b"), planners, mode="campaign", seeds=3, learners=("explore", "paper"))


@pytest.mark.parametrize("kw, needle", [
    ({"baseline": "oracle", "learner_options": {"optimism": math.nan}}, "learner 'explore': optimism"),
    ({"baseline": "prior-only", "learner_options": {"nope": 1}}, "no option 'nope'"),
    ({"learner_options": {"same_type": "x"}}, "same_type"),
    ({"meter_options": {"window_s": -1.0}}, "meter 'proprioception': window_s"),
    ({"meter_options": {"min_samples": 0}}, "min_samples"),
    ({"simulator": "kinematic", "simulator_options": {"max_substep_s": 5e-324}}, "max_substep_s"),
    ({"planner_options": {"heuristic_weight": math.inf}}, "heuristic_weight"),
])
def test_a_mission_config_refuses_a_bad_option_before_anything_runs(kw, needle):
    with pytest.raises(ValueError, match=needle) as e:
        MissionConfig("field", **kw)
    assert "\n" not in str(e.value)


def test_strict_json_converts_in_the_object_and_keeps_names_with_nan_and_infinity():
    from vegplan._json import strict_json

    obj = {"scenario": "NaN-Infinity -Infinity field", "regret": math.inf, "x": [np.float64("nan"), -math.inf, 1.5],
           "n": np.int64(3), "t": (2.0, math.nan)}
    text = strict_json(obj)
    back = json.loads(text)  # strict: NaN and Infinity are not JSON
    assert back == {"scenario": "NaN-Infinity -Infinity field", "regret": None, "x": [None, None, 1.5], "n": 3,
                    "t": [2.0, None]}


def test_a_campaign_table_keeps_a_scenario_name_with_nan_in_it(tmp_path):
    from vegplan.bench.campaign import write_campaign

    rows = [{"learner": "explore", "scenario": "NaN Infinity", "regret": math.inf, "oracle_s": math.nan}]
    _, path = write_campaign(tmp_path, rows, [{"learner": "explore", "median_regret": math.nan}], {"site": "Infinity"})
    data = json.loads(path.read_text())
    assert data["rows"][0]["scenario"] == "NaN Infinity" and data["site"] == "Infinity"
    assert data["rows"][0]["regret"] is None and data["summary"][0]["median_regret"] is None


def test_type_names_that_sanitise_alike_get_topics_of_their_own():
    from vegplan.bridges.record import _topic_token

    names = ["tall grass", "tall-grass", "tall_grass", "tall.grass", "1bush", "t_1bush", "", " ", "Gras\u00df",
             "x_h0123456789ab", "_", "__"]
    tokens = [_topic_token(n) for n in names]
    assert len(set(tokens)) == len(names)
    assert tokens == [_topic_token(n) for n in names]  # deterministic
    assert _topic_token("grass") == "grass" and _topic_token("tall_grass") == "tall_grass"
    import re
    assert all(re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", t) for t in tokens)


def _wall_field():
    from vegplan import GridCostField

    costs = np.zeros((20, 20))
    costs[:16, 9:11] = 254.0  # a lethal wall with a gap at the top
    return GridCostField(costs, 0.5)


@pytest.mark.parametrize("algorithm", ["RRTstar", "InformedRRTstar", "SORRTstar", "BITstar"])
@pytest.mark.parametrize("space", ["r2", "se2"])
def test_every_offered_algorithm_plans_around_lethal_cells(algorithm, space):
    """BIT* refused numpy's bools from the validity checker (std::bad_cast) once a state was
    invalid: the first plan of every mission with a lethal tree crashed."""
    from vegplan import make_planner
    from vegplan.plugins.ompl_rrtstar import ALGORITHMS

    assert algorithm in ALGORITHMS
    f = _wall_field()
    p = make_planner("ompl_rrtstar", algorithm=algorithm, space=space, time_limit=0.5, seed=2)
    try:
        r = p.plan(f, (1.0, 1.0), (9.0, 1.0))
    finally:
        p.close()
    assert r.ok and math.isfinite(r.cost) and r.cost >= 9.0  # the detour over the wall is longer than 8 m
    assert math.isfinite(f.path_cost(r.path))


def test_bitstar_drives_a_whole_mission():
    from vegplan.mission import run_mission

    r = run_mission(MissionConfig("boxed_in", planner="ompl_rrtstar", simulator="kinematic",
                                  planner_options={"algorithm": "BITstar", "time_limit": 0.3, "seed": 1}))
    assert r.reached and r.replans >= 1
