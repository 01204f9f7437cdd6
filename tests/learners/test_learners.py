"""Learners: the seed paper's loop unchanged, vegplan's ``explore`` learner's updates against hand
computations and numerical integration, and the learner registry."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

from vegplan.beliefs import Belief, BeliefDB
from vegplan.conjugate import NIG, probit_moments
from vegplan.learners import BoundEvidence, ExploreLearner, PaperLearner, PointEvidence
from vegplan.mission import MissionConfig, run_mission
from vegplan.registry import get_registry, make_learner

REFERENCE = json.loads((Path(__file__).parents[1] / "data" / "paper_reference.json").read_text())


@pytest.mark.parametrize("case", REFERENCE, ids=lambda c: f"{c['scenario']}-{c['seed']}")
def test_paper_learner_reproduces_the_loop_before_learners(case):
    """Recorded from the loop before learners were a part (commit 9d28026): same seed, same mission."""
    r = run_mission(MissionConfig(case["scenario"], simulator="kinematic", seed=case["seed"], learner="paper"))
    assert r.learner == "paper" and r.bounds == ()
    assert r.time_driven_s == pytest.approx(case["time_driven_s"], abs=1e-9)
    assert r.distance_m == pytest.approx(case["distance_m"], abs=1e-9)
    assert (r.end.value, r.replans) == (case["end"], case["replans"])
    keys = ("obstacle", "t_s", "measured_slowdown", "std", "samples", "blocked", "changed_cells")
    assert len(r.measurements) == len(case["measurements"])
    for m, want in zip(r.measurements, case["measurements"]):
        assert [m[k] for k in keys] == pytest.approx([want[k] for k in keys], abs=1e-9)
        assert [m["belief_after"]["mean"], m["belief_after"]["std"]] == pytest.approx(
            [want["belief_after"]["mean"], want["belief_after"]["std"]], abs=1e-9)
    assert sorted(r.beliefs) == sorted(case["beliefs"])
    for k, b in r.beliefs.items():
        assert [b.mean, b.std, b.observations] == pytest.approx(case["beliefs"][k], abs=1e-9)
    assert hashlib.sha256(np.round(r.trajectory, 6).tobytes()).hexdigest() == case["trajectory_sha256"]


# -- the conjugate update and the bound, by hand and by integration --------------------------

def test_nig_update_by_hand():
    b = NIG(mu=100.0, kappa=2.0, alpha=3.0, beta=400.0)
    u = b.updated(130.0)
    assert (u.mu, u.kappa, u.alpha) == (110.0, 3.0, 3.5)
    assert u.beta == pytest.approx(400.0 + 2.0 * 30.0 ** 2 / (2 * 3.0))  # 700
    assert u.spread == pytest.approx(math.sqrt(700.0 / 2.5))
    assert u.mean_std == pytest.approx(math.sqrt(700.0 / 2.5 / 3.0))
    assert u.predictive_std == pytest.approx(math.sqrt(700.0 / 2.5 * (1 + 1 / 3.0)))
    # a fractional update (a gated outlier) is the same formula at weight w
    w = b.updated(130.0, 0.25)
    assert w.mu == pytest.approx((2 * 100 + 0.25 * 130) / 2.25)
    assert w.beta == pytest.approx(400.0 + 0.25 * 2.0 * 900.0 / (2 * 2.25))


def test_the_batch_posterior_is_the_sequence_of_updates_and_conflict_zero_leaves_the_prior_out_of_the_spread():
    prior = NIG.from_gaussian(230.0, 15.0)
    ys, ws = [30.0, 41.0, 25.0], [0.2, 1.0, 1.0]
    seq = prior
    for y, w in zip(ys, ws):
        seq = seq.updated(y, w)
    batch = prior.posterior(ys, ws, conflict=1.0)
    assert batch.mu == pytest.approx(seq.mu) and batch.kappa == pytest.approx(seq.kappa)
    assert batch.alpha == pytest.approx(seq.alpha) and batch.beta == pytest.approx(seq.beta)
    ind = prior.posterior(ys, ws, conflict=0.0)
    ybar = (0.2 * 30 + 41 + 25) / 2.2
    scatter = 0.2 * (30 - ybar) ** 2 + (41 - ybar) ** 2 + (25 - ybar) ** 2
    assert ind.beta == pytest.approx(225.0 + scatter / 2) and ind.mu == pytest.approx(batch.mu)


def test_nig_keeps_the_spread_between_instances_where_the_paper_collapses():
    """Instances of one type scatter by 20; after 30 measurements the NIG's spread is near 20, the
    paper's Gaussian sigma near the (small) measurement noise."""
    rng = np.random.default_rng(5)
    ys = rng.normal(80.0, 20.0, 30)
    nig, paper = NIG.from_gaussian(60.0, 30.0), Belief(60.0, 30.0)
    for y in ys:
        nig, paper = nig.updated(y), paper.updated(y, 5.0)
    assert 15.0 < nig.spread < 25.0 and abs(nig.mu - ys.mean()) < 2.0
    assert paper.std < 1.0


