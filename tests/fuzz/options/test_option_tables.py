"""The option tables (:class:`vegplan.specs.Option`), held to what they promise.

A meta-test over every registered plugin: each option its factory takes has a table entry with
the factory's own default, and a hostile value generated for each option (NaN, infinity, a
bool, a string, a negative, just past a bound, the edges of float, a number beyond a float) is
refused by ``make_planner`` / ``make_simulator`` / ``make_learner`` with one line naming the
plugin, the option and the value, before the factory runs. Values the table accepts are checked
against an independent reading of the declared range.
"""

from __future__ import annotations

import inspect
import math
import numbers

import pytest
from hypothesis import given
from hypothesis import strategies as st

from vegplan.errors import PluginOptionError
from vegplan.registry import get_registry
from vegplan.specs import Option, load_factory

from ..hostile import COUNTS, EDGE_FLOATS, HUGE_INTS, examples, hostile_scalar

REG = get_registry()
PLUGINS = [(r.kind, r.name, r) for r in REG.planners() + REG.simulators() + REG.learners()]
ENTRIES = [(kind, name, o) for kind, name, r in PLUGINS for o in (r.spec.option_table or ())]
MAKE = {"planner": REG.make_planner, "simulator": REG.make_simulator, "learner": REG.make_learner}


def _keywords(factory):
    sig = inspect.signature(load_factory(factory))
    return {p: v.default for p, v in sig.parameters.items() if v.kind in (v.KEYWORD_ONLY, v.POSITIONAL_OR_KEYWORD)}


@pytest.mark.parametrize("kind, name, reg", PLUGINS, ids=[f"{k}-{n}" for k, n, _ in PLUGINS])
def test_every_option_of_every_plugin_has_a_table_entry_with_its_default(kind, name, reg):
    assert reg.spec.option_table is not None, f"{kind} {name} declares no option table"
    table = {o.name: o for o in reg.spec.option_table}
    params = _keywords(reg.spec.factory)
    assert sorted(table) == sorted(params), f"{kind} {name}: table and factory differ"
    for key, default in params.items():
        entry = table[key]
        assert entry.doc and "\n" not in entry.doc
        if entry.type == "object":
            assert isinstance(default, load_factory(entry.instance_of))
        else:
            assert entry.default == default, f"{kind} {name} option {key}: table default {entry.default!r}, factory {default!r}"
            assert entry.check(default) == default or (default is None and entry.optional)


def _hostile_for(o: Option) -> list:
    """Values the entry must refuse: of the wrong type, non-finite, out of range."""
    out: list = [[1.0], {"a": 1}]
    if not o.optional:
        out.append(None)
    if o.type in ("float", "int"):
        out += [True, False, "fast", "1", math.nan, math.inf, -math.inf, 10**400, -(10**400)]
        if o.low is not None:
            below = o.low - max(abs(o.low), 1.0) * 1e-9 if not o.low_open else o.low
            out += [below, o.low - 1, -1.7976931348623157e308]
        if o.high is not None:
            above = o.high + max(abs(o.high), 1.0) * 1e-9 if not o.high_open else o.high
            out += [above, o.high * 10 + 1, 1.7976931348623157e308]
        if o.type == "int":
            out += [1.5, 2.0000001]
    elif o.type == "bool":
        out += ["maybe", 2, -1, 0.5, math.nan, "tru"]
    elif o.type == "seed":
        out += [-1, 2**64, 1.5, True, "x", math.nan]
    elif o.type == "str":
        out += [3, True, 1.5, math.nan]
        if o.choices:
            out += ["", "zzz", str(o.choices[0]) + "x", " " + str(o.choices[0]) + "\x00"]
    elif o.type == "object":
        out += ["husky", 1, True]
    return out


HOSTILE = [(k, n, o, v) for k, n, o in ENTRIES for v in _hostile_for(o)]


def test_the_meta_test_covers_every_kind_of_option():
    assert {o.type for _, _, o in ENTRIES} >= {"float", "int", "bool", "str", "seed", "object"}
    assert len(HOSTILE) > 500


