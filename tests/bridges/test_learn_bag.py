"""``vegplan learn``: bags written by rosbags' own writers (rosbag2 sqlite3 and mcap, rosbag1), not
by vegplan's recorder, learnt with the mission's core; and a recorded mission learnt back."""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")

sys.path.insert(0, str(Path(__file__).parent))
import bagdrives as bd

from vegplan.bridges.bag import learn_from_bags, read_bag
from vegplan.cli import main

LETHAL = 254.0


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("scenario") / "one_zone.toml"
    p.write_text(bd.SCENARIO)
    return p


def _bag(tmp_path: Path, name: str, drive: bd.Drive, storage: str = "mcap", **kw: object) -> Path:
    return bd.write_bag(tmp_path / (name + (".bag" if storage == "ros1" else "")), drive, storage=storage, **kw)


def _direct(scenario_file: Path, drive: bd.Drive) -> object:
    """The same drive fed to the mission's core by hand (constant command, odometry's stamps)."""
    from vegplan.mission.core import LearningCore
    from vegplan.sim.base import Proprioception
    from vegplan.learners import make_learner
    from vegplan.scenario import load_scenario
    from vegplan.types import Pose

    sc = load_scenario(scenario_file)
    _, draws, redraws, _ = np.random.SeedSequence(0).spawn(4)
    core = LearningCore(sc, make_learner("explore"), sc.prior_beliefs(), rng=np.random.default_rng(redraws),
                        start_rng=np.random.default_rng(draws))
    t0 = drive.odom_t[0]
    for t, x, y, yaw, v in zip(drive.odom_t, drive.x, drive.y, drive.yaw, drive.v):
        core.feed(Proprioception(float(t - t0), Pose(float(x), float(y), float(yaw)), 1.0, float(v), float(v), 0.0))
    return core


@pytest.mark.parametrize("storage", ["mcap", "sqlite3", "ros1"])
def test_a_drive_through_a_zone_learns_the_slowdown_set_by_hand(tmp_path, scenario_file, storage):
    drive = bd.straight_drive()
    r = learn_from_bags([_bag(tmp_path, "drive", drive, storage)], scenario_file)
    grass = [m for m in r.measurements if m.type == "grass"]
    assert grass and all(abs(m.slowdown - 0.4) < 1e-9 for m in grass)  # 1 - 0.6 / 1.0
    assert r.beliefs_before["grass"].mean == 20.0
    assert 20.0 < r.beliefs["grass"].mean <= 0.4 * LETHAL + 1e-9  # toward 101.6
    core = _direct(scenario_file, drive)
    assert r.beliefs["grass"].mean == pytest.approx(core.beliefs["grass"].mean, abs=1e-9)
    assert r.beliefs["grass"].std == pytest.approx(core.beliefs["grass"].std, abs=1e-9)
    assert r.beliefs["rock"] == r.beliefs_before["rock"]
    # the footprint (0.99 m long) overlaps the 4 m zone over 4.99 m, driven at 0.6 m/s
    assert r.time_in_type_s["grass"] == pytest.approx((4.0 + 2 * bd.HALF_LENGTH) / 0.6, abs=0.1)
    assert r.bags[0].pose_source == "odom" and r.bags[0].stamps == "receive"  # plain Twist has no header


def test_a_single_mcap_file_reads_as_its_folder(tmp_path, scenario_file):
    folder = _bag(tmp_path, "drive", bd.straight_drive(), "mcap")
    (mcap,) = folder.glob("*.mcap")
    a = learn_from_bags([folder], scenario_file)
    b = learn_from_bags([mcap], scenario_file)
    assert a.beliefs["grass"] == b.beliefs["grass"] and len(a.measurements) == len(b.measurements) > 0


@pytest.mark.parametrize("odom_hz,cmd_hz", [(20.0, 50.0), (100.0, 10.0), (50.0, 20.0)])
def test_rates_of_real_bags(tmp_path, scenario_file, odom_hz, cmd_hz):
    r = learn_from_bags([_bag(tmp_path, "drive", bd.straight_drive(odom_hz, cmd_hz))], scenario_file)
    assert r.measurements and all(abs(m.slowdown - 0.4) < 1e-9 for m in r.measurements)
    assert len(r.bags[0]) == len(bd.straight_drive(odom_hz, cmd_hz).odom_t)


def test_twist_stamped_uses_the_header_stamps(tmp_path, scenario_file):
    drive = bd.straight_drive()
    r = learn_from_bags([_bag(tmp_path, "drive", drive, stamped=True)], scenario_file)
    assert r.bags[0].stamps == "header"
    assert r.measurements and all(abs(m.slowdown - 0.4) < 1e-9 for m in r.measurements)


