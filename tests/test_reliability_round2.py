"""Issue 19: the newer surfaces (Nav2 maps, GIS, bench, generate, outputs) refuse bad input in one
line, never hang, never lose a result. Generated hostile inputs by class: special files, alias
bombs, oversized counts and images, hostile values (hypothesis), generate-then-load, foreign
result stores, a peer that never answers, ``kill -9`` of a sweep.

Every test counts what it generated and how it was handled in ``COUNTS``; run with ``-s`` to see
them. Anything that could block is bounded in time (``SIGALRM``, subprocess timeouts).
"""

from __future__ import annotations

import collections
import contextlib
import io
import json
import math
import os
import signal
import socket
import struct
import sys
import threading
import time
import warnings
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vegplan.errors import BridgeError, ScenarioError, VegplanError

COUNTS: collections.Counter[str] = collections.Counter()
FAST = settings(max_examples=100, deadline=None, suppress_health_check=list(HealthCheck))


@pytest.fixture(scope="module", autouse=True)
def _report_counts():
    yield
    sys.stderr.write("\nreliability round 2 counts: " + json.dumps(dict(sorted(COUNTS.items()))) + "\n")


@contextlib.contextmanager
def within(seconds: float):
    """Fail (instead of hanging) when the block takes longer than ``seconds``."""
    def expire(signum, frame):
        raise TimeoutError(f"took longer than {seconds} s: it would have hung")

    old = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def one_line(msg: str) -> bool:
    return "\n" not in msg and 0 < len(msg) <= 600


def cli(*argv: str) -> tuple[int, str, str]:
    from vegplan.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()


def user_error(code: int, out: str, err: str, *needles: str) -> bool:
    return (code == 2 and err.count("\n") == 1 and err.startswith("vegplan: error: ")
            and "Traceback" not in err and all(n in err for n in needles))


# -- Nav2 maps ---------------------------------------------------------------------------------

PGM = b"P5\n4 3\n255\n" + bytes([0, 255, 128, 10, 200, 0, 255, 30, 90, 255, 0, 254])
MAP_FIELDS = {"image": "m.pgm", "resolution": "0.1", "origin": "[0.0, 0.0, 0.0]", "negate": "0",
              "occupied_thresh": "0.65", "free_thresh": "0.196", "mode": "scale"}


def map_yaml(folder: Path, picture: bytes | None = PGM, **fields: str) -> Path:
    if picture is not None:
        (folder / "m.pgm").write_bytes(picture)
    body = {**MAP_FIELDS, **fields}
    p = folder / "m.yaml"
    p.write_text("".join(f"{k}: {v}\n" for k, v in body.items() if v is not None))
    return p


def read_map(p: Path):
    from vegplan.maps.nav2 import read_nav2_map

    return read_nav2_map(p)


def test_a_map_reads_resolution_in_exponent_form_as_map_server_does(tmp_path):
    for text, value in (("2e-1", 0.2), ("1E-1", 0.1), ("5.0e-2", 0.05), ("+1e0", 1.0)):
        assert read_map(map_yaml(tmp_path, resolution=text)).resolution == value


def billion_laughs(levels: int = 9) -> str:
    lines = ['l0: &l0 "lol"']
    for i in range(1, levels + 1):
        lines.append(f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("field", ["image", "origin", "mode", "negate", "resolution", "free_thresh"])
def test_an_alias_bomb_in_any_field_is_refused_at_once(tmp_path, field):
    p = map_yaml(tmp_path, **{field: "*l9"})
    p.write_text(billion_laughs() + p.read_text())
    COUNTS["Nav2 alias bombs generated"] += 1
    t0 = time.perf_counter()
    with within(5), pytest.raises(BridgeError) as e:
        read_map(p)
    assert time.perf_counter() - t0 < 2.0 and one_line(str(e.value)) and "alias" in str(e.value)
    assert str(p) in str(e.value) and "lol" not in str(e.value)
    COUNTS["Nav2 alias bombs refused"] += 1


@pytest.fixture
def special_files(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    folder = tmp_path / "folder"
    folder.mkdir()
    return {"fifo": str(fifo), "device": "/dev/zero", "folder": str(folder), "nul": "a\\0b"}


@pytest.mark.parametrize("kind", ["fifo", "device", "folder", "nul"])
def test_special_files_as_a_map_yaml_or_its_image_are_refused_without_blocking(tmp_path, special_files, kind):
    path = special_files[kind]
    COUNTS["Nav2 special files generated"] += 2
    p = map_yaml(tmp_path, picture=None, **{"image": json.dumps(path)})
    with within(5), pytest.raises(BridgeError) as e:
        read_map(p)
    assert one_line(str(e.value)) and "image" in str(e.value), e.value
    with within(5), pytest.raises(BridgeError) as e:
        read_map(Path(path.replace("\\0", "\0")))
    assert one_line(str(e.value))
    COUNTS["Nav2 special files refused"] += 2


def pgm(width: int, height: int, maxval: int = 255, data: bytes | None = None) -> bytes:
    return f"P5\n{width} {height}\n{maxval}\n".encode() + (data if data is not None else b"\0" * 16)


def png_header(width: int, height: int) -> bytes:
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64))
            + chunk(b"IEND", b""))


