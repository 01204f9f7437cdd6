"""A belief file shared by missions run at once (several robots on one site) loses no learning.
Several writer processes at once on one file, one of them killed with ``kill -9`` while it holds
the lock: every finished writer's observations are in the final file, none lost, none counted
twice, and the merged belief is the one computed here by hand from the writers' measurements. A
``paper`` mission on an ``explore`` file keeps the NIG state and the counters; counters at 2**63 - 1
stay readable; what the file holds that a mission does not know survives."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from fractions import Fraction
from pathlib import Path

import pytest

from vegplan.beliefs import MAX_COUNT, Belief, BeliefDB, BeliefFileError
from vegplan.beliefstore import SharedBeliefFile
from vegplan.conjugate import NIG

from ..hostile import COUNTS, cli

GRASS0 = (20.0, 15.0)  # a Gaussian belief (the paper learner's)
TREE0 = NIG(240.0, 1.0, 2.0, 100.0)  # a NIG belief (the explore learner's)

WRITER = r"""
import sys, time, random
from pathlib import Path
from vegplan.beliefs import Belief, BeliefDB
from vegplan.beliefstore import SharedBeliefFile, _Lock

path, i, mode = sys.argv[1], int(sys.argv[2]), sys.argv[3]
f = SharedBeliefFile.open(path)
db = f.loaded
g, t = db["grass"], db["tree"]
n = t.nig
for y in [30.0 + i, 40.0 + 2 * i][: 1 + i % 2]:  # writer i: its own measurements of grass
    g = g.updated(y)
for y in [250.0 - i, 245.0 + i, 252.0][: 1 + i % 3]:  # and of trees
    n = n.updated(y)
mine = BeliefDB({**db, "grass": g, "tree": Belief.of_nig(n, t.observations + 1 + i % 3, t.missions + 1)})
print("loaded", flush=True)
random.seed(i)
time.sleep(random.uniform(0.0, 0.3))
if mode == "hold":  # take the lock and hang in it: killed with kill -9 there
    with _Lock(Path(path)):
        print("locked", flush=True)
        time.sleep(120)
