"""The learning core fed by hand: time-stamped proprioception in, measurements and belief updates
out, with no simulator and no planner."""

import dataclasses
import math

import numpy as np
import pytest

from vegplan import load_scenario
from vegplan.beliefs import BeliefDB
from vegplan.mission.core import LearningCore
from vegplan.learners import PaperLearner
from vegplan.mission.proprioception import Measurement
from vegplan.sim.base import Proprioception
from vegplan.scenario import Obstacle
from vegplan.types import Pose

DT = 0.05


def _square(oid, kind, x0, y0, x1, y1):
    return Obstacle(oid, kind, ((x0, y0), (x1, y0), (x1, y1), (x0, y1)))


def _one_patch():
    """``field``'s types, and one 4 m grass square across y = 10 from x = 8 to 12."""
    s = load_scenario("field")
    return dataclasses.replace(s, obstacles=(_square("g", "grass", 8.0, 8.0, 12.0, 12.0),))


def _drive(t_end_s, *, achieved=0.6, x0=5.0, overlaps=None):
    """Samples of a robot commanded 1 m/s straight along y = 10, moving at ``achieved`` m/s (as
    odometry and a command topic would give them)."""
    out = []
    for k in range(int(round(t_end_s / DT)) + 1):
        t = k * DT
        out.append(Proprioception(t, Pose(x0 + achieved * t, 10.0, 0.0), 1.0, achieved, achieved, 0.0,
                                  overlaps(t) if overlaps is not None else None))
    return out


def test_a_hand_made_stream_gives_the_measurement_and_the_papers_update():
    s = _one_patch()
    core = LearningCore(s, PaperLearner(), s.prior_beliefs(), rng=np.random.default_rng(1),
                        start_rng=np.random.default_rng(0))
    updates = [(p, u) for p in _drive(12.0) if (u := core.feed(p)) is not None]
    assert len(updates) == 1
    sample, u = updates[0]
    m = u.evidence
    assert isinstance(m, Measurement) and m.obstacle == 0 and not m.blocked
    assert m.slowdown == pytest.approx(0.4, abs=1e-12)  # 1 - 0.6 / 1.0, every sample alike
    assert m.std == 0.02  # the meter's floor: the samples do not spread
    # contact begins when the box's front (0.495 m ahead of its centre) reaches x = 8: t = 4.175 s;
    # 0.5 s of settling, then 1 s of samples
    assert m.t0_s == pytest.approx(4.2 + 0.5, abs=DT + 1e-9)
    assert m.t1_s - m.t0_s == pytest.approx(1.0, abs=DT + 1e-9)
    assert u.t_s == sample.t_s == m.t1_s and u.types == ("grass",)
    # equations 1 to 3 by hand: prior N(20, 15), observation 254 * 0.4 = 101.6 with sigma 254 * 0.02
    p0, p1 = 1 / 15.0**2, 1 / (254 * 0.02) ** 2
    mean = (20.0 * p0 + 254 * m.slowdown * p1) / (p0 + p1)
    std = 1 / math.sqrt(p0 + p1)
    assert u.belief_before.mean == 20.0 and u.belief_before.std == 15.0
    assert u.belief_after.mean == pytest.approx(mean, rel=1e-12)
    assert u.belief_after.std == pytest.approx(std, rel=1e-12)
    assert core.beliefs["grass"] == u.belief_after and core.beliefs["bush"] == s.prior_beliefs()["bush"]
    # the measured instance is planned at its measured cost, and the history logs the move
    assert list(u.changed) == [0] and u.costs_updated
    assert core.planned_costs[0] == pytest.approx(254 * m.slowdown)
    assert core.history["grass"] == [(0.0, 20.0, 15.0), (u.t_s, u.belief_after.mean, u.belief_after.std)]
    assert core.history["tree"] == [(0.0, 250.0, 6.0)]
    assert u.fuse_s >= 0.0 and core.sense_s > 0.0


def test_overlaps_given_with_the_samples_are_used_instead_of_the_core_sensor():
    """A robot that reports its own contacts (here: the patch overlapped from t = 6 s on, in
    part) is measured from them: the same meter, fed those."""
    s = _one_patch()
    core = LearningCore(s, PaperLearner(), s.prior_beliefs(), rng=np.random.default_rng(1))
    ups = [u for p in _drive(12.0, overlaps=lambda t: {0: 0.3} if t >= 6.0 else {}) if (u := core.feed(p))]
    assert len(ups) == 1 and ups[0].evidence.t0_s == pytest.approx(6.5) and not core.sensor.built


