import textwrap

import pytest

from vegplan.scenario import load_scenario

from plugin_dist import activate, dijkstra_plugin_source, make_dist
from vegplan import PlannerOptionError, PlannerSpec, PluginError, UnknownPlannerError
from vegplan.registry import DISABLE_AUTOLOAD_ENV, PluginWarning, build_registry, get_registry


@pytest.fixture
def third_party(tmp_path, monkeypatch):
    make_dist(tmp_path, "vp-test-dijkstra", "vp_test_dijkstra", dijkstra_plugin_source())
    activate(monkeypatch, tmp_path)
    return tmp_path


def test_third_party_distribution_is_discovered(third_party):
    reg = build_registry()
    entry = reg.planner("refdijkstra")
    assert entry.distribution == "vp-test-dijkstra"
    assert entry.spec.capabilities == ("grid", "optimal")
    planner = reg.make_planner("refdijkstra")
    assert type(planner).__name__ == "ReferenceDijkstra"


def test_third_party_planner_passes_the_contract_suite(third_party):
    from vegplan.plugins.testing import check_planner

    get_registry.cache_clear()
    check_planner("refdijkstra")


def test_autoload_can_be_switched_off(third_party, monkeypatch):
    monkeypatch.setenv(DISABLE_AUTOLOAD_ENV, "1")
    reg = build_registry()
    assert "refdijkstra" not in reg.planner_names()
    assert all(r.distribution == "vegplan" for r in reg.planners())


def test_duplicate_name_names_both_distributions(tmp_path, monkeypatch):
    make_dist(tmp_path, "vp-test-one", "vp_test_one", dijkstra_plugin_source("twin"))
    make_dist(tmp_path, "vp-test-two", "vp_test_two", dijkstra_plugin_source("twin"))
    activate(monkeypatch, tmp_path)
    reg = build_registry()  # an error for that name only: every other name still works
    assert "twin" not in reg.planner_names() and "astar" in reg.planner_names()
    with pytest.raises(PluginError, match="'twin' is claimed twice") as e:
        reg.planner("twin")
    assert "vp-test-one" in str(e.value) and "vp-test-two" in str(e.value)
    assert "vp-test-one" in reg.conflicts["twin"]


def test_broken_plugin_warns_and_discovery_goes_on(tmp_path, monkeypatch):
    make_dist(tmp_path, "vp-test-broken", "vp_test_broken", "import no_such_module_anywhere\n")
    make_dist(tmp_path, "vp-test-bad-hook", "vp_test_bad_hook", textwrap.dedent("""
        from vegplan import hookimpl
        @hookimpl
        def vegplan_planners():
            return ["not a spec"]
        """))
    make_dist(tmp_path, "vp-test-dijkstra", "vp_test_dijkstra", dijkstra_plugin_source())
    activate(monkeypatch, tmp_path)
    with pytest.warns(PluginWarning) as record:
        reg = build_registry()
    messages = " ".join(str(w.message) for w in record)
    assert "vp-test-broken" in messages and "no_such_module_anywhere" in messages
    assert "vp-test-bad-hook" in messages
    assert "refdijkstra" in reg.planner_names()


