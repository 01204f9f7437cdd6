import json
import math

import numpy as np
import pytest
import scipy.ndimage as ndi

from vegplan import ScenarioError, builtin_scenarios, costmap_for, load_scenario
from vegplan.costs import LETHAL
from vegplan.scenario import read_geojson_obstacles

MINIMAL = """
name = "mini"
resolution = 0.5
[bounds]
xmin = 0.0
ymin = 0.0
xmax = 10.0
ymax = 6.0
[start]
x = 1.0
y = 3.0
[goal]
x = 9.0
y = 3.0
yaw = 1.0
[types.grass]
prior_mean = 20.0
prior_std = 15.0
true_slowdown_mean = 0.1
[types.tree]
prior_mean = 250.0
prior_std = 6.0
true_slowdown_mean = 1.0
[[obstacles]]
id = "g"
type = "grass"
polygon = [[4.0, 0.0], [6.0, 0.0], [6.0, 6.0], [4.0, 6.0]]
[[obstacles]]
type = "tree"
circle = { center = [2.0, 5.0], radius = 0.3 }
"""


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_minimal_scenario(tmp_path):
    s = load_scenario(write(tmp_path, MINIMAL))
    assert s.name == "mini" and s.grid_shape == (12, 20) and s.goal.yaw == 1.0
    assert [o.id for o in s.obstacles] == ["g", "tree-1"]
    assert s.types["tree"].solid and not s.types["grass"].solid
    assert len(s.obstacles[1].vertices) == 32
    assert s.obstacles[1].polygon.area == pytest.approx(math.pi * 0.09, rel=0.01)
    assert s.prior_beliefs()["grass"].mean == 20.0


def edit(text, old, new):
    assert old in text
    return text.replace(old, new, 1)


@pytest.mark.parametrize("old, new, match", [
    ("polygon = [[4.0, 0.0], [6.0, 0.0], [6.0, 6.0], [4.0, 6.0]]",
     "polygon = [[4.0, 0.0], [6.0, 6.0], [6.0, 0.0], [4.0, 6.0]]", r"obstacles\[0\] \(id 'g'\)\.polygon: polygon is not simple"),
    ("polygon = [[4.0, 0.0], [6.0, 0.0], [6.0, 6.0], [4.0, 6.0]]",
     "polygon = [[4.0, 0.0], [5.0, 1.0], [6.0, 2.0]]", "degenerate"),
    ("polygon = [[4.0, 0.0], [6.0, 0.0], [6.0, 6.0], [4.0, 6.0]]",
     "polygon = [[4.0, 0.0], [6.0, 0.0]]", "at least 3"),
    ('type = "grass"\npolygon', 'type = "moss"\npolygon', r"obstacles\[0\] \(id 'g'\)\.type: unknown obstacle type 'moss'"),
    ("x = 1.0\ny = 3.0", "x = -1.0\ny = 3.0", "start: .* outside the bounds"),
    ("x = 9.0\ny = 3.0", "x = 2.0\ny = 5.0", "goal: .* inside solid obstacle 'tree-1'"),
    ("resolution = 0.5", "resolution = nan", "resolution: must be finite"),
    ("resolution = 0.5", 'resolution = "fine"', "resolution: must be a number"),
    ("prior_std = 15.0", "prior_std = -15.0", r"types\.grass\.prior_std: must be >= 0"),
    ("xmax = 10.0\n", "", r"bounds\.xmax: missing"),
    ("[start]\nx = 1.0\ny = 3.0\n", "", "start: missing"),
    ("true_slowdown_mean = 0.1", "true_slowdown_mean = 1.5", r"true_slowdown_mean: must be in \[0, 1\]"),
    ('id = "g"', 'id = "g"\ncolour = "red"', "unknown keys"),
    ("[4.0, 6.0]]", "[4.0, inf]]", "finite"),
    # a radius whose 32-gon collapses: underflow, or rounded into the centre (found by the fuzz test)
    ("radius = 0.3", "radius = 5e-324", r"obstacles\[1\]\.circle\.radius: 5e-324 is too small"),
    ("center = [2.0, 5.0], radius = 0.3", "center = [2.0, 5.0], radius = 1e-9", "circle.radius: 1e-09 is too small"),
    # a NaN first vertex: GEOS refused its ring as not closed, a GEOSException (found by the fuzz test)
    ("polygon = [[4.0, 0.0],", "polygon = [[nan, 0.0],", r"obstacles\[0\] \(id 'g'\)\.polygon\[0\]: .*finite"),
])
def test_validation_names_file_and_item(tmp_path, old, new, match):
    p = write(tmp_path, edit(MINIMAL, old, new))
    with pytest.raises(ScenarioError, match=match) as e:
        load_scenario(p)
    assert str(e.value).startswith(str(p))


