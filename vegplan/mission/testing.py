"""Re-exports of :mod:`vegplan.learners.testing`, the learner contract (a deprecated alias; this
path keeps working). ``check_same_seed_same_mission`` is the old name of
:func:`~vegplan.learners.testing.check_same_seed_same_state`, which checks one seed's states
without running a mission."""

from __future__ import annotations

from ..learners.testing import (LEARNER_CHECKS, check_a_solid_stays_lethal, check_beliefs_move_towards_the_truth,
                                check_beliefs_write_back, check_consider_keeps_solids_lethal, check_learner,
                                check_same_seed_same_state)

check_same_seed_same_mission = check_same_seed_same_state

__all__ = ["LEARNER_CHECKS", "check_learner", "check_beliefs_move_towards_the_truth", "check_a_solid_stays_lethal",
           "check_same_seed_same_state", "check_same_seed_same_mission", "check_beliefs_write_back",
           "check_consider_keeps_solids_lethal"]