f.save(mine)
print("saved", flush=True)
"""


def _grass_measurements(i: int) -> list[float]:
    return [30.0 + i, 40.0 + 2 * i][: 1 + i % 2]


def _tree_measurements(i: int) -> list[float]:
    return [250.0 - i, 245.0 + i, 252.0][: 1 + i % 3]


def _paper_gain(ys: list[float]) -> tuple[Fraction, Fraction]:
    """The seed paper's updates by hand: each measurement's sigma is half the prior's, so its
    precision is 4 P: ``P' = 5 P`` and ``h' = h + 4 P y`` (``h = P mean``). Returns the gain
    in ``(P, h)`` over the prior."""
    p = 1 / Fraction(GRASS0[1]) ** 2
    h = p * Fraction(GRASS0[0])
    p0, h0 = p, h
    for y in ys:
        h, p = h + 4 * p * Fraction(y), 5 * p
    return p - p0, h - h0


def _start_file(path: Path) -> None:
    BeliefDB({"grass": Belief(*GRASS0), "tree": Belief.of_nig(TREE0, 3, 1)}).save(path)
    doc = json.loads(path.read_text())
    doc["types"]["tree"]["mean"] = TREE0.mu
    doc["notes"] = {"note": "written by another tool"}  # a section this vegplan does not know
    path.write_text(json.dumps(doc))


@pytest.mark.slow
def test_concurrent_writers_and_a_kill_9_lose_and_double_no_evidence(tmp_path):
    path = tmp_path / "site.json"
    _start_file(path)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    holder = subprocess.Popen([sys.executable, "-c", WRITER, str(path), "99", "hold"], stdout=subprocess.PIPE,
                              text=True, env=env)
    assert holder.stdout.readline().strip() == "loaded" and holder.stdout.readline().strip() == "locked"
    writers = {i: subprocess.Popen([sys.executable, "-c", WRITER, str(path), str(i), "save"], stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True, env=env) for i in range(5)}
    for w in writers.values():  # each has loaded the file as it was: the base of its merge
        assert w.stdout.readline().strip() == "loaded"
    time.sleep(0.5)  # and waits for the lock
    assert all(w.poll() is None for w in writers.values())  # none wrote past the lock
    holder.send_signal(signal.SIGKILL)
    holder.wait()
    for i, w in writers.items():
        out, err = w.communicate(timeout=120)
        assert w.returncode == 0 and out.strip() == "saved", (i, err)
    COUNTS["concurrent belief writers finished, one killed with kill -9 holding the lock"] += 1

    doc = json.loads(path.read_text())
    db = BeliefDB.load(path)
    done = list(writers)
    # counts: every finished writer's, once; the killed one's not at all
    assert db["grass"].observations == sum(len(_grass_measurements(i)) for i in done)
    assert db["tree"].observations == 3 + sum(len(_tree_measurements(i)) for i in done)
    assert db["tree"].missions == 1 + len(done)
    # the Gaussian: precisions and precision-weighted means add up
    p0 = 1 / Fraction(GRASS0[1]) ** 2
    dp, dh = map(sum, zip(*(_paper_gain(_grass_measurements(i)) for i in done)))
    p, h = p0 + dp, p0 * Fraction(GRASS0[0]) + dh
    assert db["grass"].mean == pytest.approx(float(h / p), rel=1e-12)
    assert db["grass"].std == pytest.approx(float(1 / p) ** 0.5, rel=1e-12)
    # the NIG: exactly the conjugate posterior of every finished writer's measurements pooled
    ys = [y for i in done for y in _tree_measurements(i)]
    k = TREE0.kappa + len(ys)
    s1 = TREE0.kappa * TREE0.mu + sum(ys)
    s2 = 2 * TREE0.beta + TREE0.kappa * TREE0.mu ** 2 + sum(y * y for y in ys)
    nig = db["tree"].nig
    assert nig is not None
    assert (nig.kappa, nig.alpha) == (k, TREE0.alpha + len(ys) / 2)
    assert nig.mu == pytest.approx(s1 / k, rel=1e-12)
    assert nig.beta == pytest.approx((s2 - s1 * s1 / k) / 2, rel=1e-9)
    assert doc["notes"] == {"note": "written by another tool"}  # what the writers did not know survives
    assert sorted(p.name for p in tmp_path.iterdir()) == ["site.json"]  # no lock file, no temporary left


def test_two_missions_at_once_through_the_command_line(tmp_path):
    """Two ``vegplan run --beliefs`` at once (different seeds, one site): the file holds the
    observations of both."""
    b = tmp_path / "b.json"
    code, _, err = cli("run", "field", "--sim", "kinematic", "-q", "--no-plot", "--beliefs", str(b))
    assert code == 0, err
    before = BeliefDB.load(b)
    runs = [subprocess.Popen([sys.executable, "-m", "vegplan", "run", "field", "--sim", "kinematic", "-q", "--no-plot",
                              "--json", "--seed", str(seed), "--beliefs", str(b)], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True) for seed in (1, 2)]
    reports = []
    for r in runs:
        out, err = r.communicate(timeout=180)
        assert r.returncode == 0, err
        reports.append(json.loads(out))
    after = BeliefDB.load(b)
    for t in before:  # each run's own observations: the instances it measured (whenever it loaded the file)
        gained = [sum(1 for m in rep["measurements"] if m["type"] == t and not m.get("refined")) for rep in reports]
        assert after[t].observations == before[t].observations + sum(gained), t
        assert after[t].missions == before[t].missions + 2, t
    assert sum(len(rep["measurements"]) for rep in reports) > 0


def test_a_paper_mission_on_an_explore_file_keeps_its_state_and_counters(tmp_path):
    b = tmp_path / "b.json"
    for learner in ("explore", "paper"):
        code, out, err = cli("run", "field", "--sim", "kinematic", "-q", "--no-plot", "--json", "--learner", learner,
                             "--beliefs", str(b))
        assert code == 0, err
        if learner == "explore":
            explored = json.loads(b.read_text())["types"]
        else:
            paper = json.loads(out)
    final = json.loads(b.read_text())["types"]
    for t, e in explored.items():
        assert {"kappa", "alpha", "beta"} <= set(final[t]), t  # the explore learner's state is kept
        assert final[t]["missions"] >= e["missions"], t  # its counters are not lowered
        gained = paper["beliefs"][t]["observations"] - e["observations"]
        assert final[t]["observations"] == e["observations"] + max(gained, 0), t
        if gained > 0:  # the paper mission's evidence went into the NIG
            assert final[t]["kappa"] == pytest.approx(e["kappa"] + gained), t
    assert any(paper["beliefs"][t]["observations"] > explored[t]["observations"] for t in explored)


def test_counts_at_the_limit_stay_readable(tmp_path):
    b = tmp_path / "b.json"
    BeliefDB({"grass": Belief(20.0, 15.0, MAX_COUNT, None, MAX_COUNT)}).save(b)
    for learner in ("explore", "paper"):
        code, _, err = cli("run", "field", "--sim", "kinematic", "-q", "--no-plot", "--learner", learner,
                           "--beliefs", str(b))
        assert code == 0, err
        g = BeliefDB.load(b)["grass"]
        assert g.observations == MAX_COUNT and g.missions in (0, MAX_COUNT)
    doc = json.loads(b.read_text())
    doc["types"]["grass"]["observations"] = 2**63
    b.write_text(json.dumps(doc))
    code, _, err = cli("run", "field", "--sim", "kinematic", "-q", "--no-plot", "--beliefs", str(b))
    assert code == 2 and "types.grass.observations" in err and err.count("\n") == 1, err


def test_a_file_changed_into_garbage_meanwhile_is_not_merged_over(tmp_path):
    b = tmp_path / "b.json"
    BeliefDB({"grass": Belief(20.0, 15.0)}).save(b)
    f = SharedBeliefFile.open(b)
    b.write_text("{not json")  # another tool, meanwhile
    with pytest.raises(BeliefFileError, match="not valid JSON"):
        f.save(f.loaded.updated("grass", 30.0))
    assert b.read_text() == "{not json" and sorted(p.name for p in tmp_path.iterdir()) == ["b.json"]


def test_merge_rules_by_hand():
    from vegplan.beliefstore import merge_belief_files

    base = BeliefDB({"a": Belief(20.0, 15.0, 1), "b": Belief(100.0, 10.0, 0, None, 4)}).to_json()
    mine = BeliefDB({"a": Belief(20.0, 15.0, 1), "b": Belief(110.0, 5.0, 2)}).to_json()  # b: 2 obs, no missions
    current = BeliefDB({"a": Belief(25.0, 9.0, 3), "b": Belief(100.0, 10.0, 0, None, 5),
                        "c": Belief(1.0, 1.0)}).to_json()
    out = merge_belief_files(base, mine, current)["types"]
    assert out["a"] == current["types"]["a"] and out["c"] == current["types"]["c"]  # unchanged by mine: theirs
    assert out["b"]["observations"] == 2 and out["b"]["missions"] == 5  # a count mine lacks is not lowered
    p = 1 / 10.0 ** 2 + (1 / 5.0 ** 2 - 1 / 10.0 ** 2)
    assert out["b"]["std"] == pytest.approx(p ** -0.5) and out["b"]["mean"] == pytest.approx(110.0)


@pytest.mark.parametrize("planted", ["symlink", "fifo", "folder"])
def test_a_planted_lock_file_is_refused_not_followed(tmp_path, planted):
    """``.FILE.lock`` made by someone else as a symbolic link (to a file vegplan would create), a
    FIFO or a folder: the save is refused (exit 4, the report printed), nothing is created through
    it, the belief file stays as it was."""
    b = tmp_path / "b.json"
    BeliefDB({"grass": Belief(20.0, 15.0)}).save(b)
    before = b.read_bytes()
    lock = tmp_path / ".b.json.lock"
    if planted == "symlink":
        lock.symlink_to(tmp_path / "created-through-the-link")
    elif planted == "fifo":
        os.mkfifo(lock)
    else:
        lock.mkdir()
    code, out, err = cli("run", "field", "--sim", "kinematic", "-q", "--no-plot", "--beliefs", str(b))
    assert code == 4 and "scenario      field" in out and "lock file" in err and err.count("\n") == 1, err
    assert b.read_bytes() == before and not (tmp_path / "created-through-the-link").exists()


_RESISTANCE = {"cell_m": 1.0, "cells": [[3, 15, 2.0, 8.0], [4, 15, 1.5, 8.0]], "kernel": 0.5, "min_cost": 15.0,
               "origin": [0.0, 0.0], "scenario": "s"}


def test_a_site_learnt_by_one_mission_survives_a_save_of_another_that_learnt_none(tmp_path):
    """Belief files of version 4 hold what was learnt of the site (resistance cells): a mission
    that learnt some saves them; another mission, started before and learning only types, keeps
    them when it saves after (its merge writes a version-4 file the loader accepts)."""
    path = tmp_path / "b.json"
    BeliefDB({"grass": Belief(*GRASS0)}).save(path)
    first, second = SharedBeliefFile.open(path), SharedBeliefFile.open(path)
    first.save(first.loaded.updated("grass", 31.0).with_site(resistance=_RESISTANCE))
    assert json.loads(path.read_text())["version"] == 4
    second.save(second.loaded.updated("grass", 35.0))
    db = BeliefDB.load(path)
    assert db.site["resistance"]["cells"] == _RESISTANCE["cells"]
    assert db["grass"].observations == 2
