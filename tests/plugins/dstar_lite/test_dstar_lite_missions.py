"""D* Lite through a mission's moves and belief updates, on polygon costmaps: every replan costs
what a fresh A* on the same field costs (to 1e-9 relative), for every way of repairing."""

import logging
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from mission_sequences import run_sequence, scenario_for
from vegplan import costmap_for
from vegplan.beliefs import InstanceCosts
from vegplan.generate import random_scenario
from vegplan.plugins.astar.planner import AStarPlanner
from vegplan.plugins.dstar_lite.planner import DStarLitePlanner

MODES = [(rf, st) for rf in (0.0, "auto", 1.0) for st in ("lazy", "eager", "none")]


@pytest.fixture(autouse=True)
def _no_warnings(caplog):
    """The fallback 'path extraction failed' (or any warning) must never be needed."""
    with caplog.at_level(logging.WARNING, logger="vegplan"):
        yield
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING], caplog.text


@pytest.mark.parametrize("restart_fraction, settle", MODES)
@pytest.mark.parametrize("kind", ["field", "boxed_in", "resistance_zone", "strips"])
def test_builtin_scenarios_replans_equal_fresh_astar(kind, restart_fraction, settle):
    for seed in range(3):
        n, bad = run_sequence(scenario_for(kind, seed), seed, 10, restart_fraction=restart_fraction,
                              settle=settle)
        assert n >= 1, (kind, seed, "no replan was compared with a fresh A*")
        assert not bad, (kind, seed, bad)


@pytest.mark.parametrize("restart_fraction, settle", MODES)
@settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10**6), width=st.floats(10.0, 30.0), density=st.floats(0.02, 0.15),
       patch=st.floats(0.5, 3.0), resolution=st.sampled_from([0.1, 0.2, 0.25]))
def test_random_polygon_fields_replans_equal_fresh_astar(restart_fraction, settle, seed, width, density, patch,
                                                         resolution):
    """Random fields as users map them: whole patches of one cost, overlaps, solids inside
    vegetation; redraws that change a large part of the map at once; start moves between."""
    height = 0.75 * width
    s = random_scenario(seed, (width, height), max(1, int(density * width * height)), resolution,
                        patch_radius_m=patch)
    n, bad = run_sequence(s, seed, 8, restart_fraction=restart_fraction, settle=settle)
    assert n >= 1, "no replan was compared with a fresh A*"
    assert not bad, bad


def test_auto_restarts_on_a_redraw_and_repairs_one_obstacle():
    s = random_scenario(5, (60.0, 45.0), 300, 0.2)
    rng = np.random.default_rng(5)
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), rng)
    cm = costmap_for(s, state)
    d = DStarLitePlanner()  # auto, lazy: the first search stops at the start
    first = d.plan(cm.field, s.start, s.goal)
    assert not first.extras["settled"] and not first.extras["repaired"]
    # one obstacle's cost changes: a repair
    i = next(k for k, t in enumerate(s.obstacle_types()) if t == "bush")
    costs = state.costs.copy()
    costs[i] = 200.0
    cm.update(costs)
    r = d.plan(cm.field, s.start, s.goal)
    assert r.extras["repaired"] and 0 < r.extras["changed_cells"]
    ref = AStarPlanner().plan(cm.field, s.start, s.goal)
    assert math.isclose(r.cost, ref.cost, rel_tol=1e-9)
    # a measurement redraws every untouched grass patch: a fresh, goal-directed search
    state = InstanceCosts(state.beliefs, state.types, costs, state.observed)
    g = s.obstacle_types().index("grass")
    state, changed = state.observe(g, 120.0, rng)
    cm.update(state, changed)
    r = d.plan(cm.field, s.start, s.goal)
    assert not r.extras["repaired"] and not r.extras["settled"]
    assert math.isclose(r.cost, AStarPlanner().plan(cm.field, s.start, s.goal).cost, rel_tol=1e-9)


@pytest.mark.parametrize("bad", [-0.1, 1.5, "sometimes", True, float("nan")])
def test_restart_fraction_validated(bad):
    with pytest.raises(ValueError, match="restart_fraction"):
        DStarLitePlanner(restart_fraction=bad)


def test_settle_all_must_be_a_boolean():
    assert DStarLitePlanner(settle_all="no").settle == "none"
    assert DStarLitePlanner(settle_all="yes").settle == "eager"
    with pytest.raises(ValueError, match="settle_all"):
        DStarLitePlanner(settle_all="sometimes")


def test_settle_is_lazy_by_default_and_validated():
    assert DStarLitePlanner().settle == "lazy"
    assert DStarLitePlanner(settle="EAGER").settle == "eager"
    assert DStarLitePlanner(settle="none", settle_all=False).settle == "none"
    for bad in ("sometimes", "", 1, True):
        with pytest.raises(ValueError, match="settle must be one of lazy, eager, none"):
            DStarLitePlanner(settle=bad)
    with pytest.raises(ValueError, match="contradicts"):
        DStarLitePlanner(settle="lazy", settle_all=True)


@pytest.mark.parametrize("case", ["field-explore", "field-paper", "generated"])
def test_settling_while_the_robot_drives_drives_the_eager_mission(case):
    """``settle="driving"``: the first search of a goal is lazy and the mission settles the map
    between plans (``between_plans``); every plan after is the eager planner's to the bit, so the
    whole mission (trajectory, measurements, beliefs, end) is the ``settle="eager"`` mission's,
    and its first plan expands fewer cells than the eager first plan."""
    from vegplan.generate import generate_scenario
    from vegplan.mission import MissionConfig, run_mission

    scenario, learner = {"field-explore": ("field", "explore"), "field-paper": ("field", "paper"),
                         "generated": (generate_scenario(3, size_m=(60.0, 40.0), priors="random"), "explore")}[case]
    reports = {mode: run_mission(MissionConfig(scenario, simulator="kinematic", seed=3, learner=learner,
                                               planner="dstar_lite", planner_options={"settle": mode}))
               for mode in ("driving", "eager", "lazy")}
    drive, eager = (reports[m].to_dict(trajectory=True) for m in ("driving", "eager"))
    for d in (drive, eager):
        d.pop("wall_s", None)
        d.pop("planning", None)
        d.pop("timings", None)
    assert drive == eager
    assert reports["driving"].replans == reports["eager"].replans > 1
    first = {m: r.plan_expansions[0] for m, r in reports.items()}
    assert first["driving"] == first["lazy"] < first["eager"]


@pytest.mark.parametrize("mode", ["driving", "lazy", "eager"])
def test_the_mission_settles_a_driving_planner_after_its_first_plan_and_only_it(mode):
    """The mission calls the planner's ``between_plans`` after a plan: with ``settle="driving"``
    the map is settled after the first plan of the goal (its queue empty, every g the eager
    planner's); ``lazy`` is left lazy (the queue holds the frontier), ``eager`` settled itself."""
    from vegplan.mission import MissionConfig, Planned
    from vegplan.mission.loop import Mission

    m = Mission(MissionConfig("field", simulator="kinematic", seed=3, planner="dstar_lite",
                              planner_options={"settle": mode}))
    events = m.reset()
    while not any(isinstance(ev, Planned) for ev in events):
        events = m.step()
    assert (m.planner._size == 0) == (mode != "lazy")
    assert m.planner.between_plans() is None  # nothing left to do until the next first search
