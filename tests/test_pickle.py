"""Every value that may cross a process boundary (sweeps, worker pools, clusters) round-trips
through pickle with its contents intact."""

import math
import pickle

import numpy as np

import vegplan
from vegplan.beliefs import Belief, BeliefDB, InstanceCosts
from vegplan.mission import MissionConfig, run_mission
from vegplan.sim.base import Command, Proprioception, SimWorld
from vegplan.types import PlanResult, Pose


def rt(v):
    return pickle.loads(pickle.dumps(v))


def test_value_types_round_trip():
    s = vegplan.load_scenario("field")
    st = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(0))
    cm = vegplan.costmap_for(s, st)
    r = vegplan.make_planner("astar").plan(cm.field, s.start, s.goal)

    s2 = rt(s)
    assert s2 == s and dict(s2.types) == dict(s.types) and s2.obstacles == s.obstacles

    db = rt(st.beliefs)
    assert db == st.beliefs and isinstance(db, BeliefDB)

    st2 = rt(st)
    assert st2.types == st.types and np.array_equal(st2.costs, st.costs) and np.array_equal(st2.observed, st.observed)
    assert st2.beliefs == st.beliefs

    r2 = rt(r)
    assert r2.status is r.status and r2.cost == r.cost and np.array_equal(r2.path, r.path)
    assert dict(r2.extras) == dict(r.extras) and not r2.path.flags.writeable

    f2 = rt(cm.field)
    assert np.array_equal(f2.costs, cm.field.costs) and f2.resolution == cm.field.resolution

    w = SimWorld.draw(s, np.random.default_rng(1))
    w2 = rt(w)
    assert np.array_equal(w2.true_slowdowns, w.true_slowdowns) and w2.scenario == s

    for v in (Pose(1.0, 2.0, 0.5), Belief(3.0, 4.0, 2), Command(1.0, 0.1),
              Proprioception(1.0, Pose(0, 0, 0), 1.0, 0.9, 0.95), MissionConfig("field", seed=3)):
        assert rt(v) == v


def test_mission_report_round_trips():
    rep = run_mission(MissionConfig("field", simulator="kinematic"))
    rep2 = rt(rep)
    assert rep2.to_dict() == rep.to_dict()
    assert np.array_equal(rep2.trajectory, rep.trajectory) and len(rep2.plans) == len(rep.plans)
    assert math.isclose(rep2.time_driven_s, rep.time_driven_s)


def test_failure_results_round_trip():
    r = PlanResult.failure("no_path", expansions=3, extras={"why": "enclosed"})
    r2 = rt(r)
    assert r2.status is r.status and math.isinf(r2.cost) and r2.extras["why"] == "enclosed"
