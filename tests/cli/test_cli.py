import json


from vegplan.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_scenarios_json(capsys):
    code, out, _ = run(capsys, "scenarios", "--json")
    data = json.loads(out)
    assert code == 0 and {"field", "boxed_in", "resistance_zone"} <= {d["name"] for d in data}


def test_plugins_json(capsys):
    code, out, _ = run(capsys, "plugins", "--json")
    data = json.loads(out)
    assert code == 0 and isinstance(data, list)
    for d in data:
        assert {"name", "kind", "capabilities", "distribution"} <= set(d)
        assert d["kind"] in ("planner", "simulator", "learner")
    assert {"explore", "paper"} <= {d["name"] for d in data if d["kind"] == "learner"}


def test_unknown_planner_is_one_line_no_traceback(capsys):
    code, out, err = run(capsys, "plan", "field", "--planner", "no-such-planner")
    assert code == 2 and "Traceback" not in err
    assert err.count("\n") == 1 and "no planner named 'no-such-planner'" in err


def test_bad_scenario_file(capsys, tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("name = 3\n")
    code, _, err = run(capsys, "plan", str(p))
    assert code == 2 and str(p) in err and err.count("\n") == 1


def test_bad_plot_name_rejected_before_planning(capsys, tmp_path):
    code, _, err = run(capsys, "plan", "field", "--plot", str(tmp_path / "x.jpg"))
    assert code == 2 and ".png" in err
    assert list(tmp_path.iterdir()) == []


def test_bad_option_syntax(capsys):
    code, _, err = run(capsys, "plan", "field", "-o", "novalue")
    assert code == 2 and "key=value" in err


def test_options_parse_as_json_literals():
    from vegplan.cli import parse_options

    assert parse_options(["a=1", "b=0.5", "c=true", "d=text", 'e="q"']) == {"a": 1, "b": 0.5, "c": True, "d": "text", "e": "q"}


def test_plan_json_and_plot(capsys, tmp_path):
    png = tmp_path / "out.png"
    code, out, _ = run(capsys, "plan", "boxed_in", "--planner", "astar", "--json", "--plot", str(png), "--seed", "3")
    data = json.loads(out)
    assert code == 0
    assert {"status", "cost", "length", "expansions", "time_s", "path"} <= set(data)
    assert data["status"] == "exact" and data["cost"] >= data["length"] > 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert [p.name for p in tmp_path.iterdir()] == ["out.png"]  # no temporary left behind


def test_plan_text_and_beliefs_file(capsys, tmp_path):
    from vegplan import Belief, BeliefDB

    b = tmp_path / "beliefs.json"
    BeliefDB({"grass": Belief(200.0, 1.0)}).save(b)  # grass believed nearly impassable
    code, out, _ = run(capsys, "plan", "boxed_in", "--planner", "dstar_lite", "--beliefs", str(b))
    assert code == 0 and "status     exact" in out
    cost_dear = float(out.split("cost")[1].split()[0])
    code, out, _ = run(capsys, "plan", "boxed_in", "--planner", "dstar_lite")
    assert cost_dear > float(out.split("cost")[1].split()[0])


def test_empty_beliefs_file_is_a_user_error(capsys, tmp_path):
    empty = tmp_path / "empty.json"
    empty.write_bytes(b"")
    code, _, err = run(capsys, "plan", "boxed_in", "--planner", "astar", "--beliefs", str(empty))
    assert code == 2 and "not valid JSON" in err
    code, _, err = run(capsys, "plan", "boxed_in", "--planner", "astar", "--beliefs", "/dev/null")
    assert code == 2 and "/dev/null: is a device" in err and err.count("\n") == 1


def test_no_path_exits_1(capsys, tmp_path):
    from test_scenario import MINIMAL

    p = tmp_path / "walled.toml"
    p.write_text(MINIMAL + """
[types.wall]
prior_mean = 254.0
prior_std = 0.0
true_slowdown_mean = 1.0
[[obstacles]]
type = "wall"
polygon = [[4.5, -1.0], [5.5, -1.0], [5.5, 7.0], [4.5, 7.0]]
""")
    code, out, _ = run(capsys, "plan", str(p), "--planner", "dstar_lite")
    assert code == 1 and "status     no_path" in out


def test_seed_reaches_seeded_planners(capsys):
    args = ("plan", "boxed_in", "--planner", "ompl_rrtstar", "-o", "iterations=200", "--json", "--seed", "4")
    a = json.loads(run(capsys, *args)[1])
    b = json.loads(run(capsys, *args)[1])
    assert a["status"] == "exact" and a["path"] == b["path"]


def test_export_and_record_are_vegplan_commands(capsys, tmp_path):
    """The bridges are wired into the one command line: export writes a Nav2 map, run --record an MCAP
    file; their mistakes are one line, exit 2."""
    code, out, _ = run(capsys, "export", "field", "-o", str(tmp_path / "maps"))
    assert code == 0 and (tmp_path / "maps" / "map.yaml").exists() and (tmp_path / "maps" / "map.pgm").exists()
    rec = tmp_path / "run.mcap"
    code, out, _ = run(capsys, "run", "--sim", "kinematic", "--no-plot", "-q", "--record", str(rec))
    assert code == 0 and rec.read_bytes()[:8] == b"\x89MCAP0\r\n"
    code, _, err = run(capsys, "export", "field", "-o", str(tmp_path / "m2"), "--seed", "-1", "--debug")
    assert code == 2 and err.count("\n") == 1 and "--seed" in err
    code, _, err = run(capsys, "run", "--sim", "kinematic", "--no-plot", "--record", str(tmp_path / "no" / "r.mcap"))
    assert code == 2 and err.count("\n") == 1 and "does not exist" in err


def test_new_user_mistakes_are_one_clear_line(capsys, tmp_path):
    """Found by trying the CLI as a new user: each is exit 2, one line, naming the thing."""
    f = tmp_path / "results.toml"
    f.write_text("")
    code, _, err = run(capsys, "bench", "field", "--planners", "astar", "--seeds", "1", "--out", str(f))
    assert code == 2 and err.count("\n") == 1 and "exists and is not a folder" in err
    code, _, err = run(capsys, "run", "feild", "--sim", "kinematic")
    assert code == 2 and "did you mean 'field'" in err
    code, _, err = run(capsys, "run", "--seeds", "2")
    assert code == 2 and err.startswith("vegplan: error: unrecognized arguments: --seeds")
