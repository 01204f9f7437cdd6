"""ContactSensor against shapely brute force (every polygon intersected with the footprint)."""

import math

import numpy as np
import pytest
from shapely.geometry import Point, Polygon, box

from vegplan.geometry import HUSKY, ContactSensor
from vegplan.generate import random_scenario
from vegplan.types import Pose


def _brute(polys, x, y, yaw):
    fp = Polygon(HUSKY.corners(x, y, yaw))
    return {i: fp.intersection(p).area for i, p in enumerate(polys) if fp.intersection(p).area > 0}


def _polys():
    rng = np.random.default_rng(3)
    polys = [Point(*rng.uniform(-8, 8, 2)).buffer(rng.uniform(0.1, 2.0), 8) for _ in range(25)]
    # non-convex ones (an L and a star) exercise the triangulated prisms
    polys.append(Polygon([(0, 0), (3, 0), (3, 1), (1, 1), (1, 3), (0, 3)]))
    star = [(math.cos(a) * (2.0 if k % 2 == 0 else 0.7) - 4, math.sin(a) * (2.0 if k % 2 == 0 else 0.7) + 4)
            for k, a in enumerate(np.linspace(0, 2 * math.pi, 10, endpoint=False))]
    polys.append(Polygon(star))
    return polys


@pytest.mark.parametrize("broad_phase", ["strtree", "fcl"])
def test_overlaps_match_shapely_brute_force_on_random_poses(broad_phase):
    polys = _polys()
    sensor = ContactSensor(polys, broad_phase=broad_phase)
    rng = np.random.default_rng(0)
    hits = 0
    for _ in range(600):
        x, y = rng.uniform(-9, 9, 2)
        yaw = rng.uniform(-math.pi, math.pi)
        got = sensor.overlaps((x, y, yaw))
        want = _brute(polys, x, y, yaw)
        # FCL may only drop contacts of negligible area (numerical touching)
        assert {k for k, a in want.items() if a > 1e-9} <= set(got)
        assert set(got) <= set(want)
        for k, a in got.items():
            assert a == pytest.approx(want[k], rel=1e-9, abs=1e-12)
        hits += bool(want)
    assert hits > 100  # the poses do exercise contacts


def test_pose_value_and_tuple_agree_and_area_is_exact_for_a_box():
    sensor = ContactSensor([box(0.0, -2.0, 2.0, 2.0)])
    # footprint centred on the box's left edge, heading +x: half its length is inside
    assert sensor.overlaps(Pose(0.0, 0.0, 0.0)) == pytest.approx({0: 0.5 * HUSKY.length * HUSKY.width})
    # turned 90 degrees: half its width is inside
    assert sensor.overlaps((0.0, 0.0, math.pi / 2)) == pytest.approx({0: 0.5 * HUSKY.length * HUSKY.width})
    # fully inside
    assert sensor.overlaps((1.0, 0.0, 0.3)) == pytest.approx({0: HUSKY.length * HUSKY.width})
    # just clear of the edge
    assert sensor.overlaps((-0.5, 0.0, 0.0)) == {}


def test_scenario_polygons_and_empty_world():
    sc = random_scenario(5)
    polys = [o.polygon for o in sc.obstacles]
    sensor = ContactSensor(polys)
    assert len(sensor) == len(polys)
    for o in sc.obstacles[:10]:
        c = o.polygon.representative_point()
        got = sensor.overlaps((c.x, c.y, 0.0))
        assert got == pytest.approx(_brute(polys, c.x, c.y, 0.0))
    assert ContactSensor([]).overlaps((0.0, 0.0, 0.0)) == {}
    with pytest.raises(ValueError):
        ContactSensor(polys, broad_phase="bvh")
