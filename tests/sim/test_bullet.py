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
from vegplan.mission.simulator import Command, Simulator  # noqa: E402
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
            "from vegplan.mission.simulator import SimWorld, Command\n"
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
