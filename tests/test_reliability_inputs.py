"""Issue 10: no traceback on any input. Generated hostile inputs (hypothesis) against the scenario,
GeoJSON and belief readers, the belief update, the library API edges and the command line.

Each generator is built to reach the hostile cases (numbers at the edges of float, integers too
large for one, wrong types, deep nesting, NUL bytes, unknown keys, empty names), and every test
counts what it generated and how it was handled in ``COUNTS``; run with ``-s`` to see them.
"""

from __future__ import annotations

import collections
import contextlib
import io
import json
import math
import os
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from vegplan.beliefs import BeliefDB, BeliefFileError, InstanceCosts, bayes_update
from vegplan.errors import ScenarioError
from vegplan.scenario import parse_scenario, read_geojson_obstacles

COUNTS: collections.Counter[str] = collections.Counter()
FAST = settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck))


@pytest.fixture(scope="module", autouse=True)
def _report_counts():
    yield
    sys.stderr.write("\nreliability fuzz counts: " + json.dumps(dict(sorted(COUNTS.items()))) + "\n")


# -- hostile values --------------------------------------------------------------------------

EDGE_FLOATS = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1e-200, 1e-12, 1.0, 254.0, 254.0000001,
               1e7, 1e7 + 1, 1e15, 1e154, 1e300, 1.7976931348623157e308, -1.7976931348623157e308,
               math.inf, -math.inf, math.nan]
HUGE_INTS = [2**53 + 1, 2**63, 2**64, 10**308, 10**309, 10**400, -(10**400)]


def deep(n: int, leaf: object = 1, kind: str = "list") -> object:
    v = leaf
    for _ in range(n):
        v = [v] if kind == "list" else {"k": v}
    return v


hostile_scalar = st.one_of(
    st.sampled_from(EDGE_FLOATS), st.sampled_from(HUGE_INTS), st.floats(allow_nan=True, allow_infinity=True),
    st.integers(), st.booleans(), st.none(),
    st.text(max_size=8), st.sampled_from(["", "\x00", "a\x00b", "nan", "1e999", "\n", " ", "#zzzzzz"]),
)
hostile_value = st.one_of(
    hostile_scalar,
    st.lists(hostile_scalar, max_size=4),
    st.dictionaries(st.text(max_size=4), hostile_scalar, max_size=3),
    st.integers(1, 60).map(lambda n: deep(n)),
    st.integers(1, 60).map(lambda n: deep(n, kind="dict")),
)


def base_scenario() -> dict:
    return {
        "name": "fuzz", "resolution": 0.5,
        "bounds": {"xmin": 0.0, "ymin": 0.0, "xmax": 10.0, "ymax": 6.0},
        "start": {"x": 1.0, "y": 3.0}, "goal": {"x": 9.0, "y": 3.0, "yaw": 0.0},
        "types": {"grass": {"prior_mean": 20.0, "prior_std": 15.0, "true_slowdown_mean": 0.1, "color": "#7cb342"},
                  "rock": {"prior_mean": 240.0, "prior_std": 10.0, "true_slowdown_mean": 1.0}},
        "obstacles": [{"type": "grass", "polygon": [[3.0, 2.0], [5.0, 2.0], [5.0, 4.0], [3.0, 4.0]]},
                      {"id": "r1", "type": "rock", "circle": {"center": [7.0, 1.0], "radius": 0.5}}],
    }


def paths_of(d: object, prefix: tuple = ()) -> list[tuple]:
    """Every key path into a nested dict/list structure."""
    out = [prefix] if prefix else []
    if isinstance(d, dict):
        for k, v in d.items():
            out += paths_of(v, prefix + (k,))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            out += paths_of(v, prefix + (i,))
    return out


@st.composite
def mutated(draw, base_fn=base_scenario):
    """A valid structure with 1-3 hostile mutations: a value replaced, an unknown key added, a
    key removed, or a table key renamed (empty type names, NUL in names)."""
    d = base_fn()
    kinds = []
    for _ in range(draw(st.integers(1, 3))):
        paths = paths_of(d)
        if not paths:  # every key removed already: nothing left to mutate
            break
        path = draw(st.sampled_from(paths))
        parent = d
        for k in path[:-1]:
            parent = parent[k]
        kind = draw(st.sampled_from(["replace", "replace", "unknown_key", "remove", "rename"]))
        last = path[-1]
        if kind == "replace":
            parent[last] = draw(hostile_value)
        elif kind == "unknown_key" and isinstance(parent, dict):
            parent[draw(st.sampled_from(["yaw_rad", "colour", "radius_m", "extra", "", "\x00"]))] = 1.0
        elif kind == "remove" and isinstance(parent, dict):
            del parent[last]
        elif kind == "rename" and isinstance(parent, dict):
            parent[draw(st.sampled_from(["", " ", "\x00", "grass ", "a" * 500]))] = parent.pop(last)
        else:
            kind = "replace"
            parent[last] = draw(hostile_value)
        kinds.append(kind)
    return d, kinds


