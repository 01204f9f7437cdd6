"""Nav2 map files (YAML + image) on hostile input: YAML alias bombs, special files as the YAML or
its image, huge or broken image headers, generated YAML values and PGM headers. Each reads or
fails with one BridgeError line, in bounded time, without decoding what is too large.
"""

from __future__ import annotations

import json
import struct
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vegplan.errors import BridgeError

from ..hostile import COUNTS, examples, one_line, within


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


@examples(100)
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


@examples(100)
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
