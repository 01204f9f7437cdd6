"""A mission's options checked against the option tables, before anything runs: the planner's,
the simulator's and the learner's (:attr:`vegplan.specs.PlannerSpec.option_table` and its kin),
the learner's even when a baseline that does not learn is chosen, and the meter's
(:data:`~vegplan.mission.proprioception.METER_OPTIONS`).

:class:`~vegplan.mission.MissionConfig` calls :func:`check_mission_options`, so that every entry
point that runs a mission (``vegplan run``, ``bench`` sweeps and campaigns, :func:`run_mission`)
refuses a bad option with one line naming the plugin, the option and the value, not mid-mission.
"""

from __future__ import annotations

from typing import Any, Mapping

from ..errors import PluginOptionError
from ..specs import check_options
from .proprioception import METER_OPTIONS

__all__ = ["check_mission_options"]


def check_mission_options(planner: str, planner_options: Mapping[str, Any], simulator: str,
                          simulator_options: Mapping[str, Any], learner: str, learner_options: Mapping[str, Any],
                          meter_options: Mapping[str, Any]) -> None:
    """Raise ``ValueError`` (``mission learner_options: learner 'explore': optimism must be ...``)
    for the first option a table refuses. A plugin the registry does not know is left to the
    mission, which names it when it makes the plugin.
    """
    from ..registry import get_registry

    reg = get_registry()
    known = {"planner": reg.planner_names(), "simulator": reg.simulator_names(), "learner": reg.learner_names()}
    for kind, name, options in (("planner", planner, planner_options), ("simulator", simulator, simulator_options),
                                ("learner", learner, learner_options)):
        if name not in known[kind]:
            continue
        try:
            reg.check_options(kind, name, options)  # type: ignore[arg-type]
        except PluginOptionError as e:
            raise ValueError(f"mission {kind}_options: {e}") from None
    try:
        check_options("meter", "proprioception", METER_OPTIONS, meter_options)
    except ValueError as e:
        raise ValueError(f"mission meter_options: {e}") from None
