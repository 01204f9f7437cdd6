"""Belief files and the belief update on hostile input: generated files load or fail with one
BeliefFileError line naming the file, and what loads can be updated; the update never raises on
finite input and matches exact rational arithmetic; instance costs and observations refuse
what is out of range; belief types a scenario lacks are warned about with a suggestion.
"""

from __future__ import annotations

import json
import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from vegplan.beliefs import BeliefDB, BeliefFileError, InstanceCosts, bayes_update

from ..hostile import COUNTS, cli, examples, mutated, one_line_naming


def base_beliefs() -> dict:
    return {"format": "vegplan-beliefs", "version": 1,
            "types": {"grass": {"mean": 20.0, "std": 15.0, "observations": 2}, "tree": {"mean": 250.0, "std": 6.0}}}


json_values = st.recursive(st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=5)),
                           lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=5), c, max_size=3),
                           max_leaves=12)


@examples(150)
@given(st.one_of(mutated(base_beliefs), json_values.map(lambda v: (v, ["random"]))))
def test_hostile_belief_files_load_or_fail_with_a_named_error(tmp_path_factory, case):
    data, _ = case
    COUNTS["belief structures generated"] += 1
    p = tmp_path_factory.mktemp("b") / "beliefs.json"
    p.write_text(json.dumps(data, allow_nan=True))
    try:
        db = BeliefDB.load(p)
        COUNTS["belief structures accepted"] += 1
        for b in db.values():  # what loads can be updated
            m, s = bayes_update(b.mean, b.std, 254.0)
            assert math.isfinite(m) and math.isfinite(s)
    except BeliefFileError as e:
        COUNTS["belief structures refused cleanly"] += 1
        assert one_line_naming(str(e), str(p)), str(e)


@pytest.mark.parametrize("text", ["[" * 100_000 + "]" * 100_000, '{"a":' * 50_000 + "1" + "}" * 50_000,
                                  '{"format": "vegplan-beliefs", "version": 1, "types": {"": {"mean": 1, "std": 1}}}',
                                  "9" * 5000])
def test_deep_or_degenerate_belief_json_is_refused(tmp_path, text):
    p = tmp_path / "b.json"
    p.write_text(text)
    with pytest.raises(BeliefFileError, match=str(p)):
        BeliefDB.load(p)


def test_non_utf8_belief_file_is_a_clear_error(tmp_path):
    p = tmp_path / "b.json"
    p.write_bytes(b'{"format": "\xff"}')
    with pytest.raises(BeliefFileError, match="not a UTF-8 text file"):
        BeliefDB.load(p)


finite = st.floats(allow_nan=False, allow_infinity=False)


sigma = st.one_of(st.floats(min_value=0.0, allow_infinity=False), st.sampled_from([0.0, 5e-324, 1e-200, 1e300]))


def exact_update(m, s, o, t):
    """The seed's equations in exact rational arithmetic (the independent reference): the
    posterior mean, and the posterior variance as a Fraction."""
    pm, po = 1 / Fraction(s) ** 2, 1 / Fraction(t) ** 2
    return float((Fraction(m) * pm + Fraction(o) * po) / (pm + po)), 1 / (pm + po)


@settings(max_examples=400, deadline=None)
@given(finite, sigma, finite, st.one_of(st.none(), sigma))
def test_bayes_update_never_raises_on_finite_inputs_and_matches_exact_arithmetic(m, s, o, t):
    COUNTS["bayes_update inputs generated"] += 1
    pm, ps = bayes_update(m, s, o, t)
    COUNTS["bayes_update inputs handled"] += 1
    assert math.isfinite(pm) and math.isfinite(ps) and ps >= 0
    assert min(m, o) <= pm <= max(m, o)
    tt = s / 2 if t is None else t
    assume(s > 0 and tt > 0)
    assert ps <= min(s, tt) * (1 + 1e-12)
    ref_m, ref_var = exact_update(m, s, o, tt)
    assert math.isclose(pm, ref_m, rel_tol=1e-9, abs_tol=1e-300 + 1e-12 * max(abs(m), abs(o)))
    if ps > 1e-150:  # below, the exact variance is under the float range and only ps >= 0 is checked
        assert math.isclose(Fraction(ps) ** 2 / ref_var, 1, rel_tol=1e-9)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -1.0, 255.0])
def test_nan_or_out_of_range_instance_costs_are_refused(bad):
    from vegplan.beliefs import Belief

    db = BeliefDB({"g": Belief(10.0, 1.0)})
    with pytest.raises(ValueError, match="instance costs"):
        InstanceCosts(db, ("g", "g"), np.array([1.0, bad]))


@pytest.mark.parametrize("index", [1.5, True, "0", -1, 2])
def test_observe_refuses_non_integer_or_out_of_range_indices(index):
    from vegplan.beliefs import Belief

    state = InstanceCosts(BeliefDB({"g": Belief(10.0, 1.0)}), ("g", "g"), np.array([1.0, 2.0]))
    with pytest.raises((TypeError, IndexError)):
        state.observe(index, 50.0, np.random.default_rng(0))


def test_belief_types_the_scenario_lacks_are_warned_with_did_you_mean(tmp_path):
    from vegplan.beliefs import Belief

    p = tmp_path / "b.json"
    BeliefDB({"gras": Belief(30.0, 5.0), "cactus": Belief(100.0, 5.0)}).save(p)
    code, out, err = cli("plan", "boxed_in", "--beliefs", str(p))
    assert code in (0, 1)
    assert "'gras' (did you mean 'grass'?)" in err and "'cactus'" in err and err.count("\n") == 1
