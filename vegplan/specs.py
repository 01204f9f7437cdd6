"""Plugin specification records: what a plugin hook returns."""

from __future__ import annotations

import importlib
import json
import math
import numbers
import re
from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar, Mapping

__all__ = ["PlannerSpec", "SimulatorSpec", "LearnerSpec", "load_factory", "CAPABILITIES", "parse_bool", "check_seed",
           "check_time_limit", "check_heuristic_weight", "MAX_SEED", "MAX_TIME_LIMIT_S", "MAX_HEURISTIC_WEIGHT"]

MAX_SEED = 2**64 - 1
"""Largest ``seed`` option (an unsigned 64-bit seed, as OMPL and numpy take)."""
MAX_TIME_LIMIT_S = 1e6
"""Largest ``time_limit`` option, seconds (11.6 days; far below what OS timers overflow at)."""

_TRUE = frozenset({"true", "yes", "1"})
_FALSE = frozenset({"false", "no", "0"})


def parse_bool(value: Any, name: str = "option") -> bool:
    """A boolean option, strictly: ``True``/``False`` (numpy's too), the integers 1 and 0, or the
    strings ``true/false/yes/no/1/0`` (any case). Anything else raises ``ValueError`` naming ``name``.

    Examples
    --------
    >>> parse_bool("no"), parse_bool("TRUE"), parse_bool(1)
    (False, True, True)
    """
    if isinstance(value, bool) or (type(value).__module__ == "numpy" and type(value).__name__ in ("bool", "bool_")):
        return bool(value)
    if isinstance(value, numbers.Integral) and value in (0, 1):
        return bool(value)
    if isinstance(value, str):
        v = value.strip().lower()
        if v in _TRUE:
            return True
        if v in _FALSE:
            return False
    raise ValueError(f"{name} must be true or false (true/false/yes/no/1/0), got {_short(value)}")


def check_seed(value: Any, name: str = "seed") -> int:
    """A seed option: an integer in ``[0, 2**64)``; anything else raises ``ValueError``."""
    if isinstance(value, bool) or not hasattr(value, "__index__"):
        raise ValueError(f"{name} must be an integer in [0, 2**64), got {_short(value)}")
    v = int(value.__index__())
    if not 0 <= v <= MAX_SEED:
        raise ValueError(f"{name} must be an integer in [0, 2**64), got {_short(value)}")
    return v


def parse_option_value(raw: str) -> Any:
    """A command-line option value: the JSON literal it spells (``3``, ``0.5``, ``true``,
    ``"text"``), else the plain string (also for digits or nesting beyond the decoder's limits)."""
    try:
        return json.loads(raw)
    except (ValueError, RecursionError):
        return raw


