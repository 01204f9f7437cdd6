"""One contact query per control step: the simulators' own sensing is what the mission's meter
reads (``Proprioception.overlaps``), and it is what an independent FCL/shapely sensor gives."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Polygon

from vegplan.generate import generate_scenario
from vegplan.geometry.collision import CollisionWorld
from vegplan.geometry.footprint import HUSKY
from vegplan.mission.loop import MissionConfig, run_mission
from vegplan.sim.base import Command, Proprioception, SimWorld
from vegplan.scenario import load_scenario
from vegplan.sim.kinematic import KinematicSimulator

REFERENCE = json.loads((Path(__file__).parent / "mission_reference.json").read_text())


def _scenario(name: str):
    if name.startswith("generate:"):
        _, seed, size, density, belts = name.split(":")
        w, h = (float(v) for v in size.split("x"))
        return generate_scenario(int(seed), size_m=(w, h), density=float(density), belts=int(belts))
    return load_scenario(name)


def _reference_overlaps(polygons: list[Polygon], world: CollisionWorld, x: float, y: float, yaw: float) -> dict:
    """Overlap areas from FCL's candidates and shapely's intersection, computed afresh."""
    fp = Polygon(HUSKY.corners(x, y, yaw))
    out = {}
    for i in world.overlapping(x, y, yaw):
        a = fp.intersection(polygons[i]).area
        if a > 0.0:
            out[i] = a
    return out


@pytest.mark.parametrize("case", REFERENCE, ids=lambda c: f"{c['scenario']}-{c['seed']}-{c['learner']}")
def test_missions_are_those_recorded_before_the_simulator_sensed_for_the_mission(case):
    """Recorded when the mission still queried an FCL sensor of its own at every pose, and found
    the same, bit for bit, after the simulators sensed for the mission (merge 925d7c6); re-recorded
    once since, when D* Lite's lazy first search took another of two equal-cost paths in one of them
    (generate:1, paper: 63.25 -> 62.95 s). The same seed gives the same mission, measurement for
    measurement."""
    sc = _scenario(case["scenario"])
    kw = {"time_limit_s": 300.0} if case["scenario"].startswith("generate:") else {}
    # recorded when explore tried every type optimistically (explore_above 0, its default then),
    # before it planned overlapped instances at their expected cost given the sample (instance_bounds),
    # weighed a value of information (voi) and judged overlapped samples again (reattribute)
    opts = ({"explore_above": 0.0, "instance_bounds": False, "voi": 0.0, "reattribute": False}
            if case["learner"] == "explore" else {})
    r = run_mission(MissionConfig(sc, simulator="kinematic", seed=case["seed"], learner=case["learner"],
                                  learner_options=opts, **kw))
    assert (r.end.value, r.replans) == (case["end"], case["replans"])
    assert r.time_driven_s == pytest.approx(case["time_driven_s"], abs=1e-9)
    assert r.distance_m == pytest.approx(case["distance_m"], abs=1e-9)
    assert len(r.measurements) == len(case["measurements"])
    for m, want in zip(r.measurements, case["measurements"]):
        for k, v in want.items():
            assert m[k] == pytest.approx(v, abs=1e-9), k
    assert len(r.bounds) == len(case["bounds"])
    for b, want in zip(r.bounds, case["bounds"]):
        assert list(b["obstacles"]) == list(want["obstacles"])
        for k in ("t_s", "bound_slowdown", "std", "samples"):
            assert b[k] == pytest.approx(want[k], abs=1e-9), k
    assert hashlib.sha256(np.round(r.trajectory, 6).tobytes()).hexdigest() == case["trajectory_sha256"]


def test_kinematic_overlaps_match_fcl_and_shapely_along_a_drive():
    """Every step's ``overlaps`` against FCL candidates and shapely areas at the step's pose."""
    sc = generate_scenario(4, size_m=(60.0, 40.0), density=9.0, belts=3)
    world = SimWorld.draw(sc, np.random.default_rng(1))
    polys = [o.polygon for o in sc.obstacles]
    cw = CollisionWorld(polys)
    sim = KinematicSimulator(odometry_noise_mps=0.0)
    obs = sim.reset(world, sc.start, seed=0)
    rng = np.random.default_rng(2)
    touched = 0
    for k in range(600):
        assert obs.overlaps is not None
        want = _reference_overlaps(polys, cw, obs.pose.x, obs.pose.y, obs.pose.yaw)
        assert sorted(obs.overlaps) == sorted(want)
        for i, a in want.items():
            assert obs.overlaps[i] == pytest.approx(a, rel=1e-9, abs=1e-12)
        touched += bool(want)
        obs = sim.step(Command(1.0, float(rng.uniform(-1.0, 1.0))), 0.05)
    assert touched > 50  # the drive crossed vegetation


def test_sensor_overlaps_match_fcl_and_shapely_on_random_poses():
    from vegplan.geometry.contact import shared_sensor

    sc = generate_scenario(5, size_m=(50.0, 50.0), density=9.0, belts=3)
    polys = [o.polygon for o in sc.obstacles]
    cw = CollisionWorld(polys)
    sensor = shared_sensor([o.vertices for o in sc.obstacles])
    rng = np.random.default_rng(3)
    hits = 0
    for _ in range(3000):
        x, y, yaw = rng.uniform(0, 50), rng.uniform(0, 50), rng.uniform(-4, 4)
        got = sensor.overlaps((x, y, yaw))
        want = _reference_overlaps(polys, cw, x, y, yaw)
        assert sorted(got) == sorted(want) and list(got) == sorted(got)
        for i, a in want.items():
            assert got[i] == pytest.approx(a, rel=1e-9, abs=1e-12)
        hits += bool(want)
    assert hits > 500


def test_the_loop_queries_its_own_sensor_only_for_a_simulator_that_does_not_sense():
    """A third-party simulator without ``overlaps`` still measures: the loop falls back on FCL."""

    class Blind(KinematicSimulator):
        name = "blind"

        def reset(self, world, start, *, seed=None):
            o = super().reset(world, start, seed=seed)
            return Proprioception(o.t_s, o.pose, o.commanded_mps, o.achieved_mps, o.wheel_mps, o.commanded_radps)

        def step(self, command, dt_s):
            o = super().step(command, dt_s)
            return Proprioception(o.t_s, o.pose, o.commanded_mps, o.achieved_mps, o.wheel_mps, o.commanded_radps)

    import vegplan.mission.loop as loop

    want = run_mission(MissionConfig("field", simulator="kinematic", seed=0, learner="paper"))
    orig = loop.make_simulator
    loop.make_simulator = lambda name, **kw: Blind(**kw) if name == "blind" else orig(name, **kw)
    try:
        got = run_mission(MissionConfig("field", simulator="blind", seed=0, learner="paper"))
    finally:
        loop.make_simulator = orig
    assert len(got.measurements) == len(want.measurements) > 0
    for a, b in zip(got.measurements, want.measurements):
        assert (a["obstacle"], a["t_s"], a["measured_slowdown"]) == (b["obstacle"], b["t_s"], b["measured_slowdown"])
    assert got.time_driven_s == want.time_driven_s


def test_pybullet_overlaps_are_those_at_the_step_end_pose():
    """PyBullet checks contact at ``contact_hz`` for its drag; a step's ``overlaps`` is still the
    footprint's at the pose it reports, whatever the check's phase."""
    pytest.importorskip("pybullet")
    from vegplan.sim.bullet import BulletSimulator

    sc = load_scenario("field")
    world = SimWorld.draw(sc, np.random.default_rng(0))
    polys = [o.polygon for o in sc.obstacles]
    cw = CollisionWorld(polys)
    sim = BulletSimulator(odometry_noise_mps=0.0, contact_hz=50.0)  # not a divisor of the 12 substeps
    try:
        obs = sim.reset(world, sc.start, seed=0)
        touched = 0
        for k in range(200):
            want = _reference_overlaps(polys, cw, obs.pose.x, obs.pose.y, obs.pose.yaw)
            assert obs.overlaps is not None and sorted(obs.overlaps) == sorted(want)
            for i, a in want.items():
                assert obs.overlaps[i] == pytest.approx(a, rel=1e-9, abs=1e-12)
            touched += bool(want)
            obs = sim.step(Command(1.0, 0.3 * math.sin(0.05 * k)), 0.05)
    finally:
        sim.close()
    assert touched > 10


def test_one_contact_world_per_scenario_in_a_process():
    """Simulators of the same scenario, even unpickled afresh (a bench worker's runs), share the
    sensor a bench worker's warm-up built; its forked runs inherit it."""
    import pickle

    from vegplan.bench.request import RunKey
    from vegplan.bench.run import RunTask, _warm
    from vegplan.geometry import contact

    sc = generate_scenario(6, size_m=(30.0, 30.0), density=9.0, belts=2)
    contact._shared.clear()
    _warm(RunTask(RunKey(sc.name, "dstar_lite", "dstar_lite", "{}", "mission", 0, 0, "learning", "kinematic"), sc))
    assert len(contact._shared) == 1
    (built,) = contact._shared.values()
    sims = []
    for copy in (sc, pickle.loads(pickle.dumps(sc))):
        sim = KinematicSimulator()
        sim.reset(SimWorld.draw(copy, np.random.default_rng(0)), copy.start, seed=0)
        sims.append(sim)
    assert sims[0]._sensor is built and sims[1]._sensor is built
