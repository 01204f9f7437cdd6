"""The plugin registry: discovery of planners and simulators through pluggy entry points.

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
from typing import TYPE_CHECKING, Any, Iterable, Literal

import pluggy

from . import hookspecs
from .errors import PlannerOptionError, PluginError, UnknownPlannerError
from .specs import LearnerSpec, PlannerSpec, SimulatorSpec, check_seed, check_time_limit, load_factory, parse_bool

if TYPE_CHECKING:
    from .types import PlanResult

__all__ = [
    "ENTRY_POINT_GROUP",
    "DISABLE_AUTOLOAD_ENV",
    "PluginWarning",
    "Registered",
    "SkippedPlugin",
    "Registry",
    "build_registry",
    "get_registry",
    "make_planner",
    "make_simulator",
    "make_learner",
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
        return {"name": self.spec.name, "kind": self.kind, "summary": self.spec.summary,
                "capabilities": list(self.spec.capabilities), "distribution": self.distribution,
                "plugin": self.plugin, "factory": f if isinstance(f, str) else repr(f)}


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
    """The planners and simulators of a set of plugins.

    Build with :func:`build_registry` (or use the cached :func:`get_registry`).
    """

    def __init__(self, manager: pluggy.PluginManager, sources: dict[str, str],
                 skipped: Iterable[SkippedPlugin] = ()) -> None:
        self.manager = manager
        self._sources = sources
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
            raise UnknownPlannerError(f"a {kind} name is a string, got {name!r}")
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
        raise UnknownPlannerError(f"no {kind} named {name!r} is installed.{hint} Installed {kind}s: {listing}")

    def planner(self, name: str) -> Registered:
        """The registered planner ``name``; :class:`UnknownPlannerError` lists the known ones."""
        return self._get(self._planners, "planner", name)

    def simulator(self, name: str) -> Registered:
        return self._get(self._simulators, "simulator", name)

    def make_planner(self, name: str, **options: Any) -> Any:
        """Instantiate planner ``name`` with ``options`` (keyword arguments of its factory)."""
        return _instantiate(self.planner(name), options)

    def make_simulator(self, name: str, **options: Any) -> Any:
        return _instantiate(self.simulator(name), options)

    def learner(self, name: str) -> Registered:
        return self._get(self._learners, "learner", name)

    def make_learner(self, name: str, **options: Any) -> Any:
        """Instantiate learner ``name`` with ``options`` (keyword arguments of its factory)."""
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
            raise PlannerOptionError(f"{reg.kind} {reg.name!r}: {e}") from None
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
    except UnknownPlannerError:
        who = f"planner {planner!r}"
    raise PluginError(f"{who}: plan() returned {type(result).__name__}, not a PlanResult")


def _instantiate(reg: Registered, options: dict[str, Any]) -> Any:
    try:
        factory = load_factory(reg.spec.factory)
    except KeyboardInterrupt:
        raise
    except BaseException as e:  # a missing module, a module that fails (or exits) at import, a missing class
        raise PluginError(f"{_origin(reg)}: cannot load its factory {reg.spec.factory!r} ({_describe(e)})") from None
    if not callable(factory):
        raise PluginError(f"{_origin(reg)}: its factory {reg.spec.factory!r} is not callable")
    try:
        sig: inspect.Signature | None = inspect.signature(factory)
    except (TypeError, ValueError):
        sig = None
    if sig is not None:
        try:
            sig.bind(**options)
        except TypeError as e:
            accepted = [p for p, v in sig.parameters.items() if v.kind in (v.KEYWORD_ONLY, v.POSITIONAL_OR_KEYWORD)]
            raise PlannerOptionError(f"{reg.kind} {reg.name!r}: {e}; accepted options: "
                                     f"{', '.join(accepted) if accepted else 'none'}") from None
    options = _check_shared_options(reg, sig, options)
    try:
        obj = factory(**options)
    except (TypeError, ValueError) as e:
        raise PlannerOptionError(f"{reg.kind} {reg.name!r}: {' '.join(str(e).split())}") from None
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
    return obj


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


def make_planner(name: str, **options: Any) -> Any:
    """Make the installed planner ``name`` with ``options``.

    Raises
    ------
    UnknownPlannerError
        If no such planner is installed (the message lists the installed ones).
    PlannerOptionError
        If an option is not accepted.
    """
    return get_registry().make_planner(name, **options)


def make_simulator(name: str, **options: Any) -> Any:
    """Make the installed simulator ``name`` with ``options``."""
    return get_registry().make_simulator(name, **options)


def make_learner(name: str, **options: Any) -> Any:
    """Make the installed learner ``name`` with ``options`` (:mod:`vegplan.mission.learners`)."""
    return get_registry().make_learner(name, **options)
