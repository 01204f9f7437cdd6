"""Resistance cells (slowdowns no mapped obstacle explains), the shifted-map estimate, and the
belief file's site section (version 4)."""

import json
import math

import numpy as np
import pytest

from vegplan import costmap_for, load_scenario
from vegplan.beliefs import Belief, BeliefDB
from vegplan.errors import BeliefFileError
from vegplan.learners.resistance import LETHAL_CELL, ResistanceCells, ResistanceLearner
from vegplan.mission import MissionConfig, run_mission
from vegplan.scenario import parse_scenario

BOUNDS = (0.0, 0.0, 20.0, 6.0)


def _drive(learner, x0, x1, y, slowdown, t0=0.0, dt=0.05, clear=True):
    """Feed samples along y at 1 m/s from x0 to x1 with a constant slowdown; the changes."""
    changed = {}
    t, x = t0, x0
    while x < x1:
        changed.update(learner.feed(t, x, y, 0.0, 1.0, slowdown, clear))
        t += dt
        x += dt
    return changed, t


def test_a_slowed_stretch_becomes_costly_cells_and_their_neighbours_half():
    r = ResistanceLearner(BOUNDS)
    changed, _ = _drive(r, 2.0, 6.0, 3.5, 0.3)
    # settle 0.6 s: samples from x = 2.6 m; cells 2 (x in [2, 3)) to 5 get 8 or more samples
    cost = 254.0 * 0.3
    assert r.planned[(3, 3)] == pytest.approx(cost) and r.planned[(5, 3)] == pytest.approx(cost)
    assert r.planned[(4, 4)] == pytest.approx(0.5 * cost) and r.planned[(4, 2)] == pytest.approx(0.5 * cost)
    assert (3, 3) in changed and (4, 4) in changed
    # the cell of the first 0.4 m of samples (x 2.6-3.0, 8 samples) counts too; none before it
    assert (1, 3) not in r.cells.cells and r.cells.own_cost((2, 3)) == pytest.approx(cost)


def test_free_ground_noise_is_no_resistance_and_unsteady_or_covered_samples_count_for_nothing():
    r = ResistanceLearner(BOUNDS)
    rng = np.random.default_rng(0)
    t = 0.0
    for k in range(300):
        r.feed(t, 1.0 + 0.05 * k, 3.5, 0.0, 1.0, float(abs(rng.normal(0.0, 0.02))), True)
        t += 0.05
    assert all(v == 0.0 for v in r.planned.values()) and len(r.cells.free) > 5
    assert len(r.cells) == 0 and r.cells.to_json()["cells"] == []  # measured free: not written
    r2 = ResistanceLearner(BOUNDS)
    _drive(r2, 2.0, 6.0, 3.5, None)           # not steady
    _drive(r2, 2.0, 6.0, 3.5, 0.5, 20.0, clear=False)   # a mapped obstacle under the footprint
    assert r2.samples == 0 and not r2.planned


def test_held_with_nothing_mapped_makes_the_cell_ahead_lethal():
    r = ResistanceLearner(BOUNDS)
    changed = {}
    for k in range(40):  # commanded 1 m/s, not moving, facing +y
        changed.update(r.feed(0.05 * k, 5.5, 2.5, math.pi / 2, 1.0, None, True))
    assert r.planned[(5, 3)] == LETHAL_CELL and changed[(5, 3)] == LETHAL_CELL
    assert r.held_points[0] == pytest.approx((5.5, 3.2))


def test_grid_cells_are_the_costmap_cells_whose_centres_lie_in_the_cell():
    r = ResistanceLearner(BOUNDS)
    flat, val = r.grid_cells({(2, 1): 50.0}, (30, 100), 0.2, (0.0, 0.0))
    rows, cols = np.divmod(flat, 100)
    assert sorted(set(cols)) == list(range(10, 15)) and sorted(set(rows)) == list(range(5, 10))
    assert len(flat) == 25 and np.all(val == 50.0)


def test_costmap_resistance_is_a_layer_under_the_obstacles():
    s = load_scenario("field")
    cm = costmap_for(s, [50.0] * len(s.obstacles))
    under = cm.cells[0][:2]
    free = np.flatnonzero(cm.field.costs.reshape(-1) == 0)[:2]
    ch = cm.set_resistance(np.concatenate([under, free]), [80.0, 20.0, 100.0, 254.0])
    c = cm.field.costs.reshape(-1)
    assert list(c[under]) == [80.0, 50.0] and list(c[free]) == [100.0, 254.0]
    assert len(ch) == 3  # the cell kept at its obstacle's 50 did not change
    m = cm.field.multipliers.reshape(-1)
    assert m[free[0]] == pytest.approx(254.0 / 154.0) and math.isinf(m[free[1]])
    cm.update([10.0] * len(s.obstacles))  # the obstacles get cheaper: the layer stays under them
    assert list(c[under]) == [80.0, 20.0] and list(c[free]) == [100.0, 254.0]
    cm.set_resistance(np.concatenate([under, free]), [0.0] * 4)
    assert list(c[under]) == [10.0, 10.0] and list(c[free]) == [0.0, 0.0] and cm.static_costs is None
    with pytest.raises(ValueError, match="resistance costs must be finite and in"):
        cm.set_resistance([0], [300.0])