@pytest.mark.parametrize("mean, var, upper, noise", [(230.0, 225.0, 89.0, 250.0), (20.0, 100.0, 25.0, 30.0),
                                                     (0.0, 1.0, 0.5, 0.2), (100.0, 400.0, 300.0, 10.0)])
def test_bound_update_matches_numerical_integration(mean, var, upper, noise):
    from math import erfc
    x = np.linspace(mean - 12 * math.sqrt(var), mean + 12 * math.sqrt(var), 400001)
    like = 0.5 * np.array([erfc(-(upper - v) / math.sqrt(2 * noise)) for v in x[::100]])
    like = np.interp(x, x[::100], like)
    post = np.exp(-0.5 * (x - mean) ** 2 / var) * like
    z = np.trapezoid(post, x)
    m = np.trapezoid(x * post, x) / z
    v = np.trapezoid((x - m) ** 2 * post, x) / z
    got_m, got_v = probit_moments(mean, var, upper, noise)
    assert got_m == pytest.approx(m, rel=1e-4, abs=1e-4)
    assert got_v == pytest.approx(v, rel=1e-3)


# -- the explore learner's rules -------------------------------------------------------------

PRIORS = BeliefDB({"grass": Belief(230.0, 15.0), "bush": Belief(140.0, 40.0), "tree": Belief(250.0, 6.0)})
TYPES = ("grass", "grass", "grass", "bush", "tree", "tree")


def test_explore_plans_unmeasured_instances_at_a_lower_bound_and_trees_lethal():
    lrn = ExploreLearner(optimism=2.0, prior_weight=1.0)
    s = lrn.start(PRIORS, TYPES, np.random.default_rng(0))
    costs = lrn.planned_costs(s)
    assert costs[:3] == pytest.approx([230.0 - 2 * 15.0] * 3)
    assert costs[3] == pytest.approx(140.0)  # believed cheaper than explore_above (150): planned at its mean
    assert ExploreLearner(optimism=2.0, prior_weight=1.0, explore_above=0.0).planned_costs(
        ExploreLearner(prior_weight=1.0, explore_above=0.0).start(PRIORS, TYPES, np.random.default_rng(0)))[3] == \
        pytest.approx(140.0 - 2 * 40.0)
    assert list(costs[4:]) == [254.0, 254.0]  # a mean of 250 >= 240: believed solid, never tried


def test_a_measurement_far_from_a_pessimistic_belief_is_gated_and_the_type_repainted():
    lrn = ExploreLearner(prior_weight=1.0, gate_prior=True)
    s = lrn.start(PRIORS, TYPES, np.random.default_rng(0))
    s2, changed, info = lrn.observe(s, PointEvidence(0, 30.0, 5.0), np.random.default_rng(0))
    z = abs(30.0 - 230.0) / NIG.from_gaussian(230.0, 15.0).predictive_std
    assert info == {"z": pytest.approx(z), "gated": True}
    w = (4.0 / z) ** 2 * 225.0 / (225.0 + 5.0 ** 2)  # gated, and one sample of std 5 against a spread of 15
    k = 1.0 + w  # by hand, conflict 0: the spread grows by the measurements' own scatter only (none)
    assert s2.nig["grass"] == NIG((230.0 + w * 30.0) / k, k, 2.0 + w / 2, 225.0)
    assert list(changed) == [0, 1, 2]  # the measured one and the type's others (its bound moved)
    c = lrn.planned_costs(s2)
    assert c[0] == 30.0 and c[1] == c[2] == pytest.approx(s2.nig["grass"].lower_bound(2.0))