@pytest.mark.parametrize("image, needle", [
    (pgm(2, 2, 0), "maxval"), (pgm(2, 2, 70000), "maxval"), (pgm(8000, 8000), "pixels"),
    (pgm(20000, 20000), "pixels"), (png_header(8000, 8000), "pixels"), (png_header(100000, 100000), "pixels"),
    (pgm(20, 20, 255, b"\0" * 4), "cannot decode"), (b"not an image", "cannot read"), (b"", "cannot read"),
])
def test_bad_or_huge_images_are_refused_from_their_header(tmp_path, image, needle):
    COUNTS["Nav2 images generated"] += 1
    p = map_yaml(tmp_path, picture=image)
    t0 = time.perf_counter()
    with within(10), pytest.raises(BridgeError) as e:
        read_map(p)
    assert time.perf_counter() - t0 < 3.0 and one_line(str(e.value)) and needle in str(e.value), e.value
    COUNTS["Nav2 images refused"] += 1


yaml_values = st.one_of(
    st.sampled_from(["9" * 400, "-" + "9" * 400, "9" * 5000, "1e999", ".nan", ".inf", "-.inf", "0", "-0.1", "1e-300",
                     "true", "null", "[]", "{}", "[1, 2]", "[0, 0, 0]", "[1e400, 0, 0]", "[0, 0, 1e-12]",
                     '"a\\0b"', '"\\x00"', "'m.pgm'", "!!binary aGVsbG8=", "!!python/object:os.system {}",
                     "2001-12-14", "0x1F", "0o17", "1_000", "~", "[" * 200 + "]" * 200, "{a: [" + "{b: " * 50 + "1"
                     + "}" * 50 + "]}", "? [a]\n: 1", "1e7", "[1e8, 0, 0]", "[-1e7, 1e7, 0]", "trinary", "raw",
                     "scale", "other", "1", "2"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr), st.integers().map(str),
    st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=6).map(json.dumps),
)


@FAST
@given(st.dictionaries(st.sampled_from(sorted(MAP_FIELDS)), yaml_values, max_size=3), st.data())
def test_hostile_map_yaml_values_read_or_fail_in_one_line(tmp_path_factory, fields, data):
    folder = tmp_path_factory.mktemp("map")
    COUNTS["Nav2 hostile YAML maps generated"] += 1
    p = map_yaml(folder, **fields)
    try:
        with within(10):
            layer = read_map(p)
    except BridgeError as e:
        assert one_line(str(e)) and str(p) in str(e), e
        COUNTS["Nav2 hostile YAML maps refused in one line"] += 1
    else:
        assert np.all(np.isfinite(layer.costs)) and layer.resolution > 0
        COUNTS["Nav2 hostile YAML maps read"] += 1


@FAST
@given(st.one_of(st.integers(0, 12), st.integers(0, 2**20)), st.one_of(st.integers(0, 12), st.integers(0, 2**20)),
       st.one_of(st.sampled_from([1, 255, 65535]), st.integers(-1, 2**17)), st.data())