def test_nothing_heavy_loads_with_the_registry():
    import subprocess
    import sys

    code = ("import sys, vegplan; vegplan.get_registry().planner_names(); "
            "print(sorted(m for m in ('ompl', 'pybullet', 'fcl', 'matplotlib', 'numba') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_unknown_name_suggests_and_lists(third_party):
    get_registry.cache_clear()
    from vegplan import make_planner

    with pytest.raises(UnknownPlannerError, match="Did you mean 'refdijkstra'") as e:
        make_planner("refdijkstr")
    assert "refdijkstra" in str(e.value).split("Installed planners:")[1]


def test_bad_option_lists_accepted_ones(third_party):
    get_registry.cache_clear()
    from vegplan import make_planner

    with pytest.raises(PlannerOptionError, match="unexpected keyword argument 'speed'"):
        make_planner("refdijkstra", speed=3)


def test_spec_validation():
    with pytest.raises(ValueError, match="lower-case"):
        PlannerSpec("Bad Name", "m:C")
    with pytest.raises(ValueError, match="module:Class"):
        PlannerSpec("ok", "no-colon")


def test_builtin_plugins_come_from_vegplans_own_entry_points():
    reg = get_registry()
    for r in reg.planners() + reg.simulators():
        if r.distribution == "vegplan":
            assert r.plugin.startswith("vegplan:")


def test_every_hook_is_documented_and_exercised():
    """datasette-style meta-test: each hook specification has a docstring that says what it returns,
    and each is implemented by some test plugin or built-in plugin."""
    import inspect

    from vegplan import hookspecs

    specs = [n for n, f in inspect.getmembers(hookspecs, inspect.isfunction) if n.startswith("vegplan_")]
    assert specs == ["vegplan_learners", "vegplan_planners", "vegplan_simulators"]
    for name in specs:
        doc = inspect.getdoc(getattr(hookspecs, name)) or ""
        assert "Returns" in doc and "Notes" in doc, f"hook {name} is not documented"
    source = open(__file__).read() + open(__file__.replace("test_registry.py", "plugin_dist.py")).read()
    for name in specs:
        implemented = any(getattr(impl, "function", None) and impl.function.__name__ == name
                          for impl in get_registry().manager.hook.__dict__[name].get_hookimpls())
        assert implemented or f"def {name}" in source, f"hook {name} is neither implemented nor tested"


def test_a_third_party_learner_is_collected_and_drives_a_mission(tmp_path, monkeypatch):
    """A learner from another distribution: listed, made with its options, and used by a mission
    (it plans every obstacle at the prior mean and never learns)."""
    make_dist(tmp_path, "vp-test-learner", "vp_test_learner", textwrap.dedent("""
        import numpy as np
        from vegplan import hookimpl
        from vegplan.specs import LearnerSpec

        class MeanLearner:
            name = "mean"
            meter_options = {}

            def __init__(self, scale=1.0):
                self.scale = scale

            def start(self, beliefs, types, rng):
                return (beliefs, np.array([beliefs[t].mean * self.scale for t in types]))

            def planned_costs(self, state):
                return state[1].copy()

            def observe(self, state, evidence, rng):
                return state, np.empty(0, dtype=np.int64), {"seen": True}

            def beliefs(self, state):
                return state[0]

        @hookimpl
        def vegplan_learners():
            return [LearnerSpec(name="mean", factory=__name__ + ":MeanLearner", summary="plans on the mean")]
        """))
    activate(monkeypatch, tmp_path)
    reg = build_registry()
    assert reg.learner("mean").distribution == "vp-test-learner" and reg.make_learner("mean", scale=0.5).scale == 0.5
    monkeypatch.setattr("vegplan.registry.get_registry", lambda: reg)
    from vegplan.mission import MissionConfig, run_mission

    r = run_mission(MissionConfig("field", simulator="kinematic", learner="mean"))
    assert r.learner == "mean" and r.measurements and all(m["seen"] for m in r.measurements)
    assert r.beliefs == load_scenario("field").prior_beliefs()


def test_simulator_hook_is_collected(tmp_path, monkeypatch):
    make_dist(tmp_path, "vp-test-sim", "vp_test_sim", textwrap.dedent("""
        from vegplan import SimulatorSpec, hookimpl

        class Sim:
            def __init__(self, speed=1.0):
                self.speed = speed

        @hookimpl
        def vegplan_simulators():
            return [SimulatorSpec(name="toy-sim", factory=__name__ + ":Sim", summary="test", capabilities=())]
        """))
    activate(monkeypatch, tmp_path)
    reg = build_registry()
    assert reg.simulator("toy-sim").distribution == "vp-test-sim"
    assert reg.make_simulator("toy-sim", speed=2.0).speed == 2.0
    with pytest.raises(UnknownPlannerError, match="no simulator named 'toy'"):
        reg.simulator("toy")
