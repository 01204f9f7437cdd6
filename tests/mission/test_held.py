"""A robot whose box is held by solids that the planner's disk lets it pass: it backs off, the
solids are planned grown by the box's circumradius, and it goes round them."""

import dataclasses
import time
from collections import deque

import numpy as np
import shapely

import vegplan.mission.loop as loop
from vegplan.costmap import ScenarioCostmap
from vegplan.mission import recovery
from vegplan import costmap_for, load_scenario
from vegplan.generate import generate_scenario
from vegplan.geometry import HUSKY
from vegplan.registry import make_planner
from vegplan.scenario import Obstacle
from vegplan.types import Pose


def _box_walls(x0, y0, x1, y1, t):
    rect = lambda a, b, c, d: Obstacle(f"w{a}{b}", "tree", ((a, b), (c, b), (c, d), (a, d)))  # noqa: E731
    return (rect(x0, y0, x1, y0 + t), rect(x0, y1 - t, x1, y1), rect(x0, y0, x0 + t, y1), rect(x1 - t, y0, x1, y1))


def test_the_nearest_free_cell_is_not_one_in_a_pocket():
    """A robot on a lethal cell at the inner edge of a walled pocket: the free cell nearest to it
    lies inside the pocket, from where there is no path; the one returned is outside."""
    s = load_scenario("field")
    s = dataclasses.replace(s, obstacles=_box_walls(10.0, 8.0, 12.0, 10.0, 0.1))
    cm = costmap_for(s, np.full(len(s.obstacles), 254.0))
    x, y = 10.15, 9.0
    assert cm.field.is_lethal(*cm.field.world_to_cell(x, y))
    inner = (10.1 + s.footprint_radius, 9.0)  # about 0.3 m away, inside
    assert not cm.field.is_lethal(*cm.field.world_to_cell(*inner))
    got = cm.nearest_free(x, y, goal=s.goal.xy)
    assert got is not None and got[0] < 10.0 - s.footprint_radius + 0.1  # outside the pocket's west wall
    assert np.hypot(got[0] - x, got[1] - y) <= 1.5
    astar = make_planner("astar")
    assert astar.plan(cm.field, got, s.goal).ok
    assert not astar.plan(cm.field, inner, s.goal).ok
    # with every cell in reach in the pocket, the nearest of them is still given
    s2 = dataclasses.replace(s, obstacles=_box_walls(6.0, 4.0, 14.0, 14.0, 0.1))
    cm2 = costmap_for(s2, np.full(4, 254.0))
    got2 = cm2.nearest_free(6.15, 9.0, reach_m=0.5, goal=s2.goal.xy)
    assert got2 is not None and got2[0] > 6.1


def test_turn_held_is_a_turn_on_the_spot_that_does_not_turn():
    st = deque((0.05 * k, 1.0, 2.0, 0.0, 0.3, -0.8) for k in range(31))
    assert recovery.turn_held(st, Pose(1.0, 2.0, 0.31))
    assert not recovery.turn_held(st, Pose(1.0, 2.0, 0.3 - 0.8 * 1.5 * 0.5))  # turning, slowly
    assert not recovery.turn_held(st, Pose(1.2, 2.0, 0.3))  # moved
    assert not recovery.turn_held(deque((0.05 * k, 1.0, 2.0, 0.5, 0.3, -0.8) for k in range(31)), Pose(1.0, 2.0, 0.3))
    assert not recovery.turn_held(deque((0.05 * k, 1.0, 2.0, 0.0, 0.3, 0.0) for k in range(31)), Pose(1.0, 2.0, 0.3))


def _wedge(goal_y, start_y):
    """30 m x 20 m of a generated 400 m x 400 m field (0.1 m cells) where the planned path passes
    between two trunks 1.2 m apart: wide enough for the inscribed disk, not for the box to turn."""
    sc = generate_scenario(2, size_m=(400.0, 400.0), density=9.0, belts=3, resolution=0.1)
    bounds = (285.0, 190.0, 315.0, 210.0)
    crop = shapely.box(*bounds)
    obs = tuple(o for o in sc.obstacles if crop.contains(o.polygon))
    return dataclasses.replace(sc, bounds=bounds, obstacles=obs, start=Pose(287.0, start_y, 0.0),
                               goal=Pose(313.0, goal_y, 0.0))


