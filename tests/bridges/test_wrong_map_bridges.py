"""A robot's map that is wrong, through the bridges: `vegplan learn` keeps the resistance cells a
bag teaches (a slowdown where the map shows nothing), and `vegplan export` writes them into the
Nav2 map, lethal ones grown as the map's obstacles are. Bags are written by rosbags' own writer."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")

sys.path.insert(0, str(Path(__file__).parent))
import bagdrives as bd

from vegplan.beliefs import BeliefDB
from vegplan.cli import main

HIDDEN = bd.SCENARIO.replace('id = "grass-0"\ntype = "grass"\n', 'id = "grass-0"\ntype = "grass"\nmapped = false\n')
"""The one-zone strip whose grass zone (x 4 to 8 m, y -2 to 2 m, slowdown 0.4) the map lacks."""


@pytest.fixture(scope="module")
def learnt(tmp_path_factory: pytest.TempPathFactory) -> dict:
    d = tmp_path_factory.mktemp("hidden")
    (d / "hidden.toml").write_text(HIDDEN)
    bag = bd.write_bag(d / "drive", bd.straight_drive())
    return {"dir": d, "scenario": d / "hidden.toml", "bag": bag}


def _cells(beliefs: BeliefDB) -> dict[tuple[int, int], float]:
    res = beliefs.site["resistance"]
    return {(int(c[0]), int(c[1])): float(c[2]) for c in res["cells"]}


def test_learn_keeps_the_cells_of_a_patch_the_map_lacks(learnt, capsys):
    """The drive touches no mapped obstacle, yet the bag taught something: the beliefs are
    written, the text and the JSON say so, and the cells whose 1 m square the robot's centre
    crossed wholly inside the slowed stretch (x 4 - 0.5 to 8 + 0.5 m: the footprint's half
    length) cost 254 x 0.4."""
    out = learnt["dir"] / "b.json"
    assert main(["learn", str(learnt["bag"]), "--scenario", str(learnt["scenario"]), "--beliefs", str(out)]) == 0
    text = capsys.readouterr().out
    assert "the path never touched the map's obstacles\n" in text and "nothing learnt" not in text
    beliefs = BeliefDB.load(out)
    cells = _cells(beliefs)
    # cell (i, j) spans x in [-2 + i, -1 + i): x 4..8 are i = 6..9; the robot drives at y = 0 (j = 5)
    for i in range(6, 10):
        assert cells[(i, 5)] == pytest.approx(254.0 * 0.4, abs=1e-6)
    assert all(c == 0.0 for (i, _), c in cells.items() if i <= 4 or i >= 11)  # clear of the stretch: free
    costly = sum(c >= beliefs.site["resistance"]["min_cost"] for c in cells.values())
    assert f"map learnt    {costly} resistance cells where no mapped vegetation explains a slowdown" in text
    assert beliefs["grass"].mean == 20.0  # the type was never measured: the map has no grass here
    assert main(["learn", str(learnt["bag"]), "--scenario", str(learnt["scenario"]), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["learnt"] is True and d["touched"] is False and d["measurements"] == []
    assert d["map_learnt"] == {"resistance_cells": costly, "held_cells": 0, "apart": {}}
    learnt["beliefs"] = out


def test_the_same_patch_on_the_map_is_a_measurement_not_cells(learnt, tmp_path):
    from vegplan.bridges.bag import learn_from_bags

    p = tmp_path / "one_zone.toml"
    p.write_text(bd.SCENARIO)
    r = learn_from_bags([learnt["bag"]], p)
    assert r.measurements and all(abs(m.slowdown - 0.4) < 1e-9 for m in r.measurements)
    assert r.map_learnt["resistance_cells"] == 0


def test_export_writes_the_learnt_cells_into_the_nav2_map(learnt, capsys):
    """The exported map's cells in the learnt stretch read back at the cells' cost (through the
    PGM's quantisation), free without the beliefs; the paper learner, which learns no cells,
    does not paint them."""
    from vegplan.bridges.nav2 import round_trip_cost
    from vegplan.maps.nav2 import read_nav2_map

    if "beliefs" not in learnt:
        pytest.skip("needs the beliefs of the test before")
    d = learnt["dir"]

    texts = []

    def exported(*extra: str) -> np.ndarray:
        out = d / ("x" + str(len(list(d.iterdir()))))
        assert main(["export", str(learnt["scenario"]), "-o", str(out), *extra]) == 0
        texts.append(capsys.readouterr().out)
        return read_nav2_map(out / "map.yaml").costs

    # row 50: y = 0.05 m; columns 60..99: x = 4.05..7.95 m (origin (-2, -5), 0.1 m cells)
    with_cells = exported("--beliefs", str(learnt["beliefs"]))
    without = exported()
    paper = exported("--beliefs", str(learnt["beliefs"]), "--learner", "paper")
    want = float(round_trip_cost(254.0 * 0.4))
    assert np.allclose(with_cells[50, 60:100], want) and want > 90.0
    assert without[50, 60:100].max() == 0.0 and paper[50, 60:100].max() == 0.0
    costly = BeliefDB.load(learnt["beliefs"]).site["resistance"]
    n = sum(c[2] >= costly["min_cost"] for c in costly["cells"])
    assert f"learnt   {n} resistance cells painted in (slowdowns where the map shows no vegetation)" in texts[0]
    assert "learnt " not in texts[1] and "learnt " not in texts[2]


def test_a_lethal_cell_is_grown_by_the_footprint_radius_in_the_export(tmp_path):
    """A held robot's lethal cell, painted by :func:`paint_learnt_cells`: every costmap cell whose
    centre lies within the grow radius of the cell's 1 m square is lethal (brute force over the
    centres), the cells beyond keep the kernel's spread (half the cost) or nothing."""
    from vegplan.bridges.nav2 import export_costmap
    from vegplan.learners.resistance import ResistanceCells
    from vegplan.scenario import load_scenario

    p = tmp_path / "s.toml"
    p.write_text(bd.SCENARIO)
    sc = load_scenario(p)
    cells = ResistanceCells(1.0, (-2.0, -5.0), {(14, 5): (254.0, 8.0)}, 0.5, 254.0 * 0.06, sc.name)
    beliefs = sc.prior_beliefs().with_site(resistance=cells.to_json())
    grow = float(sc.footprint_radius)
    cm = export_costmap(sc, beliefs=beliefs)
    bare = export_costmap(sc)
    f = cm.field
    rows, cols = f.shape
    ys = f.origin[1] + (np.arange(rows) + 0.5) * f.resolution
    xs = f.origin[0] + (np.arange(cols) + 0.5) * f.resolution
    lx, ly = -2.0 + 14, -5.0 + 5
    dx = np.maximum(np.maximum(lx - xs, xs - (lx + 1.0)), 0.0)[None, :]
    dy = np.maximum(np.maximum(ly - ys, ys - (ly + 1.0)), 0.0)[:, None]
    near = np.hypot(dx, dy) <= grow
    costs = f.costs
    assert near.sum() > 100 and np.all(costs[near] == 254.0)
    far = ~near & (bare.field.costs == 0.0)
    assert set(np.unique(costs[far])) <= {0.0, 127.0}
    assert math.isclose(float(costs[far].max()), 127.0)  # a neighbour cell, planned at kernel x 254
    inflate_off = export_costmap(sc, beliefs=beliefs, inflate=False)
    square = (dx <= 0) & (dy <= 0)
    assert np.all(inflate_off.field.costs[square] == 254.0)
    assert not np.any(inflate_off.field.costs[~square & near & (bare.field.costs == 0.0)] == 254.0)


