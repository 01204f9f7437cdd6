"""Small immutable values shared by every part of vegplan: poses, plan status and results."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping, Sequence

import numpy as np

__all__ = ["Pose", "PlanStatus", "PlanResult", "as_pose"]


@dataclass(frozen=True, slots=True)
class Pose:
    """A planar pose.

    Parameters
    ----------
    x, y : float
        Position in metres, world frame.
    yaw : float
        Heading in rad, counter-clockwise from +x.
    """

    x: float
    y: float
    yaw: float = 0.0

    @property
    def xy(self) -> tuple[float, float]:
        return (self.x, self.y)


def _short(v: object) -> str:
    r = repr(v) if not isinstance(v, np.ndarray) or v.size <= 6 else f"array of shape {v.shape}"
    return r if len(r) <= 80 else r[:77] + "..."


def as_pose(value: Pose | Sequence[float], what: str = "pose") -> Pose:
    """Turn ``(x, y)`` or ``(x, y, yaw)`` (metres, rad) into a :class:`Pose`.

    Raises
    ------
    ValueError
        If the value has the wrong length, is not finite, or is not a sequence of numbers (a
        string such as ``"12"`` is not a pose).
    """
    if isinstance(value, Pose):
        p = value
    else:
        if isinstance(value, (str, bytes, bytearray, Mapping)) or not hasattr(value, "__len__"):
            raise ValueError(f"{what} must be (x, y) or (x, y, yaw) in metres, got {_short(value)}")
        try:
            if len(value) not in (2, 3):
                raise ValueError
            vals = []
            for v in value:
                if isinstance(v, (str, bytes, bool, np.bool_)):
                    raise TypeError
                vals.append(float(v))
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"{what} must be (x, y) or (x, y, yaw) in metres, got {_short(value)}") from None
        p = Pose(*vals)
    if not all(math.isfinite(v) for v in (p.x, p.y, p.yaw)):
        raise ValueError(f"{what} must be finite, got {p}")
    return p


class PlanStatus(str, enum.Enum):
    """Outcome of one call to ``planner.plan``."""

    EXACT = "exact"
    NO_PATH = "no_path"
    TIMEOUT = "timeout"
    INVALID_START = "invalid_start"
    INVALID_GOAL = "invalid_goal"

    def __str__(self) -> str:
        return self.value


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True).reshape(-1, 2)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class PlanResult:
    """What every planner returns.

    Attributes
    ----------
    status : PlanStatus
        ``exact`` when a path to the goal was found.
    path : numpy.ndarray
        ``(N, 2)`` world coordinates in metres, start first, goal last; empty when no path.
    cost : float
        The path's cost in the shared cost model (seconds at 1 m/s, i.e. metres of open
        ground); ``inf`` when there is no path.
    length : float
        Euclidean length of the path in metres (``0`` when there is no path).
    expansions : int
        Search vertices expanded (grid planners) or samples drawn (sampling planners).
    time_s : float
        Wall-clock planning time in seconds.
    extras : Mapping[str, Any]
        Planner-specific information (read-only).
    """

    status: PlanStatus
    path: np.ndarray
    cost: float
    length: float
    expansions: int = 0
    time_s: float = 0.0
    extras: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "status", PlanStatus(self.status))
        object.__setattr__(self, "path", _readonly(self.path))
        object.__setattr__(self, "extras", MappingProxyType(dict(self.extras)))

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:  # a mappingproxy does not pickle: rebuild it
        return (PlanResult, (self.status, np.array(self.path), self.cost, self.length, self.expansions, self.time_s,
                             dict(self.extras)))

    @property
    def ok(self) -> bool:
        """True when a path to the goal was found."""
        return self.status is PlanStatus.EXACT

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary (``cost`` is ``None`` when infinite)."""
        return {
            "status": self.status.value,
            "cost": self.cost if math.isfinite(self.cost) else None,
            "length": self.length,
            "expansions": int(self.expansions),
            "time_s": self.time_s,
            "path": self.path.tolist(),
        }

    @staticmethod
    def failure(status: PlanStatus | str, *, expansions: int = 0, time_s: float = 0.0,
                extras: Mapping[str, Any] | None = None) -> "PlanResult":
        """A result with no path."""
        return PlanResult(PlanStatus(status), np.empty((0, 2)), math.inf, 0.0, expansions, time_s,
                          extras or {})
