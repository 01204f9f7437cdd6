"""The paired comparison of two learners' regrets: the sign test against a hand-computed binomial
tail and scipy's, the bootstrap interval around the median difference, inf handled as a miss."""

import math

import numpy as np
import pytest

from vegplan.bench.report import paired_comparison


def test_the_sign_test_is_the_exact_binomial_tail():
    # 2 wins, 10 losses, one tie: p = 2 (C(12,0) + C(12,1) + C(12,2)) / 2^12 = 158 / 4096
    a = [1.0, 1.0] + [1.1] * 10 + [1.05]
    b = [1.1, 1.1] + [1.0] * 10 + [1.05]
    r = paired_comparison(a, b, rng=np.random.default_rng(0))
    assert (r["n"], r["wins"], r["losses"], r["ties"]) == (13, 2, 10, 1)
    assert r["sign_p"] == pytest.approx(158 / 4096, rel=1e-12)
    assert r["median_a"] == pytest.approx(1.1) and r["median_b"] == pytest.approx(1.0)
    assert r["diff_median"] == pytest.approx(0.1)


@pytest.mark.parametrize("wins, losses", [(0, 0), (3, 3), (7, 1), (40, 60), (480, 520)])
def test_the_sign_test_matches_scipy(wins, losses):
    stats = pytest.importorskip("scipy.stats")
    a = [1.0] * wins + [1.2] * losses + [1.1]
    b = [1.1] * (wins + losses + 1)
    r = paired_comparison(a, b, rng=np.random.default_rng(1))
    expected = stats.binomtest(wins, wins + losses).pvalue if wins + losses else 1.0
    assert r["sign_p"] == pytest.approx(expected, rel=1e-9)


def test_the_bootstrap_interval_holds_the_median_difference_and_repeats_with_the_seed():
    rng = np.random.default_rng(5)
    b = 1.0 + rng.exponential(0.05, 200)
    a = b + rng.normal(-0.01, 0.02, 200)
    r = paired_comparison(a, b, rng=np.random.default_rng(3))
    assert r["diff_lo"] <= r["diff_median"] <= r["diff_hi"]
    assert r["diff_lo"] < -0.01 < r["diff_hi"] < 0.0  # the shift of -0.01 is resolved at n = 200
    assert r == paired_comparison(a, b, rng=np.random.default_rng(3))
    wide = paired_comparison(a[:20], b[:20], rng=np.random.default_rng(3))
    assert wide["diff_hi"] - wide["diff_lo"] > r["diff_hi"] - r["diff_lo"]


def test_a_mission_that_did_not_reach_the_goal_loses_and_two_tie():
    r = paired_comparison([math.inf, math.inf, 1.0], [1.3, math.inf, 1.2], rng=np.random.default_rng(0))
    assert (r["wins"], r["losses"], r["ties"]) == (1, 1, 1)
    assert r["diff_median"] == 0.0
    # misses on both sides: no NaN in the median or the interval (inf and -inf do not average)
    r = paired_comparison([math.inf, 1.0, 1.1, 1.0, math.inf], [1.0, math.inf, 1.0, 1.2, 1.1],
                          rng=np.random.default_rng(0))
    assert not any(math.isnan(r[k]) for k in ("median_a", "median_b", "diff_median", "diff_lo", "diff_hi"))
    assert r["diff_lo"] <= r["diff_median"] <= r["diff_hi"]
    r = paired_comparison([math.inf, 1.0], [1.0, math.inf], rng=np.random.default_rng(0))
    assert r["diff_median"] == -math.inf and (r["wins"], r["losses"]) == (1, 1)


def test_bad_pairs_are_refused():
    with pytest.raises(ValueError, match="one length"):
        paired_comparison([1.0, 1.1], [1.0], rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="NaN"):
        paired_comparison([1.0, math.nan], [1.0, 1.0], rng=np.random.default_rng(0))
    empty = paired_comparison([], [], rng=np.random.default_rng(0))
    assert empty["n"] == 0 and empty["sign_p"] == 1.0 and math.isnan(empty["diff_median"])
