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
from ..specs import LearnerSpec

if TYPE_CHECKING:
    from .base import DEFAULT_LEARNER, BoundEvidence, Evidence, Learner, PointEvidence, RouteCost
    from .explore import ExploreLearner, ExploreState
    from .paper import PaperLearner

__all__ = ["make_learner", "PointEvidence", "BoundEvidence", "Evidence", "Learner", "RouteCost", "LearnerSpec", "PaperLearner",
           "ExploreLearner", "ExploreState", "DEFAULT_LEARNER", "vegplan_learners"]

_WHERE = {
    **dict.fromkeys(("PointEvidence", "BoundEvidence", "Evidence", "Learner", "RouteCost", "DEFAULT_LEARNER"), "base"),
    **dict.fromkeys(("ExploreLearner", "ExploreState"), "explore"),
    "PaperLearner": "paper",
}


def make_learner(name: str, **options: Any) -> Learner:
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
                            "bounds from overlapping patches, gated outliers"),
        LearnerSpec(name="paper", factory="vegplan.learners.paper:PaperLearner",
                    summary="the seed paper's loop: instance costs drawn, measurements fused by eqs. 1-3, "
                            "untouched instances redrawn"),
    ]
