"""vegplan generate: seeded random scenarios, written as TOML that load_scenario reads back equal."""

import dataclasses
import math

import numpy as np
import pytest

import vegplan
from bench_helpers import run_cmd
from vegplan.cli.bench import main
from vegplan.generate import DEFAULT_TYPES, generate_scenario, random_scenario, scenario_to_toml, write_scenario


def _same(a, b):
    return dataclasses.replace(a, source=b.source) == b


@pytest.mark.parametrize("name", vegplan.builtin_scenarios())
def test_builtin_scenarios_round_trip(tmp_path, name):
    s = vegplan.load_scenario(name)
    write_scenario(tmp_path / "s.toml", s)
    assert _same(vegplan.load_scenario(tmp_path / "s.toml"), s)


def test_generated_scenarios_round_trip_and_are_seeded(tmp_path):
    s = generate_scenario(11, size_m=(30.0, 20.0), density=6.0, priors="random", belts=2)
    write_scenario(tmp_path / "g.toml", s)
    back = vegplan.load_scenario(tmp_path / "g.toml")
    assert _same(back, s)
    assert scenario_to_toml(generate_scenario(11, size_m=(30.0, 20.0), density=6.0, priors="random",
                                              belts=2)) == scenario_to_toml(s)
    assert scenario_to_toml(generate_scenario(12, size_m=(30.0, 20.0), density=6.0)) != scenario_to_toml(s)
    assert len(s.obstacles) == round(6.0 * 30 * 20 / 100)
    assert s.bounds == (0.0, 0.0, 30.0, 20.0)


def test_odd_names_and_text_survive_the_round_trip(tmp_path):
    s = random_scenario(3, (20.0, 10.0), 6, types={"tall grass": dataclasses.replace(DEFAULT_TYPES["grass"], name="tall grass"),
                                                    "rock": DEFAULT_TYPES["rock"]},
                        mix={"tall grass": 1, "rock": 1}, name='q"uote\\ and ü')
    s = dataclasses.replace(s, description="line one\nline two\ttab \x7f")
    write_scenario(tmp_path / "o.toml", s)
    assert _same(vegplan.load_scenario(tmp_path / "o.toml"), s)


def test_priors_right_and_wrong():
    right = generate_scenario(5)
    assert {n: (t.prior_mean, t.prior_std) for n, t in right.types.items()} == \
        {n: (t.prior_mean, t.prior_std) for n, t in DEFAULT_TYPES.items()}
    sw = generate_scenario(5, priors="swapped")
    assert sw.types["grass"].prior_mean == DEFAULT_TYPES["bush"].prior_mean
    assert sw.types["bush"].prior_mean == DEFAULT_TYPES["grass"].prior_mean
    pess = generate_scenario(5, priors="pessimistic")
    assert pess.types["grass"].prior_mean == pess.types["bush"].prior_mean == 230.0
    for s in (sw, pess, generate_scenario(5, priors="optimistic"), generate_scenario(5, priors="random")):
        assert s.obstacles == right.obstacles  # the same field: only the beliefs differ
        for n in ("tree", "rock"):  # solids keep their priors, and every truth stays
            assert s.types[n] == DEFAULT_TYPES[n]
        assert all(s.types[n].true_slowdown_mean == DEFAULT_TYPES[n].true_slowdown_mean for n in s.types)


def test_the_mix_chooses_the_types():
    s = generate_scenario(2, mix={"grass": 1.0, "rock": 0.5, "bush": 0.0}, density=10.0)
    assert set(s.types) == {"grass", "rock"}
    counts = {t: sum(o.type == t for o in s.obstacles) for t in s.types}
    assert counts["grass"] > counts["rock"] > 0


def test_a_generated_field_is_usable():
    s = generate_scenario(4, density=5.0)
    state = vegplan.InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(0))
    r = vegplan.make_planner("astar").plan(vegplan.costmap_for(s, state).field, s.start, s.goal)
    assert r.ok and math.isfinite(r.cost)


def test_generate_command(tmp_path, capsys):
    assert main(["generate", str(tmp_path / "one.toml"), "--seed", "3", "--size", "25x15", "--density", "5",
                 "--priors", "swapped"]) == 0
    s = vegplan.load_scenario(tmp_path / "one.toml")
    assert _same(s, generate_scenario(3, size_m=(25, 15), density=5, priors="swapped"))
    assert main(["generate", str(tmp_path / "many"), "--count", "3", "--seed", "10", "--mix", "grass=1,tree=0.2"]) == 0
    files = sorted(p.name for p in (tmp_path / "many").iterdir())
    assert files == ["random-10.toml", "random-11.toml", "random-12.toml"]
    assert {t for f in files for t in vegplan.load_scenario(tmp_path / "many" / f).types} == {"grass", "tree"}


@pytest.mark.parametrize("args, message", [
    (["x.toml", "--mix", "grass=1,cactus=1"], "unknown types"),
    (["x.toml", "--size", "3x1"], "size must be"),
    (["many.toml", "--count", "2"], "give a folder"),
])
def test_generate_user_errors_are_one_line(tmp_path, args, message):
    out = run_cmd("generate", *[str(tmp_path / a) if a.endswith(".toml") else a for a in args])
    assert out.returncode == 2 and message in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr


def test_a_mix_the_field_cannot_hold_is_said(caplog):
    """On a field too small for its patches only the small solids fit: a warning names the drift."""
    import logging

    from vegplan.generate import generate_scenario

    with caplog.at_level(logging.WARNING, logger="vegplan.generate"):
        generate_scenario(0, size_m=(40.0, 30.0), density=9.0)
    assert not caplog.records
    with caplog.at_level(logging.WARNING, logger="vegplan.generate"):
        s = generate_scenario(0, size_m=(5.0, 5.0), density=1000.0)
    assert {o.type for o in s.obstacles} <= {"tree", "rock"}
    assert any("grass 0% (asked 55%)" in r.getMessage() for r in caplog.records)
