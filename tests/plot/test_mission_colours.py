"""Obstacle types named in the common way get natural default colours (vegplan/plot/mission.py)."""

import dataclasses

import pytest
from matplotlib.colors import rgb_to_hsv, to_rgb

from vegplan import load_scenario
from vegplan.plot.mission import _FALLBACK, _type_colours, natural_colour
from vegplan.scenario import ObstacleType


def hsv(colour):
    h, s, v = rgb_to_hsv(to_rgb(colour))
    return h * 360, s, v


@pytest.mark.parametrize("name, hue, sat", [
    ("grass", (70, 160), (0.3, 1)), ("bush", (70, 160), (0.3, 1)), ("tree", (70, 160), (0.3, 1)),
    ("hedge", (70, 160), (0.3, 1)), ("water", (190, 240), (0.5, 1)), ("reed", (35, 65), (0.2, 1)),
    ("crop", (30, 60), (0.3, 1)), ("mud", (5, 40), (0.2, 1)), ("rock", (0, 360), (0, 0.1)),
    ("Tall_Grass", (70, 160), (0.3, 1)), ("shrubs", (70, 160), (0.3, 1)), ("hedges", (70, 160), (0.3, 1)),
    ("pond", (190, 240), (0.5, 1)), ("boulders", (0, 360), (0, 0.1)),
])
def test_common_names_get_natural_colours(name, hue, sat):
    h, s, _ = hsv(natural_colour(name))
    assert hue[0] <= h <= hue[1] and sat[0] <= s <= sat[1], (name, h, s)


def test_the_scenario_colour_wins_and_unknown_names_get_distinct_fallbacks():
    base = load_scenario("field")
    types = {n: dataclasses.replace(t, color=None) for n, t in base.types.items()}
    types["grass"] = dataclasses.replace(types["grass"], color="#ff00ff")
    types["gizmo"] = ObstacleType("gizmo", 10, 5, 0.1)
    types["widget"] = ObstacleType("widget", 10, 5, 0.1)
    s = dataclasses.replace(base, types=types)
    colours = _type_colours(s)
    assert colours["grass"] == "#ff00ff"
    assert colours["tree"] == natural_colour("tree") and colours["rock"] == natural_colour("rock")
    assert colours["gizmo"] in _FALLBACK and colours["widget"] in _FALLBACK
    assert len(set(colours.values())) == len(colours)
    # a grass without a colour is green, not the palette's first colour (blue)
    types["grass"] = dataclasses.replace(types["grass"], color=None)
    h, _, _ = hsv(_type_colours(dataclasses.replace(base, types=types))["grass"])
    assert 70 <= h <= 160
