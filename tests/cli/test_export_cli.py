"""``vegplan export``: the costmap it writes, and user mistakes (exit 2, one line, no output)."""

import numpy as np
import pytest

from vegplan import load_scenario
from vegplan.beliefs import Belief, BeliefDB, InstanceCosts
from vegplan.cli.export import main
from vegplan.bridges.nav2 import read_nav2_map
from vegplan.costmap import costmap_for


def test_export_writes_the_costmap_vegplan_plan_starts_from(tmp_path, capsys):
    out = tmp_path / "maps" / "field"
    assert main(["export", "field", "--format", "nav2", "-o", str(out), "--seed", "3"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["map.pgm", "map.yaml", "nav2_params.yaml"]
    assert "map.yaml" in capsys.readouterr().out
    s = load_scenario("field")
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(3))
    want = costmap_for(s, state).field.costs
    got = read_nav2_map(out / "map.yaml").costs
    np.testing.assert_array_equal(got >= 254, want >= 250)  # the default --lethal-above
    assert np.all(np.abs(got - want)[want < 250] < 2.54)
    # another seed draws other costs
    assert main(["export", "field", "-o", str(tmp_path / "b"), "--seed", "4"]) == 0
    assert not np.array_equal(read_nav2_map(tmp_path / "b" / "map.yaml").costs, got)


def test_export_with_learned_beliefs_and_means(tmp_path):
    s = load_scenario("boxed_in")
    db = tmp_path / "beliefs.json"
    BeliefDB({"grass": Belief(200.0, 1e-6)}).save(db)
    assert main(["export", "boxed_in", "-o", str(tmp_path), "--beliefs", str(db), "--mean", "--name", "grass"]) == 0
    got = read_nav2_map(tmp_path / "grass.yaml").costs
    covered = costmap_for(s, np.full(len(s.obstacles), 1.0)).field.costs > 0
    np.testing.assert_array_equal(np.unique(got[covered]), [np.floor(np.ceil(200 / 2.54) * 2.54)])
    assert np.all(got[~covered] == 0)


def test_no_inflate_exports_the_obstacles_as_drawn_with_nav2_inflation(tmp_path):
    import dataclasses

    import yaml

    s = load_scenario("field")
    assert main(["export", "field", "-o", str(tmp_path), "--no-inflate", "--lethal-above", "253", "--mean"]) == 0
    costs = np.array([min(max(s.prior_beliefs()[t].mean, 0.0), 254.0) for t in s.obstacle_types()])
    want = costmap_for(dataclasses.replace(s, footprint_radius=0.0), costs).field.costs
    grown = costmap_for(s, costs).field.costs
    got = read_nav2_map(tmp_path / "map.yaml").costs
    np.testing.assert_array_equal(got > 0, want > 0)
    assert (got > 0).sum() < (grown > 0).sum()  # not grown by the footprint
    np.testing.assert_array_equal(got >= 254, want >= 253)
    assert yaml.safe_load((tmp_path / "map.yaml").read_text())["vegplan_grown_by_m"] == 0.0
    p = yaml.safe_load((tmp_path / "nav2_params.yaml").read_text())
    layers = p["global_costmap"]["global_costmap"]["ros__parameters"]
    assert layers["plugins"] == ["static_layer", "inflation_layer"]
    assert layers["inflation_layer"]["inflation_radius"] == s.footprint_radius
    # the default export is grown, and says so
    assert main(["export", "field", "-o", str(tmp_path / "g")]) == 0
    assert yaml.safe_load((tmp_path / "g" / "map.yaml").read_text())["vegplan_grown_by_m"] == s.footprint_radius


@pytest.mark.parametrize("argv, match", [
    (["export", "no_such_scenario", "-o", "{d}/out"], "no built-in scenario"),
    (["export", "field", "-o", "{d}/out", "--beliefs", "{d}/missing.json"], "missing.json"),
    (["export", "field", "-o", "{d}/afile"], "not a folder"),
    (["export", "field", "-o", "{d}/out", "--name", "../x"], "--name"),
])
def test_user_mistakes_exit_2_with_one_line_and_write_nothing(tmp_path, capsys, argv, match):
    (tmp_path / "afile").write_text("x")
    argv = [a.format(d=tmp_path) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("vegplan: error: ") and err.count("\n") == 1 and match in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_unknown_format_is_an_argparse_error(tmp_path):
    with pytest.raises(SystemExit) as e:
        main(["export", "field", "--format", "geotiff", "-o", str(tmp_path)])
    assert e.value.code == 2


@pytest.mark.parametrize("value", ["0", "255", "tree"])
def test_lethal_above_outside_0_254_is_an_argparse_error(tmp_path, capsys, value):
    with pytest.raises(SystemExit) as e:
        main(["export", "field", "-o", str(tmp_path), "--lethal-above", value])
    assert e.value.code == 2 and "--lethal-above" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
