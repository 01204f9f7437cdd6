"""GIS vegetation projected to a scenario's frame, on hostile input: what would land in the wrong
place (non-numbers, a wrong UTM zone, an engineering or unknown CRS, coordinates outside a
projection's domain) is refused naming the file and the feature; generated collections project
to finite metres or fail in one line; feature properties and a UTM false origin are checked.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vegplan.errors import BridgeError, ScenarioError

from ..hostile import (COUNTS, ORIGIN, collection, examples, lonlat_square, named, one_line,
                       scenario_with_geojson, within)


def project(fc, kind="local", zone=None, crs=None):
    from vegplan.maps.gis import LocalFrame, project_feature_collection

    frame = LocalFrame(kind, ORIGIN, zone) if kind == "local" else LocalFrame(kind, None, zone)
    return project_feature_collection(fc, frame, crs, "v.geojson")


ENGINEERING = ('ENGCRS["site",EDATUM["d"],CS[Cartesian,2],AXIS["x",east,ORDER[1],LENGTHUNIT["metre",1]],'
               'AXIS["y",north,ORDER[2],LENGTHUNIT["metre",1]]]')


@pytest.mark.parametrize("fc, kw, needle", [
    (collection([[["12", "34"], ["12.1", "34"], ["12", "34.1"], ["12", "34"]]]), {}, "finite numbers"),
    (collection([[[True, False], [1, 0], [0, 1], [True, False]]]), {}, "finite numbers"),
    (collection([[[10**400, 1.0], [1, 2], [3, 4], [10**400, 1.0]]]), {}, "finite numbers"),
    (collection([[[8.6, 47.4, 1.0, 2.0], [8.7, 47.4], [8.7, 47.5], [8.6, 47.4]]]), {}, "position"),
    (collection(gtype=["Polygon"]), {}, "Polygon or MultiPolygon"),
    (collection(gtype={"Polygon": 1}), {}, "Polygon or MultiPolygon"),
    (collection(crs={"type": "name", "properties": [1, 2]}), {}, "crs"),
    (collection(crs={"type": "name", "properties": {"name": ["EPSG:4326"]}}), {}, "crs"),
    (collection(crs=named(ENGINEERING)), {}, "engineering"),
    (collection(crs=named("EPSG:99999999")), {}, "unknown coordinate reference system"),
    (collection([[[200.0, 47.0], [201.0, 47.0], [201.0, 48.0], [200.0, 47.0]]]), {}, "longitudes must be in"),
    (collection([[[1e12, 1e12], [1e12 + 1, 1e12], [1e12, 1e12 + 1], [1e12, 1e12]]], crs=named("EPSG:3857")), {},
     "outside the domain"),
    (collection(), {"kind": "utm", "zone": "3N"}, "UTM zone 32N"),  # 171 degrees away: mirrored
    (collection(), {"kind": "utm", "zone": "30N"}, "UTM zone 32N"),
    (collection(lonlat_square(lon=100.0)), {}, "degrees from the central meridian"),
])
def test_gis_input_that_would_land_in_the_wrong_place_is_refused(fc, kw, needle):
    COUNTS["GIS wrong-place inputs generated"] += 1
    with within(10), pytest.raises(BridgeError) as e:
        project(fc, **kw)
    assert one_line(str(e.value)) and needle in str(e.value) and "v.geojson" in str(e.value), e.value
    COUNTS["GIS wrong-place inputs refused"] += 1


def test_the_right_utm_zone_and_a_neighbour_within_its_reach_still_project():
    for zone in ("32N", "31N"):  # 31N: 5.6 degrees from its central meridian, within reach
        out = project(collection(), kind="utm", zone=zone)
        assert out["features"][0]["geometry"]["coordinates"][0][0][0] > 1e5


def test_the_grid_convergence_of_a_utm_frame_is_known():
    from vegplan.maps.gis import LocalFrame

    gamma = LocalFrame("utm", ORIGIN, "32N").grid_convergence_deg()
    assert math.isclose(gamma, (ORIGIN[0] - 9.0) * math.sin(math.radians(ORIGIN[1])), rel_tol=0.01)
    assert LocalFrame("local", ORIGIN).grid_convergence_deg() == 0.0


gis_scalar = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(), st.sampled_from([10**400, -(10**400), 2**1024]),
    st.booleans(), st.none(), st.text(max_size=4), st.sampled_from(["12", "nan", "1e999"]),
)


position = st.one_of(
    st.lists(gis_scalar, min_size=0, max_size=4),
    st.tuples(st.floats(-180, 180), st.floats(-90, 90)).map(list),
    st.tuples(st.floats(8.5, 8.7), st.floats(47.3, 47.5)).map(list),
    gis_scalar, st.dictionaries(st.text(max_size=2), gis_scalar, max_size=2),
)


ring = st.one_of(st.lists(position, max_size=6), gis_scalar)


crs_member = st.one_of(
    st.none(), st.sampled_from([named("EPSG:4326"), named("EPSG:3857"), named("EPSG:2056"), named("EPSG:32632"),
                                named("urn:ogc:def:crs:OGC:1.3:CRS84"), named(ENGINEERING), named("x" * 30000),
                                named(""), {"type": "name", "properties": []}, [], "EPSG:4326",
                                {"type": "name"}, named("+proj=longlat +datum=WGS84")]),
)


@examples(100)
@given(st.lists(st.lists(ring, max_size=2), max_size=2), st.sampled_from(["Polygon", "MultiPolygon", ["Polygon"],
                                                                          {"a": 1}, None, 7]),
       crs_member, st.sampled_from([("local", None), ("utm", "32N"), ("utm", "1S"), ("utm", "33N")]))
def test_hostile_geojson_through_the_crs_path_projects_or_fails_in_one_line(polys, gtype, crs, frame):
    coords = polys[0] if gtype == "Polygon" and polys else polys
    fc = collection(coords, gtype=gtype, crs=crs)
    COUNTS["GIS hostile collections generated"] += 1
    try:
        with within(10):
            out = project(fc, kind=frame[0], zone=frame[1])
    except BridgeError as e:
        assert one_line(str(e)), e
        COUNTS["GIS hostile collections refused in one line"] += 1
    else:
        for f in out["features"]:
            c = f["geometry"]["coordinates"]
            flat = np.asarray([p for r in (c if f["geometry"]["type"] == "Polygon" else [r for q in c for r in q])
                               for p in r], dtype=float).reshape(-1, 2)
            assert np.all(np.isfinite(flat)) and np.all(np.abs(flat) <= 1e7)
        COUNTS["GIS hostile collections projected"] += 1


GIS_FRAME = 'vegetation_crs = "EPSG:4326"\n[frame]\nkind = "local"\norigin_lonlat = [8.6012, 47.412]'


@pytest.mark.parametrize("props, needle", [
    ({"type": ["grass"]}, "properties.type"), ({"type": {"grass": 1}}, "properties.type"),
    ([1, 2], "properties"), ({"type": "grass", "id": ["x"]}, "properties.id"),
    ({"type": "grass", "id": True}, "properties.id"),
])
def test_hostile_feature_properties_through_the_crs_path_are_one_line(tmp_path, props, needle):
    from vegplan import load_scenario

    fc = collection(props=props)
    p = scenario_with_geojson(tmp_path, fc, GIS_FRAME, bounds=(-50.0, -50.0, 50.0, 50.0))
    p.write_text(p.read_text().replace("x = 1.0", "x = -40.0").replace("x = 9.0", "x = 40.0"))
    COUNTS["GIS hostile properties generated"] += 1
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    assert one_line(str(e.value)) and needle in str(e.value) and str(p) in str(e.value), e.value
    COUNTS["GIS hostile properties refused in one line"] += 1


def test_a_utm_false_origin_outside_its_zone_is_refused(tmp_path):
    from vegplan import load_scenario

    frame = 'vegetation_crs = "EPSG:4326"\n[frame]\nkind = "utm"\nzone = "3N"\norigin_lonlat = [8.6012, 47.412]'
    p = scenario_with_geojson(tmp_path, collection(), frame)
    with pytest.raises(ScenarioError, match=r"frame.origin_lonlat: .* it is in zone 32N"):
        load_scenario(p)
