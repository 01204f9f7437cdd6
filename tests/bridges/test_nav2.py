"""Nav2 map export (and its import back), checked with an independent PGM reader and a reference of
Nav2's scale-mode and static-layer arithmetic written from its documentation (map_server's
``loadMapFromFile``, costmap_2d's ``StaticLayer::interpretValue``). Reading Nav2 maps alone is
tested in ``tests/maps/test_nav2.py``."""

import numpy as np
import pytest
from pathlib import Path
import yaml
from PIL import Image

from vegplan import load_scenario
from vegplan.beliefs import InstanceCosts
from vegplan.bridges import BridgeError
from vegplan.bridges.nav2 import read_nav2_map, round_trip_cost, write_nav2_map
from vegplan.costmap import costmap_for
from vegplan.costs import GridCostField


def read_pgm(path):
    """A plain P5 reader: (width, height, maxval, pixels[top row first])."""
    data = path.read_bytes()
    tokens, pos = [], 0
    while len(tokens) < 4:
        while data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            pos = data.index(b"\n", pos) + 1
            continue
        end = pos
        while not data[end:end + 1].isspace():
            end += 1
        tokens.append(data[pos:end])
        pos = end
    pos += 1  # the single whitespace after maxval
    assert tokens[0] == b"P5"
    w, h, maxval = int(tokens[1]), int(tokens[2]), int(tokens[3])
    pixels = np.frombuffer(data[pos:pos + w * h], dtype=np.uint8).reshape(h, w)
    return w, h, maxval, pixels


def nav2_scale(p, free, occ_t, negate=0):
    """map_server, mode scale, opaque grey pixel p (0..255) -> occupancy."""
    shade = p / 255.0
    occ = shade if negate else 1.0 - shade
    if occ_t < occ:
        return 100
    if occ < free:
        return 0
    return int(np.rint((occ - free) / (occ_t - free) * 100.0))


def static_layer_cost(v, lethal_threshold=100):
    """costmap_2d StaticLayer with trinary_costmap false, for 0 <= v <= 100."""
    if v >= lethal_threshold:
        return 254
    return int(v / lethal_threshold * 254)  # unsigned char conversion truncates


def nav2_costs(files):
    """What a Nav2 static layer holds after map_server loads these files (rows along y)."""
    meta = yaml.safe_load(files.yaml.read_text())
    assert meta["mode"] == "scale" and meta["negate"] == 0
    _, _, _, pix = read_pgm(files.yaml.parent / meta["image"])
    occ = np.vectorize(lambda p: nav2_scale(p, meta["free_thresh"], meta["occupied_thresh"]))(pix)
    return np.vectorize(static_layer_cost)(occ)[::-1]


@pytest.fixture
def field_costmap():
    s = load_scenario("field")
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(3))
    return s, costmap_for(s, state).field


def test_export_has_the_costmap_size_resolution_origin_and_lethal_and_free_cells(tmp_path, field_costmap):
    s, field = field_costmap
    files = write_nav2_map(field, tmp_path, "field")
    meta = yaml.safe_load(files.yaml.read_text())
    assert set(meta) == {"image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode",
                         "vegplan_lethal_above"}
    assert meta["vegplan_lethal_above"] == 250.0
    assert meta["image"] == "field.pgm" and files.image == tmp_path / "field.pgm"
    assert meta["resolution"] == s.resolution
    assert meta["origin"] == [s.bounds[0], s.bounds[1], 0.0]
    w, h, maxval, pix = read_pgm(files.image)
    assert (h, w) == field.shape and maxval == 255
    # a lethal cell and a free cell, located by world coordinates (image row 0 is the top)
    lethal = np.argwhere(field.costs >= 254)
    free = np.argwhere(field.costs == 0)
    assert len(lethal) and len(free)
    for (r, c), want_occ, want_pix in ((lethal[0], 100, 0), (free[-1], 0, 255)):
        x, y = field.cell_center(int(r), int(c))
        col = int((x - meta["origin"][0]) / meta["resolution"])
        row_from_top = h - 1 - int((y - meta["origin"][1]) / meta["resolution"])
        p = int(pix[row_from_top, col])
        assert p == want_pix
        assert nav2_scale(p, meta["free_thresh"], meta["occupied_thresh"]) == want_occ
    # pillow agrees with the plain reader
    with Image.open(files.image) as im:
        assert im.mode == "L" and im.size == (w, h)
        np.testing.assert_array_equal(np.asarray(im), pix)


def test_nav2_sees_lethal_cells_lethal_and_vegetation_graded(tmp_path):
    rng = np.random.default_rng(0)
    costs = rng.uniform(0, 254, size=(23, 31))
    costs[::5, ::7] = 254.0
    costs[1, :] = 0.0
    costs[2, :] = np.linspace(0, 253.999, 31)
    field = GridCostField(costs, resolution=0.25, origin=(-3.0, 7.5))
    got = nav2_costs(write_nav2_map(field, tmp_path, lethal_above=254))
    lethal = costs >= 254
    assert np.all(got[lethal] == 254)
    assert np.all(got[~lethal] <= 251)
    veg = ~lethal
    assert np.all(got[veg] >= np.minimum(np.floor(costs[veg]), 251)) and np.all(got[veg] < costs[veg] + 2.54 + 1e-9)
    assert np.all(got[1] == 0)
    assert len(np.unique(got[veg])) > 90  # graded, not trinary


def test_rows_are_flipped_as_images_expect(tmp_path):
    costs = np.zeros((4, 3))
    costs[3, 0] = 254.0  # top-left of the map (largest y, smallest x)
    files = write_nav2_map(GridCostField(costs, resolution=1.0), tmp_path)
    _, _, _, pix = read_pgm(files.image)
    assert pix[0, 0] == 0 and (pix.ravel()[1:] == 255).all()


def test_import_round_trips_an_export(tmp_path, field_costmap):
    _, field = field_costmap
    layer = read_nav2_map(write_nav2_map(field, tmp_path).yaml)
    assert layer.shape == field.shape and layer.resolution == field.resolution and layer.origin == field.origin
    c = field.costs
    np.testing.assert_array_equal(layer.costs >= 254, c >= 250)
    veg = c < 250
    assert np.all(np.abs(layer.costs[veg] - c[veg]) < 2.54)


def test_export_refuses_a_missing_folder_and_leaves_nothing(tmp_path):
    with pytest.raises(BridgeError, match="does not exist"):
        write_nav2_map(GridCostField(np.zeros((2, 2))), tmp_path / "nope")
    assert list(tmp_path.iterdir()) == []


def static_layer_cost_trinary(v, lethal_threshold=100):
    """costmap_2d StaticLayer::interpretValue with Nav2's default trinary_costmap true."""
    return 254 if v >= lethal_threshold else 0


def nav2_costs_trinary(files):
    meta = yaml.safe_load(files.yaml.read_text())
    _, _, _, pix = read_pgm(files.yaml.parent / meta["image"])
    occ = np.vectorize(lambda p: nav2_scale(p, meta["free_thresh"], meta["occupied_thresh"]))(pix)
    return np.vectorize(static_layer_cost_trinary)(occ)[::-1]


@pytest.mark.parametrize("lethal_above", [250.0, 251.0, 253.0, 254.0])
def test_round_trip_of_every_cost_through_nav2_capped_ones_included(tmp_path, lethal_above):
    # every cost from 0 to 254 in steps of 0.01, the breakpoints of the rounding and the cap
    c = np.unique(np.concatenate([np.round(np.arange(0, 25401) * 0.01, 2), np.arange(100) * 2.54,
                                  [251.46, 251.47, np.nextafter(lethal_above, 0), lethal_above, 253.999]]))
    c = c[c <= 254]
    got = nav2_costs(write_nav2_map(GridCostField(c.reshape(1, -1), resolution=1.0), tmp_path,
                                    lethal_above=lethal_above)).ravel()
    np.testing.assert_array_equal(got, round_trip_cost(c, lethal_above))  # the library states what Nav2 does
    lethal = c >= lethal_above
    assert np.all(got[lethal] == 254)
    uncapped = ~lethal & (c <= 251.46)
    assert np.all(got[uncapped] > c[uncapped] - 1) and np.all(got[uncapped] < c[uncapped] + 2.54)
    capped = ~lethal & (c > 251.46)
    assert np.all(got[capped] == 251)
    if lethal_above <= 251.46:
        assert not capped.any()
    else:
        err = got[capped] - c[capped]
        assert capped.any() and err.min() > 251 - lethal_above and err.max() < -0.46
    # the error bound for the whole range, as the module states it
    err = got - c
    assert err.max() <= max(2.54, 254 - lethal_above) and err.min() > min(-1.0, 251 - lethal_above)


