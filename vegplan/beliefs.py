"""Beliefs about obstacle costs (DESIGN "Beliefs", seed equations 1 to 3).

Each obstacle *type* has a Gaussian belief ``N(mean, std)`` of its cost in costmap units. Each
obstacle *instance* carries a cost drawn from its type's belief. Observing an instance (from
proprioception) fixes its cost, fuses the observation into the type's belief by precision
weighting, and redraws every untouched instance of that type from the posterior.

Everything here is a pure function over small immutable values; randomness comes only from a
``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import difflib
import json
import math
import logging
import operator
import os
import sys
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any, Iterable, Iterator, Mapping, Sequence

import numpy as np

from ._io import atomic_write, read_input
from .conjugate import NIG
from .costs import FREE, LETHAL
from .errors import BeliefFileError

log = logging.getLogger(__name__)

__all__ = [
    "MAX_COUNT",
    "MAX_STD",
    "NIG_LIMITS",
    "MIN_SPREAD",
    "Belief",
    "bayes_update",
    "BeliefDB",
    "InstanceCosts",
    "BELIEF_FILE_FORMAT",
    "BeliefWarning",
    "warn_unknown_types",
]

BELIEF_FILE_FORMAT = "vegplan-beliefs"
_FILE_VERSION = 3
"""Version written for beliefs of types alone. 1: each type's ``mean``, ``std``, ``observations``;
2 adds, for beliefs kept as a Normal-Inverse-Gamma (:mod:`vegplan.conjugate`), ``kappa``, ``alpha``
and ``beta``; 3 adds ``missions`` (how many missions planned on the belief; written when not 0).
4 (:data:`_SITE_VERSION`) adds the ``site`` section. All four load."""
_SITE_VERSION = 4
"""Version written when the beliefs have a ``site`` section: what was learnt of the site itself
rather than of its obstacle types, ``resistance`` (the learnt resistance cells,
:class:`vegplan.learners.resistance.ResistanceCells`) and ``apart`` (obstacle instances learnt
apart from their type: ``{id: {"type": TYPE, "cost": C}}``, costmap units)."""
_READ_VERSIONS = (1, 2, 3, 4)


def bayes_update(mean: float, std: float, obs: float, obs_std: float | None = None) -> tuple[float, float]:
    """Fuse one Gaussian observation into a Gaussian belief (seed equations 1 to 3).

    ``P = 1 / sigma^2``; ``mu_post = (mu_prior P_prior + obs P_obs) / (P_prior + P_obs)``;
    ``sigma_post = 1 / sqrt(P_prior + P_obs)``.

    Parameters
    ----------
    mean, std : float
        Prior belief, costmap units (``std >= 0``).
    obs : float
        Observed cost, costmap units.
    obs_std : float, optional
        Standard deviation of the observation (costmap units); defaults to ``std / 2``, as in the
        paper ("its standard deviation set to 1/2 of the prior beliefs").

    Returns
    -------
    (float, float)
        Posterior mean and standard deviation. A prior with ``std == 0`` is certain and does not
        move; an observation with ``obs_std == 0`` (and an uncertain prior) is adopted exactly.

    Notes
    -----
    Computed in a form that cannot overflow for any finite inputs (``std = 1e-200`` squares to
    precisions beyond a float): the observation's weight ``w = 1 / (1 + (obs_std / std)^2)``, the
    mean ``(1 - w) mean + w obs`` (kept between the two), and the sigma
    ``a / sqrt(1 + (a / b)^2)`` with ``a, b`` the smaller and larger sigma. It raises only for
    inputs it refuses (not finite, negative sigmas), never for finite ones it accepts.

    Examples
    --------
    The paper's tree: prior N(250, 6), observation 254 (sigma 3):

    >>> m, s = bayes_update(250.0, 6.0, 254.0)
    >>> round(m, 6), round(s, 4)
    (253.2, 2.6833)
    """
    for name, v in (("mean", mean), ("std", std), ("obs", obs)):
        if not math.isfinite(v):
            raise ValueError(f"{name} must be finite, got {v!r}")
    if std < 0:
        raise ValueError(f"std must be >= 0, got {std!r}")
    if obs_std is None:
        obs_std = std / 2.0
    if not math.isfinite(obs_std) or obs_std < 0:
        raise ValueError(f"obs_std must be finite and >= 0, got {obs_std!r}")
    if std == 0.0:
        return float(mean), 0.0
    if obs_std == 0.0:
        return float(obs), 0.0
    mean, std, obs, obs_std = float(mean), float(std), float(obs), float(obs_std)
    q = obs_std / std  # may overflow to inf or underflow to 0: both are handled exactly below
    if q == math.inf:
        return mean, std  # the observation carries no weight against the prior (1 / inf^2 = 0)
    if q == 0.0:
        return obs, obs_std  # obs_std is negligible against std
    q2 = q * q  # may overflow (q > 1.3e154) or underflow: then w is 0 or 1 exactly
    w_obs = 1.0 / (1.0 + q2)
    w_prior = 1.0 / (1.0 + 1.0 / q2) if q2 > 0.0 else 0.0
    post = mean * w_prior + obs * w_obs
    lo, hi = min(mean, obs), max(mean, obs)
    post = min(max(post, lo), hi)  # a convex combination: rounding may not leave [lo, hi] (nor overflow)
    a, b = min(std, obs_std), max(std, obs_std)
    return post, a / math.sqrt(1.0 + (a / b) ** 2)


# -- what a belief file may hold: the loader refuses the rest, saving clips to it --------------
MAX_COUNT = 2**63 - 1
"""Largest ``observations`` or ``missions`` count: a :class:`Belief` saturates its counts here, so
that a file written can always be read (the loader takes counts in ``[0, MAX_COUNT]``)."""

MAX_STD = 1e6
"""Largest standard deviation (costmap units) a belief file may hold. Costs lie in ``[0, 254]``:
a Gaussian of this spread is flat over them to 1e-7, and its square (1e12) times every weight
the learners use stays far inside a float; larger values (1e154 squares to infinity) would only
crash a mission later. Saving clips a larger std here."""

NIG_LIMITS = {"kappa": (1e-6, 1e12), "alpha": (1.0 + 1e-6, 1e12), "beta": (1e-12, 1e24)}
"""``{parameter: (lowest, highest)}`` of a Normal-Inverse-Gamma belief in a file: ``kappa`` (a
pseudo-count of measurements), ``alpha`` (> 1 for a finite spread: ``alpha - 1`` divides) and
``beta`` (costmap units squared). Within them, and with the spread ``sqrt(beta / (alpha - 1))``
in ``[MIN_SPREAD, MAX_STD]``, every product and quotient of the learners' updates (``kappa *
mu^2``, ``1 / kappa``, ``beta / (alpha - 1)``, the probit update's ratios) stays finite and
normal. Saving clips parameters outside them to the nearest limit."""

MIN_SPREAD = 1e-6
"""Smallest spread between instances (costmap units) of a NIG belief in a file."""


@dataclass(frozen=True, slots=True)
class Belief:
    """A Gaussian belief of a cost.

    Attributes
    ----------
    mean, std : float
        Costmap units.
    observations : int
        How many observations have been fused into it.
    nig : NIG or None
        The full state of a Normal-Inverse-Gamma belief (:mod:`vegplan.conjugate`: the type's
        mean and the spread between its instances kept apart), when the belief is one; ``mean``
        is then its ``mu`` and ``std`` an unmeasured instance's predictive std. None for the
        seed paper's Gaussian belief.
    missions : int
        How many missions have planned on it (a learner counts them, to tell a type it has
        never tried in earlier missions from one it meets for the first time).
    """

    mean: float
    std: float
    observations: int = 0
    nig: NIG | None = None
    missions: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mean) and math.isfinite(self.std)) or self.std < 0:
            raise ValueError(f"a belief needs a finite mean and a finite std >= 0, got N({self.mean}, {self.std})")
        if self.nig is not None and not isinstance(self.nig, NIG):
            raise TypeError(f"a belief's nig must be a NIG or None, got {type(self.nig).__name__}")
        if isinstance(self.missions, bool) or not isinstance(self.missions, int) or self.missions < 0:
            raise ValueError(f"a belief's missions must be a non-negative integer, got {self.missions!r}")
        if isinstance(self.observations, bool) or not isinstance(self.observations, (int, np.integer)) \
                or self.observations < 0:
            raise ValueError(f"a belief's observations must be a non-negative integer, got {self.observations!r}")
        # counts saturate at MAX_COUNT (what a file holds); a std of -0.0 is 0 (and is written so)
        object.__setattr__(self, "observations", min(int(self.observations), MAX_COUNT))
        object.__setattr__(self, "missions", min(self.missions, MAX_COUNT))
        object.__setattr__(self, "std", float(self.std) + 0.0)

    @classmethod
    def of_nig(cls, nig: NIG, observations: int = 0, missions: int = 0) -> "Belief":
        """The belief holding ``nig``: mean ``mu``, std the predictive std of an instance."""
        return cls(nig.mu, nig.predictive_std, observations, nig, missions)

    def to_nig(self, weight: float = 1.0, alpha: float = 2.0) -> NIG:
        """This belief as a NIG: its own state if it has one, else seeded from ``N(mean, std)``
        (:meth:`NIG.from_gaussian`, worth ``weight`` measurements, the spread's ``alpha``)."""
        return self.nig if self.nig is not None else NIG.from_gaussian(self.mean, self.std, weight, alpha)

    def updated(self, obs: float, obs_std: float | None = None) -> "Belief":
        """The posterior after observing ``obs`` (see :func:`bayes_update`)."""
        m, s = bayes_update(self.mean, self.std, obs, obs_std)
        return Belief(m, s, self.observations + 1)

    def sample(self, rng: np.random.Generator, size: int | None = None) -> float | np.ndarray:
        """Draw costs from the belief, clipped to ``[0, 254]``."""
        draw = rng.normal(self.mean, self.std, size)
        return np.clip(draw, FREE, LETHAL) if size is not None else float(np.clip(draw, FREE, LETHAL))


class BeliefDB(Mapping[str, Belief]):
    """An immutable mapping from obstacle type name to :class:`Belief`.

    Load and save with :meth:`load` / :meth:`save` (JSON, atomic write), so that a mission can
    start from what an earlier one learned.

    Examples
    --------
    >>> db = BeliefDB({"tree": Belief(250.0, 6.0)})
    >>> round(db.updated("tree", 254.0)["tree"].mean, 6)
    253.2
    """

    __slots__ = ("_d", "_site")

    def __init__(self, beliefs: Mapping[str, Belief] | Iterable[tuple[str, Belief]] = (), *,
                 site: Mapping[str, Any] | None = None) -> None:
        d = dict(beliefs)
        for k, v in d.items():
            if not isinstance(k, str) or not k:
                raise ValueError(f"belief names must be non-empty strings, got {k!r}")
            if not isinstance(v, Belief):
                raise TypeError(f"belief for {k!r} must be a Belief, got {type(v).__name__}")
        self._d = MappingProxyType(d)
        self._site: Mapping[str, Any] = MappingProxyType(dict(site or {}))

    @property
    def site(self) -> Mapping[str, Any]:
        """What was learnt of the site rather than of its types (plain JSON values, read-only):
        ``resistance`` (learnt resistance cells) and ``apart`` (instances learnt apart from their
        type), each when learnt; empty for beliefs of types alone."""
        return self._site

    def with_site(self, **sections: Any) -> "BeliefDB":
        """A new database: these beliefs with ``site`` sections set (None removes one)."""
        site = {**self._site, **sections}
        return BeliefDB(self._d, site={k: v for k, v in site.items() if v is not None})

    def __getitem__(self, key: str) -> Belief:
        try:
            return self._d[key]
        except KeyError:
            raise KeyError(f"no belief for obstacle type {key!r}; known: {sorted(self._d)}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._d)

    def __reduce__(self) -> tuple[Any, ...]:  # a mappingproxy does not pickle: rebuild from a plain dict
        if self._site:
            return (_belief_db_with_site, (dict(self._d), dict(self._site)))
        return (BeliefDB, (dict(self._d),))

    def __len__(self) -> int:
        return len(self._d)

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}: N({b.mean:.4g}, {b.std:.4g})" for k, b in self._d.items())
        return f"BeliefDB({{{inner}}})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, BeliefDB) and dict(self._d) == dict(other._d) and dict(self._site) == dict(other._site)

    def __hash__(self) -> int:
        return hash(tuple(sorted(self._d.items())))

    def updated(self, type_name: str, obs: float, obs_std: float | None = None) -> "BeliefDB":
        """A new database in which ``type_name`` has fused observation ``obs``."""
        d = dict(self._d)
        d[type_name] = self[type_name].updated(obs, obs_std)
        return BeliefDB(d)

    def merged(self, other: Mapping[str, Belief]) -> "BeliefDB":
        """A new database: this one with the entries of ``other`` taking precedence (its ``site``
        sections too)."""
        site = {**self._site, **(other.site if isinstance(other, BeliefDB) else {})}
        return BeliefDB({**self._d, **other}, site=site)

    # -- files ------------------------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        def entry(b: Belief) -> dict[str, Any]:
            e: dict[str, Any] = {"mean": b.mean, "std": b.std, "observations": b.observations}
            if b.nig is not None:
                e.update(kappa=b.nig.kappa, alpha=b.nig.alpha, beta=b.nig.beta)
            if b.missions:
                e["missions"] = b.missions
            return e

        out: dict[str, Any] = {"format": BELIEF_FILE_FORMAT, "version": _SITE_VERSION if self._site else _FILE_VERSION,
                               "types": {k: entry(b) for k, b in self._d.items()}}
        if self._site:
            out["site"] = json.loads(json.dumps(dict(self._site)))  # plain, detached copies
        return out

    def within_file_limits(self) -> "BeliefDB":
        """This database with every value brought inside what a belief file may hold (the
        limits :meth:`load` checks): means clipped to ``[0, 254]``, stds to :data:`MAX_STD`, NIG
        parameters to :data:`NIG_LIMITS` (and the spread to ``[MIN_SPREAD, MAX_STD]``), subnormal
        numbers to 0; counts already saturate at :data:`MAX_COUNT`. A learner's update can leave them (a bound's
        update can move a NIG's location below 0): what is saved is always loadable."""
        return BeliefDB({k: _within_limits(b) for k, b in self._d.items()}, site=self._site)

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the database as JSON to ``path`` atomically (never a half-written file), its
        values brought inside the limits the loader checks (:meth:`within_file_limits`).

        A file other missions may write at the same time is saved through
        :class:`vegplan.beliefstore.SharedBeliefFile` (a lock and a merge of the evidence)."""
        data = json.dumps(self.within_file_limits().to_json(), indent=2, sort_keys=True).encode() + b"\n"
        atomic_write(path, lambda fh: fh.write(data))

    @classmethod
    def from_json(cls, data: Any, source: str = "<data>") -> "BeliefDB":
        """Build from the structure :meth:`to_json` writes; errors name ``source`` and the field."""
        version = _file_version(data, source)
        types = data.get("types")
        if not isinstance(types, dict):
            raise BeliefFileError(f"{source}: field 'types' must be an object of obstacle types")
        beliefs = {name: _belief_entry(name, entry, source, version) for name, entry in types.items()}
        site = _site_section(data, source, version)
        return cls(beliefs, site=site) if site else cls(beliefs)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> "BeliefDB":
        """Read a database written by :meth:`save`.

        Raises
        ------
        BeliefFileError
            If the file is missing, not a regular file of at most 256 MiB (a FIFO, a device), not
            UTF-8 JSON, nested too deeply, or a field is missing or malformed (the message names
            the file and the field).
        """
        p = Path(path)
        raw = read_input(p, "belief file", error=BeliefFileError)
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise BeliefFileError(f"{p}: not a UTF-8 text file (a belief file is JSON)") from None
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise BeliefFileError(f"{p}: not valid JSON (line {e.lineno}: {e.msg})") from None
        except RecursionError:
            raise BeliefFileError(f"{p}: JSON nested too deeply") from None
        except ValueError as e:  # e.g. an integer with more digits than Python converts
            raise BeliefFileError(f"{p}: not usable JSON ({_short(str(e))})") from None
        return cls.from_json(data, str(p))


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class InstanceCosts:
    """The belief state of a mission: type beliefs plus the current cost of every instance.

    Attributes
    ----------
    beliefs : BeliefDB
        Per-type beliefs (costmap units).
    types : tuple of str
        The type of each obstacle instance, by index.
    costs : numpy.ndarray
        Current cost of each instance (costmap units, read-only).
    observed : numpy.ndarray
        ``bool`` per instance: True once its cost was measured (its sigma is then 0 and it is
        never redrawn).
    """

    beliefs: BeliefDB
    types: tuple[str, ...]
    costs: np.ndarray
    observed: np.ndarray = field(default=None)  # type: ignore[arg-type]  # filled in __post_init__

    def __post_init__(self) -> None:
        c = np.array(self.costs, dtype=float, copy=True).ravel()
        o = (np.zeros(c.shape, bool) if self.observed is None
             else np.array(self.observed, dtype=bool, copy=True).ravel())
        if c.shape != (len(self.types),) or o.shape != c.shape:
            raise ValueError("types, costs and observed must have one entry per instance")
        if c.size and not (np.all(np.isfinite(c)) and c.min() >= FREE and c.max() <= LETHAL):
            bad = int(np.flatnonzero(~((c >= FREE) & (c <= LETHAL)))[0])
            raise ValueError(f"instance costs must be finite costmap values in [0, 254]; instance {bad} has {c[bad]!r}")
        missing = sorted(set(self.types) - set(self.beliefs))
        if missing:
            raise ValueError(f"no belief for obstacle types {missing}")
        c.setflags(write=False)
        o.setflags(write=False)
        object.__setattr__(self, "types", tuple(self.types))
        object.__setattr__(self, "costs", c)
        object.__setattr__(self, "observed", o)

    @classmethod
    def draw(cls, beliefs: BeliefDB, types: Sequence[str], rng: np.random.Generator) -> "InstanceCosts":
        """Initial instance costs, each drawn from its type's belief and clipped to [0, 254]."""
        types = tuple(types)
        costs = np.array([beliefs[t].sample(rng) for t in types], dtype=float)
        return cls(beliefs, types, costs)

    def std_of(self, index: int) -> float:
        """Standard deviation of instance ``index``'s cost: 0 once observed, else its type's."""
        return 0.0 if self.observed[index] else self.beliefs[self.types[index]].std

    def observe(self, index: int, measured: float, rng: np.random.Generator,
                obs_std: float | None = None) -> tuple["InstanceCosts", np.ndarray]:
        """Record a measurement of instance ``index`` (seed section 3.2.2).

        The instance takes the measured cost (sigma 0, observed), the type's belief fuses the
        measurement (:func:`bayes_update`), and every untouched instance of that type is redrawn
        from the posterior, in index order, with ``rng``.

        Parameters
        ----------
        index : int
            Obstacle instance index.
        measured : float
            Measured cost, costmap units (clipped to [0, 254]).
        rng : numpy.random.Generator
            Source of the redraws.
        obs_std : float, optional
            Observation sigma; defaults to half the prior's.

        Returns
        -------
        (InstanceCosts, numpy.ndarray)
            The new state and the sorted indices of the instances whose cost changed.
        """
        n = len(self.types)
        if isinstance(index, (bool, np.bool_)):
            raise TypeError(f"obstacle index must be an integer, got {index!r}")
        try:
            index = operator.index(index)
        except TypeError:
            raise TypeError(f"obstacle index must be an integer, got {index!r}") from None
        if not 0 <= index < n:
            raise IndexError(f"obstacle index {index} out of range for {n} obstacles")
        if isinstance(measured, (bool, np.bool_)) or not isinstance(measured, (int, float, np.integer, np.floating)):
            raise TypeError(f"measured cost must be a number, got {measured!r}")
        if not math.isfinite(measured):
            raise ValueError(f"measured cost must be finite, got {measured!r}")
        measured = float(min(max(measured, FREE), LETHAL))
        t = self.types[index]
        beliefs = self.beliefs.updated(t, measured, obs_std)
        costs = self.costs.copy()
        observed = self.observed.copy()
        costs[index] = measured
        observed[index] = True
        redraw = np.array([i for i in range(n) if self.types[i] == t and not observed[i]], dtype=np.int64)
        if redraw.size:
            costs[redraw] = beliefs[t].sample(rng, redraw.size)
        changed = np.nonzero(costs != self.costs)[0]
        return replace(self, beliefs=beliefs, costs=costs, observed=observed), changed


class BeliefWarning(UserWarning):
    """A belief database holds types the scenario at hand does not have."""


def warn_unknown_types(beliefs: Mapping[str, Belief], known: Iterable[str], source: str = "beliefs") -> list[str]:
    """Warn (:class:`BeliefWarning`) about the types in ``beliefs`` that are not in ``known``.

    Such types are allowed (beliefs carry across scenarios, and are kept when written back), but a
    near miss of a known name is probably a typo: the warning says "did you mean".

    Returns
    -------
    list of str
        The unknown type names, sorted.
    """
    known = sorted(known)
    extra = sorted(set(beliefs) - set(known))
    if extra:
        parts = []
        for name in extra:
            close = difflib.get_close_matches(name, known, n=1)
            parts.append(f"{name!r} (did you mean {close[0]!r}?)" if close else repr(name))
        warnings.warn(f"{source}: types not in the scenario, kept but unused: {', '.join(parts)}; "
                      f"the scenario's types: {', '.join(known)}", BeliefWarning, stacklevel=2)
    return extra


# -- reading a belief file, field by field ---------------------------------------------------

def _file_version(data: Any, source: str) -> int:
    """The version of a belief file's top-level object, checked with its format."""
    if not isinstance(data, dict):
        raise BeliefFileError(f"{source}: expected a JSON object at the top level")
    if data.get("format") != BELIEF_FILE_FORMAT:
        raise BeliefFileError(f"{source}: field 'format' must be {BELIEF_FILE_FORMAT!r}, "
                              f"got {_short(data.get('format'))}")
    version = data.get("version")
    if isinstance(version, bool) or version not in _READ_VERSIONS:
        raise BeliefFileError(f"{source}: field 'version' must be one of {list(_READ_VERSIONS)} (this vegplan "
                              f"reads belief files of versions 1 to 4), got {_short(version)}")
    return int(version)


def _belief_entry(name: str, entry: Any, source: str, version: int) -> Belief:
    """One obstacle type's entry of a belief file of ``version``."""
    shown = name if name.isprintable() and len(name) <= 60 else repr(name)[:60]
    where = f"{source}: types.{shown}"
    if not name.strip():
        raise BeliefFileError(f"{source}: types: an obstacle type needs a non-empty name, got {name!r}")
    if not isinstance(entry, dict):
        raise BeliefFileError(f"{where} must be an object with 'mean' and 'std'")
    mean, std = (_finite_entry(entry, key, where) for key in ("mean", "std"))
    if not FREE <= mean <= LETHAL:
        raise BeliefFileError(f"{where}.mean must be a cost in [0, 254] (costmap units), got {mean!r}")
    if std < 0 or math.copysign(1.0, std) < 0:
        raise BeliefFileError(f"{where}.std must be >= 0, got {std!r}")
    if std > MAX_STD:
        raise BeliefFileError(f"{where}.std must be at most {MAX_STD:g} (costmap units; costs lie in [0, 254]), "
                              f"got {std!r}")
    n = _count_entry(entry, "observations", where)
    m = _count_entry(entry, "missions", where) if version >= 3 else 0
    nig_keys = ("kappa", "alpha", "beta") if version >= 2 else ()
    unknown = set(entry) - {"mean", "std", "observations", *nig_keys, *(("missions",) if version >= 3 else ())}
    if unknown:
        raise BeliefFileError(f"{where}: unknown keys {_short(sorted(unknown))}")
    return Belief(mean, std, n, _nig_entry(entry, nig_keys, mean, where), m)


def _finite_entry(entry: dict[str, Any], key: str, where: str) -> float:
    """A required finite number of an entry (``mean``, ``std``)."""
    if key not in entry:
        raise BeliefFileError(f"{where}.{key} is missing")
    v = entry[key]
    try:
        fv = float(v) if not isinstance(v, bool) and isinstance(v, (int, float)) else math.nan
    except OverflowError:
        fv = math.nan
    if not math.isfinite(fv):
        raise BeliefFileError(f"{where}.{key} must be a finite number, got {_short(v)}")
    if fv != 0.0 and abs(fv) < sys.float_info.min:
        raise BeliefFileError(f"{where}.{key} must not be subnormal (below {sys.float_info.min:.3g} in size), "
                              f"got {fv!r}")
    return fv


def _count_entry(entry: dict[str, Any], key: str, where: str) -> int:
    """An optional count of an entry (``observations``, ``missions``): an integer in ``[0, 2**63)``."""
    n = entry.get(key, 0)
    if isinstance(n, bool) or not isinstance(n, int) or not 0 <= n <= MAX_COUNT:
        raise BeliefFileError(f"{where}.{key} must be a non-negative integer (at most 2**63 - 1), got {_short(n)}")
    return n


def _nig_entry(entry: dict[str, Any], nig_keys: tuple[str, ...], mean: float, where: str) -> NIG | None:
    """An entry's Normal-Inverse-Gamma (``kappa``, ``alpha``, ``beta``: all or none), or None."""
    present = [k for k in nig_keys if k in entry]
    if not present:
        return None
    if len(present) != 3:
        raise BeliefFileError(f"{where}: a NIG belief needs all of kappa, alpha and beta, got {present}")
    p = {}
    for key in nig_keys:
        fv = _finite_entry(entry, key, where)
        lo, hi = NIG_LIMITS[key]
        if not lo <= fv <= hi:
            raise BeliefFileError(f"{where}.{key} must be in [{lo!r}, {hi:g}] (a NIG needs kappa > 0, alpha > 1 and "
                                  f"beta > 0, within the limits a mission computes with), got {fv!r}")
        p[key] = fv
    spread = math.sqrt(p["beta"] / (p["alpha"] - 1.0))
    if not MIN_SPREAD <= spread <= MAX_STD:
        raise BeliefFileError(f"{where}: the spread sqrt(beta / (alpha - 1)) must be in [{MIN_SPREAD:g}, {MAX_STD:g}] "
                              f"(costmap units), got {spread!r} (beta {p['beta']!r}, alpha {p['alpha']!r})")
    return NIG(mean, p["kappa"], p["alpha"], p["beta"])


def _within_limits(b: Belief) -> Belief:
    """``b`` with its values clipped to what :func:`_belief_entry` accepts."""
    tiny = sys.float_info.min  # subnormal numbers are flushed to 0: the loader refuses them
    mean = min(max(b.mean, FREE), LETHAL) if abs(b.mean) >= tiny else 0.0
    std = min(b.std, MAX_STD) if b.std >= tiny else 0.0
    nig = b.nig
    if nig is not None:
        k, a, be = (min(max(v, NIG_LIMITS[key][0]), NIG_LIMITS[key][1])
                    for key, v in (("kappa", nig.kappa), ("alpha", nig.alpha), ("beta", nig.beta)))
        # the spread's limits with a margin of 1e-12: sqrt's rounding never takes it past them
        be = min(max(be, MIN_SPREAD ** 2 * (a - 1.0) * (1.0 + 1e-12)), MAX_STD ** 2 * (a - 1.0) * (1.0 - 1e-12))
        be = min(max(be, NIG_LIMITS["beta"][0]), NIG_LIMITS["beta"][1])
        nig = NIG(mean, k, a, be) if (mean, k, a, be) != (nig.mu, nig.kappa, nig.alpha, nig.beta) else nig
    if (mean, std, nig) == (b.mean, b.std, b.nig):
        return b
    log.info("belief N(%g, %g) brought inside the belief file's limits", b.mean, b.std)
    return Belief(mean, std, b.observations, nig, b.missions)


def _short(v: Any) -> str:
    """A bounded, one-line repr of a value for an error message."""
    import reprlib

    r = reprlib.Repr()
    r.maxstring = r.maxother = 60
    r.maxlevel = 3
    return r.repr(v)


def _belief_db_with_site(beliefs: dict[str, Belief], site: dict[str, Any]) -> BeliefDB:
    """Unpickling a :class:`BeliefDB` with a ``site``."""
    return BeliefDB(beliefs, site=site)


def _site_section(data: Mapping[str, Any], source: str, version: int) -> dict[str, Any]:
    """A belief file's ``site`` section (version 4), checked; empty without one."""
    if "site" not in data:
        return {}
    if version < _SITE_VERSION:
        raise BeliefFileError(f"{source}: field 'site' needs version {_SITE_VERSION}, the file says {version}")
    site = data["site"]
    if not isinstance(site, dict):
        raise BeliefFileError(f"{source}: field 'site' must be an object, got {_short(site)}")
    unknown = set(site) - {"resistance", "apart"}
    if unknown:
        raise BeliefFileError(f"{source}: site: unknown fields {_short(sorted(unknown))}; allowed: ['apart', "
                              "'resistance']")
    out: dict[str, Any] = {}
    if "resistance" in site:
        out["resistance"] = _resistance_section(site["resistance"], f"{source}: site.resistance")
    if "apart" in site:
        out["apart"] = _apart_section(site["apart"], f"{source}: site.apart")
    return out


def _site_number(v: Any, where: str, lo: float, hi: float) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)) or not lo <= v <= hi:
        raise BeliefFileError(f"{where}: must be a finite number in [{lo:g}, {hi:g}], got {_short(v)}")
    return float(v)