@pytest.mark.parametrize("inflate", [True, False])
def test_the_live_node_starts_from_the_exported_grid_with_learnt_cells(tmp_path, inflate):
    """The ROS 2 node's first grid, from beliefs with learnt cells (a lethal one and a costly
    one), equals the export's cell for cell, inflated and as drawn."""
    from vegplan.bridges.nav2 import export_costmap, occupancy_from_cost
    from vegplan.bridges.ros2 import TopicLearner
    from vegplan.learners.resistance import ResistanceCells
    from vegplan.scenario import load_scenario

    p = tmp_path / "s.toml"
    p.write_text(bd.SCENARIO)
    sc = load_scenario(p)
    cells = ResistanceCells(1.0, (-2.0, -5.0), {(14, 5): (254.0, 8.0), (3, 2): (90.0, 12.0)}, 0.5, 254.0 * 0.06,
                            sc.name)
    beliefs = sc.prior_beliefs().with_site(resistance=cells.to_json())
    node = TopicLearner(sc, lambda key, data: None, beliefs=beliefs, inflate=inflate)
    want = export_costmap(sc, beliefs=beliefs, inflate=inflate).field.costs
    assert np.array_equal(node.costmap.field.costs, want)
    assert (want == 254.0).sum() > (export_costmap(sc, inflate=inflate).field.costs == 254.0).sum()
    assert np.array_equal(node._grid.occ, occupancy_from_cost(want, 250.0))


