"""What a benchmark sweep asks for, and its expansion into run keys.

A :class:`BenchRequest` names scenarios, planner entries (a label, a registered planner, its
options: one planner may appear twice under two labels), a mode (``query``: one plan per world;
``mission``: a whole learning mission per world and baseline; ``campaign``: the scenarios as one
site's missions in order, the beliefs carried from each to the next), seeds and, in query mode,
random start/goal pairs. :meth:`BenchRequest.expand` turns it into :class:`RunKey` values, one per run:
scenarios x planners x seeds x pairs (query) or x baselines (mission). A key identifies a run in
the result store: a sweep that is run again skips the keys it already holds.

Examples
--------
>>> req = BenchRequest(("field",), parse_planners("astar,greedy=astar", ["greedy.heuristic_weight=1.5"]),
...                    seeds=2)
>>> [(k.label, k.options, k.seed) for k in req.expand()]  # doctest: +NORMALIZE_WHITESPACE
[('astar', '{}', 0), ('astar', '{}', 1), ('greedy', '{"heuristic_weight": 1.5}', 0),
 ('greedy', '{"heuristic_weight": 1.5}', 1)]
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any, Literal, Mapping, Sequence

from ..mission.baselines import get_baseline
from ..errors import VegplanError
from ..specs import parse_option_value

__all__ = ["MAX_CAMPAIGN_SEEDS", "MAX_CAMPAIGN_MISSIONS", "BenchError", "PlannerEntry", "RunKey", "BenchRequest", "parse_planners", "MODES", "SWEEP_MODES", "Mode"]

Mode = Literal["query", "mission", "campaign"]
"""What a benchmark runs: one plan per world, a whole mission per world and baseline, or a
campaign of missions (:mod:`vegplan.bench.campaign`)."""
MODES: tuple[Mode, ...] = ("query", "mission", "campaign")
"""Every :data:`Mode`."""
SWEEP_MODES: tuple[Mode, ...] = ("query", "mission")
"""The modes whose runs are keyed, stored and resumed (:meth:`BenchRequest.expand`)."""


MAX_CAMPAIGN_SEEDS = 100_000
"""Most seeds (campaigns per learner) one campaign may have."""
MAX_CAMPAIGN_MISSIONS = 1_000_000
"""Most missions (learners and the oracle x seeds x scenarios) one campaign may run."""


class BenchError(VegplanError, ValueError):
    """A benchmark request that cannot run (bad planner list, option, mode or count)."""


def _canonical(options: Mapping[str, Any]) -> str:
    try:
        return json.dumps(dict(options), sort_keys=True, separators=(", ", ": "))
    except TypeError as e:
        raise BenchError(f"planner options must be JSON values: {e}") from None


@dataclass(frozen=True)
class PlannerEntry:
    """One planner of a sweep.

    Attributes
    ----------
    label : str
        The name its rows and plots carry (unique in a request).
    planner : str
        A registered planner name (``vegplan plugins``).
    options : str
        Its keyword options as canonical JSON (sorted keys), so that the entry hashes and keys
        compare as text.
    """

    label: str
    planner: str
    options: str = "{}"

    @property
    def option_dict(self) -> dict[str, Any]:
        """The options as a dictionary."""
        return dict(json.loads(self.options))


def parse_planners(spec: str | Sequence[str], options: Sequence[str] = ()) -> tuple[PlannerEntry, ...]:
    """Planner entries from ``"astar,dstar_lite,w15=astar"`` and ``["w15.heuristic_weight=1.5"]``.

    Parameters
    ----------
    spec : str or sequence of str
        Comma-separated entries, each ``planner`` (labelled by its own name) or
        ``label=planner``.
    options : sequence of str
        ``label.key=value`` items; values are JSON literals where they parse (``1.5``, ``true``,
        ``"text"``), else strings. ``label`` is an entry's label (an unlabelled entry's label is
        its planner's name).

    Raises
    ------
    BenchError
        For an empty list, a repeated label, an option without ``label.`` or naming no entry.
    """
    items = [p.strip() for p in (spec.split(",") if isinstance(spec, str) else spec)]
    items = [p for p in items if p]
    if not items:
        raise BenchError("no planners given (--planners a,b,...)")
    pairs: list[tuple[str, str]] = []
    for it in items:
        label, sep, planner = it.partition("=")
        label, planner = (label.strip(), planner.strip()) if sep else (it, it)
        if not label or not planner:
            raise BenchError(f"planner entry {it!r} must be NAME or LABEL=NAME")
        if any(label == seen for seen, _ in pairs):
            raise BenchError(f"planner label {label!r} appears twice; give the second a label of its own "
                             f"(LABEL={planner})")
        pairs.append((label, planner))
    opts: dict[str, dict[str, Any]] = {label: {} for label, _ in pairs}
    for item in options:
        target, sep, raw = item.partition("=")
        label, dot, key = target.strip().partition(".")
        if not sep or not dot or not key.isidentifier():
            raise BenchError(f"option {item!r} must look like LABEL.key=value (e.g. astar.heuristic_weight=1.5)")
        if label not in opts:
            raise BenchError(f"option {item!r} names no planner of this sweep; labels: {', '.join(opts)}")
        opts[label][key] = parse_option_value(raw)
    return tuple(PlannerEntry(label, planner, _canonical(opts[label])) for label, planner in pairs)


@dataclass(frozen=True, order=True)
class RunKey:
    """The identity of one run; two runs with equal keys are the same run.

    Attributes
    ----------
    scenario : str
        The scenario's name.
    label, planner : str
        The planner entry's label and registered name.
    options : str
        The planner's options, canonical JSON.
    mode : str
        ``query`` or ``mission``.
    seed : int
        Seeds the instance costs drawn from the beliefs, a seeded planner, the random pairs
        (query) and the hidden world and noise (mission).
    pair : int
        Query mode: 0 is the scenario's own start and goal, ``k >= 1`` the k-th random pair.
        Mission mode: 0.
    baseline : str
        Mission mode: ``learning`` (with the default learner), ``learning:<learner>`` or a baseline
        (:mod:`vegplan.mission.baselines`); query mode: ``""``.
    simulator : str
        Mission mode: the simulator; query mode: ``""``.
    """

    scenario: str
    label: str
    planner: str
    options: str
    mode: str
    seed: int
    pair: int = 0
    baseline: str = ""
    simulator: str = ""

    @property
    def id(self) -> str:
        """The key as one canonical text (the store's primary key)."""
        return json.dumps([self.scenario, self.label, self.planner, self.options, self.mode, self.seed, self.pair,
                           self.baseline, self.simulator])


@dataclass(frozen=True)
class BenchRequest:
    """A benchmark sweep.

    Attributes
    ----------
    scenarios : tuple of str
        Scenario names (each must be unique; the command resolves files and built-ins to them).
    planners : tuple of PlannerEntry
    mode : str
        ``query`` (default), ``mission`` or ``campaign`` (:data:`Mode`). A campaign runs one
        planner, and is not expanded into run keys: :func:`vegplan.bench.run_bench` runs it.
    seeds : int
        Seeds ``0 .. seeds - 1``.
    pairs : int
        Query mode: 0 (default) plans the scenario's own start and goal; ``K > 0`` plans ``K``
        random start/goal pairs instead (pairs ``1 .. K``).
    baselines : tuple of str
        Mission mode: ``learning`` and/or baselines; the ``oracle`` is always added, since
        regret is measured against it.
    simulator : str
        Mission and campaign modes: the simulator (default ``kinematic``).
    """

    scenarios: tuple[str, ...]
    planners: tuple[PlannerEntry, ...]
    mode: Mode = "query"
    seeds: int = 1
    pairs: int = 0
    baselines: tuple[str, ...] = ("learning",)
    simulator: str = "kinematic"
    seeded_planners: frozenset[str] = field(default_factory=frozenset)
    """Planner names that take a ``seed`` option: given the run's seed unless set explicitly."""
    learners: tuple[str, ...] = ()
    """Mission mode: the learners the ``learning`` baseline runs with, one run each (its key's
    baseline is then ``learning:<learner>``); empty: the default learner (baseline ``learning``)."""

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise BenchError(f"mode must be query or mission, or campaign, got {self.mode!r}")
        if not self.scenarios:
            raise BenchError("no scenarios given")
        if len(set(self.scenarios)) != len(self.scenarios):
            raise BenchError(f"scenario names repeat: {list(self.scenarios)}")
        if not self.planners:
            raise BenchError("no planners given")
        for what, n, low in (("seeds", self.seeds, 1), ("pairs", self.pairs, 0)):
            if isinstance(n, bool) or not isinstance(n, int) or n < low:
                raise BenchError(f"--{what} must be an integer >= {low}, got {n!r}")
        if len(set(self.learners)) != len(self.learners) or not all(isinstance(n, str) and n for n in self.learners):
            raise BenchError(f"--learners must name each learner once, got {list(self.learners)}")
        if self.mode == "campaign":
            self._check_campaign()
            return
        if self.mode == "mission":
            if self.pairs:
                raise BenchError("--pairs is for query mode; a mission drives the scenario's own start and goal")
            for b in self.baselines:
                try:
                    get_baseline(b.partition(":")[0])
                except VegplanError as e:
                    raise BenchError(str(e)) from None

    def check_planner_options(self) -> None:
        """Each planner entry's options against its planner's option table (an installed one; an
        unknown name is the registry's to refuse), before anything runs: a campaign request does
        it when it is made, ``vegplan bench`` in every mode.

        Raises
        ------
        BenchError
            Naming the entry, the planner, the option and the value.
        """
        from ..errors import PluginOptionError
        from ..registry import get_registry

        reg = get_registry()
        names = set(reg.planner_names())
        for e in self.planners:
            if e.planner in names:
                try:
                    reg.check_options("planner", e.planner, e.option_dict)
                except PluginOptionError as err:
                    raise BenchError(f"--planners {e.label}: {err}") from None

    def _check_campaign(self) -> None:
        """A campaign's own rules: one planner, no query or mission-mode options, a bounded number
        of missions (each campaign's job list is held in memory)."""
        if len(self.planners) != 1:
            raise BenchError(f"a campaign runs one planner, got {len(self.planners)} (--planners NAME)")
        self.check_planner_options()  # a sweep's planners are made once by checked_request; a campaign's are not
        if self.pairs:
            raise BenchError("--pairs is for query mode; a campaign drives each scenario's own start and goal")
        if tuple(self.baselines) not in ((), ("learning",)):
            raise BenchError(f"--baselines is for mission mode, got {','.join(self.baselines)}; a campaign compares "
                             "learners (--learners), each against the oracle")
        missions = self.seeds * len(self.scenarios) * (max(len(self.learners), 1) + 1)  # + the oracle's
        if self.seeds > MAX_CAMPAIGN_SEEDS or missions > MAX_CAMPAIGN_MISSIONS:
            raise BenchError(f"--seeds {self.seeds}: the campaign would run {missions:,} missions, more than the "
                             f"{MAX_CAMPAIGN_MISSIONS:,} one campaign may (seeds at most {MAX_CAMPAIGN_SEEDS:,})")

    @property
    def mission_baselines(self) -> tuple[str, ...]:
        """The baselines a mission sweep runs: those asked for, and the oracle."""
        out: tuple[str, ...] = tuple(dict.fromkeys(self.baselines))
        if self.learners:
            out = tuple(dict.fromkeys(x for b in out for x in
                                      ((f"learning:{n}" for n in self.learners) if b == "learning" else (b,))))
        return out if "oracle" in out else out + ("oracle",)

    def options_for(self, entry: PlannerEntry, seed: int) -> str:
        """The entry's options for a run with ``seed`` (a seeded planner gets the seed)."""
        opts = entry.option_dict
        if entry.planner in self.seeded_planners and "seed" not in opts:
            opts["seed"] = int(seed)
        return _canonical(opts)

    def expand(self) -> list[RunKey]:
        """Every run of the sweep, in a stable order (scenario, planner, seed, pair or baseline).

        Raises
        ------
        BenchError
            For a campaign, whose missions are chained, not keyed runs.
        """
        if self.mode not in SWEEP_MODES:
            raise BenchError("a campaign's missions are chained, not expanded into run keys: run it with run_bench")
        keys: list[RunKey] = []
        for sc in self.scenarios:
            for e in self.planners:
                for seed in range(self.seeds):
                    opts = self.options_for(e, seed)
                    if self.mode == "query":
                        for pair in (range(1, self.pairs + 1) if self.pairs else (0,)):
                            keys.append(RunKey(sc, e.label, e.planner, opts, "query", seed, pair))
                    else:
                        for b in self.mission_baselines:
                            keys.append(RunKey(sc, e.label, e.planner, opts, "mission", seed, 0, b, self.simulator))
        return keys
