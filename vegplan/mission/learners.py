"""Re-exports of :mod:`vegplan.learners`, where the learners now live (this path keeps working).

The built-in learners are registered by :mod:`vegplan.learners` alone: this module holds no hook
implementation, so that nothing registers twice.
"""

from __future__ import annotations

from ..learners._attribution import EMAX as _EMAX  # noqa: F401  (earlier tests read it here)
from ..learners.base import DEFAULT_LEARNER, BoundEvidence, Evidence, Learner, PointEvidence, RouteCost
from ..learners.explore import ExploreLearner, ExploreState
from ..learners.paper import PaperLearner
from ..specs import LearnerSpec

__all__ = ["PointEvidence", "BoundEvidence", "Evidence", "Learner", "RouteCost", "PaperLearner", "ExploreLearner",
           "ExploreState", "DEFAULT_LEARNER", "LearnerSpec"]
