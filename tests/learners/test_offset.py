"""The shifted-map estimator (vegplan.learners.offset) against references built by hand: square
patches, a world that is the map shifted back by a known shift, and samples slowed exactly where
the robot's box (shapely, from HUSKY's corners) overlaps a world patch."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from vegplan.geometry.footprint import HUSKY
from vegplan.learners.offset import OffsetEstimator

BOUNDS = (0.0, 0.0, 30.0, 20.0)


def square(x: float, y: float, side: float = 2.0) -> list[tuple[float, float]]:
    return [(x, y), (x + side, y), (x + side, y + side), (x, y + side)]


def drive(est: OffsetEstimator, world: list[shapely.Polygon], lines, step: float = 0.05,
          slow: float = 0.4, slowness: dict[int, float] | None = None) -> int:
    """Feed samples along ``lines`` (``(x0, y0, x1, y1)``, driven in that direction): slowed by
    ``slow`` (or ``slowness[i]`` for world patch ``i``) where the box overlaps a world patch."""
    n = 0
    for x0, y0, x1, y1 in lines:
        yaw = math.atan2(y1 - y0, x1 - x0)
        length = math.hypot(x1 - x0, y1 - y0)
        for s in np.arange(0.0125, length, step):
            x, y = x0 + s * math.cos(yaw), y0 + s * math.sin(yaw)
            box = shapely.Polygon(HUSKY.corners(x, y, yaw))
            hit = [(slowness or {}).get(i, slow) for i, p in enumerate(world) if p.intersects(box)]
            est.add(x, y, yaw, max(hit, default=0.01))
            n += 1
    return n


def shifted(polys, d) -> list[shapely.Polygon]:
    """The world patches of map polygons whose map lies at the world plus ``d``."""
    return [shapely.affinity.translate(shapely.Polygon(p), -d[0], -d[1]) for p in polys]


def test_one_crossing_scores_as_counted_by_hand():
    """One 2 m square at x 10..12, the world 0.8 m west of it, a robot driving east along its
    middle (box 0.99 m long): slowed for x in (8.705, 11.695), the map covering (9.505, 12.495).
    Unshifted, 16 slowed samples lie before the mapped edge (a run: min(16, 5) + 0.05 x 11) and 16
    unslowed ones inside it (16); shifted by (0.8, 0) nothing disagrees. One obstacle alone: no
    estimate, however large the gain."""
    poly = [square(10.0, 9.0)]
    est = OffsetEstimator(poly, [False], BOUNDS)
    drive(est, shifted(poly, (0.8, 0.0)), [(5.0, 10.0, 17.0, 10.0)])
    assert est.score([(0.0, 0.0), (0.8, 0.0)], np.array([100.0])) == pytest.approx([5.0 + 0.05 * 11 + 16.0, 0.0])
    # a shift across the way moves nothing the robot drove by: its cost is the unshifted one
    assert est.score([(0.0, 0.5)])[0] == pytest.approx(21.55)
    assert est.update(2.0, np.array([100.0])) is None and est.update(4.0, np.array([100.0])) is None
    assert est.estimate == (0.0, 0.0) and est.gain == pytest.approx(21.55 - 3.0 * 0.8)


def test_a_patch_believed_too_cheap_to_feel_says_nothing_when_unslowed():
    """The same crossing, the square planned at 10 costmap units (below 254 x 1.5 x 0.06): the
    unslowed samples inside it are no disagreement, the slowed ones before it still are."""
    poly = [square(10.0, 9.0)]
    est = OffsetEstimator(poly, [False], BOUNDS)
    drive(est, shifted(poly, (0.8, 0.0)), [(5.0, 10.0, 17.0, 10.0)])
    assert est.score([(0.0, 0.0)], np.array([10.0]))[0] == pytest.approx(5.55)


def test_two_crossings_give_the_shift_after_two_scorings():
    """Two squares crossed eastwards, the world 0.8 m west: both are explained by (0.8, 0), which
    the penalty per metre picks over the shifts along y that explain as much. The first scoring
    finds it; the second, finding it again, estimates it."""
    polys = [square(8.0, 9.0), square(18.0, 9.0)]
    est = OffsetEstimator(polys, [False, False], BOUNDS)
    drive(est, shifted(polys, (0.8, 0.0)), [(3.0, 10.0, 27.0, 10.0)])
    costs = np.array([100.0, 100.0])
    assert est.update(2.0, costs) is None
    assert est.gain == pytest.approx(2 * 21.55 - 3.0 * 0.8)
    assert est.update(4.0, costs) == pytest.approx((0.8, 0.0)) and est.estimate == pytest.approx((0.8, 0.0))
    assert est.update(6.0, costs) is None  # found again: not a new estimate


FIVE = [square(4, 2), square(10, 8), square(16, 3), square(22, 12), square(6, 14)]
LINES = ([(0.5, y, 29.5, y) for y in (3.0, 9.0, 13.0, 15.0)]
         + [(x, 0.5, x, 19.5) for x in (5.0, 11.0, 17.0, 23.0)] + [(29.5, 4.0, 0.5, 4.0), (7.0, 19.5, 7.0, 0.5)])


def test_the_estimate_is_the_brute_force_best_shift():
    """Five squares, the world shifted back by (0.55, -0.35), lines both ways across them. The
    estimate is the shift of least cost plus penalty over every shift on the fine grid within
    the reach (1.5 m here; a brute-force search through :meth:`score`), and that is the world's
    shift."""
    truth = (0.55, -0.35)
    est = OffsetEstimator(FIVE, [False] * 5, BOUNDS, reach_m=1.5)
    drive(est, shifted(FIVE, truth), LINES[:3] + LINES[4:7] + LINES[8:], step=0.1)
    costs = np.full(5, 100.0)
    est.update(2.0, costs)
    assert est.update(4.0, costs) is not None
    g = np.arange(-30, 31) * 0.05
    grid = np.array([(x, y) for x in g for y in g if math.hypot(x, y) <= 1.5 + 1e-9])
    total = est.score(grid) + 3.0 * np.hypot(grid[:, 0], grid[:, 1])
    best = grid[int(np.argmin(total))]
    assert est.estimate == pytest.approx(tuple(best), abs=1e-9)
    assert est.estimate == pytest.approx(truth, abs=1e-9)
    assert total.min() == pytest.approx(3.0 * math.hypot(*truth))  # the truth explains every sample


def test_a_right_map_scores_nothing_and_gives_no_estimate():
    est = OffsetEstimator(FIVE, [False] * 5, BOUNDS)
    drive(est, shifted(FIVE, (0.0, 0.0)), LINES, step=0.1)
    for t in (2.0, 4.0, 6.0):
        assert est.update(t, np.full(5, 100.0)) is None
    assert est.score([(0.0, 0.0)])[0] == 0.0 and est.estimate == (0.0, 0.0)


def test_unmapped_patches_and_a_patch_felt_as_nothing_give_no_estimate():
    """The five squares right, but the world has more than the map: a patch beside a mapped
    square (it looks, there, like a map shifted 0.8 m), a patch in open ground, and a mapped square
    the robot is not slowed in (a patch that is gone, or of a type it cannot feel). Each leaves
    the unshifted map something unexplained, in one place: no estimate."""
    world = shifted(FIVE, (0.0, 0.0))
    extra = [shapely.Polygon(square(12.0, 8.0, 0.8)), shapely.Polygon(square(26.0, 2.0, 1.5))]
    est = OffsetEstimator(FIVE, [False] * 5, BOUNDS)
    drive(est, world + extra, LINES + [(24.0, 3.0, 29.0, 3.0)], step=0.1, slowness={2: 0.0})
    for t in (2.0, 4.0, 6.0, 8.0):
        assert est.update(t, np.full(5, 100.0)) is None
    assert est.score([(0.0, 0.0)])[0] > 10.0  # the map as it stands does not explain them all
    assert est.estimate == (0.0, 0.0)


def test_held_places_at_shifted_trunks_count_for_the_shift():
    """Two trunks (solid squares) the map puts 1 m north of the world's, the robot held at the
    world's: unshifted, each held place lies away from every mapped solid (``held_weight`` = 8
    each); shifted by (0, 1) none does. A sample whose box lies on a shifted trunk costs
    ``solid_weight`` times a run."""
    trunks = [square(10.0, 10.0, 1.0), square(20.0, 5.0, 1.0)]
    est = OffsetEstimator(trunks, [True, True], BOUNDS)
    est.add_held(10.02, 9.5)  # just past the front: inside the world's trunk at y 9..10
    est.add_held(20.5, 4.02)
    assert est.score([(0.0, 0.0), (0.0, 1.0)]) == pytest.approx([16.0, 0.0])
    est.add(10.5, 10.5, 0.0, 0.0)  # a sample inside the mapped trunk, unslowed
    assert est.score([(0.0, 0.0)])[0] == pytest.approx(16.0 + 3.0 * 1.0)


def test_a_large_map_gets_a_coarser_fine_grid():
    est = OffsetEstimator([square(10.0, 10.0)], [False], (0.0, 0.0, 1000.0, 1000.0))
    assert est.shape[0] * est.shape[1] <= 4_000_000 * 1.01 and est.fine_m > 0.05
    assert est.coarse_m == pytest.approx(round(0.25 / est.fine_m) * est.fine_m) or est.coarse_m == est.fine_m


def test_a_shift_seen_in_slowed_samples_alone_is_estimated():
    """The five squares, the world shifted back by (0.5, -0.25), but no sample where the map has
    a square and the world none (a robot that keeps off patches it believes costly never drives
    the far side of a mapped edge): the slowed runs before the mapped edges, at several squares,
    are enough; at one square they are not."""

    def run(polys):
        est = OffsetEstimator(polys, [False] * len(polys), BOUNDS)
        world, mapped = shifted(polys, (0.5, -0.25)), [shapely.Polygon(p) for p in polys]

        class Keep:  # only the samples the map as it stands does not put inside a square
            def add(self, x, y, yaw, s):
                box = shapely.Polygon(HUSKY.corners(x, y, yaw))
                if s > 0.06 or not any(p.intersects(box) for p in mapped):
                    est.add(x, y, yaw, s)

        drive(Keep(), world, LINES, step=0.1)  # type: ignore[arg-type]
        for t in (2.0, 4.0):
            est.update(t, np.full(len(polys), 100.0))
        return est.estimate

    assert run(FIVE) == pytest.approx((0.5, -0.25), abs=0.051)
    assert run(FIVE[:1]) == (0.0, 0.0)


def test_a_later_estimate_replaces_the_current_one_only_when_it_explains_clearly_more():
    """The two crossings, the current estimate (0.5, 0): each crossing leaves it 6 slowed samples
    before the mapped edge (min(6, 5) + 0.05) and 6 unslowed ones inside it, 22.1 and 1.5 of
    penalty, against 2.4 for (0.8, 0): a gain of 21.2, enough for ``switch_gain`` 5, not for 30."""
    polys = [square(8.0, 9.0), square(18.0, 9.0)]
    costs = np.array([100.0, 100.0])
    for need, expect in ((5.0, (0.8, 0.0)), (30.0, None)):
        est = OffsetEstimator(polys, [False, False], BOUNDS, switch_gain=need)
        drive(est, shifted(polys, (0.8, 0.0)), [(3.0, 10.0, 27.0, 10.0)])
        assert est.score([(0.5, 0.0)], costs)[0] == pytest.approx(2 * (5.05 + 6.0))
        est.estimate = (0.5, 0.0)
        est.update(2.0, costs)
        got = est.update(4.0, costs)
        assert got == (pytest.approx(expect) if expect else None)
        assert est.estimate == pytest.approx(expect or (0.5, 0.0))


@pytest.mark.parametrize("felt_first", [True, False])
def test_the_order_of_the_maps_obstacles_does_not_matter(felt_first):
    """The robot drives north along the seam of two 2 m squares, never slowed, its box over both:
    a bush believed costly (felt) and a grass patch too cheap to feel. Its 80 samples are one run
    of unslowed samples on felt vegetation, of the 59 whose box reaches the squares (y 9 - 0.495
    to 11 + 0.495): min(59, 40) + 0.1 x 19, whichever
    square the map lists first. A trunk on the seam, listed before or after the grass, is a
    footprint on a solid (3 times its runs) either way; the order used to decide which one was
    seen (a felt bush listed first, or a trunk listed before the grass, was not)."""
    bush, grass = square(10.0, 9.0), square(12.0, 9.0)
    trunk = square(11.9, 9.5, 0.3)
    scores = []
    for polys, costs, solids in (([bush, grass], [100.0, 10.0], [False, False]),
                                 ([grass, bush], [10.0, 100.0], [False, False]),
                                 ([trunk, grass], [254.0, 10.0], [True, False]),
                                 ([grass, trunk], [10.0, 254.0], [False, True])):
        order = slice(None) if felt_first else slice(None, None, -1)
        est = OffsetEstimator(polys[order], solids[order], BOUNDS)
        for y in np.arange(8.0, 12.0, 0.05):
            est.add(12.0, float(y), math.pi / 2, 0.0)
        scores.append(float(est.score([(0.0, 0.0)], np.array(costs[order]))[0]))
    # samples at y = 8.0 + 0.05 k; the box covers the squares for y in (8.505, 11.495): k = 11..69
    assert scores[0] == scores[1] == pytest.approx(min(59, 40) + 0.1 * (59 - 40))
    # the trunk (x 11.9..12.2, y 9.5..9.8) lies between the box's sides (x 12 -+ 0.335): its front
    # side crosses it for y + 0.495 in [9.5, 9.8) (6 samples), its back side for y - 0.495 (6 more),
    # two runs 13 samples apart
    assert scores[2] == scores[3] == pytest.approx(3.0 * (6 + 6))


def test_samples_that_are_not_finite_are_dropped():
    """A NaN or infinite pose or slowdown (a glitch of the odometry) says nothing: the scores
    are those without it, and no warning is raised."""
    import warnings

    poly = [square(10.0, 9.0), square(16.0, 9.0)]
    ref, est = OffsetEstimator(poly, [False, False], BOUNDS), OffsetEstimator(poly, [False, False], BOUNDS)
    world = shifted(poly, (0.8, 0.0))
    drive(ref, world, [(5.0, 10.0, 20.0, 10.0)])
    drive(est, world, [(5.0, 10.0, 20.0, 10.0)])
    for bad in ((math.nan, 10.0, 0.0, 0.3), (12.0, math.inf, 0.0, 0.3), (12.0, 10.0, math.nan, 0.3),
                (12.0, 10.0, 0.0, math.nan)):
        est.add(*bad)
    est.add_held(math.nan, 10.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = est.score([(0.0, 0.0), (0.8, 0.0)], np.array([100.0, 100.0]))
    assert np.array_equal(got, ref.score([(0.0, 0.0), (0.8, 0.0)], np.array([100.0, 100.0]))) and not est.held
