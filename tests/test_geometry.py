import math

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon, box

from vegplan.geometry import CollisionWorld, HUSKY, obstacle_cells
from vegplan.geometry.collision import convex_parts
from vegplan import load_scenario


L_SHAPE = Polygon([(0, 3), (4, 3), (4, 7), (3, 7), (3, 4), (0, 4)])


def test_convex_parts_union_is_the_polygon():
    for poly in (L_SHAPE, box(0, 0, 1, 2), load_scenario("field").obstacles[0].polygon):
        parts = [Polygon(p) for p in convex_parts(poly)]
        assert all(p.convex_hull.area == pytest.approx(p.area) for p in parts)
        assert shapely.union_all(parts).symmetric_difference(poly).area < 1e-9


def test_footprint_against_shapely_oracle():
    """The oriented FCL box agrees with an exact shapely rectangle test (non-convex obstacle)."""
    world = CollisionWorld([L_SHAPE, box(6, 0, 7, 1)])
    rng = np.random.default_rng(0)
    agree = 0
    for _ in range(1500):
        x, y, yaw = rng.uniform(-1, 8), rng.uniform(-1, 8), rng.uniform(-math.pi, math.pi)
        rect = Polygon(HUSKY.corners(x, y, yaw))
        d = [rect.distance(L_SHAPE), rect.distance(box(6, 0, 7, 1))]
        if min(abs(v) for v in d) < 1e-6 and min(d) > 0:
            continue  # grazing contact: either answer is right
        want = tuple(i for i, v in enumerate(d) if v == 0 and rect.intersection([L_SHAPE, box(6, 0, 7, 1)][i]).area > 1e-9)
        if any(v == 0 for v in d) and not want:
            continue  # touching only along an edge
        assert world.overlapping(x, y, yaw) == want, (x, y, yaw)
        agree += 1
    assert agree > 1000


def test_box_inside_a_prism_collides():
    # the reason for Convex rather than a hollow BVHModel
    world = CollisionWorld([box(-5, -5, 5, 5)])
    assert world.overlapping(0.0, 0.0, 0.3) == (0,)


def test_raster_against_fcl_oracle():
    s = load_scenario("field")
    shape, res, origin, radius = s.grid_shape, s.resolution, s.origin, s.footprint_radius
    polys = [o.polygon for o in s.obstacles]
    cells = obstacle_cells(polys, shape, res, origin, radius)
    cover = [set(c.tolist()) for c in cells]
    world = CollisionWorld(polys)
    rng = np.random.default_rng(3)
    rows, cols = rng.integers(0, shape[0], 3000), rng.integers(0, shape[1], 3000)
    # also sample near obstacle boundaries, where mistakes would be
    near = np.concatenate(cells)
    pick = rng.choice(near, 1000)
    rows, cols = np.r_[rows, pick // shape[1]], np.r_[cols, pick % shape[1]]
    checked = 0
    for r, c in zip(rows, cols):
        x, y = origin[0] + (c + 0.5) * res, origin[1] + (r + 0.5) * res
        d = [p.distance(shapely.Point(x, y)) for p in polys]
        if any(abs(v - radius) < 1e-4 for v in d):
            continue  # tangent: the polygonal cylinder of FCL may go either way
        want = world.disk_overlapping(x, y, radius)
        got = tuple(i for i in range(len(polys)) if int(r * shape[1] + c) in cover[i])
        assert got == want, (r, c, got, want)
        checked += 1
    assert checked > 3500


def test_raster_zero_radius_and_clipping_at_edges():
    cells = obstacle_cells([box(-1, -1, 1.01, 0.51)], (4, 4), 0.5, (0.0, 0.0), 0.0)
    assert cells[0].tolist() == [0, 1]  # centres (0.25, 0.25) and (0.75, 0.25)
    assert obstacle_cells([box(10, 10, 11, 11)], (4, 4), 0.5, (0.0, 0.0), 0.3)[0].size == 0


def _random_polygons(rng, n, extent):
    """Star-shaped (some dented, non-convex) polygons, a few thin slivers and tiny ones, a few
    with vertices exactly on cell edges or centres, over ``extent`` metres."""
    out = []
    for k in range(n):
        cx, cy = rng.uniform(-1.0, extent + 1.0, 2)
        m = int(rng.integers(3, 12))
        a = np.sort(rng.uniform(0, 2 * math.pi, m))
        r = rng.uniform(0.05, 2.5) * rng.uniform(0.4, 1.0, m)
        if k % 5 == 0:
            r[::2] *= 0.3
        pts = np.column_stack([cx + r * np.cos(a), cy + 0.3 ** (k % 7 == 1) * r * np.sin(a)])
        if k % 9 == 0:
            pts = np.round(pts * 10) / 10  # on cell edges (res 0.2) or centres (res 0.1)
        p = Polygon(pts)
        if p.is_valid and p.area > 0:
            out.append(p)
    return out


def _shapely_cells(poly, shape, res, origin, radius):
    rr, cc = np.mgrid[0:shape[0], 0:shape[1]]
    rr, cc = rr.ravel(), cc.ravel()
    pts = shapely.points(origin[0] + (cc + 0.5) * res, origin[1] + (rr + 0.5) * res)
    hit = shapely.dwithin(poly, pts, radius) if radius > 0 else shapely.intersects(poly, pts)
    return rr * shape[1] + cc, hit, pts


@pytest.mark.parametrize("res, radius", [(0.2, 0.335), (0.1, 0.5), (0.2, 0.0), (0.1, 0.3)])
def test_raster_kernel_against_shapely_dwithin(res, radius):
    """Every cell of every random polygon, over the whole grid (not only the polygon's box):
    the kernel and shapely disagree only where the distance is within 1e-9 of the radius."""
    rng = np.random.default_rng(int(res * 100 + radius * 1000))
    shape, origin = (60, 75), (-0.3, 0.1)
    polys = _random_polygons(rng, 60, 7.0)
    cells = obstacle_cells(polys, shape, res, origin, radius)
    hits = mismatches = 0
    for poly, got in zip(polys, cells):
        flat, want, pts = _shapely_cells(poly, shape, res, origin, radius)
        mine = np.zeros(flat.size, bool)
        mine[got] = True
        assert np.all(np.diff(got) > 0)  # sorted, unique
        bad = np.nonzero(mine != want)[0]
        for i in bad:
            d = shapely.distance(poly, pts[i])
            assert abs(d - radius) <= 1e-9, (poly.wkt, int(flat[i]), d, bool(mine[i]))
        mismatches += bad.size
        hits += int(want.sum())
    assert hits > 1000 and mismatches <= max(5, 1e-3 * hits)  # rounding at exactly the radius is rare
