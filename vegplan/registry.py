"""The plugin registry: discovery of planners and simulators through pluggy entry points.

Every planner, vegplan's own included, comes from the ``vegplan`` entry-point group, so the
built-in ones are held to the same validation as third-party ones. Discovery is lazy: nothing is
imported until the registry is first asked for, and a planner's own module is imported only
when it is made. Set ``VEGPLAN_DISABLE_PLUGIN_AUTOLOAD=1`` to load only vegplan's own plugins.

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
from typing import Any, Iterable, Literal

import pluggy

from . import hookspecs
from .errors import PlannerOptionError, PluginError, UnknownPlannerError
from .specs import PlannerSpec, SimulatorSpec, load_factory

__all__ = [
    "ENTRY_POINT_GROUP",
    "DISABLE_AUTOLOAD_ENV",
    "PluginWarning",
    "Registered",
    "Registry",
    "build_registry",
    "get_registry",
    "make_planner",
    "make_simulator",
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

    kind: Literal["planner", "simulator"]
    spec: PlannerSpec | SimulatorSpec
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


def _norm(dist: str) -> str:
    return dist.lower().replace("_", "-")


class Registry:
    """The planners and simulators of a set of plugins.

    Build with :func:`build_registry` (or use the cached :func:`get_registry`).
    """

    def __init__(self, manager: pluggy.PluginManager, sources: dict[str, str]) -> None:
        self.manager = manager
        self._sources = sources
        self._planners: dict[str, Registered] = {}
        self._simulators: dict[str, Registered] = {}
        kinds: tuple[tuple[Literal["planner", "simulator"], Any, dict[str, Registered]], ...] = (
            ("planner", manager.hook.vegplan_planners, self._planners),
            ("simulator", manager.hook.vegplan_simulators, self._simulators))
        for kind, hook, table in kinds:
            spec_type = PlannerSpec if kind == "planner" else SimulatorSpec
            for impl in hook.get_hookimpls():
                dist = sources.get(impl.plugin_name, impl.plugin_name)
                try:
                    specs: list[Any] = list(impl.function() or ())
                    for s in specs:
                        if not isinstance(s, spec_type):
                            raise TypeError(f"returned {type(s).__name__}, expected {spec_type.__name__}")
                except Exception as e:  # a broken plugin must not break discovery
                    warnings.warn(f"vegplan plugin {impl.plugin_name!r} ({dist}) failed in "
                                  f"{hook.name}: {e}; skipped", PluginWarning, stacklevel=2)
                    continue
                for s in specs:
                    if s.name in table:
                        other = table[s.name]
                        raise PluginError(
                            f"{kind} name {s.name!r} is claimed twice: by distribution {other.distribution!r} "
                            f"(plugin {other.plugin!r}) and by distribution {dist!r} (plugin {impl.plugin_name!r})")
                    table[s.name] = Registered(kind, s, impl.plugin_name, dist)

    # -- queries ----------------------------------------------------------------------------
    def planner_names(self) -> list[str]:
        return sorted(self._planners)

    def simulator_names(self) -> list[str]:
        return sorted(self._simulators)

    def planners(self) -> list[Registered]:
        return [self._planners[n] for n in self.planner_names()]

    def simulators(self) -> list[Registered]:
        return [self._simulators[n] for n in self.simulator_names()]

    def _get(self, table: dict[str, Registered], kind: str, name: str) -> Registered:
        try:
            return table[name]
        except KeyError:
            pass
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


def _instantiate(reg: Registered, options: dict[str, Any]) -> Any:
    factory = load_factory(reg.spec.factory)
    try:
        sig = inspect.signature(factory)
    except (TypeError, ValueError):
        sig = None
    if sig is not None:
        try:
            sig.bind(**options)
        except TypeError as e:
            accepted = [p for p, v in sig.parameters.items() if v.kind in (v.KEYWORD_ONLY, v.POSITIONAL_OR_KEYWORD)]
            raise PlannerOptionError(f"{reg.kind} {reg.name!r}: {e}; accepted options: "
                                     f"{', '.join(accepted) if accepted else 'none'}") from None
    try:
        obj = factory(**options)
    except (TypeError, ValueError) as e:
        raise PlannerOptionError(f"{reg.kind} {reg.name!r}: {e}") from None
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
    for ep in _entry_points():
        dist = ep.dist.name if ep.dist is not None else "<unknown>"
        if not autoload and _norm(dist) != _OWN_DIST:
            continue
        plugin_name = f"{dist}:{ep.name}"
        if plugin_name in sources:
            continue
        try:
            obj = ep.load()
        except Exception as e:  # one broken plugin must not break discovery
            warnings.warn(f"vegplan plugin {ep.name!r} from distribution {dist!r} failed to import "
                          f"({type(e).__name__}: {e}); skipped", PluginWarning, stacklevel=2)
            continue
        try:
            pm.register(obj, name=plugin_name)
        except Exception as e:
            warnings.warn(f"vegplan plugin {ep.name!r} from distribution {dist!r} could not be "
                          f"registered ({e}); skipped", PluginWarning, stacklevel=2)
            continue
        sources[plugin_name] = dist
        log.debug("loaded vegplan plugin %s", plugin_name)
    for obj in plugins:
        name = pm.register(obj)
        if name is not None:
            sources[name] = getattr(obj, "__name__", name)
    return Registry(pm, sources)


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
