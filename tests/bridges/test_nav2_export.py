"""What ``vegplan export`` hands Nav2: the learner's planned costs, every solid lethal in Nav2's
costmap under both ``trinary_costmap`` settings, the paper's draws unchanged on request, and a
parameter file for Humble and Jazzy (an overlay, or merged into the user's file).

Nav2's arithmetic is written here from navigation2's source, for both distributions:

- ``nav2_map_server/src/map_io.cpp`` (``loadMapFromFile``, scale mode, ``negate: 0``). Humble: per
  pixel in double precision, ``occ = 1 - shade``; ``100`` if ``occupied_thresh < occ``, ``0`` if
  ``occ < free_thresh``, else ``std::rint((occ - free) / (occupied - free) * 100)``. Jazzy: the
  same in single precision (Eigen ``float``), with ``occ >= occupied_thresh`` and
  ``occ <= free_thresh``, and ``round()`` (half away from zero);
- ``nav2_costmap_2d/plugins/static_layer.cpp`` (``StaticLayer::interpretValue``, the same on both
  branches): ``254`` for ``value >= lethal_cost_threshold``, else ``0`` with ``trinary_costmap``
  (Nav2's default, true), else ``(unsigned char)(value / lethal_threshold * 254)``.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely
import yaml

from vegplan import load_scenario
from vegplan.beliefs import Belief, BeliefDB, InstanceCosts
from vegplan.bridges import BridgeError
from vegplan.bridges.nav2 import (PARAMS_FILE, export_costs, load_nav2_params, merge_nav2_params,
                                  pixel_from_occupancy, write_nav2_map)
from vegplan.cli.export import main
from vegplan.costmap import costmap_for
from vegplan.generate import generate_scenario

LETHAL_OBSTACLE = 254


def humble_scale(p: np.ndarray, free: float, occupied: float) -> np.ndarray:
    occ = 1.0 - np.asarray(p, dtype=np.float64) / 255.0
    mid = np.rint((occ - free) / (occupied - free) * 100.0)
    return np.where(occupied < occ, 100, np.where(occ < free, 0, mid)).astype(int)


def jazzy_scale(p: np.ndarray, free: float, occupied: float) -> np.ndarray:
    n = 1.0 - np.asarray(p, dtype=np.float32) / np.float32(255.0)
    f, o = np.float32(free), np.float32(occupied)
    scaled = ((n - f) / (o - f)) * np.float32(100.0)
    mid = np.sign(scaled) * np.floor(np.abs(scaled) + np.float32(0.5))  # Eigen round: half away from zero
    return np.where(n >= o, 100, np.where(n <= f, 0, mid)).astype(int)


def interpret_value(v: np.ndarray, trinary: bool, lethal_threshold: int = 100) -> np.ndarray:
    v = np.asarray(v)
    graded = (v / lethal_threshold * LETHAL_OBSTACLE).astype(int)
    return np.where(v >= lethal_threshold, LETHAL_OBSTACLE, 0 if trinary else graded)


def read_pgm(path):
    data = path.read_bytes()
    head = data.split(maxsplit=4)
    assert head[0] == b"P5" and int(head[3]) == 255
    w, h = int(head[1]), int(head[2])
    return np.frombuffer(data[len(data) - w * h:], dtype=np.uint8).reshape(h, w)


def nav2_costmap(files, trinary: bool, decode=humble_scale) -> np.ndarray:
    """The static layer's costs (rows along y) after map_server loads the export."""
    meta = yaml.safe_load(files.yaml.read_text())
    assert meta["mode"] == "scale" and meta["negate"] == 0
    occ = decode(read_pgm(files.yaml.parent / meta["image"]), meta["free_thresh"], meta["occupied_thresh"])
    return interpret_value(occ, trinary)[::-1]


def test_every_pixel_vegplan_writes_decodes_alike_in_humble_and_jazzy():
    o = np.arange(101)
    p = pixel_from_occupancy(o)
    np.testing.assert_array_equal(humble_scale(p, 0.196, 0.65), o)
    np.testing.assert_array_equal(jazzy_scale(p, 0.196, 0.65), o)