def test_duplicate_ids_and_bad_toml(tmp_path):
    text = MINIMAL + '\n[[obstacles]]\nid = "g"\ntype = "grass"\ncircle = { center = [8.0, 1.0], radius = 0.5 }\n'
    with pytest.raises(ScenarioError, match="duplicate id 'g'"):
        load_scenario(write(tmp_path, text))
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(write(tmp_path, "name = ", "bad.toml"))
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "missing.toml")
    with pytest.raises(ScenarioError, match="no built-in scenario 'nope'"):
        load_scenario("nope")
    (tmp_path / "veg.geojson").write_text('{"type": "FeatureCollection", "features": []}')
    with pytest.raises(ScenarioError, match="vegetation_geojson"):
        load_scenario(tmp_path / "veg.geojson")


def geo(features):
    return {"type": "FeatureCollection", "features": features}


def feature(coords, t="grass", **props):
    return {"type": "Feature", "properties": {"type": t, **props}, "geometry": {"type": "Polygon", "coordinates": coords}}


def test_geojson_vegetation(tmp_path):
    ring = [[7.0, 1.0], [8.0, 1.0], [8.0, 2.0], [7.0, 2.0], [7.0, 1.0]]
    multi = {"type": "Feature", "properties": {"type": "grass", "id": "mp"},
             "geometry": {"type": "MultiPolygon", "coordinates": [[[[1, 1], [2, 1], [2, 2], [1, 1]]],
                                                                  [[[3, 3], [4, 3], [4, 4], [3, 3]]]]}}
    (tmp_path / "veg.geojson").write_text(json.dumps(geo([feature([ring], id="patch"), multi])))
    s = load_scenario(write(tmp_path, MINIMAL.replace('resolution = 0.5', 'resolution = 0.5\nvegetation_geojson = "veg.geojson"')))
    assert [o.id for o in s.obstacles] == ["g", "tree-1", "patch", "mp.0", "mp.1"]
    assert s.obstacles[2].vertices == ((7.0, 1.0), (8.0, 1.0), (8.0, 2.0), (7.0, 2.0))


@pytest.mark.parametrize("features, match", [
    ([feature([[[0, 0], [1, 0], [1, 1], [0, 0]]], t="moss")], r"features\[0\]\.properties\.type: unknown obstacle type 'moss'"),
    ([feature([[[0, 0], [1, 1], [1, 0], [0, 1], [0, 0]]])], r"features\[0\]\.geometry: polygon is not simple"),
    ([feature([[[0, 0], [3, 0], [3, 3], [0, 0]], [[1, 0.5], [2, 0.5], [2, 1], [1, 0.5]]])], "holes"),
    ([{"type": "Feature", "properties": {"type": "grass"}, "geometry": {"type": "Point", "coordinates": [0, 0]}}], "Polygon or MultiPolygon"),
])
def test_geojson_errors(tmp_path, features, match):
    p = tmp_path / "v.geojson"
    p.write_text(json.dumps(geo(features)))
    with pytest.raises(ScenarioError, match=match) as e:
        read_geojson_obstacles(p, ["grass"])
    assert str(p) in str(e.value)


def test_builtin_scenarios_listed_and_loadable():
    names = builtin_scenarios()
    assert {"field", "boxed_in", "resistance_zone", "strips"} <= set(names)
    strips = load_scenario("strips")  # vegetation from the packaged GeoJSON file
    assert [o.id for o in strips.obstacles if o.type != "tree"] == [f"{t}-strip-{i}" for i, t in
                                                                    enumerate(["grass", "hedge", "grass", "grass"])]
    for n in names:
        s = load_scenario(n)
        assert s.obstacles and s.name == n


def _connected(scenario, costs):
    cm = costmap_for(scenario, costs)
    # 4-connectivity of passable cells == 8-connectivity without corner cutting
    labels, _ = ndi.label(cm.field.costs < LETHAL)
    a = labels[cm.field.world_to_cell(*scenario.start.xy)]
    b = labels[cm.field.world_to_cell(*scenario.goal.xy)]
    return a > 0 and a == b


@pytest.mark.parametrize("name", ["field", "boxed_in"])
def test_every_obstacle_lethal_blocks_but_solids_alone_do_not(name):
    s = load_scenario(name)
    assert not _connected(s, np.full(len(s.obstacles), LETHAL))
    solid = np.array([LETHAL if s.types[o.type].solid else 0.0 for o in s.obstacles])
    assert _connected(s, solid)


