"""The package's architecture, read from its imports, stays as the README's "Where things are"
describes it: no import cycle inside ``vegplan/``, layers that only import downward, the format
libraries only where they belong, and importing the core loads none of them.

Every import statement counts, at module level or inside a function (a lazy import still ties
two modules together), ``if TYPE_CHECKING:`` blocks included. What ``importlib`` loads by name
(plugin factories) is not an import and is not counted.
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "vegplan"

# The layers, bottom first. A module belongs to the first layer with a matching prefix (longest
# match first, so that ``vegplan.sim.base`` finds its layer before ``vegplan.sim``). A
# module may import its own layer and the layers below, never a layer above. An entry ending in
# ``$`` names one module alone (a package's ``__init__``, not its submodules).
LAYERS: list[tuple[str, tuple[str, ...]]] = [
    ("values and cost model", ("vegplan.errors", "vegplan.types", "vegplan.costs", "vegplan.specs", "vegplan._io", "vegplan._json",
                               "vegplan._costkernels",  # the cost model's compiled line integral
                               "vegplan._checks", "vegplan.beliefs", "vegplan.beliefstore", "vegplan.conjugate",
                               "vegplan.movingai",
                               # colour names as matplotlib reads them: a leaf the scenario's check uses
                               "vegplan.colors")),
    ("geometry", ("vegplan.geometry",)),
    ("scenario and costmap", ("vegplan.maps", "vegplan.scenario", "vegplan.costmap", "vegplan.generate")),
    ("registry and planners", ("vegplan.hookspecs", "vegplan.registry", "vegplan.planner", "vegplan.plugins",
                               "vegplan.testing",
                               # the simulators' and learners' homes: interfaces, built-ins, hooks, typed make_*
                               "vegplan.sim", "vegplan.learners")),
    ("mission", ("vegplan.mission",)),
    ("bench and bridges", ("vegplan.bench", "vegplan.bridges")),
    ("pictures", ("vegplan.plot",)),
    # the vegplan.cli package, one module per command; the old paths re-export from it
    ("command line", ("vegplan.cli", "vegplan.cli_common",
                      "vegplan.__main__")),
]
FACADE = "vegplan"  # the package's own __init__: re-exports the public API, sits above what it re-exports


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def import_graph() -> dict[str, set[str]]:
    """Each module of ``vegplan/`` and the modules of ``vegplan/`` it imports (anywhere in it)."""
    files = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for mod, path in files.items():
        package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                deps.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                for a in node.names:  # `from pkg import submodule` imports the submodule
                    deps.add(f"{target}.{a.name}" if f"{target}.{a.name}" in files else target)
        graph[mod] = {d for d in deps if d in files and d != mod}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def layer_of(mod: str) -> int:
    best = (-1, -1)
    for rank, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            exact = p.endswith("$")
            if (mod == p.rstrip("$") or not exact and mod.startswith(p + ".")) and len(p) > best[0]:
                best = (len(p), rank)
    return best[1]


def test_the_graph_reader_sees_cycles_and_lazy_imports(tmp_path, monkeypatch):
    """The checks below can fail: a two-module cycle through a function-level import is found."""
    pkg = tmp_path / "vegplan"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from .b import x\n")
    (pkg / "b.py").write_text("def x():\n    from vegplan.a import y\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", pkg)
    g = import_graph()
    assert g == {"vegplan": set(), "vegplan.a": {"vegplan.b"}, "vegplan.b": {"vegplan.a"}}
    assert cycles(g) == [["vegplan.a", "vegplan.b"]]


def test_no_import_cycle_inside_vegplan():
    found = cycles(import_graph())
    assert not found, "import cycles: " + "; ".join(" <-> ".join(c) for c in found)


def test_every_module_has_a_layer():
    unplaced = sorted(m for m in import_graph() if m != FACADE and layer_of(m) < 0)
    assert not unplaced, f"modules in no layer of tests/test_layering.py: {unplaced}"


def test_layers_only_import_downward():
    """Values and cost model; geometry; scenario and costmap; registry and planners; mission;
    bench and bridges; pictures; command line. Nothing imports the command line's entry module
    ``vegplan.cli`` but ``python -m`` (its helpers are in ``vegplan.cli.common``)."""
    graph = import_graph()
    upward = []
    for mod, deps in sorted(graph.items()):
        if mod == FACADE:
            continue
        for d in sorted(deps):
            if d == FACADE:
                continue
            if layer_of(d) > layer_of(mod):
                upward.append(f"{mod} ({LAYERS[layer_of(mod)][0]}) -> {d} ({LAYERS[layer_of(d)][0]})")
    assert not upward, "imports that reach up a layer:\n" + "\n".join(upward)
    importers = sorted(m for m, deps in graph.items()
                       if "vegplan.cli" in deps and m not in ("vegplan.__main__", "vegplan.cli.__main__"))
    assert not importers, f"only vegplan.__main__ may import vegplan.cli: {importers}"


def test_the_facade_stays_below_the_mission():
    """``import vegplan`` gives the cost model, scenarios, costmaps and the registry, not the
    mission, the bench or the pictures."""
    top = max(layer_of(d) for d in import_graph()[FACADE])
    assert LAYERS[top][0] == "registry and planners"


@pytest.mark.parametrize("module", ["mcap", "mcap_ros2", "pyproj", "yaml", "PIL"])
def test_format_libraries_stay_in_the_bridges_and_map_readers(module):
    pattern = re.compile(rf"^\s*(import {module}\b|from {module}\b)", re.M)
    allowed = ("vegplan/bridges/", "vegplan/maps/")
    offenders = [str(p.relative_to(ROOT)) for p in PACKAGE.rglob("*.py")
                 if pattern.search(p.read_text()) and not str(p.relative_to(ROOT)).startswith(allowed)]
    assert not offenders


def test_importing_vegplan_and_the_bridges_loads_no_format_library():
    """They load when used (yaml is left out: numba imports it when it is installed)."""
    code = ("import sys, vegplan, vegplan.costmap, vegplan.bridges.nav2, vegplan.bridges.record, vegplan.maps.gis;"
            "import vegplan.maps.nav2, vegplan.cli.export, vegplan.mission, vegplan.plot.mission;"
            "print(sorted(m for m in ('mcap', 'mcap_ros2', 'pyproj', 'PIL', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == "[]"