def test_without_a_learner_the_core_measures_and_keeps_its_beliefs():
    s = _one_patch()
    prior = s.prior_beliefs()
    core = LearningCore(s, None, prior, rng=np.random.default_rng(1), planned_costs=[30.0])
    ups = [u for p in _drive(12.0) if (u := core.feed(p))]
    assert len(ups) == 1 and ups[0].evidence.slowdown == pytest.approx(0.4)
    assert ups[0].beliefs_before is ups[0].beliefs_after is prior
    assert not ups[0].costs_updated and ups[0].changed.size == 0 and list(core.planned_costs) == [30.0]
    assert all(len(h) == 1 for h in core.history.values())
    with pytest.raises(ValueError, match="planned_costs"):
        LearningCore(s, None, prior, rng=np.random.default_rng(1))


def test_a_blocked_robot_blames_what_is_planned_costliest():
    """Held in place while commanded on, overlapping a grass square and a trunk inside it: the
    meter's blame reads the core's current planned costs, so the trunk is measured solid."""
    s = load_scenario("field")
    s = dataclasses.replace(s, obstacles=(_square("g", "grass", 8.0, 8.0, 12.0, 12.0),
                                          _square("t", "tree", 9.8, 9.9, 10.2, 10.1)))
    core = LearningCore(s, None, s.prior_beliefs(), rng=np.random.default_rng(1), planned_costs=[20.0, 254.0])
    stream = [Proprioception(k * DT, Pose(10.0, 10.0, 0.0), 1.0, 0.0, 0.0, 0.0) for k in range(60)]
    ups = [u for p in stream if (u := core.feed(p))]
    assert len(ups) == 1
    m = ups[0].evidence
    assert m.obstacle == 1 and m.blocked and m.slowdown == 1.0 and ups[0].types == ("tree",)
    core2 = LearningCore(s, None, s.prior_beliefs(), rng=np.random.default_rng(1), planned_costs=[254.0, 20.0])
    assert [u.evidence.obstacle for p in stream if (u := core2.feed(p))] == [0]


def test_the_perfect_meter_and_the_learners_meter_options():
    s = _one_patch()
    with pytest.raises(ValueError, match="true_slowdowns"):
        LearningCore(s, PaperLearner(), s.prior_beliefs(), rng=np.random.default_rng(1), meter="perfect")
    core = LearningCore(s, PaperLearner(), s.prior_beliefs(), rng=np.random.default_rng(1), meter="perfect",
                        true_slowdowns=[0.25])
    ups = [u for p in _drive(12.0) if (u := core.feed(p))]
    assert len(ups) == 1 and ups[0].evidence.slowdown == 0.25  # the truth, at the first touch

    class Wants(PaperLearner):
        meter_options = {"window_s": 2.0, "min_std": 0.05}

    core = LearningCore(s, Wants(), s.prior_beliefs(), rng=np.random.default_rng(1),
                        meter_options={"min_std": 0.03})
    assert core.meter.window_s == 2.0 and core.meter.min_std == 0.03  # the given options over the learner's
    with pytest.raises(ValueError, match="meter"):
        LearningCore(s, PaperLearner(), s.prior_beliefs(), rng=np.random.default_rng(1), meter="psychic")


def test_consider_is_the_learners_and_refreshes_the_planned_costs():
    s = _one_patch()
    seen = []

    class Weighs(PaperLearner):
        def consider(self, state, route_cost):
            seen.append(route_cost(np.array([7.0])))
            return dataclasses.replace(state, costs=np.array([7.0]))

    core = LearningCore(s, Weighs(), s.prior_beliefs(), rng=np.random.default_rng(1))
    assert core.consider(lambda c: float(c.sum())) and seen == [7.0] and list(core.planned_costs) == [7.0]
    assert not LearningCore(s, PaperLearner(), s.prior_beliefs(), rng=np.random.default_rng(1)).consider(len)
    assert not LearningCore(s, None, BeliefDB({}), rng=np.random.default_rng(1), planned_costs=[1.0]).consider(len)