def test_header_stamps_win_over_late_receive_times(tmp_path, scenario_file):
    """Receive times 0.3 s late and jittered by up to 40 ms (messages arrive out of step): the header
    stamps are used, and the drive reads as if received on time."""
    drive = bd.straight_drive()
    a = learn_from_bags([_bag(tmp_path, "a", drive, stamped=True)], scenario_file)
    late = _bag(tmp_path, "b", drive, stamped=True, late_s=0.3, jitter_s=0.04)
    b = learn_from_bags([late], scenario_file)
    assert b.bags[0].stamps == read_bag(late).stamps == "header"
    assert b.beliefs["grass"] == a.beliefs["grass"]
    assert np.array_equal(b.bags[0].t_s, a.bags[0].t_s)
    # without headers, the jittered receive times are all there is: still read, still measured
    c = learn_from_bags([_bag(tmp_path, "c", drive, late_s=0.3, jitter_s=0.04)], scenario_file)
    assert c.bags[0].stamps == "receive" and c.measurements


def test_unstamped_headers_fall_back_to_receive_times(tmp_path, scenario_file):
    p = _bag(tmp_path, "drive", bd.straight_drive(), stamped=True, header_stamps=False)
    r = learn_from_bags([p], scenario_file)
    assert r.bags[0].stamps == "receive" and r.measurements


@pytest.mark.parametrize("storage", ["sqlite3", "ros1"])
def test_the_pose_from_tf_map_to_odom(tmp_path, scenario_file, storage):
    """Odometry 10 m off, map -> odom puts it back: the same measurements as odometry in the map."""
    drive = bd.straight_drive()
    shifted = dataclasses.replace(drive, x=drive.x - 10.0, y=drive.y + 3.0)
    p = _bag(tmp_path, "drive", shifted, storage, map_to_odom=(10.0, -3.0, 0.0))
    r = learn_from_bags([p], scenario_file)
    assert r.bags[0].pose_source == "tf"
    assert r.beliefs["grass"] == learn_from_bags([_bag(tmp_path, "plain", drive)], scenario_file).beliefs["grass"]
    assert np.allclose(r.bags[0].x, drive.x)


def test_the_pose_from_fix_with_the_scenario_frame(tmp_path):
    """Odometry turned by 0.5 rad and 3 m off; 5 Hz fixes of the true track: the pose from /fix."""
    from vegplan.maps.gis import LocalFrame

    (tmp_path / "veg.json").write_text(bd.GEO_VEGETATION)
    sc = tmp_path / "geo.toml"
    sc.write_text(bd.GEO_SCENARIO)
    drive = bd.straight_drive()
    c, s = np.cos(0.5), np.sin(0.5)
    odom = dataclasses.replace(drive, x=c * drive.x - s * drive.y + 3.0, y=s * drive.x + c * drive.y,
                               yaw=drive.yaw + 0.5)
    ft = np.arange(drive.odom_t[0], drive.odom_t[-1], 0.2)
    fixes = (LocalFrame("local", (8.6012, 47.4120)), ft, np.interp(ft, drive.odom_t, drive.x),
             np.interp(ft, drive.odom_t, drive.y))
    p = _bag(tmp_path, "drive", odom, fixes=fixes)
    r = learn_from_bags([p], sc, pose="fix")
    b = r.bags[0]
    assert b.pose_source == "fix"
    assert np.allclose(b.yaw, 0.0, atol=1e-3) and np.allclose(b.y, 0.0, atol=0.01)
    assert np.allclose(b.x, np.interp(b.t_s, drive.odom_t - drive.odom_t[0], drive.x), atol=0.02)
    assert r.measurements and all(abs(m.slowdown - 0.4) < 1e-9 for m in r.measurements)
    plain = learn_from_bags([_bag(tmp_path, "plain", drive)], sc)
    assert r.beliefs["grass"].mean == pytest.approx(plain.beliefs["grass"].mean, abs=1.0)
    with pytest.raises(Exception, match="fewer than two"):
        learn_from_bags([_bag(tmp_path, "nofix", odom)], sc, pose="fix")


@pytest.mark.parametrize("storage", ["mcap", "ros1"])
def test_the_fast_readers_agree_with_rosbags_deserializer(tmp_path, storage):
    from vegplan.bridges import bag as B

    drive = bd.straight_drive(odom_hz=10.0)
    for stamped in (False, True):
        p = _bag(tmp_path, f"d{stamped}", drive, storage, stamped=stamped, map_to_odom=(1.0, 2.0, 0.3))
        reader = B._open(p)
        try:
            n = 0
            for conn, _, data in reader.messages():
                msg = reader.deserialize(data, conn.msgtype)
                ros1 = not reader.is2
                if conn.topic == "/odom":
                    assert B._fast_odom(data, ros1) == B._slow_odom(msg)
                elif conn.topic == "/cmd_vel":
                    assert B._fast_cmd(data, ros1, stamped) == B._slow_cmd(msg, stamped)
                else:
                    assert B._fast_tf(data, ros1) == B._slow_tf(msg)
                n += 1
            assert n > 100
        finally:
            reader.close()


