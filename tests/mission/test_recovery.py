"""Held-robot recovery on hand-made stall histories: when it backs off, how long, how often per
place, and which solids it grows."""

import dataclasses

import numpy as np
import pytest

from vegplan import costmap_for, load_scenario
from vegplan.geometry import HUSKY
from vegplan.mission.recovery import (BACK_OFF_MPS, BACK_OFF_PLACE_M, MAX_BACK_OFFS, STALL_S, HeldRecovery, Recovery,
                                      StallHistory, solids_to_grow)
from vegplan.sim.base import Command
from vegplan.scenario import Obstacle
from vegplan.types import Pose

DT = 0.05
AHEAD = Command(1.0, 0.0)
TURN = Command(0.0, -0.8)


def _history(n, command, pose=lambda k: Pose(1.0, 2.0, 0.3)):
    h = StallHistory()
    for k in range(n):
        h.add(k * DT, pose(k), command)
    return h


def test_pushed_on_without_moving_for_the_stall_time_is_held():
    n = int(round(STALL_S / DT)) + 1  # entries from t = 0 to t = 1.5 s
    h = _history(n, AHEAD)
    t = (n - 1) * DT
    assert h.held(t, Pose(1.0, 2.0, 0.3))
    assert h.held(t, Pose(1.0 + 0.2 * STALL_S * 1.0 - 0.01, 2.0, 0.3))  # crawled less than a fifth
    assert not h.held(t, Pose(1.0 + 0.2 * STALL_S * 1.0 + 0.01, 2.0, 0.3))  # more: it moves
    assert not _history(n - 1, AHEAD).held(t - DT, Pose(1.0, 2.0, 0.3))  # not for long enough yet
    slow = _history(n, Command(0.05, 0.0))
    assert not slow.held(t, Pose(1.0, 2.0, 0.3))  # hardly commanded on: not pushing
    assert not StallHistory().held(0.0, Pose(0.0, 0.0, 0.0))


def test_the_history_keeps_the_last_stall_time_only():
    h = _history(100, AHEAD)
    assert h.entries[0].t_s == pytest.approx(99 * DT - STALL_S, abs=DT)
    assert len(h.entries) == int(round(STALL_S / DT)) + 1
    h.clear()
    assert not h.entries


def test_told_to_turn_on_the_spot_and_not_turning_is_held():
    n = int(round(STALL_S / DT)) + 1
    t = (n - 1) * DT
    h = _history(n, TURN)
    assert h.held(t, Pose(1.0, 2.0, 0.31))
    assert not h.held(t, Pose(1.0, 2.0, 0.3 - 0.8 * 1.5 * 0.5))  # it turns, slowly
    assert not h.held(t, Pose(1.2, 2.0, 0.3))  # it moved


def _held_recovery(ticks, *, evidence=lambda k: False, lethal=lambda k: True, pose=lambda k: Pose(1.0, 2.0, 0.3)):
    """Drive a recovery through ``ticks`` ticks of a robot pushing on in place; its decisions
    and the commands it gave."""
    r = HeldRecovery(DT)
    out = []
    for k in range(ticks):
        cmd = r.command()
        given = cmd if cmd is not None else AHEAD
        out.append((r.observe(k * DT, pose(k), given, evidence=evidence(k), touching_lethal=lambda: lethal(k)), cmd))
    return r, out


def test_held_it_backs_off_for_a_second_and_then_asks_for_a_replan():
    r, out = _held_recovery(60)
    first = [k for k, (d, _) in enumerate(out) if d is Recovery.BACK_OFF]
    assert first and first[0] == int(round(STALL_S / DT))  # as soon as the history spans the stall time
    k0 = first[0]
    backs = [k for k, (_, c) in enumerate(out) if c is not None]
    assert backs[0] == k0 + 1 and all(out[k][1] == Command(-BACK_OFF_MPS, 0.0) for k in backs)
    assert len(backs) in (20, 21) and backs == list(range(k0 + 1, k0 + 1 + len(backs)))  # 1 s of 0.05 s ticks
    done = [k for k, (d, _) in enumerate(out) if d is Recovery.BACKED_OFF]
    assert done == [backs[-1]]  # the tick its last reversing command ended: replan from there
    assert r.back_offs.count == 1 and not r.backing


def test_no_back_off_with_evidence_in_the_tick_or_without_a_lethal_obstacle_touched():
    asked = []

    def lethal(k):
        asked.append(k)
        return True

    _, out = _held_recovery(40, evidence=lambda k: True, lethal=lethal)
    assert all(d is Recovery.NONE for d, _ in out) and not asked  # the costmap is not even asked
    _, out = _held_recovery(40, lethal=lambda k: False)
    assert all(d is Recovery.NONE for d, _ in out)


def test_back_offs_in_one_place_are_limited_and_start_again_elsewhere():
    r, out = _held_recovery(600)
    assert sum(d is Recovery.BACK_OFF for d, _ in out) == MAX_BACK_OFFS
    # held again further on than the place's size: it may back off again
    far = Pose(1.0 + BACK_OFF_PLACE_M + 0.5, 2.0, 0.3)
    assert r.back_offs.may(far.x, far.y) and not r.back_offs.may(1.0, 2.0)


def test_the_solids_grown_are_the_lethal_ones_near_not_grown_yet_and_not_over_the_goal():
    s = load_scenario("field")
    gx, gy = s.goal.xy
    def sq(i, x, y, h):
        return Obstacle(i, "tree", ((x - h, y - h), (x + h, y - h), (x + h, y + h), (x - h, y + h)))

    s = dataclasses.replace(s, obstacles=(sq("a", 10.0, 10.0, 0.1), sq("b", 10.6, 10.0, 0.1),
                                          sq("c", 14.0, 10.0, 0.1), sq("g", gx + 0.55, gy, 0.1)))
    cm = costmap_for(s, np.array([254.0, 254.0, 254.0, 254.0]))
    reach = HUSKY.circumradius
    assert solids_to_grow(cm, Pose(10.3, 10.0, 0.0), reach, s.goal.xy) == [0, 1]
    assert solids_to_grow(cm, Pose(10.3, 10.0, 0.0), reach, s.goal.xy, grown={0}) == [1]
    assert solids_to_grow(cm, Pose(gx, gy - 0.6, 0.0), reach, s.goal.xy) == []  # grown, it would cover the goal
    cm2 = costmap_for(s, np.array([254.0, 100.0, 254.0, 254.0]))
    assert solids_to_grow(cm2, Pose(10.3, 10.0, 0.0), reach, s.goal.xy) == [0]  # only what is planned lethal
    r = HeldRecovery(DT)
    assert r.to_grow(cm, Pose(10.3, 10.0, 0.0), reach, s.goal.xy) == [0, 1] and r.grown == {0, 1}
    assert r.to_grow(cm, Pose(10.3, 10.0, 0.0), reach, s.goal.xy) == []
