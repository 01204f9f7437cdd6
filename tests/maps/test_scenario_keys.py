"""The map keys of a scenario, end to end: a scenario file standing on a Nav2 map (static_map) and
one whose vegetation is GIS data in longitude/latitude, loaded, rasterised, planned and driven."""

import json
import math

import numpy as np
import pytest
import shapely
from PIL import Image
from shapely.geometry import Polygon

from vegplan import costmap_for, load_scenario, make_planner
from vegplan.costs import LETHAL
from vegplan.errors import ScenarioError
from vegplan.mission import MissionConfig, run_mission

from .test_gis import GEOD, ORIGIN, field_geojson

HEADER = """
name = "{name}"
resolution = 0.2
{extra}
[bounds]
xmin = 0.0
ymin = 0.0
xmax = 20.0
ymax = 10.0
[start]
x = 1.0
y = 5.0
[goal]
x = 19.0
y = 5.0
[types.grass]
prior_mean = 20.0
prior_std = 10.0
true_slowdown_mean = 0.1
"""


def write_wall_map(folder):
    """A 20 m x 10 m trinary map at 0.5 m: free, with a wall at x in [9.5, 10.5) m from y = 0 to 8 m
    (a gap at the top): map_saver's colours, the first image row at the top."""
    pix = np.full((20, 40), 254, dtype=np.uint8)
    pix[-16:, 19:21] = 0  # rows counted from the top: the bottom 8 m
    Image.fromarray(pix, mode="L").save(folder / "walls.pgm")
    (folder / "walls.yaml").write_text("image: walls.pgm\nresolution: 0.5\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
                                       "occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: trinary\n")


def test_a_scenario_on_a_nav2_map_has_its_walls_lethal_and_plans_around_them(tmp_path):
    write_wall_map(tmp_path)
    p = tmp_path / "s.toml"
    p.write_text(HEADER.format(name="walls", extra='static_map = "walls.yaml"'))
    s = load_scenario(p)
    assert s.static_layer is not None
    cm = costmap_for(s, np.zeros(0))
    f = cm.field
    assert f.is_lethal(*f.world_to_cell(10.0, 2.0)) and not f.is_lethal(*f.world_to_cell(10.0, 9.5))
    assert not f.is_lethal(*f.world_to_cell(5.0, 5.0))
    r = make_planner("astar").plan(f, s.start, s.goal)
    assert r.ok and r.path[:, 1].max() > 8.0  # over the top of the wall, through the gap
    # and the robot drives it
    rep = run_mission(MissionConfig(s, simulator="kinematic"))
    assert rep.reached


def test_a_bad_static_map_names_the_scenario_and_the_field(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(HEADER.format(name="walls", extra='static_map = "missing.yaml"'))
    with pytest.raises(ScenarioError, match="static_map"):
        load_scenario(p)


def test_gis_vegetation_is_loaded_in_metres(tmp_path):
    (tmp_path / "veg.geojson").write_text(json.dumps(field_geojson()))
    p = tmp_path / "farm.toml"
    p.write_text(f"""
name = "farm"
resolution = 0.5
vegetation_geojson = "veg.geojson"
vegetation_crs = "EPSG:4326"
[frame]
kind = "local"
origin_lonlat = [{ORIGIN[0]}, {ORIGIN[1]}]
[bounds]
xmin = -20.0
ymin = -10.0
xmax = 280.0
ymax = 190.0
[start]
x = -15.0
y = 80.0
[goal]
x = 275.0
y = 80.0
""" + "".join(f"""
[types.{t}]
prior_mean = {m}
prior_std = 10.0
true_slowdown_mean = {sl}
""" for t, m, sl in (("crop", 40.0, 0.2), ("hedge", 200.0, 0.8), ("water", 250.0, 1.0), ("bush", 150.0, 0.5))))
    s = load_scenario(p)
    assert [o.type for o in s.obstacles] == ["crop", "hedge", "water", "bush", "bush"]
    crop = Polygon(s.obstacles[0].vertices)
    ll = field_geojson()["features"][0]["geometry"]["coordinates"][0]
    geo_area = abs(GEOD.geometry_area_perimeter(Polygon(ll))[0])
    assert math.isclose(crop.area, geo_area, rel_tol=1e-3) and 3.5e4 < crop.area < 4.5e4  # about 4 ha
    assert shapely.Point(0.0, 0.0).distance(crop) < 1e-6
    # the field's second corner lies 262 m east and 14 m north of the first along geodesics
    assert math.dist(s.obstacles[0].vertices[1], (262.0, 14.0)) < 0.05
    cm = costmap_for(s, [40.0, 200.0, LETHAL, 150.0, 150.0])
    assert cm.field.is_lethal(*cm.field.world_to_cell(120.0, 70.0))  # the pond
    assert cm.field.costs[cm.field.world_to_cell(200.0, 100.0)] == 40.0  # in the crop