def test_by_default_only_a_measured_belief_gates_an_outlier():
    # a prior alone does not make the first measurement an outlier (that is what a wrong prior looks
    # like); once measurements back the belief, one far from it is gated
    lrn = ExploreLearner(prior_weight=1.0)
    s = lrn.start(PRIORS, TYPES, np.random.default_rng(0))
    s, _, info = lrn.observe(s, PointEvidence(0, 30.0, 5.0), np.random.default_rng(0))
    w = 225.0 / (225.0 + 5.0 ** 2)  # full weight, but for the sample's standard error against the spread
    assert info["gated"] is False and info["z"] > 4.0
    assert s.nig["grass"].mu == pytest.approx((230.0 + w * 30.0) / (1.0 + w))
    s, _, info = lrn.observe(s, PointEvidence(1, 32.0, 5.0), np.random.default_rng(0))
    before = s.nig["grass"]
    z = abs(250.0 - before.mu) / before.predictive_std
    s, _, info = lrn.observe(s, PointEvidence(2, 250.0, 5.0), np.random.default_rng(0))
    assert z > 4.0 and info == {"z": pytest.approx(z), "gated": True}
    assert s.nig["grass"].mu < 0.5 * (before.mu + 250.0)  # fused with a reduced weight


def test_a_small_move_repaints_only_the_measured_instance():
    lrn = ExploreLearner(optimism=0.0, repaint_rel=0.02, prior_weight=1.0)
    s = lrn.start(BeliefDB({"grass": Belief(30.0, 8.0)}), ("grass",) * 4, np.random.default_rng(0))
    s, changed, _ = lrn.observe(s, PointEvidence(0, 31.0, 3.0), np.random.default_rng(0))
    assert list(changed) == [0]  # the type's mean moved to 30.5: its time multiplier by 0.3 %
    assert list(lrn.planned_costs(s)) == [31.0, 30.0, 30.0, 30.0]
    s, changed, _ = lrn.observe(s, PointEvidence(1, 80.0, 3.0), np.random.default_rng(0))
    assert list(changed) == [1, 2, 3]  # a big move repaints the type
    assert lrn.planned_costs(s)[2] == pytest.approx(s.nig["grass"].mu)


def test_a_solid_stays_lethal_and_a_bound_caps_the_overlapped():
    lrn = ExploreLearner(prior_weight=1.0)
    pri = BeliefDB({"grass": Belief(230.0, 15.0), "rock": Belief(200.0, 30.0)})
    s = lrn.start(pri, ("grass", "grass", "rock", "rock"), np.random.default_rng(0))
    s, changed, _ = lrn.observe(s, PointEvidence(2, 254.0, 5.0, blocked=True), np.random.default_rng(0))
    assert list(lrn.planned_costs(s)[2:]) == [254.0, 254.0] and list(changed) == [2, 3]
    s, changed, info = lrn.observe(s, BoundEvidence((0, 3), 40.0, 5.0), np.random.default_rng(0))
    c = lrn.planned_costs(s)
    assert c[0] <= 45.0 and c[3] == 254.0  # grass capped by what was felt; the rock was measured solid
    assert info["bounded_types"] == ["grass"] and s.nig["grass"].mu < 230.0 and 0 in changed


def test_explore_beliefs_round_trip_through_a_version_3_file(tmp_path):
    lrn = ExploreLearner(prior_weight=1.0)
    s = lrn.start(PRIORS, TYPES, np.random.default_rng(0))
    s, _, _ = lrn.observe(s, PointEvidence(3, 80.0, 5.0), np.random.default_rng(0))
    db = lrn.beliefs(s)
    db.save(tmp_path / "b.json")
    data = json.loads((tmp_path / "b.json").read_text())
    assert data["version"] == 3 and set(data["types"]["bush"]) == {"mean", "std", "observations", "kappa", "alpha",
                                                                    "beta", "missions"}
    assert data["types"]["bush"]["missions"] == 1  # this mission planned on it
    back = BeliefDB.load(tmp_path / "b.json")
    assert back == db and back["bush"].nig == s.nig["bush"]
    s2 = lrn.start(back, TYPES, np.random.default_rng(0))  # a later mission starts from the NIG itself
    assert s2.nig["bush"] == s.nig["bush"] and s2.missions["bush"] == 1
    assert lrn.beliefs(s2)["bush"].missions == 2


def test_a_version_2_file_loads_without_missions_and_bad_missions_are_refused(tmp_path):
    from vegplan.errors import BeliefFileError

    p = tmp_path / "v2.json"
    p.write_text(json.dumps({"format": "vegplan-beliefs", "version": 2,
                             "types": {"grass": {"mean": 20.0, "std": 15.0, "observations": 1, "kappa": 1.0,
                                                 "alpha": 2.0, "beta": 100.0}}}))
    assert BeliefDB.load(p)["grass"].missions == 0
    p.write_text(json.dumps({"format": "vegplan-beliefs", "version": 2,
                             "types": {"grass": {"mean": 20.0, "std": 15.0, "missions": 2}}}))
    with pytest.raises(BeliefFileError, match=r"types.grass: unknown keys \['missions'\]"):
        BeliefDB.load(p)  # missions are version 3's
    for bad in (-1, 1.5, True, "2"):
        p.write_text(json.dumps({"format": "vegplan-beliefs", "version": 3,
                                 "types": {"grass": {"mean": 20.0, "std": 15.0, "missions": bad}}}))
        with pytest.raises(BeliefFileError, match=r"v2.json: types.grass.missions must be a non-negative integer"):
            BeliefDB.load(p)


