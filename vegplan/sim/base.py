"""The simulator interface shared by every simulator plugin (DESIGN "Simulation and the mission loop").

A simulator moves one robot through a scenario's world whose *true* obstacle slowdowns it knows
and the planner never sees (:class:`SimWorld`). Its interface follows Gymnasium's: ``reset`` puts
the robot at a pose, ``step`` applies a velocity command for ``dt_s`` seconds of simulated time and
returns what the robot's own sensors report (:class:`Proprioception`). Simulators register
through the ``vegplan_simulators`` hook and are made with :func:`vegplan.make_simulator`::

    sim = vegplan.make_simulator("kinematic")
    obs = sim.reset(SimWorld(scenario, scenario.true_slowdowns(rng)), scenario.start, seed=0)
    obs = sim.step(Command(1.0, 0.0), 0.05)

Units: metres, radians, seconds, m/s, rad/s. Simulated time starts at 0 on ``reset``.

Every simulator is held to the contract of :mod:`vegplan.sim.testing` (:func:`~vegplan.sim.testing.
check_simulator`, run by vegplan's tests over every registered simulator): one seed gives one
trajectory, ``reset`` really resets, commands are held to the simulator's limits, time advances by
``dt_s``, sensing is finite and well formed, and ``close`` may be called twice. This module was
``vegplan.mission.simulator``, a deprecated alias.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Protocol, runtime_checkable

import numpy as np

from ..scenario import Scenario
from ..types import Pose

__all__ = ["Command", "Proprioception", "SimWorld", "Simulator", "limit_command", "wrap_angle"]


@dataclass(frozen=True, slots=True)
class Command:
    """A velocity command to a differential-drive robot.

    Attributes
    ----------
    v_mps : float
        Forward speed (m/s), along the heading.
    omega_radps : float
        Turn rate (rad/s), counter-clockwise positive.
    """

    v_mps: float
    omega_radps: float = 0.0


@dataclass(frozen=True, slots=True)
class Proprioception:
    """What the robot senses of itself after one control step.

    Attributes
    ----------
    t_s : float
        Simulated time (s) since ``reset``.
    pose : Pose
        The robot's pose (m, rad) from localisation (taken as exact).
    commanded_mps : float
        The forward speed commanded over the step (m/s).
    achieved_mps : float
        Body speed along the heading from odometry (m/s), with the simulator's noise.
    wheel_mps : float
        Mean wheel-encoder speed (wheel angular speed times radius, m/s); larger than
        ``achieved_mps`` when the wheels slip.
    commanded_radps : float
        The turn rate commanded over the step (rad/s); a slowdown meter skips turning samples.
    overlaps : Mapping of int to float, optional
        The simulator's own contact sensing at ``pose``: obstacle index -> overlap area (m^2) of
        the robot's footprint with that obstacle, only the positive ones, in increasing index
        order, exactly as :meth:`vegplan.geometry.ContactSensor.overlaps` gives them. The mission
        loop reads it instead of querying the pose again; None (a simulator that does not sense
        contact) makes the loop query its own sensor.
    """

    t_s: float
    pose: Pose
    commanded_mps: float
    achieved_mps: float
    wheel_mps: float
    commanded_radps: float = 0.0
    overlaps: Mapping[int, float] | None = None


@dataclass(frozen=True, eq=False)  # holds an array
class SimWorld:
    """The hidden truth a simulator runs on: a scenario and the true slowdown of each obstacle.

    Attributes
    ----------
    scenario : Scenario
    true_slowdowns : numpy.ndarray
        One per obstacle (by index), in ``[0, 1]``: the fraction of commanded speed lost inside
        it; 1 is solid. Never handed to a planner.
    """

    scenario: Scenario
    true_slowdowns: np.ndarray

    def __post_init__(self) -> None:
        s = np.array(self.true_slowdowns, dtype=float, copy=True).ravel()
        if s.shape != (len(self.scenario.obstacles),):
            raise ValueError(f"need one true slowdown per obstacle ({len(self.scenario.obstacles)}), got {s.size}")
        if s.size and (not np.all(np.isfinite(s)) or s.min() < 0.0 or s.max() > 1.0):
            raise ValueError("true slowdowns must be finite and in [0, 1]")
        s.setflags(write=False)
        object.__setattr__(self, "true_slowdowns", s)

    @classmethod
    def draw(cls, scenario: Scenario, rng: np.random.Generator) -> "SimWorld":
        """A world whose true slowdowns are drawn from each type's true distribution."""
        return cls(scenario, scenario.true_slowdowns(rng))

    def true_costs(self) -> np.ndarray:
        """The true cost of each obstacle in costmap units, ``254 * slowdown``."""
        costs: np.ndarray = 254.0 * self.true_slowdowns
        return costs


@runtime_checkable
class Simulator(Protocol):
    """What :func:`vegplan.make_simulator` returns.

    Implementations must be deterministic for a seed: the same world, start, seed and commands
    give the same observations, whatever happened before the ``reset`` (another world, other
    seeds, numpy's global generator). A simulator whose sensing is noisy (the ``seeded``
    capability) draws its noise from the seed, so that two seeds give two trajectories.

    A simulator may expose its limits as ``max_speed_mps`` (m/s) and ``max_omega_radps`` (rad/s),
    as vegplan's do (the Husky's 1 m/s and 2 rad/s by default); a command beyond them is clipped
    (:func:`limit_command`), and the robot never moves faster. ``step`` before ``reset``, or
    after ``close``, raises ``RuntimeError``; a step with ``dt_s`` not finite and positive, or a
    command that is not finite, raises ``ValueError``.
    """

    name: str

    def reset(self, world: SimWorld, start: Pose, *, seed: int | None = None) -> Proprioception:
        """Place the robot at ``start`` (m, rad) in ``world`` at rest; time restarts at 0.

        Returns the sensing at rest: ``t_s`` 0 and the commanded, achieved and wheel speeds 0.
        """
        ...

    def step(self, command: Command, dt_s: float) -> Proprioception:
        """Apply ``command`` for ``dt_s`` seconds of simulated time; return the new sensing,
        whose ``t_s`` is the previous one plus ``dt_s``."""
        ...

    def close(self) -> None:
        """Release resources (a physics server); the simulator may not be stepped again. Closing
        twice is allowed (the second call does nothing)."""
        ...


def wrap_angle(a: float) -> float:
    """``a`` (rad) wrapped into ``[-pi, pi)``."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def limit_command(command: Command, dt_s: float, max_speed_mps: float, max_omega_radps: float) -> tuple[float, float]:
    """Check a step's command and duration and clip the command to the robot's limits.

    Returns
    -------
    (float, float)
        Target forward speed (m/s) and turn rate (rad/s) within ``+-max_speed_mps`` and
        ``+-max_omega_radps``.

    Raises
    ------
    ValueError
        If ``dt_s`` is not finite and positive, or the command is not finite.
    """
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s must be finite and > 0, got {dt_s!r}")
    v_cmd, w_cmd = float(command.v_mps), float(command.omega_radps)
    if not (math.isfinite(v_cmd) and math.isfinite(w_cmd)):
        raise ValueError(f"command must be finite, got {command}")
    return (min(max(v_cmd, -max_speed_mps), max_speed_mps), min(max(w_cmd, -max_omega_radps), max_omega_radps))
