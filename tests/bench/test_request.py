"""Expansion of benchmark requests into run keys, planner labels and options."""

import itertools
import json

import pytest

from vegplan.bench import BenchError, BenchRequest, PlannerEntry, parse_planners


def test_query_expansion_is_the_full_product_in_order():
    entries = parse_planners("astar,dstar_lite")
    req = BenchRequest(("field", "boxed_in"), entries, "query", seeds=3, pairs=2)
    keys = req.expand()
    want = [(s, p, seed, pair) for s, p, seed, pair in
            itertools.product(("field", "boxed_in"), ("astar", "dstar_lite"), range(3), (1, 2))]
    assert [(k.scenario, k.label, k.seed, k.pair) for k in keys] == want
    assert len({k.id for k in keys}) == len(keys) == 2 * 2 * 3 * 2
    assert all(k.mode == "query" and k.baseline == "" and k.simulator == "" for k in keys)


def test_query_without_pairs_plans_the_scenarios_own_start_and_goal():
    keys = BenchRequest(("field",), parse_planners("astar"), seeds=2).expand()
    assert [(k.seed, k.pair) for k in keys] == [(0, 0), (1, 0)]


def test_mission_expansion_adds_the_oracle_once():
    req = BenchRequest(("field",), parse_planners("astar"), "mission", seeds=2,
                       baselines=("learning", "prior-only"), simulator="kinematic")
    keys = req.expand()
    assert [(k.seed, k.baseline) for k in keys] == [(s, b) for s in range(2)
                                                    for b in ("learning", "prior-only", "oracle")]
    assert all(k.simulator == "kinematic" and k.pair == 0 for k in keys)
    req2 = BenchRequest(("field",), parse_planners("astar"), "mission", baselines=("oracle", "learning"))
    assert [k.baseline for k in req2.expand()] == ["oracle", "learning"]


def test_a_planner_twice_under_two_labels_with_its_own_options():
    entries = parse_planners("astar, w15=astar", ["w15.heuristic_weight=1.5", "astar.heuristic_weight=1"])
    assert entries == (PlannerEntry("astar", "astar", '{"heuristic_weight": 1}'),
                       PlannerEntry("w15", "astar", '{"heuristic_weight": 1.5}'))
    keys = BenchRequest(("field",), entries).expand()
    assert {k.label: json.loads(k.options) for k in keys} == {"astar": {"heuristic_weight": 1},
                                                             "w15": {"heuristic_weight": 1.5}}
    assert keys[0].id != keys[1].id


def test_option_values_are_json_literals_or_text():
    (e,) = parse_planners("rrt=ompl_rrtstar", ["rrt.iterations=200", "rrt.algorithm=BITstar", "rrt.simplify=false"])
    assert e.option_dict == {"iterations": 200, "algorithm": "BITstar", "simplify": False}


def test_seeded_planners_get_the_run_seed_unless_given():
    entries = parse_planners("rrt=ompl_rrtstar,fixed=ompl_rrtstar", ["fixed.seed=7"])
    req = BenchRequest(("field",), entries, seeds=2, seeded_planners=frozenset({"ompl_rrtstar"}))
    got = [(k.label, k.seed, json.loads(k.options).get("seed")) for k in req.expand()]
    assert got == [("rrt", 0, 0), ("rrt", 1, 1), ("fixed", 0, 7), ("fixed", 1, 7)]


@pytest.mark.parametrize("spec, options, message", [
    ("", [], "no planners"),
    ("astar,astar", [], "appears twice"),
    ("a=", [], "NAME or LABEL=NAME"),
    ("astar", ["heuristic_weight=2"], "LABEL.key=value"),
    ("astar", ["dstar_lite.settle_all=false"], "names no planner"),
])
def test_bad_planner_lists(spec, options, message):
    with pytest.raises(BenchError, match=message):
        parse_planners(spec, options)


@pytest.mark.parametrize("kwargs, message", [
    ({"mode": "sweep"}, "query or mission"),
    ({"seeds": 0}, "--seeds"),
    ({"pairs": -1}, "--pairs"),
    ({"mode": "mission", "pairs": 2}, "query mode"),
    ({"mode": "mission", "baselines": ("learnin",)}, "did you mean 'learning'"),
])
def test_bad_requests(kwargs, message):
    with pytest.raises(BenchError, match=message):
        BenchRequest(("field",), parse_planners("astar"), **kwargs)
