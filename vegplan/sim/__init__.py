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
from ..specs import Option, SimulatorSpec

if TYPE_CHECKING:
    from .base import Simulator

__all__ = ["make_simulator", "vegplan_simulators", "KINEMATIC_OPTIONS", "PYBULLET_OPTIONS"]


def _positive(name: str, default: float, doc: str, high: float) -> Option:
    return Option(name, "float", default, doc, low=0.0, low_open=True, high=high)


_LIMITS = (
    Option("odometry_noise_mps", "float", 0.02, "std of the Gaussian noise on the measured speed, m/s",
           low=0.0, high=10.0),
    _positive("max_speed_mps", 1.0, "forward speed limit, m/s", 20.0),
    _positive("max_accel_mps2", 3.0, "forward acceleration limit, m/s^2", 100.0),
    _positive("max_omega_radps", 2.0, "turn rate limit, rad/s", 20.0),
    _positive("max_alpha_radps2", 6.0, "angular acceleration limit, rad/s^2", 200.0),
)

KINEMATIC_OPTIONS = (
    *_LIMITS,
    _positive("solid_contact_m2", 0.003, "how deep the footprint may press into a solid, as overlap area, m^2", 1.0),
    _positive("max_pushout_m", 0.2, "largest push away from a solid that a turn may cause, m", 10.0),
    Option("max_substep_s", "float", 0.05, "longest integration substep, s (a step is split into equal substeps)",
           low=1e-3, high=1.0),
    Option("footprint", "object", None, "the robot's footprint (library only; default the Husky's 0.99 m x 0.67 m)",
           instance_of="vegplan.geometry.footprint:Footprint"),
)
"""The option table of the ``kinematic`` simulator."""

PYBULLET_OPTIONS = (
    _LIMITS[0],
    Option("physics_hz", "float", 240.0, "physics rate, Hz", low=30.0, high=2000.0),
    _positive("wheel_torque_nm", 40.0, "torque limit per wheel motor, N m", 1e4),
    *_LIMITS[1:],
    _positive("contact_hz", 120.0, "how often the vegetation contacts are checked for the drag, Hz", 2000.0),
    Option("solid_inset_m", "float", 0.025, "how much smaller the solid bodies are than their polygons, m",
           low=0.0, high=1.0),
    _positive("lateral_friction_scale", 1.0, "scale of the wheels' lateral friction (skid steering)", 100.0),
    Option("yaw_gain", "float", 3.0, "gyro feedback gain on the wheel speed difference", low=0.0, high=1e3),
    Option("turn_assist", "float", 300.0, "gain of the yaw-rate servo torque on the base, N m per rad/s (0: off)",
           low=0.0, high=1e5),
    Option("max_turn_assist_nm", "float", 250.0, "limit of the turn assist torque, N m", low=0.0, high=1e5),
    Option("solids", "str", "mesh", "solid obstacles as static triangle meshes (mesh) or convex bodies (convex)",
           choices=("mesh", "convex")),
    Option("ground_margin_m", "float", 10.0, "the ground reaches at least this far beyond the bounds, m",
           low=0.0, high=1e4),
    Option("drag_servo_s", "float", 0.15, "time constant of the drag servo, s (0: off)", low=0.0, high=100.0),
)
"""The option table of the ``pybullet`` simulator."""


def make_simulator(name: str, /, **options: Any) -> Simulator:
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
            option_table=KINEMATIC_OPTIONS,
        ),
        SimulatorSpec(
            name="pybullet",
            factory="vegplan.sim.bullet:BulletSimulator",
            summary="PyBullet Husky (DIRECT, headless): calibrated drag in vegetation, solid obstacles collide",
            capabilities=("seeded",),
            option_table=PYBULLET_OPTIONS,
        ),
    ]
