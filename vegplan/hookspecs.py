"""Hook specifications: the contract between vegplan and its plugins.

A plugin is a module (or object) exposing functions marked with :data:`hookimpl`, registered
through the ``vegplan`` entry-point group of its distribution::

    # pyproject.toml of a third-party distribution
    [project.entry-points.vegplan]
    my_planners = "my_package.vegplan_plugin"

    # my_package/vegplan_plugin.py
    from vegplan import hookimpl, PlannerSpec

    @hookimpl
    def vegplan_planners():
        return [PlannerSpec(name="my-planner", factory="my_package.planner:MyPlanner",
                            summary="what it does", capabilities=("grid",))]

vegplan's own planners are registered exactly this way, from vegplan's own ``pyproject.toml``.
Factories are ``"module:attribute"`` strings and are imported only when a planner is made.
"""

from __future__ import annotations

from typing import Sequence

import pluggy

from .specs import LearnerSpec, PlannerSpec, SimulatorSpec

PROJECT_NAME = "vegplan"
hookspec = pluggy.HookspecMarker(PROJECT_NAME)
hookimpl = pluggy.HookimplMarker(PROJECT_NAME)


@hookspec
def vegplan_planners() -> Sequence[PlannerSpec]:  # type: ignore[empty-body]
    """Return the planners this plugin provides.

    Returns
    -------
    sequence of PlannerSpec
        One specification per planner. Each ``name`` must be unique across all installed
        plugins; a second plugin claiming a name is an error naming both distributions.

    Notes
    -----
    Called once per registry, for every plugin; the results of all plugins are concatenated.
    The hook must be cheap: import nothing heavy, since factories are imported lazily.
    """


@hookspec
def vegplan_simulators() -> Sequence[SimulatorSpec]:  # type: ignore[empty-body]
    """Return the simulators this plugin provides (kinematic, physics-based, ...).

    Returns
    -------
    sequence of SimulatorSpec
        One specification per simulator; names are unique across plugins, as for planners.

    Notes
    -----
    Results of all plugins are concatenated. The factory is imported only when a simulator is
    made, so a plugin may list a simulator whose heavy dependency (pybullet) is not imported yet.
    """


@hookspec
def vegplan_learners() -> Sequence[LearnerSpec]:  # type: ignore[empty-body]
    """Return the learners this plugin provides (:mod:`vegplan.mission.learners`).

    Returns
    -------
    sequence of LearnerSpec
        One specification per learner; names are unique across plugins, as for planners. The
        factory, called with the user's options, returns an object with ``name``,
        ``meter_options``, ``start``, ``planned_costs``, ``observe`` and ``beliefs``.

    Notes
    -----
    Results of all plugins are concatenated; factories are imported only when a learner is made.
    :data:`vegplan.mission.testing.LEARNER_CHECKS` is the contract a learner is held to.
    """