def one_line_naming(msg: str, source: str) -> bool:
    return "\n" not in msg and msg.startswith(source) and len(msg) < 2000


# -- scenarios --------------------------------------------------------------------------------

@FAST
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


@FAST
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


# -- GeoJSON ----------------------------------------------------------------------------------

def base_geojson() -> dict:
    return {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"type": "grass", "id": "g"},
         "geometry": {"type": "Polygon", "coordinates": [[[1, 1], [2, 1], [2, 2], [1, 2], [1, 1]]]}},
        {"type": "Feature", "properties": {"type": "grass"},
         "geometry": {"type": "MultiPolygon", "coordinates": [[[[3, 3], [4, 3], [4, 4], [3, 3]]]]}}]}


@FAST
@given(mutated(base_geojson))
def test_hostile_geojson_reads_or_fails_with_a_named_scenario_error(tmp_path_factory, case):
    data, _ = case
    COUNTS["geojson structures generated"] += 1
    p = tmp_path_factory.mktemp("g") / "veg.geojson"
    p.write_text(json.dumps(data, allow_nan=True))
    try:
        obs = read_geojson_obstacles(p, ["grass", "bush"])
        COUNTS["geojson structures accepted"] += 1
        assert all(o.type in ("grass", "bush") and len(o.vertices) >= 3 for o in obs)
    except ScenarioError as e:
        COUNTS["geojson structures refused cleanly"] += 1
        assert one_line_naming(str(e), str(p)), str(e)


def test_geojson_type_that_is_a_list_is_refused(tmp_path):
    d = base_geojson()
    d["features"][0]["properties"]["type"] = ["grass"]
    p = tmp_path / "v.geojson"
    p.write_text(json.dumps(d))
    with pytest.raises(ScenarioError, match=r"features\[0\].properties.type"):
        read_geojson_obstacles(p, ["grass"])


# -- belief files -----------------------------------------------------------------------------

def base_beliefs() -> dict:
    return {"format": "vegplan-beliefs", "version": 1,
            "types": {"grass": {"mean": 20.0, "std": 15.0, "observations": 2}, "tree": {"mean": 250.0, "std": 6.0}}}


json_values = st.recursive(st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=5)),
                           lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=5), c, max_size=3),
                           max_leaves=12)


@FAST
@given(st.one_of(mutated(base_beliefs), json_values.map(lambda v: (v, ["random"]))))
def test_hostile_belief_files_load_or_fail_with_a_named_error(tmp_path_factory, case):
    data, _ = case
    COUNTS["belief structures generated"] += 1
    p = tmp_path_factory.mktemp("b") / "beliefs.json"
    p.write_text(json.dumps(data, allow_nan=True))
    try:
        db = BeliefDB.load(p)
        COUNTS["belief structures accepted"] += 1
        for b in db.values():  # what loads can be updated
            m, s = bayes_update(b.mean, b.std, 254.0)
            assert math.isfinite(m) and math.isfinite(s)
    except BeliefFileError as e:
        COUNTS["belief structures refused cleanly"] += 1
        assert one_line_naming(str(e), str(p)), str(e)


@pytest.mark.parametrize("text", ["[" * 100_000 + "]" * 100_000, '{"a":' * 50_000 + "1" + "}" * 50_000,
                                  '{"format": "vegplan-beliefs", "version": 1, "types": {"": {"mean": 1, "std": 1}}}',
                                  "9" * 5000])
def test_deep_or_degenerate_belief_json_is_refused(tmp_path, text):
    p = tmp_path / "b.json"
    p.write_text(text)
    with pytest.raises(BeliefFileError, match=str(p)):
        BeliefDB.load(p)


def test_non_utf8_belief_file_is_a_clear_error(tmp_path):
    p = tmp_path / "b.json"
    p.write_bytes(b'{"format": "\xff"}')
    with pytest.raises(BeliefFileError, match="not a UTF-8 text file"):
        BeliefDB.load(p)


