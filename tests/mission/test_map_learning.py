"""Missions on maps that are wrong: what is learnt shows in the picture, the recording and the
belief file."""

import json

import pytest

from vegplan.mission import MissionConfig, iter_mission
from vegplan.scenario import parse_scenario

TYPES = {"grass": {"prior_mean": 20, "prior_std": 10, "true_slowdown_mean": 0.1},
         "bush": {"prior_mean": 120, "prior_std": 20, "true_slowdown_mean": 0.5}}


def _band(x, t, **extra):
    return {"type": t, "polygon": [[x, 0], [x + 1.5, 0], [x + 1.5, 6], [x, 6]], **extra}


def corridor():
    """Bands across a corridor the robot must cross: grass, grass, grass, a bush the map calls
    grass, and a bush patch the map does not show."""
    return parse_scenario({"bounds": {"xmin": 0, "ymin": 0, "xmax": 24, "ymax": 6}, "resolution": 0.2,
                           "start": {"x": 1, "y": 3}, "goal": {"x": 23, "y": 3}, "types": TYPES,
                           "obstacles": [_band(3, "grass", id="g1"), _band(6, "grass", id="g2"),
                                         _band(9, "grass", id="g3"), _band(12, "bush", id="b1", mapped_as="grass"),
                                         {"id": "hidden", "type": "bush", "mapped": False,
                                          "polygon": [[16, 0], [19, 0], [19, 6], [16, 6]]}]}, "corridor")


@pytest.fixture(scope="module")
def ended():
    events = list(iter_mission(MissionConfig(corridor(), simulator="kinematic", seed=0)))
    return events


def test_the_mislabelled_bush_is_learnt_apart_and_the_hidden_patch_as_cells(ended):
    report = ended[-1].report
    site = report.beliefs.site
    assert set(site["apart"]) == {"b1"} and site["apart"]["b1"]["type"] == "grass"
    assert site["apart"]["b1"]["cost"] == pytest.approx(127.0, abs=15.0)
    assert report.beliefs["grass"].mean < 40.0  # the bush did not drag grass (true 25.4)
    cells = [(i, j, c) for i, j, c, n in site["resistance"]["cells"] if c >= site["resistance"]["min_cost"]]
    assert cells and all(15 <= i <= 19 for i, _, _ in cells)
    inner = [c for i, _, c in cells if 16 <= i <= 18]
    assert inner and all(abs(c - 127.0) < 20.0 for c in inner)


