"""Scenarios whose map is not the world: ``mapped_as``, ``mapped = false``, ``[map] offset``."""

import json
import subprocess
import sys

import numpy as np
import pytest

from vegplan import ScenarioError, costmap_for, load_scenario
from vegplan.geometry.footprint import HUSKY
from vegplan.generate import MapErrors, generate_scenario, parse_map_errors, scenario_to_toml
from vegplan.mission import MissionConfig, run_mission

HEAD = """
name = "wrong"
resolution = 0.2
[bounds]
xmin = 0.0
ymin = 0.0
xmax = 20.0
ymax = 6.0
[start]
x = 1.0
y = 3.0
[goal]
x = 19.0
y = 3.0
[types.grass]
prior_mean = 20.0
prior_std = 10.0
true_slowdown_mean = 0.1
[types.bush]
prior_mean = 120.0
prior_std = 20.0
true_slowdown_mean = 0.5
[types.tree]
prior_mean = 250.0
prior_std = 6.0
true_slowdown_mean = 1.0
"""

WALL = """
[[obstacles]]
id = "w"
type = "{t}"
{extra}
polygon = [[8.0, 0.0], [12.0, 0.0], [12.0, 6.0], [8.0, 6.0]]
"""


def _load(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return load_scenario(p)


def test_right_map_is_the_world(tmp_path):
    s = _load(tmp_path, HEAD + WALL.format(t="bush", extra=""))
    assert not s.map_differs and s.map_view() is s and s.world_indices is None


def test_map_view_mislabel_unmapped_offset(tmp_path):
    text = HEAD + "[map]\noffset = [0.5, -0.25]\n" + WALL.format(t="bush", extra='mapped_as = "grass"') + """
[[obstacles]]
id = "hidden"
type = "grass"
mapped = false
polygon = [[14.0, 0.0], [15.0, 0.0], [15.0, 1.0], [14.0, 1.0]]
[[obstacles]]
id = "t"
type = "tree"
polygon = [[2.0, 5.0], [2.5, 5.0], [2.5, 5.5], [2.0, 5.5]]
"""
    s = _load(tmp_path, text)
    assert s.map_differs and s.map_offset == (0.5, -0.25)
    assert [(o.id, o.type, o.mapped_as, o.mapped) for o in s.obstacles] == [
        ("w", "bush", "grass", True), ("hidden", "grass", None, False), ("t", "tree", None, True)]
    v = s.map_view()
    assert v is s.map_view() and not v.map_differs
    assert [o.id for o in v.obstacles] == ["w", "t"] and v.world_indices == (0, 2)
    assert [o.type for o in v.obstacles] == ["grass", "tree"]
    assert v.obstacles[0].vertices[0] == (8.5, -0.25) and v.obstacles[1].vertices[2] == (3.0, 5.25)
    # written and read back: the same scenario (the fast reader and tomllib agree)
    again = _load(tmp_path, scenario_to_toml(s), "again.toml")
    assert again.obstacles == s.obstacles and again.map_offset == s.map_offset
    assert again.map_view().obstacles == v.obstacles


@pytest.mark.parametrize("extra, message", [
    ('mapped_as = "cactus"', "obstacles[0] (id 'w').mapped_as: unknown obstacle type 'cactus'"),
    ("mapped_as = 3", "obstacles[0] (id 'w').mapped_as: unknown obstacle type 3"),
    ('mapped = "no"', "obstacles[0] (id 'w').mapped: must be true or false, got 'no'"),
    ('mapped = false\nmapped_as = "grass"', "mapped_as: an obstacle with mapped = false is not in the map"),
])
def test_bad_obstacle_map_fields(tmp_path, extra, message):
    with pytest.raises(ScenarioError) as e:
        _load(tmp_path, HEAD + WALL.format(t="bush", extra=extra))
    assert message in str(e.value) and str(tmp_path / "s.toml") in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("table, message", [
    ("[map]\noffset = [1.0]", "map.offset: must be a point [x, y] in metres, got [1.0]"),
    ("[map]\noffset = [1.0, nan]", "map.offset: coordinates must be finite numbers"),
    ("[map]\noffset = [100.0, 0.0]", "map.offset: shifts the map by 100 m, more than its diagonal"),
    ("[map]\nshift = [1.0, 0.0]", "map: unknown keys ['shift']; allowed: ['offset']"),
    ("map = 3", "map: must be a table, got int"),
])
def test_bad_map_offset(tmp_path, table, message):
    with pytest.raises(ScenarioError) as e:
        text = table + "\n" + HEAD if not table.startswith("[") else HEAD + table + "\n"
        _load(tmp_path, text + WALL.format(t="bush", extra=""))
    assert message in str(e.value) and "\n" not in str(e.value)


def test_start_inside_a_shifted_solid_is_refused(tmp_path):
    text = HEAD + "[map]\noffset = [0.0, 2.0]\n" + """
[[obstacles]]
type = "tree"
polygon = [[0.5, 0.5], [1.5, 0.5], [1.5, 1.5], [0.5, 1.5]]
"""
    with pytest.raises(ScenarioError, match=r"start: \(1.0, 3.0\) is inside solid obstacle 'tree-0' \(tree\) in "
                                            r"the robot's map"):
        _load(tmp_path, text)


def test_geojson_map_fields(tmp_path):
    feats = [{"type": "Feature", "properties": {"type": "bush", "id": "b", "mapped_as": "grass"},
              "geometry": {"type": "Polygon", "coordinates": [[[8, 0], [12, 0], [12, 6], [8, 6]]]}},
             {"type": "Feature", "properties": {"type": "grass", "mapped": False},
              "geometry": {"type": "Polygon", "coordinates": [[[14, 0], [15, 0], [15, 1], [14, 1]]]}}]
    (tmp_path / "veg.json").write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    s = _load(tmp_path, 'vegetation_geojson = "veg.json"\n' + HEAD)
    assert [(o.type, o.mapped_as, o.mapped) for o in s.obstacles] == [("bush", "grass", True), ("grass", None, False)]
    feats[1]["properties"]["mapped"] = 0
    (tmp_path / "veg.json").write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    with pytest.raises(ScenarioError, match=r"veg.json: features\[1\].properties.mapped: must be true or false, got 0"):
        _load(tmp_path, 'vegetation_geojson = "veg.json"\n' + HEAD)


def test_generated_map_errors_are_seeded_and_exact():
    e = parse_map_errors("mislabel=0.2,unmapped=0.1,offset=1.0")
    assert e == MapErrors(0.2, 0.1, 1.0)
    right = generate_scenario(5)
    a, b = generate_scenario(5, map_errors=e), generate_scenario(5, map_errors=e)
    assert a == b and a != right
    # the world is the field drawn without errors
    assert [(o.id, o.type, o.vertices) for o in a.obstacles] == [(o.id, o.type, o.vertices) for o in right.obstacles]
    passable = [o for o in a.obstacles if not a.types[o.type].solid]
    assert sum(o.mapped_as is not None for o in passable) == round(0.2 * len(passable))
    assert sum(not o.mapped for o in passable) == round(0.1 * len(passable))
    assert all(o.mapped and o.mapped_as is None for o in a.obstacles if a.types[o.type].solid)
    assert all(o.mapped_as != o.type and o.mapped_as in ("grass", "bush") for o in passable if o.mapped_as)
    assert np.hypot(*a.map_offset) == pytest.approx(1.0, abs=2e-3)


@pytest.mark.parametrize("text, message", [
    ("mislabel=1.5", "mislabel must be a fraction in [0, 1], got 1.5"),
    ("unmapped=x", "unmapped must be a number, got 'x'"),
    ("offset=inf", "offset must be finite"),
    ("shift=1", "map errors must look like mislabel=0.2,unmapped=0.1,offset=1.0"),
])
def test_bad_map_errors(text, message):
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_map_errors(text)


def test_cli_generate_map_errors(tmp_path):
    out = tmp_path / "f.toml"
    r = subprocess.run([sys.executable, "-m", "vegplan", "generate", str(out), "--seed", "3", "--map-errors",
                        "mislabel=0.5"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    s = load_scenario(out)
    g = generate_scenario(3, map_errors=MapErrors(mislabel=0.5))
    assert s.obstacles == g.obstacles and s.map_offset == g.map_offset and any(o.mapped_as for o in s.obstacles)
    r = subprocess.run([sys.executable, "-m", "vegplan", "generate", str(tmp_path / "g.toml"), "--map-errors",
                        "mislabel=2"], capture_output=True, text=True)
    assert r.returncode == 2 and "mislabel must be a fraction in [0, 1], got 2.0" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "g.toml").exists()


def test_world_drives_map_plans(tmp_path):
    """An unmapped bush wall across the way: the planner's costmap has nothing there, the simulator
    slows the robot in it (half its speed while its 0.99 m box overlaps the 4 m wall: 4.99 m at
    0.5 m/s instead of 1 m/s, 4.99 s more), and the oracle, which plans on the world, sees it."""
    right = _load(tmp_path, HEAD + WALL.format(t="bush", extra=""), "right.toml")
    hidden = _load(tmp_path, HEAD + WALL.format(t="bush", extra="mapped = false"), "hidden.toml")
    empty = _load(tmp_path, HEAD, "empty.toml")
    view = hidden.map_view()
    assert len(view.obstacles) == 0 and costmap_for(view, []).field.costs.max() == 0.0
    cfg = dict(simulator="kinematic", seed=0, baseline="prior-only", simulator_options={"odometry_noise_mps": 0.0})
    t_empty = run_mission(MissionConfig(empty, **cfg)).time_driven_s
    t_hidden = run_mission(MissionConfig(hidden, **cfg)).time_driven_s
    assert t_hidden - t_empty == pytest.approx(4.0 + HUSKY.length, abs=0.1)
    oracle = run_mission(MissionConfig(hidden, **{**cfg, "baseline": "oracle"}))
    assert oracle.time_driven_s == pytest.approx(run_mission(MissionConfig(right, **{**cfg, "baseline": "oracle"}))
                                                 .time_driven_s, abs=1e-9)


def test_projected_geojson_map_fields(tmp_path):
    """GeoJSON in longitude/latitude with a [frame]: the same feature properties, checked the same."""
    def square(lon, lat, **props):
        d = 1e-4
        ring = [[lon, lat], [lon + d, lat], [lon + d, lat + d], [lon, lat + d], [lon, lat]]
        return {"type": "Feature", "properties": props, "geometry": {"type": "Polygon", "coordinates": [ring]}}

    feats = [square(8.6, 47.4, type="bush", id="b", mapped_as="grass"), square(8.6003, 47.4, type="grass",
                                                                              mapped=False)]
    (tmp_path / "veg.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    head = HEAD.replace("xmin = 0.0\nymin = 0.0\nxmax = 20.0\nymax = 6.0", "xmin = -20.0\nymin = -20.0\nxmax = 60.0\n"
                        "ymax = 30.0").replace("x = 1.0\ny = 3.0", "x = -10.0\ny = 20.0")
    text = ('vegetation_geojson = "veg.geojson"\nvegetation_crs = "EPSG:4326"\n' + head
            + '[frame]\nkind = "local"\norigin_lonlat = [8.6, 47.4]\n')
    s = _load(tmp_path, text)
    assert [(o.type, o.mapped_as, o.mapped) for o in s.obstacles] == [("bush", "grass", True), ("grass", None, False)]
    feats[0]["properties"]["mapped_as"] = "cactus"
    (tmp_path / "veg.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    with pytest.raises(ScenarioError, match=r"vegetation_geojson: b.properties.mapped_as: unknown obstacle type "
                                            r"'cactus'"):
        _load(tmp_path, text)
