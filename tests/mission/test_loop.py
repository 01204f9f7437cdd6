"""The learning mission on the kinematic simulator: every planner, the baselines, beliefs carried
from one mission to the next, determinism, the command line."""

import json
import math

import numpy as np
import pytest

from vegplan import get_registry
from vegplan.mission.baselines import BASELINES, UnknownBaselineError
from vegplan.beliefs import BeliefDB, bayes_update
from vegplan.cli import main
from vegplan.costs import LETHAL
from vegplan.mission import Ended, Measured, MissionConfig, MissionEnd, Planned, iter_mission, run_mission

FAST_OPTIONS = {"ompl_rrtstar": {"iterations": 400, "seed": 1}}


def kin(scenario="field", **kw):
    return MissionConfig(scenario, simulator="kinematic", **kw)


@pytest.mark.parametrize("planner", get_registry().planner_names())
def test_every_planner_reaches_the_goal_of_field_learning(planner):
    r = run_mission(kin(planner=planner, planner_options=FAST_OPTIONS.get(planner, {})))
    assert r.reached and r.end is MissionEnd.GOAL
    goal = np.array([37.0, 15.0])
    assert np.hypot(*(r.trajectory[-1, 1:3] - goal)) <= 0.3
    assert r.measurements and r.replans >= 1
    # something was learned: each measured type has as many observations as instances measured (a
    # refinement replaces a measurement)
    for t in {m["type"] for m in r.measurements}:
        assert r.beliefs[t].observations == sum(m["type"] == t and not m.get("refined") for m in r.measurements)
    # distance is what the trajectory says, and the time is the simulated time
    assert math.isclose(r.distance_m, float(np.hypot(*np.diff(r.trajectory[:, 1:3], axis=0).T).sum()))
    assert math.isclose(r.time_driven_s, r.trajectory[-1, 0])


def test_measurements_fuse_as_the_paper_says_and_match_the_truth():
    r = run_mission(kin(learner="paper"))
    assert r.measurements
    for m in r.measurements:
        # the kinematic robot slows by exactly the largest true slowdown overlapped: the measured
        # one is at least the instance's own (overlaps take the max) up to odometry noise
        assert m["measured_slowdown"] >= m["true_slowdown"] - 0.03
        b0, b1 = m["belief_before"], m["belief_after"]
        want = bayes_update(b0["mean"], b0["std"], LETHAL * m["measured_slowdown"], LETHAL * m["std"])
        assert math.isclose(b1["mean"], want[0], rel_tol=1e-9) and math.isclose(b1["std"], want[1], rel_tol=1e-9)


def test_same_seed_same_mission_other_seed_other_world():
    a, b = run_mission(kin(seed=3)), run_mission(kin(seed=3))
    assert a.time_driven_s == b.time_driven_s and a.measurements == b.measurements
    np.testing.assert_array_equal(a.trajectory, b.trajectory)
    c = run_mission(kin(seed=4))
    assert c.measurements != a.measurements


def test_baselines_on_field():
    reports = {name: run_mission(kin(baseline=name, seed=1)) for name in BASELINES}
    # perception only: every obstacle lethal, and the belt of vegetation closes the way (Figure 2)
    ol = reports["obstacle-layer"]
    assert not ol.reached and ol.end is MissionEnd.NO_PATH and ol.time_driven_s == 0.0
    for name in ("learning", "prior-only", "oracle"):
        assert reports[name].reached, name
    # the oracle knows the truth: nobody is faster, up to the follower's discretisation
    oracle = reports["oracle"].time_driven_s
    assert reports["learning"].time_driven_s >= 0.97 * oracle
    assert reports["prior-only"].time_driven_s >= 0.97 * oracle
    # baselines that do not learn leave the beliefs as they were and never replan on a measurement
    for name in ("prior-only", "oracle"):
        r = reports[name]
        assert all(b.observations == 0 for b in r.beliefs.values()) and r.replans == 0


def test_wrong_priors_are_learned_away():
    """A bush believed nearly free, a grass believed nearly lethal: learning moves the measured
    types' beliefs towards the truth."""
    wrong = BeliefDB.from_json({"format": "vegplan-beliefs", "version": 1, "types": {
        "grass": {"mean": 200.0, "std": 30.0}, "bush": {"mean": 5.0, "std": 20.0}}})
    r = run_mission(kin(beliefs=wrong, seed=2))
    assert r.reached
    for t in {m["type"] for m in r.measurements} & {"grass", "bush"}:
        start = {"grass": 200.0, "bush": 5.0}[t]
        assert abs(r.beliefs[t].mean - r.true_costs[t]) < abs(start - r.true_costs[t])


