"""Recovery when a solid holds the robot: back off, plan round it grown, a few times per place.

The planners see the robot as a disk (the footprint's inscribed one, the costmap's
``footprint_radius``); the box's corners stick out of it. Passing a trunk closer than the box can
turn, the robot is held: commanded forward it does not move, or told to turn on the spot it does
not turn. :class:`HeldRecovery` notices that from the recent commands and poses
(:class:`StallHistory`), while the footprint touches an obstacle planned lethal and no evidence
came in that tick, and then

1. backs off, straight back at :data:`BACK_OFF_MPS` for :data:`BACK_OFF_S` seconds;
2. names the solids to grow (:func:`solids_to_grow`): those planned lethal within the box's reach,
   not grown yet, and not so close to the goal that grown they would cover it; the mission grows
   them by the box's circumradius (:meth:`vegplan.costmap.ScenarioCostmap.grow`), so that the
   replan goes round them instead of into the same trunk;
3. when the back-off is over, asks for a replan (``"backed off"``).

At most :data:`MAX_BACK_OFFS` back-offs in a row within :data:`BACK_OFF_PLACE_M` of each other
(:class:`BackOffs`): a mission across a farm may be held in many places; held over and over in
one, it ends as stuck.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from typing import Callable, Collection, Iterable, NamedTuple, Sequence

from ..costmap import ScenarioCostmap
from ..types import Pose
from ..sim.base import Command

__all__ = ["STALL_S", "BACK_OFF_S", "BACK_OFF_MPS", "MAX_BACK_OFFS", "BACK_OFF_PLACE_M", "Stall", "StallHistory",
           "BackOffs", "turn_held", "solids_to_grow", "Recovery", "HeldRecovery"]

STALL_S = 1.5
"""Seconds (s) held before the robot backs off: commanded forward and moving at a fifth of the
speed or less, or told to turn on the spot and turning by a fifth of that or less."""
BACK_OFF_S = 1.0
"""Seconds (s) of reversing."""
BACK_OFF_MPS = 0.3
"""Reversing speed (m/s)."""
MAX_BACK_OFFS = 5
"""Back-offs in a row in one place; the count starts again :data:`BACK_OFF_PLACE_M` away."""
BACK_OFF_PLACE_M = 5.0
"""Distance (m) from the last back-off beyond which the robot is in a new place."""


class Stall(NamedTuple):
    """One control tick of a :class:`StallHistory`: time (s), position (m), the commanded speed
    (m/s), the heading (rad) and the commanded turn rate (rad/s)."""

    t_s: float
    x: float
    y: float
    v_mps: float
    yaw: float
    omega_radps: float


def turn_held(stall: Iterable[Sequence[float]], pose: Pose) -> bool:
    """Whether the robot was told to turn on the spot throughout ``stall`` (entries ``t, x, y, v,
    yaw, omega``) and turned by less than a fifth of that, within 5 cm: a box corner held by a
    solid (the kinematic simulator refuses a turn that presses into one)."""
    entries = list(stall)
    t0, x0, y0, _, yaw0, w0 = entries[0]
    if not all(abs(e[3]) < 0.1 and abs(e[5]) >= 0.1 for e in entries):
        return False
    turned = abs(math.remainder(pose.yaw - yaw0, math.tau))
    return turned < 0.2 * (entries[-1][0] - t0) * abs(w0) and math.hypot(pose.x - x0, pose.y - y0) < 0.05


class StallHistory:
    """The last :data:`STALL_S` seconds of commands and poses, and whether they show a held robot.

    Parameters
    ----------
    stall_s : float
        How long (s) it must have been held.
    """

    def __init__(self, stall_s: float = STALL_S) -> None:
        self.stall_s = float(stall_s)
        self.entries: deque[Stall] = deque()

    def add(self, t_s: float, pose: Pose, command: Command) -> None:
        """One tick: the pose (after it) and the command (over it); entries older than ``stall_s``
        are dropped."""
        self.entries.append(Stall(t_s, pose.x, pose.y, command.v_mps, pose.yaw, command.omega_radps))
        while self.entries and self.entries[0].t_s < t_s - self.stall_s - 1e-6:
            self.entries.popleft()

    def clear(self) -> None:
        """Forget every entry (after a back-off began)."""
        self.entries.clear()

    def held(self, t_s: float, pose: Pose) -> bool:
        """Whether the entries span ``stall_s`` and show a robot held at ``pose``: driven on at
        0.1 m/s or more and moved less than a fifth of that, or turned on the spot and not
        turning (:func:`turn_held`)."""
        if not self.entries:
            return False
        first = self.entries[0]
        if t_s - first.t_s < self.stall_s - 1e-9:
            return False
        pushed = (math.hypot(pose.x - first.x, pose.y - first.y) < 0.2 * self.stall_s * first.v_mps
                  and all(e.v_mps >= 0.1 for e in self.entries))
        return pushed or turn_held(self.entries, pose)


class BackOffs:
    """The back-offs of a mission, counted by place: at most ``max_back_offs`` in a row within
    ``place_m`` (m) of each other."""

    def __init__(self, max_back_offs: int = MAX_BACK_OFFS, place_m: float = BACK_OFF_PLACE_M) -> None:
        self.max_back_offs = int(max_back_offs)
        self.place_m = float(place_m)
        self.count = 0  # in the current place
        self.at = (math.inf, math.inf)  # where the last one began

    def _new_place(self, x: float, y: float) -> bool:
        return math.hypot(x - self.at[0], y - self.at[1]) > self.place_m

    def may(self, x: float, y: float) -> bool:
        """Whether a robot held at ``(x, y)`` (m) may back off."""
        return self.count < self.max_back_offs or self._new_place(x, y)

    def start(self, x: float, y: float) -> None:
        """Count a back-off beginning at ``(x, y)`` (m)."""
        if self._new_place(x, y):
            self.count = 0
        self.count += 1
        self.at = (x, y)


def solids_to_grow(costmap: ScenarioCostmap, pose: Pose, reach_m: float, goal: tuple[float, float],
                   grown: Collection[int] = ()) -> list[int]:
    """The solids a robot held at ``pose`` could turn into: the obstacles planned lethal within
    ``reach_m`` + 0.2 m, less those in ``grown`` and those that, grown by ``reach_m``, would
    cover the goal's cell."""
    near = costmap.lethal_near(pose.x, pose.y, reach_m + 0.2, spare=(goal, reach_m))
    return [j for j in near if j not in grown]


