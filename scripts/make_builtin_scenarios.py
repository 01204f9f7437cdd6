"""Regenerate the built-in scenario files in ``vegplan/scenarios/`` (deterministic, seed 7).

Run from the repository root: ``python scripts/make_builtin_scenarios.py``. The TOML files are
the source of truth; this script only records how they were made.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parents[1] / "vegplan" / "scenarios"

TYPES = {
    "grass": dict(prior_mean=20.0, prior_std=15.0, true_slowdown_mean=0.12, true_slowdown_std=0.03, color="#8bc34a"),
    "bush": dict(prior_mean=140.0, prior_std=40.0, true_slowdown_mean=0.35, true_slowdown_std=0.08, color="#33691e"),
    "tree": dict(prior_mean=250.0, prior_std=6.0, true_slowdown_mean=1.0, true_slowdown_std=0.0, color="#5d4037"),
    "rock": dict(prior_mean=240.0, prior_std=10.0, true_slowdown_mean=1.0, true_slowdown_std=0.0, color="#757575"),
    "wall": dict(prior_mean=254.0, prior_std=0.0, true_slowdown_mean=1.0, true_slowdown_std=0.0, color="#212121"),
}


def fmt(v: float) -> str:
    return f"{v:.3f}".rstrip("0").rstrip(".") if v != int(v) else f"{v:.1f}"


def header(name, desc, bounds, res, start, goal, types) -> list[str]:
    lines = [f'name = "{name}"', f'description = "{desc}"', f"resolution = {fmt(res)}", "",
             "[bounds]"]
    lines += [f"{k} = {fmt(v)}" for k, v in zip(("xmin", "ymin", "xmax", "ymax"), bounds)]
    for key, pose in (("start", start), ("goal", goal)):
        lines += ["", f"[{key}]", f"x = {fmt(pose[0])}", f"y = {fmt(pose[1])}", f"yaw = {fmt(pose[2])}"]
    for t in types:
        lines += ["", f"[types.{t}]"]
        for k, v in TYPES[t].items():
            lines.append(f'{k} = "{v}"' if isinstance(v, str) else f"{k} = {fmt(v)}")
    return lines


def poly_entry(oid, t, verts) -> list[str]:
    pts = ", ".join(f"[{fmt(x)}, {fmt(y)}]" for x, y in verts)
    return ["", "[[obstacles]]", f'id = "{oid}"', f'type = "{t}"', f"polygon = [{pts}]"]


def circle_entry(oid, t, c, r) -> list[str]:
    return ["", "[[obstacles]]", f'id = "{oid}"', f'type = "{t}"',
            f"circle = {{ center = [{fmt(c[0])}, {fmt(c[1])}], radius = {fmt(r)} }}"]


def blob(rng, cx, cy, rx, ry, n, dent=False):
    a = np.sort(rng.uniform(0, 2 * math.pi, n))
    rad = rng.uniform(0.85, 1.1, n)
    if dent:  # a non-convex patch: every other vertex pulled in
        rad[::2] *= 0.6
    return [(cx + rx * r * math.cos(t), cy + ry * r * math.sin(t)) for t, r in zip(a, rad)]


def field() -> str:
    rng = np.random.default_rng(7)
    lines = header("field", "40 m x 30 m: a belt of grass and bush across the whole way, with trees "
                   "and rocks in it; every obstacle lethal finds no path (the paper's Figure 2)",
                   (0, 0, 40, 30), 0.2, (3, 15, 0), (37, 15, 0), ["grass", "bush", "tree", "rock"])
    k = 0
    for cx in (15.0, 20.0, 25.0):
        for cy in np.arange(1.0, 30.0, 3.5):
            t = "bush" if rng.random() < 0.35 else "grass"
            verts = blob(rng, cx + rng.uniform(-0.5, 0.5), cy, 3.4, 2.6, 9, dent=rng.random() < 0.2)
            lines += poly_entry(f"{t}-{k}", t, verts)
            k += 1
    for i in range(9):
        c = (rng.uniform(14, 26), rng.uniform(2, 28))
        lines += circle_entry(f"tree-{i}", "tree", c, round(rng.uniform(0.2, 0.4), 2))
    for i in range(3):
        c = (rng.uniform(14, 26), rng.uniform(3, 27))
        lines += poly_entry(f"rock-{i}", "rock", blob(rng, *c, 0.6, 0.5, 6))
    return "\n".join(lines) + "\n"


def boxed_in() -> str:
    lines = header("boxed_in", "20 m x 12 m: a wall of overlapping grass discs across the whole map "
                   "that must be crossed", (0, 0, 20, 12), 0.1, (2, 6, 0), (18, 6, 0), ["grass"])
    for i, y in enumerate(np.arange(0.0, 12.01, 0.8)):
        lines += circle_entry(f"grass-{i}", "grass", (10.0, float(y)), 0.6)
    return "\n".join(lines) + "\n"


def resistance_zone() -> str:
    lines = header("resistance_zone", "The paper's 20 m x 20 m world: ten grass discs, three thin trees, "
                   "walls at +-10 m; start (9, -9), goal (-8, 8) across the field",
                   (-10.5, -10.5, 10.5, 10.5), 0.1, (9, -9, 2.325), (-8, 8, 2.325), ["grass", "tree", "wall"])
    grass = [(3, 2), (-4, 5), (6, -3), (1, -6), (8, 7), (-3, 0), (5, 5), (-5, -5), (-6, 2), (7, -7)]
    for i, c in enumerate(grass):
        lines += circle_entry(f"grass-{i}", "grass", c, 1.0)
    for i, c in enumerate([(0, 6), (-7, -1), (3, -2)]):
        lines += circle_entry(f"tree-{i}", "tree", c, 0.1)
    h = 0.1
    walls = {"wall-east": [(10 - h, -10 - h), (10 + h, -10 - h), (10 + h, 10 + h), (10 - h, 10 + h)],
             "wall-west": [(-10 - h, -10 - h), (-10 + h, -10 - h), (-10 + h, 10 + h), (-10 - h, 10 + h)],
             "wall-north": [(-10 - h, 10 - h), (10 + h, 10 - h), (10 + h, 10 + h), (-10 - h, 10 + h)],
             "wall-south": [(-10 - h, -10 - h), (10 + h, -10 - h), (10 + h, -10 + h), (-10 - h, -10 + h)]}
    for oid, v in walls.items():
        lines += poly_entry(oid, "wall", v)
    return "\n".join(lines) + "\n"


def strips() -> tuple[str, str]:
    """Strips of grass and a hedge as a GeoJSON FeatureCollection (as a satellite-derived map
    would arrive), with trees in the TOML."""
    import json

    rng = np.random.default_rng(3)
    feats = []
    for i, (x0, x1, t) in enumerate([(6, 9, "grass"), (12, 13.2, "hedge"), (16, 20, "grass"), (23, 25, "grass")]):
        ys = np.linspace(0, 20, 9)
        left = [(x0 + rng.uniform(-0.4, 0.4), y) for y in ys]
        right = [(x1 + rng.uniform(-0.4, 0.4), y) for y in ys[::-1]]
        ring = [[round(a, 3), round(b, 3)] for a, b in left + right]
        ring.append(ring[0])
        feats.append({"type": "Feature", "properties": {"type": t, "id": f"{t}-strip-{i}"},
                      "geometry": {"type": "Polygon", "coordinates": [ring]}})
    geojson = json.dumps({"type": "FeatureCollection", "features": feats}, indent=1)
    TYPES["hedge"] = dict(prior_mean=180.0, prior_std=40.0, true_slowdown_mean=0.5, true_slowdown_std=0.1,
                          color="#2e7d32")
    lines = header("strips", "30 m x 20 m: strips of grass and a hedge read from a GeoJSON FeatureCollection "
                   "(strips.geojson), as vegetation maps derived from satellite images arrive",
                   (0, 0, 30, 20), 0.1, (2, 10, 0), (28, 10, 0), ["grass", "hedge", "tree"])
    lines.insert(3, 'vegetation_geojson = "strips.geojson"')
    for i, c in enumerate([(12.6, 3.0), (12.6, 8.5), (12.6, 14.0), (18.0, 6.0), (18.0, 16.5)]):
        lines += circle_entry(f"tree-{i}", "tree", c, 0.25)
    return "\n".join(lines) + "\n", geojson


if __name__ == "__main__":
    for name, make in (("field", field), ("boxed_in", boxed_in), ("resistance_zone", resistance_zone)):
        (OUT / f"{name}.toml").write_text(make())
    toml, geojson = strips()
    (OUT / "strips.toml").write_text(toml)
    (OUT / "strips.geojson").write_text(geojson)
