"""The PyBullet Husky: drag calibration, a zone measured through follower and meter, a solid that
blocks, determinism, silence on fd 1, clean-up."""

import gc
import math

import numpy as np
import pytest
from shapely.geometry import box

pytest.importorskip("vegplan.sim.bullet")  # imports pybullet quietly

import vegplan  # noqa: E402
from vegplan.mission.follow import PurePursuit  # noqa: E402
from vegplan.geometry import HUSKY, ContactSensor  # noqa: E402
from vegplan.mission.proprioception import SlowdownMeter  # noqa: E402
from vegplan.sim.bullet import BulletSimulator, calibrate_drag  # noqa: E402
from vegplan.sim.base import Command, Simulator  # noqa: E402
from vegplan.types import Pose  # noqa: E402

from .conftest import world  # noqa: E402

DT = 0.05


@pytest.fixture(scope="module")
def sim():
    s = BulletSimulator(odometry_noise_mps=0.0)
    yield s
    s.close()


def drive(sim, w, path, meter=None, t_max=20.0, start=Pose(0.0, 0.0, 0.0), seed=0):
    obs = sim.reset(w, start, seed=seed)
    sensor = ContactSensor([o.polygon for o in w.scenario.obstacles])
    f = PurePursuit()
    f.set_path(np.asarray(path, dtype=float))
    out, got = [obs], []
    while obs.t_s < t_max and not f.done:
        obs = sim.step(f.command(obs.pose), DT)
        out.append(obs)
        if meter is not None:
            m = meter.feed(obs, sensor.overlaps(obs.pose))
            if m is not None:
                got.append(m)
    return out, got, f


def test_registered_and_a_simulator():
    s = vegplan.make_simulator("pybullet", odometry_noise_mps=0.0)
    try:
        assert isinstance(s, BulletSimulator) and isinstance(s, Simulator) and s.name == "pybullet"
    finally:
        s.close()


@pytest.mark.parametrize("s", [0.05, 0.3, 0.6, 0.9])
def test_drag_calibration_gives_the_true_slowdown_within_5_percent(sim, s):
    grid, f_eff = calibrate_drag()
    assert len(grid) == len(f_eff) and all(300.0 < f < 800.0 for f in f_eff)
    w = world([("grass", box(-5.0, -5.0, 60.0, 5.0))], [s])
    sim.reset(w, Pose(0.0, 0.0, 0.0), seed=0)
    obs = [sim.step(Command(1.0, 0.0), DT) for _ in range(80)]
    steady = [o for o in obs if o.t_s > 1.0]
    ratio = np.mean([o.achieved_mps for o in steady]) / 1.0
    assert ratio == pytest.approx(1.0 - s, rel=0.05)
    # the wheels keep turning near the command: the difference is slip
    assert np.mean([o.wheel_mps for o in steady]) > 0.9
    assert all(o.commanded_mps == 1.0 for o in steady)


@pytest.mark.parametrize("heading_deg", [30.0, 45.0])
def test_the_zone_slowdown_does_not_depend_on_the_heading(sim, heading_deg):
    """Bullet's pyramid friction (cone off) gives up to 1.4x the traction at 45 degrees to the
    world axes: the drag would then slow the robot less on diagonals."""
    s = 0.5
    w = world([("grass", box(-30.0, -30.0, 30.0, 30.0))], [s])
    sim.reset(w, Pose(0.0, 0.0, math.radians(heading_deg)), seed=0)
    obs = [sim.step(Command(1.0, 0.0), DT) for _ in range(80)]
    assert np.mean([o.achieved_mps for o in obs if o.t_s > 1.0]) == pytest.approx(1.0 - s, rel=0.05)
    assert obs[-1].pose.yaw == pytest.approx(math.radians(heading_deg), abs=0.05)


def test_open_ground_speed_is_the_command(sim):
    w = world([])
    sim.reset(w, Pose(0.0, 0.0, 0.0), seed=0)
    obs = [sim.step(Command(0.7, 0.0), DT) for _ in range(60)]
    assert np.mean([o.achieved_mps for o in obs[20:]]) == pytest.approx(0.7, rel=0.03)
    assert obs[-1].pose.x == pytest.approx(sum(o.achieved_mps for o in obs) * DT, rel=0.03)
    assert obs[-1].t_s == pytest.approx(60 * DT)


