import dataclasses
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


# -- a made object carries its spec (Gymnasium's env.spec); errors named for plugins ------------

class _Slotted:
    __slots__ = ("depth",)

    def __init__(self, depth=2):
        self.depth = depth

    def plan(self, field, start, goal):
        return ("planned", self.depth)


class _Refuses:
    name = "refuses"

    def __init__(self, limit=1.0):
        object.__setattr__(self, "limit", limit)

    def __setattr__(self, key, value):
        raise TypeError("read-only")

    def plan(self, field, start, goal):
        return self.limit


class _OwnSpec:
    name = "own"

    def __init__(self):
        self.spec = "mine"

    def plan(self, field, start, goal):
        return self.spec


@dataclasses.dataclass(frozen=True)
class _Frozen:
    depth: int = 1

    def plan(self, field, start, goal):
        return self.depth


class _Presets:
    def __init__(self, algorithm="a", depth=1, **extra):
        self.algorithm, self.depth, self.extra = algorithm, depth, extra

    def plan(self, field, start, goal):
        return None


class _TestPlugin:
    from vegplan.hookspecs import hookimpl

    @staticmethod
    @hookimpl
    def vegplan_planners():
        return [PlannerSpec("slotted", _Slotted), PlannerSpec("refuses", _Refuses), PlannerSpec("own", _OwnSpec),
                PlannerSpec("frozen", _Frozen), PlannerSpec("plain", _Presets), PlannerSpec("preset-b", _Presets, options={"algorithm": "b"})]


@pytest.fixture
def test_registry():
    return build_registry(autoload=False, plugins=[_TestPlugin()])


def test_a_made_planner_carries_its_spec_with_every_option_it_was_made_with(test_registry):
    p = test_registry.make_planner("plain", depth=3)
    assert p.spec.name == "plain" and p.spec.factory is _Presets and isinstance(p.spec, PlannerSpec)
    assert p.spec.options == {"algorithm": "a", "depth": 3}  # the given one, and the factory's default
    again = test_registry.make_planner(p.spec.name, **p.spec.options)
    assert (again.algorithm, again.depth) == (p.algorithm, p.depth)
    assert test_registry.planner("plain").spec.options == {}  # the registered spec is left alone


def test_a_preset_is_a_spec_with_default_options(test_registry):
    b = test_registry.make_planner("preset-b")
    assert (b.algorithm, b.spec.options) == ("b", {"algorithm": "b", "depth": 1})
    c = test_registry.make_planner("preset-b", algorithm="c", colour="red")  # the user's win; **extra kept
    assert c.algorithm == "c" and c.extra == {"colour": "red"}
    assert c.spec.options == {"algorithm": "c", "depth": 1, "colour": "red"}
    assert test_registry.planner("preset-b").to_dict()["options"] == {"algorithm": "b"}
    assert "options" not in test_registry.planner("plain").to_dict()
    with pytest.raises(ValueError, match="options must be a mapping"):
        PlannerSpec("bad", "m:C", options={"not an identifier": 1})


def test_objects_that_refuse_the_spec_are_carried(test_registry):
    import pickle

    from vegplan.registry import SpecCarrier, spec_of
    from vegplan.types import PlanResult  # noqa: F401  (the protocol's types load)

    for name in ("slotted", "refuses", "own"):
        made = test_registry.make_planner(name)
        assert isinstance(made, SpecCarrier), name
        assert made.spec.name == name and spec_of(made) is made.spec
        assert made.name == name  # its own name, or (slotted: it cannot take one) the registered one
        assert made.plan(None, None, None) == made.unwrapped.plan(None, None, None)
    slotted = test_registry.make_planner("slotted", depth=5)
    assert slotted.depth == 5 and slotted.spec.options == {"depth": 5}
    slotted.depth = 6  # set through to the object
    assert slotted.unwrapped.depth == 6
    with pytest.raises(AttributeError, match="fixed"):
        slotted.spec = None
    assert test_registry.make_planner("own").unwrapped.spec == "mine"  # its own spec is left alone
    from vegplan.plugins.planner import Planner

    assert isinstance(slotted, Planner)
    back = pickle.loads(pickle.dumps(slotted))
    assert isinstance(back, SpecCarrier) and back.depth == 6 and back.spec == slotted.spec
    assert spec_of(object()) is None and spec_of(_OwnSpec()) is None
    frozen = test_registry.make_planner("frozen", depth=4)  # takes it as its fields are set
    assert type(frozen) is _Frozen and frozen.spec.options == {"depth": 4} and frozen == _Frozen(4)
    assert hash(frozen) == hash(_Frozen(4))


