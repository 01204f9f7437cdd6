"""explore when the robot is slow or held: a crawl through costly vegetation is measured, not
learnt lethal; a carried belief that the mission contradicts gives way."""

from __future__ import annotations

import math

import pytest

from vegplan.geometry.footprint import HUSKY
from vegplan.learners.resistance import ResistanceCells
from vegplan.mission import MissionConfig, run_mission
from vegplan.scenario import parse_scenario


def _crawl(slowdown: float):
    """A corridor 14 m x 6 m whose way is barred by one bush band (x 5-8 m, wall to wall) of true
    slowdown ``slowdown``; the map is right and the prior a fair guess (mean 150, std 40)."""
    return parse_scenario({
        "bounds": {"xmin": 0, "ymin": 0, "xmax": 14, "ymax": 6}, "resolution": 0.2,
        "start": {"x": 1, "y": 3}, "goal": {"x": 13, "y": 3},
        "types": {"bush": {"prior_mean": 150, "prior_std": 40, "true_slowdown_mean": slowdown,
                           "true_slowdown_std": 0.0}},
        "obstacles": [{"id": "b", "type": "bush", "polygon": [[5, 0], [8, 0], [8, 6], [5, 6]]}]}, "crawl")


@pytest.mark.parametrize("slowdown", [0.85, 0.9])
def test_a_crawl_through_a_costly_bush_is_measured_not_learnt_lethal(slowdown):
    """At slowdown 0.85 (0.9) the robot crosses the band at 0.15 (0.1) m/s, less than a fifth of
    the commanded 1 m/s: the stall rule reads that as held, but it moves 0.15 (0.1) m a second,
    more than the meter's 0.05 m of no progress. No cell is learnt lethal and no back-off is
    taken: the robot is slowed while its 0.99 m box overlaps the 3 m band, 3.99 m at 1 - s m/s,
    and drives the other 8.01 m of the 12 m at 1 m/s: 8.01 + 3.99 / 0.15 = 34.6 s (8.01 + 39.9 =
    47.9 s), within 1.5 s (the starts and turns); a back-off and a detour would add more.
    The bush is measured at its slowdown: its belief is the prior's mean worth a quarter of a
    measurement (``prior_weight``) and one measurement at 254 s, ``(0.25 * 150 + 254 s) / 1.25``."""
    r = run_mission(MissionConfig(_crawl(slowdown), simulator="kinematic", seed=0, learner="explore"))
    assert r.reached
    section = r.beliefs.site.get("resistance")
    lethal = [] if section is None else [c for _, c in ResistanceCells.from_json(section).centres_and_costs()
                                         if c >= 254.0]
    assert lethal == []
    contact_m = 3.0 + HUSKY.length
    expected = (12.0 - contact_m) + contact_m / (1.0 - slowdown)
    assert abs(r.time_driven_s - expected) < 1.5, r.time_driven_s
    assert not any(m["blocked"] for m in r.measurements)
    assert r.beliefs["bush"].mean == pytest.approx((0.25 * 150.0 + 254.0 * slowdown) / 1.25, abs=2.0)


@pytest.mark.parametrize("end, still", [
    ((2.15, 3.0, 0.0), False),   # crawled on 0.15 m along its heading in the last second: slowed
    ((2.04, 3.0, 0.0), True),    # 0.04 m: less than the meter's 0.05 m of no progress
    ((2.0, 3.08, 0.0), True),    # slid 0.08 m sideways along a trunk: no progress along the heading
    ((1.92, 3.0, 0.0), True),    # bounced back 0.08 m
    ((2.0, 3.15, math.pi / 2), False),  # turned north and crawled 0.15 m that way
])
def test_a_robot_is_still_when_it_made_no_progress_along_its_heading(end, still):
    """The rule a held robot's lethal cell waits for: over the meter's ``blocked_after_s`` (1 s)
    the robot moved less than its ``min_progress_m`` (0.05 m) along its heading now; the pose a
    second ago is (2, 3), and entries older than that are not looked at."""
    from vegplan.mission.loop import Mission
    from vegplan.mission.recovery import Stall
    from vegplan.sim.base import Proprioception
    from vegplan.types import Pose

    with Mission(MissionConfig(_crawl(0.85), simulator="kinematic", seed=0, learner="explore")) as m:
        m.reset()
        m.recovery.stall.entries.clear()
        m.recovery.stall.entries.extend([Stall(8.5, 0.0, 0.0, 1.0, 0.0, 0.0), Stall(9.0, 2.0, 3.0, 1.0, 0.0, 0.0),
                                         Stall(9.5, 2.0, 3.0, 1.0, 0.0, 0.0)])
        x, y, yaw = end
        obs = Proprioception(10.0, Pose(x, y, yaw), 1.0, 0.0, 0.0, 0.0)
        assert m._still(obs) is still
