"""vegplan's own simulators, registered through the ``vegplan_simulators`` hook.

- ``kinematic`` (:class:`vegplan.sim.kinematic.KinematicSimulator`): a unicycle with the Husky's
  limits; exact, deterministic and fast, for tests and large sweeps.
- ``pybullet`` (:class:`vegplan.sim.bullet.BulletSimulator`): the Husky URDF in PyBullet (DIRECT,
  headless), vegetation as calibrated drag, solid obstacles as collision bodies.

This package is the only place in vegplan that imports ``pybullet``, and only
:mod:`vegplan.sim.bullet` does, when a ``pybullet`` simulator is made: importing this package
imports neither simulator.
"""

from __future__ import annotations

from ..hookspecs import hookimpl
from ..specs import SimulatorSpec

__all__ = ["vegplan_simulators"]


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
