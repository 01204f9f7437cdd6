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

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .planner import Planner

__all__ = ["make_planner"]


def make_planner(name: str, /, **options: Any) -> Planner:
    """Make the installed planner ``name`` with ``options`` (keyword arguments of its factory).

    Returns
    -------
    Planner
        The planner, carrying its spec as ``planner.spec`` (:mod:`vegplan.registry`).

    Raises
    ------
    UnknownPluginError
        If no such planner is installed (the message lists the installed ones).
        ``UnknownPlannerError`` is the same class.
    PluginOptionError
        If an option is not accepted (``PlannerOptionError`` is the same class).
    PluginError
        If the plugin is broken: its factory cannot be imported, or its constructor fails.

    Examples
    --------
    >>> make_planner("astar").spec.name
    'astar'
    """
    from ..registry import get_registry

    planner: Planner = get_registry().make_planner(name, **options)
    return planner
