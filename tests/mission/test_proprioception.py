"""SlowdownMeter on hand-made sample streams, and the Measurement's costmap units."""

import math

import numpy as np
import pytest

from vegplan.mission.proprioception import Measurement, SlowdownMeter
from vegplan.sim.base import Proprioception
from vegplan.types import Pose

DT = 0.05


class Stream:
    """Feeds a meter a robot driving along +x; the caller says what it overlaps and how fast it goes."""

    def __init__(self, meter, yaw=0.0):
        self.m, self.t, self.x, self.yaw = meter, 0.0, 0.0, yaw
        self.out = []

    def run(self, seconds, overlaps, achieved, commanded=1.0, omega=0.0, commanded_omega=0.0):
        for _ in range(int(round(seconds / DT))):
            self.t += DT
            self.x += achieved * DT
            self.yaw += omega * DT
            obs = Proprioception(self.t, Pose(self.x, 0.0, self.yaw), commanded, achieved, commanded, commanded_omega)
            m = self.m.feed(obs, overlaps(self.t) if callable(overlaps) else overlaps)
            if m is not None:
                self.out.append(m)
        return self


def test_measurement_costmap_units():
    m = Measurement(3, 0.5, 0.04, 10, 1.0, 2.0)
    assert m.cost == pytest.approx(127.0) and m.cost_std == pytest.approx(254 * 0.04)
    assert not m.blocked


def test_transient_is_skipped_and_mean_and_std_are_of_the_settled_samples():
    meter = SlowdownMeter(settle_s=0.5, window_s=10.0)
    s = Stream(meter).run(2.0, {}, 1.0)
    # in the zone: a transient at 0.3 m/s for 0.5 s (skipped), then alternating 0.58/0.62 (s 0.42/0.38)
    s.run(0.5, {4: 0.3}, 0.3)
    rng_vals = []
    for k in range(40):
        v = 0.58 if k % 2 == 0 else 0.62
        rng_vals.append(1 - v)
        s.run(DT, {4: 0.3}, v)
    assert s.out == []
    s.run(1.0, {}, 1.0)  # leave the zone: emitted
    assert len(s.out) == 1
    m = s.out[0]
    assert m.obstacle == 4 and not m.blocked
    assert m.samples == 40
    assert m.slowdown == pytest.approx(np.mean(rng_vals))
    assert m.std == pytest.approx(np.std(rng_vals, ddof=1))
    assert meter.measured == frozenset({4})


def test_std_floor_and_clamping():
    meter = SlowdownMeter(min_std=0.05)
    s = Stream(meter).run(1.0, {}, 1.0).run(2.0, {1: 0.2}, 1.1).run(0.2, {}, 1.0)  # faster than commanded
    assert s.out[0].slowdown == 0.0 and s.out[0].std == 0.05


def test_samples_where_two_unmeasured_obstacles_overlap_are_dropped():
    """The worse of two overlapped obstacles sets the speed: a sample taken in both measures
    neither. Samples in 7 alone make 7's measurement; 2, only ever met together with 7, stays
    unmeasured."""
    meter = SlowdownMeter(settle_s=0.5, window_s=10.0)

    def overlaps(t):  # 7 all along, shallowly; 2 briefly and deeply
        return {7: 0.1, 2: 0.3} if 2.0 < t < 2.5 else {7: 0.1}
    s = Stream(meter).run(1.0, {}, 1.0).run(1.0, overlaps, 0.7).run(0.5, overlaps, 0.4).run(1.5, overlaps, 0.7)
    s.run(0.5, {}, 1.0)
    assert [m.obstacle for m in s.out] == [7]
    assert s.out[0].slowdown == pytest.approx(0.3)  # not polluted by the 0.6 felt in both
    assert 2 not in meter.measured


def test_emitted_when_the_leader_is_left_even_if_others_remain():
    meter = SlowdownMeter(settle_s=0.5, window_s=10.0)
    s = Stream(meter).run(1.0, {}, 1.0).run(2.0, {0: 0.3}, 0.8).run(0.2, {0: 0.3, 1: 0.05}, 0.8)
    s.run(2.0, {1: 0.2}, 0.6)
    # 0 was measured alone (slowdown 0.2) and left at t = 3.2 while 1 remained: emitted for 0
    assert [m.obstacle for m in s.out] == [0]
    assert s.out[0].slowdown == pytest.approx(0.2)
    s.run(1.0, {}, 1.0)
    # then the contact with 1 alone, settled again: its own samples only
    assert [m.obstacle for m in s.out] == [0, 1]
    assert s.out[1].slowdown == pytest.approx(0.4)
    assert s.out[1].samples == pytest.approx((2.0 - DT - 0.5) / DT, abs=1.01)