def test_a_zone_contact_is_measured_within_10_percent(sim):
    s_true = 0.4
    w = world([("grass", box(3.0, -3.0, 13.0, 3.0))], [s_true])
    meter = SlowdownMeter()
    out, got, _ = drive(sim, w, [[0.0, 0.0], [20.0, 0.0]], meter)
    assert len(got) == 1
    m = got[0]
    assert m.obstacle == 0 and not m.blocked
    assert m.slowdown == pytest.approx(s_true, rel=0.10)
    assert m.samples >= 20
    # measured while inside the zone, after the entry transient
    assert all(3.0 - HUSKY.length / 2 < o.pose.x for o in out if m.t0_s <= o.t_s <= m.t1_s)


def test_a_solid_blocks_the_robot_and_is_measured_as_blocked(sim):
    w = world([("tree", box(5.0, -3.0, 5.5, 3.0))])
    meter = SlowdownMeter()
    out, got, f = drive(sim, w, [[0.0, 0.0], [20.0, 0.0]], meter, t_max=12.0)
    assert not f.done
    # it never got through: its footprint's front is at most a little into the wall
    assert max(o.pose.x for o in out) + HUSKY.length / 2 < 5.0 + 0.05
    assert [(m.obstacle, m.slowdown, m.blocked) for m in got] == [(0, 1.0, True)]
    assert got[0].cost == 254.0
    # pushing against it, the wheels slip
    pushing = [o for o in out if o.t_s > got[0].t0_s]
    assert np.mean([o.wheel_mps for o in pushing]) > 0.3 > abs(np.mean([o.achieved_mps for o in pushing]))


def test_same_seed_same_trajectory_and_noise_is_seeded():
    w = world([("grass", box(3.0, -3.0, 13.0, 3.0)), ("tree", box(8.0, 1.5, 8.5, 2.0))], [0.3, 1.0])

    def run(seed):
        s = BulletSimulator(odometry_noise_mps=0.05)
        try:
            obs = s.reset(w, Pose(0.0, 0.0, 0.0), seed=seed)
            f = PurePursuit()
            f.set_path(np.array([[0.0, 0.0], [6.0, 0.0], [10.0, 3.0]]))
            out = [obs]
            for _ in range(120):
                obs = s.step(f.command(obs.pose), DT)
                out.append(obs)
            return out
        finally:
            s.close()
    a, b, c = run(3), run(3), run(4)
    assert a == b
    assert [o.achieved_mps for o in a] != [o.achieved_mps for o in c]
    assert [o.pose for o in a] == [o.pose for o in c]  # noise on odometry only, physics unchanged
    assert a[-1].pose.x > 4.0  # it did drive into the zone


def test_nothing_is_printed_on_fd_1(capfd):
    import pybullet as pb

    # the check can fail: PyBullet does print from C when not silenced
    cid = pb.connect(pb.DIRECT)
    import pybullet_data

    pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=cid)
    pb.loadURDF("husky/husky.urdf", physicsClientId=cid)
    pb.disconnect(cid)
    loud = capfd.readouterr()
    assert loud.out + loud.err != ""
    s = BulletSimulator()
    s.reset(world([("grass", box(3.0, -3.0, 13.0, 3.0)), ("tree", box(15.0, -1.0, 16.0, 1.0))], [0.2, 1.0]),
            Pose(0.0, 0.0, 0.0), seed=0)
    for _ in range(20):
        s.step(Command(1.0, 0.2), DT)
    s.close()
    quiet = capfd.readouterr()
    assert quiet.out == ""


def test_close_and_garbage_collection_disconnect():
    import pybullet as pb

    s = BulletSimulator()
    s.reset(world([]), Pose(0.0, 0.0, 0.0), seed=0)
    cid = s._cid
    assert pb.isConnected(physicsClientId=cid)
    s.close()
    assert not pb.isConnected(physicsClientId=cid)
    with pytest.raises(RuntimeError):
        s.step(Command(1.0), DT)
    s.close()  # twice is fine
    s2 = BulletSimulator()
    s2.reset(world([]), Pose(0.0, 0.0, 0.0), seed=0)
    cid2 = s2._cid
    del s2
    gc.collect()
    assert not pb.isConnected(physicsClientId=cid2)


def test_steps_carry_the_substep_remainder(sim):
    sim.reset(world([]), Pose(0.0, 0.0, 0.0), seed=0)
    for _ in range(30):
        obs = sim.step(Command(0.5, 0.0), 0.01)  # 2.4 substeps each
    assert obs.t_s == pytest.approx(0.3)
    assert sim._t_phys == pytest.approx(0.3, abs=0.5 / 240)
    with pytest.raises(ValueError):
        sim.step(Command(0.5), -1.0)
    assert math.isfinite(obs.achieved_mps)


