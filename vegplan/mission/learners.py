"""Learners: what the robot believes, what it plans on, and how it fuses what it felt.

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
  plan with ``route_cost(costs) -> float``, the planned route's cost from the start to the goal
  if the obstacles cost ``costs`` (costmap units), ``inf`` when there is none, so that the
  learner can weigh what trying a type would gain (a value of information).

Built in (registered through the ``vegplan_learners`` hook like a third party's):

- ``paper``: the seed paper's loop, unchanged: instance costs drawn from their type's Gaussian
  belief, a measured instance fixed, the measurement fused by equations 1 to 3, the type's
  untouched instances redrawn. Bounds are not used (its meter does not emit them).
- ``explore`` (the default): vegplan's own. Each type's belief is a Normal-Inverse-Gamma
  (:mod:`vegplan.conjugate`: the uncertainty of the type's mean apart from the spread between
  its instances). An unmeasured instance is planned at a lower confidence bound of its type's
  mean, ``mu - k * mean_std`` (``k`` = ``optimism``), for the types believed costly
  (``explore_above``), which shrinks as the type is measured:
  the robot tries what it believes costly but is unsure of, and stops trying once it knows.
  Types measured solid, or believed solid (mean at least ``solid_cost`` = 240 and never
  measured passable), stay lethal. Planned costs are stable (no resampling): a
  measurement repaints the type's other instances only when it moves the type's time multiplier
  by more than ``repaint_rel``, so a replan changes the costmap where the belief changed. Samples
  taken while several unmeasured obstacles overlap are upper bounds (the worst sets the speed):
  each instance is capped and each type's mean updated by moment matching, and the overlapped
  instances are planned at their expected cost given the sample. A measurement more than
  ``gate_z`` predictive sigmas from a belief that measurements back is fused with a reduced
  weight ``(gate_z / z)^2`` (an inflated sigma) and reported. A type believed cheap that
  earlier missions planned on and never measured is tried (``campaign_optimism``). A type never
  measured is also tried, at the bolder bound ``k`` = ``voi_optimism``, when planning it there cuts
  the route's planned cost by at least ``voi`` (a value of information, weighed before the first
  plan: a type believed costly that lies across the way is worth a try, one off to the side is
  not). Every measurement also counts for
  ``spread^2 / (spread^2 + se^2)`` of one, ``se`` the standard error of its samples' mean: a short
  or unsteady contact teaches less.

Third parties add learners as they add planners::

    @hookimpl
    def vegplan_learners():
        return [LearnerSpec(name="my-learner", factory="my_package.learner:MyLearner", summary="...")]

and check them with :func:`vegplan.mission.testing.check_learner`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Mapping, Protocol, Sequence, runtime_checkable

import numpy as np

from .._checks import check_numbers
from ..beliefs import Belief, BeliefDB, InstanceCosts
from ..conjugate import NIG, _inverse_mills
from ..costs import FREE, LETHAL, time_multiplier
from ..hookspecs import hookimpl
from ..specs import LearnerSpec

__all__ = ["PointEvidence", "BoundEvidence", "Evidence", "Learner", "RouteCost", "PaperLearner", "ExploreLearner",
           "ExploreState", "DEFAULT_LEARNER", "vegplan_learners"]

log = logging.getLogger(__name__)

DEFAULT_LEARNER = "explore"
"""The learner a mission uses unless told otherwise."""


def _phi_cdf(z: float) -> float:
    return 0.5 * math.erfc(-z / math.sqrt(2.0))


def _p_worst(means: Sequence[float], stds: Sequence[float], u: float) -> list[float]:
    """For overlapped instances ``N(means[j], stds[j]^2)`` (costmap units) of which the worst cost
    ``u``: each one's chance of being that worst, proportional to its density at ``u`` times the
    others' chance of being below it (computed in logs)."""
    zs = [(u - m) / s for m, s in zip(means, stds)]
    below = [math.log(max(_phi_cdf(z), 1e-300)) for z in zs]
    logs = [-0.5 * z * z - math.log(s) + sum(b for k, b in enumerate(below) if k != j)
            for j, (z, s) in enumerate(zip(zs, stds))]
    top = max(logs)
    w = [math.exp(v - top) for v in logs]
    norm = sum(w)
    return [x / norm for x in w]


# E[max of n standard normals], n = 0..8 (beyond: sqrt(2 ln n))
_EMAX = (0.0, 0.0, 0.5642, 0.8463, 1.0294, 1.1630, 1.2672, 1.3522, 1.4236)