# -- files that cannot be input files ----------------------------------------------------------

@pytest.fixture
def special_paths(tmp_path):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    big = tmp_path / "big.toml"
    with open(big, "wb") as fh:  # sparse: 300 MiB on paper, nothing on disk
        fh.truncate(300 * 2**20)
    folder = tmp_path / "dir.toml"
    folder.mkdir()
    return {"FIFO": fifo, "a device": Path("/dev/zero"), "larger than": big, "folder": folder,
            "NUL": str(tmp_path / "a\x00b.toml")}


def test_special_files_are_refused_before_reading(special_paths):
    from vegplan.scenario import load_scenario

    for needle, path in special_paths.items():
        COUNTS["special input files generated"] += 3
        with pytest.raises(ScenarioError, match=needle):
            load_scenario(path)
        with pytest.raises(BeliefFileError, match=needle):
            BeliefDB.load(path)
        with pytest.raises(ScenarioError, match=needle):
            read_geojson_obstacles(path, ["grass"])
        COUNTS["special input files refused cleanly"] += 3


# -- the belief update -----------------------------------------------------------------------

finite = st.floats(allow_nan=False, allow_infinity=False)
sigma = st.one_of(st.floats(min_value=0.0, allow_infinity=False), st.sampled_from([0.0, 5e-324, 1e-200, 1e300]))


def exact_update(m, s, o, t):
    """The seed's equations in exact rational arithmetic (the independent reference): the
    posterior mean, and the posterior variance as a Fraction."""
    pm, po = 1 / Fraction(s) ** 2, 1 / Fraction(t) ** 2
    return float((Fraction(m) * pm + Fraction(o) * po) / (pm + po)), 1 / (pm + po)


@settings(max_examples=400, deadline=None)
@given(finite, sigma, finite, st.one_of(st.none(), sigma))
def test_bayes_update_never_raises_on_finite_inputs_and_matches_exact_arithmetic(m, s, o, t):
    COUNTS["bayes_update inputs generated"] += 1
    pm, ps = bayes_update(m, s, o, t)
    COUNTS["bayes_update inputs handled"] += 1
    assert math.isfinite(pm) and math.isfinite(ps) and ps >= 0
    assert min(m, o) <= pm <= max(m, o)
    tt = s / 2 if t is None else t
    assume(s > 0 and tt > 0)
    assert ps <= min(s, tt) * (1 + 1e-12)
    ref_m, ref_var = exact_update(m, s, o, tt)
    assert math.isclose(pm, ref_m, rel_tol=1e-9, abs_tol=1e-300 + 1e-12 * max(abs(m), abs(o)))
    if ps > 1e-150:  # below, the exact variance is under the float range and only ps >= 0 is checked
        assert math.isclose(Fraction(ps) ** 2 / ref_var, 1, rel_tol=1e-9)


# -- library API edges -----------------------------------------------------------------------

@FAST
@given(st.one_of(hostile_value, st.lists(hostile_scalar, min_size=2, max_size=3), st.sampled_from(["12", b"12"])))
def test_as_pose_accepts_only_two_or_three_finite_numbers(value):
    from vegplan.types import as_pose

    COUNTS["poses generated"] += 1
    try:
        p = as_pose(value)
    except ValueError as e:
        COUNTS["poses refused cleanly"] += 1
        assert "\n" not in str(e)
        return
    assert not isinstance(value, (str, bytes)) and len(value) in (2, 3)
    assert all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    assert all(math.isfinite(v) for v in (p.x, p.y, p.yaw))


@FAST
@given(st.one_of(st.lists(st.one_of(st.integers(-2**70, 2**70), st.integers(-1, 5), st.floats(-10, 10)),
                          min_size=1, max_size=4),
                 st.lists(st.booleans(), min_size=1, max_size=3)))
def test_set_costs_refuses_float_and_out_of_range_indices(rows):
    from vegplan.costs import GridCostField

    COUNTS["set_costs index lists generated"] += 1
    f = GridCostField(np.zeros((4, 4)))
    valid = all(type(r) is int and 0 <= r < 4 for r in rows)
    try:
        f.set_costs(rows, [0] * len(rows), 10.0)
    except ValueError:
        COUNTS["set_costs index lists refused cleanly"] += 1
        assert not valid
        return
    assert valid
    assert all(f.costs[r, 0] == 10.0 for r in rows)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -1.0, 255.0])
