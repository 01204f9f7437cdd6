"""The simulator contract (vegplan.sim.testing) on every registered simulator, one test per
simulator and check, and the checker catching simulators broken on purpose."""

from __future__ import annotations

import numpy as np
import pytest

from vegplan.registry import get_registry
from vegplan.sim.base import Command, Proprioception
from vegplan.sim.kinematic import KinematicSimulator
from vegplan.sim.testing import SIMULATOR_CHECKS, check_simulator, simulator_factory


@pytest.mark.parametrize("check", sorted(SIMULATOR_CHECKS))
@pytest.mark.parametrize("name", get_registry().simulator_names())
def test_simulator_contract(name, check):
    SIMULATOR_CHECKS[check](simulator_factory(name))


def test_a_well_behaved_callable_passes_the_whole_contract():
    check_simulator(KinematicSimulator, capabilities=("seeded",))
    check_simulator(lambda: KinematicSimulator(odometry_noise_mps=0.0))  # noise-free: the seed may not matter


# -- simulators broken on purpose: each fails the check named -----------------------------------

class IgnoresItsSeed(KinematicSimulator):
    """Noisy, but its noise is always drawn from seed 0."""

    def reset(self, world, start, *, seed=None):
        return super().reset(world, start, seed=0)


class GlobalNoise(KinematicSimulator):
    """Draws its odometry noise from numpy's global generator."""

    def step(self, command, dt_s):
        obs = super().step(command, dt_s)
        return Proprioception(obs.t_s, obs.pose, obs.commanded_mps, obs.achieved_mps + np.random.normal(0, 0.01),
                              obs.wheel_mps, obs.commanded_radps, obs.overlaps)


class SharedState(KinematicSimulator):
    """One noise generator for the whole class, so that two instances disturb each other."""

    _shared = np.random.default_rng(0)

    @property
    def _rng(self):
        return SharedState._shared

    @_rng.setter
    def _rng(self, rng):
        SharedState._shared = rng


class KeepsItsSpeed(KinematicSimulator):
    """``reset`` leaves the wheels turning at the speed of the last mission."""

    def reset(self, world, start, *, seed=None):
        v = getattr(self, "_v", 0.0)
        obs = super().reset(world, start, seed=seed)
        self._v = v
        return obs


class Speeder(KinematicSimulator):
    """Says 1 m/s is its limit, clips the command at 3 m/s."""

    def step(self, command, dt_s):
        self.max_speed_mps = 3.0
        try:
            return super().step(command, dt_s)
        finally:
            self.max_speed_mps = 1.0


class Ghost(KinematicSimulator):
    """Drives through solids."""

    def reset(self, world, start, *, seed=None):
        obs = super().reset(world, start, seed=seed)
        self._any_solid = False
        return obs


class NoVegetation(KinematicSimulator):
    """Ignores vegetation."""

    def reset(self, world, start, *, seed=None):
        obs = super().reset(world, start, seed=seed)
        self._veg_slow = [0.0] * len(self._veg_slow)
        return obs


class DoubleTime(KinematicSimulator):
    """Reports twice the time it simulated."""

    def step(self, command, dt_s):
        obs = super().step(command, dt_s)
        self._t += dt_s
        return Proprioception(self._t, obs.pose, obs.commanded_mps, obs.achieved_mps, obs.wheel_mps,
                              obs.commanded_radps, obs.overlaps)


class BadOverlaps(KinematicSimulator):
    """Reports overlaps in decreasing index order."""

    def step(self, command, dt_s):
        obs = super().step(command, dt_s)
        over = dict(sorted(obs.overlaps.items(), reverse=True)) if obs.overlaps else obs.overlaps
        return Proprioception(obs.t_s, obs.pose, obs.commanded_mps, obs.achieved_mps, obs.wheel_mps,
                              obs.commanded_radps, over)


class ClosesOnce(KinematicSimulator):
    """A second ``close`` raises."""

    def close(self):
        if self._closed:
            raise RuntimeError("already closed")
        super().close()


class AcceptsNaN(KinematicSimulator):
    """Steps with a NaN duration as if it were 0.05 s."""

    def step(self, command, dt_s):
        return super().step(command, 0.05 if dt_s != dt_s else dt_s)


class NeverMoves(KinematicSimulator):
    """Obeys every limit by standing still."""

    def step(self, command, dt_s):
        return super().step(Command(0.0, 0.0), dt_s)


class StartsAnywhere(KinematicSimulator):
    """Puts the robot at the origin whatever the start."""

    def reset(self, world, start, *, seed=None):
        return super().reset(world, (0.0, 0.0, 0.0), seed=seed)


@pytest.mark.parametrize("broken, check, message", [
    (IgnoresItsSeed, "seed_matters", "ignores its seed"),
    (GlobalNoise, "same_seed_same_trajectory", "two trajectories"),
    (SharedState, "same_seed_same_trajectory", "two trajectories"),
    (KeepsItsSpeed, "same_seed_same_trajectory", "reset.. did not reset"),
    (Speeder, "limits", "limit 1.0 m/s"),
    (Ghost, "a_solid_stops_the_robot", "passed the solid wall"),
    (NoVegetation, "vegetation_slows", "in a zone of slowdown 0.5"),
    (DoubleTime, "time_advances_by_dt", "t_s went from"),
    (BadOverlaps, "a_solid_stops_the_robot", "increasing index order"),
    (ClosesOnce, "close_twice", "second close.. of a simulator never reset raised RuntimeError: already closed"),
    (AcceptsNaN, "bad_calls", "must raise ValueError"),
    (NeverMoves, "moves_as_commanded", "moved 0.00 m"),
    (StartsAnywhere, "reset_at_rest", "put the robot at"),
])
def test_the_checker_catches_a_broken_simulator(broken, check, message):
    make = simulator_factory(broken, capabilities=("seeded",))
    with pytest.raises(AssertionError, match=message):
        SIMULATOR_CHECKS[check](make)
    with pytest.raises(AssertionError, match="simulator contract check '.*' failed"):
        check_simulator(make)


def test_check_simulator_names_the_failed_check():
    with pytest.raises(AssertionError, match="simulator contract check 'limits' failed"):
        check_simulator(Speeder)


def test_options_only_with_a_registered_name():
    with pytest.raises(TypeError, match="registered simulator name"):
        simulator_factory(KinematicSimulator, odometry_noise_mps=0.0)
    assert simulator_factory("kinematic").capabilities == ("seeded",)
    assert simulator_factory("kinematic", capabilities=()).capabilities == ()
