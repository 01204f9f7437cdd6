"""Broken plugins (an import that exits or raises a BaseException, a misspelt hook, a name claimed
twice, factories that cannot load, raise, exit or return None): each is warned about and kept as
data in the registry, named in one-line errors, and breaks nothing else.
"""

from __future__ import annotations

import textwrap
import warnings

import pytest

from plugin_dist import activate, dijkstra_plugin_source, make_dist
from vegplan import PluginError
from vegplan.registry import PluginWarning, build_registry, get_registry

from ..hostile import cli


SPEC = "from vegplan import PlannerSpec, hookimpl\n"


BROKEN = {
    "vp-test-exits": ("vp_test_exits", "import sys\nsys.exit(3)\n"),
    "vp-test-base": ("vp_test_base", "class Odd(BaseException):\n    pass\nraise Odd('at import')\n"),
    "vp-test-typo": ("vp_test_typo", SPEC + textwrap.dedent("""
        @hookimpl
        def vegplan_planner():
            return []
        """)),
    "vp-test-hook-exits": ("vp_test_hook_exits", SPEC + textwrap.dedent("""
        @hookimpl
        def vegplan_planners():
            raise SystemExit(1)
        """)),
    "vp-test-claims-astar": ("vp_test_claims_astar", dijkstra_plugin_source("astar")),
    "vp-test-factories": ("vp_test_factories", SPEC + textwrap.dedent("""
        class Raises:
            def __init__(self):
                raise RuntimeError("no licence")

        class ExitsInInit:
            def __init__(self):
                raise SystemExit(2)

        class ReturnsNone:
            def plan(self, field, start, goal):
                return None

        @hookimpl
        def vegplan_planners():
            return [PlannerSpec(name="missing-module", factory="no_such_module_xyz:Planner"),
                    PlannerSpec(name="missing-class", factory=__name__ + ":NoSuchClass"),
                    PlannerSpec(name="raises", factory=__name__ + ":Raises"),
                    PlannerSpec(name="exits", factory=__name__ + ":ExitsInInit"),
                    PlannerSpec(name="returns-none", factory=__name__ + ":ReturnsNone")]
        """)),
}


@pytest.fixture
def broken_plugins(tmp_path, monkeypatch):
    for dist, (module, source) in BROKEN.items():
        make_dist(tmp_path, dist, module, source)
    activate(monkeypatch, tmp_path)
    get_registry.cache_clear()
    yield
    get_registry.cache_clear()


def test_broken_plugins_are_skipped_and_kept_as_data(broken_plugins):
    with pytest.warns(PluginWarning) as record:
        reg = build_registry()
    messages = " | ".join(str(w.message) for w in record)
    reasons = {s.distribution: s.reason for s in reg.skipped}
    assert "SystemExit" in reasons["vp-test-exits"] and "Odd" in reasons["vp-test-base"]
    assert "'vegplan_planner' (did you mean 'vegplan_planners'?)" in reasons["vp-test-typo"]
    assert "SystemExit" in reasons["vp-test-hook-exits"]
    assert "vp-test-typo" in messages
    # the name claimed twice is an error for that name only
    assert "astar" in reg.conflicts and "dstar_lite" in reg.planner_names()
    with pytest.raises(PluginError, match="'astar' is claimed twice.*vp-test-claims-astar"):
        reg.make_planner("astar")
    reg.make_planner("dstar_lite")


@pytest.mark.parametrize("name, needle", [
    ("missing-module", "cannot load its factory 'no_such_module_xyz:Planner' (ModuleNotFoundError"),
    ("missing-class", "cannot load its factory"),
    ("raises", "its constructor failed (RuntimeError: no licence)"),
    ("exits", "its constructor failed (SystemExit: 2)"),
])
def test_factory_failures_are_one_line_naming_plugin_and_distribution(broken_plugins, name, needle):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reg = build_registry()
    with pytest.raises(PluginError) as e:
        reg.make_planner(name)
    msg = str(e.value)
    assert needle in msg and "distribution 'vp-test-factories'" in msg and "\n" not in msg


def test_cli_with_broken_plugins(broken_plugins):
    code, out, err = cli("plugins")
    assert code == 0
    assert "skipped   vp-test-exits:vp_test_exits from vp-test-exits" in out
    assert "conflict  astar" in out and "dstar_lite" in out
    code, out, err = cli("plan", "boxed_in", "--planner", "dstar_lite")
    assert code in (0, 1)  # other names still work
    code, out, err = cli("plan", "boxed_in", "--planner", "astar")
    assert code == 2 and "claimed twice" in err.splitlines()[-1]
    code, out, err = cli("plan", "boxed_in", "--planner", "returns-none")
    assert code == 2 and "plan() returned NoneType, not a PlanResult" in err and "vp-test-factories" in err
    assert "Traceback" not in err
