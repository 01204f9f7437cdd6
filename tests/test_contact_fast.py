"""The contact sensor's fast path (compiled clip, clearance anchors) against shapely's exact answer.

The oracle is what the sensor computed before it had a fast path, straight from shapely (GEOS)
for every polygon: a polygon that contains the footprint overlaps it by the footprint's area
(``length * width``, exactly), another that intersects it by the area of the exact intersection,
reported when positive. The sensor must give the same obstacles in the same (increasing) order,
the footprint's own area exactly where the oracle does, and the other areas to 1e-12 m^2. With
FCL's broad phase (``broad_phase="fcl"``) the same holds among the candidates FCL finds, which
hold every overlap larger than 1e-7 m^2.

Poses are drawn where mistakes would be: on and across polygon edges (a footprint corner or side
on the boundary), inside and outside by small clearances, in overlapping patches, concave
polygons, polygons smaller than the footprint and polygons with holes; and along drives, which is
where the clearance anchors decide most queries.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
import shapely.affinity
from shapely.geometry import Point, Polygon, box

from vegplan.generate import generate_scenario
from vegplan.geometry import HUSKY, ContactSensor
from vegplan.geometry import contact
from vegplan.geometry.boxclip import box_overlap
from vegplan.geometry.contact import polygon_array
from vegplan.scenario import load_scenario

HL, HW = 0.5 * HUSKY.length, 0.5 * HUSKY.width
AREA = HUSKY.length * HUSKY.width


def _footprint(x: float, y: float, yaw: float) -> Polygon:
    """The footprint's polygon, its corners rounded as the sensor rounds them (on an edge, an ulp
    decides between touching and overlapping)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return Polygon([(x + c * HL - s * HW, y + s * HL + c * HW), (x - c * HL - s * HW, y - s * HL + c * HW),
                    (x - c * HL + s * HW, y - s * HL - c * HW), (x + c * HL + s * HW, y + s * HL - c * HW)])


def _held(polys: list[Polygon]) -> list[Polygon]:
    """The polygons normalized and prepared, as the sensor holds them (on an edge, GEOS's
    predicates may depend on where a ring starts)."""
    geoms = polygon_array(polys)
    shapely.prepare(geoms)
    return geoms.tolist()


def _oracle(held: list[Polygon], x: float, y: float, yaw: float) -> dict[int, float]:
    """Shapely's exact overlaps, as the sensor computed them before (every polygon of ``held``)."""
    fp = _footprint(x, y, yaw)
    out = {}
    for i, p in enumerate(held):
        if p.contains(fp):
            out[i] = AREA
        elif p.intersects(fp):
            a = fp.intersection(p).area
            if a > 0.0:
                out[i] = a
    return out


def _assert_same(got: dict[int, float], want: dict[int, float], pose: tuple[float, float, float],
                 abs_m2: float = 1e-12) -> None:
    assert list(got) == list(want), pose
    for k, a in want.items():
        if a == AREA:
            assert got[k] == AREA, (pose, k)
        else:
            assert got[k] == pytest.approx(a, rel=0.0, abs=abs_m2), (pose, k)


def _star(cx: float, cy: float, r_out: float, r_in: float, n: int = 5) -> Polygon:
    a = np.linspace(0.0, 2 * math.pi, 2 * n, endpoint=False)
    r = np.where(np.arange(2 * n) % 2 == 0, r_out, r_in)
    return Polygon(np.c_[cx + r * np.cos(a), cy + r * np.sin(a)])


