"""The plugin registry: discovery of planners, simulators and learners through pluggy entry points.

Every planner, vegplan's own included, comes from the ``vegplan`` entry-point group, so the
built-in ones are held to the same validation as third-party ones. Discovery is lazy: nothing is
imported until the registry is first asked for, and a planner's own module is imported only
when it is made. Set ``VEGPLAN_DISABLE_PLUGIN_AUTOLOAD=1`` to load only vegplan's own plugins.

Failures are kept as data, and one broken plugin never breaks the others:

- a plugin that raises at import (any exception, ``SystemExit`` included; ``KeyboardInterrupt``
  still interrupts), that implements a hook name vegplan does not define (a misspelt
  ``vegplan_planner``: pluggy's ``check_pending``, with a "did you mean"), or whose hook raises or
  returns something other than specifications is warned about (:class:`PluginWarning`), skipped,
  and listed in :attr:`Registry.skipped` (``vegplan plugins`` shows them);
- a name claimed by two plugins (a third-party plugin claiming ``astar``) is an error for that
  name only: asking for it raises :class:`~vegplan.errors.PluginError` naming both distributions,
  every other name works (:attr:`Registry.conflicts`);
- making a planner whose factory cannot be imported or whose constructor fails raises a one-line
  :class:`~vegplan.errors.PluginError` naming the plugin and its distribution.

Options with a shared meaning are checked here for every planner and simulator, before its
factory sees them: an option named ``seed`` must be an integer in ``[0, 2**64)``, one named
``time_limit`` (or ``time_limit_s``) a number of seconds in ``(0, 1e6]``, and a parameter annotated
``bool`` takes ``true/false/yes/no/1/0`` strictly (:func:`vegplan.specs.parse_bool`).

Making a plugin (:func:`make_planner`, :func:`make_simulator`, :func:`make_learner`) returns it
as its factory made it. The registry knows plugins only by their specs, so that it stands below
every plugin kind's home; each home has the same function typed with its kind's protocol
(:func:`vegplan.plugins.make_planner` returns a :class:`~vegplan.plugins.planner.Planner`,
:func:`vegplan.sim.make_simulator` a :class:`~vegplan.sim.base.Simulator`,
:func:`vegplan.learners.make_learner` a :class:`~vegplan.learners.base.Learner`; not checked when
it is made: the contract checkers hold a plugin to it), and :mod:`vegplan` re-exports those. The made object carries its spec, as a
Gymnasium environment carries ``env.spec``: ``planner.spec`` is the registered specification
(name, factory, summary, capabilities) with ``options`` every option its factory was called
with: the specification's defaults, the user's options over them (after the checks above), and
the factory's own defaults for the rest. So ``make_planner(p.spec.name, **p.spec.options)``
makes the same planner again. A frozen dataclass takes its spec as dataclasses set their own
fields (``object.__setattr__``; not a field, so neither compared nor hashed). An object that
refuses a new attribute otherwise (``__slots__``, a ``__setattr__`` that raises) or already has a
``spec`` of its own is returned wrapped in a :class:`SpecCarrier`, which carries the spec and
hands every other attribute to the object (``carrier.unwrapped``); :func:`spec_of` reads the spec
of either.

Examples
--------
>>> from vegplan import registry
>>> reg = registry.get_registry()
>>> "astar" in reg.planner_names()  # doctest: +SKIP
True
"""

from __future__ import annotations

import difflib
import functools
import importlib.metadata as md
import inspect
import logging
import os
import warnings
from dataclasses import dataclass
from dataclasses import FrozenInstanceError, replace
from typing import TYPE_CHECKING, Any, Iterable, Literal, Mapping

import pluggy

from . import hookspecs
from .errors import PluginError, PluginOptionError, UnknownPluginError
from .specs import LearnerSpec, PlannerSpec, SimulatorSpec, check_seed, check_time_limit, load_factory, parse_bool

if TYPE_CHECKING:
    from .types import PlanResult

