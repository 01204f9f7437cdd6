"""Free ground's speed noise is not written as resistance: a cell is kept only when the mean of
its unclamped slowdowns is significantly above 0 (``vegplan.learners.resistance.significant``)."""

import math

import numpy as np
import pytest

from vegplan.generate import generate_scenario
from vegplan.learners.resistance import NOISE_Z, ResistanceCells, ResistanceLearner, significant
from vegplan.mission import MissionConfig, run_mission

BOUNDS = (0.0, 0.0, 20.0, 6.0)


def _cell(learner, values, x=3.5, y=3.5, t0=0.0):
    """Feed ``values`` as the slowdowns of samples at one place (commanded slower than the held
    rule's 0.2 m/s, so that standing still is not held), after the 0.6 s settle; the changes."""
    changed = {}
    for k in range(13):  # 0.60 s clear before the first sample counts
        learner.feed(t0 + 0.05 * k, x, y, 0.0, 0.1, None, True)
    for k, v in enumerate(values):
        changed.update(learner.feed(t0 + 0.65 + 0.05 * k, x, y, 0.0, 0.1, v, True))
    return changed


def test_the_one_sided_test_at_its_boundary():
    # 8 samples a +- d (4 of each): sample sd d sqrt(8/7), standard error d / sqrt(7); significant
    # iff a > z d / sqrt(7) = 2.33 x 0.1 / 2.6458 = 0.088065
    d, z = 0.1, 2.33
    boundary = z * d / math.sqrt(7.0)
    assert boundary == pytest.approx(0.088065, abs=1e-6)

    def alt(a):
        v = [a + d, a - d] * 4
        return len(v), sum(v), sum(x * x for x in v)

    assert significant(*alt(boundary + 1e-6), z) and not significant(*alt(boundary - 1e-6), z)
    assert significant(3, 0.3, 0.03, z)            # all alike (sd 0): any mean above 0 passes
    assert not significant(3, 0.0, 0.0, z) and not significant(1, 0.5, 0.25, z)  # mean 0; one sample
    assert NOISE_Z == 2.33
    # through the learner: mean 0.09 passes and is kept at 254 x 0.09 = 22.86; mean 0.087 does not
    r = ResistanceLearner(BOUNDS)
    _cell(r, [0.09 + d, 0.09 - d] * 4)
    assert r.cells.cells[(3, 3)] == (pytest.approx(22.86), 8.0)
    r2 = ResistanceLearner(BOUNDS)
    _cell(r2, [0.087 + d, 0.087 - d] * 4)
    assert (3, 3) not in r2.cells.cells and (3, 3) in r2.cells.free and r2.planned == {(3, 3): 0.0}


def test_zero_mean_noise_writes_nothing_where_clamping_would_have():
    # mean 0.02, +- 0.1: clamped at 0 the samples 0.12 and 0 average 0.06, a cost of 15.24 (the
    # old rule kept it); their own mean 0.02 is below min_slowdown 0.06: measured free
    r = ResistanceLearner(BOUNDS)
    assert _cell(r, [0.12, -0.08] * 10) == {}
    assert len(r.cells) == 0 and r.cells.free == {(3, 3)} and r.cells.to_json()["cells"] == []
    # Gaussian noise of sd 0.03 (seeded) along a 15 m drive at 1 m/s, 20 Hz: every cell free
    r = ResistanceLearner(BOUNDS)
    rng = np.random.default_rng(1)
    for k in range(300):
        r.feed(0.05 * k, 1.0 + 0.05 * k, 2.5, 0.0, 1.0, float(rng.normal(0.0, 0.03)), True)
    assert len(r.cells) == 0 and len(r.cells.free) == 15 and set(r.planned.values()) == {0.0}


def test_slowdowns_of_known_mean_write_the_lumped_cost_and_a_wide_spread_needs_more_samples():
    r = ResistanceLearner(BOUNDS)
    _cell(r, [0.35, 0.25] * 6)                      # mean 0.3: 254 x 0.3 = 76.2 from the 8th sample on
    assert r.cells.cells[(3, 3)] == (pytest.approx(76.2), 8.0)  # kept as first learnt: it hardly moved
    assert r.planned[(4, 4)] == pytest.approx(38.1)  # half spread to the unmeasured neighbours
    # mean 0.1 +- 0.5: standard error 0.5 / sqrt(n - 1); significant once
    # n - 1 > (2.33 x 0.5 / 0.1)^2 = 135.72, so free at 136 samples and kept at 138 (n even)
    r = ResistanceLearner(BOUNDS)
    _cell(r, [0.6, -0.4] * 68)
    assert (3, 3) in r.cells.free and not r.cells.cells
    changed = _cell(r, [-0.4, 0.6], t0=100.0)      # (the 137th, -0.4, leaves it free)
    assert r.cells.cells[(3, 3)] == (pytest.approx(25.4), 138.0) and changed[(3, 3)] == pytest.approx(25.4)


def test_a_kept_cell_that_stops_being_significant_is_dropped_with_its_spread():
    r = ResistanceLearner(BOUNDS)
    _cell(r, [0.3] * 8)
    assert r.planned[(3, 3)] == pytest.approx(76.2) and r.planned[(2, 2)] == pytest.approx(38.1)
    # 40 more samples at 0: mean 8 x 0.3 / 48 = 0.05, below min_slowdown 0.06
    changed = _cell(r, [0.0] * 40, t0=10.0)
    assert not r.cells.cells and r.cells.free == {(3, 3)}
    assert changed[(3, 3)] == 0.0 and changed[(2, 2)] == 0.0 and set(r.planned.values()) == {0.0}


def test_an_older_files_cells_of_free_ground_load_as_free_and_are_not_written_again():
    old = ResistanceCells(1.0, (0.0, 0.0), {(3, 3): (3.0, 20.0), (4, 3): (80.0, 20.0)}, 0.5, 15.24, "s")
    r = ResistanceLearner(BOUNDS, "s", start=old)
    assert r.cells.cells == {(4, 3): (80.0, 20.0)} and r.cells.free == {(3, 3)}
    # the free cell takes no spread from its costly neighbour; the others get 40
    assert r.planned[(3, 3)] == 0.0 and r.planned[(5, 3)] == 40.0 and r.planned[(3, 4)] == 40.0
    assert [c[:2] for c in r.cells.to_json()["cells"]] == [[4, 3]]


def test_a_mission_on_an_empty_field_writes_no_resistance_cells():
    """A kinematic mission (odometry noise of sd 0.02 m/s) on a generated field with nothing on it."""
    sc = generate_scenario(3, size_m=(20.0, 10.0), density=0.0)
    r = run_mission(MissionConfig(sc, simulator="kinematic", seed=3))
    assert r.reached and r.time_driven_s > 10.0
    assert not r.beliefs.site.get("resistance", {}).get("cells")