def test_events_in_order():
    evs = list(iter_mission(kin()))
    assert isinstance(evs[0], Planned) and evs[0].reason == "start"
    assert isinstance(evs[-1], Ended) and sum(isinstance(e, Ended) for e in evs) == 1
    ts = [e.t_s for e in evs if not isinstance(e, Ended)]
    assert ts == sorted(ts)
    for i, e in enumerate(evs[:-1]):
        if isinstance(e, Measured) and e.changed_cells:
            assert isinstance(evs[i + 1], Planned) and evs[i + 1].reason == "measurement"


def test_time_limit_ends_the_mission():
    r = run_mission(kin(time_limit_s=5.0))
    assert not r.reached and r.end is MissionEnd.TIME_LIMIT and 5.0 <= r.time_driven_s < 5.2


def test_config_is_checked():
    with pytest.raises(UnknownBaselineError, match="did you mean 'oracle'"):
        MissionConfig(baseline="orcale")
    with pytest.raises(ValueError, match="control_dt_s"):
        MissionConfig(control_dt_s=0.0)
    with pytest.raises(ValueError, match="seed"):
        MissionConfig(seed=-1)


# -- the command line ----------------------------------------------------------------------------

def cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_run_json_and_picture(capsys, tmp_path):
    png = tmp_path / "m.png"
    code, out, err = cli(capsys, "run", "field", "--sim", "kinematic", "--json", "--plot", str(png))
    d = json.loads(out)
    assert code == 0 and d["reached"] and d["end"] == "goal"
    assert {"reached", "end", "time_driven_s", "distance_m", "replans", "measurements", "beliefs"} <= set(d)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert err == ""  # --json: no progress lines


def test_second_mission_with_the_first_ones_beliefs_drives_no_longer(capsys, tmp_path):
    beliefs = tmp_path / "beliefs.json"
    times = []
    for _ in range(2):
        code, out, _ = cli(capsys, "run", "field", "--sim", "kinematic", "--json", "--no-plot",
                           "--beliefs", str(beliefs), "--seed", "5")
        assert code == 0
        times.append(json.loads(out)["time_driven_s"])
    assert beliefs.exists() and BeliefDB.load(beliefs)["grass"].observations >= 1
    assert times[1] <= times[0]


def test_progress_lines_while_driving(capsys):
    code, out, err = cli(capsys, "run", "--sim", "kinematic", "--no-plot")
    assert code == 0 and "measured" in err and "plan (start)" in err and "goal reached" in out


def test_obstacle_layer_exits_1(capsys):
    code, out, _ = cli(capsys, "run", "--sim", "kinematic", "--baseline", "obstacle-layer", "--no-plot")
    assert code == 1 and "no_path" in out


@pytest.mark.parametrize("argv, needle", [
    (["--sim", "gazebo"], "gazebo"),
    (["--baseline", "perfect"], "unknown baseline 'perfect'"),
    (["--planner", "dijkstra"], "dijkstra"),
    (["--time-limit", "-3"], "--time-limit"),
    (["--seed", "-1"], "--seed"),
    (["--plot", "out.jpg"], "PNG"),
])
def test_bad_input_is_one_line(capsys, argv, needle):
    code, out, err = cli(capsys, "run", "--sim", "kinematic", *argv)
    assert code == 2 and out == "" and "Traceback" not in err
    assert err.count("\n") == 1 and needle in err


@pytest.mark.parametrize("content", [b"{not json", b"\xff\xfe\x00", b'{"format": "vegplan-beliefs", "version": 1}'])
def test_unreadable_belief_file_is_a_clear_error(capsys, tmp_path, content):
    p = tmp_path / "b.json"
    p.write_bytes(content)
    code, out, err = cli(capsys, "run", "--sim", "kinematic", "--beliefs", str(p), "--no-plot")
    assert code == 2 and str(p) in err and err.count("\n") == 1
    assert p.read_bytes() == content  # nothing lost


def test_a_planner_returning_no_result_is_a_plugin_error_naming_it(monkeypatch):
    from vegplan.errors import PluginError
    import vegplan.mission.loop as mission

    class Broken:
        name = "astar"

        def plan(self, field, start, goal):
            return None

    monkeypatch.setattr(mission, "make_planner", lambda name, **kw: Broken())
    with pytest.raises(PluginError, match="planner 'astar' .*distribution 'vegplan'.*not a PlanResult"):
        run_mission(kin(planner="astar"))  # the planner asked for is the one named
