"""Reading a Nav2 ``map_server`` map (YAML + image) as a static layer, as map_server decodes it
(trinary SLAM maps, scale mode with transparency and negate), its field checks, and the scenario's
``static_map`` key."""

import numpy as np
import pytest
import yaml
from PIL import Image

from vegplan.errors import BridgeError, ScenarioError
from vegplan.maps.nav2 import read_nav2_map, static_layer_from_toml


def write_map(tmp_path, pixels, **meta):
    pixels = np.asarray(pixels, dtype=np.uint8)
    Image.fromarray(pixels).save(tmp_path / "m.png")
    doc = {"image": "m.png", "resolution": 0.5, "origin": [1.0, 2.0, 0.0], "negate": 0,
           "occupied_thresh": 0.65, "free_thresh": 0.196, **meta}
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(doc))
    return tmp_path / "m.yaml"


def test_import_of_a_trinary_slam_map(tmp_path):
    # map_saver's trinary colours: 0 occupied, 254 free, 205 unknown; top row first
    pix = [[0, 254, 205],
           [254, 254, 254]]
    layer = read_nav2_map(write_map(tmp_path, pix), unknown_cost=80.0)
    np.testing.assert_array_equal(layer.costs, [[0, 0, 0], [254, 0, 80]])
    assert layer.origin == (1.0, 2.0) and layer.resolution == 0.5 and layer.outside_cost == 80.0
    assert layer.bounds == (1.0, 2.0, 2.5, 3.0)


def test_import_of_a_scale_map_with_transparency_and_negate(tmp_path):
    rgba = np.zeros((1, 3, 4), dtype=np.uint8)
    rgba[0, :, :3] = [[255] * 3, [0] * 3, [128] * 3]
    rgba[0, :, 3] = [255, 255, 0]  # the last pixel transparent: unknown
    Image.fromarray(rgba, mode="RGBA").save(tmp_path / "m.png")
    (tmp_path / "m.yaml").write_text(yaml.safe_dump({
        "image": "m.png", "resolution": 1.0, "origin": [0, 0, 0], "negate": 1, "mode": "scale",
        "occupied_thresh": 0.65, "free_thresh": 0.196}))
    layer = read_nav2_map(tmp_path / "m.yaml", unknown_cost=30.0)
    np.testing.assert_array_equal(layer.costs, [[254, 0, 30]])  # negate: white is occupied


@pytest.mark.parametrize("meta, field", [
    ({"resolution": -1}, "resolution"),
    ({"origin": [0, 0]}, "origin"),
    ({"origin": [0, 0, 0.5]}, "origin"),
    ({"mode": "fancy"}, "mode"),
    ({"image": "nope.pgm"}, "image"),
    ({"free_thresh": 0.9}, "free_thresh"),
    ({"negate": 3}, "negate"),
])
def test_bad_map_files_are_reported_with_file_and_field(tmp_path, meta, field):
    path = write_map(tmp_path, [[0]], **meta)
    with pytest.raises(BridgeError) as e:
        read_nav2_map(path)
    assert str(path) in str(e.value) and f"{field}:" in str(e.value)


def test_static_map_key_validation(tmp_path):
    write_map(tmp_path, [[0, 254]])
    src = "scen.toml"
    layer = static_layer_from_toml("m.yaml", tmp_path, src)
    np.testing.assert_array_equal(layer.costs, [[254, 0]])
    layer = static_layer_from_toml({"file": "m.yaml", "unknown_cost": 12}, tmp_path, src)
    assert layer.outside_cost == 12.0
    for value, field in ((3, "static_map"), ({"unknown_cost": 1}, "static_map.file"),
                         ({"file": "m.yaml", "unknown_cost": 300}, "static_map.unknown_cost"),
                         ({"file": "m.yaml", "colour": 1}, "static_map"),
                         ("missing.yaml", "static_map")):
        with pytest.raises(ScenarioError) as e:
            static_layer_from_toml(value, tmp_path, src)
        assert str(e.value).startswith(f"{src}: {field}:"), str(e.value)
    with pytest.raises(ScenarioError, match=r"scen.toml: static_map: .*missing.yaml: map YAML file not found"):
        static_layer_from_toml("missing.yaml", tmp_path, src)