def test_nav2_default_trinary_mode_makes_vegetation_free_but_not_near_lethal_trees(tmp_path):
    s = load_scenario("field")
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(0))
    field = costmap_for(s, state).field
    files = write_nav2_map(field, tmp_path)
    trinary = nav2_costs_trinary(files)
    c = field.costs
    graded = (c > 0) & (c < 250)
    assert graded.any() and np.all(trinary[graded] == 0)  # what happens without nav2_params.yaml
    assert (c >= 250).any() and np.all(trinary[c >= 250] == 254)  # trees believed near-lethal stay blocked
    # the parameter file turns trinary mode off and keeps lethal at occupancy 100
    params = yaml.safe_load(files.params.read_text())["global_costmap"]["global_costmap"]["ros__parameters"]
    assert params["trinary_costmap"] is False and params["lethal_cost_threshold"] == 100
    assert params["plugins"][0] == "static_layer"
    assert params["static_layer"]["plugin"] == "nav2_costmap_2d::StaticLayer"
    assert params["static_layer"]["map_subscribe_transient_local"] is True
    np.testing.assert_array_equal(nav2_costs(files), round_trip_cost(c))


def test_grown_map_gets_no_inflation_layer_and_an_ungrown_one_gets_nav2_inflation(tmp_path):
    f = GridCostField(np.array([[0.0, 254.0]]), resolution=0.5)
    (tmp_path / "a").mkdir()
    grown = write_nav2_map(f, tmp_path / "a", grown_by_m=0.335)
    meta = yaml.safe_load(grown.yaml.read_text())
    assert meta["vegplan_grown_by_m"] == 0.335
    p = yaml.safe_load(grown.params.read_text())["global_costmap"]["global_costmap"]["ros__parameters"]
    assert p["plugins"] == ["static_layer"] and "inflation_layer" not in p
    (tmp_path / "b").mkdir()
    raw = write_nav2_map(f, tmp_path / "b", grown_by_m=0.0, robot_radius_m=0.4)
    assert yaml.safe_load(raw.yaml.read_text())["vegplan_grown_by_m"] == 0.0
    p = yaml.safe_load(raw.params.read_text())["global_costmap"]["global_costmap"]["ros__parameters"]
    assert p["plugins"] == ["static_layer", "inflation_layer"]
    assert p["inflation_layer"]["plugin"] == "nav2_costmap_2d::InflationLayer"
    assert p["inflation_layer"]["inflation_radius"] == 0.4 == p["robot_radius"]
    # absolute: a relative yaml_filename resolves from map_server's working directory
    assert yaml.safe_load(raw.params.read_text())["map_server"]["ros__parameters"]["yaml_filename"] == \
        str((tmp_path / "b" / "map.yaml").resolve())


@pytest.mark.parametrize("bad", [0.0, -1.0, 254.5, float("nan"), True])
def test_bad_lethal_threshold_is_a_bridge_error(tmp_path, bad):
    with pytest.raises(BridgeError, match="lethal_above"):
        write_nav2_map(GridCostField(np.zeros((1, 1))), tmp_path, lethal_above=bad)
    assert list(tmp_path.iterdir()) == []


def test_a_reimported_export_is_not_grown_twice(tmp_path):
    """resistance_zone's walls and trees exported (grown by the footprint), then read back as the
    static map of the same world without its obstacles: the lethal cells are the export's, not
    grown a second time; a map that says nothing is grown as any Nav2 map."""
    import re

    import numpy as np

    from vegplan.beliefs import InstanceCosts
    from vegplan.costmap import costmap_for
    from vegplan.scenario import load_scenario

    sc = load_scenario("resistance_zone")
    cm = costmap_for(sc, InstanceCosts.draw(sc.prior_beliefs(), sc.obstacle_types(), np.random.default_rng(0)))
    files = write_nav2_map(cm.field, tmp_path, grown_by_m=sc.footprint_radius)
    text = (Path(__file__).parents[2] / "vegplan" / "scenarios" / "resistance_zone.toml").read_text()
    head = text[:text.index("[[obstacles]]")]
    (tmp_path / "again.toml").write_text(re.sub(r'name = "resistance_zone"',
                                                f'name = "again"\nstatic_map = "{files.yaml.name}"', head))
    again = load_scenario(tmp_path / "again.toml")
    assert not again.obstacles and again.static_layer.grown_by_m == pytest.approx(sc.footprint_radius)
    back = costmap_for(again, np.zeros(0))
    before, after = int((cm.field.costs >= 254).sum()), int((back.field.costs >= 254).sum())
    assert abs(after - before) <= 0.02 * before, (before, after)
    # the same map without the key is grown once more, as a Nav2 map of bare walls should be
    meta = files.yaml.read_text().replace(f"vegplan_grown_by_m: {sc.footprint_radius}", "vegplan_grown_by_m: 0.0")
    files.yaml.write_text(meta)
    grown = costmap_for(load_scenario(tmp_path / "again.toml"), np.zeros(0))
    assert int((grown.field.costs >= 254).sum()) > 1.3 * before