def solid_cells(s):
    """For each solid instance: its index, type and the costmap cells it covers (as rasterised
    for planning, footprint growth included) and the cells whose centre lies in its polygon."""
    out = []
    for i, ob in enumerate(s.obstacles):
        if not s.types[ob.type].solid:
            continue
        one = np.zeros(len(s.obstacles))
        one[i] = 254.0
        field = costmap_for(s, one).field
        rows, cols = np.indices(field.shape)
        x = field.origin[0] + (cols + 0.5) * field.resolution
        y = field.origin[1] + (rows + 0.5) * field.resolution
        inside = shapely.contains_xy(shapely.Polygon(ob.polygon), x, y)
        out.append((i, ob.type, field.costs >= 254, inside))
    return out


def lethal_solids(s, costs, tmp_path, trinary):
    """``{type: (lethal instances, instances)}`` of the solids Nav2 reads lethal over every cell."""
    files = write_nav2_map(costmap_for(s, costs).field, tmp_path, "m")
    nav2 = nav2_costmap(files, trinary)
    np.testing.assert_array_equal(nav2_costmap(files, trinary, decode=jazzy_scale), nav2)  # Jazzy reads it alike
    count: dict[str, list[int]] = {}
    for _, t, covered, inside in solid_cells(s):
        assert covered.any() and not (inside & ~covered).any()
        c = count.setdefault(t, [0, 0])
        c[0] += bool(np.all(nav2[covered] == LETHAL_OBSTACLE))
        c[1] += 1
    return {t: tuple(v) for t, v in count.items()}


SCENARIOS = {
    "field": lambda: load_scenario("field"),
    "generated-1": lambda: generate_scenario(1, size_m=(30.0, 20.0), density=6.0,
                                             mix={"grass": 0.4, "bush": 0.2, "tree": 0.2, "rock": 0.2}),
    "generated-7": lambda: generate_scenario(7, size_m=(30.0, 20.0), density=6.0,
                                             mix={"grass": 0.4, "bush": 0.2, "tree": 0.2, "rock": 0.2}),
    "generated-wrong": lambda: generate_scenario(3, size_m=(25.0, 20.0), density=6.0, priors="random",
                                                 mix={"grass": 0.4, "bush": 0.2, "tree": 0.2, "rock": 0.2}),
}


@pytest.mark.parametrize("trinary", [True, False], ids=["trinary", "graded"])
@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_tree_and_rock_reads_lethal_in_nav2(tmp_path, name, trinary):
    s = SCENARIOS[name]()
    costs = export_costs(s)
    got = lethal_solids(s, costs, tmp_path, trinary)
    assert {"tree", "rock"} <= set(got), got
    assert all(lethal == n for lethal, n in got.values()), got
    # and with learnt beliefs that call the trees cheap: a solid stays solid
    db = BeliefDB({"tree": Belief(30.0, 5.0, observations=4), "rock": Belief(60.0, 5.0, observations=4)})
    got = lethal_solids(s, export_costs(s, beliefs=db, seed=5), tmp_path, trinary)
    assert all(lethal == n for lethal, n in got.values()), got


def test_field_before_and_after(tmp_path):
    """The paper's draws (the export before) leave trees and rocks passable; the learner's do not."""
    s = load_scenario("field")
    before = {tri: lethal_solids(s, export_costs(s, learner="paper", seed=0), tmp_path, tri) for tri in (True, False)}
    after = {tri: lethal_solids(s, export_costs(s), tmp_path, tri) for tri in (True, False)}
    assert before[False] == {"tree": (4, 9), "rock": (0, 3)}
    assert before[True] == {"tree": (4, 9), "rock": (0, 3)}
    assert after[True] == after[False] == {"tree": (9, 9), "rock": (3, 3)}


def test_the_learners_planned_costs_are_exported():
    from vegplan.registry import make_learner

    s = load_scenario("field")
    lrn = make_learner("explore")
    planned = lrn.planned_costs(lrn.start(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(2)))
    got = export_costs(s, seed=2)
    solid = np.array([s.types[o.type].solid for o in s.obstacles])
    np.testing.assert_array_equal(got[~solid], planned[~solid])
    assert np.all(got[solid] == 254)
    assert np.array_equal(export_costs(s, learner="explore", seed=2), got)


