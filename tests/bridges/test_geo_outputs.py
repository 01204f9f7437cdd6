"""Georeferenced outputs of a mission on a scenario with a [frame], read back independently:
the recording's /fix (sensor_msgs/msg/NavSatFix) with rosbags' ROS 2 Humble type store, the
``--geojson`` file with json and pyproj (projected forward again to the frame's metres)."""

import json
import math

import numpy as np
import pytest

from vegplan.cli import main

SCENARIO = "tests/data/geo/geo_field.toml"


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("geo")
    rec, geo = d / "run.mcap", d / "run.geojson"
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["run", SCENARIO, "--sim", "kinematic", "--no-plot", "-q", "--json", "--record", str(rec),
                     "--geojson", str(geo)])
    assert code == 0
    return rec, geo, json.loads(buf.getvalue())


def test_the_recording_carries_navsatfix_at_the_control_rate(outputs):
    from pyproj import Transformer
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    rec, _, report = outputs
    with AnyReader([rec], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
        conns = [c for c in r.connections if c.topic == "/fix"]
        assert conns and conns[0].msgtype == "sensor_msgs/msg/NavSatFix"
        fixes = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages(connections=conns)]
        odom = [r.deserialize(raw, c.msgtype) for c, _, raw in
                r.messages(connections=[c for c in r.connections if c.topic == "/odom"])]
    assert len(fixes) == len(odom) > 100
    to_frame = Transformer.from_crs("EPSG:4326", "+proj=tmerc +lat_0=47.412 +lon_0=8.6012 +k=1 +x_0=0 +y_0=0 "
                                    "+datum=WGS84 +units=m +no_defs", always_xy=True)
    for f, o in zip(fixes[::25], odom[::25]):
        x, y = to_frame.transform(f.longitude, f.latitude)
        assert math.hypot(x - o.pose.pose.position.x, y - o.pose.pose.position.y) < 1e-6
        assert f.status.status == 0 and f.header.frame_id == "base_link"
    assert 8.6 < fixes[-1].longitude < 8.61 and 47.41 < fixes[-1].latitude < 47.42


def test_the_geojson_is_lonlat_and_projects_back_onto_the_mission(outputs):
    from pyproj import Geod, Transformer

    from vegplan.scenario import load_scenario

    _, geo, report = outputs
    fc = json.loads(geo.read_text())
    assert fc["type"] == "FeatureCollection" and "crs" not in fc
    kinds = [f["properties"]["kind"] for f in fc["features"]]
    assert kinds.count("driven") == 1 and kinds.count("plan") == report["replans"] + 1
    sc = load_scenario(SCENARIO)
    obstacles = [f for f in fc["features"] if f["properties"]["kind"] == "obstacle"]
    assert [f["properties"]["id"] for f in obstacles] == [o.id for o in sc.obstacles]
    to_frame = Transformer.from_crs("EPSG:4326", "+proj=tmerc +lat_0=47.412 +lon_0=8.6012 +k=1 +x_0=0 +y_0=0 "
                                    "+datum=WGS84 +units=m +no_defs", always_xy=True)
    geod = Geod(ellps="WGS84")
    for f, o in zip(obstacles, sc.obstacles):
        ring = np.asarray(f["geometry"]["coordinates"][0])
        assert (-180 <= ring[:, 0]).all() and (np.abs(ring[:, 1]) <= 90).all()
        area, _ = geod.polygon_area_perimeter(ring[:, 0], ring[:, 1])
        assert area > 0  # counter-clockwise exterior (RFC 7946)
        assert abs(area - o.polygon.area) < 1e-3 * o.polygon.area
        x, y = to_frame.transform(ring[:-1, 0], ring[:-1, 1])
        assert np.allclose(sorted(zip(x, y)), sorted(map(tuple, np.asarray(o.vertices))), atol=1e-6)
        p = f["properties"]
        assert 0 <= p["cost"] <= 254 and p["belief_mean"] == pytest.approx(report["beliefs"][o.type]["mean"])
    measured = {m["id"]: m["measured_slowdown"] for m in report["measurements"]}
    assert {f["properties"]["id"]: f["properties"]["measured_slowdown"] for f in obstacles
            if f["properties"]["measured_slowdown"] is not None} == measured
    driven = next(f for f in fc["features"] if f["properties"]["kind"] == "driven")
    lon, lat = np.asarray(driven["geometry"]["coordinates"]).T
    length = geod.line_length(lon, lat)
    assert length == pytest.approx(report["distance_m"], rel=1e-3)
