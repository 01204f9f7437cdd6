"""Shared pieces of the fuzz tests: hostile values and the generators that mutate valid documents
into hostile ones, the valid documents themselves, and the checks of a clean refusal (one line,
naming the source; a bounded time).

Each test counts what it generated and how it was handled in :data:`COUNTS`; the counts are
printed at the end of the session (``tests/fuzz/conftest.py``; run with ``-s`` to see them).
"""

from __future__ import annotations

import collections
import contextlib
import io
import json
import math
import signal
from pathlib import Path

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

COUNTS: collections.Counter[str] = collections.Counter()
"""What each fuzz test generated and how it was handled, by description."""


def examples(n: int) -> settings:
    """Hypothesis settings: ``n`` examples, no deadline, no health check."""
    return settings(max_examples=n, deadline=None, suppress_health_check=list(HealthCheck))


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


def named(name):
    return {"type": "name", "properties": {"name": name}}


def scenario_with_geojson(tmp_path: Path, fc: dict, extra: str = "", bounds=(0.0, 0.0, 10.0, 6.0)) -> Path:
    (tmp_path / "v.geojson").write_text(json.dumps(fc))
    text = SCENARIO.format(extra='vegetation_geojson = "v.geojson"\n' + extra)
    text = text.replace("xmax = 10.0", f"xmax = {bounds[2]}").replace("ymax = 6.0", f"ymax = {bounds[3]}")
    text = text.replace("xmin = 0.0", f"xmin = {bounds[0]}").replace("ymin = 0.0", f"ymin = {bounds[1]}")
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p