def test_a_gap_ends_the_contact_and_is_not_bridged(tmp_path, scenario_file):
    drive = bd.straight_drive()
    keep = (drive.odom_t - drive.odom_t[0] < 6.0) | (drive.odom_t - drive.odom_t[0] > 8.0)  # 2 s lost in the zone
    gappy = dataclasses.replace(drive, odom_t=drive.odom_t[keep], x=drive.x[keep], y=drive.y[keep],
                                yaw=drive.yaw[keep], v=drive.v[keep])
    r = learn_from_bags([_bag(tmp_path, "drive", gappy)], scenario_file)
    assert r.bags[0].gaps == 1
    assert r.measurements and all(abs(m.slowdown - 0.4) < 1e-9 for m in r.measurements)
    # the time across the gap is not counted in the zone
    assert r.time_in_type_s["grass"] < (4.0 + 2 * bd.HALF_LENGTH) / 0.6 - 1.5


def test_stale_commands_count_as_zero_and_stops_reversing_turns_give_nothing(tmp_path, scenario_file):
    drive = bd.straight_drive()
    no_cmd = dataclasses.replace(drive, cmd_t=drive.cmd_t[:20], cmd_v=drive.cmd_v[:20], cmd_w=drive.cmd_w[:20])
    r = learn_from_bags([_bag(tmp_path, "stale", no_cmd)], scenario_file)
    assert r.touched and not r.measurements  # commands stop after 1 s: the robot's cmd_vel timeout
    back = dataclasses.replace(drive, cmd_v=-drive.cmd_v)
    assert not learn_from_bags([_bag(tmp_path, "back", back)], scenario_file).measurements
    spin = dataclasses.replace(drive, cmd_w=np.full(len(drive.cmd_t), 0.8))
    assert not learn_from_bags([_bag(tmp_path, "spin", spin)], scenario_file).measurements


def test_bags_are_one_campaign_in_time_order(tmp_path, scenario_file):
    first = bd.straight_drive(t0=1000.0)
    second = bd.straight_drive(t0=5000.0, y=1.0)
    p1, p2 = _bag(tmp_path, "first", first), _bag(tmp_path, "second", second)
    r = learn_from_bags([p2, p1], scenario_file)  # given out of order
    assert [Path(b.path).name for b in r.bags] == ["first", "second"]
    a = learn_from_bags([p1], scenario_file)
    assert r.beliefs["grass"].mean > a.beliefs["grass"].mean  # the second drive added to the first
    assert r.offsets_s == (0.0, 4000.0)