T2 = ("grass", "grass", "bush", "rock")


def test_a_cheap_believed_type_never_measured_in_earlier_missions_is_tried():
    # grass believed 140 +- 40, below explore_above: planned at its mean in a first mission; once an
    # earlier mission planned on it without measuring it, at mu - campaign_optimism * mean_std
    lrn = ExploreLearner(prior_weight=1.0, campaign_optimism=1.0)
    priors = BeliefDB({"grass": Belief(140.0, 40.0), "bush": Belief(60.0, 20.0), "rock": Belief(240.0, 10.0)})
    s1 = lrn.start(priors, T2, np.random.default_rng(0))
    assert list(lrn.planned_costs(s1)) == [140.0, 140.0, 60.0, 254.0]
    carried = lrn.beliefs(s1)
    assert carried["grass"].missions == 1 and carried["grass"].observations == 0
    s2 = lrn.start(carried, T2, np.random.default_rng(0))
    n = s2.nig["grass"]
    assert lrn.planned_costs(s2)[0] == pytest.approx(140.0 - 1.0 * n.mean_std) == pytest.approx(100.0)
    assert lrn.planned_costs(s2)[3] == 254.0  # a rock stays lethal
    s3, _, _ = lrn.observe(s2, PointEvidence(0, 130.0, 5.0), np.random.default_rng(0))
    assert lrn.planned_costs(s3)[1] == pytest.approx(s3.nig["grass"].mu)  # measured: planned at its mean
    off = ExploreLearner(prior_weight=1.0, campaign_optimism=0.0)
    assert off.planned_costs(off.start(carried, T2, np.random.default_rng(0)))[0] == 140.0


def test_overlapped_instances_are_planned_at_their_expected_cost_given_the_worst():
    # two unmeasured types overlapped; the sample is the worse one's cost. Reference: numerical
    # integration of E[c_j | max(c_1, c_2) = u] over the two predictive Gaussians
    from math import erf, exp, pi, sqrt

    lrn = ExploreLearner(prior_weight=1.0, explore_above=254.0)
    priors = BeliefDB({"grass": Belief(40.0, 10.0), "bush": Belief(70.0, 20.0), "rock": Belief(240.0, 10.0)})
    s = lrn.start(priors, T2, np.random.default_rng(0))
    u, noise = 80.0, 0.0
    s2, changed, _ = lrn.observe(s, BoundEvidence((0, 2), u, noise), np.random.default_rng(0))
    sd = {t: s.nig[t].predictive_std for t in ("grass", "bush")}
    mu = {t: s.nig[t].mu for t in ("grass", "bush")}

    def pdf(x, m, q):
        return exp(-0.5 * ((x - m) / q) ** 2) / (q * sqrt(2 * pi))

    def cdf(x, m, q):
        return 0.5 * (1 + erf((x - m) / (q * sqrt(2))))

    xs = np.linspace(-200.0, u, 200001)
    for j, (a, b) in ((0, ("grass", "bush")), (2, ("bush", "grass"))):
        # density of "max = u": a at u and b below, or b at u and a below
        p_a = pdf(u, mu[a], sd[a]) * cdf(u, mu[b], sd[b])
        p_b = pdf(u, mu[b], sd[b]) * cdf(u, mu[a], sd[a])
        below = np.array([pdf(x, mu[a], sd[a]) for x in xs])
        e_below = float((xs * below).sum() / below.sum())
        expected = (p_a * u + p_b * e_below) / (p_a + p_b)
        assert lrn.planned_costs(s2)[j] == pytest.approx(expected, abs=1e-3)
    assert 0 in changed and 2 in changed
    off = ExploreLearner(prior_weight=1.0, explore_above=254.0, instance_bounds=False)
    s_off = off.start(priors, T2, np.random.default_rng(0))
    s_off, _, _ = off.observe(s_off, BoundEvidence((0, 2), u, noise), np.random.default_rng(0))
    assert off.planned_costs(s_off)[0] == 40.0  # at its type's cost (moved by less than repaint_rel)