def test_hostile_pgm_headers_read_or_fail_in_one_line(tmp_path_factory, w, h, maxval, data):
    size = w * h * (2 if maxval > 255 else 1)
    body = data.draw(st.one_of(st.binary(min_size=size, max_size=size) if size <= 300 else st.just(b"\0" * 16),
                               st.binary(max_size=64)))
    folder = tmp_path_factory.mktemp("pgm")
    COUNTS["Nav2 hostile PGM headers generated"] += 1
    p = map_yaml(folder, picture=pgm(w, h, maxval, body))
    try:
        with within(10):
            layer = read_map(p)
    except BridgeError as e:
        assert one_line(str(e)), e
        COUNTS["Nav2 hostile PGM headers refused in one line"] += 1
    else:
        assert layer.shape == (h, w) and np.all((layer.costs >= 0) & (layer.costs <= 254))
        COUNTS["Nav2 hostile PGM headers read"] += 1


# -- scenarios standing on hostile map files -----------------------------------------------------

SCENARIO = """
name = "s"
resolution = 0.5
{extra}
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
[types.grass]
prior_mean = 20.0
prior_std = 15.0
true_slowdown_mean = 0.1
"""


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


# -- GIS ---------------------------------------------------------------------------------------

ORIGIN = (8.6012, 47.4120)


def lonlat_square(lon: float = ORIGIN[0], lat: float = ORIGIN[1], d: float = 1e-4) -> list:
    return [[[lon, lat], [lon + d, lat], [lon + d, lat + d], [lon, lat + d], [lon, lat]]]


def collection(coords=None, gtype="Polygon", props=None, crs=None) -> dict:
    d = {"type": "FeatureCollection", "features": [{"type": "Feature", "properties": props or {"type": "grass"},
                                                    "geometry": {"type": gtype, "coordinates":
                                                                 coords if coords is not None else lonlat_square()}}]}
    if crs is not None:
        d["crs"] = crs
    return d


def project(fc, kind="local", zone=None, crs=None):
    from vegplan.maps.gis import LocalFrame, project_feature_collection

    frame = LocalFrame(kind, ORIGIN, zone) if kind == "local" else LocalFrame(kind, None, zone)
    return project_feature_collection(fc, frame, crs, "v.geojson")


def named(name):
    return {"type": "name", "properties": {"name": name}}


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


@FAST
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


def scenario_with_geojson(tmp_path: Path, fc: dict, extra: str = "", bounds=(0.0, 0.0, 10.0, 6.0)) -> Path:
    (tmp_path / "v.geojson").write_text(json.dumps(fc))
    text = SCENARIO.format(extra='vegetation_geojson = "v.geojson"\n' + extra)
    text = text.replace("xmax = 10.0", f"xmax = {bounds[2]}").replace("ymax = 6.0", f"ymax = {bounds[3]}")
    text = text.replace("xmin = 0.0", f"xmin = {bounds[0]}").replace("ymin = 0.0", f"ymin = {bounds[1]}")
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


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


def test_builtin_scenarios_load_without_warnings():
    from vegplan import load_scenario
    from vegplan.scenario import builtin_scenarios

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for name in builtin_scenarios():
            load_scenario(name)


# -- generate: only what the loader accepts, never a hang ---------------------------------------

gen_float = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                      st.sampled_from([0.0, -1.0, 1e-5, 1e7, 1e9, 1e308, 5e6, 4.0, 4.0000001, 2.0]))


def generate_and_load(tmp_path_factory, **options) -> bool:
    """Generate with ``options``; when that succeeds, write and load the scenario back (True)."""
    from vegplan import load_scenario
    from vegplan.generate import generate_scenario, write_scenario

    seed = options.pop("seed")
    try:
        with within(30):
            s = generate_scenario(seed, **options)
    except ValueError as e:
        assert one_line(str(e)), e
        return False
    p = tmp_path_factory.mktemp("gen") / "g.toml"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a crowded field's mix warning
        write_scenario(p, s)
        back = load_scenario(p)
    assert len(back.obstacles) == len(s.obstacles) and back.bounds == s.bounds and back.resolution == s.resolution
    return True