def test_inside_a_measured_obstacle_only_a_worse_one_is_learned():
    """A trunk inside a measured grass patch, felt as the grass's own slowdown, teaches nothing
    about the trunk (it stays unmeasured); a bush inside it, slower than the grass, is measured."""
    meter = SlowdownMeter(settle_s=0.5, window_s=10.0)
    s = Stream(meter).run(1.0, {}, 1.0).run(2.0, {0: 0.6}, 0.8).run(0.1, {}, 1.0)
    assert [(m.obstacle, round(m.slowdown, 6)) for m in s.out] == [(0, 0.2)]
    s.run(1.5, {0: 0.6, 9: 0.01}, 0.8).run(0.5, {0: 0.6}, 0.8)   # grazing the trunk: grass speed
    assert len(s.out) == 1 and 9 not in meter.measured
    s.run(2.0, {0: 0.4, 5: 0.3}, 0.5).run(0.5, {0: 0.6}, 0.8)    # a bush, slower than the grass
    assert [(m.obstacle, round(m.slowdown, 6)) for m in s.out] == [(0, 0.2), (5, 0.5)]


def test_window_emission_while_still_inside_and_once_per_instance():
    meter = SlowdownMeter(settle_s=0.5, window_s=2.0)
    s = Stream(meter).run(1.0, {}, 1.0).run(10.0, {5: 0.6}, 0.75)
    assert len(s.out) == 1
    m = s.out[0]
    assert m.obstacle == 5 and m.slowdown == pytest.approx(0.25)
    # emitted once 2 s of samples were in: about 1 + 0.5 + 2 s into the stream
    assert m.t1_s == pytest.approx(3.5, abs=2 * DT)
    assert m.t1_s - m.t0_s == pytest.approx(2.0 - DT, abs=1e-6)
    # still inside for 6.5 s more, and back into it later: never again
    s.run(1.0, {}, 1.0).run(5.0, {5: 0.6}, 0.5).run(1.0, {}, 1.0)
    assert len(s.out) == 1
    assert not meter.in_contact


def test_unsteady_samples_are_skipped():
    meter = SlowdownMeter(settle_s=0.2, window_s=100.0, steady_s=0.3, blocked_after_s=1.5)
    s = Stream(meter).run(1.0, {}, 1.0)
    s.run(1.0, {3: 0.3}, 0.9)                           # steady: slowdown 0.1
    s.run(1.0, {3: 0.3}, 0.0, omega=1.0)                # turning: ignored
    s.run(0.25, {3: 0.3}, 0.0, commanded=0.5)           # just slowed: not yet steady, ignored
    s.run(1.0, {3: 0.3}, 0.45, commanded=0.5)           # steady at 0.5 m/s: slowdown 0.1
    s.run(0.5, {}, 1.0)
    assert len(s.out) == 1
    assert s.out[0].slowdown == pytest.approx(0.1)
    # 1 s minus the settling at the first, 1 s minus the steadiness wait at the second
    assert s.out[0].samples == pytest.approx(round((1.0 - 0.2) / DT) + 1 + round((1.0 - 0.3 + 0.25) / DT), abs=2)


def test_blocked_is_a_slowdown_of_one_for_the_obstacle_entered_last():
    meter = SlowdownMeter(blocked_after_s=1.5, min_progress_m=0.05, window_s=3.0)
    s = Stream(meter).run(1.0, {}, 1.0).run(1.0, {0: 0.5}, 0.8)      # in grass
    s.run(3.0, {0: 0.5, 9: 0.002}, 0.0)                               # a trunk stops it
    assert len(s.out) == 1
    m = s.out[0]
    assert m.blocked and m.slowdown == 1.0 and m.cost == 254.0 and m.obstacle == 9
    assert m.t1_s - m.t0_s == pytest.approx(1.5, abs=DT + 1e-9)
    assert 9 in meter.measured and 0 not in meter.measured


