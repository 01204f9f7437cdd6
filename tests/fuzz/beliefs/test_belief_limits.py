"""A hostile belief file is refused by the loader, naming the file and the field, before a mission
can crash on it: means outside [0, 254], stds and NIG parameters at the edges of float (infinity,
1e308, subnormals, negative zero), a spread no cost can have, counts past 2**63 - 1. What the
loader accepts, at every one of its limits, loads, drives the learners and a whole mission, and is
written back as a file the loader accepts again (the writer and the loader agree)."""

from __future__ import annotations

import json
import math
import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vegplan.beliefs import MAX_COUNT, MAX_STD, MIN_SPREAD, NIG_LIMITS, Belief, BeliefDB, BeliefFileError
from vegplan.conjugate import NIG

from ..hostile import COUNTS, examples, one_line_naming


def _file(tmp_path, **entry):
    e = {"mean": 20.0, "std": 15.0, "observations": 2}
    e.update(entry)
    p = tmp_path / "b.json"
    p.write_text(json.dumps({"format": "vegplan-beliefs", "version": 3, "types": {"grass": e}}, allow_nan=True))
    return p


NIG_OK = {"kappa": 1.25, "alpha": 2.5, "beta": 400.0}

REFUSED = [
    ("mean", {"mean": -1e-9}), ("mean", {"mean": 254.0000001}), ("mean", {"mean": 1e308}), ("mean", {"mean": -1e308}),
    ("mean", {"mean": math.inf}), ("mean", {"mean": math.nan}), ("mean", {"mean": 5e-324}),
    ("std", {"std": -0.0}), ("std", {"std": -1.0}), ("std", {"std": MAX_STD * (1 + 1e-12)}), ("std", {"std": 1e154}),
    ("std", {"std": 1e308}), ("std", {"std": 5e-324}), ("std", {"std": 2.225e-308}), ("std", {"std": math.inf}),
    ("observations", {"observations": 2**63}), ("observations", {"observations": -1}),
    ("observations", {"observations": 1.5}), ("observations", {"observations": True}),
    ("missions", {"missions": 2**64}), ("missions", {"missions": 10**400 // 10**300}),
    *[(k, {**NIG_OK, k: v}) for k, v in [("kappa", 0.0), ("kappa", -0.0), ("kappa", 5e-324), ("kappa", 1e-7),
                                         ("kappa", 1e13), ("kappa", 1e308), ("alpha", 1.0), ("alpha", 1.0 + 1e-9),
                                         ("alpha", 1e13), ("beta", 0.0), ("beta", 1e-13), ("beta", 1e25),
                                         ("beta", 1e308), ("beta", -400.0)]],
    ("spread", {**NIG_OK, "alpha": 1e12, "beta": 1e-12}),  # sqrt(beta / (alpha - 1)) = 1e-12: none at all
    ("spread", {**NIG_OK, "alpha": 1.0 + 1e-6, "beta": 1e24}),  # 1e15 costmap units: no cost has it
]


@pytest.mark.parametrize("field, entry", REFUSED, ids=[f"{f}={list(e.values())[-1]!r}" for f, e in REFUSED])
def test_a_hostile_value_is_refused_naming_the_field(tmp_path, field, entry):
    p = _file(tmp_path, **entry)
    COUNTS["hostile belief values generated"] += 1
    with pytest.raises(BeliefFileError) as e:
        BeliefDB.load(p)
    msg = str(e.value)
    assert one_line_naming(msg, str(p)) and (f"types.grass.{field}" in msg or field in msg), msg
    COUNTS["hostile belief values refused naming the field"] += 1


def _edges(lo: float, hi: float) -> st.SearchStrategy[float]:
    """The limits themselves, next to them, and anything between."""
    near_lo = math.nextafter(lo, hi) if lo else sys.float_info.min  # the smallest normal above 0
    return st.one_of(st.sampled_from([lo, hi, near_lo, math.nextafter(hi, lo)]),
                     st.floats(lo, hi, allow_nan=False, allow_subnormal=False))


@st.composite
def accepted_entries(draw) -> dict:
    e = {"mean": draw(_edges(0.0, 254.0)), "std": draw(st.one_of(st.just(0.0), _edges(2.2250738585072014e-308, MAX_STD))),
         "observations": draw(st.one_of(st.sampled_from([0, MAX_COUNT, MAX_COUNT - 1]), st.integers(0, MAX_COUNT))),
         "missions": draw(st.sampled_from([0, 1, MAX_COUNT]))}
    if draw(st.booleans()):
        k = draw(_edges(*NIG_LIMITS["kappa"]))
        a = draw(_edges(*NIG_LIMITS["alpha"]))
        lo = max(NIG_LIMITS["beta"][0], MIN_SPREAD ** 2 * (a - 1.0))
        hi = min(NIG_LIMITS["beta"][1], MAX_STD ** 2 * (a - 1.0))
        b = draw(_edges(lo * (1 + 1e-12), hi * (1 - 1e-12)))
        e.update(kappa=k, alpha=a, beta=b)
    return e


def _learn(name: str, db: BeliefDB) -> BeliefDB:
    """A learner started on ``db`` fed a measurement at each end of the cost range and a bound."""
    from vegplan.learners import make_learner
    from vegplan.learners.base import BoundEvidence, PointEvidence

    lrn = make_learner(name)
    rng = np.random.default_rng(0)
    types = ("grass", "grass", "grass")
    s = lrn.start(db, types, rng)
    for ev in (PointEvidence(0, 0.0, 0.0), PointEvidence(1, 254.0, 5.0, blocked=True), BoundEvidence((2,), 0.0, 1.0)):
        s, _, _ = lrn.observe(s, ev, rng)
        costs = np.asarray(lrn.planned_costs(s), dtype=float)
        assert np.all(np.isfinite(costs)) and costs.min() >= 0.0 and costs.max() <= 254.0, costs
    return BeliefDB(lrn.beliefs(s))


@examples(120)
@given(accepted_entries())
def test_every_accepted_extreme_drives_the_learners_and_is_written_back_loadable(tmp_path_factory, entry):
    p = _file(tmp_path_factory.mktemp("b"), **entry)
    db = BeliefDB.load(p)
    COUNTS["extreme accepted belief files generated"] += 1
    from vegplan.beliefstore import SharedBeliefFile

    for name in ("explore", "paper"):
        out = _learn(name, db)
        q = p.with_name(f"{name}.json")
        out.save(q)
        again = BeliefDB.load(q)  # the writer stays inside the loader's limits
        assert again["grass"].observations in (min(entry["observations"] + k, MAX_COUNT) for k in range(4))
        shared = p.with_name(f"shared-{name}.json")  # and so does the merge of a shared file
        shared.write_bytes(p.read_bytes())
        f = SharedBeliefFile.open(shared)
        f.save(out)
        merged = BeliefDB.load(shared)
        assert merged["grass"].observations == again["grass"].observations
    COUNTS["extreme accepted belief files learnt from and written back"] += 1


CORNERS = [
    {"mean": 0.0, "std": 0.0, "observations": MAX_COUNT, "missions": MAX_COUNT},
    {"mean": 254.0, "std": MAX_STD},
    {"mean": 254.0, "std": MAX_STD, "kappa": NIG_LIMITS["kappa"][0], "alpha": NIG_LIMITS["alpha"][0],
     "beta": MAX_STD ** 2 * (NIG_LIMITS["alpha"][0] - 1.0) * (1 - 1e-12)},
    {"mean": 0.0, "std": 2.2250738585072014e-308, "kappa": NIG_LIMITS["kappa"][1], "alpha": NIG_LIMITS["alpha"][1],
     "beta": min(NIG_LIMITS["beta"][1], MAX_STD ** 2 * (NIG_LIMITS["alpha"][1] - 1.0)) * (1 - 1e-9)},
]


@pytest.mark.parametrize("learner", ["explore", "paper"])
@pytest.mark.parametrize("corner", range(len(CORNERS)))
def test_a_whole_mission_runs_on_each_corner_of_the_limits(tmp_path, learner, corner):
    from vegplan.mission import MissionConfig, run_mission

    db = BeliefDB.load(_file(tmp_path, **CORNERS[corner]))
    report = run_mission(MissionConfig("field", simulator="kinematic", beliefs=db, learner=learner,
                                       time_limit_s=60.0))
    assert report.measurements, "the mission measured nothing: the corner was not exercised"
    report.beliefs.save(tmp_path / "out.json")
    assert BeliefDB.load(tmp_path / "out.json")["grass"].observations >= min(CORNERS[corner].get("observations", 2),
                                                                             MAX_COUNT)


def test_counts_saturate_and_what_is_saved_loads(tmp_path):
    b = Belief(20.0, 15.0, MAX_COUNT, None, MAX_COUNT)
    assert b.updated(30.0).observations == MAX_COUNT
    assert Belief(1.0, 1.0, 2**70).observations == MAX_COUNT
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="observations"):
            Belief(1.0, 1.0, bad)  # type: ignore[arg-type]
    assert math.copysign(1.0, Belief(1.0, -0.0).std) == 1.0  # -0.0 is written as 0.0
    db = BeliefDB({"grass": Belief(-3.0, 5e6, 1, NIG(-3.0, 1e-9, 1.0 + 1e-12, 1e30))})  # what a learner may reach
    db.save(tmp_path / "x.json")
    got = BeliefDB.load(tmp_path / "x.json")["grass"]
    assert got.mean == 0.0 and got.std == MAX_STD and got.nig is not None
    assert got.nig.kappa == NIG_LIMITS["kappa"][0] and got.nig.alpha == NIG_LIMITS["alpha"][0]
    assert MIN_SPREAD <= got.nig.spread <= MAX_STD


@examples(100)
@given(accepted_entries(), accepted_entries(), accepted_entries())
def test_merging_any_three_accepted_files_writes_one_the_loader_accepts(tmp_path_factory, base, mine, current):
    """A shared file's save merges what this mission loaded (``base``), learnt (``mine``) and finds
    there now (``current``, another robot's): whatever the three hold within the limits, the merged
    file loads and its counts add up (saturating)."""
    from vegplan.beliefstore import SharedBeliefFile

    d = tmp_path_factory.mktemp("m")
    p = _file(d, **base)
    f = SharedBeliefFile.open(p)
    mine_db = BeliefDB.load(_file(d / "..", **mine).rename(d / "mine.json"))
    p.write_bytes(_file(d / "..", **current).read_bytes())  # another robot saved meanwhile
    f.save(mine_db)
    got = BeliefDB.load(p)["grass"]
    for key in ("observations", "missions"):
        want = min(current.get(key, 0) + max(0, mine.get(key, 0) - base.get(key, 0)), MAX_COUNT)
        assert getattr(got, key) == want, key
    COUNTS["merges of three extreme belief files written loadable"] += 1