def test_an_old_belief_file_loads_and_an_unknown_version_is_refused(tmp_path):
    from vegplan.errors import BeliefFileError

    p = tmp_path / "old.json"
    p.write_text(json.dumps({"format": "vegplan-beliefs", "version": 1,
                             "types": {"grass": {"mean": 20.0, "std": 15.0, "observations": 3}}}))
    db = BeliefDB.load(p)
    assert db["grass"] == Belief(20.0, 15.0, 3) and db["grass"].nig is None
    p.write_text(json.dumps({"format": "vegplan-beliefs", "version": 5, "types": {}}))
    with pytest.raises(BeliefFileError, match=r"old.json: field 'version' must be one of \[1, 2, 3, 4\].*got 5"):
        BeliefDB.load(p)
    p.write_text(json.dumps({"format": "vegplan-beliefs", "version": 1,
                             "types": {"grass": {"mean": 20.0, "std": 15.0, "kappa": 1.0}}}))
    with pytest.raises(BeliefFileError, match="unknown keys"):
        BeliefDB.load(p)  # NIG keys are version 2's
    p.write_text(json.dumps({"format": "vegplan-beliefs", "version": 2,
                             "types": {"grass": {"mean": 20.0, "std": 15.0, "kappa": 1.0, "alpha": 0.5, "beta": 1}}}))
    with pytest.raises(BeliefFileError, match="alpha > 1"):
        BeliefDB.load(p)


def test_learners_are_registered_and_an_unknown_one_is_a_clear_error():
    from vegplan.errors import UnknownPlannerError

    reg = get_registry()
    assert {"explore", "paper"} <= set(reg.learner_names())
    assert reg.learner("paper").distribution == "vegplan"
    assert isinstance(make_learner("paper"), PaperLearner)
    with pytest.raises(UnknownPlannerError, match="no learner named 'papr'.*Did you mean 'paper'"):
        make_learner("papr")
    with pytest.raises(Exception, match="optimism"):
        make_learner("explore", optimism=-1)


def test_a_bound_of_one_type_is_a_draw_of_its_maximum():
    """Two unmeasured grass patches at once: each is capped by the sample, and the type takes the
    sample as its largest of two draws (less the expected excess of a maximum, 0.5642 sigma)."""
    from vegplan.learners._attribution import EMAX as _EMAX

    rng = np.random.default_rng(0)
    assert _EMAX[2] == pytest.approx(1 / math.sqrt(math.pi), abs=1e-4)  # E[max of 2 standard normals]
    x = rng.standard_normal((200000, 3)).max(axis=1).mean()
    assert _EMAX[3] == pytest.approx(x, abs=0.01)
    lrn = ExploreLearner(prior_weight=1.0, reattribute=False)  # one sample, judged once
    s = lrn.start(BeliefDB({"grass": Belief(30.0, 10.0)}), ("grass",) * 3, rng)
    spread = s.nig["grass"].spread
    s, changed, info = lrn.observe(s, BoundEvidence((0, 1), 50.0, 4.0), rng)
    want = NIG.from_gaussian(30.0, 10.0).posterior([50.0 - spread * _EMAX[2]], [1.0], conflict=0.0)
    assert s.nig["grass"] == want and info["bounded_types"] == ["grass"]
    assert list(s.cap[:2]) == [54.0, 54.0] and s.cap[2] == math.inf
    # judged again after fusing it (the default), by the measurements alone (none: the prior), the
    # same draw: the same belief
    again, _, _ = ExploreLearner(prior_weight=1.0).observe(
        ExploreLearner(prior_weight=1.0).start(BeliefDB({"grass": Belief(30.0, 10.0)}), ("grass",) * 3, rng),
        BoundEvidence((0, 1), 50.0, 4.0), rng)
    assert again.nig["grass"] == want



def test_a_vague_near_lethal_prior_is_tried_but_trees_and_types_measured_blocked_stay_lethal():
    lrn = ExploreLearner()
    priors = BeliefDB({"grass": Belief(245.0, 30.0), "bush": Belief(60.0, 20.0), "rock": Belief(240.0, 10.0)})
    s = lrn.start(priors, T2, np.random.default_rng(0))
    c = lrn.planned_costs(s)
    n = s.nig["grass"]
    assert c[0] == pytest.approx(max(n.lower_bound(2.0), 0.0)) and c[0] < 254.0  # a guess, tried
    assert c[3] == 254.0  # a rock (spread 10) is believed solid
    s, _, _ = lrn.observe(s, PointEvidence(0, 254.0, 0.0, blocked=True), np.random.default_rng(0))
    assert list(lrn.planned_costs(s)[:2]) == [254.0, 254.0]  # measured solid
    later = lrn.start(lrn.beliefs(s), T2, np.random.default_rng(0))  # a later mission: solid by its mean
    assert later.nig["grass"].mu >= 240.0 and list(lrn.planned_costs(later)[:2]) == [254.0, 254.0]


