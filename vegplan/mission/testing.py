"""Re-exports of :mod:`vegplan.learners.testing`, the learner contract (this path keeps working)."""

from __future__ import annotations

from ..learners.testing import (LEARNER_CHECKS, check_a_solid_stays_lethal, check_beliefs_move_towards_the_truth,
                                check_beliefs_write_back, check_consider_keeps_solids_lethal, check_learner,
                                check_same_seed_same_state)

__all__ = ["LEARNER_CHECKS", "check_learner", "check_beliefs_move_towards_the_truth", "check_a_solid_stays_lethal",
           "check_same_seed_same_state", "check_beliefs_write_back", "check_consider_keeps_solids_lethal"]
