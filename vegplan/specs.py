"""Plugin specification records: what a plugin hook returns."""

from __future__ import annotations

import difflib
import importlib
import json
import math
import numbers
import re
from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar, Mapping

__all__ = ["PlannerSpec", "SimulatorSpec", "LearnerSpec", "Option", "OPTION_TYPES", "check_options", "load_factory",
           "CAPABILITIES", "parse_bool", "check_seed", "check_time_limit", "check_heuristic_weight", "MAX_SEED",
           "MAX_TIME_LIMIT_S", "MAX_HEURISTIC_WEIGHT"]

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


OPTION_TYPES = ("float", "int", "bool", "str", "seed", "object")
"""The types an :class:`Option` may declare. ``float``: a finite real number (not a bool);
``int``: an integer (not a bool; an integral float such as ``3.0`` is taken as 3); ``bool``:
:func:`parse_bool`; ``str``: a string, one of ``choices`` when given; ``seed``:
:func:`check_seed`; ``object``: an instance of the class ``instance_of`` names (a library-only
option, such as a footprint)."""


def _bound(x: float) -> str:
    return f"{x:g}"


@dataclass(frozen=True)
class Option:
    """One option of a plugin, as its option table declares it: its name, type, range, default
    and a one-line doc (``vegplan plugins --options`` shows the table).

    Every entry point checks a plugin's options against its table before anything runs
    (:func:`check_options`; :func:`vegplan.registry.make_planner` and its kin, ``vegplan run``,
    ``plan``, ``bench``, a mission's :class:`~vegplan.mission.MissionConfig`): a value of the
    wrong type or out of range is refused with one line naming the plugin, the option and the
    value.

    Attributes
    ----------
    name : str
        The keyword its factory takes.
    type : str
        One of :data:`OPTION_TYPES`.
    default : object
        What the factory uses when the option is not given (shown in the table; a meta-test
        holds it to the factory's own default).
    doc : str
        One line: what it is, with its unit.
    low, high : float, optional
        The range of a ``float`` or ``int`` (inclusive unless ``low_open`` / ``high_open``).
    low_open, high_open : bool
        Whether ``low`` / ``high`` themselves are refused.
    choices : tuple, optional
        The values a ``str`` option takes (compared after stripping and, with ``fold_case``,
        lower-casing).
    fold_case : bool
        Compare a ``str`` option's value with ``choices`` case-insensitively.
    optional : bool
        ``None`` is accepted (meaning: the plugin's own default behaviour).
    also : tuple of str
        Strings accepted besides the type's values (``restart_fraction="auto"``).
    instance_of : str
        For an ``object`` option, ``"module:Class"`` of the instances it takes.
    """

    name: str
    type: str
    default: Any = None
    doc: str = ""
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[Any, ...] = ()
    fold_case: bool = False
    optional: bool = False
    also: tuple[str, ...] = ()
    instance_of: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ValueError(f"option name must be an identifier, got {self.name!r}")
        if self.type not in OPTION_TYPES:
            raise ValueError(f"option {self.name}: type must be one of {', '.join(OPTION_TYPES)}, got {self.type!r}")
        if self.type == "object" and not _FACTORY.match(self.instance_of or ""):
            raise ValueError(f"option {self.name}: an object option names its class as instance_of='module:Class'")
        object.__setattr__(self, "choices", tuple(self.choices))
        object.__setattr__(self, "also", tuple(self.also))
        if not isinstance(self.doc, str) or "\n" in self.doc:
            raise ValueError(f"option {self.name}: doc must be one line of text")

    # -- what it accepts -----------------------------------------------------------------------
    def accepts(self) -> str:
        """What the option takes, in words: ``a number in (0, 20]``, ``one of se2, r2``."""
        if self.type in ("float", "int"):
            what = "a number" if self.type == "float" else "an integer"
            if self.low is not None and self.high is not None:
                text = (f"{what} in {'(' if self.low_open else '['}{_bound(self.low)}, "
                        f"{_bound(self.high)}{')' if self.high_open else ']'}")
            elif self.low is not None:
                text = f"{what} {'>' if self.low_open else '>='} {_bound(self.low)}"
            elif self.high is not None:
                text = f"{what} {'<' if self.high_open else '<='} {_bound(self.high)}"
            else:
                text = f"any finite {what[2:] if what.startswith('a ') else what[3:]}"
        elif self.type == "bool":
            text = "true or false"
        elif self.type == "seed":
            text = "an integer in [0, 2**64)"
        elif self.type == "object":
            text = f"a {self.instance_of.rpartition(':')[2]}"
        elif self.choices:
            text = "one of " + ", ".join(str(c) for c in self.choices)
        else:
            text = "a string"
        extra = [repr(a) for a in self.also] + (["null"] if self.optional else [])
        return f"{text} (or {', '.join(extra)})" if extra else text

    def _range_error(self, v: float) -> str | None:
        """Which bound ``v`` (a finite number) breaks, in words, or None."""
        lo, hi = self.low, self.high
        if lo is not None and (v < lo or (self.low_open and v == lo)):
            return f"{'>' if self.low_open else '>='} {_bound(lo)}"
        if hi is not None and (v > hi or (self.high_open and v == hi)):
            return f"{'<' if self.high_open else '<='} {_bound(hi)}"
        return None

    def _number(self, value: Any) -> Any:
        if self.type == "int":
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ValueError("an integer")
            if not isinstance(value, numbers.Integral):
                f = _real(value)
                if not (math.isfinite(f) and f == int(f)):
                    raise ValueError("an integer")
                value = int(f)
            v: Any = int(value)
            x = float(v) if abs(v) < 2**1023 else (math.inf if v > 0 else -math.inf)
        else:
            x = _real(value)
            if not math.isfinite(x):
                lo = self.low
                raise ValueError("a finite number" + (f" {'>' if self.low_open else '>='} {_bound(lo)}"
                                                      if lo is not None else ""))
            v = x
        broken = self._range_error(x)
        if broken is not None:
            raise ValueError(f"{'an integer' if self.type == 'int' else 'a finite number'} {broken}")
        return v

    def _string(self, value: Any) -> str:
        if not isinstance(value, str):
            raise ValueError(self.accepts())
        v = value.strip().lower() if self.fold_case else value
        if self.choices and v not in self.choices:
            raise ValueError(self.accepts())
        return v

    def check(self, value: Any) -> Any:
        """``value`` as the factory is to take it (a bool parsed, an int for an integral float);
        else ``ValueError``: ``NAME must be ..., got VALUE (it takes ...)``."""
        if value is None and self.optional:
            return None
        if isinstance(value, str) and self.also and value.strip().lower() in self.also:
            return value.strip().lower()
        try:
            if self.type in ("float", "int"):
                return self._number(value)
            if self.type == "bool":
                try:
                    return parse_bool(value, self.name)
                except ValueError:
                    raise ValueError("true or false (true/false/yes/no/1/0)") from None
            if self.type == "seed":
                try:
                    return check_seed(value, self.name)
                except ValueError:
                    raise ValueError("an integer in [0, 2**64)") from None
            if self.type == "object":
                cls = load_factory(self.instance_of)
                if not isinstance(value, cls):  # type: ignore[arg-type]
                    raise ValueError(self.accepts())
                return value
            return self._string(value)
        except ValueError as e:
            takes = "" if str(e) == self.accepts() else f" (it takes {self.accepts()})"
            raise ValueError(f"{self.name} must be {e}, got {_short(value)}{takes}") from None

    def to_dict(self) -> dict[str, Any]:
        """The entry as plain values (``vegplan plugins --json``)."""
        default = self.default if isinstance(self.default, (str, int, float, bool, type(None))) else repr(self.default)
        if isinstance(default, float) and not math.isfinite(default):
            default = None
        return {"name": self.name, "type": self.type, "default": default, "accepts": self.accepts(), "doc": self.doc}