__all__ = [
    "ENTRY_POINT_GROUP",
    "DISABLE_AUTOLOAD_ENV",
    "PluginWarning",
    "Registered",
    "SkippedPlugin",
    "SpecCarrier",
    "spec_of",
    "Registry",
    "build_registry",
    "get_registry",
    "make_planner",
    "make_simulator",
    "make_learner",
    "check_options",
    "NamedFactory",
]

log = logging.getLogger(__name__)

ENTRY_POINT_GROUP = "vegplan"
DISABLE_AUTOLOAD_ENV = "VEGPLAN_DISABLE_PLUGIN_AUTOLOAD"
_OWN_DIST = "vegplan"


class PluginWarning(UserWarning):
    """A plugin could not be loaded and was skipped."""


@dataclass(frozen=True)
class Registered:
    """A specification and where it came from."""

    kind: Literal["planner", "simulator", "learner"]
    spec: PlannerSpec | SimulatorSpec | LearnerSpec
    plugin: str
    distribution: str

    @property
    def name(self) -> str:
        return self.spec.name

    def to_dict(self) -> dict[str, Any]:
        f = self.spec.factory
        out: dict[str, Any] = {"name": self.spec.name, "kind": self.kind, "summary": self.spec.summary,
                               "capabilities": list(self.spec.capabilities), "distribution": self.distribution,
                               "plugin": self.plugin, "factory": f if isinstance(f, str) else repr(f)}
        if self.spec.option_table is not None:  # its declared options (None: undeclared)
            out["option_table"] = [o.to_dict() for o in self.spec.option_table]
        if self.spec.options:  # a preset's defaults
            out["options"] = {k: v if isinstance(v, (str, int, float, bool, type(None))) else repr(v)
                              for k, v in self.spec.options.items()}
        return out


@dataclass(frozen=True)
class SkippedPlugin:
    """A plugin (or one of its hooks) that was skipped, and why."""

    plugin: str
    distribution: str
    reason: str

    def to_dict(self) -> dict[str, Any]:
        return {"plugin": self.plugin, "distribution": self.distribution, "reason": self.reason}


def _describe(e: BaseException) -> str:
    """``Type: message`` on one line, bounded."""
    msg = " ".join(str(e).split())
    if len(msg) > 300:
        msg = msg[:297] + "..."
    return f"{type(e).__name__}: {msg}" if msg else type(e).__name__


def _norm(dist: str) -> str:
    return dist.lower().replace("_", "-")