def test_nan_or_out_of_range_instance_costs_are_refused(bad):
    from vegplan.beliefs import Belief

    db = BeliefDB({"g": Belief(10.0, 1.0)})
    with pytest.raises(ValueError, match="instance costs"):
        InstanceCosts(db, ("g", "g"), np.array([1.0, bad]))


@pytest.mark.parametrize("index", [1.5, True, "0", -1, 2])
def test_observe_refuses_non_integer_or_out_of_range_indices(index):
    from vegplan.beliefs import Belief

    state = InstanceCosts(BeliefDB({"g": Belief(10.0, 1.0)}), ("g", "g"), np.array([1.0, 2.0]))
    with pytest.raises((TypeError, IndexError)):
        state.observe(index, 50.0, np.random.default_rng(0))


def test_costmap_update_refuses_negative_obstacle_indices():
    import vegplan

    s = vegplan.load_scenario("boxed_in")
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(0))
    cm = vegplan.costmap_for(s, state)
    with pytest.raises(ValueError):
        cm.update(state, changed=[-1])


# -- the command line ------------------------------------------------------------------------

def cli(*argv: str) -> tuple[int, str, str]:
    from vegplan.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()


option_values = st.one_of(
    st.sampled_from(["true", "false", "yes", "no", "1", "0", "maybe", "TRUE", "nan", "NaN", "Infinity", "-Infinity",
                     "1e308", "1e-308", "-1", "0.5", "2", "1e999", "9" * 5000, "[" * 5000, "[1, 2]", '{"a": 1}',
                     '"auto"', "auto", "null", "", "\x01", "1.0", "18446744073709551616", "-0"]),
    st.floats().map(repr), st.integers().map(str), st.text(max_size=6)
)
planner_options = {"astar": ["heuristic_weight", "seed", "bogus"],
                   "dstar_lite": ["heuristic_weight", "restart_fraction", "settle_all", "time_limit"]}


@settings(max_examples=120, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.sampled_from(sorted(planner_options)), st.data())
def test_hostile_planner_options_give_an_answer_or_one_line(planner, data):
    opts = data.draw(st.lists(st.tuples(st.sampled_from(planner_options[planner]), option_values), max_size=2))
    COUNTS["CLI planner options generated"] += 1
    argv = ["plan", "boxed_in", "--planner", planner]
    for k, v in opts:
        argv += ["-o", f"{k}={v}"]
    code, out, err = cli(*argv)
    assert code in (0, 1, 2), (argv, code, err)
    if code == 2:
        assert out == "" and err.count("\n") == 1 and err.startswith("vegplan: error: "), err
        COUNTS["CLI planner options refused in one line"] += 1
    else:
        assert "Traceback" not in err
        COUNTS["CLI planner options accepted"] += 1


@pytest.mark.parametrize("value, ok", [("true", True), ("yes", True), ("1", True), ("false", True), ("no", True),
                                       ("0", True), ("maybe", False), ("2", False), ("nan", False)])
def test_boolean_options_are_strict(value, ok):
    code, out, err = cli("plan", "boxed_in", "--planner", "dstar_lite", "-o", f"settle_all={value}")
    assert (code in (0, 1)) == ok, err
    if not ok:
        assert "settle_all must be true or false" in err


cli_tokens = st.sampled_from(["plan", "run", "plugins", "scenarios", "boxed_in", "no-such", "--planner", "astar",
                              "--seed", "-1", "99999999999999999999999", "1.5", "--json", "--plot", "x.txt",
                              "/no/such/dir/x.png", "--beliefs", "/dev/zero", "--bogus", "-o", "=", "k=v",
                              "--time-limit", "nan", "0", "--sim", "kinematic", "--no-plot", "-q", "--", "-v"])


@settings(max_examples=120, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.lists(cli_tokens, max_size=6))
def test_any_argv_gives_a_documented_exit_code_and_at_most_one_error_line(argv):
    assume(not ("run" in argv[:1] and "--no-plot" not in argv))  # a mission writes mission.png here
    assume(not (argv[:1] == ["run"] and "kinematic" not in argv))  # keep to the fast simulator
    COUNTS["CLI argument lists generated"] += 1
    code, out, err = cli(*argv)
    assert code in (0, 1, 2), (argv, code, err)
    assert "Traceback" not in err
    if code == 2:
        assert err.count("\n") == 1 and err.startswith("vegplan: error: "), (argv, err)
    COUNTS["CLI argument lists handled"] += 1