def check_options(kind: str, name: str, table: tuple[Option, ...], options: Mapping[str, Any]) -> dict[str, Any]:
    """``options`` checked against a plugin's option ``table`` (:class:`Option` entries): the
    values its factory is to take.

    Raises
    ------
    ValueError
        One line naming the plugin (``kind 'name'``), the option and the value: an option the
        table does not have (listing those it has), or a value it refuses.

    Examples
    --------
    >>> table = (Option("speed_mps", "float", 1.0, "cruise speed, m/s", low=0.0, low_open=True),)
    >>> check_options("simulator", "toy", table, {"speed_mps": 2})
    {'speed_mps': 2.0}
    >>> check_options("simulator", "toy", table, {"speed_mps": -1})
    Traceback (most recent call last):
    ...
    ValueError: simulator 'toy': speed_mps must be a finite number > 0, got -1 (it takes a number > 0)
    """
    entries = {o.name: o for o in table}
    out: dict[str, Any] = {}
    for key, value in options.items():
        entry = entries.get(key) if isinstance(key, str) else None
        if entry is None:
            close = difflib.get_close_matches(str(key), list(entries), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            listing = ", ".join(entries) if entries else "none"
            raise ValueError(f"{kind} {name!r} has no option {_short(key)}{hint}; accepted options: {listing}")
        try:
            out[key] = entry.check(value)
        except ValueError as e:
            raise ValueError(f"{kind} {name!r}: {e}") from None
    return out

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


def _table(kind: str, name: str, table: Any, options: Mapping[str, Any]) -> tuple[Option, ...] | None:
    """The option table, checked: :class:`Option` entries, each name once, the preset's
    ``options`` among them and accepted (None: the plugin declares no table)."""
    if table is None:
        return None
    try:
        entries = tuple(table)
    except TypeError:
        raise ValueError(f"{kind} {name!r}: option_table must be a sequence of Option, got {_short(table)}") from None
    if not all(isinstance(o, Option) for o in entries):
        raise ValueError(f"{kind} {name!r}: option_table must hold Option entries, got {_short(entries)}")
    names = [o.name for o in entries]
    if len(set(names)) != len(names):
        raise ValueError(f"{kind} {name!r}: option_table declares an option twice: {names}")
    check_options(kind, name, entries, options)  # a preset's defaults are options like the user's
    return entries


@dataclass(frozen=True)
class _PluginSpec:
    """The fields every plugin specification has, checked once for all kinds (:attr:`kind`)."""

    kind: ClassVar[str] = "plugin"

    name: str
    factory: str | Callable[..., Any]
    summary: str = ""
    capabilities: tuple[str, ...] = field(default=())
    options: Mapping[str, Any] = field(default_factory=dict, hash=False)
    option_table: tuple[Option, ...] | None = field(default=None, hash=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "capabilities",
                           _validate(self.kind, self.name, self.factory, self.summary, self.capabilities))
        object.__setattr__(self, "options", _options(self.kind, self.name, self.options))
        object.__setattr__(self, "option_table", _table(self.kind, self.name, self.option_table, self.options))

    def check_options(self, options: Mapping[str, Any]) -> dict[str, Any]:
        """``options`` (the user's, over :attr:`options`) checked against :attr:`option_table`
        (:func:`check_options`): the values the factory is to take. A spec without a table
        returns them as given (the registry then checks what it can from the factory's
        signature)."""
        merged = {**self.options, **options}
        if self.option_table is None:
            return merged
        return check_options(self.kind, self.name, self.option_table, merged)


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
    option_table : tuple of Option, optional
        Every option the factory takes, with its type, range, default and a one-line doc
        (:class:`Option`): checked before the factory is called, by every entry point, and
        shown by ``vegplan plugins --options``. ``()``: the factory takes no option. None (a
        plugin that declares no table): the registry checks what it can from the factory's
        signature.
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
