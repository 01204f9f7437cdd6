"""Path following by pure pursuit, shared by every simulator (they differ only in physics).

:class:`PurePursuit` turns a planned path (``(N, 2)`` metres) and the robot's pose into a velocity
:class:`~vegplan.sim.base.Command`. It is pure: no I/O, no clock, no randomness; its only state is
the path and the progress made along it.

The rules, in order (``alpha`` is the heading error to the lookahead point, ``kappa`` the pure
pursuit curvature ``2 sin(alpha) / d`` for a lookahead point at distance ``d``):

1. **Progress.** The follower keeps an arc length ``s`` along the path: each call projects the
   robot onto the path, but only within ``[s, s + search_m]``, and ``s`` never decreases, so on a
   path that comes back near itself (a U, a loop) the robot does not jump to a later or earlier
   stretch that happens to be close. After :meth:`PurePursuit.set_path` the first call projects
   onto the whole path (the closest point, the robot's place on the new path).
2. **Lookahead.** The target is the path point at arc length ``s + lookahead_m``; within
   ``lookahead_m`` of the end, the end point itself.
3. **Turn in place** when the target is behind: ``|alpha| > turn_in_place_rad`` gives
   ``v = 0``, ``omega = clip(turn_gain * alpha, +-max_omega_radps)``.
4. **Speed** otherwise: ``v = min(speed_mps, sqrt(max_lateral_accel_mps2 / |kappa|),
   max_omega_radps / |kappa|, sqrt(2 * stop_decel_mps2 * remaining))``: full speed on straight
   stretches; slower in sharp turns (a bounded lateral acceleration and turn rate); on the
   final approach the speed of a constant deceleration to rest at the end point (``remaining``
   is the straight distance to the end point there, the arc length to it before). Then
   ``omega = v * kappa``.
5. **Done** once the robot is within ``goal_tolerance_m`` of the end point with its progress in
   the final lookahead: from then on the command is ``Command(0, 0)`` until a new path is set.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from typing import Callable

import numpy as np

from .._checks import check_numbers
from ..sim.base import Command, wrap_angle
from ..types import Pose

__all__ = ["PurePursuit"]


class PurePursuit:
    """A pure-pursuit path follower for a differential-drive robot.

    Parameters
    ----------
    speed_mps : float
        Cruise speed (m/s) on straight stretches; the default is the Husky's 1 m/s.
    lookahead_m : float
        Lookahead distance along the path (m).
    max_omega_radps : float
        Largest turn rate commanded (rad/s).
    max_lateral_accel_mps2 : float
        Largest ``v * omega`` in a curve (m/s^2): sets how much sharp turns slow the robot.
    stop_decel_mps2 : float
        Deceleration (m/s^2) of the approach to the end point.
    turn_in_place_rad : float
        Heading error (rad) beyond which the robot turns in place instead of driving.
    turn_gain : float
        Proportional gain (1/s) of the turn in place.
    goal_tolerance_m : float
        Distance (m) to the end point at which the path counts as done.
    search_m : float
        How far ahead of the current progress (m of arc length) the robot is projected.

    Examples
    --------
    >>> import numpy as np
    >>> from vegplan.types import Pose
    >>> f = PurePursuit()
    >>> f.set_path(np.array([[0.0, 0.0], [10.0, 0.0]]))
    >>> f.command(Pose(0.0, 0.0, 0.0))
    Command(v_mps=1.0, omega_radps=0.0)
    >>> f.command(Pose(0.0, 0.0, math.pi)).v_mps  # path behind: turn in place
    0.0
    """

    def __init__(self, speed_mps: float = 1.0, lookahead_m: float = 0.8, max_omega_radps: float = 1.5,
                 max_lateral_accel_mps2: float = 0.6, stop_decel_mps2: float = 0.5,
                 turn_in_place_rad: float = 1.2, turn_gain: float = 2.0, goal_tolerance_m: float = 0.15,
                 search_m: float = 2.0) -> None:
        check_numbers((("speed_mps", speed_mps), ("lookahead_m", lookahead_m), ("max_omega_radps", max_omega_radps),
                       ("max_lateral_accel_mps2", max_lateral_accel_mps2), ("stop_decel_mps2", stop_decel_mps2),
                       ("turn_in_place_rad", turn_in_place_rad), ("turn_gain", turn_gain),
                       ("goal_tolerance_m", goal_tolerance_m), ("search_m", search_m)), strict=True)
        self.speed_mps = float(speed_mps)
        self.lookahead_m = float(lookahead_m)
        self.max_omega_radps = float(max_omega_radps)
        self.max_lateral_accel_mps2 = float(max_lateral_accel_mps2)
        self.stop_decel_mps2 = float(stop_decel_mps2)
        self.turn_in_place_rad = float(turn_in_place_rad)
        self.turn_gain = float(turn_gain)
        self.goal_tolerance_m = float(goal_tolerance_m)
        self.search_m = max(float(search_m), float(lookahead_m))
        self._pts: np.ndarray | None = None
        self._cum = np.zeros(1)
        # the same as plain floats: a command reads a few of them (a numpy scalar read is slower)
        self._px: list[float] = []
        self._py: list[float] = []
        self._cuml: list[float] = [0.0]
        self._pxa = self._pya = np.zeros(0)
        self._cuma = np.zeros(1)
        self._s: float | None = None
        self._done = False

    # -- path ----------------------------------------------------------------------------------
    def set_path(self, path: np.ndarray) -> None:
        """Follow ``path`` from now on.

        Parameters
        ----------
        path : (N, 2) array_like
            Waypoints (m), N >= 1. Repeated consecutive points are dropped. The progress restarts
            at the point of the new path closest to the robot (found on the next :meth:`command`).

        Raises
        ------
        ValueError
            If the path is empty, not ``(N, 2)`` or not finite.
        """
        pts = np.asarray(path, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0:
            raise ValueError(f"path must be an (N, 2) array with N >= 1, got shape {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise ValueError("path must be finite")
        keep = np.ones(len(pts), dtype=bool)
        keep[1:] = np.hypot(*np.diff(pts, axis=0).T) > 1e-9
        pts = pts[keep]
        self._pts = pts
        self._cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
        self._px, self._py = pts[:, 0].tolist(), pts[:, 1].tolist()
        self._cuml = self._cum.tolist()
        self._pxa, self._pya = np.ascontiguousarray(pts[:, 0]), np.ascontiguousarray(pts[:, 1])
        self._cuma = np.ascontiguousarray(self._cum)
        self._s = None
        self._done = False

    @property
    def path(self) -> np.ndarray | None:
        """The path being followed (``(N, 2)``, m), or None."""
        return None if self._pts is None else self._pts.copy()

    @property
    def length_m(self) -> float:
        """Arc length (m) of the path (0 without one)."""
        return float(self._cum[-1])

    @property
    def progress_m(self) -> float:
        """Arc length (m) of the robot's projection on the path so far (0 before the first command)."""
        return 0.0 if self._s is None else self._s

    @property
    def done(self) -> bool:
        """True once the end of the path was reached (or when there is no path)."""
        return self._pts is None or self._done

    # -- geometry ------------------------------------------------------------------------------
    def _point_at(self, s: float) -> tuple[float, float]:
        """The path point (m) at arc length ``s`` (m), clamped to the ends."""
        px, py, cum = self._px, self._py, self._cuml
        if s >= cum[-1]:
            return px[-1], py[-1]
        if s <= 0.0:
            return px[0], py[0]
        i = bisect_right(cum, s) - 1
        t = (s - cum[i]) / (cum[i + 1] - cum[i])
        return px[i] + t * (px[i + 1] - px[i]), py[i] + t * (py[i + 1] - py[i])

    def _project(self, x: float, y: float, s_lo: float, s_hi: float) -> float:
        """Arc length of the closest point to ``(x, y)`` on the path between ``s_lo`` and ``s_hi``
        (:func:`_project_kernel`, compiled)."""
        return float(_compiled()(self._pxa, self._pya, self._cuma, x, y, s_lo, s_hi))

    # -- control -------------------------------------------------------------------------------
    def command(self, pose: Pose) -> Command:
        """The velocity command (m/s, rad/s) for the robot at ``pose`` (m, rad).

        Returns ``Command(0, 0)`` without a path or once it is done (see the module's rules).
        """
        if self._pts is None or self._done:
            return Command(0.0, 0.0)
        x, y = pose.x, pose.y
        end = (self._px[-1], self._py[-1])
        total = self._cuml[-1]
        if self._s is None:
            self._s = self._project(x, y, 0.0, total)
        else:
            self._s = max(self._s, self._project(x, y, self._s, self._s + self.search_m))
        d_end = math.hypot(end[0] - x, end[1] - y)
        final = self._s >= total - self.lookahead_m
        if final and d_end <= self.goal_tolerance_m:
            self._done = True
            return Command(0.0, 0.0)
        target = end if final else self._point_at(self._s + self.lookahead_m)
        dx, dy = target[0] - x, target[1] - y
        dist = math.hypot(dx, dy)
        alpha = wrap_angle(math.atan2(dy, dx) - pose.yaw) if dist > 1e-12 else 0.0
        if abs(alpha) > self.turn_in_place_rad:
            omega = max(-self.max_omega_radps, min(self.max_omega_radps, self.turn_gain * alpha))
            return Command(0.0, omega)
        kappa = 2.0 * math.sin(alpha) / max(dist, 1e-6)
        remaining = d_end if final else total - self._s
        v = self.speed_mps
        if abs(kappa) > 1e-9:
            v = min(v, math.sqrt(self.max_lateral_accel_mps2 / abs(kappa)), self.max_omega_radps / abs(kappa))
        v = min(v, math.sqrt(2.0 * self.stop_decel_mps2 * remaining))
        return Command(v, v * kappa)


