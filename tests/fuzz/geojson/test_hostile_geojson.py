"""GeoJSON vegetation read as metres of the scenario's frame, on hostile input: generated
collections read or fail with one ScenarioError line naming the file; a ``crs`` member without a
``[frame]`` is an error naming both files; longitude/latitude read as metres, vegetation outside
the bounds or smaller than a cell are warned about by name.
"""

from __future__ import annotations

import json
import warnings

import pytest
from hypothesis import given

from vegplan.errors import ScenarioError
from vegplan.scenario import read_geojson_obstacles

from ..hostile import (COUNTS, cli, collection, examples, lonlat_square, mutated, named, one_line, one_line_naming,
                       scenario_with_geojson, user_error)


def base_geojson() -> dict:
    return {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"type": "grass", "id": "g"},
         "geometry": {"type": "Polygon", "coordinates": [[[1, 1], [2, 1], [2, 2], [1, 2], [1, 1]]]}},
        {"type": "Feature", "properties": {"type": "grass"},
         "geometry": {"type": "MultiPolygon", "coordinates": [[[[3, 3], [4, 3], [4, 4], [3, 3]]]]}}]}


@examples(150)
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


@pytest.mark.parametrize("crs", ["EPSG:3857", "EPSG:2056", "EPSG:4326"])
def test_a_crs_member_without_a_frame_is_an_error_naming_both(tmp_path, crs):
    from vegplan import load_scenario

    square = [[[2.0, 2.0], [3.0, 2.0], [3.0, 3.0], [2.0, 3.0], [2.0, 2.0]]]
    p = scenario_with_geojson(tmp_path, collection(square, crs=named(crs)))
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    msg = str(e.value)
    assert one_line(msg) and str(tmp_path / "v.geojson") in msg and str(p) in msg and crs in msg and "[frame]" in msg
    code, out, err = cli("plan", str(p))
    assert user_error(code, out, err, "crs", "[frame]")


def test_lonlat_read_as_metres_gives_warnings_naming_the_file(tmp_path):
    from vegplan import load_scenario

    p = scenario_with_geojson(tmp_path, collection(lonlat_square()))
    with pytest.warns(UserWarning) as caught:
        load_scenario(p)
    texts = [str(w.message) for w in caught]
    assert any("longitude/latitude" in t and "vegetation_crs" in t and "v.geojson" in t for t in texts), texts
    assert any("outside the bounds" in t and "grass-0" in t for t in texts), texts


def test_vegetation_outside_the_bounds_or_smaller_than_a_cell_is_warned_by_name(tmp_path):
    from vegplan import load_scenario

    fc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"type": "grass", "id": "far"},
         "geometry": {"type": "Polygon", "coordinates": [[[50, 50], [51, 50], [51, 51], [50, 50]]]}},
        {"type": "Feature", "properties": {"type": "grass", "id": "speck"},
         "geometry": {"type": "Polygon", "coordinates": [[[5, 3], [5.1, 3], [5.1, 3.1], [5, 3]]]}},
        {"type": "Feature", "properties": {"type": "grass", "id": "fine"},
         "geometry": {"type": "Polygon", "coordinates": [[[2, 2], [4, 2], [4, 4], [2, 2]]]}}]}
    p = scenario_with_geojson(tmp_path, fc)
    with pytest.warns(UserWarning) as caught:
        s = load_scenario(p)
    texts = [str(w.message) for w in caught]
    assert len(s.obstacles) == 3
    assert any("1 of 3" in t and "'far'" in t and "outside the bounds" in t for t in texts), texts
    assert any("1 of 3" in t and "'speck'" in t and "smaller than a cell" in t for t in texts), texts
    assert not any("'fine'" in t for t in texts)
    fc["features"] = fc["features"][2:]
    scenario_with_geojson(tmp_path, fc)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_scenario(p)