def test_cli_table_json_and_belief_file(tmp_path, scenario_file, capsys):
    p = _bag(tmp_path, "drive", bd.straight_drive())
    beliefs = tmp_path / "b.json"
    assert main(["learn", str(p), "--scenario", str(scenario_file), "--beliefs", str(beliefs)]) == 0
    out = capsys.readouterr().out
    assert "pose from the odometry (odom as the map frame)" in out and "receive times" in out
    assert "grass" in out and "N(20.0, 33.5)" in out
    saved = json.loads(beliefs.read_text())
    assert saved["types"]["grass"]["mean"] > 20.0
    # again, from the file written: the beliefs carry on
    assert main(["learn", str(p), "--scenario", str(scenario_file), "--beliefs", str(beliefs), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d["beliefs"]["grass"]) >= {"mean", "std", "n"} and d["beliefs"]["grass"]["n"] > 0
    assert d["beliefs"]["grass"]["before"]["mean"] == pytest.approx(saved["types"]["grass"]["mean"])


def test_cli_plot(tmp_path, scenario_file):
    p = _bag(tmp_path, "drive", bd.straight_drive())
    png = tmp_path / "learn.png"
    assert main(["learn", str(p), "--scenario", str(scenario_file), "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_wrong_topics_are_one_line_listing_what_the_bag_has(tmp_path, scenario_file, capsys):
    p = _bag(tmp_path, "drive", bd.straight_drive(), cmd_topic="/husky/cmd", odom_topic="/husky/odom",
             extra=[("/chatter", "std_msgs/msg/String")])
    beliefs = tmp_path / "b.json"
    assert main(["learn", str(p), "--scenario", str(scenario_file), "--beliefs", str(beliefs)]) == 2
    e = capsys.readouterr().err
    assert e.count("\n") == 1 and "/cmd_vel" in e
    assert "/husky/cmd (geometry_msgs/msg/Twist)" in e and "/husky/odom (nav_msgs/msg/Odometry)" in e
    assert "/chatter (std_msgs/msg/String)" in e
    assert not beliefs.exists()
    assert main(["learn", str(p), "--scenario", str(scenario_file), "--cmd-topic", "/husky/cmd",
                 "--odom-topic", "/husky/odom"]) == 0


def test_a_drive_off_the_vegetation_changes_nothing(tmp_path, scenario_file, capsys):
    p = _bag(tmp_path, "off", bd.straight_drive(y=-4.0))
    beliefs = tmp_path / "b.json"
    assert main(["learn", str(p), "--scenario", str(scenario_file), "--beliefs", str(beliefs)]) == 0
    out = capsys.readouterr().out
    assert "never touched" in out and not beliefs.exists()
    from vegplan.scenario import load_scenario

    load_scenario(scenario_file).prior_beliefs().save(beliefs)  # a file that is there is not touched either
    before, text = beliefs.stat().st_mtime_ns, beliefs.read_text()
    assert main(["learn", str(p), "--scenario", str(scenario_file), "--beliefs", str(beliefs), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["touched"] is False and d["beliefs_file"] is None
    assert beliefs.stat().st_mtime_ns == before and beliefs.read_text() == text


@pytest.mark.parametrize("content", [b"", b"not a bag at all\x00\x01" * 50])
def test_a_missing_or_corrupt_bag_is_one_line_naming_it(tmp_path, scenario_file, capsys, content):
    good = _bag(tmp_path, "good", bd.straight_drive())
    bad = tmp_path / "broken.mcap"
    bad.write_bytes(content)
    beliefs = tmp_path / "b.json"
    for path in (bad, tmp_path / "missing.bag"):
        assert main(["learn", str(good), str(path), "--scenario", str(scenario_file), "--beliefs", str(beliefs)]) == 2
        e = capsys.readouterr().err
        assert e.count("\n") == 1 and str(path) in e
    assert not beliefs.exists()


def test_a_ros1_bag_truncated_is_one_line(tmp_path, scenario_file, capsys):
    good = _bag(tmp_path, "good", bd.straight_drive(), "ros1")
    cut = tmp_path / "cut.bag"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    assert main(["learn", str(cut), "--scenario", str(scenario_file)]) == 2
    e = capsys.readouterr().err
    assert e.count("\n") == 1 and "cut.bag" in e


def test_a_recorded_mission_learnt_back_gives_the_mission_beliefs(tmp_path, capsys):
    """Round trip: ``vegplan run --record`` (kinematic) and ``vegplan learn`` agree within the
    meter's noise (the command's turn rate is not recorded, so they may differ slightly)."""
    rec, online, offline = tmp_path / "rec", tmp_path / "online.json", tmp_path / "offline.json"
    assert main(["run", "resistance_zone", "--sim", "kinematic", "--record", f"{rec}/", "--beliefs", str(online),
                 "--no-plot"]) == 0
    capsys.readouterr()
    assert main(["learn", str(rec), "--scenario", "resistance_zone", "--beliefs", str(offline), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["bags"][0]["pose"] == "tf" and d["bags"][0]["stamps"] == "header"
    a, b = json.loads(online.read_text())["types"], json.loads(offline.read_text())["types"]
    for t in a:
        assert b[t]["mean"] == pytest.approx(a[t]["mean"], abs=max(2.0, 0.1 * a[t]["std"])), t
        assert b[t]["std"] == pytest.approx(a[t]["std"], rel=0.1), t


def test_a_folder_that_is_not_a_bag_and_a_bag_given_twice_are_one_line_errors(tmp_path):
    """rosbags refuses a folder without metadata.yaml, or a file of another suffix, when its reader
    is made: a user error (exit 2), as a truncated bag is; a bag given twice would count twice."""
    import subprocess
    import sys

    (tmp_path / "empty").mkdir()
    (tmp_path / "notes.yaml").write_text("a: 1\n")
    for bag in ("empty", "notes.yaml"):
        out = subprocess.run([sys.executable, "-m", "vegplan", "learn", bag, "--scenario", "field"], cwd=tmp_path,
                             capture_output=True, text=True)
        assert out.returncode == 2, out.stderr
        assert out.stderr.count("\n") == 1 and bag in out.stderr and "Traceback" not in out.stderr, out.stderr
    from vegplan.bridges import BridgeError
    from vegplan.bridges.bag import _check_distinct

    folder = tmp_path / "rec"
    folder.mkdir()
    for pair in ([folder, folder], [folder, folder / "rec_0.mcap"], [folder / "x.mcap", folder]):
        with pytest.raises(BridgeError, match="the same bag"):
            _check_distinct(pair)
    _check_distinct([folder, tmp_path / "other"])
