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
        assert d["kind"] in ("planner", "simulator")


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