@dataclass(frozen=True, slots=True)
class PointEvidence:
    """One obstacle instance measured: ``cost`` and ``cost_std`` (the samples' spread) in costmap
    units, from ``samples`` samples; ``blocked`` when the robot could not progress (cost 254, a
    solid); ``refined`` when it replaces an earlier measurement of the same instance (more
    samples of the same contact)."""

    obstacle: int
    cost: float
    cost_std: float
    blocked: bool = False
    samples: int = 1
    refined: bool = False


@dataclass(frozen=True, slots=True)
class BoundEvidence:
    """Several unmeasured obstacles overlapped at once: the worst of them set the speed, so each
    costs at most ``cost`` (costmap units, known to ``cost_std``)."""

    obstacles: tuple[int, ...]
    cost: float
    cost_std: float


Evidence = PointEvidence | BoundEvidence


@runtime_checkable
class Learner(Protocol):
    """The interface the mission loop knows (see the module notes)."""

    name: str
    meter_options: Mapping[str, Any]

    def start(self, beliefs: BeliefDB, types: Sequence[str], rng: np.random.Generator) -> Any: ...

    def planned_costs(self, state: Any) -> np.ndarray: ...

    def observe(self, state: Any, evidence: Evidence, rng: np.random.Generator
                ) -> tuple[Any, np.ndarray, Mapping[str, Any]]: ...

    def beliefs(self, state: Any) -> BeliefDB: ...

    # optional: consider(state, route_cost: Callable[[np.ndarray], float]) -> state (module notes)


RouteCost = Callable[[np.ndarray], float]
"""``route_cost(costs)``: the planned route's cost (metres times the time multiplier: seconds at
1 m/s) from the start to the goal if the obstacles cost ``costs`` (costmap units, one per
obstacle), ``inf`` if there is no route."""


# -- the seed paper's loop ---------------------------------------------------------------------

class PaperLearner:
    """The seed paper's loop (section 3.2.2) over :class:`~vegplan.beliefs.InstanceCosts`."""

    name = "paper"
    meter_options: Mapping[str, Any] = {}

    def start(self, beliefs: BeliefDB, types: Sequence[str], rng: np.random.Generator) -> InstanceCosts:
        return InstanceCosts.draw(beliefs, types, rng)

    def planned_costs(self, state: InstanceCosts) -> np.ndarray:
        return np.array(state.costs)

    def observe(self, state: InstanceCosts, evidence: Evidence, rng: np.random.Generator
                ) -> tuple[InstanceCosts, np.ndarray, Mapping[str, Any]]:
        if not isinstance(evidence, PointEvidence) or evidence.refined:
            return state, np.empty(0, dtype=np.int64), {}  # the paper measures once, has no use for bounds
        new, changed = state.observe(evidence.obstacle, evidence.cost, rng, obs_std=max(evidence.cost_std, 1e-3))
        return new, changed, {}

    def beliefs(self, state: InstanceCosts) -> BeliefDB:
        return state.beliefs


# -- vegplan's learner ---------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class ExploreState:
    """The state of an :class:`ExploreLearner` (immutable; arrays read-only).

    Attributes
    ----------
    types : tuple of str
        Each instance's type.
    nig : dict of str to NIG
        Each type's belief.
    counts : dict of str to int
        Measurements fused per type (bounds not counted).
    measured : numpy.ndarray
        Measured cost of each instance (costmap units), NaN while unmeasured.
    cap : numpy.ndarray
        Upper bound of each instance's cost learnt from overlapping samples (inf: none).
    solid, passable : frozenset of str
        Types measured blocked, and types measured passable at least once.
    painted : dict of str to float
        The cost planned for the type's unmeasured instances (costmap units).
    costs : numpy.ndarray
        Every instance's planned cost (costmap units).
    others : dict of str to Belief
        Beliefs of types the scenario does not have, kept as they came.
    prior : dict of str to NIG
        Each type's belief at the start (the posterior is recomputed from it).
    points : dict of str to tuple of (float, float, int)
        Each type's measurements fused so far: (cost, weight, instance).
    caps : dict of str to tuple of (float, float)
        Each type's upper bounds fused so far: (bound, its std), costmap units.
    missions : dict of str to int
        Missions that planned on each type's belief before this one (from the belief file).
    guess : numpy.ndarray or None
        Each unmeasured instance's expected cost given the overlapped samples it was part of
        (costmap units; NaN: none), which it is planned at instead of its type's cost.
    trying : frozenset of str
        Never-measured types :meth:`ExploreLearner.consider` chose to try at ``voi_optimism``.
    samples : tuple of (tuple of int, float, float)
        Every overlapped sample so far: the unmeasured instances it covered, its value and std
        (costmap units), judged again after each measurement (``reattribute``).
    felt : frozenset of str
        Types that took an overlapped sample's draw at least once (felt, so no longer tried at
        ``voi_optimism``, however the sample is judged later).
    """

    types: tuple[str, ...]
    nig: dict[str, NIG]
    counts: dict[str, int]
    measured: np.ndarray
    cap: np.ndarray
    solid: frozenset[str]
    passable: frozenset[str]
    painted: dict[str, float]
    costs: np.ndarray
    others: dict[str, Belief] = field(default_factory=dict)
    prior: dict[str, NIG] = field(default_factory=dict)
    points: dict[str, tuple[tuple[float, float, int], ...]] = field(default_factory=dict)
    caps: dict[str, tuple[tuple[float, float], ...]] = field(default_factory=dict)
    missions: dict[str, int] = field(default_factory=dict)
    guess: np.ndarray | None = None
    trying: frozenset[str] = frozenset()
    samples: tuple[tuple[tuple[int, ...], float, float], ...] = ()
    felt: frozenset[str] = frozenset()


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