def _world() -> list[Polygon]:
    """Convex and concave polygons, overlapping patches, small ones, a hole, axis-aligned edges."""
    rng = np.random.default_rng(11)
    polys = [Point(*rng.uniform(-6, 6, 2)).buffer(rng.uniform(0.15, 2.5), int(rng.integers(2, 9)))
             for _ in range(14)]  # discs of 8 to 32 sides, overlapping one another, some within a footprint
    polys += [
        Polygon([(0, 0), (3, 0), (3, 1), (1, 1), (1, 3), (0, 3)]),  # an L
        _star(-4.0, 4.0, 2.0, 0.6),  # a star: concave at every other vertex
        Polygon([(2, -5), (6, -5), (6, -1), (5, -1), (5, -4), (3, -4), (3, -1), (2, -1)]),  # a U (a notch 2 m wide)
        box(-6.0, -6.0, -3.0, -3.0),
        box(-4.0, -4.5, -1.0, -2.0),  # overlapping the box before
        box(-3.0, 0.0, 0.0, 3.0).difference(box(-2.0, 1.0, -1.0, 2.0)),  # a hole: shapely's path
        Polygon([(4.0, 4.0), (4.0 + HUSKY.length, 4.0), (4.0 + HUSKY.length, 4.0 + HUSKY.width),
                 (4.0, 4.0 + HUSKY.width)]),  # exactly the footprint at (4 + HL, 4 + HW, 0)
        Polygon([(6.0, 2.0), (7.0, 2.0), (6.5, 2.0 + 1e-7)]),  # a sliver of a triangle
    ]
    return polys


def _poses_near_edges(polys: list[Polygon], rng: np.random.Generator, n: int) -> list[tuple[float, float, float]]:
    """Poses with a footprint corner, side midpoint or centre on or near a polygon's boundary."""
    local = [(HL, HW), (-HL, HW), (-HL, -HW), (HL, -HW), (HL, 0.0), (0.0, HW), (-HL, 0.0), (0.0, -HW), (0.0, 0.0)]
    rings = [p.exterior for p in polys]
    out = []
    for _ in range(n):
        ring = rings[int(rng.integers(len(rings)))]
        q = ring.interpolate(float(rng.uniform(0.0, 1.0)), normalized=True)
        yaw = float(rng.choice([0.0, math.pi / 2, math.pi, -math.pi / 2])) if rng.random() < 0.25 \
            else float(rng.uniform(-math.pi, math.pi))
        lx, ly = local[int(rng.integers(len(local)))]
        off = 0.0 if rng.random() < 0.3 else float(rng.choice([1e-12, 1e-9, 1e-6, 1e-3, 0.05, 0.3])) * rng.normal()
        c, s = math.cos(yaw), math.sin(yaw)
        out.append((q.x - (c * lx - s * ly) + off, q.y - (s * lx + c * ly) + off * rng.normal(), yaw))
    return out


@pytest.mark.parametrize("broad_phase", ["strtree", "fcl"])
def test_fast_path_matches_shapely_near_and_across_edges(broad_phase):
    polys = _world()
    sensor, held = ContactSensor(polys, broad_phase=broad_phase), _held(polys)
    rng = np.random.default_rng(0)
    poses = _poses_near_edges(polys, rng, 3000)
    poses += [(float(x), float(y), float(t)) for x, y, t in
              zip(rng.uniform(-8, 8, 1000), rng.uniform(-8, 8, 1000), rng.uniform(-math.pi, math.pi, 1000))]
    kinds = {"full": 0, "partial": 0, "several": 0}
    for pose in poses:
        want = _oracle(held, *pose)
        if broad_phase == "fcl":  # the same, among the candidates FCL finds (it may miss a sliver's)
            assert sensor._world is not None
            cand = set(sensor._world.overlapping(*pose))
            assert all(k in cand for k, a in want.items() if a > 1e-7), pose
            want = {k: a for k, a in want.items() if k in cand}
        _assert_same(sensor.overlaps(pose), want, pose)
        kinds["full"] += AREA in want.values()
        kinds["partial"] += any(a != AREA for a in want.values())
        kinds["several"] += len(want) > 1
    assert min(kinds.values()) > 100, kinds  # the poses do exercise every case