CORRIDOR = {"bounds": {"xmin": 0, "ymin": 0, "xmax": 20, "ymax": 6}, "resolution": 0.2, "start": {"x": 1, "y": 3},
            "goal": {"x": 19, "y": 3},
            "types": {"bush": {"prior_mean": 120, "prior_std": 20, "true_slowdown_mean": 0.5}}}


def test_an_unmapped_patch_is_learnt_kept_and_avoided_the_next_mission():
    """A bush patch (slowdown 0.5: 127 costmap units) the map does not show, across most of a
    corridor: the first mission is slowed in it and learns its cells; the second, starting from
    the belief file, plans round it from the start and is within 3 % of the oracle."""
    s = parse_scenario({**CORRIDOR, "obstacles": [{"id": "hidden", "type": "bush", "mapped": False,
                                                   "polygon": [[8, 0], [12, 0], [12, 4], [8, 4]]}]}, "corridor")
    cfg = dict(simulator="kinematic", seed=0)
    oracle = run_mission(MissionConfig(s, baseline="oracle", **cfg)).time_driven_s
    first = run_mission(MissionConfig(s, **cfg))
    cells = ResistanceCells.from_json(first.beliefs.site["resistance"])
    inside = [c for k, (c, n) in cells.cells.items() if 8 <= cells.centre(k)[0] <= 12 and cells.centre(k)[1] < 4]
    assert len(inside) >= 4 and all(abs(c - 127.0) < 15.0 for c in inside)
    again = BeliefDB.from_json(json.loads(json.dumps(first.beliefs.to_json())))
    second = run_mission(MissionConfig(s, beliefs=again, **cfg))
    assert first.time_driven_s > 1.1 * oracle and second.time_driven_s < 1.03 * oracle
    # paper learns no resistance: its beliefs have no site section
    assert not run_mission(MissionConfig(s, learner="paper", **cfg)).beliefs.site


def test_belief_file_version_4_site_round_trip_and_errors(tmp_path):
    cells = ResistanceCells(1.0, (0.0, 0.0), {(2, 3): (76.2, 9.0), (5, 1): (254.0, 8.0)}, scenario="corridor")
    db = BeliefDB({"bush": Belief(120.0, 20.0, 2)}, site={"resistance": cells.to_json()})
    data = db.to_json()
    assert data["version"] == 4 and data["site"]["resistance"]["cells"] == [[2, 3, 76.2, 9.0], [5, 1, 254.0, 8.0]]
    p = tmp_path / "b.json"
    db.save(p)
    back = BeliefDB.load(p)
    assert back == db and ResistanceCells.from_json(back.site["resistance"]) == cells
    assert BeliefDB({"bush": Belief(120.0, 20.0)}).to_json()["version"] == 3  # types alone: as before
    bad = [({"site": {"resistance": {**cells.to_json(), "cells": [[1, 2, 300.0, 1]]}}},
            r"b.json: site.resistance.cells\[0\]: must be a finite number in \[0, 254\], got 300.0"),
           ({"site": {"resistance": {**cells.to_json(), "cells": [[1.5, 2, 3.0, 1]]}}},
            r"site.resistance.cells\[0\]: must be \[i, j, cost, samples\] with integer i, j"),
           ({"site": {"weather": 1}}, r"b.json: site: unknown fields \['weather'\]"),
           ({"site": []}, r"b.json: field 'site' must be an object"),
           ({"site": {}, "version": 3}, r"b.json: field 'site' needs version 4, the file says 3"),
           ({"site": {"apart": {"b1": {"type": "bush"}}}}, r"site.apart.'b1': must be")]
    for extra, message in bad:
        p.write_text(json.dumps({**data, **extra}))
        with pytest.raises(BeliefFileError, match=message):
            BeliefDB.load(p)


def _observe_all(learner, state, pairs):
    from vegplan.learners.base import PointEvidence

    rng = np.random.default_rng(0)
    for i, y in pairs:
        state, _, _ = learner.observe(state, PointEvidence(i, y, 1.0, samples=100), rng)
    return state