def test_resistance_zone_is_the_papers_world():
    s = load_scenario("resistance_zone")
    assert (s.start.x, s.start.y, s.start.yaw) == (9.0, -9.0, 2.325)
    grass = [o for o in s.obstacles if o.type == "grass"]
    trees = [o for o in s.obstacles if o.type == "tree"]
    assert len(grass) == 10 and len(trees) == 3
    centres = sorted(tuple(np.round(np.mean(o.vertices, axis=0), 6)) for o in grass)
    assert centres == sorted((float(x), float(y)) for x, y in
                             [(3, 2), (-4, 5), (6, -3), (1, -6), (8, 7), (-3, 0), (5, 5), (-5, -5), (-6, 2), (7, -7)])
    assert all(o.polygon.area == pytest.approx(math.pi, rel=0.01) for o in grass)


def test_true_slowdowns_are_seeded_and_solid_types_stop():
    s = load_scenario("field")
    a = s.true_slowdowns(np.random.default_rng(3))
    b = s.true_slowdowns(np.random.default_rng(3))
    assert np.array_equal(a, b) and a.min() >= 0.0 and a.max() <= 1.0
    solid = np.array([s.types[o.type].solid for o in s.obstacles])
    assert solid.any() and np.all(a[solid] == 1.0) and np.all(a[~solid] < 1.0)
    grass = np.array([o.type == "grass" for o in s.obstacles])
    assert abs(a[grass].mean() - s.types["grass"].true_slowdown_mean) < 0.03


# -- start-up at scale: the cell cap first, the obstacles' checks vectorised -------------------