def test_a_whole_process_prints_nothing_on_stdout():
    """Buffered C output would surface at exit, after any in-process capture: run a process."""
    import subprocess
    import sys

    code = ("from shapely.geometry import box\n"
            "import numpy as np\n"
            "from vegplan.scenario import Obstacle, Scenario\n"
            "from vegplan.sim.base import SimWorld, Command\n"
            "from vegplan.types import Pose\n"
            "import vegplan\n"
            "from tests.sim.conftest import world\n"
            "s = vegplan.make_simulator('pybullet')\n"
            "s.reset(world([('tree', box(5.0, -1.0, 6.0, 1.0))]), Pose(0.0, 0.0, 0.0), seed=0)\n"
            "[s.step(Command(1.0, 0.1), 0.05) for _ in range(10)]\n"
            "s.close()\n")
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, check=True)
    assert out.stdout == ""


# -- the ground and the solids at scale (issues 15 and 17) ------------------------------------------

def test_the_ground_reaches_a_map_far_from_the_origin():
    """pybullet_data's plane is 200 m x 200 m about the origin: beyond +-100 m the robot fell off.
    On a map at [150, 170] x [150, 160] it drives at the command, feels a zone as near, and is
    stopped by a solid where its footprint touches it."""
    far = (150.0, 150.0, 170.0, 160.0)
    s = BulletSimulator(odometry_noise_mps=0.0)
    try:
        s.reset(world([], bounds=far), Pose(152.0, 155.0, 0.0), seed=0)
        obs = [s.step(Command(0.7, 0.0), DT) for _ in range(100)]
        assert np.mean([o.achieved_mps for o in obs[20:]]) == pytest.approx(0.7, rel=0.03)
        assert obs[-1].pose.x == pytest.approx(152.0 + sum(o.achieved_mps for o in obs) * DT, rel=0.01)
        assert abs(obs[-1].pose.y - 155.0) < 0.05
        import pybullet as pb

        z = pb.getBasePositionAndOrientation(s._husky, physicsClientId=s._cid)[0][2]
        assert abs(z) < 0.05  # on its wheels (the base link sits at about z = 0), not falling

        w = world([("grass", box(155.0, 152.0, 162.0, 158.0)), ("tree", box(165.0, 152.0, 165.5, 158.0))],
                  [0.4, 1.0], bounds=far)
        meter = SlowdownMeter()
        out, got, f = drive(s, w, [[152.0, 155.0], [169.0, 155.0]], meter, t_max=30.0, start=Pose(152.0, 155.0, 0.0))
        assert not f.done
        assert [m.obstacle for m in got] == [0, 1]
        assert got[0].slowdown == pytest.approx(0.4, rel=0.10) and not got[0].blocked
        assert (got[1].slowdown, got[1].blocked) == (1.0, True)
        assert 165.0 - 0.05 < max(o.pose.x for o in out) + HUSKY.length / 2 < 165.0 + 0.05
    finally:
        s.close()


_BLOB = ((6.0, -0.8), (6.6, -0.3), (6.2, 0.0), (6.7, 0.4), (6.0, 0.9), (5.8, 0.0))  # not convex


@pytest.mark.parametrize("shape", ["wall", "blob"])
@pytest.mark.parametrize("yaw", [0.0, 0.3])
def test_solids_as_one_mesh_stop_the_robot_where_convex_bodies_do(shape, yaw):
    """The reference is today's world: a static convex body per convex part of each solid."""
    from shapely.geometry import Polygon

    poly = box(5.0, -3.0, 5.5, 3.0) if shape == "wall" else Polygon(_BLOB)
    w = world([("tree", poly)])
    end = {}
    for solids in ("convex", "mesh"):
        s = BulletSimulator(odometry_noise_mps=0.0, solids=solids)
        try:
            meter = SlowdownMeter()
            x0, y0 = 5.0 - 5.0 * math.cos(yaw), -5.0 * math.sin(yaw)  # heading at the solid
            out, got, _ = drive(s, w, [[x0, y0], [x0 + 20.0 * math.cos(yaw), y0 + 20.0 * math.sin(yaw)]], meter,
                                t_max=10.0, start=Pose(x0, y0, yaw))
            end[solids] = (out[-1].pose, [(m.obstacle, m.slowdown, m.blocked) for m in got])
        finally:
            s.close()
    (a, ma), (b, mb) = end["convex"], end["mesh"]
    assert ma == mb == [(0, 1.0, True)]
    assert math.hypot(a.x - b.x, a.y - b.y) < 0.005 and abs(a.yaw - b.yaw) < 0.005
    # and its footprint overlaps the solid by about the inset
    assert ContactSensor([poly]).overlaps(b)