def test_the_learning_picture_shows_the_cells(learnt, tmp_path):
    """`vegplan learn --plot` draws the learnt cells, as the mission picture does: one square per
    costly cell (counted from the beliefs' JSON), under the legend's "learnt resistance cells"."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    from vegplan.bridges.bag import learn_from_bags
    from vegplan.plot.learn import plot_learning

    r = learn_from_bags([learnt["bag"]], learnt["scenario"])
    res = r.beliefs.site["resistance"]
    want = sum(c[2] >= res["min_cost"] for c in res["cells"])
    seen: list[tuple[list[str], int]] = []
    orig = plt.Axes.legend

    def spy(self, *a, **k):
        seen.append((self.get_legend_handles_labels()[1],
                     sum(isinstance(p, Rectangle) and p.get_facecolor()[:3] == (1.0, 0x6F / 255, 0.0)
                         for p in self.patches)))
        return orig(self, *a, **k)

    plt.Axes.legend = spy
    try:
        plot_learning(tmp_path / "l.png", r)
    finally:
        plt.Axes.legend = orig
    field = [(labels, n) for labels, n in seen if "learnt resistance cells" in labels]
    assert len(field) == 1 and want >= 4 and field[0][1] == want


def test_a_second_drive_that_finds_the_patch_costlier_is_kept(learnt, tmp_path, capsys):
    """After rain the hidden patch slows the robot twice as much (0.8): a second `vegplan learn`
    on the same belief file changes the cells' costs but not their number, and must write them:
    the cells wholly inside go to the pooled mean of both drives, (0.4 n1 + 0.8 n2) / (n1 + n2)."""
    beliefs = tmp_path / "b.json"
    scenario = str(learnt["scenario"])
    assert main(["learn", str(learnt["bag"]), "--scenario", scenario, "--beliefs", str(beliefs)]) == 0
    first = BeliefDB.load(beliefs)
    n1 = {(int(c[0]), int(c[1])): c[3] for c in first.site["resistance"]["cells"]}
    wet = bd.write_bag(tmp_path / "wet", bd.straight_drive(inside=0.2, t0=1_700_000_100.0))
    capsys.readouterr()
    assert main(["learn", str(wet), "--scenario", scenario, "--beliefs", str(beliefs)]) == 0
    assert "nothing learnt" not in capsys.readouterr().out
    second = BeliefDB.load(beliefs)
    cells = {(int(c[0]), int(c[1])): (c[2], c[3]) for c in second.site["resistance"]["cells"]}
    for i in range(6, 10):
        cost, n = cells[(i, 5)]
        n2 = n - n1[(i, 5)]
        assert n2 > 0 and cost == pytest.approx(254.0 * (0.4 * n1[(i, 5)] + 0.8 * n2) / n, abs=1e-6)
    assert len([c for c in cells.values() if c[0] > 0]) == len([c for c in first.site["resistance"]["cells"] if c[2] > 0])