def test_not_blocked_when_not_commanded_or_slow_but_moving():
    meter = SlowdownMeter(blocked_after_s=1.5, min_progress_m=0.05, window_s=100.0)
    s = Stream(meter).run(1.0, {}, 1.0)
    s.run(3.0, {0: 0.5}, 0.0, commanded=0.0)   # standing still, nothing commanded: not blocked
    s.run(3.0, {0: 0.5}, 0.05)                 # 0.075 m per 1.5 s: slow but moving
    assert s.out == []
    s.run(0.5, {}, 1.0)
    assert len(s.out) == 1 and not s.out[0].blocked and s.out[0].slowdown == pytest.approx(0.95)


def test_grazing_contact_gives_nothing_and_leaves_it_unmeasured():
    meter = SlowdownMeter(settle_s=0.5)
    s = Stream(meter).run(1.0, {}, 1.0).run(0.4, {2: 0.01}, 0.9).run(1.0, {}, 1.0)
    assert s.out == [] and meter.measured == frozenset()
    s.run(2.0, {2: 0.2}, 0.9).run(0.2, {}, 1.0)
    assert [m.obstacle for m in s.out] == [2]


def test_bad_options():
    with pytest.raises(ValueError):
        SlowdownMeter(window_s=0.0)
    with pytest.raises(ValueError):
        SlowdownMeter(min_samples=0)
    assert math.isfinite(SlowdownMeter().settle_s)


def test_a_commanded_turn_is_not_steady_even_if_the_robot_fails_to_turn():
    meter = SlowdownMeter(settle_s=0.2, window_s=100.0, steady_s=0.5)
    s = Stream(meter).run(1.0, {}, 1.0).run(1.0, {3: 0.3}, 0.8)     # steady: slowdown 0.2
    n_straight = round((1.0 - 0.2) / DT)
    s.run(1.0, {3: 0.3}, 0.4, commanded_omega=0.6)                   # straining to turn: skipped
    s.run(0.45, {3: 0.3}, 0.6)                                       # recovering: within steady_s
    s.run(0.5, {}, 1.0)
    assert len(s.out) == 1
    assert s.out[0].slowdown == pytest.approx(0.2)
    assert s.out[0].samples == pytest.approx(n_straight, abs=1)


def test_samples_in_the_leader_alone_are_preferred():
    meter = SlowdownMeter(settle_s=0.2, window_s=100.0)
    s = Stream(meter).run(0.5, {}, 1.0)
    # in 1 (measured beforehand? no: a second patch, smaller overlap) and 0 together: slowed by the worse
    s.run(1.0, {0: 0.5, 1: 0.2}, 0.5)
    s.run(1.0, {0: 0.6}, 0.9)                                        # 0 alone: slowdown 0.1
    s.run(0.5, {}, 1.0)
    assert [m.obstacle for m in s.out] == [0]
    assert s.out[0].slowdown == pytest.approx(0.1)
    assert s.out[0].samples == pytest.approx(1.0 / DT, abs=1)
    assert s.out[0].t0_s == pytest.approx(1.5 + DT, abs=1e-6)


def test_blocked_blames_the_obstacle_believed_most_costly():
    """Stopped against a trunk with a grass patch entered after it, the trunk is measured solid when
    the meter knows what is believed (the mission passes the current instance costs)."""
    believed = {0: 20.0, 9: 250.0}
    meter = SlowdownMeter(blocked_after_s=1.0, min_progress_m=0.05, window_s=3.0, blame=believed.__getitem__)
    s = Stream(meter).run(1.0, {}, 1.0).run(0.2, {9: 0.003}, 0.5).run(2.0, {9: 0.003, 0: 0.02}, 0.0)
    assert [(m.obstacle, m.blocked) for m in s.out] == [(9, True)]
    assert 0 not in meter.measured
    # the same without the beliefs: the one entered last (the grass) takes the blame
    meter2 = SlowdownMeter(blocked_after_s=1.0, min_progress_m=0.05, window_s=3.0)
    s2 = Stream(meter2).run(1.0, {}, 1.0).run(0.2, {9: 0.003}, 0.5).run(2.0, {9: 0.003, 0: 0.02}, 0.0)
    assert [(m.obstacle, m.blocked) for m in s2.out] == [(0, True)]
    # held by a trunk measured solid already, nothing new is learned about the grass around it
    s.run(1.0, {}, 1.0).run(0.5, {0: 0.3}, 0.0).run(2.0, {0: 0.3, 9: 0.003}, 0.0)
    assert [(m.obstacle, m.blocked) for m in s.out] == [(9, True)]