@pytest.mark.parametrize("seed", [0, 3, 11])
def test_the_paper_learner_gives_the_old_draws_unchanged(seed):
    s = load_scenario("field")
    old = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(seed)).costs
    np.testing.assert_array_equal(export_costs(s, learner="paper", seed=seed), old)
    db = BeliefDB({"grass": Belief(200.0, 3.0)})
    merged = s.prior_beliefs().merged(db)
    old = InstanceCosts.draw(merged, s.obstacle_types(), np.random.default_rng(seed)).costs
    np.testing.assert_array_equal(export_costs(s, learner="paper", beliefs=db, seed=seed), old)
    means = np.array([min(max(merged[t].mean, 0.0), 254.0) for t in s.obstacle_types()])
    np.testing.assert_array_equal(export_costs(s, beliefs=db, mean=True), means)
    np.testing.assert_array_equal(export_costs(s, learner="paper", beliefs=db, mean=True), means)
    with pytest.raises(BridgeError, match="paper"):
        export_costs(s, learner="explore", mean=True)


def test_cli_paper_export_is_the_old_export(tmp_path):
    from vegplan.bridges.nav2 import read_nav2_map

    s = load_scenario("field")
    old = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(3)).costs
    assert main(["export", "field", "-o", str(tmp_path / "p"), "--learner", "paper", "--seed", "3"]) == 0
    (tmp_path / "o").mkdir()
    want = write_nav2_map(costmap_for(s, old).field, tmp_path / "o", grown_by_m=s.footprint_radius,
                          robot_radius_m=s.footprint_radius)
    assert (tmp_path / "p" / "map.pgm").read_bytes() == want.image.read_bytes()
    assert main(["export", "field", "-o", str(tmp_path / "d")]) == 0
    got = read_nav2_map(tmp_path / "d" / "map.yaml").costs
    assert not np.array_equal(got, read_nav2_map(want.yaml).costs)  # the default is the learner's


# -- the parameter file -------------------------------------------------------------------------

# Every parameter the file sets, and where navigation2 declares it (Humble and Jazzy branches):
DECLARED = {
    "map_server": {"yaml_filename"},  # nav2_map_server/src/map_server/map_server.cpp
    # nav2_costmap_2d/src/costmap_2d_ros.cpp
    "costmap": {"global_frame", "robot_base_frame", "resolution", "robot_radius", "track_unknown_space",
                "trinary_costmap", "lethal_cost_threshold", "plugins", "use_maximum"},
    # nav2_costmap_2d/plugins/static_layer.cpp, inflation_layer.cpp (plugin: the layer's type, read
    # by costmap_2d_ros.cpp)
    "static_layer": {"plugin", "map_subscribe_transient_local"},
    "inflation_layer": {"plugin", "inflation_radius", "cost_scaling_factor"},
}


def costmaps(doc):
    return (doc["global_costmap"]["global_costmap"]["ros__parameters"],
            doc["local_costmap"]["local_costmap"]["ros__parameters"])


@pytest.mark.parametrize("inflate", [True, False])
def test_parameter_file_configures_both_costmaps_with_declared_names(tmp_path, inflate):
    argv = ["export", "field", "-o", str(tmp_path / "out")] + ([] if inflate else ["--no-inflate"])
    assert main(argv) == 0
    doc = yaml.safe_load((tmp_path / "out" / PARAMS_FILE).read_text())
    assert set(doc) == {"map_server", "global_costmap", "local_costmap"}
    path = doc["map_server"]["ros__parameters"]["yaml_filename"]
    assert path == str((tmp_path / "out" / "map.yaml").resolve()) and path.startswith("/")
    assert set(doc["map_server"]["ros__parameters"]) <= DECLARED["map_server"]
    for p in costmaps(doc):
        assert p["trinary_costmap"] is False and p["lethal_cost_threshold"] == 100
        assert p["track_unknown_space"] is False and "static_layer" in p["plugins"]
        assert p["static_layer"] == {"plugin": "nav2_costmap_2d::StaticLayer", "map_subscribe_transient_local": True}
        layers = {k for k, v in p.items() if isinstance(v, dict)}
        assert set(p) - layers <= DECLARED["costmap"]
        for layer in layers:
            assert set(p[layer]) <= DECLARED[layer]
    glob, local = costmaps(doc)
    if inflate:  # a grown map: never grown again
        assert glob["plugins"] == ["static_layer"]
        assert local["plugins"] == ["voxel_layer", "inflation_layer", "static_layer"] and local["use_maximum"] is True
    else:
        assert glob["plugins"] == ["static_layer", "inflation_layer"]
        assert local["plugins"] == ["static_layer", "voxel_layer", "inflation_layer"]
    text = (tmp_path / "out" / PARAMS_FILE).read_text()
    assert "merge it into nav2_bringup's params/nav2_params.yaml" in text


