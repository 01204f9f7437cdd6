"""The seed paper's learner (``paper``): its loop of section 3.2.2, unchanged.

Instance costs are drawn from their type's Gaussian belief; a measured instance is fixed at its
measurement, the measurement is fused into the type's belief by seed equations 1 to 3
(:func:`vegplan.beliefs.bayes_update`), and the type's untouched instances are redrawn from the
posterior (:class:`~vegplan.beliefs.InstanceCosts`). Bounds are not used (its meter does not emit
them), and a refined measurement of an instance already measured is ignored: the paper measures
once.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from ..beliefs import BeliefDB, InstanceCosts
from .base import Evidence, PointEvidence

__all__ = ["PaperLearner"]


class PaperLearner:
    """The seed paper's loop (section 3.2.2) over :class:`~vegplan.beliefs.InstanceCosts`."""

    name = "paper"
    meter_options: Mapping[str, Any] = {}

    def start(self, beliefs: BeliefDB, types: Sequence[str], rng: np.random.Generator) -> InstanceCosts:
        """Each instance's cost drawn from its type's belief (clipped to ``[0, 254]``)."""
        return InstanceCosts.draw(beliefs, types, rng)

    def planned_costs(self, state: InstanceCosts) -> np.ndarray:
        """The instances' current costs (costmap units)."""
        return np.array(state.costs)

    def observe(self, state: InstanceCosts, evidence: Evidence, rng: np.random.Generator
                ) -> tuple[InstanceCosts, np.ndarray, Mapping[str, Any]]:
        """Fix the measured instance, fuse the measurement, redraw the type's untouched instances."""
        if not isinstance(evidence, PointEvidence) or evidence.refined:
            return state, np.empty(0, dtype=np.int64), {}  # the paper measures once, has no use for bounds
        new, changed = state.observe(evidence.obstacle, evidence.cost, rng, obs_std=max(evidence.cost_std, 1e-3))
        return new, changed, {}

    def beliefs(self, state: InstanceCosts) -> BeliefDB:
        """The type beliefs."""
        return state.beliefs
