"""The map files a scenario stands on, read into vegplan's values (below the scenario, which
uses them; the bridges above the mission use them too).

- :mod:`vegplan.maps.static`: :class:`~vegplan.maps.static.StaticLayer`, a fixed grid of costs
  under the vegetation;
- :mod:`vegplan.maps.nav2`: a Nav2 ``map_server`` map (YAML + image) as a static layer (the
  scenario's ``static_map`` key);
- :mod:`vegplan.maps.files`: the safe readers of their formats (YAML without aliases, images with
  a pixel cap read from the header), on :func:`vegplan._io.read_input`;
- :mod:`vegplan.maps.gis`: vegetation from GeoJSON in longitude/latitude (or any CRS), projected
  with pyproj to the scenario's metric frame (its ``[frame]`` table).

The format libraries (``yaml``, ``PIL``, ``pyproj``) are imported inside the functions that need
them, so importing this package loads none of them.
"""
