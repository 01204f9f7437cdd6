"""The scenario loader on hostile input: generated structures (hypothesis) and raw files load or fail
with one ScenarioError line naming the file; what loads is usable (a grid, priors that update);
unknown keys, unusable numbers and colours matplotlib cannot read are refused; map files a
scenario names that cannot be read are one-line errors on the command line.
"""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vegplan.beliefs import InstanceCosts
from vegplan.errors import ScenarioError
from vegplan.scenario import parse_scenario

from ..hostile import COUNTS, SCENARIO, base_scenario, cli, examples, mutated, one_line_naming, user_error, within


@examples(150)
@given(mutated())
def test_hostile_scenarios_load_or_fail_with_a_named_scenario_error(case):
    data, kinds = case
    COUNTS["scenario structures generated"] += 1
    try:
        s = parse_scenario(data, "fuzz.toml")
    except ScenarioError as e:
        COUNTS["scenario structures refused cleanly"] += 1
        assert one_line_naming(str(e), "fuzz.toml"), str(e)
        return
    COUNTS["scenario structures accepted"] += 1
    # what is accepted is usable: a grid of cells whose centres are distinct, priors that update
    rows, cols = s.grid_shape
    assert rows >= 1 and cols >= 1
    x0, x1 = s.bounds[0] + 0.5 * s.resolution, s.bounds[0] + 1.5 * s.resolution
    assert x1 > x0 and math.isfinite(x1)
    assert 0 <= s.footprint_radius <= math.hypot(s.bounds[2] - s.bounds[0], s.bounds[3] - s.bounds[1])
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(0))
    for i in range(len(s.obstacles)):
        state, _ = state.observe(i, 254.0, np.random.default_rng(1))
        assert all(math.isfinite(b.mean) and math.isfinite(b.std) for b in state.beliefs.values())


@pytest.mark.parametrize("table, key", [("bounds", "zmax"), ("start", "yaw_rad"), ("goal", "theta")])
def test_unknown_keys_in_pose_and_bounds_tables_are_errors(table, key):
    d = base_scenario()
    d[table][key] = 1.57
    with pytest.raises(ScenarioError, match=f"{table}: unknown keys \\['{key}'\\]"):
        parse_scenario(d, "s.toml")
    d = base_scenario()
    d["obstacles"][1]["circle"]["segments"] = 8
    with pytest.raises(ScenarioError, match=r"circle: unknown keys \['segments'\]"):
        parse_scenario(d, "s.toml")


@pytest.mark.parametrize("field, value, needle", [
    ("resolution", 1e300, "resolution"), ("resolution", 1e-300, "resolution"),
    ("footprint_radius", 1e308, "footprint_radius"), ("resolution", 10**400, "too large"),
    ("bounds.xmax", 1e20, "bounds.xmax"), ("types.grass.prior_mean", 10**400, "too large"),
])
def test_numbers_that_parse_but_cannot_be_used_are_refused(field, value, needle):
    d = base_scenario()
    *parents, last = field.split(".")
    t = d
    for k in parents:
        t = t[k]
    t[last] = value
    with pytest.raises(ScenarioError, match=needle):
        parse_scenario(d, "s.toml")


def test_tiny_prior_std_is_usable():
    d = base_scenario()
    d["types"]["grass"]["prior_std"] = 1e-200
    s = parse_scenario(d, "s.toml")
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(0))
    state, _ = state.observe(0, 100.0, np.random.default_rng(1))
    b = state.beliefs["grass"]
    assert math.isfinite(b.mean) and 20.0 <= b.mean <= 100.0 and 0.0 <= b.std <= 1e-200


@examples(150)
@given(st.one_of(st.text(max_size=12), st.sampled_from(
    ["red", "olivedrab", "tab:green", "xkcd:moss green", "C3", "0.4", "none", "#abc", "#abcd", "#aabbcc",
     "#aabbccdd", "#abcde", "#ggg", "1.5", "-0.1", "reddish", "Red", " red", "#", "rgb(1,2,3)"])))
def test_colours_are_refused_at_load_exactly_when_matplotlib_cannot_read_them(colour):
    from matplotlib.colors import is_color_like  # the reference

    COUNTS["colours generated"] += 1
    d = base_scenario()
    d["types"]["grass"]["color"] = colour
    try:
        expected = bool(is_color_like(colour))
    except Exception:
        expected = False
    try:
        parse_scenario(d, "s.toml")
        ok = True
    except ScenarioError as e:
        assert "types.grass.color" in str(e)
        ok = False
    COUNTS["colours handled as matplotlib does"] += ok == expected
    assert ok == expected, colour


def scenario_text(body: str) -> str:
    return ('resolution = 0.5\n[bounds]\nxmin = 0.0\nymin = 0.0\nxmax = 10.0\nymax = 6.0\n'
            '[start]\nx = 1.0\ny = 3.0\n[goal]\nx = 9.0\ny = 3.0\n'
            '[types.grass]\nprior_mean = 20.0\nprior_std = 15.0\ntrue_slowdown_mean = 0.1\n' + body)


raw_files = st.one_of(
    st.binary(max_size=200),
    st.integers(1, 200_000).map(lambda n: scenario_text("x = " + "[" * n + "]" * n + "\n").encode()),
    st.integers(1, 200_000).map(lambda n: scenario_text("x = " + "{a=" * n + "1" + "}" * n + "\n").encode()),
    st.integers(4300, 20_000).map(lambda n: scenario_text("resolution2 = " + "9" * n + "\n").encode()),
    st.text(max_size=200).map(lambda t: scenario_text(t).encode("utf-8", "surrogatepass")),
    st.sampled_from([b"\x00" * 10, scenario_text("").encode() + b"\x00", b"\xff\xfe", scenario_text("").encode()]),
)


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(raw_files)
def test_hostile_scenario_files_load_or_fail_cleanly(tmp_path_factory, raw):
    from vegplan.scenario import load_scenario

    COUNTS["scenario files generated"] += 1
    p = tmp_path_factory.mktemp("s") / "s.toml"
    p.write_bytes(raw)
    try:
        load_scenario(p)
        COUNTS["scenario files accepted"] += 1
    except ScenarioError as e:
        COUNTS["scenario files refused cleanly"] += 1
        assert one_line_naming(str(e), str(p)), str(e)


@pytest.mark.parametrize("key", ["static_map", "vegetation_geojson"])
@pytest.mark.parametrize("kind", ["fifo", "device", "folder"])
def test_special_files_named_by_a_scenario_are_one_line_errors_on_the_command_line(tmp_path, special_files,
                                                                                   key, kind):
    extra = f"{key} = {json.dumps(special_files[kind])}"
    if key == "vegetation_geojson":
        extra += '\nvegetation_crs = "EPSG:4326"\n[frame]\nkind = "local"\norigin_lonlat = [8.6, 47.4]'
    p = tmp_path / "s.toml"
    p.write_text(SCENARIO.format(extra=extra))
    COUNTS["scenario special map files generated"] += 1
    with within(20):
        code, out, err = cli("plan", str(p))
    assert user_error(code, out, err, str(p), key), err
    COUNTS["scenario special map files refused in one line"] += 1


def test_builtin_scenarios_load_without_warnings():
    from vegplan import load_scenario
    from vegplan.scenario import builtin_scenarios

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for name in builtin_scenarios():
            load_scenario(name)