def test_an_overlapped_sample_is_judged_again_with_what_is_believed_later():
    """A grass and a bush patch felt together at 90 while grass (140 +- 40) is believed far costlier
    than bush (20 +- 15): grass most likely set the speed and takes the draw. Grass measured at 30
    and another bush at 85 later make the sample the bush's: judged again by the measurements
    (and upper bounds, not the draws), bush takes the draw and grass is capped by it."""
    from scipy.stats import norm

    types = ("grass", "bush", "grass", "bush")
    priors = BeliefDB({"grass": Belief(140.0, 40.0), "bush": Belief(20.0, 15.0)})
    rng = np.random.default_rng(0)
    for reattribute in (False, True):
        lrn = ExploreLearner(reattribute=reattribute)
        s = lrn.start(priors, types, rng)
        s, _, info = lrn.observe(s, BoundEvidence((0, 1), 90.0, 4.0), rng)
        assert info["max_type"] == "grass"
        s, _, _ = lrn.observe(s, PointEvidence(2, 30.0, 2.0, samples=20), rng)
        s, _, _ = lrn.observe(s, PointEvidence(3, 85.0, 2.0, samples=20), rng)
        grass_draws = [p for p in s.points["grass"] if p[2] < 0]
        bush_draws = [p for p in s.points["bush"] if p[2] < 0]
        if not reattribute:
            assert len(grass_draws) == 1 and not bush_draws and s.caps["grass"] == ()
            continue
        assert not grass_draws and len(bush_draws) == 1 and s.caps["grass"] == ((90.0, 4.0),)
        # its weight: the chance bush was the worse of the two, f_b(u) F_g(u) / (f_b F_g + f_g F_b),
        # by the beliefs the measurements and the upper bounds give, without the draws: grass from
        # its prior and its measurement; bush from its prior, its measurement and the bound the
        # judgement before (grass still the likelier then: bush believed 20 +- 15) put on it
        g = lrn._posterior(s.prior["grass"], ((30.0, s.points["grass"][0][1], 2),), ())
        b = lrn._posterior(s.prior["bush"], ((85.0, s.points["bush"][0][1], 3),), ((90.0, 4.0),))
        sg, sb = math.hypot(g.predictive_std, 4.0), math.hypot(b.predictive_std, 4.0)
        fb, fg = norm.pdf(90.0, b.mu, sb), norm.pdf(90.0, g.mu, sg)
        Fb, Fg = norm.cdf(90.0, b.mu, sb), norm.cdf(90.0, g.mu, sg)
        assert bush_draws[0][0] == 90.0
        assert bush_draws[0][1] == pytest.approx(fb * Fg / (fb * Fg + fg * Fb), rel=1e-9)
        assert s.nig["bush"].mu > b.mu and s.nig["grass"].mu < g.mu  # the draw raises bush, the cap lowers grass


def test_a_trunk_grazed_at_speed_is_reported_not_learnt():
    # the footprint sliding along a trunk it presses into by a sliver reads almost no slowdown: a
    # "measurement" of a type believed solid, 18 sigmas below its belief, is not what driving through
    # it costs. Before, one such graze taught trees 69 (all of them then planned passable, regret 1.37
    # on campaign site 5 with right priors)
    lrn = ExploreLearner()
    priors = BeliefDB({"grass": Belief(245.0, 30.0), "bush": Belief(60.0, 20.0), "rock": Belief(250.0, 6.0)})
    s = lrn.start(priors, T2, np.random.default_rng(0))
    after, changed, info = lrn.observe(s, PointEvidence(3, 7.6, 2.0, samples=10), np.random.default_rng(0))
    assert after is s and len(changed) == 0 and info["graze"] and info["gated"] and info["z"] > 4.0
    assert lrn.planned_costs(after)[3] == 254.0 and lrn.beliefs(after)["rock"] == lrn.beliefs(s)["rock"]
    # a vague near-lethal prior (spread 30) is a guess: the same reading teaches it
    g, changed, info = lrn.observe(s, PointEvidence(0, 7.6, 2.0, samples=10), np.random.default_rng(0))
    assert "graze" not in info and g.nig["grass"].mu < 100.0 and 0 in list(changed)
    # and a type believed solid that blocks the robot is measured as usual
    b, _, info = lrn.observe(s, PointEvidence(3, 254.0, 0.0, blocked=True), np.random.default_rng(0))
    assert "graze" not in info and b.counts["rock"] == 1 and lrn.planned_costs(b)[3] == 254.0


