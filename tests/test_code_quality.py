"""The code stays free of the mistakes linters catch (unused or shadowed names, undefined names)
and type-checks: cheap guards that run with every test run."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_pyflakes_clean():
    ruff = shutil.which("ruff") or str(Path(sys.executable).with_name("ruff"))
    if not Path(ruff).exists():
        pytest.skip("ruff is not installed (it comes with the 'test' extra)")
    out = subprocess.run([ruff, "check", "--select", "F", "--quiet", "vegplan", "tests", "benchmarks", "scripts"],
                         cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


@pytest.mark.slow  # mypy from a cold cache, as on a clean clone
def test_mypy_clean():
    pytest.importorskip("mypy")
    out = subprocess.run([sys.executable, "-m", "mypy", "vegplan"], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


@pytest.mark.parametrize("module, allowed", [
    ("fcl", "vegplan/geometry/"),
    ("ompl", "vegplan/plugins/ompl_rrtstar/"),
    ("pybullet", "vegplan/sim/"),
    ("matplotlib", ("vegplan/plot/", "vegplan/colors.py")),
])
def test_heavy_imports_stay_in_their_place(module, allowed):
    """DESIGN's layering: only geometry imports fcl, only the OMPL plugin imports ompl, only the
    simulators import pybullet, only the plotting edge imports matplotlib (and the colour check,
    for a colour name that is not hex)."""
    import re

    pattern = re.compile(rf"^\s*(import {module}\b|from {module}\b)", re.M)
    offenders = [str(p.relative_to(ROOT)) for p in (ROOT / "vegplan").rglob("*.py")
                 if pattern.search(p.read_text()) and not str(p.relative_to(ROOT)).startswith(allowed)]
    assert not offenders, f"{module} imported outside {allowed}: {offenders}"
