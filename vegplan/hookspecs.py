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

vegplan's own plugins are registered exactly this way, from vegplan's own ``pyproject.toml``:
the planners (:mod:`vegplan.plugins`), the simulators (:mod:`vegplan.sim`) and the learners
(:mod:`vegplan.learners`). Factories are ``"module:attribute"`` strings and are imported only
when a plugin is made (:func:`vegplan.registry.make_planner` and its siblings).

How the results of all plugins combine is the same for the three hooks:

- the registry (:mod:`vegplan.registry`) calls each plugin's implementation once, on its own,
  when it is built (lazily, on first use), and gathers the specifications of all plugins;
- a name is unique per kind: two plugins claiming one name make that name an error naming both
  distributions (:attr:`vegplan.registry.Registry.conflicts`), every other name still works;
- an implementation that raises, or returns anything but specifications of its kind, is warned
  about and skipped (:attr:`vegplan.registry.Registry.skipped`), and the other plugins count;
- a hook implementation whose name vegplan does not define (a misspelt ``vegplan_planner``) makes
  its whole plugin skipped, with a "did you mean".

Each kind has a contract checker that a plugin can run on itself, and that vegplan's tests run
over every registered plugin of the kind: :func:`vegplan.plugins.testing.check_planner`,
:func:`vegplan.sim.testing.check_simulator`, :func:`vegplan.learners.testing.check_learner`.
"""

from __future__ import annotations

from typing import Sequence

import pluggy

from .specs import LearnerSpec, PlannerSpec, SimulatorSpec

__all__ = ["PROJECT_NAME", "hookspec", "hookimpl", "vegplan_planners", "vegplan_simulators", "vegplan_learners"]

PROJECT_NAME = "vegplan"
hookspec = pluggy.HookspecMarker(PROJECT_NAME)
"""Marks a hook specification (this module's functions)."""
hookimpl = pluggy.HookimplMarker(PROJECT_NAME)
"""Marks a plugin's hook implementation: ``@hookimpl def vegplan_planners(): ...``."""


@hookspec
def vegplan_planners() -> Sequence[PlannerSpec]:  # type: ignore[empty-body]
    """Return the planners this plugin provides.

    Takes no parameters.

    Returns
    -------
    sequence of PlannerSpec
        One specification per planner (:class:`~vegplan.specs.PlannerSpec`: ``name``, lazily
        imported ``factory``, ``summary``, ``capabilities``, default ``options``). The factory,
        called with the user's options as keyword arguments, returns a
        :class:`~vegplan.plugins.planner.Planner`: ``plan(field, start, goal) -> PlanResult``.

    Notes
    -----
    Called once per registry, for every plugin; the specifications of all plugins are gathered,
    each name unique across plugins (module notes). The hook must be cheap: import nothing heavy,
    since factories are imported lazily. The contract a planner is held to is
    :mod:`vegplan.plugins.testing`; its ``capabilities`` (``grid``, ``optimal``, ``seeded``, ...)
    say which checks apply.
    """


@hookspec
def vegplan_simulators() -> Sequence[SimulatorSpec]:  # type: ignore[empty-body]
    """Return the simulators this plugin provides (kinematic, physics-based, ...).

    Takes no parameters.

    Returns
    -------
    sequence of SimulatorSpec
        One specification per simulator (:class:`~vegplan.specs.SimulatorSpec`, the fields of a
        planner's). The factory, called with the user's options, returns a
        :class:`~vegplan.sim.base.Simulator`: ``reset(world, start, *, seed)``,
        ``step(command, dt_s)`` and ``close()``, with ``name``.

    Notes
    -----
    Gathered as for :func:`vegplan_planners`. The factory is imported only when a simulator is
    made, so a plugin may list a simulator whose heavy dependency (pybullet) is not imported yet.
    The contract a simulator is held to is :mod:`vegplan.sim.testing`; the ``seeded``
    capability says its sensing is noisy and drawn from the seed.
    """


@hookspec
def vegplan_learners() -> Sequence[LearnerSpec]:  # type: ignore[empty-body]
    """Return the learners this plugin provides (:mod:`vegplan.learners`).

    Takes no parameters.

    Returns
    -------
    sequence of LearnerSpec
        One specification per learner (:class:`~vegplan.specs.LearnerSpec`, the fields of a
        planner's). The factory, called with the user's options, returns a
        :class:`~vegplan.learners.base.Learner`: ``name``, ``meter_options``, ``start``,
        ``planned_costs``, ``observe`` and ``beliefs``, and optionally ``consider``.

    Notes
    -----
    Gathered as for :func:`vegplan_planners`; factories are imported only when a learner is made.
    The contract a learner is held to is :data:`vegplan.learners.testing.LEARNER_CHECKS`.
    """