@pytest.mark.parametrize("kind, name, option, value", HOSTILE,
                         ids=[f"{k}-{n}-{o.name}-{i}" for i, (k, n, o, _) in enumerate(HOSTILE)])
def test_a_hostile_value_for_each_option_is_refused_in_one_line_naming_it(kind, name, option, value):
    with pytest.raises(PluginOptionError) as e:
        MAKE[kind](name, **{option.name: value})
    msg = str(e.value)
    assert "\n" not in msg and len(msg) < 600
    assert msg.startswith(f"{kind} {name!r}: {option.name} must be "), msg
    shown = repr(value)
    assert (shown if len(shown) <= 60 else shown[:57]) in msg
    COUNTS["option tables: hostile value refused"] += 1


def _in_range(o: Option, v) -> bool:
    """An independent reading of what the entry declares."""
    if v is None:
        return o.optional
    if isinstance(v, str) and v in o.also:
        return True
    if o.type in ("float", "int"):
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(float(v)):
            return False
        if o.type == "int" and not isinstance(v, int):
            return False
        lo_ok = o.low is None or (v > o.low if o.low_open else v >= o.low)
        hi_ok = o.high is None or (v < o.high if o.high_open else v <= o.high)
        return lo_ok and hi_ok
    if o.type == "bool":
        return isinstance(v, bool)
    if o.type == "seed":
        return isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 2**64
    if o.type == "str":
        return isinstance(v, str) and (not o.choices or v in o.choices)
    return isinstance(v, load_factory(o.instance_of))


@examples(600)
@given(st.sampled_from(ENTRIES), st.one_of(hostile_scalar, st.sampled_from(EDGE_FLOATS + HUGE_INTS),
                                           st.sampled_from(["true", "no", "lazy", "EAGER", "auto", "se2", "BITstar",
                                                            "mesh", "bound", "most"])))
def test_whatever_a_user_passes_is_refused_cleanly_or_taken_within_its_range(entry, value):
    kind, name, o = entry
    try:
        got = REG.check_options(kind, name, {o.name: value})[o.name]
    except PluginOptionError as e:
        msg = str(e)
        assert "\n" not in msg and msg.startswith(f"{kind} {name!r}: {o.name} must be "), msg
        COUNTS["option tables: generated value refused"] += 1
        return
    assert _in_range(o, got), f"{kind} {name} took {o.name}={value!r} as {got!r}"
    COUNTS["option tables: generated value taken"] += 1


def test_an_unknown_option_is_refused_naming_the_plugin_and_listing_the_accepted_ones():
    for kind, name, reg in PLUGINS:
        for key in ("self", "name", "no_such_option", "seed_"):
            if key in {o.name for o in reg.spec.option_table}:
                continue
            with pytest.raises(PluginOptionError, match=rf"^{kind} '{name}' has no option '{key}'.*accepted options"):
                MAKE[kind](name, **{key: 1})


def test_a_spec_refuses_a_bad_table_and_a_preset_its_table_refuses():
    from vegplan.specs import PlannerSpec

    good = Option("w", "float", 1.0, "a weight", low=1.0)
    with pytest.raises(ValueError, match="option_table declares an option twice"):
        PlannerSpec("p", "m:C", option_table=(good, good))
    with pytest.raises(ValueError, match="option_table must hold Option"):
        PlannerSpec("p", "m:C", option_table=({"name": "w"},))
    with pytest.raises(ValueError, match=r"planner 'p': w must be a finite number >= 1, got 0.5"):
        PlannerSpec("p", "m:C", options={"w": 0.5}, option_table=(good,))
    with pytest.raises(ValueError, match="type must be one of"):
        Option("w", "number")
    assert PlannerSpec("p", "m:C", options={"w": 2}, option_table=(good,)).check_options({}) == {"w": 2.0}


def test_integral_floats_are_integers_and_bools_parse():
    it = Option("n", "int", 3, "a count", low=1, high=10)
    assert it.check(4.0) == 4 and isinstance(it.check(4.0), int)
    b = Option("b", "bool", False, "a switch")
    assert [b.check(v) for v in ("yes", "NO", 1, 0, True)] == [True, False, True, False, True]
