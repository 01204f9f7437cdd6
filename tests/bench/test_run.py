"""One run never raises: a query's record against a direct plan, random pairs, crashes (an
exception, a process that dies) and time limits become recorded outcomes."""

import math
import os
import textwrap

import numpy as np
import pytest

import vegplan
from plugin_dist import activate, make_dist
from vegplan.beliefs import InstanceCosts
from vegplan.bench import BenchRequest, RunTask, execute, parse_planners
from vegplan.bench.run import random_pair
from vegplan.costs import LETHAL

BAD_PLANNERS = textwrap.dedent('''
    import os, signal, time
    from vegplan import PlannerSpec, hookimpl

    class Sleeper:
        name = "sleeper"
        def plan(self, field, start, goal):
            time.sleep(60)

    class Segfault:
        name = "segfault"
        def plan(self, field, start, goal):
            import faulthandler
            faulthandler.disable()  # pytest's would print the stack of this deliberate crash
            os.kill(os.getpid(), signal.SIGSEGV)

    class Raiser:
        name = "raiser"
        def plan(self, field, start, goal):
            raise RuntimeError("the planner broke")

    @hookimpl
    def vegplan_planners():
        return [PlannerSpec(name=n, factory=__name__ + ":" + c, summary="misbehaves (tests)")
                for n, c in (("sleeper", "Sleeper"), ("segfault", "Segfault"), ("raiser", "Raiser"))]
    ''')


@pytest.fixture
def bad_planners(tmp_path, monkeypatch):
    make_dist(tmp_path, "vp-test-bad", "vp_test_bad", BAD_PLANNERS)
    activate(monkeypatch, tmp_path)
    vegplan.get_registry.cache_clear()
    yield
    vegplan.get_registry.cache_clear()


def _task(planner="astar", scenario="boxed_in", seed=0, pair=0, options=(), **kw):
    s = vegplan.load_scenario(scenario)
    req = BenchRequest((s.name,), parse_planners(f"p={planner}", list(options)), seeds=seed + 1, pairs=pair)
    key = [k for k in req.expand() if k.seed == seed and k.pair == pair][0]
    return RunTask(key, s, **kw)


def test_query_record_equals_a_direct_plan_on_the_same_costmap():
    t = _task("astar", "field", seed=3)
    rec = execute(t)
    s = t.scenario
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(3))
    field = vegplan.costmap_for(s, state).field
    direct = vegplan.make_planner("astar").plan(field, s.start, s.goal)
    assert rec.status == "ok" and rec.success and rec.outcome == "exact"
    assert rec.cost == pytest.approx(direct.cost, rel=1e-12) and rec.expansions == direct.expansions
    assert rec.length_m == pytest.approx(direct.length, rel=1e-12)
    path = np.asarray(rec.details["path"])
    assert rec.cost == pytest.approx(field.path_cost(path), rel=1e-6)  # the stored path is the one priced
    assert rec.error == "" and rec.pid != os.getpid()  # it ran in a child process


def test_random_pairs_are_seeded_passable_far_apart_and_shared_by_planners():
    s = vegplan.load_scenario("field")
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(1))
    f = vegplan.costmap_for(s, state).field
    a, b = random_pair(f, 1, 2)
    assert random_pair(f, 1, 2) == (a, b) and random_pair(f, 1, 3) != (a, b)
    for x, y in (a, b):
        assert f.costs[f.world_to_cell(x, y)] < LETHAL
    assert math.hypot(a[0] - b[0], a[1] - b[1]) >= 0.4 * math.hypot(40, 30)
    r1, r2 = execute(_task("astar", "field", seed=1, pair=2)), execute(_task("dstar_lite", "field", seed=1, pair=2))
    assert r1.details["start"] == r2.details["start"] == list(a) and r1.details["goal"] == list(b)
    assert r1.status == r2.status == "ok" and r1.cost == pytest.approx(r2.cost, rel=1e-9)  # both optimal


def test_an_exception_is_a_crashed_record_with_the_error():
    rec = execute(_task("astar", options=["p.heuristic_weight=0.5"]))
    assert rec.status == "crashed" and not rec.success
    assert "heuristic_weight" in rec.error and math.isnan(rec.cost)


def test_crashes_and_time_limits_are_outcomes(bad_planners):
    rec = execute(_task("raiser"))
    assert rec.status == "crashed" and "RuntimeError: the planner broke" in rec.error
    rec = execute(_task("segfault"))
    assert rec.status == "crashed" and "signal 11" in rec.error
    rec = execute(_task("sleeper", time_limit_s=0.5))
    assert rec.status == "timeout" and "time limit of 0.5 s" in rec.error
    assert rec.wall_s < 30  # killed, not waited for (a bound on the test, not a timing claim)


def test_without_isolation_an_exception_still_is_a_record(bad_planners):
    rec = execute(_task("raiser", isolate=False))
    assert rec.status == "crashed" and rec.pid == os.getpid()


def test_mission_record_matches_run_mission():
    from vegplan.mission import MissionConfig, run_mission

    s = vegplan.load_scenario("field")
    req = BenchRequest((s.name,), parse_planners("dstar_lite"), "mission", seeds=2, baselines=("learning",))
    key = [k for k in req.expand() if k.seed == 1 and k.baseline == "learning"][0]
    rec = execute(RunTask(key, s))
    rep = run_mission(MissionConfig(s, planner="dstar_lite", simulator="kinematic", seed=1))
    assert rec.status == "ok" and rec.time_driven_s == rep.time_driven_s and rec.replans == rep.replans
    assert rec.length_m == pytest.approx(rep.distance_m) and rec.measurements == len(rep.measurements)
    assert rec.expansions == sum(rep.plan_expansions)
    assert set(rec.details["belief_history"]) == set(rep.belief_history)
    assert rec.details["true_costs"] == pytest.approx(rep.true_costs)