gen_options = dict(
    seed=st.integers(0, 2**63 - 1), size_m=st.tuples(st.floats(4.01, 60.0), st.floats(2.01, 40.0)),
    density=st.floats(0.0, 30.0), resolution=st.floats(0.05, 2.0), belts=st.integers(0, 4),
    patch_radius_m=st.floats(0.1, 5.0), priors=st.sampled_from(["right", "swapped", "pessimistic", "optimistic",
                                                                "random"]),
    mix=st.one_of(st.none(), st.dictionaries(st.sampled_from(["grass", "bush", "tree", "rock"]), st.floats(0.0, 1.0),
                                             min_size=1)),
    name=st.one_of(st.none(), st.text(min_size=1, max_size=6), st.sampled_from(["a\x00b", "\x7f", '"', "\n", "[x]"])))


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(**gen_options)
def test_generate_then_load_over_the_options(tmp_path_factory, **options):
    COUNTS["generate option sets generated"] += 1
    if generate_and_load(tmp_path_factory, **options):
        COUNTS["generate option sets written and loaded back"] += 1
    else:
        COUNTS["generate option sets refused in one line"] += 1


gen_hostile = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                        st.sampled_from([0.0, -1.0, 1e-5, 1e7, 1e9, 1e308, 5e6, 5e6 + 1, 4.0, 2.0]))


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.data(), st.sampled_from(["seed", "size_m", "density", "resolution", "belts", "patch_radius_m", "mix",
                                   "name"]))
def test_generate_with_one_hostile_option_loads_back_or_is_refused_in_one_line(tmp_path_factory, data, field):
    options = {k: data.draw(v) for k, v in gen_options.items()}
    options[field] = data.draw({
        "seed": st.sampled_from([-1, 2**63, 2**64, True]), "size_m": st.tuples(gen_hostile, gen_hostile),
        "belts": st.sampled_from([-1, 1001, 10**9, True]), "name": st.sampled_from(["", "\ud800"]),
        "mix": st.dictionaries(st.sampled_from(["grass", "bush", "cactus"]), gen_hostile, min_size=1),
    }.get(field, gen_hostile))
    COUNTS["generate hostile option sets generated"] += 1
    if generate_and_load(tmp_path_factory, **options):
        COUNTS["generate hostile option sets written and loaded back"] += 1
    else:
        COUNTS["generate hostile option sets refused in one line"] += 1


@pytest.mark.parametrize("argv, needle", [
    (["--size", "4.5x2.5", "--density", "100"], "could be placed"),
    (["--density", "1e9"], "obstacles, more than"),
    (["--size", "1e7x1e7"], "at most"),
    (["--size", "1000x1000", "--resolution", "0.1"], "cells"),
    (["--count", "100000000000"], "--count"),
    (["--patch-radius", "1e9"], "patch radius"),
    (["--size", "nanx30"], "finite"),
])
def test_generate_refuses_what_would_hang_or_not_load_in_one_line(tmp_path, argv, needle):
    COUNTS["generate hostile command lines generated"] += 1
    out = tmp_path / "g.toml"
    with within(30):
        code, stdout, err = cli("generate", str(out), *argv)
    assert user_error(code, stdout, err, needle), err
    assert not out.exists() and list(tmp_path.iterdir()) == []
    COUNTS["generate hostile command lines refused in one line"] += 1


def test_generate_into_a_folder_that_cannot_be_made_is_one_line(tmp_path):
    (tmp_path / "file").write_text("x")
    for target in (tmp_path / "file" / "sub", Path("/proc/no/such"), tmp_path / ("n" * 300)):
        code, out, err = cli("generate", str(target), "--count", "2")
        assert user_error(code, out, err), err


# -- bench: counts, options, result stores, peers, processes ------------------------------------

def bench(tmp_path: Path, *argv: str) -> tuple[int, str, str]:
    return cli("bench", "boxed_in", "--planners", "astar", "--no-plot", "-q", "--out", str(tmp_path / "b"), *argv)


@pytest.mark.parametrize("argv, needle", [
    (["--seeds", "100000000000"], "--seeds"), (["--seeds", "1000000", "--pairs", "10000"], "runs"),
    (["--pairs", "-1"], "--pairs"), (["-o", "astar.heuristic_weight=-5"], "heuristic_weight"),
    (["-o", "astar.heuristic_weight=nan"], "heuristic_weight"), (["-o", "astar.bogus=1"], "bogus"),
    (["--out", "/dev/null/x"], "--out"), (["--out", "a\0b"], "NUL"), (["--out", "n" * 300], "longer"),
])
def test_bench_refuses_bad_counts_options_and_outputs_in_one_line_before_any_run(tmp_path, argv, needle):
    COUNTS["bench hostile command lines generated"] += 1
    t0 = time.perf_counter()
    with within(30):
        code, out, err = bench(tmp_path, *argv)
    assert user_error(code, out, err, needle), err
    assert time.perf_counter() - t0 < 10 and not (tmp_path / "b").exists()
    COUNTS["bench hostile command lines refused in one line"] += 1