BASE = """\
amcl:
  ros__parameters:
    use_sim_time: True
    base_frame_id: "base_footprint"
controller_server:
  ros__parameters:
    controller_plugins: ["FollowPath"]
    FollowPath:
      plugin: "dwb_core::DWBLocalPlanner"
      critics: ["RotateToGoal", "Oscillation"]
local_costmap:
  local_costmap:
    ros__parameters:
      global_frame: odom
      rolling_window: true
      plugins: ["obstacle_layer", "denoise_layer", "inflation_layer"]
      inflation_layer:
        plugin: "nav2_costmap_2d::InflationLayer"
        inflation_radius: 0.55
global_costmap:
  global_costmap:
    ros__parameters:
      robot_radius: 0.22
      resolution: 0.05
      track_unknown_space: true
      plugins: ["static_layer", "obstacle_layer", "inflation_layer"]
      static_layer:
        plugin: "nav2_costmap_2d::StaticLayer"
        map_subscribe_transient_local: True
        subscribe_to_updates: True
map_server:
  ros__parameters:
    use_sim_time: True
    yaml_filename: ""
"""


def test_nav2_params_base_is_merged_with_vegplans_keys_winning(tmp_path):
    base = tmp_path / "nav2_params.base.yaml"
    base.write_text(BASE)
    before = base.read_bytes()
    assert main(["export", "field", "-o", str(tmp_path / "out"), "--nav2-params", str(base)]) == 0
    assert base.read_bytes() == before
    doc = yaml.safe_load((tmp_path / "out" / PARAMS_FILE).read_text())
    theirs = yaml.safe_load(BASE)
    assert doc["amcl"] == theirs["amcl"] and doc["controller_server"] == theirs["controller_server"]
    assert doc["map_server"]["ros__parameters"] == {
        "use_sim_time": True, "yaml_filename": str((tmp_path / "out" / "map.yaml").resolve())}
    glob, local = costmaps(doc)
    assert glob["plugins"] == ["static_layer"] and glob["track_unknown_space"] is False
    assert glob["resolution"] == 0.2 and glob["robot_radius"] == load_scenario("field").footprint_radius
    assert glob["static_layer"]["subscribe_to_updates"] is True  # theirs, kept
    assert local["global_frame"] == "odom" and local["rolling_window"] is True
    assert local["plugins"] == ["obstacle_layer", "denoise_layer", "inflation_layer", "static_layer"]
    assert local["inflation_layer"] == theirs["local_costmap"]["local_costmap"]["ros__parameters"]["inflation_layer"]
    assert local["trinary_costmap"] is False and local["use_maximum"] is True
    assert "your parameter file with vegplan's keys merged in" in (tmp_path / "out" / PARAMS_FILE).read_text()