@pytest.mark.parametrize("offset", [1e3, 5e5, 5e6])
def test_far_from_the_origin(offset):
    """Coordinates as large as UTM's: the margins grow with them, GEOS's own rounding too (its
    areas move by about 3e-16 of the coordinates), and the answers stay GEOS's."""
    polys = [shapely.affinity.translate(p, offset, 0.9 * offset) for p in _world()]
    sensor, held = ContactSensor(polys), _held(polys)
    for pose in _poses_near_edges(polys, np.random.default_rng(6), 1500):
        _assert_same(sensor.overlaps(pose), _oracle(held, *pose), pose, abs_m2=1e-14 * offset)


def test_fast_path_matches_shapely_along_drives(monkeypatch):
    """Small steps and turns, as the simulators query: where the clearance anchors decide."""
    polys = _world()
    sensor, held = ContactSensor(polys), _held(polys)
    clips = [0]

    def counted(*a):
        clips[0] += 1
        return box_overlap(*a)

    monkeypatch.setattr(contact, "box_overlap", counted)
    rng = np.random.default_rng(1)
    contacts = 0
    for _ in range(40):
        x, y, yaw = rng.uniform(-7, 7), rng.uniform(-7, 7), rng.uniform(-math.pi, math.pi)
        w = rng.uniform(-1.5, 1.5)
        for _ in range(150):
            yaw += w * 0.05
            x, y = x + 0.05 * math.cos(yaw), y + 0.05 * math.sin(yaw)
            want = _oracle(held, x, y, yaw)
            _assert_same(sensor.overlaps((x, y, yaw)), want, (x, y, yaw))
            contacts += len(want)
    assert contacts > 2000 and clips[0] < contacts  # the anchors decided some
    # straight through the middle of a patch: a clip when the last one's clearance is used up
    sensor, clips[0] = ContactSensor([box(-10.0, -3.0, 10.0, 3.0)]), 0
    for i in range(300):
        assert sensor.overlaps((-7.0 + 0.05 * i, 0.1, 0.01)) == {0: AREA}
    assert clips[0] <= 10


def test_anchors_from_anywhere_do_not_change_answers():
    """Anchors left by earlier queries (in any order, any pose) give the answer a fresh sensor gives."""
    polys = _world()
    warm, rng, held = ContactSensor(polys), np.random.default_rng(2), _held(polys)
    poses = _poses_near_edges(polys, rng, 1500)
    for pose in poses:
        warm.overlaps(pose)
    for pose in [poses[int(i)] for i in rng.permutation(len(poses))]:
        cold = ContactSensor(polys)
        _assert_same(warm.overlaps(pose), cold.overlaps(pose), pose)
        _assert_same(warm.overlaps(pose), _oracle(held, *pose), pose)


def test_touching_an_edge_is_no_contact_and_equal_shapes_are_contained():
    sensor = ContactSensor([box(HL, -1.0, 2.0, 1.0), box(-2.0, HW, 2.0, 3.0), Polygon([(-HL, 0.0), (-2.0, 1.0), (-2.0, -1.0)]),
                            box(10.0 - HL, -HW, 10.0 + HL, HW)])
    held = _held(sensor.polygons)
    assert sensor.overlaps((0.0, 0.0, 0.0)) == {}  # a side on one box's edge, another on one's, a vertex on a side
    # turned half a turn, sin(pi) = 1.2e-16 tilts the footprint's sides: GEOS finds overlaps of 1e-17 m^2
    assert sensor.overlaps((0.0, 0.0, math.pi)) == _oracle(held, 0.0, 0.0, math.pi)
    assert sensor.overlaps((10.0, 0.0, 0.0)) == {3: AREA}  # the polygon is the footprint
    assert sensor.overlaps((10.0, 0.0, math.pi)) == _oracle(held, 10.0, 0.0, math.pi)  # a sliver out
    assert sensor.overlaps((1e-6, 0.0, 0.0)) == pytest.approx({0: 1e-6 * HUSKY.width}, rel=1e-6)


