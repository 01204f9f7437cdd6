import json
import math

import numpy as np
import pytest

from vegplan.beliefs import Belief, BeliefDB, InstanceCosts, bayes_update
from vegplan.errors import BeliefFileError


def test_paper_worked_example():
    # prior N(250, 6), observation 254 with sigma 6/2 = 3: P = 1/36 and 1/9
    mean, std = bayes_update(250.0, 6.0, 254.0)
    assert mean == pytest.approx((250 / 36 + 254 / 9) / (1 / 36 + 1 / 9))
    assert mean == pytest.approx(253.2)
    assert std == pytest.approx(1 / math.sqrt(5 / 36)) and std == pytest.approx(2.683, abs=1e-3)


def test_explicit_observation_sigma_and_edge_cases():
    assert bayes_update(20.0, 15.0, 30.0, 15.0) == pytest.approx((25.0, 15 / math.sqrt(2)))
    assert bayes_update(20.0, 0.0, 100.0) == (20.0, 0.0)  # a certain prior does not move
    assert bayes_update(20.0, 5.0, 100.0, 0.0) == (100.0, 0.0)  # an exact observation is adopted
    with pytest.raises(ValueError, match="std"):
        bayes_update(1.0, -1.0, 2.0)
    with pytest.raises(ValueError, match="obs"):
        bayes_update(1.0, 1.0, float("nan"))


def test_floats_do_not_collapse_after_many_updates():
    # the paper's code stored beliefs as bytes and sigma reached 0 after three updates
    b = Belief(20.0, 15.0)
    for _ in range(10):
        b = b.updated(30.0)
    assert b.std > 0 and b.observations == 10
    # every update with obs_std = std/2 multiplies the precision by 5
    assert b.std == pytest.approx(15.0 / math.sqrt(5) ** 10)


def test_belief_db_roundtrip(tmp_path):
    db = BeliefDB({"grass": Belief(20.0, 15.0), "tree": Belief(250.0, 6.0)}).updated("tree", 254.0)
    p = tmp_path / "beliefs.json"
    db.save(p)
    assert BeliefDB.load(p) == db
    assert BeliefDB.load(p)["tree"].observations == 1
    assert [f.name for f in tmp_path.iterdir()] == ["beliefs.json"]  # no temporary left behind


@pytest.mark.parametrize("mutate, match", [
    (lambda d: d["types"]["grass"].pop("mean"), r"types\.grass\.mean is missing"),
    (lambda d: d["types"]["grass"].__setitem__("std", "wide"), r"types\.grass\.std must be a finite number"),
    (lambda d: d["types"]["grass"].__setitem__("std", -2), r"types\.grass\.std must be >= 0"),
    (lambda d: d.__setitem__("format", "other"), "format"),
    (lambda d: d.pop("types"), "types"),
])
def test_belief_db_malformed(tmp_path, mutate, match):
    d = BeliefDB({"grass": Belief(20.0, 15.0)}).to_json()
    mutate(d)
    p = tmp_path / "b.json"
    p.write_text(json.dumps(d))
    with pytest.raises(BeliefFileError, match=match) as e:
        BeliefDB.load(p)
    assert str(p) in str(e.value)


