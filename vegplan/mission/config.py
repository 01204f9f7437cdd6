"""What a mission is asked to do (:class:`MissionConfig`) and how it can end (:class:`MissionEnd`)."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .._checks import check_numbers
from ..beliefs import BeliefDB
from ..scenario import Scenario
from .baselines import get_baseline
from .options import check_mission_options
from ..learners.base import DEFAULT_LEARNER

__all__ = ["MissionConfig", "MissionEnd", "METERS"]

METERS = ("proprioception", "perfect")
"""The meters a mission can use (:attr:`MissionConfig.meter`)."""


class MissionEnd(str, enum.Enum):
    """Why a mission ended."""

    GOAL = "goal"
    NO_PATH = "no_path"
    STUCK = "stuck"
    TIME_LIMIT = "time_limit"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class MissionConfig:
    """Everything a mission needs, as names and plain values (so that it pickles).

    Attributes
    ----------
    scenario : str or Scenario
        A built-in scenario name, a scenario file path, or a :class:`Scenario`.
    planner : str
        A registered planner (``vegplan plugins``).
    planner_options : mapping
        Keyword options of the planner.
    simulator : str
        A registered simulator (``kinematic``, ``pybullet``).
    simulator_options : mapping
        Keyword options of the simulator.
    baseline : str
        ``learning`` (vegplan's loop), ``obstacle-layer``, ``prior-only`` or ``oracle``.
    seed : int
        Seed of everything random (see :mod:`vegplan.mission.loop`).
    beliefs : BeliefDB, optional
        Starting beliefs; types the scenario has and these lack take the scenario's priors.
    speed_mps : float
        Cruise speed commanded by the path follower (m/s).
    control_dt_s : float
        Control period (s of simulated time).
    goal_tolerance_m : float
        The goal is reached within this distance (m).
    time_limit_s : float
        Simulated time (s) after which the mission ends unfinished.
    stuck_after_s : float
        The mission ends as stuck after this long (s) with less than 0.25 m of progress.
    progress_every_s : float
        Simulated seconds between :class:`Progress` events.
    meter_options : mapping
        Keyword options of the :class:`~vegplan.mission.proprioception.SlowdownMeter`; they
        override the ones the learner asks for (its ``meter_options``).
    learner : str
        A registered learner (``vegplan plugins``): ``explore`` (vegplan's) or ``paper`` (the
        seed paper's loop); used when the baseline learns.
    learner_options : mapping
        Keyword options of the learner.
    meter : str
        ``proprioception`` (the slowdown meter) or ``perfect`` (a benchmark's upper bound: the
        true slowdown of every obstacle at first touch, see
        :class:`~vegplan.mission.proprioception.PerfectMeter`).
    """

    scenario: str | Scenario = "field"
    planner: str = "dstar_lite"
    planner_options: Mapping[str, Any] = field(default_factory=dict)
    simulator: str = "pybullet"
    simulator_options: Mapping[str, Any] = field(default_factory=dict)
    baseline: str = "learning"
    seed: int = 0
    beliefs: BeliefDB | None = None
    speed_mps: float = 1.0
    control_dt_s: float = 0.05
    goal_tolerance_m: float = 0.3
    time_limit_s: float = 600.0
    stuck_after_s: float = 20.0
    progress_every_s: float = 1.0
    meter_options: Mapping[str, Any] = field(default_factory=dict)
    learner: str = DEFAULT_LEARNER
    learner_options: Mapping[str, Any] = field(default_factory=dict)
    meter: str = "proprioception"

    def __post_init__(self) -> None:
        check_numbers(((name, getattr(self, name)) for name in ("speed_mps", "control_dt_s", "goal_tolerance_m",
                                                                 "time_limit_s", "stuck_after_s", "progress_every_s")),
                      strict=True, prefix="mission ")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or not 0 <= self.seed < 2**63:
            raise ValueError(f"mission seed must be an integer in [0, 2**63), got {self.seed!r}")
        self._check_names()
        if self.beliefs is not None and not isinstance(self.beliefs, BeliefDB):
            raise ValueError(f"mission beliefs must be a BeliefDB or None, got {type(self.beliefs).__name__}")
        if not isinstance(self.scenario, (str, Path, Scenario)):
            raise ValueError(f"mission scenario must be a name, a path or a Scenario, got {self.scenario!r}")
        get_baseline(self.baseline)  # an unknown name fails here, before anything runs
        # every option against its plugin's table (the learner's too when the baseline does not learn)
        check_mission_options(self.planner, self.planner_options, self.simulator, self.simulator_options,
                              self.learner, self.learner_options, self.meter_options)

    def _check_names(self) -> None:
        """The plugins are names, the meter a known one, the options mappings keyed by names."""
        for name in ("planner", "simulator", "baseline", "learner"):
            if not isinstance(getattr(self, name), str):
                raise ValueError(f"mission {name} must be a name, got {getattr(self, name)!r}")
        if self.meter not in METERS:
            raise ValueError(f"mission meter must be one of {', '.join(METERS)}, got {self.meter!r}")
        for name in ("planner_options", "simulator_options", "meter_options", "learner_options"):
            opts = getattr(self, name)
            if not isinstance(opts, Mapping) or not all(isinstance(k, str) for k in opts):
                raise ValueError(f"mission {name} must be a mapping of option names to values, got {opts!r}")
