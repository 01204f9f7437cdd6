"""Plugin specification records: what a plugin hook returns."""

from __future__ import annotations

import importlib
import re
from dataclasses import dataclass, field
from typing import Any, Callable

__all__ = ["PlannerSpec", "SimulatorSpec", "load_factory", "CAPABILITIES"]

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


@dataclass(frozen=True)
class PlannerSpec:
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
    """

    name: str
    factory: str | Callable[..., Any]
    summary: str = ""
    capabilities: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        object.__setattr__(self, "capabilities",
                           _validate("planner", self.name, self.factory, self.summary, self.capabilities))


@dataclass(frozen=True)
class SimulatorSpec:
    """A simulator offered by a plugin (same fields as :class:`PlannerSpec`)."""

    name: str
    factory: str | Callable[..., Any]
    summary: str = ""
    capabilities: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        object.__setattr__(self, "capabilities",
                           _validate("simulator", self.name, self.factory, self.summary, self.capabilities))


def load_factory(factory: str | Callable[..., Any]) -> Callable[..., Any]:
    """Resolve a ``"module:attribute"`` string to the object it names."""
    if callable(factory):
        return factory
    mod, _, attr = factory.partition(":")
    obj: Any = importlib.import_module(mod)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj
