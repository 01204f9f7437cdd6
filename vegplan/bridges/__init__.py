"""Bridges to the tools robotics people already use.

- :mod:`vegplan.bridges.nav2`: costmaps out as Nav2 ``map_server`` maps (PGM + YAML), and Nav2
  maps in as a :class:`~vegplan.costmap.StaticLayer` under a scenario's vegetation;
- :mod:`vegplan.bridges.record`: a mission recorded as MCAP with ROS 2 messages (Foxglove,
  ``ros2 bag``);
- :mod:`vegplan.bridges.gis`: vegetation from GeoJSON in longitude/latitude, projected with
  pyproj to a local metric frame;
- :mod:`vegplan.bridges.cli`: the ``vegplan export`` command.

This package is the only place in vegplan that imports the format libraries (``mcap``,
``mcap_ros2``, ``pyproj``, ``yaml``, ``PIL``); each module imports them where it needs them.
"""

from __future__ import annotations

from ..errors import VegplanError

__all__ = ["BridgeError"]


class BridgeError(VegplanError, ValueError):
    """A file or value given to a bridge is malformed or unusable; the message names the file,
    the field and the value."""
