"""vegplan's own learner (``explore``, the default): beliefs that know what they do not know.

Each type's belief is a Normal-Inverse-Gamma (:mod:`vegplan.conjugate`: the uncertainty of the
type's mean apart from the spread between its instances). An unmeasured instance is planned at a
lower confidence bound of its type's mean, ``mu - k * mean_std`` (``k`` = ``optimism``), for the
types believed costly (``explore_above``), which shrinks as the type is measured: the robot tries
what it believes costly but is unsure of, and stops trying once it knows.

- **Solids.** Types measured solid, or believed solid (mean at least ``solid_cost`` = 240 and never
  measured passable), stay lethal.
- **Stable costs.** Planned costs are not resampled: a measurement repaints the type's other
  instances only when it moves the type's time multiplier by more than ``repaint_rel``, so a
  replan changes the costmap where the belief changed.
- **Attribution.** Samples taken while several unmeasured obstacles overlap are upper bounds (the
  worst sets the speed): each instance is capped, the type most likely to have set the speed takes
  the sample as a draw, the others are bounded (:mod:`vegplan.learners._attribution`), and the
  overlapped instances are planned at their expected cost given the sample. After every
  measurement each such sample is judged again (``reattribute``).
- **Gating.** A measurement more than ``gate_z`` predictive sigmas from a belief that measurements
  back is fused with a reduced weight ``(gate_z / z)^2`` (an inflated sigma) and reported. A type
  believed solid felt passable far from its belief is a graze: reported, not fused.
- **Weight.** Every measurement counts for ``spread^2 / (spread^2 + se^2)`` of one, ``se`` the
  standard error of its samples' mean: a short or unsteady contact teaches less.
- **Trying.** A type believed cheap that earlier missions planned on and never measured is tried
  (``campaign_optimism``). A type never measured is also tried, at the bolder bound ``k`` =
  ``voi_optimism``, when planning it there cuts the route's planned cost by at least ``voi`` (a
  value of information, weighed before the first plan, :meth:`ExploreLearner.consider`).

One observation (:meth:`ExploreLearner.observe`) runs along these decisions: a point measurement
is gated (a graze stops there), weighted and fused, and the overlapped samples are judged again;
an overlapped sample caps its instances and is attributed; then the touched types are repainted.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace
from typing import Any, Mapping, Sequence

import numpy as np

from .._checks import check_numbers
from ..beliefs import Belief, BeliefDB
from ..conjugate import NIG
from ..costs import FREE, LETHAL, time_multiplier
from ._attribution import Draw, attribute, expected_given_max
from .base import BoundEvidence, Evidence, PointEvidence, RouteCost

__all__ = ["ExploreLearner", "ExploreState"]

log = logging.getLogger(__name__)

Points = tuple[tuple[float, float, int], ...]
"""A type's fused measurements: (cost, weight, instance; -1 for an overlapped sample's draw)."""
Caps = tuple[tuple[float, float], ...]
"""A type's upper bounds: (bound, its std), costmap units."""
Sample = tuple[tuple[int, ...], float, float]
"""An overlapped sample: the unmeasured instances it covered, its value and std (costmap units)."""

_NONE_CHANGED = np.empty(0, dtype=np.int64)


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
    gated : dict of str to int
        Surprising measurements of each type in a row in this mission, signed by their side
        (``discount_after``).
    discounted : frozenset of str
        Types whose carried belief was discounted in this mission (``discount_after``).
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
    gated: dict[str, int] = field(default_factory=dict)
    discounted: frozenset[str] = frozenset()


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass(eq=False)
class _Draft:
    """The parts of an :class:`ExploreState` one observation changes, copied to be edited (sets,
    dicts and arrays), and the types it touched; :meth:`ExploreLearner._finish` freezes them."""

    nig: dict[str, NIG]
    points: dict[str, Points]
    caps: dict[str, Caps]
    samples: tuple[Sample, ...]
    felt: set[str]
    counts: dict[str, int]
    measured: np.ndarray
    cap: np.ndarray
    guess: np.ndarray | None
    solid: set[str]
    passable: set[str]
    touched: set[str] = field(default_factory=set)
    gated: dict[str, int] = field(default_factory=dict)
    discounted: set[str] = field(default_factory=set)
    prior: dict[str, NIG] = field(default_factory=dict)

    @classmethod
    def of(cls, state: ExploreState) -> _Draft:
        return cls(dict(state.nig), dict(state.points), dict(state.caps), state.samples, set(state.felt),
                   dict(state.counts), state.measured.copy(), state.cap.copy(),
                   None if state.guess is None else state.guess.copy(), set(state.solid), set(state.passable),
                   gated=dict(state.gated), discounted=set(state.discounted), prior=dict(state.prior))