def _resistance_section(r: Any, where: str) -> dict[str, Any]:
    """The learnt resistance cells of a belief file, checked (``cell_m``, ``origin``, ``kernel``,
    ``min_cost``, ``cells`` as ``[i, j, cost, samples]``)."""
    if not isinstance(r, dict):
        raise BeliefFileError(f"{where}: must be an object, got {_short(r)}")
    keys = {"cell_m", "origin", "kernel", "min_cost", "scenario", "cells"}
    if set(r) != keys:
        raise BeliefFileError(f"{where}: needs exactly the fields {sorted(keys)}, got {_short(sorted(r))}")
    cell = _site_number(r["cell_m"], f"{where}.cell_m", 1e-3, 1e3)
    o = r["origin"]
    if not isinstance(o, list) or len(o) != 2:
        raise BeliefFileError(f"{where}.origin: must be [x, y] in metres, got {_short(o)}")
    origin = [_site_number(c, f"{where}.origin", -1e7, 1e7) for c in o]
    if not isinstance(r["scenario"], str):
        raise BeliefFileError(f"{where}.scenario: must be a string (a scenario's name), got {_short(r['scenario'])}")
    cells = r["cells"]
    if not isinstance(cells, list):
        raise BeliefFileError(f"{where}.cells: must be a list of [i, j, cost, samples], got {_short(cells)}")
    out = []
    for n, c in enumerate(cells):
        w = f"{where}.cells[{n}]"
        if not isinstance(c, list) or len(c) != 4 or any(isinstance(v, bool) or not isinstance(v, int) for v in c[:2]) \
                or any(abs(v) > 10**9 for v in c[:2]):
            raise BeliefFileError(f"{w}: must be [i, j, cost, samples] with integer i, j, got {_short(c)}")
        out.append([c[0], c[1], _site_number(c[2], w, 0.0, LETHAL), _site_number(c[3], w, 0.0, 1e12)])
    return {"cell_m": cell, "origin": origin, "kernel": _site_number(r["kernel"], f"{where}.kernel", 0.0, 1.0),
            "min_cost": _site_number(r["min_cost"], f"{where}.min_cost", 0.0, LETHAL), "scenario": r["scenario"],
            "cells": out}


def _apart_section(a: Any, where: str) -> dict[str, Any]:
    """Instances learnt apart from their type: ``{id: {"type": TYPE, "cost": C}}``, checked."""
    if not isinstance(a, dict):
        raise BeliefFileError(f"{where}: must be an object of obstacle ids, got {_short(a)}")
    out = {}
    for k, v in a.items():
        w = f"{where}.{_short(k)}"
        if not isinstance(v, dict) or set(v) != {"type", "cost"} or not isinstance(v["type"], str) or not v["type"]:
            raise BeliefFileError(f"{w}: must be {{\"type\": TYPE, \"cost\": C}}, got {_short(v)}")
        out[k] = {"type": v["type"], "cost": _site_number(v["cost"], f"{w}.cost", 0.0, LETHAL)}
    return out
