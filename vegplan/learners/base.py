"""The learner interface: what the mission loop knows of a learner, and the evidence it hands one.

A learner is a small set of pure functions over an immutable state, so that a mission, a bench
worker and a test can all drive it and the state pickles (DESIGN "A shape for learners"):

- ``start(beliefs, types, rng) -> state``: the beliefs to start from (the scenario's priors, or a
  belief file's) and the type of every obstacle instance;
- ``planned_costs(state) -> ndarray``: the cost (costmap units) of each obstacle to plan on;
- ``observe(state, evidence, rng) -> (state, changed, info)``: the evidence is a
  :class:`PointEvidence` (one instance measured) or a :class:`BoundEvidence` (several
  overlapped at once, each costing at most what was felt); ``changed`` lists the obstacles whose
  planned cost moved, ``info`` what the learner wants reported (for example that a measurement
  was gated as an outlier);
- ``beliefs(state) -> BeliefDB``: what is written back to a belief file;
- ``meter_options``: options of the slowdown meter this learner wants (its evidence);
- optionally ``consider(state, route_cost) -> state``: called once before the mission's first
  plan with ``route_cost(costs) -> float`` (:data:`RouteCost`), so that the learner can weigh
  what trying a type would gain (a value of information).

Learners register through the ``vegplan_learners`` hook (:mod:`vegplan.hookspecs`) with a
:class:`~vegplan.specs.LearnerSpec`, are made with :func:`vegplan.registry.make_learner`, and are
held to the contract of :mod:`vegplan.learners.testing`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping, Protocol, Sequence, runtime_checkable

import numpy as np

from ..beliefs import BeliefDB
from ..specs import LearnerSpec

__all__ = ["PointEvidence", "BoundEvidence", "Evidence", "Learner", "RouteCost", "LearnerSpec", "DEFAULT_LEARNER"]

DEFAULT_LEARNER = "explore"
"""The learner a mission uses unless told otherwise."""


@dataclass(frozen=True, slots=True)
class PointEvidence:
    """One obstacle instance measured.

    Attributes
    ----------
    obstacle : int
        The instance's index in the scenario.
    cost, cost_std : float
        The measured cost and the spread of its samples (costmap units).
    blocked : bool
        The robot could not progress (cost 254, a solid).
    samples : int
        How many samples the measurement is the mean of.
    refined : bool
        It replaces an earlier measurement of the same instance (more samples of the same contact).
    """

    obstacle: int
    cost: float
    cost_std: float
    blocked: bool = False
    samples: int = 1
    refined: bool = False


@dataclass(frozen=True, slots=True)
class BoundEvidence:
    """Several unmeasured obstacles overlapped at once: the worst of them set the speed, so each
    costs at most ``cost`` (costmap units, known to ``cost_std``).

    Attributes
    ----------
    obstacles : tuple of int
        The overlapped instances' indices.
    cost, cost_std : float
        The sample's cost and its std (costmap units).
    """

    obstacles: tuple[int, ...]
    cost: float
    cost_std: float


Evidence = PointEvidence | BoundEvidence
"""What :meth:`Learner.observe` is given."""


RouteCost = Callable[[np.ndarray], float]
"""``route_cost(costs)``: the planned route's cost (metres times the time multiplier: seconds at
1 m/s) from the start to the goal if the obstacles cost ``costs`` (costmap units, one per
obstacle), ``inf`` if there is no route."""


@runtime_checkable
class Learner(Protocol):
    """What :func:`vegplan.registry.make_learner` returns (see the module notes).

    Attributes
    ----------
    name : str
        The registered name.
    meter_options : mapping
        Keyword options of the mission's slowdown meter this learner wants.
    """

    name: str
    meter_options: Mapping[str, Any]

    def start(self, beliefs: BeliefDB, types: Sequence[str], rng: np.random.Generator) -> Any:
        """The state to start a mission from: ``beliefs`` of the obstacle types, and each
        obstacle instance's type (``types``, by index)."""
        ...

    def planned_costs(self, state: Any) -> np.ndarray:
        """Each obstacle's cost to plan on (costmap units, in ``[0, 254]``), one per instance."""
        ...

    def observe(self, state: Any, evidence: Evidence, rng: np.random.Generator
                ) -> tuple[Any, np.ndarray, Mapping[str, Any]]:
        """Fuse ``evidence``: the new state, the instances whose planned cost changed, and what
        to report (a mapping of plain values)."""
        ...

    def beliefs(self, state: Any) -> BeliefDB:
        """The beliefs to write back to a belief file (every type it started with)."""
        ...

    # optional: consider(state, route_cost: RouteCost) -> state (module notes)