# -- value of information ------------------------------------------------------------------------

def _voi_scenario(wall_y: tuple[float, float], true_slowdown: float = 0.1):
    """20 m x 14 m, start (2, 7) and goal (18, 7); a grass wall x 7-13 across ``wall_y``
    (believed 140 +- 40, truly ``true_slowdown``), and a bush off the way."""
    from vegplan.scenario import parse_scenario

    d = {"name": "voi", "resolution": 0.1, "bounds": {"xmin": 0.0, "ymin": 0.0, "xmax": 20.0, "ymax": 14.0},
         "start": {"x": 2.0, "y": 7.0, "yaw": 0.0}, "goal": {"x": 18.0, "y": 7.0, "yaw": 0.0},
         "types": {"grass": {"prior_mean": 140.0, "prior_std": 40.0, "true_slowdown_mean": true_slowdown,
                             "true_slowdown_std": 0.0},
                   "bush": {"prior_mean": 140.0, "prior_std": 40.0, "true_slowdown_mean": 0.1,
                            "true_slowdown_std": 0.0}},
         "obstacles": [{"id": "wall", "type": "grass", "polygon": [[7.0, wall_y[0]], [13.0, wall_y[0]],
                                                                    [13.0, wall_y[1]], [7.0, wall_y[1]]]},
                       {"id": "bush", "type": "bush", "polygon": [[15.0, 12.0], [16.0, 12.0], [16.0, 13.0],
                                                                   [15.0, 13.0]]}]}
    return parse_scenario(d, "voi.toml")


def _route_through(detour: float, straight: float, on_route: list[int]):
    """An independent route cost: the cheaper of a detour of ``detour`` m at multiplier 1 and a
    straight line of ``straight`` m crossing 1 m of each obstacle in ``on_route``."""
    from vegplan.costs import time_multiplier

    def cost(c):
        return min(detour, straight - len(on_route) + sum(float(time_multiplier(c[i])) for i in on_route))
    return cost


def test_consider_tries_a_type_only_where_trying_it_cuts_the_route_by_voi():
    lrn = ExploreLearner(prior_weight=1.0)  # voi 0.1, voi_optimism 6
    types = ("grass", "grass", "bush", "tree")
    s = lrn.start(PRIORS, types, np.random.default_rng(0))
    assert s.trying == frozenset() and list(lrn.planned_costs(s)[:3]) == [200.0, 200.0, 140.0]
    # both grass instances lie across the way: at 230 - 6 * 15 = 140 (a multiplier of 2.23 instead of
    # 3.39 at the plain bound 200), the straight route costs 16 - 2 + 2 * 2.23 = 18.5 against 20.8:
    # 11 % less, so grass is tried; the bush is off the way (nothing gained), the tree is solid
    tried = lrn.consider(s, _route_through(25.0, 16.0, [0, 1]))
    assert tried.trying == frozenset({"grass"})
    assert list(lrn.planned_costs(tried)) == [pytest.approx(140.0)] * 2 + [140.0, 254.0]
    # a gain of less than voi: a detour of 19.5 m against 20.8 (straight, plain) and 18.5 (tried)
    assert lrn.consider(s, _route_through(19.5, 16.0, [0, 1])).trying == frozenset()
    assert ExploreLearner(prior_weight=1.0, voi=0.0).consider(s, _route_through(25.0, 16.0, [0, 1])) is s
    # no route at all unless a type is tried: tried if that opens one
    assert lrn.consider(s, lambda c: math.inf if c[0] > 150 else 10.0).trying == frozenset({"grass"})
    # once felt, a tried type is planned as any other (here at its mean, below explore_above)
    m, _, _ = lrn.observe(tried, PointEvidence(0, 30.0, 2.0, samples=20), np.random.default_rng(0))
    assert lrn.planned_costs(m)[1] == pytest.approx(m.nig["grass"].mu)
    # a measured type is not weighed again, and a route probe that sees no gain leaves the state as it was
    assert lrn.consider(m, _route_through(25.0, 16.0, [1])).trying == frozenset()