def test_belief_db_missing_and_not_json(tmp_path):
    with pytest.raises(BeliefFileError, match="not found"):
        BeliefDB.load(tmp_path / "nope.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(BeliefFileError, match="not valid JSON"):
        BeliefDB.load(tmp_path / "bad.json")


def test_failed_save_keeps_old_file(tmp_path, monkeypatch):
    p = tmp_path / "b.json"
    BeliefDB({"grass": Belief(1.0, 1.0)}).save(p)
    before = p.read_bytes()
    import vegplan._io as io_mod

    def boom(fd):
        raise OSError("disk full")
    monkeypatch.setattr(io_mod.os, "fsync", boom)
    with pytest.raises(OSError):
        BeliefDB({"grass": Belief(2.0, 1.0)}).save(p)
    assert p.read_bytes() == before
    assert [f.name for f in tmp_path.iterdir()] == ["b.json"]


def _db():
    return BeliefDB({"grass": Belief(20.0, 15.0), "tree": Belief(250.0, 6.0)})


def test_instances_drawn_with_generator_and_clipped():
    types = ["grass"] * 500 + ["tree"] * 500
    a = InstanceCosts.draw(_db(), types, np.random.default_rng(4))
    b = InstanceCosts.draw(_db(), types, np.random.default_rng(4))
    assert np.array_equal(a.costs, b.costs)
    assert a.costs.min() >= 0 and a.costs.max() <= 254
    assert (a.costs[:500] == 0).any()  # N(20, 15) clipped at 0
    assert a.costs[:500].mean() == pytest.approx(20.0 + 2.5, abs=2.5)
    ref = np.clip(np.random.default_rng(4).normal(20.0, 15.0), 0, 254)
    assert a.costs[0] == ref


def test_observe_fixes_updates_and_redraws():
    types = ["grass", "grass", "tree", "grass"]
    s0 = InstanceCosts.draw(_db(), types, np.random.default_rng(0))
    s1, changed = s0.observe(1, 35.0, np.random.default_rng(9))
    assert s1.costs[1] == 35.0 and s1.observed[1] and s1.std_of(1) == 0.0
    assert s1.beliefs["grass"].mean == pytest.approx(bayes_update(20.0, 15.0, 35.0)[0])
    assert s1.beliefs["tree"] == s0.beliefs["tree"]
    # untouched grass (0, 3) redrawn from the posterior with the given generator, in index order
    post = s1.beliefs["grass"]
    expect = np.clip(np.random.default_rng(9).normal(post.mean, post.std, 2), 0, 254)
    np.testing.assert_array_equal(s1.costs[[0, 3]], expect)
    assert s1.costs[2] == s0.costs[2]
    assert changed.tolist() == [0, 1, 3]
    # an observed instance is never redrawn
    s2, changed2 = s1.observe(0, 10.0, np.random.default_rng(1))
    assert s2.costs[1] == 35.0 and 1 not in changed2.tolist()
    assert s0.costs[1] != 35.0  # values are immutable: the old state is untouched


def test_observe_validation():
    s = InstanceCosts.draw(_db(), ["grass"], np.random.default_rng(0))
    with pytest.raises(IndexError):
        s.observe(3, 1.0, np.random.default_rng(0))
    with pytest.raises(ValueError):
        InstanceCosts(_db(), ("bush",), np.zeros(1))


def test_saved_file_has_the_usual_mode(tmp_path):
    import os

    p = tmp_path / "b.json"
    BeliefDB({"grass": Belief(1.0, 1.0)}).save(p)
    mask = os.umask(0)
    os.umask(mask)
    assert (p.stat().st_mode & 0o777) == (0o666 & ~mask)


def test_two_missions_saving_one_file_add_their_observations(tmp_path):
    """Two missions load one file, each fuses its own measurement, both save: the file holds both,
    with the Gaussian's precisions added (1/36 + 4/36 each: P = 9/36, mean 253 from 252 and 254)."""
    from vegplan.beliefstore import SharedBeliefFile

    p = tmp_path / "site.json"
    BeliefDB({"tree": Belief(250.0, 6.0)}).save(p)
    a, b = SharedBeliefFile.open(p), SharedBeliefFile.open(p)
    a.save(a.loaded.updated("tree", 254.0))
    b.save(b.loaded.updated("tree", 252.0))
    tree = BeliefDB.load(p)["tree"]
    assert tree.observations == 2
    assert tree.std == pytest.approx(2.0)  # precision 1/36 + 4/36 + 4/36 = 1/4
    assert tree.mean == pytest.approx((250.0 / 36 + 4 * 254.0 / 36 + 4 * 252.0 / 36) * 4)
    assert sorted(f.name for f in tmp_path.iterdir()) == ["site.json"]  # the lock file is gone


def test_saving_keeps_a_file_loadable_whatever_the_values(tmp_path):
    from vegplan.beliefs import MAX_COUNT, MAX_STD

    db = BeliefDB({"grass": Belief(300.0, 1e9, 2**70, None, 2**70)})
    db.save(tmp_path / "b.json")
    g = BeliefDB.load(tmp_path / "b.json")["grass"]
    assert (g.mean, g.std, g.observations, g.missions) == (254.0, MAX_STD, MAX_COUNT, MAX_COUNT)
