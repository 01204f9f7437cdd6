"""GeoJSON vegetation in longitude/latitude projected to a local metric frame: areas and distances
against geodesic ones on the WGS 84 ellipsoid (pyproj.Geod), within 0.1 %."""

import itertools
import json
import math

import numpy as np
import pytest
import shapely
from pyproj import Geod, Transformer
from shapely.geometry import Polygon

from vegplan.maps.gis import LocalFrame, frame_from_toml, project_feature_collection, vegetation_from_toml
from vegplan.errors import ScenarioError

GEOD = Geod(ellps="WGS84")
ORIGIN = (8.6012, 47.4120)  # farmland north-east of Zurich, UTM zone 32N (central meridian 9 E)


def _offset(lon, lat, east_m, north_m):
    """A point east_m, north_m from (lon, lat) along geodesics (the reference builds the field)."""
    lon1, lat1, _ = GEOD.fwd(lon, lat, 90.0, east_m)
    lon2, lat2, _ = GEOD.fwd(lon1, lat1, 0.0, north_m)
    return [lon2, lat2]


def field_geojson():
    """A ~4 ha crop field, a hedge along its north side, a pond, and two bushes."""
    o = ORIGIN
    crop = [_offset(*o, e, n) for e, n in ((0, 0), (262, 14), (250, 171), (-8, 158))]
    hedge = [_offset(*o, e, n) for e, n in ((-8, 160), (250, 173), (250, 177), (-8, 164))]
    pond = [_offset(*o, 120 + 18 * math.cos(a), 70 + 11 * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 24,
                                                                                          endpoint=False)]
    bushes = [[[_offset(*o, e, n) for e, n in ((30 + dx, 30), (36 + dx, 30), (36 + dx, 35), (30 + dx, 35))]]
              for dx in (0, 40)]
    close = lambda ring: ring + [ring[0]]  # noqa: E731
    return {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"type": "crop", "id": "wheat"},
         "geometry": {"type": "Polygon", "coordinates": [close(crop)]}},
        {"type": "Feature", "properties": {"type": "hedge"},
         "geometry": {"type": "Polygon", "coordinates": [close(hedge)]}},
        {"type": "Feature", "properties": {"type": "water", "id": "pond"},
         "geometry": {"type": "Polygon", "coordinates": [close(pond)]}},
        {"type": "Feature", "properties": {"type": "bush", "id": "b"},
         "geometry": {"type": "MultiPolygon", "coordinates": [[close(r[0])] for r in bushes]}},
    ]}


def rings(fc):
    for f in fc["features"]:
        g = f["geometry"]
        for rs in ([g["coordinates"]] if g["type"] == "Polygon" else g["coordinates"]):
            yield rs[0]


def errors(frame):
    """Largest relative area and distance errors of the projected field against geodesics."""
    fc = field_geojson()
    out = project_feature_collection(fc, frame)
    area_err = dist_err = 0.0
    for ll, xy in zip(rings(fc), rings(out)):
        geo_area = abs(GEOD.geometry_area_perimeter(Polygon(ll))[0])
        area_err = max(area_err, abs(Polygon(xy).area / geo_area - 1))
        for i, j in itertools.combinations(range(len(ll) - 1), 2):
            _, _, d = GEOD.inv(*ll[i], *ll[j])
            dist_err = max(dist_err, abs(math.dist(xy[i], xy[j]) / d - 1))
    return out, area_err, dist_err


@pytest.mark.parametrize("frame, tol", [
    (LocalFrame("local", ORIGIN), 1e-5),
    (LocalFrame("utm", zone="32N"), 1e-3),
    (LocalFrame("utm", ORIGIN, zone="32n"), 1e-3),
])
def test_areas_and_distances_match_geodesics(frame, tol):
    out, area_err, dist_err = errors(frame)
    assert area_err < tol and dist_err < tol
    crop = Polygon(next(rings(out)))
    assert 3.5e4 < crop.area < 4.5e4  # a few hectares


def test_a_wrong_zone_is_caught_by_the_same_check():
    _, area_err, dist_err = errors(LocalFrame("utm", zone="31N"))  # central meridian 3 E, 5.6 degrees away
    assert area_err > 1e-3 and dist_err > 1e-3


