"""The FCL world built at once (shapely arrays, prisms lifted per side count) against the
one-polygon-at-a-time convex parts and shapely's own overlap test."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import Polygon

from vegplan.generate import generate_scenario
from vegplan.geometry.collision import CollisionWorld, convex_parts, convex_parts_all
from vegplan.geometry.footprint import HUSKY
from vegplan.scenario import load_scenario


@pytest.mark.parametrize("name", ["field", "boxed_in", "resistance_zone", "strips", "generated"])
def test_convex_parts_all_are_convex_parts_of_each(name):
    sc = generate_scenario(2, size_m=(40.0, 40.0), density=9.0, belts=3) if name == "generated" else load_scenario(name)
    polys = [o.polygon for o in sc.obstacles]
    # and non-convex ones of every kind: an L, a comb
    polys += [Polygon([(0, 0), (3, 0), (3, 1), (1, 1), (1, 3), (0, 3)]),
              Polygon([(0, 0), (5, 0), (5, 2), (4, 2), (4, 1), (3, 1), (3, 2), (2, 2), (2, 1), (1, 1), (1, 2), (0, 2)])]
    got = convex_parts_all(polys)
    assert len(got) == len(polys)
    for p, parts in zip(polys, got):
        want = convex_parts(p)
        assert len(parts) == len(want)
        for a, b in zip(parts, want):
            np.testing.assert_array_equal(a, b)
    assert convex_parts_all([]) == []


def test_world_answers_shapely_on_random_poses():
    sc = generate_scenario(7, size_m=(40.0, 30.0), density=9.0, belts=3)
    polys = [o.polygon for o in sc.obstacles]
    world = CollisionWorld(polys)
    rng = np.random.default_rng(5)
    hits = 0
    for _ in range(3000):
        x, y, yaw = rng.uniform(0, 40), rng.uniform(0, 30), rng.uniform(-4, 4)
        fp = Polygon(HUSKY.corners(x, y, yaw))
        got = set(world.overlapping(x, y, yaw))
        inside = {i for i, p in enumerate(polys) if fp.intersection(p).area > 1e-9}
        near = {i for i, p in enumerate(polys) if fp.buffer(1e-6).intersects(p)}
        assert inside <= got <= near
        hits += bool(got)
    assert hits > 300
