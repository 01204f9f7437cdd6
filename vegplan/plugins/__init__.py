"""Planners' home: their interface, their contract and vegplan's own planner plugins.

- :mod:`vegplan.plugins.planner`: the :class:`~vegplan.plugins.planner.Planner` protocol and
  helpers for implementing it (was ``vegplan.planner``, which re-exports it);
- :mod:`vegplan.plugins.testing`: the contract every planner is held to
  (:func:`~vegplan.plugins.testing.check_planner`; was ``vegplan.testing``, which re-exports it);
- ``astar/``, ``dstar_lite/``, ``ompl_rrtstar/``: vegplan's own planners, each registering itself
  through the ``vegplan_planners`` hook from vegplan's entry points, like any other plugin, with
  the grid kernels they share in ``_gridkernels.py``.

Importing this package imports no planner.
"""