class Recovery(str, enum.Enum):
    """What :meth:`HeldRecovery.observe` decided in a tick."""

    NONE = "none"
    BACK_OFF = "back off"  # held: the back-off begins (grow the solids)
    BACKED_OFF = "backed off"  # the back-off is over: replan from here

    def __str__(self) -> str:
        return self.value


class HeldRecovery:
    """The held-robot recovery of one mission (see the module notes).

    Each tick, :meth:`command` gives the back-off command while backing off (None otherwise: the
    path follower drives), and after the simulator moved, :meth:`observe` says whether a back-off
    begins or ended.

    Parameters
    ----------
    dt_s : float
        The control period (s).
    stall_s, back_off_s, back_off_mps, max_back_offs, place_m : float
        :data:`STALL_S`, :data:`BACK_OFF_S`, :data:`BACK_OFF_MPS`, :data:`MAX_BACK_OFFS`,
        :data:`BACK_OFF_PLACE_M` by default.
    """

    def __init__(self, dt_s: float, *, stall_s: float = STALL_S, back_off_s: float = BACK_OFF_S,
                 back_off_mps: float = BACK_OFF_MPS, max_back_offs: int = MAX_BACK_OFFS,
                 place_m: float = BACK_OFF_PLACE_M) -> None:
        self.dt_s = float(dt_s)
        self.back_off_s = float(back_off_s)
        self.back_off_mps = float(back_off_mps)
        self.stall = StallHistory(stall_s)
        self.back_offs = BackOffs(max_back_offs, place_m)
        self.grown: set[int] = set()  # solids planned grown since they held the robot
        self._backing = 0.0  # seconds of reversing left
        self._prev_backing = 0.0

    @property
    def backing(self) -> bool:
        """True while backing off."""
        return self._backing > 0.0

    def command(self) -> Command | None:
        """The command of this tick while backing off (straight back), else None."""
        if self._backing <= 0.0:
            return None
        self._backing -= self.dt_s
        return Command(-self.back_off_mps, 0.0)

    def observe(self, t_s: float, pose: Pose, command: Command, *, evidence: bool,
                touching_lethal: Callable[[], bool]) -> Recovery:
        """One tick after the robot moved: ``command`` was given over it, ``evidence`` whether
        the meter emitted something in it, ``touching_lethal()`` whether the footprint overlaps an
        obstacle planned lethal (asked only when it matters)."""
        self.stall.add(t_s, pose, command)
        out = Recovery.NONE
        # (the cheap and rarely true tests first: this runs at every control step)
        if self._backing <= 0.0 and not evidence and self.back_offs.may(pose.x, pose.y) and touching_lethal() \
                and self.stall.held(t_s, pose):
            self._backing = self.back_off_s
            self.back_offs.start(pose.x, pose.y)
            self.stall.clear()
            out = Recovery.BACK_OFF
        elif self._backing <= 0.0 < self._prev_backing:
            out = Recovery.BACKED_OFF
        self._prev_backing = self._backing
        return out

    def to_grow(self, costmap: ScenarioCostmap, pose: Pose, reach_m: float, goal: tuple[float, float]) -> list[int]:
        """The solids to grow by ``reach_m`` after a back-off began (:func:`solids_to_grow`), now
        counted as grown."""
        held = solids_to_grow(costmap, pose, reach_m, goal, self.grown)
        self.grown.update(held)
        return held