@pytest.mark.parametrize("scenario", ["field", "resistance_zone", "boxed_in", "strips"])
def test_a_built_in_mission_on_meshes_is_the_mission_on_convex_bodies(scenario):
    """Same end, same obstacles measured, same blocked events. Not bit-identical: any change in
    Bullet's broad-phase pairs (even an invisible body whose bounding box covers the map, touching
    nothing) reorders the solver's contacts and moves a measurement by up to about 0.01 and
    the end pose by millimetres."""
    from vegplan.mission import MissionConfig, run_mission

    r = {solids: run_mission(MissionConfig(scenario, simulator="pybullet", seed=0, learner="paper",
                                           simulator_options={"solids": solids}))
         for solids in ("convex", "mesh")}
    a, b = r["convex"], r["mesh"]
    assert a.end == b.end
    assert [(m["id"], m["blocked"]) for m in a.measurements] == [(m["id"], m["blocked"]) for m in b.measurements]
    for ma, mb in zip(a.measurements, b.measurements):
        assert mb["measured_slowdown"] == pytest.approx(ma["measured_slowdown"], abs=0.015)
    assert np.hypot(*(a.trajectory[-1, 1:3] - b.trajectory[-1, 1:3])) < 0.03
    assert b.time_driven_s == pytest.approx(a.time_driven_s, abs=0.5)


def test_mesh_solids_are_a_few_bodies():
    from vegplan.generate import generate_scenario
    from vegplan.sim.base import SimWorld

    sc = generate_scenario(3, size_m=(120.0, 60.0), density=9.0, belts=3)
    w = SimWorld.draw(sc, np.random.default_rng(0))
    n_solid = int(np.sum(w.true_slowdowns >= 1.0))
    s = BulletSimulator(odometry_noise_mps=0.0)
    try:
        s.reset(w, sc.start, seed=0)
        assert n_solid > 20 and 1 <= s._solid_bodies <= 6  # 50 m tiles
        assert set(s.timings) == {"load_s", "solids_s"}
    finally:
        s.close()


def test_bad_solids_and_margin_are_refused():
    with pytest.raises(ValueError, match="solids"):
        BulletSimulator(solids="boxes")
    with pytest.raises(ValueError, match="ground_margin_m"):
        BulletSimulator(ground_margin_m=-1.0)


@pytest.mark.parametrize("omega", [0.0, 0.03, 0.06])
def test_a_gentle_turn_in_a_zone_keeps_the_zone_slowdown(sim, omega):
    """Turning uses tyre friction that the calibrated drag counted as traction: without the drag
    servo a 0.05 rad/s turn (which the meter still samples) read 0.027 too slow at s = 0.1."""
    s = 0.15
    w = world([("grass", box(-40.0, -40.0, 40.0, 40.0))], [s], bounds=(-40.0, -40.0, 40.0, 40.0))
    sim.reset(w, Pose(0.0, 0.0, 0.0), seed=0)
    obs = [sim.step(Command(1.0, omega), DT) for _ in range(100)]
    slow = 1.0 - np.mean([o.achieved_mps for o in obs if o.t_s > 2.0])
    assert slow == pytest.approx(s, abs=0.012)


def test_the_same_mission_whether_solids_are_one_mesh_or_a_body_per_part():
    """Bullet's overlapping pairs are sorted: without it, the Husky's box merely overlapping the
    mesh's (no contact anywhere) reordered the solver, and two of `field`'s grass measurements
    moved by 0.009 slowdown between the two worlds."""
    from vegplan.mission import MissionConfig, run_mission

    runs = [run_mission(MissionConfig("field", simulator="pybullet", learner="paper", seed=0,
                                      simulator_options={"solids": solids, "drag_servo_s": 0.0}))
            for solids in ("mesh", "convex")]
    a, b = ([(m["id"], m["measured_slowdown"], m["t_s"]) for m in r.measurements] for r in runs)
    assert len(a) == 3 and a == b
    assert runs[0].time_driven_s == runs[1].time_driven_s and runs[0].end == runs[1].end
