"""Learners: what the robot believes, what it plans on, and how it fuses what it felt.

This package is the learners' one home, as :mod:`vegplan.plugins` is the planners' and
:mod:`vegplan.sim` the simulators':

- :mod:`vegplan.learners.base`: the :class:`~vegplan.learners.base.Learner` protocol and the
  evidence a mission hands a learner (:class:`~vegplan.learners.base.PointEvidence`,
  :class:`~vegplan.learners.base.BoundEvidence`);
- :mod:`vegplan.learners.paper`: ``paper``, the seed paper's loop, unchanged;
- :mod:`vegplan.learners.explore`: ``explore`` (the default), vegplan's own;
- :mod:`vegplan.learners.testing`: the contract every learner is held to;
- this module: the ``vegplan_learners`` hook that registers the two built-in learners, through
  vegplan's own entry point, as a third party's are.

Third parties add learners as they add planners::

    @hookimpl
    def vegplan_learners():
        return [LearnerSpec(name="my-learner", factory="my_package.learner:MyLearner", summary="...")]

and check them with :func:`vegplan.learners.testing.check_learner`.

Importing this package imports no learner: the public names load on first use (and are not
listed by ``dir()``, which pluggy reads when it registers this module as a plugin).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from ..hookspecs import hookimpl
from ..specs import LearnerSpec, Option

if TYPE_CHECKING:
    from .base import DEFAULT_LEARNER, BoundEvidence, Evidence, Learner, PointEvidence, RouteCost
    from .explore import ExploreLearner, ExploreState
    from .paper import PaperLearner

__all__ = ["EXPLORE_OPTIONS", "make_learner", "learns_resistance", "PointEvidence", "BoundEvidence", "Evidence", "Learner", "RouteCost", "LearnerSpec", "PaperLearner",
           "ExploreLearner", "ExploreState", "DEFAULT_LEARNER", "vegplan_learners"]

_WHERE = {
    **dict.fromkeys(("PointEvidence", "BoundEvidence", "Evidence", "Learner", "RouteCost", "DEFAULT_LEARNER"), "base"),
    **dict.fromkeys(("ExploreLearner", "ExploreState"), "explore"),
    "PaperLearner": "paper",
}


def _num(name: str, default: float, doc: str, low: float, high: float, low_open: bool = False,
         high_open: bool = False) -> Option:
    return Option(name, "float", default, doc, low=low, high=high, low_open=low_open, high_open=high_open)


EXPLORE_OPTIONS = (
    _num("optimism", 2.0, "k of the bound mu - k sigma an unmeasured costly instance is planned at", 0.0, 100.0),
    _num("prior_weight", 0.25, "what a Gaussian prior is worth, in measurements", 0.0, 1e4, low_open=True),
    _num("gate_z", 4.0, "predictive sigmas beyond which a measurement is down-weighted as an outlier", 0.0, 1e3,
         low_open=True),
    _num("repaint_rel", 0.02, "relative change of a type's planned multiplier that repaints its instances",
         0.0, 10.0),
    _num("solid_cost", 240.0, "a type never measured passable is solid from this mean, costmap units", 0.0, 254.0),
    Option("bounds", "bool", True, "use samples of several overlapped obstacles as upper bounds"),
    _num("window_s", 0.5, "seconds of samples before the meter reports a first measurement", 0.0, 1e4,
         low_open=True),
    _num("conflict", 0.0, "share of the prior-to-measurement distance put into the spread between instances",
         0.0, 10.0),
    _num("spread_weight", 1.0, "what the prior's std is worth as the spread, in measurements", 0.0, 1e4,
         low_open=True),
    Option("same_type", "str", "bound", "the meter's rule for several overlapped instances of one type",
           choices=("bound", "fallback", "most")),
    _num("refine_s", 1.0, "seconds of further samples in a measured patch that refine it (0: measured once)",
         0.0, 1e4),
    _num("optimism_decay", 0.0, "optimism shrinks as (kappa_start / kappa) ** this", 0.0, 10.0),
    _num("explore_above", 150.0, "only types believed at least this costly are planned optimistically, "
         "costmap units", 0.0, 254.0),
    _num("campaign_optimism", 1.0, "added to k per earlier mission that planned on a type and never measured it",
         0.0, 100.0),
    Option("instance_bounds", "bool", True, "plan an instance felt in an overlapped sample at its expected cost"),
    Option("gate_prior", "bool", False, "gate measurements against a prior no measurement backs yet"),
    _num("solid_spread", 15.0, "a never measured type is solid from its mean only with at most this spread, "
         "costmap units", 0.0, 254.0),
    _num("voi", 0.1, "try an unmeasured type when that cuts the route's cost by this fraction (0: never)",
         0.0, 1.0, high_open=True),
    _num("voi_optimism", 6.0, "k of a type chosen to be tried, until it is felt", 0.0, 100.0),
    Option("reattribute", "bool", True, "judge each overlapped sample again after every measurement"),
    _num("apart_cost", 60.0, "cost from its type's median beyond which a measured instance is learnt apart, "
         "costmap units", 0.0, 254.0),
    _num("apart_weight", 0.05, "what an instance learnt apart counts in its type's belief, in measurements",
         0.0, 1.0),
    Option("discount_after", "int", 2, "surprising measurements in a row that discount a carried belief "
           "(0: never)", low=0, high=1000),
    _num("discount_z", 2.0, "predictive sigmas that make a measurement surprising", 0.0, 1e3, low_open=True),
    _num("discount_draw_z", 8.0, "predictive sigmas within which an overlapped sample's draw counts as a "
         "surprise too (0: draws never count)", 0.0, 1e3),
)
"""The option table of the ``explore`` learner."""


def make_learner(name: str, /, **options: Any) -> Learner:
    """Make the installed learner ``name`` with ``options`` (keyword arguments of its factory).

    Returns
    -------
    Learner
        The learner, carrying its spec as ``learner.spec`` (:mod:`vegplan.registry`).

    Raises
    ------
    UnknownPluginError, PluginOptionError, PluginError
        As :func:`vegplan.plugins.make_planner`.
    """
    from ..registry import get_registry

    learner: Learner = get_registry().make_learner(name, **options)
    return learner


def learns_resistance(name: str, /) -> bool:
    """Whether the installed learner ``name`` learns where the map is wrong: its ``resistance``
    attribute asks the learning core for resistance cells (:mod:`vegplan.learners.resistance`)."""
    return bool(getattr(make_learner(name), "resistance", False))


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@hookimpl
def vegplan_learners() -> list[LearnerSpec]:
    return [
        LearnerSpec(name="explore", factory="vegplan.learners.explore:ExploreLearner",
                    summary="vegplan's: NIG beliefs, unmeasured instances planned at a lower confidence bound, "
                            "bounds from overlapping patches, gated outliers", option_table=EXPLORE_OPTIONS),
        LearnerSpec(name="paper", factory="vegplan.learners.paper:PaperLearner",
                    summary="the seed paper's loop: instance costs drawn, measurements fused by eqs. 1-3, "
                            "untouched instances redrawn", option_table=()),
    ]
