"""Beliefs about obstacle costs (DESIGN "Beliefs", seed equations 1 to 3).

Each obstacle *type* has a Gaussian belief ``N(mean, std)`` of its cost in costmap units. Each
obstacle *instance* carries a cost drawn from its type's belief. Observing an instance (from
proprioception) fixes its cost, fuses the observation into the type's belief by precision
weighting, and redraws every untouched instance of that type from the posterior.

Everything here is a pure function over small immutable values; randomness comes only from a
``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from ._io import atomic_write
from .costs import FREE, LETHAL
from .errors import BeliefFileError

__all__ = [
    "Belief",
    "bayes_update",
    "BeliefDB",
    "InstanceCosts",
    "BELIEF_FILE_FORMAT",
]

BELIEF_FILE_FORMAT = "vegplan-beliefs"
_FILE_VERSION = 1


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
    p_prior = 1.0 / std**2
    p_obs = 1.0 / obs_std**2
    p_post = p_prior + p_obs
    return (mean * p_prior + obs * p_obs) / p_post, 1.0 / math.sqrt(p_post)


@dataclass(frozen=True, slots=True)
class Belief:
    """A Gaussian belief of a cost.

    Attributes
    ----------
    mean, std : float
        Costmap units.
    observations : int
        How many observations have been fused into it.
    """

    mean: float
    std: float
    observations: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mean) and math.isfinite(self.std)) or self.std < 0:
            raise ValueError(f"a belief needs a finite mean and a finite std >= 0, got N({self.mean}, {self.std})")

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

    __slots__ = ("_d",)

    def __init__(self, beliefs: Mapping[str, Belief] | Iterable[tuple[str, Belief]] = ()) -> None:
        d = dict(beliefs)
        for k, v in d.items():
            if not isinstance(k, str) or not k:
                raise ValueError(f"belief names must be non-empty strings, got {k!r}")
            if not isinstance(v, Belief):
                raise TypeError(f"belief for {k!r} must be a Belief, got {type(v).__name__}")
        self._d = MappingProxyType(d)

    def __getitem__(self, key: str) -> Belief:
        try:
            return self._d[key]
        except KeyError:
            raise KeyError(f"no belief for obstacle type {key!r}; known: {sorted(self._d)}") from None

    def __iter__(self):
        return iter(self._d)

    def __reduce__(self):  # a mappingproxy does not pickle: rebuild from a plain dict
        return (BeliefDB, (dict(self._d),))

    def __len__(self) -> int:
        return len(self._d)

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}: N({b.mean:.4g}, {b.std:.4g})" for k, b in self._d.items())
        return f"BeliefDB({{{inner}}})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, BeliefDB) and dict(self._d) == dict(other._d)

    def __hash__(self) -> int:
        return hash(tuple(sorted(self._d.items())))

    def updated(self, type_name: str, obs: float, obs_std: float | None = None) -> "BeliefDB":
        """A new database in which ``type_name`` has fused observation ``obs``."""
        d = dict(self._d)
        d[type_name] = self[type_name].updated(obs, obs_std)
        return BeliefDB(d)

    def merged(self, other: Mapping[str, Belief]) -> "BeliefDB":
        """A new database: this one with the entries of ``other`` taking precedence."""
        return BeliefDB({**self._d, **other})

    # -- files ------------------------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        return {
            "format": BELIEF_FILE_FORMAT,
            "version": _FILE_VERSION,
            "types": {k: {"mean": b.mean, "std": b.std, "observations": b.observations}
                      for k, b in self._d.items()},
        }

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the database as JSON to ``path`` atomically (never a half-written file)."""
        data = json.dumps(self.to_json(), indent=2, sort_keys=True).encode() + b"\n"
        atomic_write(path, lambda fh: fh.write(data))

    @classmethod
    def from_json(cls, data: Any, source: str = "<data>") -> "BeliefDB":
        """Build from the structure :meth:`to_json` writes; errors name ``source`` and the field."""
        if not isinstance(data, dict):
            raise BeliefFileError(f"{source}: expected a JSON object at the top level")
        if data.get("format") != BELIEF_FILE_FORMAT:
            raise BeliefFileError(f"{source}: field 'format' must be {BELIEF_FILE_FORMAT!r}, got {data.get('format')!r}")
        if data.get("version") != _FILE_VERSION:
            raise BeliefFileError(f"{source}: field 'version' must be {_FILE_VERSION}, got {data.get('version')!r}")
        types = data.get("types")
        if not isinstance(types, dict):
            raise BeliefFileError(f"{source}: field 'types' must be an object of obstacle types")
        out: dict[str, Belief] = {}
        for name, entry in types.items():
            where = f"{source}: types.{name}"
            if not isinstance(entry, dict):
                raise BeliefFileError(f"{where} must be an object with 'mean' and 'std'")
            vals = {}
            for key in ("mean", "std"):
                if key not in entry:
                    raise BeliefFileError(f"{where}.{key} is missing")
                v = entry[key]
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise BeliefFileError(f"{where}.{key} must be a finite number, got {v!r}")
                vals[key] = float(v)
            if vals["std"] < 0:
                raise BeliefFileError(f"{where}.std must be >= 0, got {vals['std']!r}")
            n = entry.get("observations", 0)
            if isinstance(n, bool) or not isinstance(n, int) or n < 0:
                raise BeliefFileError(f"{where}.observations must be a non-negative integer, got {n!r}")
            out[name] = Belief(vals["mean"], vals["std"], n)
        return cls(out)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> "BeliefDB":
        """Read a database written by :meth:`save`.

        Raises
        ------
        BeliefFileError
            If the file is missing, not JSON, or a field is missing or malformed (the message
            names the file and the field).
        """
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise BeliefFileError(f"{p}: belief file not found") from None
        except UnicodeDecodeError:
            raise BeliefFileError(f"{p}: not a UTF-8 text file (a belief file is JSON)") from None
        except OSError as e:
            raise BeliefFileError(f"{p}: cannot read belief file ({e.strerror})") from None
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise BeliefFileError(f"{p}: not valid JSON (line {e.lineno}: {e.msg})") from None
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
        if not 0 <= index < n:
            raise IndexError(f"obstacle index {index} out of range for {n} obstacles")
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