class ExploreLearner:
    """vegplan's learner (see the module notes).

    Besides the obstacle types, it asks the mission for a resistance map of the slowdowns no mapped
    obstacle explains (:attr:`resistance`, :mod:`vegplan.learners.resistance`): vegetation the map
    misses.

    The defaults were chosen with ``benchmarks/bench_learning.py`` (first missions, and campaigns
    of missions carrying their beliefs, on generated fields with right, wrong and random priors);
    its measured figures are in the documentation's results page, not here.

    Parameters
    ----------
    optimism : float
        ``k`` of the lower confidence bound ``mu - k * mean_std`` an unmeasured instance is
        planned at (0: plan on the mean).
    prior_weight : float
        What a Gaussian prior (a scenario's, or a belief file of version 1) is worth, in
        measurements (default 0.25: a prior's mean is only as sure as a quarter of a
        measurement, so a wrong one gives way after the first; chosen with ``optimism``).
    gate_z : float
        A measurement farther than this many predictive sigmas from its type's belief is fused
        with weight ``(gate_z / z)^2`` and reported as gated.
    gate_prior : bool
        Gate measurements against a belief no measurement backs yet (a scenario's prior) too.
        Default False: the first measurement of a type far from its prior is what a wrong prior
        looks like, not an outlier.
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
        are; a prior of N(245, 30) is a guess, planned optimistically like any costly type.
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
        gains little, while a type believed costly is avoided, so never learnt, unless it is tried.
    optimism_decay : float
        ``optimism`` is multiplied by ``(kappa_start / kappa) ** optimism_decay``: 0 keeps it (the
        bound shrinks as the mean's std, ``1 / sqrt(kappa)``), 0.5 makes it shrink as ``1 / kappa``.
    campaign_optimism : float
        Added to ``k`` once per earlier mission (the belief file's ``missions``) that planned on
        a type and never measured it, whatever its mean: in a campaign, trying such a type once
        pays in every later mission if it is cheaper than believed, and the longer it has gone
        untried the more optimistic its bound (0: never). Chosen on campaigns of four missions
        (``benchmarks/bench_learning.py --campaign``).
    instance_bounds : bool
        Plan an instance that was part of an overlapped sample at its expected cost given the
        sample (:func:`~vegplan.learners._attribution.expected_given_max`: the chance it was the
        worst times the sample, plus its mean below the sample otherwise), instead of its type's
        cost: a patch of costly bushes that the robot felt together, without a point measurement
        of any, is avoided next.
    refine_s : float
        While the robot stays in a measured patch, every further ``refine_s`` seconds of samples
        refine its measurement (0: measured once).
    reattribute : bool
        After every measurement, judge each overlapped sample of the mission again: which type
        most likely set the speed, by what the measurements and upper bounds say now, not the
        draws (default True). A bush and a grass patch felt together while grass was believed the
        costlier give grass the draw; grass measured cheap and bush costly since make it the
        bush's.
    voi : float
        Value of information: before the first plan (:meth:`consider`), a type never measured is
        tried at ``voi_optimism`` when that cuts the planned route's cost by at least this fraction
        (0: never; then only ``explore_above`` and ``campaign_optimism`` decide).
    voi_optimism : float
        ``k`` of a type :meth:`consider` chose to try, until it is felt.
    same_type : str
        The meter's rule for several overlapped instances of one type
        (:class:`~vegplan.mission.proprioception.SlowdownMeter`): ``bound`` (default: an upper
        bound of them all, as for different types), ``fallback`` or ``most``.
    apart_cost : float
        Robust type update: of a type's three or more measured instances, one farther than
        ``max(apart_cost, 4 x`` the scaled median absolute deviation``)`` (costmap units) from
        their median is *apart* (a mislabelled instance, a patch unlike its kind): it keeps its own
        measured cost, and counts ``apart_weight`` of a measurement in its type's belief.
    apart_weight : float
        What an instance apart counts in its type's belief (0: nothing).
    discount_after : int
        Change between missions: when this many measurements of a type in a row in one mission
        are more than ``discount_z`` predictive sigmas from its belief, on the same side, and the
        belief was carried from earlier missions, the carried belief is discounted (to a prior
        worth ``prior_weight`` measurements, its mean kept) and the mission's measurements count
        in full, so that the belief moves; 0 never discounts.
    discount_z : float
        What a surprise is, in predictive sigmas (``discount_after``).
    discount_draw_z : float
        An overlapped sample's draw (the sample as the type that most likely set the speed) counts
        in the run of surprises (``discount_after``) as a measurement does, unless it lies farther
        than this many predictive sigmas from the type's belief: that far, the sample is more
        likely another obstacle's speed (the patch just left, whose slowdown the robot still has
        while it speeds up again) than its type's change; 0: draws never count. A type whose
        patches the robot only felt overlapped (a bush cluster) moves in the mission of a jump,
        not missions later.
    """

    name = "explore"

    def __init__(self, optimism: float = 2.0, prior_weight: float = 0.25, gate_z: float = 4.0,
                 repaint_rel: float = 0.02, solid_cost: float = 240.0, bounds: bool = True,
                 window_s: float = 0.5, conflict: float = 0.0, spread_weight: float = 1.0,
                 same_type: str = "bound", refine_s: float = 1.0, optimism_decay: float = 0.0,
                 explore_above: float = 150.0, campaign_optimism: float = 1.0,
                 instance_bounds: bool = True, gate_prior: bool = False, solid_spread: float = 15.0,
                 voi: float = 0.1, voi_optimism: float = 6.0, reattribute: bool = True, apart_cost: float = 60.0,
                 apart_weight: float = 0.05, discount_after: int = 2, discount_z: float = 2.0,
                 discount_draw_z: float = 8.0) -> None:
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
        check_numbers((("apart_cost", apart_cost), ("apart_weight", apart_weight), ("discount_z", discount_z),
                       ("discount_draw_z", discount_draw_z)),
                      prefix="explore learner option ")
        if isinstance(discount_after, bool) or not isinstance(discount_after, int) or discount_after < 0:
            raise ValueError(f"explore learner option discount_after must be a non-negative integer, "
                             f"got {discount_after!r}")
        self.apart_cost = float(apart_cost)
        self.apart_weight = float(apart_weight)
        self.discount_after = int(discount_after)
        self.discount_z = float(discount_z)
        self.discount_draw_z = float(discount_draw_z)
        self.resistance = True
        """Learn a resistance map of the slowdowns no mapped obstacle explains (the learning core
        keeps it, :class:`vegplan.learners.resistance.ResistanceLearner`)."""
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
        chosen = [t for t in cands if self._worth_trying(plain, t, r0, route_cost)]
        if not math.isfinite(r0):
            log.info("value of information: no route from the start to the goal on the planned costs; trying %s",
                     chosen or "none")
        log.debug("value of information: route cost %.1f; trying %s", r0, chosen or "none")
        new = replace(state, trying=frozenset(chosen))
        new = replace(new, painted={t: self.type_cost(new, t) for t in state.nig})
        return replace(new, costs=_readonly(self._costs(new)))

    def _worth_trying(self, plain: ExploreState, t: str, r0: float, route_cost: RouteCost) -> bool:
        """Whether planning type ``t`` at the bold bound cuts the route's cost ``r0`` (on the costs
        ``plain`` plans on) by the fraction ``voi``, or gives a route where there was none."""
        trial = replace(plain, trying=frozenset({t}))
        c = self.type_cost(trial, t)
        if c >= plain.painted[t]:  # lethal, or no bolder than it is planned already
            return False
        rt = float(route_cost(self._costs(replace(trial, painted={**plain.painted, t: c}))))
        return math.isfinite(rt) and (not math.isfinite(r0) or rt <= (1.0 - self.voi) * r0)

    # -- what was felt ----------------------------------------------------------------------
    def observe(self, state: ExploreState, evidence: Evidence, rng: np.random.Generator
                ) -> tuple[ExploreState, np.ndarray, Mapping[str, Any]]:
        """Fuse one point measurement or one overlapped sample (see the module notes).

        Returns
        -------
        state : ExploreState
        changed : numpy.ndarray
            The instances whose planned cost changed.
        info : dict
            For a measurement, ``z`` (its distance from the belief, predictive sigmas) and
            ``gated`` (``graze`` too when it was a graze, and then not fused); for a sample,
            ``bounded_types`` (the types it moved) and, when one type of several took it as a
            draw, ``max_type`` and ``max_probability``.
        """
        if isinstance(evidence, PointEvidence):
            return self._observe_point(state, evidence)
        if isinstance(evidence, BoundEvidence):
            return self._observe_bound(state, evidence)
        raise TypeError(f"evidence must be a PointEvidence or a BoundEvidence, got {type(evidence).__name__}")

    def _observe_point(self, state: ExploreState, evidence: PointEvidence
                       ) -> tuple[ExploreState, np.ndarray, Mapping[str, Any]]:
        """A point measurement: gated (a graze is reported and not fused), weighted, fused as the
        instance's cost and a draw of its type; then the overlapped samples judged again."""
        i = int(evidence.obstacle)
        if not 0 <= i < len(state.types):
            raise IndexError(f"obstacle index {i} out of range for {len(state.types)} obstacles")
        t = state.types[i]
        y = LETHAL if evidence.blocked else float(min(max(evidence.cost, FREE), LETHAL))
        d = _Draft.of(state)
        if evidence.refined and not np.isnan(d.measured[i]):  # replaces the instance's earlier point
            d.points[t] = tuple(p for p in d.points[t] if p[2] != i)
            d.counts[t] = d.counts.get(t, 0) - 1
        prior = d.nig[t]
        z = abs(y - prior.mu) / prior.predictive_std
        if self._is_graze(state, t, z, evidence.blocked):  # says nothing of what driving through would cost
            return state, _NONE_CHANGED.copy(), {"z": float(z), "gated": True, "graze": True}
        (d.solid if evidence.blocked else d.passable).add(t)
        gate, weight = self._gate(prior, z, d.counts.get(t, 0), evidence)
        d.points[t] = d.points[t] + ((y, weight, i),)
        self._refit(d, self._discount(state, d, t, (y - prior.mu) / prior.predictive_std), t)
        d.counts[t] = d.counts.get(t, 0) + 1
        d.measured[i] = y
        d.touched.add(t)
        if self.reattribute and d.samples:
            self._reattribute(d, state)
        return self._finish(state, d, {"z": float(z), "gated": gate})

    def _discount(self, state: ExploreState, d: _Draft, t: str, z: float) -> Mapping[str, NIG]:
        """A measurement of type ``t`` ``z`` predictive sigmas from its belief (signed): surprises
        (``|z| > discount_z``) on the same side are counted, and once ``discount_after`` of them in
        a row came in this mission against a belief carried from earlier ones (worth more than a
        prior), that belief is discounted and this mission's measurements of ``t`` count in full.
        The starting beliefs to refit ``t`` from."""
        n = d.gated.get(t, 0)
        if abs(z) > self.discount_z:
            n = n + 1 if n > 0 and z > 0 else (n - 1 if n < 0 and z < 0 else (1 if z > 0 else -1))
        else:
            n = 0
        d.gated[t] = n
        p = state.prior[t]
        if not self.discount_after or abs(n) < self.discount_after or t in d.discounted \
                or p.kappa <= self.prior_weight * (1.0 + 1e-9):
            return d.prior
        d.prior[t] = NIG.from_gaussian(p.mu, p.spread, self.prior_weight, 1.0 + self.spread_weight)
        d.points[t] = tuple((y, 1.0 if i >= 0 else w, i) for y, w, i in d.points[t])
        d.discounted.add(t)
        log.info("type %s: %d measurements gated against the carried belief; it is discounted", t, d.gated[t])
        return d.prior

    def _is_graze(self, state: ExploreState, t: str, z: float, blocked: bool) -> bool:
        """A type believed solid felt passable, far from its belief: a graze (the footprint sliding
        along a trunk it presses into by a sliver reads almost no slowdown). Neither the instance
        nor the type is planned passable for it."""
        return not blocked and z > self.gate_z and self.type_cost(state, t) >= LETHAL

    def _gate(self, prior: NIG, z: float, count: int, evidence: PointEvidence) -> tuple[bool, float]:
        """Gating and weight: whether a measurement ``z`` predictive sigmas from ``prior`` (its
        type's belief, backed by ``count`` measurements) is an outlier, and the weight it is
        fused with (``(gate_z / z)^2`` if so; less for a noisy mean, a short or unsteady contact)."""
        gate = z > self.gate_z and (self.gate_prior or count > 0)
        weight = (self.gate_z / z) ** 2 if gate else 1.0
        if not evidence.blocked:
            se2 = float(evidence.cost_std) ** 2 / max(int(evidence.samples), 1)
            weight *= prior.spread ** 2 / (prior.spread ** 2 + se2)
        return gate, weight

    def _observe_bound(self, state: ExploreState, evidence: BoundEvidence
                       ) -> tuple[ExploreState, np.ndarray, Mapping[str, Any]]:
        """An overlapped sample: each unmeasured, passable instance capped (and guessed at its
        expected cost given the sample), the sample attributed to the type that most likely set
        the speed, the other types bounded, and the sample kept to be judged again."""
        if not self.use_bounds:
            return state, _NONE_CHANGED.copy(), {}
        u = float(min(max(evidence.cost, FREE), LETHAL))
        noise = float(evidence.cost_std)
        d = _Draft.of(state)
        open_ = [int(j) for j in evidence.obstacles if np.isnan(d.measured[int(j)])
                 and self.type_cost(state, state.types[int(j)]) < LETHAL]
        if self.instance_bounds and len(open_) >= 2:
            d.guess = expected_given_max(state.nig, state.types, open_, u, noise, d.guess)
        for j in open_:  # each costs at most the sample (solids are not bounded)
            d.cap[j] = min(d.cap[j], u + evidence.cost_std)
        # judged by the measurements alone when samples are judged again later (the same basis)
        basis = self._measured_only(d.prior, d.points, d.caps) if self.reattribute else d.nig
        draw, capped, info_max = attribute(basis, state.types, open_, u, noise)
        self._take_sample(d, d.prior, draw, capped, u, noise, state)
        if open_:
            d.samples = d.samples + ((tuple(open_), u, noise),)
        return self._finish(state, d, {"bounded_types": sorted(d.touched), **info_max})

    def _take_sample(self, d: _Draft, prior: Mapping[str, NIG], draw: Draw | None, capped: list[str],
                     u: float, noise: float, state: ExploreState | None = None) -> None:
        """Fuse an attributed sample: the draw into its type (counted in the run of surprises of
        :meth:`_discount` when within ``discount_draw_z``), the bound ``u`` into the others."""
        if draw is not None:
            t, value, weight = draw
            z = (value - d.nig[t].mu) / d.nig[t].predictive_std
            d.points[t] = d.points[t] + ((value, weight, -1),)
            if state is not None and 0.0 < self.discount_draw_z and abs(z) <= self.discount_draw_z:  # in the run
                prior = self._discount(state, d, t, z)
            self._refit(d, prior, t)
            d.touched.add(t)
            d.felt.add(t)
        for t in capped:
            d.caps[t] = d.caps[t] + ((u, noise),)
            self._refit(d, prior, t)
            d.touched.add(t)

    def _reattribute(self, d: _Draft, state: ExploreState) -> None:
        """Judge every overlapped sample again, by what the measurements and upper bounds say now.

        Not by the draws, which would vouch for themselves: a bush and a grass patch felt together
        while grass was believed the costlier, then grass measured cheap and bush costly, make the
        sample the bush's. Only a measurement changes that basis. Each type's draws and bounds are
        rebuilt from the samples, and its belief refitted."""
        basis = self._measured_only(d.prior, d.points, d.caps)
        draws: dict[str, Points] = {t: () for t in d.nig}
        d.caps = {t: () for t in d.nig}
        for ids, u, noise in d.samples:
            draw, capped = self._judge_sample(basis, state.types, d, ids, u, noise)
            if draw is not None:
                draws[draw[0]] = draws[draw[0]] + ((draw[1], draw[2], -1),)
                d.felt.add(draw[0])
            for t in capped:
                d.caps[t] = d.caps[t] + ((u, noise),)
        for t in d.nig:
            d.points[t] = tuple(p for p in d.points[t] if p[2] >= 0) + draws[t]
            n = self._posterior(d.prior[t], d.points[t], d.caps[t])
            if n != d.nig[t]:
                d.touched.add(t)
            d.nig[t] = n

    @staticmethod
    def _judge_sample(basis: Mapping[str, NIG], types: Sequence[str], d: _Draft, ids: tuple[int, ...], u: float,
                      noise: float) -> tuple[Draw | None, list[str]]:
        """One overlapped sample judged again. Instances measured since are known: one measured at
        the sample explains it (the others were below it, so bounded); one measured below it did
        not set the speed. A type measured solid since is not bounded and takes no draw."""
        known = [j for j in ids if not np.isnan(d.measured[j])]
        rest = [j for j in ids if np.isnan(d.measured[j]) and types[j] not in d.solid]
        if any(d.measured[j] >= u - 2.0 * noise for j in known):
            return None, list(dict.fromkeys(types[j] for j in rest))
        draw, capped, _ = attribute(basis, types, rest, u, noise)
        return draw, capped

    def _finish(self, state: ExploreState, d: _Draft, info: Mapping[str, Any]
                ) -> tuple[ExploreState, np.ndarray, Mapping[str, Any]]:
        """Refinement: the draft frozen into the new state, the touched types repainted, and the
        instances whose planned cost changed."""
        new = replace(state, nig=d.nig, counts=d.counts, measured=_readonly(d.measured), cap=_readonly(d.cap),
                      solid=frozenset(d.solid), passable=frozenset(d.passable), points=d.points, caps=d.caps,
                      guess=None if d.guess is None else _readonly(d.guess), samples=d.samples,
                      felt=frozenset(d.felt), gated=d.gated, discounted=frozenset(d.discounted), prior=d.prior)
        new = replace(new, painted=self._repainted(state.painted, new, d.touched))
        costs = self._costs(new)
        changed = np.flatnonzero(costs != state.costs)
        return replace(new, costs=_readonly(costs)), changed, info

    def _repainted(self, painted: Mapping[str, float], new: ExploreState, touched: set[str]) -> dict[str, float]:
        """The cost planned for each type's unmeasured instances: a touched type is repainted when
        it turned lethal or passable, or its time multiplier moved by more than ``repaint_rel``."""
        out = dict(painted)
        for t in touched:
            c = self.type_cost(new, t)
            old = out[t]
            if (c >= LETHAL) != (old >= LETHAL) or (
                    c < LETHAL and abs(time_multiplier(c) / time_multiplier(old) - 1.0) > self.repaint_rel):
                out[t] = c
        return out

    def _refit(self, d: _Draft, prior: Mapping[str, NIG], t: str) -> None:
        """Type ``t``'s belief in the draft recomputed from its start, measurements and bounds."""
        d.nig[t] = self._posterior(prior[t], d.points[t], d.caps[t])

    def _measured_only(self, prior: Mapping[str, NIG], points: Mapping[str, Points],
                       caps: Mapping[str, Caps]) -> dict[str, NIG]:
        """Each type's belief from its starting one, its measurements and its upper bounds, without
        the draws (which would vouch for themselves)."""
        return {t: self._posterior(prior[t], tuple(p for p in points[t] if p[2] >= 0), caps[t]) for t in points}

    def _apart(self, points: Points) -> set[int]:
        """The instances apart from their type among its measured ones (``apart_cost``)."""
        inst = [p for p in points if p[2] >= 0]
        if len(inst) < 3 or self.apart_cost <= 0:
            return set()
        ys = np.array([p[0] for p in inst])
        med = float(np.median(ys))
        thr = max(self.apart_cost, 4.0 * 1.4826 * float(np.median(np.abs(ys - med))))
        return {p[2] for p in inst if abs(p[0] - med) > thr}

    def felt_passable(self, state: ExploreState, index: int) -> bool:
        """Whether instance ``index``'s type was felt passable (measured passable, or an overlapped
        sample set the speed by it) and it was never measured blocked: a robot held on such an
        instance is held by something the map does not put there (a trunk it shifted, one it
        misses), not by the type."""
        t = state.types[int(index)]
        return t not in state.solid and (t in state.passable or t in state.felt)

    def apart(self, state: ExploreState) -> dict[int, float]:
        """The instances learnt apart from their type: index -> its measured cost (costmap units)."""
        out: dict[int, float] = {}
        for t, pts in state.points.items():
            for i in sorted(self._apart(pts)):
                out[i] = float(state.measured[i])
        return out

    def _posterior(self, prior: NIG, points: Points, caps: Caps) -> NIG:
        """A type's belief from its starting one, its measurements (an instance apart counting
        ``apart_weight``), then its upper bounds."""
        apart = self._apart(points)
        if apart:
            points = tuple((y, w * self.apart_weight if i in apart else w, i) for y, w, i in points)
        n = prior.posterior([p[0] for p in points], [p[1] for p in points], self.conflict)
        for u, s in caps:
            n = n.bounded(u, s)
        return n

    def beliefs(self, state: ExploreState) -> BeliefDB:
        """Each type's belief as a :class:`~vegplan.beliefs.Belief` (its NIG kept), with its
        measurements counted and this mission counted among those that planned on it."""
        out: dict[str, Belief] = dict(state.others)
        for t, n in state.nig.items():
            out[t] = Belief.of_nig(n, state.counts.get(t, 0), state.missions.get(t, 0) + 1)
        return BeliefDB(out)