def test_a_map_over_the_cell_cap_is_refused_before_its_obstacles_are_read(tmp_path):
    head = MINIMAL.split("[[obstacles]]")[0].replace("resolution = 0.5", "resolution = 0.0001")
    # obstacles that are not even TOML: only a parse of the head can answer
    p = tmp_path / "huge.toml"
    p.write_text(head + "[[obstacles]]\ntype = = broken\n")
    with pytest.raises(ScenarioError, match=r"resolution: 0.0001 m gives 6e\+09 cells \(at most 5e\+07\)"):
        load_scenario(p)
    # and a map within the cap with the same broken obstacles is a TOML error, as before
    p.write_text(head.replace("resolution = 0.0001", "resolution = 0.5") + "[[obstacles]]\ntype = = broken\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(p)


def _checked_error(data):
    """The error the obstacle-by-obstacle path gives (the reference for the vectorised one)."""
    from vegplan.scenario import _Ctx, _obstacle, _obstacle_type

    ctx = _Ctx("s.toml")
    types = {n: _obstacle_type(ctx, n, d) for n, d in data["types"].items()}
    for i, d in enumerate(data["obstacles"]):
        try:
            _obstacle(ctx, i, d, types)
        except ScenarioError as e:
            return str(e)
    return None


def test_vectorised_obstacle_checks_report_what_the_checked_path_reports():
    import tomllib

    from vegplan.scenario import parse_scenario

    base = tomllib.loads(MINIMAL)
    good = {"type": "grass", "polygon": [[4.0, 1.0], [5.0, 1.0], [5.0, 2.0], [4.0, 2.0]]}
    bad = [
        {"type": "grass", "polygon": [[4.0, 1.0], [5.0, 2.0], [5.0, 1.0], [4.0, 2.0]]},      # a bow tie
        {"type": "grass", "polygon": [[4.0, 1.0], [5.0, 1.0], [6.0, 1.0]]},                  # no area
        {"type": "grass", "polygon": [[4.0, 1.0], [5.0, 1.0], [5.0, 2.0], [4.0, 1.0]]},      # closed: 2 left
        {"type": "grass", "polygon": [[4.0, 1.0], [5.0, math.nan], [5.0, 2.0]]},
        {"type": "grass", "polygon": [[4.0, 1.0], [5.0, 1e8], [5.0, 2.0]]},
        {"type": "grass", "polygon": [[4.0, 1.0], [5.0, True], [5.0, 2.0]]},
        {"type": "grass", "polygon": [[4.0, 1.0], [5.0, "1"], [5.0, 2.0]]},
        {"type": "grass", "polygon": [[4.0, 1.0], [5.0, 1.0, 0.0], [5.0, 2.0]]},
        {"type": "grass", "polygon": [[4.0, 1.0], [10 ** 400, 1.0], [5.0, 2.0]]},
        {"type": "grass", "polygon": "no"},
        {"type": "moss", "polygon": good["polygon"]},
        {"type": "grass", "polygon": good["polygon"], "colour": "red"},
        {"type": "grass", "circle": {"center": [5.0, 3.0], "radius": -1.0}},
        {"polygon": good["polygon"]},
    ]
    rng = np.random.default_rng(0)
    for trial in range(120):
        n = int(rng.integers(1, 8))
        obs = [dict(good) for _ in range(n)]
        for k in rng.choice(n, size=int(rng.integers(0, min(n, 3) + 1)), replace=False):
            obs[int(k)] = dict(bad[int(rng.integers(len(bad)))])
        data = {**base, "obstacles": obs}
        want = _checked_error(data)
        if want is None:
            parse_scenario(data, "s.toml")
        else:
            with pytest.raises(ScenarioError) as e:
                parse_scenario(data, "s.toml")
            assert str(e.value) == want


def test_obstacles_read_on_the_fast_path_are_those_of_the_checked_path():
    from vegplan.scenario import _Ctx, _obstacle

    s = load_scenario("field")
    ctx = _Ctx("x")
    for i, o in enumerate(s.obstacles):
        again = _obstacle(ctx, i, {"id": o.id, "type": o.type, "polygon": [list(v) for v in o.vertices]}, s.types)
        assert again == o


def test_obstacles_in_vegplans_layout_read_as_tomllib_reads_them(tmp_path):
    """The [[obstacles]] blocks vegplan writes skip tomllib: the same data, and any other layout
    (comments, other keys, numbers TOML writes otherwise, CRLF) goes through tomllib."""
    import tomllib

    from vegplan.generate import generate_scenario, scenario_to_toml
    from vegplan.scenario import _fast_obstacles, _head

    texts = [scenario_to_toml(generate_scenario(s, size_m=(30.0, 20.0), density=4.0, belts=2)) for s in (1, 2)]
    texts.append(scenario_to_toml(load_scenario("field")))
    for text in texts:
        head, at = _head(text)
        fast = _fast_obstacles(text, at)
        assert fast is not None and {**head, "obstacles": fast} == tomllib.loads(text)
        assert all(type(v) is type(w) for o, p in zip(fast, tomllib.loads(text)["obstacles"])
                   for a, b in zip(o["polygon"], p["polygon"]) for v, w in zip(a, b))
    text = texts[0]
    head, at = _head(text)
    first = text.index("polygon = [[", at) + len("polygon = [[")
    for bad in (text[:first] + "01.5" + text[first + 1:],          # not TOML
                text[:first] + "+" + text[first:],                 # TOML, another layout
                text[:first] + "1_0" + text[first + 1:],
                text.replace('type = "grass"', 'type = "gr\\u0061ss"', 1),
                text.replace("\n", "\r\n"),
                text + "# a comment\n",
                text + "[types.moss]\nprior_mean = 1.0\n",
                text.replace('type = "grass"\n', 'type = "grass"\ncolour = "red"\n', 1),
                text[:first] + "1" * 30 + text[first + 1:]):
        h = _head(bad)
        assert h is None or _fast_obstacles(bad, h[1]) is None
    # a file in vegplan's layout loads as tomllib would have it
    p = tmp_path / "g.toml"
    p.write_text(texts[0])
    from vegplan.scenario import parse_scenario

    assert load_scenario(p).obstacles == parse_scenario(tomllib.loads(texts[0]), str(p)).obstacles


def test_numbers_in_every_form_vegplans_layout_admits_read_as_tomllib_reads_them():
    """Ints (signed zero, 16 digits, beyond 2**53), floats with fractions and exponents (either
    case, signed, without a fraction): the same values and the same types as tomllib's."""
    import tomllib

    from vegplan.scenario import _fast_obstacles

    text = ('[[obstacles]]\nid = "a"\ntype = "grass"\npolygon = [[0, 1.5], [-0, -0.0], [1e5, 2E-3], '
            '[1.25e+10, 1234567890123456], [-3, 0.1], [0.30000000000000004, 9007199254740993], '
            '[1.7976931348623157e30, 4.9e-99]]\n\n[[obstacles]]\ntype = "bush"\npolygon = [[1, 2], [3, 4], [5, 6]]\n')
    fast, want = _fast_obstacles(text, 0), tomllib.loads(text)["obstacles"]
    assert fast is not None and fast == want
    for o, p in zip(fast, want):
        assert list(o) == list(p)
        for a, b in zip(o["polygon"], p["polygon"]):
            assert [type(v) for v in a] == [type(w) for w in b] and [repr(v) for v in a] == [repr(w) for w in b]