def test_overlapping_instances_of_one_type_measure_that_type():
    """Two unmeasured grass patches overlapped at once: with ``kind`` the sample measures grass (the
    one overlapped most takes it); a grass and a bush at once measure neither."""
    kinds = {0: "grass", 1: "grass", 2: "bush"}
    meter = SlowdownMeter(settle_s=0.5, window_s=10.0, kind=kinds.__getitem__)
    s = Stream(meter).run(1.0, {}, 1.0).run(2.0, {0: 0.2, 1: 0.4}, 0.85).run(0.5, {}, 1.0)
    assert [(m.obstacle, round(m.slowdown, 6)) for m in s.out] == [(1, 0.15)]
    meter2 = SlowdownMeter(settle_s=0.5, window_s=10.0, kind=kinds.__getitem__)
    s2 = Stream(meter2).run(1.0, {}, 1.0).run(2.0, {0: 0.2, 2: 0.4}, 0.6).run(0.5, {}, 1.0)
    assert s2.out == []


# -- bounds, same-type rules and refinements (the explore learner's meter) ---------------------

def test_obstacles_of_two_types_at_once_give_a_bound_of_them_all():
    kinds = {1: "grass", 2: "bush"}
    meter = SlowdownMeter(window_s=1.0, kind=kinds.__getitem__, bounds=True)
    s = Stream(meter).run(1.0, {}, 1.0).run(3.0, {1: 0.3, 2: 0.3}, 0.7)
    from vegplan.mission.proprioception import Bound

    assert len(s.out) == 1 and isinstance(s.out[0], Bound)
    b = s.out[0]
    assert b.obstacles == (1, 2) and b.slowdown == pytest.approx(0.3) and b.cost == pytest.approx(0.3 * 254)
    assert meter.measured == frozenset()  # a bound measures neither
    plain = Stream(SlowdownMeter(window_s=1.0, kind=kinds.__getitem__)).run(1.0, {}, 1.0).run(3.0, {1: 0.3, 2: 0.3}, 0.7)
    assert plain.out == []  # the seed's meter drops such samples


def test_same_type_bound_rule_makes_overlapping_instances_a_bound_not_a_measurement():
    kinds = {1: "grass", 2: "grass"}
    most = Stream(SlowdownMeter(window_s=1.0, kind=kinds.__getitem__)).run(3.0, {1: 0.3, 2: 0.1}, 0.8)
    assert len(most.out) == 1 and isinstance(most.out[0], Measurement) and most.out[0].obstacle == 1
    bound = Stream(SlowdownMeter(window_s=1.0, kind=kinds.__getitem__, bounds=True, same_type="bound")).run(
        3.0, {1: 0.3, 2: 0.1}, 0.8)
    assert [type(m).__name__ for m in bound.out] == ["Bound"] and bound.out[0].obstacles == (1, 2)
    # fallback: the one overlapped most is measured only while the contact had no lone sample
    fb = SlowdownMeter(window_s=1.0, kind=kinds.__getitem__, same_type="fallback")
    s = Stream(fb).run(1.0, {1: 0.3}, 0.8).run(3.0, {1: 0.3, 2: 0.1}, 0.6)
    assert all(m.obstacle == 1 for m in s.out) and all(m.slowdown == pytest.approx(0.2) for m in s.out)
    with pytest.raises(ValueError, match="same_type"):
        SlowdownMeter(same_type="worst")


def test_a_measurement_is_refined_while_the_robot_stays_in_the_patch():
    meter = SlowdownMeter(window_s=0.5, refine_s=1.0)
    s = Stream(meter).run(1.0, {}, 1.0).run(0.5, {7: 0.3}, 0.75)  # settling
    s.run(0.5, {7: 0.3}, 0.75)  # first estimate from 0.5 s: slowdown 0.25
    assert len(s.out) == 1 and not s.out[0].refined and s.out[0].slowdown == pytest.approx(0.25)
    s.run(1.0, {7: 0.3}, 0.65)  # 1 s more at 0.35: refined from all 30 samples
    assert len(s.out) == 2 and s.out[1].refined and s.out[1].obstacle == 7
    assert s.out[1].samples == s.out[0].samples + 20
    assert s.out[1].slowdown == pytest.approx((10 * 0.25 + 20 * 0.35) / 30)
    s.run(1.0, {}, 1.0).run(2.0, {7: 0.3}, 0.65)  # left and came back: measured, not refined again
    assert len(s.out) == 2
