"""The format libraries are imported only inside vegplan/bridges/, and importing the core does
not load them."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("module", ["mcap", "mcap_ros2", "pyproj", "yaml", "PIL"])
def test_format_libraries_stay_in_the_bridges(module):
    pattern = re.compile(rf"^\s*(import {module}\b|from {module}\b)", re.M)
    offenders = [str(p.relative_to(ROOT)) for p in (ROOT / "vegplan").rglob("*.py")
                 if pattern.search(p.read_text()) and not str(p.relative_to(ROOT)).startswith("vegplan/bridges/")]
    assert not offenders


def test_importing_vegplan_and_the_bridges_loads_no_format_library():
    """They load when used (yaml is left out: numba imports it when it is installed)."""
    code = ("import sys, vegplan, vegplan.costmap, vegplan.bridges.nav2, vegplan.bridges.record, vegplan.bridges.gis;"
            "import vegplan.bridges.cli;"
            "print(sorted(m for m in ('mcap', 'mcap_ros2', 'pyproj', 'PIL') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == "[]"
