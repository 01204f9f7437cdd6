"""Small hand-made worlds for the simulator tests."""

import numpy as np
import pytest
from shapely.geometry import box

from vegplan.scenario import Obstacle, ObstacleType, Scenario
from vegplan.sim.base import SimWorld
from vegplan.types import Pose

TYPES = {
    "grass": ObstacleType("grass", 20.0, 15.0, 0.3, 0.0),
    "tree": ObstacleType("tree", 250.0, 6.0, 1.0, 0.0),
}


def world(obstacles, slowdowns=None, bounds=(-5.0, -5.0, 25.0, 5.0)):
    """A ``SimWorld`` of ``[(type, shapely polygon), ...]`` with the given true slowdowns."""
    obs = tuple(Obstacle(f"o{i}", t, tuple(map(tuple, np.asarray(p.exterior.coords)[:-1])))
                for i, (t, p) in enumerate(obstacles))
    sc = Scenario("test", bounds, 0.1, Pose(0.0, 0.0, 0.0), Pose(20.0, 0.0, 0.0), TYPES, obs)
    if slowdowns is None:
        slowdowns = [TYPES[t].true_slowdown_mean for t, _ in obstacles]
    return SimWorld(sc, np.asarray(slowdowns, dtype=float))


@pytest.fixture
def zone_world():
    """One long vegetation zone from x = 3 to 13 across the robot's way (true slowdown 0.3)."""
    return world([("grass", box(3.0, -3.0, 13.0, 3.0))], [0.3])


@pytest.fixture
def wall_world():
    """A solid wall across the way at x = 5."""
    return world([("tree", box(5.0, -3.0, 5.5, 3.0))])
