"""``vegplan generate`` and :func:`vegplan.generate.generate_scenario` over their options, hostile
ones included (generated): what is generated is written and loads back equal; what cannot be
generated is refused in one line, in bounded time, leaving nothing behind.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ..hostile import COUNTS, cli, one_line, user_error, within


def generate_and_load(tmp_path_factory, **options) -> bool:
    """Generate with ``options``; when that succeeds, write and load the scenario back (True)."""
    from vegplan import load_scenario
    from vegplan.generate import generate_scenario, write_scenario

    seed = options.pop("seed")
    try:
        with within(30):
            s = generate_scenario(seed, **options)
    except ValueError as e:
        assert one_line(str(e)), e
        return False
    p = tmp_path_factory.mktemp("gen") / "g.toml"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a crowded field's mix warning
        write_scenario(p, s)
        back = load_scenario(p)
    assert len(back.obstacles) == len(s.obstacles) and back.bounds == s.bounds and back.resolution == s.resolution
    return True


gen_options = dict(
    seed=st.integers(0, 2**63 - 1), size_m=st.tuples(st.floats(4.01, 60.0), st.floats(2.01, 40.0)),
    density=st.floats(0.0, 30.0), resolution=st.floats(0.05, 2.0), belts=st.integers(0, 4),
    patch_radius_m=st.floats(0.1, 5.0), priors=st.sampled_from(["right", "swapped", "pessimistic", "optimistic",
                                                                "random"]),
    mix=st.one_of(st.none(), st.dictionaries(st.sampled_from(["grass", "bush", "tree", "rock"]), st.floats(0.0, 1.0),
                                             min_size=1)),
    name=st.one_of(st.none(), st.text(min_size=1, max_size=6), st.sampled_from(["a\x00b", "\x7f", '"', "\n", "[x]"])))


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(**gen_options)
def test_generate_then_load_over_the_options(tmp_path_factory, **options):
    COUNTS["generate option sets generated"] += 1
    if generate_and_load(tmp_path_factory, **options):
        COUNTS["generate option sets written and loaded back"] += 1
    else:
        COUNTS["generate option sets refused in one line"] += 1


gen_hostile = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                        st.sampled_from([0.0, -1.0, 1e-5, 1e7, 1e9, 1e308, 5e6, 5e6 + 1, 4.0, 2.0]))


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.data(), st.sampled_from(["seed", "size_m", "density", "resolution", "belts", "patch_radius_m", "mix",
                                   "name"]))
def test_generate_with_one_hostile_option_loads_back_or_is_refused_in_one_line(tmp_path_factory, data, field):
    options = {k: data.draw(v) for k, v in gen_options.items()}
    options[field] = data.draw({
        "seed": st.sampled_from([-1, 2**63, 2**64, True]), "size_m": st.tuples(gen_hostile, gen_hostile),
        "belts": st.sampled_from([-1, 1001, 10**9, True]), "name": st.sampled_from(["", "\ud800"]),
        "mix": st.dictionaries(st.sampled_from(["grass", "bush", "cactus"]), gen_hostile, min_size=1),
    }.get(field, gen_hostile))
    COUNTS["generate hostile option sets generated"] += 1
    if generate_and_load(tmp_path_factory, **options):
        COUNTS["generate hostile option sets written and loaded back"] += 1
    else:
        COUNTS["generate hostile option sets refused in one line"] += 1


@pytest.mark.parametrize("argv, needle", [
    (["--size", "4.5x2.5", "--density", "100"], "could be placed"),
    (["--density", "1e9"], "obstacles, more than"),
    (["--size", "1e7x1e7"], "at most"),
    (["--size", "1000x1000", "--resolution", "0.1"], "cells"),
    (["--count", "100000000000"], "--count"),
    (["--patch-radius", "1e9"], "patch radius"),
    (["--size", "nanx30"], "finite"),
])
def test_generate_refuses_what_would_hang_or_not_load_in_one_line(tmp_path, argv, needle):
    COUNTS["generate hostile command lines generated"] += 1
    out = tmp_path / "g.toml"
    with within(30):
        code, stdout, err = cli("generate", str(out), *argv)
    assert user_error(code, stdout, err, needle), err
    assert not out.exists() and list(tmp_path.iterdir()) == []
    COUNTS["generate hostile command lines refused in one line"] += 1


def test_generate_into_a_folder_that_cannot_be_made_is_one_line(tmp_path):
    (tmp_path / "file").write_text("x")
    for target in (tmp_path / "file" / "sub", Path("/proc/no/such"), tmp_path / ("n" * 300)):
        code, out, err = cli("generate", str(target), "--count", "2")
        assert user_error(code, out, err), err