def test_frames_put_their_origin_at_zero_with_x_east_and_y_north():
    for frame in (LocalFrame("local", ORIGIN), LocalFrame("utm", ORIGIN, zone="32N")):
        fwd = frame.transformer()
        x, y = fwd([ORIGIN[0]], [ORIGIN[1]])
        assert abs(x[0]) < 1e-6 and abs(y[0]) < 1e-6
        east = _offset(*ORIGIN, 100, 0)
        north = _offset(*ORIGIN, 0, 100)
        (xe,), (ye,) = fwd([east[0]], [east[1]])
        (xn,), (yn,) = fwd([north[0]], [north[1]])
        assert math.isclose(xe, 100, rel_tol=1e-3) and abs(ye) < 1.0  # UTM grid north is ~0.4 deg off true
        assert math.isclose(yn, 100, rel_tol=1e-3) and abs(xn) < 1.0


def test_a_collection_in_another_crs_names_it():
    fc = field_geojson()
    to_lv95 = Transformer.from_crs("EPSG:4326", "EPSG:2056", always_xy=True)  # Swiss LV95 (metres)
    lv = json.loads(json.dumps(fc))
    lv["crs"] = {"type": "name", "properties": {"name": "EPSG:2056"}}
    for f in lv["features"]:
        g = f["geometry"]
        for rs in ([g["coordinates"]] if g["type"] == "Polygon" else g["coordinates"]):
            rs[0][:] = [list(to_lv95.transform(*p)) for p in rs[0]]
    frame = LocalFrame("local", ORIGIN)
    a = project_feature_collection(fc, frame)
    b = project_feature_collection(lv, frame)
    for ra, rb in zip(rings(a), rings(b)):
        np.testing.assert_allclose(ra, rb, atol=2e-3)
    assert "crs" not in b and b["features"][0]["properties"] == {"type": "crop", "id": "wheat"}


def scenario_keys(tmp_path, **extra):
    (tmp_path / "veg.geojson").write_text(json.dumps(field_geojson()))
    return {"vegetation_geojson": "veg.geojson", **extra}


def test_scenario_keys_give_polygons_in_metres(tmp_path):
    types = ["crop", "hedge", "water", "bush"]
    data = scenario_keys(tmp_path, vegetation_crs="EPSG:4326",
                         frame={"kind": "local", "origin_lonlat": list(ORIGIN)})
    polys = vegetation_from_toml(data, tmp_path, "s.toml", types)
    assert [(p.type, p.id) for p in polys] == [("crop", "wheat"), ("hedge", None), ("water", "pond"),
                                                ("bush", "b.0"), ("bush", "b.1")]
    crop = Polygon(polys[0].vertices)
    assert len(polys[0].vertices) == 4 and crop.is_valid
    assert shapely.Point(0, 0).distance(crop) < 1e-6  # the origin is the crop field's first corner
    assert math.isclose(Polygon(polys[2].vertices).area, 24 * 0.5 * 18 * 11 * math.sin(2 * math.pi / 24),
                        rel_tol=1e-3)
    assert vegetation_from_toml({"vegetation_geojson": "veg.geojson"}, tmp_path, "s.toml", types) is None
    with pytest.raises(ScenarioError, match=r"s.toml: vegetation_geojson: .*features\[1\].properties.type"):
        vegetation_from_toml(data, tmp_path, "s.toml", ["crop"])


@pytest.mark.parametrize("extra, field", [
    ({"vegetation_crs": "EPSG:4326"}, "frame"),
    ({"vegetation_crs": "EPSG:99999999", "frame": {"kind": "utm", "zone": "32N"}}, "vegetation_crs"),
    ({"vegetation_crs": 4326, "frame": {"kind": "utm", "zone": "32N"}}, "vegetation_crs"),
    ({"frame": {"kind": "lambert"}}, "frame.kind"),
    ({"frame": {"kind": "local"}}, "frame.origin_lonlat"),
    ({"frame": {"kind": "local", "origin_lonlat": [8.6, 95.0]}}, "frame.origin_lonlat"),
    ({"frame": {"kind": "local", "origin_lonlat": "8.6, 47.4"}}, "frame.origin_lonlat"),
    ({"frame": {"kind": "utm"}}, "frame.zone"),
    ({"frame": {"kind": "utm", "zone": "61N"}}, "frame.zone"),
    ({"frame": {"kind": "local", "origin_lonlat": [8.6, 47.4], "zone": "32N"}}, "frame.zone"),
    ({"frame": {"kind": "utm", "zone": "32N", "datum": "x"}}, "frame"),
    ({"frame": "utm"}, "frame"),
])
def test_bad_scenario_keys_name_file_and_field(tmp_path, extra, field):
    with pytest.raises(ScenarioError) as e:
        frame_from_toml(scenario_keys(tmp_path, **extra), "s.toml")
    assert str(e.value).startswith(f"s.toml: {field}: "), str(e.value)