def test_internal_error_is_exit_3_in_one_line_and_the_traceback_only_with_debug(monkeypatch):
    import vegplan.cli as cli_mod

    def boom(args):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(cli_mod, "cmd_scenarios", boom)
    code, out, err = cli("scenarios")
    assert code == cli_mod.ExitCode.INTERNAL_ERROR == 3
    assert err.count("\n") == 1 and "internal error: ZeroDivisionError: float division by zero" in err
    code, out, err = cli("scenarios", "--debug")
    assert code == 3 and "Traceback" in err and "boom" in err
    monkeypatch.setenv("VEGPLAN_DEBUG", "1")
    code, out, err = cli("scenarios")
    assert code == 3 and "Traceback" in err


def test_argparse_mistakes_are_one_line():
    for argv in (["plan"], ["--bogus"], ["plan", "boxed_in", "--seed", "x"], [], ["nope"]):
        code, out, err = cli(*argv)
        assert code == 2 and err.count("\n") == 1 and "usage:" not in err, (argv, err)


def test_help_still_exits_0():
    code, out, err = cli("plan", "--help")
    assert code == 0 and "usage:" in out


def test_a_failed_plot_still_prints_the_result_and_exits_4(monkeypatch, tmp_path):
    import errno

    import vegplan._io as io_mod

    real_fsync = os.fsync

    def full_disk(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(io_mod.os, "fsync", full_disk)
    png = tmp_path / "p.png"
    code, out, err = cli("plan", "boxed_in", "--plot", str(png))
    monkeypatch.setattr(io_mod.os, "fsync", real_fsync)
    assert code == 4 and "status     exact" in out and "picture" not in out
    assert err.count("\n") == 1 and f"cannot write {png}: No space left on device" in err
    assert list(tmp_path.iterdir()) == []  # no half-written picture, no temporary left behind


def test_write_failures_name_the_target_not_the_temporary(tmp_path):
    from vegplan._io import atomic_write
    from vegplan.errors import OutputFileError

    target = tmp_path / "no-such-dir" / "beliefs.json"
    with pytest.raises(OutputFileError) as e:
        atomic_write(target, lambda fh: fh.write(b"x"))
    assert str(e.value).startswith(f"cannot write {target}:") and ".tmp" not in str(e.value)
    (tmp_path / "d").mkdir()
    with pytest.raises(OutputFileError, match=f"cannot write {tmp_path / 'd'}"):
        atomic_write(tmp_path / "d", lambda fh: fh.write(b"x"))
    assert [p.name for p in tmp_path.iterdir()] == ["d"]


def test_belief_types_the_scenario_lacks_are_warned_with_did_you_mean(tmp_path):
    from vegplan.beliefs import Belief

    p = tmp_path / "b.json"
    BeliefDB({"gras": Belief(30.0, 5.0), "cactus": Belief(100.0, 5.0)}).save(p)
    code, out, err = cli("plan", "boxed_in", "--beliefs", str(p))
    assert code in (0, 1)
    assert "'gras' (did you mean 'grass'?)" in err and "'cactus'" in err and err.count("\n") == 1


def test_figure_size_is_bounded_whatever_the_aspect_ratio(tmp_path):
    import struct

    from vegplan.costs import GridCostField
    from vegplan.plot.mission import plot_plan

    d = base_scenario()
    d.update(bounds={"xmin": 0.0, "ymin": 0.0, "xmax": 1.0, "ymax": 2000.0}, resolution=1.0,
             start={"x": 0.5, "y": 0.5}, goal={"x": 0.5, "y": 1999.0}, obstacles=[])
    s = parse_scenario(d, "tall.toml")
    png = tmp_path / "tall.png"
    plot_plan(png, s, GridCostField(np.zeros(s.grid_shape)), [])
    width, height = struct.unpack(">II", png.read_bytes()[16:24])
    assert width * height < 4000 * 4000, (width, height)


@pytest.mark.parametrize("raw", ["9" * 5000, "[" * 5000])
def test_bench_planner_options_read_values_as_the_plan_command_does(raw):
    """``vegplan bench -o LABEL.key=value`` parses values like ``-o key=value`` of ``plan``: digits
    or nesting beyond the JSON decoder's limits stay a string (they raised a bare ValueError)."""
    from vegplan.bench.request import parse_planners
    from vegplan.cli import parse_options

    (entry,) = parse_planners("astar", [f"astar.x={raw}"])
    assert entry.option_dict == parse_options([f"x={raw}"]) == {"x": raw}
