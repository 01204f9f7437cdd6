"""Bridges to the tools robotics people already use.

- :mod:`vegplan.bridges.nav2`: costmaps out as Nav2 ``map_server`` maps (PGM + YAML); the reader
  of Nav2 maps (a :class:`~vegplan.maps.static.StaticLayer` under a scenario's vegetation) is
  :mod:`vegplan.maps.nav2`, below the scenario, and is re-exported here;
- :mod:`vegplan.bridges.record`: a mission recorded as MCAP with ROS 2 messages (Foxglove,
  ``ros2 bag``);
- :mod:`vegplan.bridges.live`: a mission served live over the Foxglove WebSocket protocol;
- :mod:`vegplan.bridges.geojson`: a mission's path and obstacles as GeoJSON.

The ``vegplan export`` command is :mod:`vegplan.cli.export`.

This package and :mod:`vegplan.maps` (the readers of the map files a scenario stands on: Nav2
maps and GIS vegetation) are the only places in vegplan that import the format libraries
(``mcap``, ``mcap_ros2``, ``pyproj``, ``yaml``, ``PIL``); each module imports them where it needs
them. The bridges sit above the mission; the map readers below the scenario.
"""

from __future__ import annotations

from ..errors import BridgeError

__all__ = ["BridgeError"]
