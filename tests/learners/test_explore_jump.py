"""explore after a jump in true costs between missions: overlapped samples discount a carried
belief they keep contradicting, as point measurements do."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vegplan.beliefs import Belief, BeliefDB
from vegplan.conjugate import NIG
from vegplan.learners import BoundEvidence, ExploreLearner

EMAX2 = 1.0 / math.sqrt(math.pi)  # E[max of two standard normals]


def _carried():
    """Bush carried from four missions: mean 100, spread 20, worth 10 measurements."""
    return BeliefDB({"bush": Belief.of_nig(NIG(100.0, 10.0, 11.0, 400.0 * 10.0), 10, 4)})


def _two_clusters(learner, u=180.0):
    """Two overlapped samples at ``u`` (costmap units), each of two unmeasured bushes."""
    rng = np.random.default_rng(0)
    s = learner.start(_carried(), ["bush"] * 4, rng)
    for ids in ((0, 1), (2, 3)):
        s, _, _ = learner.observe(s, BoundEvidence(ids, u, 2.0), rng)
    return s


def test_two_overlapped_samples_far_from_a_carried_belief_discount_it():
    """After rain a robot only feels bushes two at a time. Each sample at 180 is a draw of the
    type's largest of two, 180 - 20 x 0.5642 = 168.72 (judged by the measurements alone: the
    carried belief, as no bush is measured). The first is (168.72 - 100) / (20 sqrt(1.1)) = 3.28
    predictive sigmas off; the second, against the belief the first moved to 106.25, is about 3
    off: two surprises in a row on one side (``discount_after`` 2, ``discount_z`` 2), so the
    carried belief is discounted to a prior of 0.25 measurements and the two draws count in full:
    the mean is (0.25 x 100 + 2 x 168.72) / 2.25 = 161.09. Without the draws counted
    (``discount_draw_z`` 0), or with them beyond it (2.5 sigmas), the carried 10 measurements hold
    it at (10 x 100 + 2 x 168.72) / 12 = 111.45."""
    v = 180.0 - 20.0 * EMAX2
    assert v == pytest.approx(168.716, abs=1e-3)
    assert (v - 100.0) / (20.0 * math.sqrt(1.1)) == pytest.approx(3.276, abs=1e-3)
    s = _two_clusters(ExploreLearner())
    assert s.discounted == frozenset({"bush"})
    assert s.nig["bush"].mu == pytest.approx((0.25 * 100.0 + 2.0 * v) / 2.25, abs=1e-3)  # E[max] tabulated to 4 digits
    assert s.nig["bush"].mu == pytest.approx(161.09, abs=0.01)
    for opts in ({"discount_draw_z": 0.0}, {"discount_draw_z": 2.5}):
        kept = _two_clusters(ExploreLearner(**opts))
        assert kept.discounted == frozenset()
        assert kept.nig["bush"].mu == pytest.approx((10.0 * 100.0 + 2.0 * v) / 12.0, abs=1e-3)  # E[max] tabulated to 4 digits


def test_samples_near_the_carried_belief_do_not_discount_it():
    """Samples at 125: draws of 125 - 11.28 = 113.72, (113.72 - 100) / 20.98 = 0.65 sigmas off,
    no surprise: the carried belief holds, (10 x 100 + 2 x 113.72) / 12 = 102.29."""
    v = 125.0 - 20.0 * EMAX2
    s = _two_clusters(ExploreLearner(), u=125.0)
    assert s.discounted == frozenset()
    assert s.nig["bush"].mu == pytest.approx((10.0 * 100.0 + 2.0 * v) / 12.0, abs=1e-3)  # E[max] tabulated to 4 digits
    assert s.nig["bush"].mu == pytest.approx(102.29, abs=0.01)