def test_a_costly_looking_wall_across_the_way_is_tried_and_learnt_one_to_the_side_is_not():
    from vegplan.mission import MissionConfig, run_mission

    # believed 140 (a multiplier of 2.2), straight through costs about 16 + 6 x 1.2 = 23.4 against
    # 22.2 round the wall's end: the plain learner goes round; tried (at 0), straight is 16
    across = _voi_scenario((1.0, 13.0))
    tried = run_mission(MissionConfig(across, simulator="kinematic"))
    plain = run_mission(MissionConfig(across, simulator="kinematic", learner_options={"voi": 0.0}))
    oracle = run_mission(MissionConfig(across, simulator="kinematic", baseline="oracle"))
    assert tried.reached and plain.reached
    assert [m["type"] for m in tried.measurements][:1] == ["grass"] and not plain.measurements
    assert tried.beliefs["grass"].mean < 60.0  # truly 25.4 (slowdown 0.1), believed 140
    assert tried.time_driven_s < 0.95 * plain.time_driven_s
    assert tried.time_driven_s < 1.05 * oracle.time_driven_s
    # the same wall, truly costly (slowdown 0.6, cost 152): tried, learnt, and still the robot arrives
    costly = run_mission(MissionConfig(_voi_scenario((1.0, 13.0), 0.6), simulator="kinematic"))
    assert costly.reached and costly.measurements[0]["type"] == "grass"
    assert costly.beliefs["grass"].mean > 120.0
    # a short wall, passed at its end for almost nothing: not worth a try, never touched
    short = _voi_scenario((9.0, 11.0))
    side = run_mission(MissionConfig(short, simulator="kinematic"))
    assert side.reached and not side.measurements and not side.bounds


def test_the_route_probe_weighs_a_large_map_on_coarser_cells_and_snaps_lethal_ends():
    """Above 250,000 cells the value of information plans on coarser cells, obstacles grown by half
    a cell's diagonal so that a trunk smaller than a cell still blocks; a goal on a trunk is moved
    to the nearest passable cell; with nothing to weigh no route is planned at all."""
    from vegplan.costmap import costmap_for
    from vegplan.mission.loop import _route_probe
    from vegplan.registry import make_planner
    from vegplan.scenario import parse_scenario

    def scenario(goal, trees):
        return parse_scenario({
            "name": "probe", "resolution": 0.1, "bounds": {"xmin": 0.0, "ymin": 0.0, "xmax": 200.0, "ymax": 50.0},
            "start": {"x": 2.0, "y": 25.0, "yaw": 0.0}, "goal": {"x": goal[0], "y": goal[1], "yaw": 0.0},
            "types": {"grass": {"prior_mean": 140.0, "prior_std": 40.0, "true_slowdown_mean": 0.1},
                      "tree": {"prior_mean": 250.0, "prior_std": 6.0, "true_slowdown_mean": 1.0}},
            "obstacles": [{"id": "grass", "type": "grass", "polygon": [[20, 5], [30, 5], [30, 45], [20, 45]]}] + [
                {"id": f"tree-{i}", "type": "tree", "polygon": [[x, y], [x + 0.2, y], [x + 0.2, y + 0.2], [x, y + 0.2]]}
                for i, (x, y) in enumerate(trees)]}, "probe.toml")

    # a row of small trunks 0.6 m apart across the map at x = 45: the Husky (0.67 m wide) cannot pass
    trees = [(45.0, 0.1 + 0.6 * k) for k in range(84)]
    sc = scenario((58.0, 25.0), trees)
    assert sc.grid_shape[0] * sc.grid_shape[1] == 1_000_000  # weighed on 0.2 m cells
    costs = np.array([140.0] + [254.0] * len(trees))
    probe = _route_probe(sc, costs)
    fine = make_planner("astar").plan(costmap_for(sc, costs).field, sc.start.xy, sc.goal.xy)
    assert not fine.ok and probe(costs) == math.inf  # the wall of trunks holds on the coarse cells too
    open_sc = scenario((58.0, 25.0), trees[:40])  # a gap above y = 24
    probe = _route_probe(open_sc, costs[:41])
    fine = make_planner("astar").plan(costmap_for(open_sc, costs[:41]).field, open_sc.start.xy, open_sc.goal.xy)
    assert fine.ok and probe(costs[:41]) == pytest.approx(fine.cost, rel=0.1)
    cheap = costs[:41].copy()
    cheap[0] = 0.0
    assert probe(cheap) < probe(costs[:41])  # the grass planned cheaper: a cheaper route through it
    # a goal 0.35 m from a trunk: free for the 0.335 m disk, lethal once grown by half a 0.2 m cell's
    # diagonal more: moved to the nearest passable cell, and the route found
    near_trunk = scenario((45.55, 2.0), trees[:40])
    assert math.isfinite(_route_probe(near_trunk, costs[:41])(costs[:41]))

    lrn = ExploreLearner()
    calls = []
    s = lrn.start(BeliefDB({"tree": Belief(250.0, 6.0)}), ("tree",), np.random.default_rng(0))
    assert lrn.consider(s, lambda c: calls.append(c) or 1.0) is s and not calls  # trees only: nothing to weigh
