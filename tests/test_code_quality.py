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


MAX_COMPLEXITY = 25  # radon's cyclomatic complexity of any one function (nested functions apart)


def test_no_function_is_too_complex():
    """No function, method or compiled kernel of the package has a cyclomatic complexity above
    :data:`MAX_COMPLEXITY` (radon's count, as the maintainers measure it)."""
    pytest.importorskip("radon")
    from radon.complexity import cc_visit
    from radon.visitors import Class

    too_complex = []
    for path in sorted((ROOT / "vegplan").rglob("*.py")):
        for block in cc_visit(path.read_text(encoding="utf-8")):
            for b in [block, *block.methods] if isinstance(block, Class) else [block]:
                if not isinstance(b, Class) and b.complexity > MAX_COMPLEXITY:
                    too_complex.append(f"{path.relative_to(ROOT)}:{b.lineno} {b.fullname} ({b.complexity})")
    assert not too_complex, "functions above complexity 25:\n" + "\n".join(too_complex)


def test_the_complexity_check_can_fail():
    pytest.importorskip("radon")
    from radon.complexity import cc_visit

    branches = "\n".join(f"    if x == {i}:\n        return {i}" for i in range(MAX_COMPLEXITY + 1))
    (block,) = cc_visit(f"def f(x):\n{branches}\n    return -1\n")
    assert block.complexity > MAX_COMPLEXITY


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