def _project_kernel(px: np.ndarray, py: np.ndarray, cum: np.ndarray, x: float, y: float, s_lo: float,
                    s_hi: float) -> float:
    """Arc length (m) of the closest point to ``(x, y)`` (m) on the polyline ``px, py`` (m, with
    cumulative arc lengths ``cum``) between arc lengths ``s_lo`` and ``s_hi`` (m).

    Operation for operation what the vectorised form computed (clip as ``min(max(v, lo), hi)``,
    the first closest segment wins), so the result is bit for bit the same; compiled by numba
    (:func:`_compiled`: faster than Python and than numpy on slices, at this size).
    """
    n = px.shape[0]
    if n == 1:
        return 0.0
    i0 = max(int(np.searchsorted(cum, s_lo, side="right")) - 1, 0)
    i1 = min(int(np.searchsorted(cum, s_hi, side="left")), n - 1)
    if i1 <= i0:
        return min(max(s_lo, 0.0), cum[n - 1])
    best_d = math.inf
    best_s = 0.0
    for k in range(i0, i1):
        ax, ay = px[k], py[k]
        dx, dy = px[k + 1] - ax, py[k + 1] - ay
        c0, c1 = cum[k], cum[k + 1]
        seg = c1 - c0
        t = ((x - ax) * dx + (y - ay) * dy) / (seg * seg)
        t = 0.0 if 0.0 > t else t
        t = 1.0 if 1.0 < t else t
        s = c0 + t * seg
        lo = c0 if c0 > s_lo else s_lo
        hi = c1 if c1 < s_hi else s_hi
        s = lo if lo > s else s
        s = hi if hi < s else s
        f = (s - c0) / seg
        ex, ey = ax + f * dx - x, ay + f * dy - y
        d2 = ex * ex + ey * ey
        if d2 < best_d:
            best_d, best_s = d2, s
    return best_s


_kernel: Callable[..., float] | None = None


def _compiled() -> Callable[..., float]:
    """:func:`_project_kernel` compiled by numba (cached on disk), on first use."""
    global _kernel
    if _kernel is None:
        from numba import njit

        _kernel = njit(cache=True)(_project_kernel)
    return _kernel