def test_a_mislabelled_instance_is_learnt_apart_and_does_not_drag_its_type():
    """A bush mapped as grass (120) measured first, then three grass patches near 30: the type's
    mean is the precision-weighted one of the prior (20, worth 0.25), the three and the bush at
    ``apart_weight`` 0.05 (their own gated weights are small beside them), within a unit of 30.6;
    the bush keeps 120; the unmeasured grass is planned near 30. Without the robust update the
    bush drags grass to 51."""
    from vegplan.learners.explore import ExploreLearner

    pairs = [(3, 120.0), (0, 30.0), (1, 32.0), (2, 28.0)]
    out = {}
    for opts in ({}, {"apart_cost": 0.0}):
        lr = ExploreLearner(**opts)
        st = _observe_all(lr, lr.start(BeliefDB({"grass": Belief(20.0, 15.0)}), ["grass"] * 5,
                                       np.random.default_rng(0)), pairs)
        out[bool(opts)] = (lr.beliefs(st)["grass"].mean, lr.planned_costs(st), lr.apart(st))
    mean, costs, apart = out[False]
    assert mean == pytest.approx((0.25 * 20 + 90 + 0.05 * 120) / 3.3, abs=1.0)
    assert apart == {3: 120.0} and costs[3] == 120.0 and abs(costs[4] - 30.0) < 3.0
    assert out[True][0] > 45.0 and out[True][2] == {}


def test_a_carried_belief_the_mission_keeps_contradicting_is_discounted():
    """Grass carried at 30 from 20 measurements; after rain three patches measure 55: after the
    second surprise the carried belief counts as a prior of 0.25 measurements, so the mean moves
    to near the new measurements (the untouched patches planned there); never discounting, it
    stays near 30."""
    from vegplan.conjugate import NIG
    from vegplan.learners.explore import ExploreLearner

    carried = BeliefDB({"grass": Belief.of_nig(NIG(30.0, 20.0, 12.0, 25.0 * 11.0), 20, 4)})
    pairs = [(0, 55.0), (1, 56.0), (2, 54.0)]
    res = {}
    for opts in ({}, {"discount_after": 0}):
        lr = ExploreLearner(**opts)
        st = _observe_all(lr, lr.start(carried, ["grass"] * 5, np.random.default_rng(0)), pairs)
        res[bool(opts)] = (lr.beliefs(st)["grass"].mean, lr.planned_costs(st)[4], st.discounted)
    assert res[False][0] > 50.0 and res[False][1] > 45.0 and res[False][2] == {"grass"}
    assert res[True][0] < 35.0 and res[True][2] == frozenset()
    # a scenario's prior (worth 0.25) is not carried evidence: nothing to discount
    lr = ExploreLearner()
    st = _observe_all(lr, lr.start(BeliefDB({"grass": Belief(30.0, 5.0)}), ["grass"] * 5,
                                   np.random.default_rng(0)), pairs)
    assert st.discounted == frozenset()


def test_a_held_robots_lethal_cell_is_grown_by_the_footprint_radius():
    """A 1 m cell learnt lethal (a held robot's) on a 0.1 m grid: with ``grow_m`` = 0.35 m the
    costmap cells whose centres lie within 0.35 m of its square are lethal too (counted against
    the distance of each centre to the square, computed here), the others keep their own cell's
    cost; without ``grow_m``, or with no lethal cell, only the changed cells' own centres."""
    r = ResistanceLearner((0.0, 0.0, 10.0, 10.0))
    changed = r.mark_held(4.3, 5.5, 0.0)  # front at (5.0, 5.5): cell (5, 5)
    assert r.planned[(5, 5)] == LETHAL_CELL
    flat, cost = r.grid_cells({(5, 5): LETHAL_CELL}, (100, 100), 0.1, (0.0, 0.0))
    assert len(flat) == 100 and set(cost) == {LETHAL_CELL}
    flat, cost = r.grid_cells(changed, (100, 100), 0.1, (0.0, 0.0), grow_m=0.35)
    got = dict(zip(flat.tolist(), cost.tolist()))
    for row in range(40, 71):
        for col in range(40, 71):
            x, y = (col + 0.5) * 0.1, (row + 0.5) * 0.1
            d = math.hypot(max(5.0 - x, x - 6.0, 0.0), max(5.0 - y, y - 6.0, 0.0))
            k = row * 100 + col
            if d <= 0.35 - 1e-9:
                assert got.get(k) == LETHAL_CELL, (x, y)
            elif d > 0.35 + 1e-9 and k in got:
                assert got[k] == r.planned.get((int(x), int(y)), 0.0), (x, y)
    right = ResistanceLearner((0.0, 0.0, 10.0, 10.0))
    flat, _ = right.grid_cells({(5, 5): 50.0}, (100, 100), 0.1, (0.0, 0.0), grow_m=0.35)
    assert len(flat) == 100