def _real(value: Any) -> float:
    """``value`` as a float when it is a real number (not a bool) that fits one, else NaN (which
    every range test refuses)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return math.nan
    try:
        return float(value)
    except (OverflowError, TypeError, ValueError):
        return math.nan


def check_time_limit(value: Any, name: str = "time_limit") -> float:
    """A time-limit option: a number of seconds in ``(0, MAX_TIME_LIMIT_S]``; else ``ValueError``."""
    v = _real(value)
    if not 0.0 < v <= MAX_TIME_LIMIT_S:
        raise ValueError(f"{name} must be a number of seconds in (0, {MAX_TIME_LIMIT_S:g}], got {_short(value)}")
    return v


MAX_HEURISTIC_WEIGHT = 1e6
"""Largest ``heuristic_weight``: beyond it a weighted search is greedy anyway, and
``g + w h`` must stay finite."""


def check_heuristic_weight(value: Any, name: str = "heuristic_weight") -> float:
    """A heuristic weight epsilon (``f = g + epsilon h``): a number in ``[1, MAX_HEURISTIC_WEIGHT]``."""
    v = _real(value)
    if not 1.0 <= v <= MAX_HEURISTIC_WEIGHT:
        raise ValueError(f"{name} must be a number in [1, {MAX_HEURISTIC_WEIGHT:g}], got {_short(value)}")
    return v


def _short(v: Any) -> str:
    r = repr(v)
    return r if len(r) <= 60 else r[:57] + "..."

CAPABILITIES = frozenset({"grid", "incremental", "anytime", "se2", "seeded", "optimal"})
"""Known capability tags. ``grid``: searches the cell graph; ``incremental``: repairs after cost
changes; ``anytime``: improves with time; ``se2``: plans oriented poses; ``seeded``: accepts a
``seed`` option; ``optimal``: returns the optimum of the cost model (with default options)."""

_NAME = re.compile(r"^[a-z][a-z0-9_.-]*$")
_FACTORY = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")


def _validate(kind: str, name: Any, factory: Any, summary: Any, capabilities: Any) -> tuple[str, ...]:
    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(f"{kind} name must be a lower-case identifier (letters, digits, '_', '-', '.'), got {name!r}")
    if not (callable(factory) or (isinstance(factory, str) and _FACTORY.match(factory))):
        raise ValueError(f"{kind} {name!r}: factory must be 'module:Class' or a callable, got {factory!r}")
    if not isinstance(summary, str):
        raise ValueError(f"{kind} {name!r}: summary must be a string")
    caps = tuple(capabilities)
    if not all(isinstance(c, str) for c in caps):
        raise ValueError(f"{kind} {name!r}: capabilities must be strings, got {caps!r}")
    return caps


def _options(kind: str, name: str, options: Any) -> dict[str, Any]:
    if not isinstance(options, Mapping) or not all(isinstance(k, str) and k.isidentifier() for k in options):
        raise ValueError(f"{kind} {name!r}: options must be a mapping of option names (identifiers) to values, "
                         f"got {_short(options)}")
    return dict(options)


@dataclass(frozen=True)
class _PluginSpec:
    """The fields every plugin specification has, checked once for all kinds (:attr:`kind`)."""

    kind: ClassVar[str] = "plugin"

    name: str
    factory: str | Callable[..., Any]
    summary: str = ""
    capabilities: tuple[str, ...] = field(default=())
    options: Mapping[str, Any] = field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "capabilities",
                           _validate(self.kind, self.name, self.factory, self.summary, self.capabilities))
        object.__setattr__(self, "options", _options(self.kind, self.name, self.options))


class PlannerSpec(_PluginSpec):
    """A planner offered by a plugin.

    Attributes
    ----------
    name : str
        What users pass to :func:`vegplan.make_planner`, e.g. ``"astar"``.
    factory : str or callable
        ``"module:Class"`` (imported lazily) or a callable returning a planner; called with the
        user's options as keyword arguments.
    summary : str
        One line for ``vegplan plugins``.
    capabilities : tuple of str
        Tags from :data:`CAPABILITIES` (others are allowed, for plugins' own use).
    options : mapping of str to value
        Default options given to the factory, under the user's (a preset: the same class
        registered twice under two names with different options). On the specification a made
        object carries (``planner.spec``, :func:`vegplan.registry.make_planner`), every option
        the factory was called with: these, the user's, and the factory's own defaults.
    """

    kind: ClassVar[str] = "planner"


class SimulatorSpec(_PluginSpec):
    """A simulator offered by a plugin (same fields as :class:`PlannerSpec`)."""

    kind: ClassVar[str] = "simulator"


class LearnerSpec(_PluginSpec):
    """A learner offered by a plugin (same fields as :class:`PlannerSpec`): what a mission
    believes, plans on and how it fuses a measurement (:mod:`vegplan.learners`)."""

    kind: ClassVar[str] = "learner"


def load_factory(factory: str | Callable[..., Any]) -> Callable[..., Any]:
    """Resolve a ``"module:attribute"`` string to the object it names."""
    if callable(factory):
        return factory
    mod, _, attr = factory.partition(":")
    obj: Any = importlib.import_module(mod)
    for part in attr.split("."):
        obj = getattr(obj, part)
    found: Callable[..., Any] = obj
    return found
