"""The learning mission (seed paper, section 3) and everything it is made of.

- :mod:`vegplan.mission.loop`: the loop itself, :func:`iter_mission` / :func:`run_mission`, its
  :class:`MissionConfig`, events and :class:`MissionReport`;
- :mod:`vegplan.mission.simulator`: the simulator protocol (Gymnasium-like ``reset`` / ``step``)
  and its values (:class:`Command`, :class:`Proprioception`, :class:`SimWorld`); the simulators
  themselves are plugins, vegplan's own in :mod:`vegplan.sim`;
- :mod:`vegplan.mission.follow`: the pure-pursuit path follower;
- :mod:`vegplan.mission.proprioception`: the slowdown meter (commanded minus achieved speed);
- :mod:`vegplan.mission.baselines`: what a baseline believes and whether it learns.

Layering: this package sits above the registry and the planners (it makes them by name) and
below the bench, the bridges and the command line (which run and record missions).
"""

from __future__ import annotations

from .baselines import BASELINES, Baseline, UnknownBaselineError, get_baseline
from .loop import (Ended, Event, Measured, MissionConfig, MissionEnd, MissionReport, Planned, Progress, iter_mission,
                   run_mission)
from .simulator import Command, Proprioception, SimWorld, Simulator

__all__ = ["MissionConfig", "MissionEnd", "Planned", "Measured", "Progress", "Ended", "Event", "MissionReport",
           "iter_mission", "run_mission", "Command", "Proprioception", "SimWorld", "Simulator",
           "Baseline", "BASELINES", "get_baseline", "UnknownBaselineError"]
