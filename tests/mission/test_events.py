"""A mission stepped by hand, its events folded into the report, and the timings the events carry."""

import numpy as np
import pytest

from vegplan.mission import (Bounded, Ended, Measured, Mission, MissionConfig, MissionEnd, Planned, Progress,
                             ReportBuilder, iter_mission, run_mission)


def kin(**kw):
    return MissionConfig("field", simulator="kinematic", **kw)


def _strip(d):
    d = dict(d, wall_s=None)
    d["planning"] = {k: v for k, v in d["planning"].items() if k == "expansions"}
    return d


def test_a_mission_stepped_by_hand_is_the_driven_one_and_its_events_fold_into_its_report():
    cfg = kin(seed=2)
    want = run_mission(cfg)
    ticks, events = 0, []
    with Mission(cfg) as m:
        again = ReportBuilder(m.scenario, cfg.planner, cfg.simulator, cfg.baseline, cfg.seed, cfg.learner)
        got = m.reset()
        assert isinstance(got[0], Planned) and got[0].reason == "start"
        events += got
        again.sample(m.obs)
        while not m.done:
            got = m.step()
            ticks += 1
            again.sample(m.obs)
            events += got
        with pytest.raises(RuntimeError, match="ended"):
            m.step()
        with pytest.raises(RuntimeError, match="once"):
            m.reset()
    assert isinstance(events[-1], Ended) and not any(isinstance(e, Ended) for e in events[:-1])
    report = events[-1].report
    assert report is m.report and m.end is MissionEnd.GOAL
    assert _strip(report.to_dict(trajectory=True)) == _strip(want.to_dict(trajectory=True))
    assert len(report.trajectory) == ticks + 1
    for ev in events:
        again.add(ev)
    rebuilt = again.build(report.end, beliefs=report.beliefs, belief_history=report.belief_history)
    assert _strip(rebuilt.to_dict(trajectory=True)) == _strip(report.to_dict(trajectory=True))
    assert rebuilt.plan_repaired == report.plan_repaired


def test_a_step_before_the_reset_is_refused():
    m = Mission(kin())
    try:
        with pytest.raises(RuntimeError, match="reset"):
            m.step()
    finally:
        m.close()
        m.close()  # twice: nothing


def test_the_events_carry_the_timings():
    evs = list(iter_mission(kin(seed=0)))
    end = evs[-1]
    assert isinstance(end, Ended) and end.timings is not None
    t = end.timings
    fused = [e.fuse_s for e in evs if isinstance(e, (Measured, Bounded))]
    assert fused and all(f > 0 for f in fused)
    assert t.fuse_s == pytest.approx(sum(fused))
    assert t.planning_s >= sum(e.result.time_s for e in evs if isinstance(e, Planned)) * 0.5
    for part in ("setup_s", "costmap_s", "planner_s", "sim_reset_s", "voi_s", "sim_step_s", "follower_s", "sense_s"):
        assert getattr(t, part) > 0.0, part
    assert t.setup_s > t.costmap_s and t.wall_s > t.setup_s + t.sim_step_s
    assert t.loop_s == pytest.approx(t.wall_s - t.setup_s) and end.report.wall_s == t.wall_s
    assert set(t.to_dict()) >= {"fuse_s", "loop_s", "wall_s"}
    # the progress events' distances are the report's
    prog = [e for e in evs if isinstance(e, Progress)]
    assert prog and all(a.distance_m <= b.distance_m for a, b in zip(prog, prog[1:]))
    assert prog[-1].distance_m <= end.report.distance_m


def test_a_baseline_that_does_not_learn_measures_and_keeps_its_beliefs():
    evs = list(iter_mission(kin(seed=1, baseline="prior-only")))
    ms = [e for e in evs if isinstance(e, Measured)]
    assert ms and all(e.belief_before == e.belief_after and e.changed_cells == 0 for e in ms)
    r = evs[-1].report
    assert r.learner == "" and all(len(h) == 1 for h in r.belief_history.values())
    assert [e.reason for e in evs if isinstance(e, Planned)] == ["start"]
    assert np.isfinite(r.time_driven_s)