def test_the_picture_and_the_recording_show_them(ended, tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from vegplan.bridges.record import record_mission
    from vegplan.plot.mission import plot_mission

    ev = ended[-1]
    png = tmp_path / "m.png"
    plot_mission(png, corridor(), ev.costmap.field, ev.report)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    import matplotlib.pyplot as plt

    labels = set()
    orig = plt.Axes.legend

    def spy(self, *a, **k):
        labels.update(self.get_legend_handles_labels()[1])
        return orig(self, *a, **k)

    plt.Axes.legend = spy
    try:
        plot_mission(tmp_path / "m2.png", corridor(), ev.costmap.field, ev.report)
    finally:
        plt.Axes.legend = orig
    assert {"not in the map", "learnt resistance cells", "learnt apart from its type"} <= labels
    out = tmp_path / "m.mcap"
    for _ in record_mission(iter_mission(MissionConfig(corridor(), simulator="kinematic", seed=0)), out):
        pass
    with open(out, "rb") as fh:
        msgs = [m for _, _, _, m in make_reader(fh, decoder_factories=[DecoderFactory()])
                .iter_decoded_messages(topics=["/map_learning"])]
    assert len(msgs) == 1
    ns = [m.ns for m in msgs[0].markers]
    assert ns.count("apart") == 1 and ns.count("resistance") == len(
        [c for c in ev.report.beliefs.site["resistance"]["cells"] if c[2] >= ev.report.beliefs.site["resistance"]
         ["min_cost"]])
    label = next(m.text for m in msgs[0].markers if m.ns == "apart_label")
    assert label.startswith("mapped grass, learnt ")


def test_the_report_and_the_run_text_say_where_the_map_was_wrong(ended, tmp_path, capsys):
    """``MissionReport.map_learnt`` counts the belief file's costly cells and its instances apart,
    counted here from the raw JSON; ``vegplan run`` says them in a line each, and its ``--json``
    carries them. A right map learns none and says nothing of it."""
    import json

    from vegplan.cli import main
    from vegplan.generate import write_scenario

    report = ended[-1].report
    site = json.loads(json.dumps(dict(report.beliefs.site)))
    res = site["resistance"]
    costly = [c[2] for c in res["cells"] if c[2] >= res["min_cost"]]
    want = {"resistance_cells": len(costly), "held_cells": sum(c >= 254.0 for c in costly),
            "apart": {"b1": {"type": "grass", "cost": site["apart"]["b1"]["cost"]}}}
    assert want["resistance_cells"] >= 3
    assert report.map_learnt == want
    assert json.loads(json.dumps(report.to_dict()))["map_learnt"] == want
    path = tmp_path / "corridor.toml"
    write_scenario(path, corridor())
    assert main(["run", str(path), "--sim", "kinematic", "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert f"map learnt    {len(costly)} resistance cells where no mapped vegetation explains a slowdown" in out
    assert f"learnt apart  1 obstacle unlike its mapped type: b1 (grass on the map) {want['apart']['b1']['cost']:.1f}" in out
    right = parse_scenario({"bounds": {"xmin": 0, "ymin": 0, "xmax": 24, "ymax": 6}, "resolution": 0.2,
                            "start": {"x": 1, "y": 3}, "goal": {"x": 23, "y": 3}, "types": TYPES,
                            "obstacles": [_band(3, "grass"), _band(12, "bush")]}, "right")
    write_scenario(path, right)
    assert main(["run", str(path), "--sim", "kinematic", "--no-plot", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["map_learnt"] == {"resistance_cells": 0, "held_cells": 0, "apart": {}}
    assert main(["run", str(path), "--sim", "kinematic", "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert "map learnt" not in out and "learnt apart" not in out


def test_a_campaign_whose_costs_jump_moves_the_carried_belief():
    """Four missions through grass bands, the beliefs carried; from the third, after rain, grass
    costs 2.5 times as much (slowdown 0.25, 63.5 costmap units). The belief carried through the
    jump mission is discounted there and ends within 10 units of the new cost; never discounting,
    it lags behind."""
    import dataclasses

    from vegplan.mission import run_mission

    base = parse_scenario({"bounds": {"xmin": 0, "ymin": 0, "xmax": 24, "ymax": 6}, "resolution": 0.2,
                           "start": {"x": 1, "y": 3}, "goal": {"x": 23, "y": 3}, "types": TYPES,
                           "obstacles": [_band(x, "grass", id=f"g{x}") for x in (3, 6, 9, 12, 15, 18)]}, "bands")
    wet = dataclasses.replace(base, types={**base.types, "grass": dataclasses.replace(
        base.types["grass"], true_slowdown_mean=0.25)})
    means = {}
    for opts in ({}, {"discount_after": 0}):
        beliefs = None
        for s in (base, base, wet, wet):
            r = run_mission(MissionConfig(s, simulator="kinematic", seed=0, beliefs=beliefs, learner_options=opts))
            beliefs = r.beliefs
        means[bool(opts)] = beliefs["grass"].mean
    assert abs(means[False] - 63.5) < 10.0
    assert means[True] < means[False] - 5.0


SHIFTED = """\
name = "shifted"
resolution = 0.2
[bounds]
xmin = 0
ymin = 0
xmax = 30
ymax = 6
[start]
x = 1
y = 3
[goal]
x = 29
y = 3
[map]
offset = [0.8, 0.0]
[types.grass]
prior_mean = 20
prior_std = 10
true_slowdown_mean = 0.25
""" + "".join(f"""
[[obstacles]]
id = "g{k}"
type = "grass"
polygon = [[{x}, 0], [{x + 2}, 0], [{x + 2}, 6], [{x}, 6]]
""" for k, x in enumerate((4, 9, 14, 19, 24)))


def test_a_shifted_map_is_estimated_and_reported(tmp_path, capsys):
    """Five grass bands across a corridor, the map 0.8 m east of the world (``[map] offset``):
    the robot is slowed 0.8 m before each mapped band and not in its last 0.8 m. The report
    carries the shift it estimated (within a candidate step of 0.125 m), in its JSON, in ``vegplan
    run``'s text and in the picture's title; the same corridor with its map right reports none."""
    import json

    import matplotlib.pyplot as plt

    from vegplan.cli import main
    from vegplan.plot.mission import plot_mission
    from vegplan.scenario import load_scenario

    path = tmp_path / "shifted.toml"
    path.write_text(SHIFTED)
    scenario = load_scenario(path)
    assert scenario.map_offset == (0.8, 0.0)
    ev = list(iter_mission(MissionConfig(scenario, simulator="kinematic", seed=0)))[-1]
    assert ev.report.reached
    dx, dy = ev.report.map_offset
    assert abs(dx - 0.8) <= 0.125 and abs(dy) <= 0.125
    assert json.loads(json.dumps(ev.report.to_dict()))["map_offset_m"] == [dx, dy]
    titles = []
    orig = plt.Figure.suptitle

    def spy(self, t, *a, **k):
        titles.append(t)
        return orig(self, t, *a, **k)

    plt.Figure.suptitle = spy
    try:
        plot_mission(tmp_path / "m.png", scenario, ev.costmap.field, ev.report)
    finally:
        plt.Figure.suptitle = orig
    assert titles == [f"shifted - map shifted by ({dx:.2f}, {dy:.2f}) m (estimated, moved back)"]
    assert main(["run", str(path), "--sim", "kinematic", "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert f"map shifted   ({dx:.2f}, {dy:.2f}) m estimated, map moved back  (scenario's [map] offset (0.80, 0.00) m)" in out
    assert main(["run", str(path), "--sim", "kinematic", "--no-plot", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["map_offset_m"] == [dx, dy]
    path.write_text(SHIFTED.replace("offset = [0.8, 0.0]", "offset = [0.0, 0.0]"))
    right = list(iter_mission(MissionConfig(load_scenario(path), simulator="kinematic", seed=0)))[-1].report
    assert right.reached and right.map_offset is None and "map_offset_m" not in right.to_dict()
    assert main(["run", str(path), "--sim", "kinematic", "--no-plot"]) == 0
    assert "map shifted" not in capsys.readouterr().out


@pytest.mark.parametrize("seed, prior, belts", [(10205, "optimistic", 3), (10164, "swapped", 0), (9041, "optimistic", 3)])
def test_a_robot_held_by_a_trunk_its_shifted_map_puts_elsewhere_goes_round(seed, prior, belts):
    """Generated fields with their map shifted 1 m (``--map-errors offset=1.0``). In the first
    the robot is held on a grass patch, grass felt passable before: with the type condemned
    (its belief 254) every grass belt across the way was lethal and there was no path. In the
    second it is held inside a bush it already measured, where the meter reports no block: it
    stayed there until it was stuck. In the third it is held by a rock its map puts 1 m away,
    beside the robot, grown round: it backed off into the same rock until it was stuck, and once
    the cell ahead was lethal and grown by the footprint radius it was enclosed within 1.5 m.
    All now learn the cell past the robot's front lethal, which lies on a solid of the world, and
    reach the goal; no grass patch is measured blocked."""
    import shapely

    from vegplan.generate import MapErrors, generate_scenario
    from vegplan.learners.resistance import ResistanceCells

    s = generate_scenario(seed, size_m=(40.0, 30.0), density=9.0, priors=prior, belts=belts,
                          map_errors=MapErrors(offset=1.0))
    assert s.map_offset != (0.0, 0.0)
    r = list(iter_mission(MissionConfig(s, simulator="kinematic", seed=0, time_limit_s=400.0)))[-1].report
    assert r.reached, r.end
    assert not [m for m in r.measurements if m["blocked"] and m["type"] == "grass"]  # grass not condemned
    cells = ResistanceCells.from_json(r.beliefs.site["resistance"])
    held = [(x, y) for (x, y), c in cells.centres_and_costs() if c >= 254.0]
    trunks = [o.polygon for o in s.obstacles if s.types[o.type].solid]
    assert held and all(min(t.distance(shapely.Point(x, y)) for t in trunks) <= cells.cell_m for x, y in held)


def test_a_learner_that_learns_types_only_does_not_claim_the_carried_cells(ended, tmp_path, capsys):
    """`paper` carries a belief file's resistance cells (they stay in the file) but neither plans
    on them nor learns them: its run says nothing of them; `explore` on the same file does."""
    from vegplan.cli import main
    from vegplan.generate import write_scenario

    path, beliefs = tmp_path / "corridor.toml", tmp_path / "b.json"
    write_scenario(path, corridor())
    ended[-1].report.beliefs.save(beliefs)
    assert main(["run", str(path), "--sim", "kinematic", "--no-plot", "--learner", "paper",
                 "--beliefs", str(beliefs)]) == 0
    out = capsys.readouterr().out
    assert "map learnt" not in out and "learnt apart" not in out
    assert "resistance" in json.loads(beliefs.read_text())["site"]  # carried, not lost
    assert main(["run", str(path), "--sim", "kinematic", "--no-plot", "--beliefs", str(beliefs)]) == 0
    assert "map learnt    " in capsys.readouterr().out