def test_built_in_plugins_carry_their_specs():
    from vegplan.registry import make_learner, make_planner, make_simulator

    sim = make_simulator("kinematic", odometry_noise_mps=0.0)
    assert sim.spec.name == "kinematic" and sim.spec.options["odometry_noise_mps"] == 0.0
    assert sim.spec.options["max_speed_mps"] == 1.0 and type(sim).__name__ == "KinematicSimulator"
    lrn = make_learner("explore", gate_prior="yes")
    assert lrn.spec.options["gate_prior"] is True  # as the factory got it, after the shared checks
    assert make_learner("paper").spec.options == {}
    p = make_planner("astar")
    assert p.spec.kind == "planner" and dataclasses.replace(p.spec, options={}) == get_registry().planner("astar").spec


def test_plugin_errors_have_general_names_and_the_old_ones_are_the_same_classes():
    from vegplan import errors
    from vegplan.registry import make_learner, make_simulator

    assert errors.UnknownPlannerError is errors.UnknownPluginError
    assert errors.PlannerOptionError is errors.PluginOptionError
    with pytest.raises(UnknownPlannerError, match="no simulator named 'kinematik'.*Did you mean 'kinematic'"):
        make_simulator("kinematik")
    with pytest.raises(errors.UnknownPluginError, match="no learner named"):
        make_learner("nope")
    with pytest.raises(PlannerOptionError, match="learner 'explore'.*accepted options"):
        make_learner("explore", no_such_option=1)
    with pytest.raises(errors.PluginOptionError, match="simulator 'kinematic'"):
        make_simulator("kinematic", max_speed_mps=-1.0)
    try:
        make_simulator("nope")
    except KeyError as e:  # still a KeyError, and a VegplanError
        assert isinstance(e, errors.VegplanError)


def test_every_kind_has_a_checker_run_over_its_registry():
    """datasette-style: each plugin kind the registry knows has a contract checker, and a test
    parametrised over every registered plugin of that kind runs it."""
    from pathlib import Path

    from vegplan.learners.testing import LEARNER_CHECKS
    from vegplan.plugins.testing import CONTRACT_CHECKS
    from vegplan.sim.testing import SIMULATOR_CHECKS

    tests = Path(__file__).parent
    runs = {"planner": (CONTRACT_CHECKS, tests / "test_contract.py"),
            "simulator": (SIMULATOR_CHECKS, tests / "sim" / "test_contract.py"),
            "learner": (LEARNER_CHECKS, tests / "learners" / "test_learner_contract.py")}
    from typing import get_args, get_type_hints

    from vegplan.registry import Registered

    assert set(get_args(get_type_hints(Registered)["kind"])) == set(runs)
    for kind, (checks, test) in runs.items():
        assert checks, f"no {kind} checks"
        assert f"{kind}_names()" in test.read_text(), f"{test.name} does not run over every registered {kind}"
        assert getattr(get_registry(), f"{kind}_names")(), f"no {kind} is registered"


def test_the_learner_checker_catches_a_broken_learner(monkeypatch):
    """A learner that forgets a solid: the contract says so."""
    import numpy as np

    from vegplan.hookspecs import hookimpl
    from vegplan.learners.paper import PaperLearner
    from vegplan.learners.testing import LEARNER_CHECKS, check_learner
    from vegplan.specs import LearnerSpec

    class Forgets(PaperLearner):
        name = "forgets"

        def planned_costs(self, state):
            return np.minimum(super().planned_costs(state), 200.0)  # never lethal

    class Plugin:
        @staticmethod
        @hookimpl
        def vegplan_learners():
            return [LearnerSpec("forgets", Forgets)]

    reg = build_registry(autoload=False, plugins=[Plugin()])
    monkeypatch.setattr("vegplan.registry.get_registry", lambda: reg)
    with pytest.raises(AssertionError, match="an instance measured solid is not lethal"):
        LEARNER_CHECKS["a_solid_stays_lethal"]("forgets")
    with pytest.raises(AssertionError, match="learner contract check '.*' failed"):
        check_learner("forgets")
