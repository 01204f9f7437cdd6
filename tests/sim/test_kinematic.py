"""The kinematic simulator: limits, exact zone slowdowns, solids that block, determinism."""

import math
import sys

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

import vegplan
from vegplan.mission.follow import PurePursuit
from vegplan.geometry import HUSKY
from vegplan.mission.proprioception import SlowdownMeter
from vegplan.sim.kinematic import KinematicSimulator
from vegplan.sim.base import Command, Simulator
from vegplan.types import Pose

from .conftest import world

DT = 0.05


def test_registered_lazily_and_satisfies_the_protocol(zone_world):
    import vegplan.sim  # noqa: F401

    assert "pybullet" not in sys.modules or "vegplan.sim.bullet" in sys.modules
    sim = vegplan.make_simulator("kinematic", odometry_noise_mps=0.0)
    assert isinstance(sim, KinematicSimulator) and isinstance(sim, Simulator)
    assert sim.name == "kinematic"
    assert {"kinematic", "pybullet"} <= set(vegplan.get_registry().simulator_names())


def test_acceleration_and_speed_limits_on_open_ground(zone_world):
    sim = KinematicSimulator(odometry_noise_mps=0.0)
    obs = sim.reset(zone_world, Pose(-4.0, 0.0, 0.0), seed=0)
    assert obs.t_s == 0.0 and obs.achieved_mps == 0.0
    speeds = []
    for _ in range(10):
        obs = sim.step(Command(2.0, 0.0), DT)  # more than the Husky can do
        speeds.append(obs.wheel_mps)
    # 3 m/s^2 from rest: 0.15 m/s per 0.05 s step, capped at 1 m/s
    assert speeds[:6] == pytest.approx([0.15, 0.3, 0.45, 0.6, 0.75, 0.9])
    assert speeds[6:] == pytest.approx([1.0] * 4)
    assert obs.commanded_mps == 2.0
    assert obs.t_s == pytest.approx(10 * DT)
    # distance: the sum of the speeds times dt (ramping, then 1 m/s), straight along +x
    assert obs.pose.x == pytest.approx(-4.0 + DT * sum(speeds))
    assert obs.pose.y == pytest.approx(0.0) and obs.pose.yaw == pytest.approx(0.0)


def test_turn_rate_limit_and_arc():
    w = world([])
    sim = KinematicSimulator(odometry_noise_mps=0.0)
    sim.reset(w, Pose(0.0, 0.0, 0.0), seed=0)
    for _ in range(20):
        obs = sim.step(Command(0.0, 5.0), DT)
    # 6 rad/s^2 to 2 rad/s in 1/3 s: yaw = 2 * 1 - 0.5 * 2 * (1/3) ... integrated per step
    w_seq = np.minimum(6.0 * DT * np.arange(1, 21), 2.0)
    assert obs.pose.yaw == pytest.approx(math.remainder(DT * w_seq.sum(), 2 * math.pi), abs=1e-9)
    assert obs.pose.x == pytest.approx(0.0) and obs.pose.y == pytest.approx(0.0)


def test_zone_slowdown_is_exact(zone_world):
    sim = KinematicSimulator(odometry_noise_mps=0.0)
    obs = sim.reset(zone_world, Pose(-4.0, 0.0, 0.0), seed=0)
    inside = []
    outside = []
    while obs.pose.x < 16.0:
        obs = sim.step(Command(0.8, 0.0), DT)
        fp = Polygon(HUSKY.corners(obs.pose.x, obs.pose.y, obs.pose.yaw))
        if 4.0 < obs.pose.x < 12.0:
            inside.append(obs.achieved_mps)
        elif obs.pose.x < 2.0 and obs.t_s > 1.0 or obs.pose.x > 14.0:
            assert fp.disjoint(Polygon([(3, -3), (13, -3), (13, 3), (3, 3)]))
            outside.append(obs.achieved_mps)
        assert obs.wheel_mps == pytest.approx(0.8) or obs.t_s < 0.3
    assert inside == pytest.approx([0.8 * (1 - 0.3)] * len(inside), rel=1e-12)
    assert outside == pytest.approx([0.8] * len(outside), rel=1e-12)


def test_largest_slowdown_of_the_overlapped_obstacles_applies():
    w = world([("grass", Point(5.0, 0.0).buffer(2.0)), ("grass", Point(5.0, 0.5).buffer(2.0))], [0.2, 0.5])
    sim = KinematicSimulator(odometry_noise_mps=0.0)
    sim.reset(w, Pose(5.0, 0.0, 0.0), seed=0)
    for _ in range(10):
        obs = sim.step(Command(0.5, 0.0), DT)
    assert obs.achieved_mps == pytest.approx(0.5 * 0.5)


def test_odometry_noise_is_seeded_and_the_pose_exact(zone_world):
    def run(seed):
        sim = KinematicSimulator(odometry_noise_mps=0.05)
        sim.reset(zone_world, Pose(-4.0, 0.0, 0.0), seed=seed)
        return [sim.step(Command(1.0, 0.1), DT) for _ in range(200)]
    a, b, c = run(7), run(7), run(8)
    assert a == b
    assert [o.achieved_mps for o in a] != [o.achieved_mps for o in c]
    assert [o.pose for o in a] == [o.pose for o in c]  # noise is on odometry only
    clean = KinematicSimulator(odometry_noise_mps=0.0)
    clean.reset(zone_world, Pose(-4.0, 0.0, 0.0), seed=0)
    ref = np.array([clean.step(Command(1.0, 0.1), DT).achieved_mps for _ in range(200)])
    err = np.array([o.achieved_mps for o in a]) - ref
    assert abs(err.mean()) < 0.015 and 0.04 < err.std() < 0.06


def test_solid_blocks_in_contact_and_can_be_backed_out_of(wall_world):
    sim = KinematicSimulator(odometry_noise_mps=0.0)
    obs = sim.reset(wall_world, Pose(0.0, 0.0, 0.0), seed=0)
    for _ in range(200):
        obs = sim.step(Command(1.0, 0.0), DT)
    # stopped with its front edge (x + 0.495) just into the wall (x = 5), by at most the allowance
    front = obs.pose.x + HUSKY.length / 2
    assert 5.0 < front <= 5.0 + sim.solid_contact_m2 / HUSKY.width + 1e-9
    assert obs.achieved_mps == pytest.approx(0.0, abs=1e-9)
    assert obs.wheel_mps == pytest.approx(1.0)  # the wheels are commanded on: slip
    assert 0 in sim.contacts and sim.contacts[0] > 0
    # it can turn in place (pushed off the wall as needed) and back out
    for _ in range(40):
        obs = sim.step(Command(0.0, 1.0), DT)
    assert abs(obs.pose.yaw) > 1.0
    fp = Polygon(HUSKY.corners(obs.pose.x, obs.pose.y, obs.pose.yaw))
    assert fp.intersection(Polygon([(5, -3), (5.5, -3), (5.5, 3), (5, 3)])).area <= sim.solid_contact_m2 + 1e-9
    # then drive away (its heading now points away from the wall)
    x_turned = obs.pose.x
    for _ in range(40):
        obs = sim.step(Command(0.5, 0.0), DT)
    assert obs.pose.x < x_turned - 0.3 and obs.achieved_mps == pytest.approx(0.5)
    # or, blocked again, back straight out
    sim.reset(wall_world, Pose(0.0, 0.0, 0.0), seed=0)
    for _ in range(200):
        obs = sim.step(Command(1.0, 0.0), DT)
    x_blocked = obs.pose.x
    for _ in range(40):
        obs = sim.step(Command(-0.5, 0.0), DT)
    assert obs.pose.x < x_blocked - 0.5 and obs.achieved_mps == pytest.approx(-0.5)


def test_follower_reaches_the_goal_on_open_ground():
    w = world([])
    sim = vegplan.make_simulator("kinematic")
    obs = sim.reset(w, Pose(0.0, 0.0, 0.0), seed=3)
    f = PurePursuit()
    path = np.array([[0.0, 0.0], [5.0, 0.0], [10.0, 4.0], [15.0, -3.0], [20.0, 0.0]])
    f.set_path(path)
    for _ in range(2000):
        if f.done:
            break
        obs = sim.step(f.command(obs.pose), DT)
    assert f.done
    assert math.hypot(obs.pose.x - 20.0, obs.pose.y) <= f.goal_tolerance_m
    length = np.hypot(*np.diff(path, axis=0).T).sum()
    assert length < obs.t_s < 1.6 * length  # at most 1 m/s, not dawdling


def test_follower_and_meter_measure_a_zone_and_a_solid_exactly(zone_world, wall_world):
    from vegplan.geometry import ContactSensor

    for w, expect, blocked in ((zone_world, 0.3, False), (wall_world, 1.0, True)):
        sim = KinematicSimulator(odometry_noise_mps=0.0)
        obs = sim.reset(w, Pose(0.0, 0.0, 0.0), seed=0)
        sensor = ContactSensor([o.polygon for o in w.scenario.obstacles])
        f, meter = PurePursuit(), SlowdownMeter()
        f.set_path(np.array([[0.0, 0.0], [20.0, 0.0]]))
        got = []
        for _ in range(1000):
            obs = sim.step(f.command(obs.pose), DT)
            m = meter.feed(obs, sensor.overlaps(obs.pose))
            if m is not None:
                got.append(m)
                break
        assert len(got) == 1 and got[0].obstacle == 0 and got[0].blocked is blocked
        assert got[0].slowdown == pytest.approx(expect, abs=1e-9)


def test_bad_calls(zone_world):
    sim = KinematicSimulator()
    with pytest.raises(RuntimeError):
        sim.step(Command(1.0), DT)
    sim.reset(zone_world, Pose(0, 0, 0), seed=0)
    with pytest.raises(ValueError):
        sim.step(Command(1.0), 0.0)
    with pytest.raises(ValueError):
        KinematicSimulator(max_speed_mps=-1.0)
    sim.close()
    with pytest.raises(RuntimeError):
        sim.step(Command(1.0), DT)