class Registry:
    """The planners, simulators and learners of a set of plugins.

    Build with :func:`build_registry` (or use the cached :func:`get_registry`).

    Parameters
    ----------
    manager : pluggy.PluginManager
        With the plugins registered.
    sources : dict of str to str
        Plugin name -> the distribution it came from.
    skipped : iterable of SkippedPlugin
        Plugins skipped before the hooks were called.
    """

    def __init__(self, manager: pluggy.PluginManager, sources: dict[str, str],
                 skipped: Iterable[SkippedPlugin] = ()) -> None:
        self.manager = manager
        self._planners: dict[str, Registered] = {}
        self._simulators: dict[str, Registered] = {}
        self._learners: dict[str, Registered] = {}
        self._skipped: list[SkippedPlugin] = list(skipped)
        self._conflicts: dict[tuple[str, str], list[Registered]] = {}
        kinds: tuple[tuple[Literal["planner", "simulator", "learner"], Any, dict[str, Registered]], ...] = (
            ("planner", manager.hook.vegplan_planners, self._planners),
            ("simulator", manager.hook.vegplan_simulators, self._simulators),
            ("learner", manager.hook.vegplan_learners, self._learners))
        spec_types: dict[str, type] = {"planner": PlannerSpec, "simulator": SimulatorSpec, "learner": LearnerSpec}
        for kind, hook, table in kinds:
            spec_type = spec_types[kind]
            for impl in hook.get_hookimpls():
                dist = sources.get(impl.plugin_name, impl.plugin_name)
                try:
                    specs: list[Any] = list(impl.function() or ())
                    for s in specs:
                        if not isinstance(s, spec_type):
                            raise TypeError(f"returned {type(s).__name__}, expected {spec_type.__name__}")
                except KeyboardInterrupt:
                    raise
                except BaseException as e:  # a broken plugin must not break discovery (SystemExit included)
                    reason = f"{hook.name} failed ({_describe(e)})"
                    self._skipped.append(SkippedPlugin(impl.plugin_name, dist, reason))
                    warnings.warn(f"vegplan plugin {impl.plugin_name!r} ({dist}): {reason}; skipped",
                                  PluginWarning, stacklevel=2)
                    continue
                for s in specs:
                    entry = Registered(kind, s, impl.plugin_name, dist)
                    if (kind, s.name) in self._conflicts:
                        self._conflicts[(kind, s.name)].append(entry)
                    elif s.name in table:
                        self._conflicts[(kind, s.name)] = [table.pop(s.name), entry]
                    else:
                        table[s.name] = entry

    def _conflict_message(self, kind: str, name: str) -> str:
        claims = self._conflicts[(kind, name)]
        who = " and ".join(f"by distribution {c.distribution!r} (plugin {c.plugin!r})" for c in claims)
        return f"{kind} name {name!r} is claimed twice: {who}"

    @property
    def skipped(self) -> tuple[SkippedPlugin, ...]:
        """The plugins (or hooks) skipped at discovery, with the reason (``vegplan plugins`` lists them)."""
        return tuple(self._skipped)

    @property
    def conflicts(self) -> dict[str, str]:
        """``{name: message}`` of the names claimed by more than one plugin (each an error to use)."""
        return {name: self._conflict_message(kind, name) for kind, name in self._conflicts}

    # -- queries ----------------------------------------------------------------------------
    def planner_names(self) -> list[str]:
        return sorted(self._planners)

    def simulator_names(self) -> list[str]:
        return sorted(self._simulators)

    def learner_names(self) -> list[str]:
        return sorted(self._learners)

    def learners(self) -> list[Registered]:
        return [self._learners[n] for n in self.learner_names()]

    def planners(self) -> list[Registered]:
        return [self._planners[n] for n in self.planner_names()]

    def simulators(self) -> list[Registered]:
        return [self._simulators[n] for n in self.simulator_names()]

    def _get(self, table: dict[str, Registered], kind: str, name: str) -> Registered:
        if not isinstance(name, str):
            raise UnknownPluginError(f"a {kind} name is a string, got {name!r}")
        try:
            return table[name]
        except KeyError:
            pass
        if (kind, name) in self._conflicts:
            raise PluginError(self._conflict_message(kind, name) + "; uninstall one of them")
        known = sorted(table)
        close = difflib.get_close_matches(name, known, n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        listing = ", ".join(known) if known else "none"
        raise UnknownPluginError(f"no {kind} named {name!r} is installed.{hint} Installed {kind}s: {listing}")

    def planner(self, name: str) -> Registered:
        """The registered planner ``name``; :class:`~vegplan.errors.UnknownPluginError` lists the
        known ones."""
        return self._get(self._planners, "planner", name)

    def simulator(self, name: str) -> Registered:
        """The registered simulator ``name`` (as :meth:`planner`)."""
        return self._get(self._simulators, "simulator", name)

    def learner(self, name: str) -> Registered:
        """The registered learner ``name`` (as :meth:`planner`)."""
        return self._get(self._learners, "learner", name)

    def check_options(self, kind: Literal["planner", "simulator", "learner"], name: str,
                      options: Mapping[str, Any]) -> dict[str, Any]:
        """The options of the installed ``kind`` ``name`` (the user's, over its spec's presets)
        checked against its option table, before anything is made or run: what its factory is
        to take. Every entry point calls this (``vegplan run``, ``plan``, ``bench``, a mission's
        config, :meth:`make_planner` and its kin).

        Raises
        ------
        UnknownPluginError
            No such plugin.
        PluginOptionError
            One line naming the plugin, the option and the value (an option it does not have,
            a value of the wrong type or out of range).
        """
        reg = self._get({"planner": self._planners, "simulator": self._simulators,
                         "learner": self._learners}[kind], kind, name)
        return _checked_options(reg, dict(options))

    def make_planner(self, name: str, /, **options: Any) -> Any:
        """Instantiate planner ``name`` with ``options`` (keyword arguments of its factory); it
        carries its spec (module notes). Typed as the protocol by :func:`vegplan.plugins.make_planner`."""
        return _instantiate(self.planner(name), options)

    def make_simulator(self, name: str, /, **options: Any) -> Any:
        """Instantiate simulator ``name`` with ``options``, as :meth:`make_planner`."""
        return _instantiate(self.simulator(name), options)

    def make_learner(self, name: str, /, **options: Any) -> Any:
        """Instantiate learner ``name`` with ``options``, as :meth:`make_planner`."""
        return _instantiate(self.learner(name), options)


_BOOL_ANNOTATIONS = frozenset({"bool", "bool | None", "None | bool", "Optional[bool]", "typing.Optional[bool]"})
_TIME_LIMIT_NAMES = frozenset({"time_limit", "time_limit_s"})


def _check_shared_options(reg: Registered, sig: inspect.Signature | None, options: dict[str, Any]) -> dict[str, Any]:
    """Options with a shared meaning, checked (and booleans parsed) before the factory sees them."""
    out = dict(options)
    params = sig.parameters if sig is not None else {}
    for key, value in options.items():
        try:
            if value is None and key in params and params[key].default is None:
                continue
            if key == "seed":
                out[key] = check_seed(value, key)
            elif key in _TIME_LIMIT_NAMES:
                out[key] = check_time_limit(value, key)
            elif key in params:
                ann = params[key].annotation
                if ann is bool or (isinstance(ann, str) and ann.replace(" ", "").replace("|", " | ") in _BOOL_ANNOTATIONS):
                    out[key] = parse_bool(value, key)
        except ValueError as e:
            raise PluginOptionError(f"{reg.kind} {reg.name!r}: {e}") from None
    return out


def _origin(reg: Registered) -> str:
    return f"{reg.kind} {reg.name!r} (plugin {reg.plugin!r}, distribution {reg.distribution!r})"


def checked_plan_result(result: Any, planner: str) -> "PlanResult":
    """``result`` when it is a :class:`~vegplan.types.PlanResult`, else a :class:`PluginError` naming
    the installed planner ``planner``, its plugin and its distribution (a broken plugin)."""
    from .types import PlanResult

    if isinstance(result, PlanResult):
        return result
    try:
        who = _origin(get_registry().planner(planner))
    except UnknownPluginError:
        who = f"planner {planner!r}"
    raise PluginError(f"{who}: plan() returned {type(result).__name__}, not a PlanResult")


def _load(reg: Registered) -> tuple[Any, inspect.Signature | None]:
    """The factory of ``reg`` and its signature (None when it has none to read)."""
    try:
        factory = load_factory(reg.spec.factory)
    except KeyboardInterrupt:
        raise
    except BaseException as e:  # a missing module, a module that fails (or exits) at import, a missing class
        raise PluginError(f"{_origin(reg)}: cannot load its factory {reg.spec.factory!r} ({_describe(e)})") from None
    if not callable(factory):
        raise PluginError(f"{_origin(reg)}: its factory {reg.spec.factory!r} is not callable")
    try:
        return factory, inspect.signature(factory)
    except (TypeError, ValueError):
        return factory, None


def _bind(reg: Registered, sig: inspect.Signature | None, options: dict[str, Any]) -> None:
    """A :class:`PluginOptionError` listing the accepted options when ``options`` do not fit ``sig``."""
    if sig is None:
        return
    try:
        sig.bind(**options)
    except TypeError as e:
        accepted = [p for p, v in sig.parameters.items() if v.kind in (v.KEYWORD_ONLY, v.POSITIONAL_OR_KEYWORD)]
        raise PluginOptionError(f"{reg.kind} {reg.name!r}: {e}; accepted options: "
                                f"{', '.join(accepted) if accepted else 'none'}") from None


def _called_with(sig: inspect.Signature | None, options: dict[str, Any]) -> dict[str, Any]:
    """Every option a factory of signature ``sig`` called with ``options`` uses: those, and its
    keyword parameters' defaults for the rest (in the signature's order, then any ``**kwargs``)."""
    if sig is None:
        return dict(options)
    out: dict[str, Any] = {}
    for p, v in sig.parameters.items():
        if p in options:
            out[p] = options[p]
        elif v.kind in (v.KEYWORD_ONLY, v.POSITIONAL_OR_KEYWORD) and v.default is not v.empty:
            out[p] = v.default
    out.update((k, v) for k, v in options.items() if k not in out)
    return out


class SpecCarrier:
    """A made object that cannot carry its spec itself (``__slots__``, a ``__setattr__`` that
    refuses, or a ``spec`` of its own), with its spec.

    Every attribute but ``spec`` and ``unwrapped`` is the object's own (read and set through to
    it), so a carrier meets its kind's protocol as the object does; special methods
    (``__call__``, ``__len__``, ...) are not forwarded. It pickles as the object and the spec.

    Attributes
    ----------
    unwrapped : object
        The object made.
    spec : PlannerSpec or SimulatorSpec or LearnerSpec
        Its spec (module notes).
    """

    __slots__ = ("unwrapped", "spec")

    def __init__(self, unwrapped: Any, spec: PlannerSpec | SimulatorSpec | LearnerSpec) -> None:
        object.__setattr__(self, "unwrapped", unwrapped)
        object.__setattr__(self, "spec", spec)

    def __getattr__(self, name: str) -> Any:  # only for what the carrier itself lacks
        inner = object.__getattribute__(self, "unwrapped")
        try:
            return getattr(inner, name)
        except AttributeError:
            if name == "name":  # an object that could not be given its registered name
                return object.__getattribute__(self, "spec").name
            raise

    def __setattr__(self, name: str, value: Any) -> None:
        if name in SpecCarrier.__slots__:
            raise AttributeError(f"a SpecCarrier's {name} is fixed")
        setattr(self.unwrapped, name, value)

    def __reduce__(self) -> tuple[Any, ...]:
        return (SpecCarrier, (self.unwrapped, self.spec))

    def __repr__(self) -> str:
        return f"SpecCarrier({self.unwrapped!r}, spec={self.spec.kind} {self.spec.name!r})"


def spec_of(obj: Any) -> PlannerSpec | SimulatorSpec | LearnerSpec | None:
    """The spec a made object (or its :class:`SpecCarrier`) carries; None for an object not made
    by the registry."""
    spec = getattr(obj, "spec", None)
    return spec if isinstance(spec, (PlannerSpec, SimulatorSpec, LearnerSpec)) else None


def _with_spec(obj: Any, spec: PlannerSpec | SimulatorSpec | LearnerSpec) -> Any:
    """``obj`` carrying ``spec`` as ``obj.spec``, or a :class:`SpecCarrier` of both."""
    if getattr(obj, "spec", None) is not None and spec_of(obj) is None:
        return SpecCarrier(obj, spec)  # a spec of its own, not to be overwritten
    try:
        obj.spec = spec
        return obj
    except FrozenInstanceError:  # as dataclasses set a frozen instance's fields (its __dict__ takes it)
        if hasattr(obj, "__dict__"):
            object.__setattr__(obj, "spec", spec)
            return obj
    except (AttributeError, TypeError):  # __slots__, or a __setattr__ that refuses
        pass
    return SpecCarrier(obj, spec)


def _checked_options(reg: Registered, options: dict[str, Any]) -> dict[str, Any]:
    """``options`` over the spec's presets, checked against its option table (one line naming
    the plugin, the option and the value); as given when the spec declares none."""
    try:
        return reg.spec.check_options(options)
    except ValueError as e:
        raise PluginOptionError(" ".join(str(e).split())) from None


def _instantiate(reg: Registered, options: dict[str, Any]) -> Any:
    if reg.spec.option_table is not None:  # checked before the factory is even imported
        options = _checked_options(reg, options)
    factory, sig = _load(reg)
    options = {**reg.spec.options, **options}
    _bind(reg, sig, options)
    options = _check_shared_options(reg, sig, options)
    try:
        obj = factory(**options)
    except (TypeError, ValueError) as e:
        raise PluginOptionError(f"{reg.kind} {reg.name!r}: {' '.join(str(e).split())}") from None
    except KeyboardInterrupt:
        raise
    except BaseException as e:  # a constructor that fails (or exits) is the plugin's fault: say whose
        raise PluginError(f"{_origin(reg)}: its constructor failed ({_describe(e)})") from None
    if obj is None:
        raise PluginError(f"{_origin(reg)}: its factory returned None")
    if getattr(obj, "name", None) is None:
        try:
            obj.name = reg.name
        except AttributeError:
            pass
    return _with_spec(obj, replace(reg.spec, options=_called_with(sig, options)))


def _entry_points() -> Iterable[md.EntryPoint]:
    return md.entry_points(group=ENTRY_POINT_GROUP)


def build_registry(autoload: bool | None = None, plugins: Iterable[Any] = ()) -> Registry:
    """Discover plugins and build a fresh :class:`Registry`.

    Parameters
    ----------
    autoload : bool, optional
        Load third-party entry points; default: unless ``VEGPLAN_DISABLE_PLUGIN_AUTOLOAD`` is set
        to a non-empty value. vegplan's own entry points always load.
    plugins : iterable
        Extra plugin objects (modules or instances with hook implementations) to register, e.g.
        in tests.
    """
    if autoload is None:
        autoload = not os.environ.get(DISABLE_AUTOLOAD_ENV)
    pm = pluggy.PluginManager(hookspecs.PROJECT_NAME)
    pm.add_hookspecs(hookspecs)
    sources: dict[str, str] = {}
    skipped: list[SkippedPlugin] = []

    def skip(plugin: str, dist: str, reason: str) -> None:
        skipped.append(SkippedPlugin(plugin, dist, reason))
        warnings.warn(f"vegplan plugin {plugin!r} from distribution {dist!r} {reason}; skipped", PluginWarning,
                      stacklevel=3)

    for ep in _entry_points():
        dist = ep.dist.name if ep.dist is not None else "<unknown>"
        if not autoload and _norm(dist) != _OWN_DIST:
            continue
        plugin_name = f"{dist}:{ep.name}"
        if plugin_name in sources:
            continue
        try:
            obj = ep.load()
        except KeyboardInterrupt:
            raise
        except BaseException as e:  # one broken plugin must not break discovery, even one that exits
            skip(plugin_name, dist, f"failed to import ({_describe(e)})")
            continue
        try:
            pm.register(obj, name=plugin_name)
        except KeyboardInterrupt:
            raise
        except BaseException as e:
            skip(plugin_name, dist, f"could not be registered ({_describe(e)})")
            continue
        unknown = _unknown_hooks(pm, obj)
        if unknown:
            pm.unregister(obj)
            skip(plugin_name, dist, f"implements {unknown}")
            continue
        sources[plugin_name] = dist
        log.debug("loaded vegplan plugin %s", plugin_name)
    for obj in plugins:
        name = pm.register(obj)
        if name is None:
            continue
        unknown = _unknown_hooks(pm, obj)
        if unknown:
            pm.unregister(obj)
            skip(name, getattr(obj, "__name__", name), f"implements {unknown}")
            continue
        sources[name] = getattr(obj, "__name__", name)
    return Registry(pm, sources, skipped)


def _unknown_hooks(pm: pluggy.PluginManager, plugin: Any) -> str:
    """What pluggy's ``check_pending`` reports for one plugin: its hook implementations whose
    names vegplan does not define, with a "did you mean"; empty when there are none."""
    known = sorted(n for n in dir(hookspecs) if n.startswith(f"{hookspecs.PROJECT_NAME}_"))
    bad = []
    for caller in pm.get_hookcallers(plugin) or ():
        if caller.spec is not None:
            continue
        impls = [i for i in caller.get_hookimpls() if i.plugin is plugin and not i.optionalhook]
        if impls:
            close = difflib.get_close_matches(caller.name, known, n=1)
            bad.append(f"{caller.name!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
    if not bad:
        return ""
    return f"hook{'s' if len(bad) > 1 else ''} {', '.join(bad)} that vegplan does not define"


@functools.lru_cache(maxsize=1)
def get_registry() -> Registry:
    """The process-wide registry, built on first use (``get_registry.cache_clear()`` rebuilds)."""
    return build_registry()


def make_planner(name: str, /, **options: Any) -> Any:
    """Make the installed planner ``name`` with ``options``.

    The registry knows plugins only by their specs, so that it stands below every plugin kind's
    home; each home has the same function typed with its protocol: :func:`vegplan.plugins.make_planner`
    (a :class:`~vegplan.plugins.planner.Planner`), :func:`vegplan.sim.make_simulator`,
    :func:`vegplan.learners.make_learner`, re-exported by :mod:`vegplan`.

    Returns
    -------
    Planner
        The planner, carrying its spec as ``planner.spec`` (module notes).

    Raises
    ------
    UnknownPluginError
        If no such planner is installed (the message lists the installed ones).
        ``UnknownPlannerError`` is the same class.
    PluginOptionError
        If an option is not accepted (``PlannerOptionError`` is the same class).
    PluginError
        If the plugin is broken: its factory cannot be imported, or its constructor fails.
    """
    return get_registry().make_planner(name, **options)


def make_simulator(name: str, /, **options: Any) -> Any:
    """Make the installed simulator ``name`` with ``options`` (:mod:`vegplan.sim`); it carries
    its spec as ``sim.spec``, and the errors are those of :func:`make_planner`."""
    return get_registry().make_simulator(name, **options)


def make_learner(name: str, /, **options: Any) -> Any:
    """Make the installed learner ``name`` with ``options`` (:mod:`vegplan.learners`); it
    carries its spec as ``learner.spec``, and the errors are those of :func:`make_planner`."""
    return get_registry().make_learner(name, **options)


def check_options(kind: Literal["planner", "simulator", "learner"], name: str,
                  options: Mapping[str, Any]) -> dict[str, Any]:
    """The options of the installed ``kind`` ``name`` checked against its option table
    (:meth:`Registry.check_options`), before anything runs."""
    return get_registry().check_options(kind, name, options)


class NamedFactory:
    """A zero-argument factory that makes the installed ``kind`` ``name`` with ``options``, and
    carries the ``capabilities`` of its spec: what the contract checkers
    (:func:`vegplan.plugins.testing.check_planner`, :func:`vegplan.sim.testing.check_simulator`)
    call for a fresh plugin per check. An unknown name is refused when the factory is made."""

    def __init__(self, kind: Literal["planner", "simulator", "learner"], name: str, options: Mapping[str, Any]) -> None:
        reg = get_registry()
        self.capabilities: tuple[str, ...] = tuple(getattr(reg, kind)(name).spec.capabilities)
        self._kind, self._name, self._options = kind, name, dict(options)

    def __call__(self) -> Any:
        return getattr(get_registry(), f"make_{self._kind}")(self._name, **self._options)
