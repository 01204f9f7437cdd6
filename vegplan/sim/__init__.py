"""Simulators' home: their interface, their contract, vegplan's own simulators and their hook.

- :mod:`vegplan.sim.base`: the :class:`~vegplan.sim.base.Simulator` protocol and its values
  (:class:`~vegplan.sim.base.Command`, :class:`~vegplan.sim.base.Proprioception`,
  :class:`~vegplan.sim.base.SimWorld`);
- :mod:`vegplan.sim.testing`: the contract every simulator is held to
  (:func:`~vegplan.sim.testing.check_simulator`);
- this module: the ``vegplan_simulators`` hook, registering vegplan's own two simulators through
  vegplan's entry point, as a third party's are:

- ``kinematic`` (:class:`vegplan.sim.kinematic.KinematicSimulator`): a unicycle with the Husky's
  limits; exact, deterministic and fast, for tests and large sweeps.
- ``pybullet`` (:class:`vegplan.sim.bullet.BulletSimulator`): the Husky URDF in PyBullet (DIRECT,
  headless), vegetation as calibrated drag, solid obstacles as collision bodies.

This package is the only place in vegplan that imports ``pybullet``, and only
:mod:`vegplan.sim.bullet` does, when a ``pybullet`` simulator is made: importing this package
imports neither simulator.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ..hookspecs import hookimpl
from ..specs import SimulatorSpec

if TYPE_CHECKING:
    from .base import Simulator

__all__ = ["make_simulator", "vegplan_simulators"]


def make_simulator(name: str, **options: Any) -> Simulator:
    """Make the installed simulator ``name`` with ``options`` (keyword arguments of its factory).

    Returns
    -------
    Simulator
        The simulator, carrying its spec as ``sim.spec`` (:mod:`vegplan.registry`).

    Raises
    ------
    UnknownPluginError, PluginOptionError, PluginError
        As :func:`vegplan.plugins.make_planner`.
    """
    from ..registry import get_registry

    sim: Simulator = get_registry().make_simulator(name, **options)
    return sim


@hookimpl
def vegplan_simulators() -> list[SimulatorSpec]:
    return [
        SimulatorSpec(
            name="kinematic",
            factory="vegplan.sim.kinematic:KinematicSimulator",
            summary="unicycle with the Husky's speed and acceleration limits; exact zone slowdowns, solids block",
            capabilities=("seeded",),
        ),
        SimulatorSpec(
            name="pybullet",
            factory="vegplan.sim.bullet:BulletSimulator",
            summary="PyBullet Husky (DIRECT, headless): calibrated drag in vegetation, solid obstacles collide",
            capabilities=("seeded",),
        ),
    ]