def test_a_robot_wedged_between_two_trunks_backs_off_and_goes_round(monkeypatch):
    s = _wedge(200.0, 199.75)
    grown: list[tuple[list[int], float]] = []
    orig = ScenarioCostmap.grow

    def spy(self, indices, radius_m):
        grown.append((list(indices), radius_m))
        return orig(self, indices, radius_m)

    monkeypatch.setattr(ScenarioCostmap, "grow", spy)
    cfg = loop.MissionConfig(s, simulator="kinematic", seed=0, stuck_after_s=20.0, time_limit_s=200.0)
    reasons, end = [], None
    for ev in loop.iter_mission(cfg):
        if isinstance(ev, loop.Planned):
            reasons.append(ev.reason)
        elif isinstance(ev, loop.Ended):
            end = ev.report
    assert end is not None and end.end is loop.MissionEnd.GOAL, end.end
    assert "backed off" in reasons
    assert grown and all(r == HUSKY.circumradius for _, r in grown)
    trunks = {j for js, _ in grown for j in js}
    assert trunks and all(s.types[s.obstacles[j].type].solid for j in trunks)
    # the same mission without the growth was held there until it gave up (measured: stuck)
    monkeypatch.setattr(ScenarioCostmap, "grow", lambda self, i, r: orig(self, [], r))
    t0 = time.perf_counter()
    again = loop.run_mission(cfg)
    assert again.end is loop.MissionEnd.STUCK, (again.end, time.perf_counter() - t0)


def test_far_off_the_grid_there_is_no_nearest_free_cell():
    s = load_scenario("field")
    cm = costmap_for(s, np.zeros(len(s.obstacles)))
    assert cm.nearest_free(-5.0, 15.0) is None and cm.nearest_free(15.0, 1e4) is None
    assert cm.nearest_free(-1.0, 5.0) is not None  # within reach of the grid


def test_a_solid_next_to_the_goal_is_not_grown_over_it():
    s = load_scenario("field")
    gx, gy = s.goal.xy
    tree = Obstacle("t", "tree", ((gx + 0.45, gy - 0.1), (gx + 0.65, gy - 0.1), (gx + 0.65, gy + 0.1), (gx + 0.45, gy + 0.1)))
    far = Obstacle("u", "tree", ((gx - 3.0, gy - 0.1), (gx - 2.8, gy - 0.1), (gx - 2.8, gy + 0.1)))
    s = dataclasses.replace(s, obstacles=(tree, far))
    cm = costmap_for(s, np.full(2, 254.0))
    pose = Pose(gx + 0.3, gy - 0.9, 0.0)
    assert cm.lethal_near(pose.x, pose.y, 1.0) == [0]
    assert cm.lethal_near(pose.x, pose.y, 1.0, spare=(s.goal.xy, HUSKY.circumradius)) == []
    assert cm.lethal_near(gx - 2.5, gy, 1.0, spare=(s.goal.xy, HUSKY.circumradius)) == [1]
    cm.grow([0], HUSKY.circumradius)  # what sparing it avoids
    assert cm.field.is_lethal(*cm.field.world_to_cell(gx, gy))


def test_back_offs_are_counted_by_place():
    b = recovery.BackOffs()
    for k in range(recovery.MAX_BACK_OFFS):
        assert b.may(10.0 + 0.1 * k, 5.0)
        b.start(10.0 + 0.1 * k, 5.0)
    assert not b.may(10.5, 5.0) and not b.may(10.5 + recovery.BACK_OFF_PLACE_M - 0.1, 5.0)
    far = 10.4 + recovery.BACK_OFF_PLACE_M + 0.1  # held again, 5 m on: a new place
    assert b.may(far, 5.0)
    b.start(far, 5.0)
    assert b.count == 1 and b.may(far, 5.0)
