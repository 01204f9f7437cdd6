"""The command line on hostile argument lists and option values (generated): a documented exit code
(0, 1, 2), at most one error line and never a traceback; boolean options are strict; an internal
error is exit 3 in one line, its traceback only with ``--debug``.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from ..hostile import COUNTS, cli


option_values = st.one_of(
    st.sampled_from(["true", "false", "yes", "no", "1", "0", "maybe", "TRUE", "nan", "NaN", "Infinity", "-Infinity",
                     "1e308", "1e-308", "-1", "0.5", "2", "1e999", "9" * 5000, "[" * 5000, "[1, 2]", '{"a": 1}',
                     '"auto"', "auto", "null", "", "\x01", "1.0", "18446744073709551616", "-0"]),
    st.floats().map(repr), st.integers().map(str), st.text(max_size=6)
)


planner_options = {"astar": ["heuristic_weight", "seed", "bogus"],
                   "dstar_lite": ["heuristic_weight", "restart_fraction", "settle_all", "time_limit"]}


@settings(max_examples=120, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.sampled_from(sorted(planner_options)), st.data())
def test_hostile_planner_options_give_an_answer_or_one_line(planner, data):
    opts = data.draw(st.lists(st.tuples(st.sampled_from(planner_options[planner]), option_values), max_size=2))
    COUNTS["CLI planner options generated"] += 1
    argv = ["plan", "boxed_in", "--planner", planner]
    for k, v in opts:
        argv += ["-o", f"{k}={v}"]
    code, out, err = cli(*argv)
    assert code in (0, 1, 2), (argv, code, err)
    if code == 2:
        assert out == "" and err.count("\n") == 1 and err.startswith("vegplan: error: "), err
        COUNTS["CLI planner options refused in one line"] += 1
    else:
        assert "Traceback" not in err
        COUNTS["CLI planner options accepted"] += 1


@pytest.mark.parametrize("value, ok", [("true", True), ("yes", True), ("1", True), ("false", True), ("no", True),
                                       ("0", True), ("maybe", False), ("2", False), ("nan", False)])
def test_boolean_options_are_strict(value, ok):
    code, out, err = cli("plan", "boxed_in", "--planner", "dstar_lite", "-o", f"settle_all={value}")
    assert (code in (0, 1)) == ok, err
    if not ok:
        assert "settle_all must be true or false" in err


cli_tokens = st.sampled_from(["plan", "run", "plugins", "scenarios", "boxed_in", "no-such", "--planner", "astar",
                              "--seed", "-1", "99999999999999999999999", "1.5", "--json", "--plot", "x.txt",
                              "/no/such/dir/x.png", "--beliefs", "/dev/zero", "--bogus", "-o", "=", "k=v",
                              "--time-limit", "nan", "0", "--sim", "kinematic", "--no-plot", "-q", "--", "-v"])


@settings(max_examples=120, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.lists(cli_tokens, max_size=6))
def test_any_argv_gives_a_documented_exit_code_and_at_most_one_error_line(argv):
    assume(not ("run" in argv[:1] and "--no-plot" not in argv))  # a mission writes mission.png here
    assume(not (argv[:1] == ["run"] and "kinematic" not in argv))  # keep to the fast simulator
    COUNTS["CLI argument lists generated"] += 1
    code, out, err = cli(*argv)
    assert code in (0, 1, 2), (argv, code, err)
    assert "Traceback" not in err
    if code == 2:
        assert err.count("\n") == 1 and err.startswith("vegplan: error: "), (argv, err)
    COUNTS["CLI argument lists handled"] += 1


def test_internal_error_is_exit_3_in_one_line_and_the_traceback_only_with_debug(monkeypatch):
    import vegplan.cli as cli_mod

    def boom(args):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(cli_mod, "cmd_scenarios", boom)
    code, out, err = cli("scenarios")
    assert code == cli_mod.ExitCode.INTERNAL_ERROR == 3
    assert err.count("\n") == 1 and "internal error: ZeroDivisionError: float division by zero" in err
    code, out, err = cli("scenarios", "--debug")
    assert code == 3 and "Traceback" in err and "boom" in err
    monkeypatch.setenv("VEGPLAN_DEBUG", "1")
    code, out, err = cli("scenarios")
    assert code == 3 and "Traceback" in err


def test_argparse_mistakes_are_one_line():
    for argv in (["plan"], ["--bogus"], ["plan", "boxed_in", "--seed", "x"], [], ["nope"]):
        code, out, err = cli(*argv)
        assert code == 2 and err.count("\n") == 1 and "usage:" not in err, (argv, err)


def test_help_still_exits_0():
    code, out, err = cli("plan", "--help")
    assert code == 0 and "usage:" in out
