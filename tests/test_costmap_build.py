"""The costmap build (raster, row spans, paint, multipliers) is bit for bit the one it replaced.

The reference below is the former implementation, kept verbatim (shapely polygons and their
edges, a per-centre numba raster, the spans cut from the cells and sorted by ``np.argsort``
(stable), the obstacles painted one by one onto a zeroed grid, multipliers by numpy): every
array a :class:`~vegplan.costmap.ScenarioCostmap` keeps is compared with it, element for element
and bit for bit, on the built-in scenarios and on generated fields built to find the edge cases
(many overlapping polygons, belts, equal costs, vertices on cell edges and centres, polygons
across and along the map's edges and off it, non-convex and sliver shapes, a static layer).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import shapely
from numba import njit

from vegplan import costmap_for, load_scenario
from vegplan.beliefs import InstanceCosts
from vegplan.costs import LETHAL
from vegplan.geometry.raster import obstacle_cells_packed, pack_vertices, rings_raster
from vegplan.scenario import Obstacle, builtin_scenarios

# -- the former build, verbatim --------------------------------------------------------------


def _ref_edges(polygons):
    n = len(polygons)
    geoms = np.asarray(list(polygons), dtype=object) if n else np.empty(0, dtype=object)
    parts, poly_of_part = shapely.get_parts(geoms, return_index=True)
    rings, part_of_ring = shapely.get_rings(parts, return_index=True)
    coords, ring_of_coord = shapely.get_coordinates(rings, return_index=True)
    same = ring_of_coord[:-1] == ring_of_coord[1:]
    edges = np.column_stack([coords[:-1][same], coords[1:][same]]) if coords.size else np.empty((0, 4))
    owner = poly_of_part[part_of_ring[ring_of_coord[:-1][same]]] if coords.size else np.empty(0, np.int64)
    order = np.argsort(owner, kind="stable")
    edges = np.ascontiguousarray(edges[order], dtype=np.float64)
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(owner, minlength=n), out=offsets[1:])
    return edges, offsets


@njit
def _ref_raster(edges, eoff, boxes, ncols, res, ox, oy, r2, out):
    n = boxes.shape[0]
    offsets = np.zeros(n + 1, dtype=np.int64)
    xs = np.empty(64)
    near = np.empty(64, dtype=np.int64)
    k = 0
    r = math.sqrt(r2)
    for i in range(n):
        e0, e1 = eoff[i], eoff[i + 1]
        ne = e1 - e0
        if xs.size < ne:
            xs = np.empty(2 * ne)
            near = np.empty(2 * ne, dtype=np.int64)
        r0, r1, c0, c1 = boxes[i, 0], boxes[i, 1], boxes[i, 2], boxes[i, 3]
        for row in range(r0, r1 + 1):
            y = oy + (row + 0.5) * res
            nx = 0
            nn = 0
            for e in range(e0, e1):
                xa, ya, xb, yb = edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
                if (ya > y) != (yb > y):
                    xs[nx] = (xb - xa) * (y - ya) / (yb - ya) + xa
                    nx += 1
                if min(ya, yb) - r <= y <= max(ya, yb) + r:
                    near[nn] = e
                    nn += 1
            for col in range(c0, c1 + 1):
                x = ox + (col + 0.5) * res
                inside = False
                for j in range(nx):
                    if x < xs[j]:
                        inside = not inside
                hit = inside
                if not hit:
                    for j in range(nn):
                        e = near[j]
                        xa, ya, xb, yb = edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
                        dx, dy = xb - xa, yb - ya
                        px, py = x - xa, y - ya
                        ll = dx * dx + dy * dy
                        t = 0.0
                        if ll > 0.0:
                            t = (px * dx + py * dy) / ll
                            t = min(max(t, 0.0), 1.0)
                        qx, qy = px - t * dx, py - t * dy
                        if qx * qx + qy * qy <= r2:
                            hit = True
                            break
                if hit:
                    out[k] = row * ncols + col
                    k += 1
        offsets[i + 1] = k
    return offsets


def _ref_cells_packed(polygons, shape, resolution, origin, radius):
    rows, cols = shape
    ox, oy = origin
    res = float(resolution)
    rad = float(radius)
    n = len(polygons)
    edges, eoff = _ref_edges(polygons)
    bounds = shapely.bounds(np.asarray(list(polygons), dtype=object)).reshape(n, 4) if n else np.empty((0, 4))
    boxes = np.empty((n, 4), dtype=np.int64)
    with np.errstate(invalid="ignore"):
        ok = np.all(np.isfinite(bounds), axis=1)
        b = np.where(ok[:, None], bounds, 0.0)
        boxes[:, 2] = np.maximum(0, np.floor((b[:, 0] - rad - ox) / res - 0.5)).astype(np.int64)
        boxes[:, 3] = np.minimum(cols - 1, np.ceil((b[:, 2] + rad - ox) / res - 0.5)).astype(np.int64)
        boxes[:, 0] = np.maximum(0, np.floor((b[:, 1] - rad - oy) / res - 0.5)).astype(np.int64)
        boxes[:, 1] = np.minimum(rows - 1, np.ceil((b[:, 3] + rad - oy) / res - 0.5)).astype(np.int64)
    boxes[~ok, 1] = -1
    empty = (boxes[:, 1] < boxes[:, 0]) | (boxes[:, 3] < boxes[:, 2])
    boxes[empty, 0], boxes[empty, 1] = 0, -1
    room = int(np.sum(np.where(empty, 0, (boxes[:, 1] - boxes[:, 0] + 1) * (boxes[:, 3] - boxes[:, 2] + 1))))
    dtype = np.int32 if rows * cols < 2**31 else np.int64
    buf = np.empty(room, dtype=dtype)
    offsets = _ref_raster(edges, eoff, boxes, cols, res, float(ox), float(oy), rad * rad, buf)
    return buf[:offsets[-1]].copy(), offsets


@njit
def _ref_row_spans(cells, offsets, ncols):
    n = offsets.size - 1
    nspan = 0
    for o in range(n):
        for p in range(offsets[o], offsets[o + 1]):
            c = cells[p]
            if p == offsets[o] or c != cells[p - 1] + 1 or c % ncols == 0:
                nspan += 1
    start = np.empty(nspan, dtype=cells.dtype)
    length = np.empty(nspan, dtype=np.int32)
    owner = np.empty(nspan, dtype=np.int32)
    k = 0
    for o in range(n):
        p = offsets[o]
        while p < offsets[o + 1]:
            c = cells[p]
            q = p + 1
            while q < offsets[o + 1] and cells[q] == cells[q - 1] + 1 and cells[q] % ncols != 0:
                q += 1
            start[k] = c
            length[k] = q - p
            owner[k] = o
            k += 1
            p = q
    order = np.argsort(start, kind="mergesort")
    return start[order], length[order], owner[order]


@njit
def _ref_paint_all(cells, offsets, obs_costs, out):
    for o in range(offsets.size - 1):
        v = obs_costs[o]
        for p in range(offsets[o], offsets[o + 1]):
            c = cells[p]
            if v > out[c]:
                out[c] = v


def _ref_build(scenario, costs, base=None):
    """Every array the former ``ScenarioCostmap.__init__`` kept, by name."""
    shape = scenario.grid_shape
    nrows, ncols = shape
    cells, offsets = _ref_cells_packed([o.polygon for o in scenario.obstacles], shape, scenario.resolution,
                                       scenario.origin, scenario.footprint_radius)
    sstart, slen, sowner = _ref_row_spans(cells, offsets, ncols)
    row_off = np.searchsorted(sstart, np.arange(nrows + 1, dtype=np.int64) * ncols)
    n = offsets.size - 1
    lo, hi = offsets[:-1], offsets[1:]
    full = hi > lo
    row_lo = np.zeros(n, dtype=np.int64)
    row_hi = np.full(n, -1, dtype=np.int64)
    row_lo[full] = cells[lo[full]] // ncols
    row_hi[full] = cells[hi[full] - 1] // ncols
    flat = np.zeros(shape[0] * shape[1]) if base is None else base.copy()
    _ref_paint_all(cells, offsets, np.asarray(costs, dtype=float), flat)
    m = np.empty(flat.shape)
    np.subtract(LETHAL, flat, out=m)
    with np.errstate(divide="ignore"):
        np.divide(LETHAL, m, out=m)
    return {"_cells": cells, "_offsets": offsets, "_sstart": sstart, "_slen": slen, "_sowner": sowner,
            "_row_off": row_off, "_row_lo": row_lo, "_row_hi": row_hi, "costs": flat.reshape(shape),
            "multipliers": m.reshape(shape)}


# -- the comparison ---------------------------------------------------------------------------


def _same_bits(got: np.ndarray, want: np.ndarray, name: str) -> None:
    got, want = np.asarray(got), np.asarray(want)
    assert got.dtype == want.dtype and got.shape == want.shape, (name, got.dtype, want.dtype, got.shape, want.shape)
    assert np.array_equal(got.view(np.uint8), want.view(np.uint8)), name  # bit for bit (signed zeros, inf)


def assert_build_identical(scenario, costs, static=None) -> None:
    cm = costmap_for(scenario, costs, static)
    base = None if cm.static_costs is None else cm.static_costs.reshape(-1).copy()
    want = _ref_build(scenario, costs, base)
    for name in ("_cells", "_offsets", "_sstart", "_slen", "_sowner", "_row_off", "_row_lo", "_row_hi"):
        _same_bits(getattr(cm, name), want[name], name)
    _same_bits(cm.field.costs, want["costs"], "costs")
    _same_bits(cm.field.multipliers, want["multipliers"], "multipliers")
    assert len(cm.cells) == len(scenario.obstacles)
    for i, c in enumerate(cm.cells):
        _same_bits(c, want["_cells"][want["_offsets"][i]:want["_offsets"][i + 1]], f"cells[{i}]")
    assert len(cm.field.polygons) == len(scenario.obstacles)
    for o, p in zip(scenario.obstacles, cm.field.polygons):
        _same_bits(p, np.array(o.vertices, dtype=float).reshape(-1, 2), f"polygon {o.id}")
    _same_bits(cm.field.polygon_costs, np.asarray(costs, dtype=float), "polygon costs")


def _draw(scenario, seed):
    return InstanceCosts.draw(scenario.prior_beliefs(), scenario.obstacle_types(), np.random.default_rng(seed)).costs


@pytest.mark.parametrize("name", builtin_scenarios())
def test_builtin_scenarios_build_as_before(name):
    s = load_scenario(name)
    for seed in (0, 1):
        assert_build_identical(s, _draw(s, seed))


def _edge_cases(s, rng, k):
    """Obstacles the raster could get wrong: squares centred on every edge and corner of the map,
    strips along and across it, vertices exactly on cell edges and centres, slivers, dented
    (non-convex) stars, tiny ones, one off the map, duplicates of each other."""
    xmin, ymin, xmax, ymax = s.bounds
    res = s.resolution
    out = []
    for j in range(k):
        kind = j % 8
        if kind == 0:  # a square centred on an edge or a corner of the map
            x = float(rng.choice([xmin, xmax, rng.uniform(xmin, xmax)]))
            y = float(rng.choice([ymin, ymax])) if x not in (xmin, xmax) else float(rng.uniform(ymin, ymax))
            h = float(rng.uniform(0.1, 1.5))
            v = ((x - h, y - h), (x + h, y - h), (x + h, y + h), (x - h, y + h))
        elif kind == 1:  # a strip across the map, its sides on cell edges
            y0 = ymin + res * int(rng.integers(0, round((ymax - ymin) / res)))
            v = ((xmin - 1.0, y0), (xmax + 1.0, y0), (xmax + 1.0, y0 + 3 * res), (xmin - 1.0, y0 + 3 * res))
        elif kind == 2:  # vertices on cell edges and centres
            cx = xmin + res * int(rng.integers(0, round((xmax - xmin) / res)))
            cy = ymin + res * int(rng.integers(0, round((ymax - ymin) / res)))
            a, b = res * int(rng.integers(1, 12)), res * (int(rng.integers(1, 12)) + 0.5)
            v = ((cx, cy), (cx + a, cy), (cx + a, cy + b), (cx + 0.5 * res, cy + b))
        elif kind == 3:  # a sliver
            x, y = rng.uniform(xmin, xmax), rng.uniform(ymin, ymax)
            v = ((x, y), (x + rng.uniform(1, 6), y + 1e-3), (x + rng.uniform(0, 6), y + 2e-3))
        elif kind == 4:  # a dented star
            x, y = rng.uniform(xmin, xmax), rng.uniform(ymin, ymax)
            m = int(rng.integers(5, 14))
            ang = np.sort(rng.uniform(0, 2 * math.pi, m))
            r = rng.uniform(0.3, 3.0) * rng.uniform(0.4, 1.0, m)
            r[::2] *= 0.3
            v = tuple(zip((x + r * np.cos(ang)).tolist(), (y + r * np.sin(ang)).tolist()))
        elif kind == 5:  # tiny, under a cell
            x, y = rng.uniform(xmin, xmax), rng.uniform(ymin, ymax)
            d = 0.2 * res
            v = ((x, y), (x + d, y), (x, y + d))
        elif kind == 6:  # off the map
            v = ((xmax + 5, ymax + 5), (xmax + 6, ymax + 5), (xmax + 6, ymax + 6))
        else:  # a copy of an obstacle of the field (the same cells twice)
            v = s.obstacles[int(rng.integers(len(s.obstacles)))].vertices
        if shapely.Polygon(v).is_valid:
            out.append(Obstacle(f"edge-{j}", "grass" if j % 2 else "bush", tuple(v)))
    return out


@pytest.mark.parametrize("seed, size, belts, res", [(0, (40.0, 30.0), 0, 0.2), (1, (60.0, 40.0), 3, 0.1),
                                                    (2, (30.0, 30.0), 2, 0.25), (3, (25.0, 15.0), 1, 0.05)])
def test_generated_fields_build_as_before(seed, size, belts, res):
    """Dense generated fields (overlapping patches, belts), with the edge cases above added, at
    drawn costs, at few distinct costs (many equal, 0 and 254 among them, -0.0 too), and all
    at one cost; and the field rotated by a non-round origin."""
    from vegplan.generate import generate_scenario

    s = generate_scenario(seed, size_m=size, density=14.0, belts=belts, resolution=res)
    rng = np.random.default_rng(seed)
    s = dataclasses.replace(s, obstacles=s.obstacles + tuple(_edge_cases(s, rng, 120)))
    n = len(s.obstacles)
    assert_build_identical(s, _draw(s, seed))
    assert_build_identical(s, rng.choice([-0.0, 0.0, 40.0, 40.0, 139.5, 253.9, 254.0], n))
    assert_build_identical(s, np.full(n, 40.0))
    xmin, ymin, xmax, ymax = s.bounds
    shifted = dataclasses.replace(s, bounds=(xmin - 0.0371, ymin + 0.0113, xmax - 0.0371, ymax + 0.0113))
    assert_build_identical(shifted, _draw(shifted, seed + 1))


def test_a_static_layer_builds_as_before():
    from vegplan.generate import random_scenario
    from vegplan.maps.static import StaticLayer

    s = random_scenario(3, (12.0, 8.0), 60, 0.1)
    rng = np.random.default_rng(4)
    costs = np.zeros((40, 60))
    costs[rng.random(costs.shape) < 0.2] = 254.0
    costs[rng.random(costs.shape) < 0.1] = 120.0
    layer = StaticLayer(costs, 0.25, (s.bounds[0] - 1.0, s.bounds[1] - 0.5))
    assert_build_identical(s, _draw(s, 0), layer)
    assert_build_identical(s, np.full(len(s.obstacles), 0.0), layer)


def test_rings_raster_is_the_shapely_raster_and_the_spans_are_the_cells():
    """On random polygons (the public packed raster): cells as from shapely polygons; spans that
    tile every polygon's cells exactly, in order; closed or short rings go through shapely."""
    rng = np.random.default_rng(7)
    polys = []
    for k in range(300):
        x, y = rng.uniform(-2, 22, 2)
        m = int(rng.integers(3, 12))
        ang = np.sort(rng.uniform(0, 2 * math.pi, m))
        r = rng.uniform(0.05, 3.0) * rng.uniform(0.3, 1.0, m)
        pts = np.column_stack([x + r * np.cos(ang), y + r * np.sin(ang)])
        if k % 7 == 0:
            pts = np.round(pts * 10) / 10
        if shapely.Polygon(pts).is_valid:
            polys.append([tuple(p) for p in pts.tolist()])
    shape, res, origin, radius = (90, 110), 0.2, (-0.05, 0.0), 0.3
    coords, voff = pack_vertices(polys)
    got = rings_raster(coords, voff, shape, res, origin, radius)
    want_cells, want_off = _ref_cells_packed([shapely.Polygon(p) for p in polys], shape, res, origin, radius)
    _same_bits(got.cells, want_cells, "cells")
    _same_bits(got.offsets, want_off, "offsets")
    cells2, off2 = obstacle_cells_packed([shapely.Polygon(p) for p in polys], shape, res, origin, radius)
    _same_bits(cells2, want_cells, "obstacle_cells_packed")
    _same_bits(off2, want_off, "obstacle_cells_packed offsets")
    rebuilt = np.concatenate([np.arange(s, s + n) for s, n in zip(got.span_start, got.span_length)])
    _same_bits(rebuilt.astype(got.cells.dtype), got.cells, "spans tile the cells")
    assert np.all(np.diff(got.span_owner) >= 0)
    closed = [p + [p[0]] for p in polys[:20]]
    c3, v3 = pack_vertices(closed)
    got3 = rings_raster(c3, v3, shape, res, origin, radius)
    _same_bits(got3.cells, want_cells[:want_off[20]], "closed rings")