class ExploreLearner:
    """vegplan's learner (see the module notes).

    Parameters
    ----------
    optimism : float
        ``k`` of the lower confidence bound ``mu - k * mean_std`` an unmeasured instance is
        planned at (0: plan on the mean). Default chosen by ``benchmarks/bench_learning.py``.
    prior_weight : float
        What a Gaussian prior (a scenario's, or a belief file of version 1) is worth, in
        measurements (default 0.25: a prior's mean is only as sure as a quarter of a
        measurement, so a wrong one gives way after the first; chosen with ``optimism`` by
        ``benchmarks/bench_learning.py``, see the README).
    gate_z : float
        A measurement farther than this many predictive sigmas from its type's belief is fused
        with weight ``(gate_z / z)^2`` and reported as gated.
    gate_prior : bool
        Gate measurements against a belief no measurement backs yet (a scenario's prior) too.
        Default False: the first measurement of a type far from its prior is what a wrong prior
        looks like, not an outlier (``benchmarks/bench_learning.py``: first-mission median with
        optimistic priors 1.030 -> 1.034 on the fields the options were chosen on, 1.043 -> 1.040
        held out; pessimistic 1.107 -> 1.095).
    repaint_rel : float
        A type's unmeasured instances are repainted only when its planned time multiplier moves
        by more than this fraction.
    solid_cost : float
        A type never measured passable is believed solid, and planned lethal, when its belief's
        mean is at least this (costmap units): the built-in trees (250) and rocks (240), and a
        type measured blocked (its mean goes to 254, and stays there in a belief file).
    solid_spread : float
        A type never measured is believed solid from its mean only when its spread between
        instances is at most this (costmap units): the built-in trees (std 6) and rocks (10)
        are; a prior of N(245, 30) is a guess, planned optimistically like any costly type (a
        random prior on a held-out field believed grass 243 +- 30: regret 1.170 so, 1.062 tried).
    bounds : bool
        Use samples of several overlapped obstacles as upper bounds.
    window_s : float
        Seconds of samples before the meter reports a measurement (the first estimate).
    conflict : float
        How much of the distance between the prior's mean and the measurements' goes into the
        spread between instances (:meth:`vegplan.conjugate.NIG.posterior`; 1: the conjugate
        update; the default 0 learns the spread from the measurements' own scatter, so a wrong
        prior does not leave the type looking widely varied, and optimistic, for many missions).
    spread_weight : float
        What the prior's std is worth as the spread between instances, in measurements
        (``alpha - 1`` of the spread's inverse-gamma prior).
    explore_above : float
        Only types believed at least this costly (costmap units; default 150, a time multiplier of
        2.4) are planned optimistically; cheaper ones at their mean, unless ``voi`` finds them
        worth a try. Driving through a type believed cheap teaches it anyway, and trying it sooner
        gains little, while a type believed costly is avoided, so never learnt, unless it is tried
        (chosen by ``benchmarks/bench_learning.py``: first-mission median 1.056 at 0, 1.040 at
        100, 1.029 at 150; with right priors 1.050, 1.013, 1.000).
    optimism_decay : float
        ``optimism`` is multiplied by ``(kappa_start / kappa) ** optimism_decay``: 0 keeps it (the
        bound shrinks as the mean's std, ``1 / sqrt(kappa)``), 0.5 makes it shrink as ``1 / kappa``.
    campaign_optimism : float
        Added to ``k`` once per earlier mission (the belief file's ``missions``) that planned on
        a type and never measured it, whatever its mean: in a campaign, trying such a type once
        pays in every later mission if it is cheaper than believed, and the longer it has gone
        untried the more optimistic its bound (0: never). Default 1, chosen on 120 campaigns
        (sites 0-11 and 20-31 of each kind of prior: ``benchmarks/bench_learning.py --campaign
        --sites 12``, and again with ``--first 20``): missions 2 to 4 above regret 1.08, 22 at
        0, 13 at 0.5, 14 at 1; worst of missions 2, 3, 4: 1.200, 1.190, 1.254 at 0 and 1.154,
        1.154, 1.141 at 1; medians within 0.002 of each other.
    instance_bounds : bool
        Plan an instance that was part of an overlapped sample at its expected cost given the
        sample (:meth:`_given_max`: the chance it was the worst times the sample, plus its mean
        below the sample otherwise), instead of its type's cost: a patch of costly bushes that
        the robot felt together, without a point measurement of any, is avoided next.
    refine_s : float
        While the robot stays in a measured patch, every further ``refine_s`` seconds of samples
        refine its measurement (0: measured once).
    reattribute : bool
        After every measurement, judge each overlapped sample of the mission again: which type
        most likely set the speed, by what the measurements and upper bounds say now, not the
        draws (default True). A bush and a grass patch felt together while grass was believed the
        costlier give grass the draw; grass measured cheap and bush costly since make it the
        bush's (on first missions of fields 0-33 with swapped priors, 32 of 68 such draws went to
        the type that had not set the speed). On 240 campaigns (sites 0-11, 20-31 and 40-63 of
        each kind of prior): missions 2 to 4 above regret 1.08, 19 of 720 without, 13 with;
        medians of missions 2 to 4 1.0063, 1.0012, 1.0025 without and 1.0073, 1.0012, 1.0013
        with (paired, 22 against 22, 27 against 24, 24 against 19 missions: no difference by a
        sign test); first missions of fields 0-67 1.0246 without, 1.0254 with.
    voi : float
        Value of information: before the first plan (:meth:`consider`), a type never measured is
        tried at ``voi_optimism`` when that cuts the planned route's cost by at least this fraction
        (0: never; then only ``explore_above`` and ``campaign_optimism`` decide). Default 0.1, chosen
        by ``benchmarks/bench_learning.py`` on first missions of fields 0-33 of each kind of prior
        (median regret 1.036 at 0, 1.035 at 0.05, 1.033 at 0.07, 1.033 at 0.1, 1.032 at 0.15 with
        ``voi_optimism`` 2; with right priors 1.001, 1.012, 1.003, 1.002, 1.001; swapped 1.073, 1.046,
        1.045, 1.051, 1.055).
    voi_optimism : float
        ``k`` of a type :meth:`consider` chose to try, until it is felt (default 6: first-mission
        median 1.033 at 2, 1.028 at 4, 1.024 at 6, 1.026 at 8 on the same fields; with pessimistic
        priors 1.076, 1.063, 1.022, 1.032).
    same_type : str
        The meter's rule for several overlapped instances of one type
        (:class:`~vegplan.mission.proprioception.SlowdownMeter`): ``bound`` (default: an upper
        bound of them all, as for different types), ``fallback`` or ``most``.
    """

    name = "explore"

    def __init__(self, optimism: float = 2.0, prior_weight: float = 0.25, gate_z: float = 4.0,
                 repaint_rel: float = 0.02, solid_cost: float = 240.0, bounds: bool = True,
                 window_s: float = 0.5, conflict: float = 0.0, spread_weight: float = 1.0,
                 same_type: str = "bound", refine_s: float = 1.0, optimism_decay: float = 0.0,
                 explore_above: float = 150.0, campaign_optimism: float = 1.0,
                 instance_bounds: bool = True, gate_prior: bool = False, solid_spread: float = 15.0,
                 voi: float = 0.1, voi_optimism: float = 6.0, reattribute: bool = True) -> None:
        check_numbers((("prior_weight", prior_weight), ("gate_z", gate_z), ("window_s", window_s),
                       ("spread_weight", spread_weight)), strict=True, prefix="explore learner option ")
        check_numbers((("optimism", optimism), ("repaint_rel", repaint_rel), ("conflict", conflict),
                       ("optimism_decay", optimism_decay), ("explore_above", explore_above),
                       ("campaign_optimism", campaign_optimism), ("solid_spread", solid_spread), ("voi", voi),
                       ("voi_optimism", voi_optimism), ("refine_s", refine_s)), prefix="explore learner option ")
        if isinstance(solid_cost, bool) or not isinstance(solid_cost, (int, float)) or not FREE <= solid_cost <= LETHAL:
            raise ValueError(f"explore learner option solid_cost must be in [0, 254] (costmap units), got {solid_cost!r}")
        for n, b in (("bounds", bounds), ("instance_bounds", instance_bounds), ("gate_prior", gate_prior),
                     ("reattribute", reattribute)):
            if not isinstance(b, (bool, np.bool_)):
                raise ValueError(f"explore learner option {n} must be true or false, got {b!r}")
        if voi >= 1.0:
            raise ValueError(f"explore learner option voi must be a fraction of the route's cost below 1, got {voi!r}")
        self.optimism = float(optimism)
        self.prior_weight = float(prior_weight)
        self.gate_z = float(gate_z)
        self.repaint_rel = float(repaint_rel)
        self.solid_cost = float(solid_cost)
        self.use_bounds = bool(bounds)
        self.conflict = float(conflict)
        self.spread_weight = float(spread_weight)
        self.optimism_decay = float(optimism_decay)
        self.explore_above = float(explore_above)
        self.campaign_optimism = float(campaign_optimism)
        self.instance_bounds = bool(instance_bounds)
        self.gate_prior = bool(gate_prior)
        self.solid_spread = float(solid_spread)
        self.voi = float(voi)
        self.voi_optimism = float(voi_optimism)
        self.reattribute = bool(reattribute)
        self.meter_options: Mapping[str, Any] = {"bounds": self.use_bounds, "window_s": float(window_s),
                                                 "same_type": same_type, "refine_s": float(refine_s),
                                                 "min_samples": 6}  # a grazed patch: 0.3 s at least

    # -- what to plan on --------------------------------------------------------------------
    def type_cost(self, state: ExploreState, t: str) -> float:
        """The cost planned for an unmeasured instance of type ``t`` (costmap units)."""
        n = state.nig[t]
        if t not in state.passable and (t in state.solid or (
                n.mu >= self.solid_cost and (n.spread <= self.solid_spread or state.counts.get(t, 0) > 0))):
            # measured solid, or believed near-lethal with confidence (a trunk, a rock, or a type a
            # blocked robot taught a mean of 254 in an earlier mission): optimism does not try
            # every one. A prior near-lethal but vague (a spread wider than solid_spread) is tried
            return LETHAL
        # a type believed cheap: trying it gains little in one mission (k 0); but a type that earlier
        # missions planned on and never measured may be much cheaper still, and every later mission
        # gains if it is (a campaign's value of information): the longer untried, the more optimistic
        untried = state.missions.get(t, 0) if state.counts.get(t, 0) == 0 else 0
        if t in state.trying and t not in state.felt and state.counts.get(t, 0) == 0:
            # chosen by consider() and not yet felt (a measurement, or an overlapped sample it most
            # likely set): tried boldly; once felt, planned as any other type
            k = self.voi_optimism + self.campaign_optimism * untried
        else:
            k = (self.optimism if n.mu >= self.explore_above else 0.0) + self.campaign_optimism * untried
        if self.optimism_decay > 0:  # optimism spent faster than the mean's std shrinks
            k *= (state.prior[t].kappa / n.kappa) ** self.optimism_decay if t in state.prior else 1.0
        return float(min(max(n.lower_bound(k), FREE), LETHAL - 1.0))

    def _costs(self, state: ExploreState) -> np.ndarray:
        painted = np.array([state.painted[t] for t in state.types], dtype=float)
        if state.guess is not None:
            painted = np.where(np.isnan(state.guess), painted, state.guess)
        planned = np.minimum(painted, state.cap)
        return np.where(np.isnan(state.measured), planned, state.measured)

    def start(self, beliefs: BeliefDB, types: Sequence[str], rng: np.random.Generator) -> ExploreState:
        types = tuple(types)
        missing = sorted(set(types) - set(beliefs))
        if missing:
            raise ValueError(f"no belief for obstacle types {missing}")
        used = set(types)
        nig = {t: b.to_nig(self.prior_weight, 1.0 + self.spread_weight) for t, b in beliefs.items() if t in used}
        counts = {t: beliefs[t].observations for t in nig}
        n = len(types)
        state = ExploreState(types, nig, counts, _readonly(np.full(n, np.nan)), _readonly(np.full(n, np.inf)),
                             frozenset(), frozenset(), {}, _readonly(np.zeros(n)),
                             {t: b for t, b in beliefs.items() if t not in used}, dict(nig),
                             {t: () for t in nig}, {t: () for t in nig},
                             {t: beliefs[t].missions for t in nig})
        painted = {t: self.type_cost(state, t) for t in nig}
        state = replace(state, painted=painted)
        return replace(state, costs=_readonly(self._costs(state)))

    def planned_costs(self, state: ExploreState) -> np.ndarray:
        return np.array(state.costs)

    def consider(self, state: ExploreState, route_cost: RouteCost) -> ExploreState:
        """Choose the never-measured types worth trying (a value of information).

        A type is tried at the bold bound ``mu - voi_optimism * mean_std`` when planning its
        instances there, the others as they are, cuts the route's planned cost by at least the
        fraction ``voi`` (or gives a route where there was none). One route per such type, on the
        costs the robot plans on otherwise.

        Parameters
        ----------
        state : ExploreState
        route_cost : callable
            ``route_cost(costs) -> float`` (:data:`RouteCost`).

        Returns
        -------
        ExploreState
            With :attr:`ExploreState.trying` set and the chosen types repainted.
        """
        cands = [t for t in sorted(state.nig) if state.counts.get(t, 0) == 0 and self.type_cost(state, t) < LETHAL]
        if self.voi <= 0 or not cands:  # nothing to weigh: no route is planned
            return state
        plain = replace(state, trying=frozenset())
        plain = replace(plain, painted={t: self.type_cost(plain, t) for t in state.nig})
        r0 = float(route_cost(self._costs(plain)))
        chosen = []
        for t in cands:
            trial = replace(plain, trying=frozenset({t}))
            c = self.type_cost(trial, t)
            if c >= plain.painted[t]:  # lethal, or no bolder than it is planned already
                continue
            rt = float(route_cost(self._costs(replace(trial, painted={**plain.painted, t: c}))))
            if math.isfinite(rt) and (not math.isfinite(r0) or rt <= (1.0 - self.voi) * r0):
                chosen.append(t)
        if not math.isfinite(r0):
            log.info("value of information: no route from the start to the goal on the planned costs; trying %s",
                     chosen or "none")
        log.debug("value of information: route cost %.1f; trying %s", r0, chosen or "none")
        new = replace(state, trying=frozenset(chosen))
        new = replace(new, painted={t: self.type_cost(new, t) for t in state.nig})
        return replace(new, costs=_readonly(self._costs(new)))

    # -- what was felt ----------------------------------------------------------------------
    def observe(self, state: ExploreState, evidence: Evidence, rng: np.random.Generator
                ) -> tuple[ExploreState, np.ndarray, Mapping[str, Any]]:
        nig = dict(state.nig)
        points, caps = dict(state.points), dict(state.caps)
        samples, felt = state.samples, set(state.felt)
        counts = dict(state.counts)
        measured = state.measured.copy()
        cap = state.cap.copy()
        guess = None if state.guess is None else state.guess.copy()
        solid, passable = set(state.solid), set(state.passable)
        info: dict[str, Any] = {}
        touched: set[str] = set()
        if isinstance(evidence, PointEvidence):
            i = int(evidence.obstacle)
            if not 0 <= i < len(state.types):
                raise IndexError(f"obstacle index {i} out of range for {len(state.types)} obstacles")
            t = state.types[i]
            y = LETHAL if evidence.blocked else float(min(max(evidence.cost, FREE), LETHAL))
            if evidence.refined and not np.isnan(measured[i]):  # replaces the instance's earlier point
                points[t] = tuple(p for p in points[t] if p[2] != i)
                counts[t] = counts.get(t, 0) - 1
            prior = nig[t]
            z = abs(y - prior.mu) / prior.predictive_std
            # a type believed solid felt passable, far from its belief: a graze (the footprint
            # sliding along a trunk it presses into by a sliver reads almost no slowdown), gated,
            # and neither the instance nor the type planned passable for it
            graze = not evidence.blocked and z > self.gate_z and self.type_cost(state, t) >= LETHAL
            if graze:  # it says nothing of what driving through would cost: reported, not fused
                return state, np.empty(0, dtype=np.int64), {"z": float(z), "gated": True, "graze": True}
            (solid if evidence.blocked else passable).add(t)
            gate = z > self.gate_z and (self.gate_prior or counts.get(t, 0) > 0)
            weight = (self.gate_z / z) ** 2 if gate else 1.0
            if not evidence.blocked:  # a noisy mean (a short or unsteady contact) counts for less
                se2 = float(evidence.cost_std) ** 2 / max(int(evidence.samples), 1)
                weight *= prior.spread ** 2 / (prior.spread ** 2 + se2)
            points[t] = points[t] + ((y, weight, i),)
            nig[t] = self._posterior(state.prior[t], points[t], caps[t])
            counts[t] = counts.get(t, 0) + 1
            measured[i] = y
            info = {"z": float(z), "gated": gate}
            touched.add(t)
        elif isinstance(evidence, BoundEvidence):
            if not self.use_bounds:
                return state, np.empty(0, dtype=np.int64), {}
            u = float(min(max(evidence.cost, FREE), LETHAL))
            info_max: dict[str, Any] = {}
            open_ = [int(j) for j in evidence.obstacles if np.isnan(measured[int(j)])
                     and self.type_cost(state, state.types[int(j)]) < LETHAL]
            if self.instance_bounds and len(open_) >= 2:
                guess = self._given_max(state, open_, u, float(evidence.cost_std), guess)
            for j in open_:  # each costs at most the sample (solids are not bounded)
                cap[j] = min(cap[j], u + evidence.cost_std)
            # judged by the measurements alone when samples are judged again later (the same basis)
            basis = self._measured_only(state.prior, points, caps) if self.reattribute else nig
            draw, capped, info_max = self._attribute(basis, state.types, open_, u, float(evidence.cost_std))
            if draw is not None:
                t, value, weight = draw
                points[t] = points[t] + ((value, weight, -1),)
                nig[t] = self._posterior(state.prior[t], points[t], caps[t])
                touched.add(t)
                felt.add(t)
            for t in capped:
                caps[t] = caps[t] + ((u, float(evidence.cost_std)),)
                nig[t] = self._posterior(state.prior[t], points[t], caps[t])
                touched.add(t)
            if open_:
                samples = samples + ((tuple(open_), u, float(evidence.cost_std)),)
            info = {"bounded_types": sorted(touched), **info_max}
        else:
            raise TypeError(f"evidence must be a PointEvidence or a BoundEvidence, got {type(evidence).__name__}")
        if self.reattribute and samples and isinstance(evidence, PointEvidence):
            # who set the speed in each overlapped sample is judged again by what the measurements
            # and upper bounds say now (not by the draws, which would vouch for themselves): a bush and a grass
            # patch felt together while grass was believed the costlier, then grass measured cheap
            # and bush costly, make the sample the bush's. Only a measurement changes that basis
            measured_only = self._measured_only(state.prior, points, caps)
            draws: dict[str, tuple[tuple[float, float, int], ...]] = {t: () for t in nig}
            caps = {t: () for t in nig}
            for ids, uu, ss in samples:
                # instances measured since are known: one measured at the sample explains it (the
                # others were below it); one measured below it did not set the speed. A type
                # measured solid since is not bounded and takes no draw
                known = [j for j in ids if not np.isnan(measured[j])]
                rest = [j for j in ids if np.isnan(measured[j]) and state.types[j] not in solid]
                if any(measured[j] >= uu - 2.0 * ss for j in known):
                    d, capped = None, list(dict.fromkeys(state.types[j] for j in rest))
                else:
                    d, capped, _ = self._attribute(measured_only, state.types, rest, uu, ss)
                if d is not None:
                    draws[d[0]] = draws[d[0]] + ((d[1], d[2], -1),)
                    felt.add(d[0])
                for t in capped:
                    caps[t] = caps[t] + ((uu, ss),)
            for t in nig:
                points[t] = tuple(p for p in points[t] if p[2] >= 0) + draws[t]
                n = self._posterior(state.prior[t], points[t], caps[t])
                if n != nig[t]:
                    touched.add(t)
                nig[t] = n
        new = replace(state, nig=nig, counts=counts, measured=_readonly(measured), cap=_readonly(cap),
                      solid=frozenset(solid), passable=frozenset(passable), points=points, caps=caps,
                      guess=None if guess is None else _readonly(guess), samples=samples, felt=frozenset(felt))
        painted = dict(state.painted)
        for t in touched:
            c = self.type_cost(new, t)
            old = painted[t]
            if (c >= LETHAL) != (old >= LETHAL) or (
                    c < LETHAL and abs(time_multiplier(c) / time_multiplier(old) - 1.0) > self.repaint_rel):
                painted[t] = c
        new = replace(new, painted=painted)
        costs = self._costs(new)
        changed = np.flatnonzero(costs != state.costs)
        return replace(new, costs=_readonly(costs)), changed, info

    def _measured_only(self, prior: Mapping[str, NIG], points: Mapping[str, tuple[tuple[float, float, int], ...]],
                       caps: Mapping[str, tuple[tuple[float, float], ...]]) -> dict[str, NIG]:
        """Each type's belief from its starting one, its measurements and its upper bounds, without
        the draws (which would vouch for themselves)."""
        return {t: self._posterior(prior[t], tuple(p for p in points[t] if p[2] >= 0), caps[t]) for t in points}

    @staticmethod
    def _attribute(nig: Mapping[str, NIG], types: Sequence[str], open_: list[int], u: float, noise: float
                   ) -> tuple[tuple[str, float, float] | None, list[str], dict[str, Any]]:
        """What one overlapped sample of the unmeasured instances ``open_`` at ``u`` (costmap
        units, std ``noise``) says of their types, given the beliefs ``nig``.

        Returns
        -------
        draw : (type, value, weight) or None
            A draw of the type that most likely set the speed.
        capped : list of str
            The other types, each bounded above by ``u``.
        info : dict
            ``max_type`` and ``max_probability`` when a type of several took the draw.
        """
        kinds = {types[j] for j in open_}
        if len(kinds) == 1 and len(open_) >= 2:
            # instances of one type: the worst of them set the speed, so the sample is the type's
            # largest of n draws: fused as one draw of the type, less the expected excess of a
            # maximum (without it, "each at most" alone biases the type low, bound after bound)
            (t,) = kinds
            n_open = len(open_)
            excess = _EMAX[n_open] if n_open < len(_EMAX) else math.sqrt(2.0 * math.log(n_open))
            return (t, u - nig[t].spread * excess, 1.0), [], {}
        draw = None
        info: dict[str, Any] = {}
        rest = list(open_)
        if len(open_) >= 2:
            # of several types: one of them set the speed. The one most likely to (its density at
            # the sample times the others' chance of being below it) takes the sample as a draw of
            # its type, by that probability; the others are bounded by it
            p = dict(zip(open_, _p_worst([nig[types[j]].mu for j in open_],
                                         [math.hypot(nig[types[j]].predictive_std, noise) for j in open_], u)))
            best = max(open_, key=lambda j: (p[j], -j))
            p_best = p[best]
            if p_best >= 0.5:
                t = types[best]
                draw = (t, u, p_best)
                rest = [j for j in open_ if types[j] != t]
                info = {"max_type": t, "max_probability": p_best}
        return draw, list(dict.fromkeys(types[j] for j in rest)), info

    def _given_max(self, state: ExploreState, open_: list[int], u: float, noise: float,
                   guess: np.ndarray | None) -> np.ndarray:
        """Each overlapped instance's expected cost given that the worst of them cost ``u``.

        Instance ``j`` (``N(m_j, s_j^2)``: its earlier guess or its type's mean, the type's
        predictive std) is the worst with probability ``P_j``, proportional to its density at
        ``u`` times the others' chance of being below it; otherwise it is below ``u``. So
        ``E[c_j] = P_j u + (1 - P_j) E[c_j | c_j <= u]`` (a truncated Gaussian's mean).
        """
        out = np.full(len(state.types), np.nan) if guess is None else guess
        ms, ss = [], []
        for j in open_:
            n = state.nig[state.types[j]]
            ms.append(n.mu if np.isnan(out[j]) else float(out[j]))
            ss.append(math.hypot(n.predictive_std, noise))
        for j, m, s, p in zip(open_, ms, ss, _p_worst(ms, ss, u)):
            below = m - s * _inverse_mills((u - m) / s)
            out[j] = min(max(p * u + (1.0 - p) * below, FREE), LETHAL - 1.0)
        return out

    def _posterior(self, prior: NIG, points: tuple[tuple[float, float, int], ...],
                   caps: tuple[tuple[float, float], ...]) -> NIG:
        """A type's belief from its starting one, its measurements, then its upper bounds."""
        n = prior.posterior([p[0] for p in points], [p[1] for p in points], self.conflict)
        for u, s in caps:
            n = n.bounded(u, s)
        return n

    def beliefs(self, state: ExploreState) -> BeliefDB:
        out: dict[str, Belief] = dict(state.others)
        for t, n in state.nig.items():
            out[t] = Belief.of_nig(n, state.counts.get(t, 0), state.missions.get(t, 0) + 1)
        return BeliefDB(out)


@hookimpl
def vegplan_learners() -> list[LearnerSpec]:
    return [
        LearnerSpec(name="explore", factory="vegplan.mission.learners:ExploreLearner",
                    summary="vegplan's: NIG beliefs, unmeasured instances planned at a lower confidence bound, "
                            "bounds from overlapping patches, gated outliers"),
        LearnerSpec(name="paper", factory="vegplan.mission.learners:PaperLearner",
                    summary="the seed paper's loop: instance costs drawn, measurements fused by eqs. 1-3, "
                            "untouched instances redrawn"),
    ]
