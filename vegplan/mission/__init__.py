"""The learning mission (seed paper, section 3) and everything it is made of.

- :mod:`vegplan.mission.loop`: the loop itself, a :class:`Mission` stepped one control tick at a
  time, and its drivers :func:`iter_mission` / :func:`run_mission`;
- :mod:`vegplan.mission.config`: :class:`MissionConfig` and :class:`MissionEnd`;
- :mod:`vegplan.mission.events`: the events a mission yields, its :class:`MissionReport`, and the
  :class:`ReportBuilder` folding the events into it;
- :mod:`vegplan.mission.core`: sensing and learning as one core (:class:`LearningCore`), fed
  time-stamped proprioception by a simulator, a bag or a robot;
- :mod:`vegplan.mission.recovery`: backing off a solid that holds the robot;
- :mod:`vegplan.mission.probe`: the route probe a learner weighs its value of information with;
- :mod:`vegplan.mission.follow`: the pure-pursuit path follower;
- :mod:`vegplan.mission.proprioception`: the slowdown meter (commanded minus achieved speed);
- :mod:`vegplan.mission.baselines`: what a baseline believes and whether it learns;

The plugin kinds a mission is made of live in their own homes: learners (what the robot
believes, plans on and how it fuses what it felt) in :mod:`vegplan.learners`, simulators (the
Gymnasium-like ``reset`` / ``step`` protocol, :class:`Command`, :class:`Proprioception`,
:class:`SimWorld`) in :mod:`vegplan.sim`, planners in :mod:`vegplan.plugins`. The modules
``vegplan.mission.learners``, ``vegplan.mission.simulator`` and ``vegplan.mission.testing`` are
deprecated aliases of them, and the names below are re-exported here for convenience.

Layering: this package sits above the registry and the planners (it makes them by name) and
below the bench, the bridges and the command line (which run and record missions). The names
below load their module on first use, so that importing the package loads nothing heavy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .baselines import BASELINES, Baseline, UnknownBaselineError, get_baseline
    from .config import METERS, MissionConfig, MissionEnd
    from .core import CoreUpdate, LearningCore
    from .events import (Bounded, Ended, Event, Measured, MissionReport, MissionTimings, Planned, Progress,
                         ReportBuilder)
    from ..learners.base import BoundEvidence, Learner, PointEvidence
    from .loop import Mission, iter_mission, run_mission
    from .probe import RouteProbe
    from .recovery import HeldRecovery
    from ..sim.base import Command, Proprioception, SimWorld, Simulator

_WHERE = {
    **dict.fromkeys(("Mission", "iter_mission", "run_mission"), "loop"),
    **dict.fromkeys(("METERS", "MissionConfig", "MissionEnd"), "config"),
    **dict.fromkeys(("Bounded", "Ended", "Event", "Measured", "MissionReport", "MissionTimings", "Planned",
                     "Progress", "ReportBuilder"), "events"),
    **dict.fromkeys(("CoreUpdate", "LearningCore"), "core"),
    **dict.fromkeys(("HeldRecovery",), "recovery"),
    **dict.fromkeys(("RouteProbe",), "probe"),
    **dict.fromkeys(("BASELINES", "Baseline", "UnknownBaselineError", "get_baseline"), "baselines"),
    # each value is imported as f".{value}": ".learners.base" is vegplan.learners.base
    **dict.fromkeys(("BoundEvidence", "Learner", "PointEvidence"), ".learners.base"),
    **dict.fromkeys(("Command", "Proprioception", "SimWorld", "Simulator"), ".sim.base"),
}

__all__ = ["BASELINES", "Baseline", "Bounded", "BoundEvidence", "Command", "CoreUpdate", "Ended", "Event",
           "HeldRecovery", "Learner", "LearningCore", "METERS", "Measured", "Mission", "MissionConfig", "MissionEnd",
           "MissionReport", "MissionTimings", "Planned", "PointEvidence", "Progress", "Proprioception",
           "ReportBuilder", "RouteProbe", "SimWorld", "Simulator", "UnknownBaselineError", "get_baseline",
           "iter_mission", "run_mission"]


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