@pytest.mark.parametrize("extra, dropped", [([], "obstacle_layer, inflation_layer"), (["--no-inflate"], "obstacle_layer")])
def test_export_names_the_global_layers_of_the_base_it_drops(tmp_path, capsys, extra, dropped):
    """The base's global costmap has [static_layer, obstacle_layer, inflation_layer]; the written
    parameters keep only vegplan's layers, and the export says which of the base's it dropped.
    A base without a global costmap, or the stock overlay without a base, drops nothing."""
    base = tmp_path / "base.yaml"
    base.write_text(BASE)
    assert main(["export", "field", "-o", str(tmp_path / "out"), "--nav2-params", str(base), *extra]) == 0
    out = capsys.readouterr().out
    line = [x for x in out.splitlines() if x.startswith("dropped  ")]
    glob, _ = costmaps(yaml.safe_load((tmp_path / "out" / PARAMS_FILE).read_text()))
    theirs = yaml.safe_load(BASE)["global_costmap"]["global_costmap"]["ros__parameters"]["plugins"]
    assert ", ".join(n for n in theirs if n not in glob["plugins"]) == dropped
    assert line == [line[0]] and line[0].startswith(f"dropped  {base}'s global costmap layers {dropped}: ")
    assert main(["export", "field", "-o", str(tmp_path / "out2"), *extra]) == 0
    assert "dropped" not in capsys.readouterr().out
    nolist = tmp_path / "nolist.yaml"
    nolist.write_text("amcl:\n  ros__parameters:\n    use_sim_time: true\n")
    assert main(["export", "field", "-o", str(tmp_path / "out3"), "--nav2-params", str(nolist), *extra]) == 0
    assert "dropped" not in capsys.readouterr().out


def test_merge_is_deep_and_leaves_its_inputs_alone():
    base = {"a": {"b": {"c": 1, "d": [1, 2]}, "e": 3}, "f": 4}
    overlay = {"a": {"b": {"d": [9]}, "g": {"h": 5}}, "f": {"i": 6}}
    snapshot = yaml.safe_dump([base, overlay])
    got = merge_nav2_params(base, overlay)
    assert got == {"a": {"b": {"c": 1, "d": [9]}, "e": 3, "g": {"h": 5}}, "f": {"i": 6}}
    got["a"]["g"]["h"] = 0
    got["a"]["b"]["d"].append(1)
    assert yaml.safe_dump([base, overlay]) == snapshot


@pytest.mark.parametrize("text, match", [
    ("- a\n- b\n", "a YAML mapping of node names, got list"),
    ("", "got an empty file"),
    ("just text\n", "got str"),
    ("a: [1, 2\n", "not a YAML Nav2 parameter file"),
])
def test_a_base_that_is_not_a_mapping_is_a_one_line_error_naming_it(tmp_path, capsys, text, match):
    base = tmp_path / "base.yaml"
    base.write_text(text)
    with pytest.raises(BridgeError, match=match):
        load_nav2_params(base)
    assert main(["export", "field", "-o", str(tmp_path / "out"), "--nav2-params", str(base)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"vegplan: error: {base}: ") and err.count("\n") == 1 and match in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["base.yaml"]


@pytest.mark.parametrize("argv, match", [
    (["--learner", "no_such_learner"], "no learner named 'no_such_learner' is installed"),
    (["--learner", "explor"], "Did you mean 'explore'?"),
    (["--name", "nav2_params"], "--name 'nav2_params': its YAML would be the parameter file nav2_params.yaml"),
    (["--learner", "explore", "--mean"], "paper"),
    (["--nav2-params", "{d}/missing.yaml"], "missing.yaml: cannot read"),
])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, argv, match):
    argv = ["export", "field", "-o", str(tmp_path / "out")] + [a.format(d=tmp_path) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("vegplan: error: ") and err.count("\n") == 1 and match in err, err
    if "learner named" in match:
        assert "Installed learners: " in err and "explore" in err and "paper" in err
    assert list(tmp_path.iterdir()) == []


def test_the_map_name_nav2_params_is_refused_by_the_library_too(tmp_path):
    from vegplan.costs import GridCostField

    with pytest.raises(BridgeError, match="parameter file"):
        write_nav2_map(GridCostField(np.zeros((2, 2))), tmp_path, "nav2_params")
    assert list(tmp_path.iterdir()) == []
    files = write_nav2_map(GridCostField(np.zeros((2, 2))), tmp_path, "nav2_params", params=False)
    assert files.params is None and files.yaml.name == "nav2_params.yaml"