def test_polygon_within_the_footprint_and_holes():
    disc = Point(0.0, 0.0).buffer(0.2, 8)
    holed = box(-3.0, -3.0, 3.0, 3.0).difference(box(4.0, -0.4, 5.0, 0.4)).difference(Point(0.0, 0.0).buffer(0.25, 8))
    sensor = ContactSensor([disc, holed])
    got = sensor.overlaps((0.1, 0.05, 0.4))
    assert got[0] == pytest.approx(disc.area, abs=1e-12)
    assert got == pytest.approx(_oracle(_held([disc, holed]), 0.1, 0.05, 0.4), abs=1e-12)


def test_box_overlap_kernel_against_shapely():
    """Area, clearance and the inner flag of the compiled clip, on its own, for concave rings too."""
    polys = [p for p in _world() if not p.interiors]
    xs = np.concatenate([np.asarray(p.exterior.coords)[:-1, 0] for p in polys])
    ys = np.concatenate([np.asarray(p.exterior.coords)[:-1, 1] for p in polys])
    starts = np.concatenate([[0], np.cumsum([len(p.exterior.coords) - 1 for p in polys])])
    rng = np.random.default_rng(4)
    for x, y, yaw in _poses_near_edges(polys, rng, 1500):
        fp = _footprint(x, y, yaw)
        for k, p in enumerate(polys):
            if p.distance(fp) > 0.5:
                continue
            a, gap, inner = box_overlap(xs, ys, int(starts[k]), int(starts[k + 1]), x, y, math.cos(yaw),
                                        math.sin(yaw), HL, HW)
            assert a == pytest.approx(fp.intersection(p).area, abs=1e-12)
            assert gap == pytest.approx(fp.exterior.distance(p.exterior), abs=1e-12)
            x0, y0 = p.exterior.coords[0]
            assert inner == fp.contains(Point(x0, y0)) or gap < 1e-9


@pytest.mark.parametrize("scenario", ["field", "generated"])
def test_scenario_fields_match_shapely(scenario):
    """Overlapping grass and bush patches with trees in them, poses on their edges."""
    sc = load_scenario("field") if scenario == "field" else generate_scenario(3, size_m=(30.0, 20.0), density=9.0,
                                                                                 belts=2)
    polys = [o.polygon for o in sc.obstacles]
    sensor, held = ContactSensor([o.vertices for o in sc.obstacles]), _held(polys)
    tree = shapely.STRtree(polys)
    rng = np.random.default_rng(5)
    for pose in _poses_near_edges(polys, rng, 1500):
        fp = _footprint(*pose)
        assert fp.equals_exact(sensor.footprint_polygon(pose), 0.0)
        near = sorted(int(i) for i in tree.query(fp))
        want = {near[i]: a for i, a in _oracle([held[k] for k in near], *pose).items()}
        _assert_same(sensor.overlaps(pose), want, pose)


def test_an_empty_or_non_finite_polygon_is_a_clear_error_not_a_hang():
    square = box(0.0, 0.0, 1.0, 1.0)
    with pytest.raises(ValueError, match=r"polygon 1 is empty or has a non-finite coordinate: POLYGON EMPTY"):
        ContactSensor([square, Polygon()])
    with pytest.raises(ValueError, match=r"polygon 0 is empty or has a non-finite coordinate"):
        ContactSensor([[(0.0, 0.0), (float("inf"), 0.0), (1.0, 1.0)]])
    assert list(ContactSensor([square]).overlaps((0.5, 0.5, 0.0))) == [0]  # a good one still senses
    from vegplan.geometry.collision import CollisionWorld

    with pytest.raises(ValueError, match=r"polygon 1 must be a non-empty shapely Polygon.*POLYGON EMPTY"):
        CollisionWorld([square, Polygon()])
    with pytest.raises(ValueError, match=r"polygon 0 .*got \[\(0, 0\)\]"):
        CollisionWorld([[(0, 0)]])