def test_bench_jobs_are_capped_at_the_runs_and_the_cpus(tmp_path):
    code, out, err = bench(tmp_path, "--seeds", "3", "--jobs", "100000", "--json")
    assert code == 0, err
    jobs = json.loads(out)["sweep"]["executor"]
    n = int(jobs.split(" x ")[1])
    assert 1 <= n <= min(3, len(os.sched_getaffinity(0))), jobs


@pytest.mark.parametrize("kind", ["corrupt", "foreign", "foreign-runs", "folder", "empty"])
def test_a_results_file_that_is_not_a_result_store_is_one_line(tmp_path, kind):
    import sqlite3

    folder = tmp_path / "b"
    folder.mkdir()
    db = folder / "results.sqlite"
    if kind == "corrupt":
        db.write_bytes(b"SQLite format 3\0" + os.urandom(2000))
    elif kind == "folder":
        db.mkdir()
    elif kind == "empty":
        db.write_bytes(b"")
    else:
        con = sqlite3.connect(db)
        con.execute("CREATE TABLE runs (id INTEGER, what TEXT)" if kind == "foreign-runs"
                    else "CREATE TABLE invoices (id INTEGER, total REAL)")
        con.commit()
        con.close()
    COUNTS["bench foreign result stores generated"] += 1
    code, out, err = bench(tmp_path)
    if kind == "empty":  # an empty file is an empty SQLite database: the store is made in it
        assert code == 0, err
        COUNTS["bench foreign result stores used"] += 1
        return
    assert user_error(code, out, err, "results.sqlite"), err
    if kind in ("foreign", "foreign-runs"):
        con = sqlite3.connect(db)  # left as it was
        assert {r[0] for r in con.execute("SELECT name FROM sqlite_master")} == {"runs" if kind == "foreign-runs"
                                                                                else "invoices"}
        con.close()
    COUNTS["bench foreign result stores refused in one line"] += 1


@pytest.fixture
def silent_server():
    """A TCP server that accepts connections and never answers (or answers HTTP)."""
    servers = []

    def start(http: bool) -> str:
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        s.listen(8)
        conns: list = []

        def serve():
            while True:
                try:
                    c, _ = s.accept()
                except OSError:
                    return
                conns.append(c)
                if http:
                    c.sendall(b"HTTP/1.0 200 OK\r\nContent-Length: 5\r\n\r\nhello")

        threading.Thread(target=serve, daemon=True).start()
        servers.append((s, conns))
        return f"tcp://127.0.0.1:{s.getsockname()[1]}"

    yield start
    for s, conns in servers:
        s.close()
        for c in conns:
            c.close()


@pytest.mark.parametrize("http", [False, True])
def test_a_cluster_address_that_is_not_dask_is_refused_in_bounded_time(tmp_path, silent_server, http):
    pytest.importorskip("distributed")
    address = silent_server(http)
    COUNTS["bench foreign cluster peers generated"] += 1
    t0 = time.perf_counter()
    with within(40):
        code, out, err = bench(tmp_path, "--cluster", address, "--cluster-timeout", "1")
    assert user_error(code, out, err, "cannot reach the scheduler"), err
    assert time.perf_counter() - t0 < 20
    COUNTS["bench foreign cluster peers refused in bounded time"] += 1


def test_a_sweep_whose_executor_stops_answering_loses_the_runs_instead_of_waiting(tmp_path):
    import concurrent.futures as cf

    from vegplan import load_scenario
    from vegplan.bench import ResultStore, RunTask
    from vegplan.bench.request import BenchRequest, parse_planners
    from vegplan.bench.sweep import run_sweep

    class Silent(cf.Executor):  # a scheduler that took the runs and went quiet
        def submit(self, fn, *args, **kwargs):
            return cf.Future()

    s = load_scenario("boxed_in")
    tasks = [RunTask(k, s) for k in BenchRequest(("boxed_in",), parse_planners("astar"), seeds=3).expand()]
    with ResultStore(tmp_path) as store, within(10):
        res = run_sweep(tasks, store, Silent(), stall_timeout_s=0.5)
    assert res.lost == 3 and res.executed == 0


def descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = collections.defaultdict(list)
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = Path(f"/proc/{d}/stat").read_text()
            except OSError:
                continue
            children[int(stat.rsplit(")", 1)[1].split()[1])].append(int(d))
    out, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.add(c)
            todo.append(c)
    return out


def alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl(PR_SET_PDEATHSIG) is Linux's")
def test_kill_9_of_a_sweep_leaves_no_worker_running(tmp_path):
    """(Without the guard of vegplan.bench.sweep this fails: two workers and their runs outlive
    the sweep.)"""
    import subprocess

    cmd = [sys.executable, "-m", "vegplan.bench.cli", "bench", "boxed_in", "field", "--mode", "mission",
           "--planners", "astar", "--seeds", "20", "--jobs", "2", "--no-plot", "-q", "--out", str(tmp_path / "b")]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        want = 3  # two workers and a run forked by one
        while len(kids := descendants(p.pid)) < want and time.monotonic() < deadline:
            time.sleep(0.1)
        assert len(kids) >= want, "the sweep never started its workers"
        time.sleep(0.5)
        kids = descendants(p.pid)
        p.kill()
        p.wait(10)
        deadline = time.monotonic() + 10
        while any(alive(k) for k in kids) and time.monotonic() < deadline:
            time.sleep(0.1)
        COUNTS["bench kill -9 trials"] += 1
        assert not [k for k in kids if alive(k)], "workers outlived the killed sweep"
        COUNTS["bench kill -9 trials without an orphan"] += 1
    finally:
        for k in descendants(p.pid) | set(kids if "kids" in dir() else ()):
            with contextlib.suppress(OSError):
                os.kill(k, signal.SIGKILL)
        p.kill()


# -- outputs -----------------------------------------------------------------------------------

def test_an_atomic_write_follows_a_symlink_and_leaves_no_temporary_of_a_dead_writer(tmp_path):
    from vegplan._io import atomic_write

    real = tmp_path / "real.json"
    real.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(real)
    orphan = tmp_path / ".real.json.999999999.abcd.tmp"  # a writer killed mid-write
    orphan.write_text("half")
    atomic_write(link, lambda fh: fh.write(b"new"))
    assert link.is_symlink() and real.read_text() == "new" and not orphan.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.json", "real.json"]


@pytest.mark.parametrize("target", ["file/sub", "/proc/no/such", "n" * 300, "a\0b", "/dev/null"])
def test_export_to_a_folder_that_cannot_be_made_is_one_line(tmp_path, target):
    (tmp_path / "file").write_text("x")
    path = target if target.startswith("/") else str(tmp_path / target)
    COUNTS["export hostile output folders generated"] += 1
    code, out, err = cli("export", "boxed_in", "-o", path)
    assert user_error(code, out, err, "-o"), err
    COUNTS["export hostile output folders refused in one line"] += 1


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


def test_a_run_the_store_cannot_record_is_a_user_error_and_keeps_what_is_recorded(tmp_path):
    import sqlite3

    from vegplan.bench import ResultStore

    code, out, err = bench(tmp_path, "--seeds", "2", "--jobs", "1")
    assert code == 0, err

    class FullDisk:  # the connection of a store whose disk filled up
        def __init__(self, db):
            self.db = db

        def __enter__(self):
            return self.db.__enter__()

        def __exit__(self, *exc):
            return self.db.__exit__(*exc)

        def execute(self, sql, *args):
            if sql.startswith("INSERT INTO runs"):
                raise sqlite3.OperationalError("database or disk is full")
            return self.db.execute(sql, *args)

    with ResultStore(tmp_path / "b") as st:
        rec = next(st.records())
        st.forget([rec.status])
        real, st._db = st._db, FullDisk(st._db)
        with pytest.raises(VegplanError, match="cannot record a run .*database or disk is full.* run the same"):
            st.add(rec)
        st._db = real
        assert len(st) == 0  # both runs were forgotten; the failed insert left no half-written row
