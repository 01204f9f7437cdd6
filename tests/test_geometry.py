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
