"""Pictures: the only package in vegplan that imports matplotlib (inside the functions that
draw, so importing a module here loads none of it).

- :mod:`vegplan.plot.mission`: a costmap with a plan (``vegplan plan --plot``) and a whole
  mission (``vegplan run``'s picture);
- :mod:`vegplan.plot.bench`: the pictures of a ``vegplan bench`` sweep;
- :mod:`vegplan.plot.colors`: re-exports :func:`vegplan.colors.is_color` (colour names as
  matplotlib reads them; the scenario loader's check lives below the scenario, in
  :mod:`vegplan.colors`).
"""
