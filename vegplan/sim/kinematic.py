"""A kinematic Husky: a unicycle with the robot's limits, exact vegetation slowdowns, blocking solids.

The model, per integration substep of at most ``max_substep_s``:

- **Limits.** The commanded speed is clipped to ``+-max_speed_mps`` (Husky: 1.0 m/s) and the turn
  rate to ``+-max_omega_radps`` (2.0 rad/s); the wheel speed ``v_w`` and turn rate then move
  towards them at no more than ``max_accel_mps2`` (3.0 m/s^2) and ``max_alpha_radps2``
  (6.0 rad/s^2). These are the limits of Clearpath's ``husky_control`` velocity smoother.
- **Vegetation.** The body moves at ``v_w * (1 - s)`` where ``s`` is the largest true slowdown of
  the non-solid obstacles the footprint overlaps at the start of the substep; the turn rate is not
  slowed. The wheels (``wheel_mps``) keep turning at ``v_w``: the difference is the slip.
- **Solids** (true slowdown 1) block. A substep is taken whole if the footprint's total overlap
  with solid polygons afterwards is at most ``max(solid_contact_m2, overlap before)``; otherwise the
  largest fraction of its translation (with the new heading) that satisfies this is taken
  (bisection), so the robot stops in touch with the solid, overlapping it by a sliver
  (at most ``solid_contact_m2``, 0.003 m^2 by default: about 4 mm across the Husky's width),
  which is what contact sensing and the slowdown meter see. If turning alone would push deeper
  (turning in place with a corner at a wall), the robot is pushed straight away from the overlap
  (the way a bumper would) by the least distance, up to ``max_pushout_m``, that satisfies it; if
  none does, the substep is refused and the robot stays put. Backing out is always allowed, as it
  lowers the overlap.
- **Sensing.** ``achieved_mps`` is the displacement along the heading over the step divided by
  its duration, plus Gaussian noise of ``odometry_noise_mps`` (from the generator seeded by
  ``reset``); the pose itself stays exact. ``wheel_mps`` is the mean wheel speed. ``overlaps`` is
  the contact query the last substep made at the step's end pose (obstacle index -> overlap area,
  m^2): the mission's meter reads it, so that a control step costs one contact query. The contact
  sensor is shared by the simulators of a process (:func:`vegplan.geometry.contact.shared_sensor`).

Deterministic for a seed; a step is one contact query per substep.
"""

from __future__ import annotations

import logging
import math
from typing import Callable

import numpy as np
import shapely
from shapely.geometry import Polygon

from .._checks import check_numbers
from ..specs import check_options
from . import KINEMATIC_OPTIONS
from ..geometry.contact import ContactSensor, shared_sensor
from ..geometry.footprint import HUSKY, Footprint
from .base import Command, Proprioception, SimWorld, limit_command, wrap_angle
from ..types import Pose, as_pose

__all__ = ["KinematicSimulator"]

log = logging.getLogger(__name__)


class KinematicSimulator:
    """A unicycle Husky with exact zone slowdowns and blocking solid obstacles (see the module).

    Parameters
    ----------
    odometry_noise_mps : float
        Standard deviation (m/s) of the Gaussian noise on ``achieved_mps``.
    max_speed_mps, max_accel_mps2 : float
        Forward speed (m/s) and acceleration (m/s^2) limits.
    max_omega_radps, max_alpha_radps2 : float
        Turn rate (rad/s) and angular acceleration (rad/s^2) limits.
    solid_contact_m2 : float
        How deep (as overlap area, m^2) the footprint may press into a solid obstacle.
    max_pushout_m : float
        Largest push (m) away from a solid that a turn may cause.
    max_substep_s : float
        Longest integration substep (s); a step is split into equal substeps no longer than this.
    footprint : Footprint
        The robot's footprint (default the Husky's 0.99 m x 0.67 m).
    """

    name = "kinematic"

    def __init__(self, odometry_noise_mps: float = 0.02, max_speed_mps: float = 1.0, max_accel_mps2: float = 3.0,
                 max_omega_radps: float = 2.0, max_alpha_radps2: float = 6.0, solid_contact_m2: float = 0.003,
                 max_pushout_m: float = 0.2, max_substep_s: float = 0.05, footprint: Footprint = HUSKY) -> None:
        check_numbers([("odometry_noise_mps", odometry_noise_mps)])
        check_numbers((("max_speed_mps", max_speed_mps), ("max_accel_mps2", max_accel_mps2),
                       ("max_omega_radps", max_omega_radps), ("max_alpha_radps2", max_alpha_radps2),
                       ("solid_contact_m2", solid_contact_m2), ("max_pushout_m", max_pushout_m),
                       ("max_substep_s", max_substep_s)), strict=True)
        values = dict(odometry_noise_mps=odometry_noise_mps, max_speed_mps=max_speed_mps, max_accel_mps2=max_accel_mps2,
                      max_omega_radps=max_omega_radps, max_alpha_radps2=max_alpha_radps2,
                      solid_contact_m2=solid_contact_m2, max_pushout_m=max_pushout_m, max_substep_s=max_substep_s,
                      footprint=footprint)
        check_options("simulator", self.name, KINEMATIC_OPTIONS, values)  # the ranges (a tiny substep would hang)
        self.odometry_noise_mps = float(odometry_noise_mps)
        self.max_speed_mps = float(max_speed_mps)
        self.max_accel_mps2 = float(max_accel_mps2)
        self.max_omega_radps = float(max_omega_radps)
        self.max_alpha_radps2 = float(max_alpha_radps2)
        self.solid_contact_m2 = float(solid_contact_m2)
        self.max_pushout_m = float(max_pushout_m)
        self.max_substep_s = float(max_substep_s)
        self.footprint = footprint
        self._world: SimWorld | None = None
        self._sensor: ContactSensor | None = None
        self._sensor_key: object = None
        self._closed = False

    # -- Simulator protocol ----------------------------------------------------------------------
    def reset(self, world: SimWorld, start: Pose, *, seed: int | None = None) -> Proprioception:
        """Place the robot at rest at ``start`` (m, rad) in ``world``; time restarts at 0.

        ``seed`` seeds the odometry noise (``numpy.random.default_rng(seed)``).
        """
        if self._closed:
            raise RuntimeError("simulator is closed")
        start = as_pose(start, "start")
        key = (id(world.scenario), self.footprint)
        if self._sensor is None or self._sensor_key != key:
            # shared by the simulators of this process (a bench worker's runs of one scenario)
            self._sensor = shared_sensor([o.vertices for o in world.scenario.obstacles], self.footprint)
            self._sensor_key = key
        self._world = world
        self._polys = self._sensor.polygons
        slow = np.asarray(world.true_slowdowns, dtype=float)
        # plain floats: the step reads them a few times per substep
        self._slow: list[float] = slow.tolist()
        self._solid: list[bool] = (slow >= 1.0).tolist()
        self._veg_slow = [s if not solid else 0.0 for s, solid in zip(self._slow, self._solid)]
        self._any_solid = any(self._solid)
        self._rng = np.random.default_rng(seed)
        self._x, self._y, self._yaw = start.x, start.y, wrap_angle(start.yaw)
        self._v = 0.0
        self._w = 0.0
        self._t = 0.0
        self._over = self._sensor.overlaps((self._x, self._y, self._yaw))
        return Proprioception(0.0, Pose(self._x, self._y, self._yaw), 0.0, 0.0, 0.0, overlaps=self._over)

    def step(self, command: Command, dt_s: float) -> Proprioception:
        """Apply ``command`` (m/s, rad/s) for ``dt_s`` s; return the sensing at the end of the step."""
        if self._world is None or self._sensor is None:
            raise RuntimeError("call reset() before step()")
        v_tgt, w_tgt = limit_command(command, dt_s, self.max_speed_mps, self.max_omega_radps)
        v_cmd, w_cmd = float(command.v_mps), float(command.omega_radps)  # reported as commanded
        n = max(1, math.ceil(dt_s / self.max_substep_s - 1e-9))
        h = dt_s / n
        along = 0.0
        wheel = 0.0
        query = self._sensor.overlaps_xyyaw
        veg_slow = self._veg_slow
        dv = self.max_accel_mps2 * h
        dw = self.max_alpha_radps2 * h
        v, w, x0, y0, yaw0, over = self._v, self._w, self._x, self._y, self._yaw, self._over
        for _ in range(n):
            v = min(max(v_tgt, v - dv), v + dv)
            w = min(max(w_tgt, w - dw), w + dw)
            s = 0.0
            for i in over:
                if veg_slow[i] > s:
                    s = veg_slow[i]
            v_body = v * (1.0 - s)
            yaw1 = yaw0 + w * h
            mid = yaw0 + 0.5 * w * h
            cm, sm = math.cos(mid), math.sin(mid)
            dx, dy = v_body * h * cm, v_body * h * sm
            x1, y1 = x0 + dx, y0 + dy
            over1 = query(x1, y1, yaw1)
            if self._any_solid and over1:  # no overlap at all: no solid is pressed into
                self._x, self._y, self._yaw, self._over = x0, y0, yaw0, over
                x1, y1, yaw1, over1 = self._resolve_solids(dx, dy, yaw1, over1)
            along += (x1 - x0) * cm + (y1 - y0) * sm
            wheel += v
            x0, y0, yaw0 = x1, y1, wrap_angle(yaw1)
            over = over1
        self._v, self._w, self._x, self._y, self._yaw, self._over = v, w, x0, y0, yaw0, over
        self._t += dt_s
        achieved = along / dt_s
        if self.odometry_noise_mps > 0:
            achieved += float(self._rng.normal(0.0, self.odometry_noise_mps))
        return Proprioception(self._t, Pose(x0, y0, yaw0), v_cmd, achieved, wheel / n, w_cmd, over)

    def close(self) -> None:
        """Release the contact sensor; the simulator may not be stepped again."""
        self._closed = True
        self._world = None
        self._sensor = None

    # -- extras ----------------------------------------------------------------------------------
    @property
    def pose(self) -> Pose:
        """The robot's exact pose (m, rad)."""
        return Pose(self._x, self._y, self._yaw)

    @property
    def contacts(self) -> dict[int, float]:
        """Obstacle index -> overlap area (m^2) of the footprint at the current pose."""
        return dict(self._over)

    # -- solids ----------------------------------------------------------------------------------
    def _solid_area(self, over: dict[int, float]) -> float:
        return sum(a for i, a in over.items() if self._solid[i])

    def _bisect(self, pose_at: Callable[[float], tuple[float, float, float]], ok: float, bad: float,
                over_ok: dict[int, float], allowed: float) -> tuple[float, dict[int, float]]:
        """Ten halvings between a parameter ``ok`` whose pose overlaps solids by at most ``allowed``
        (m^2; its overlaps ``over_ok``) and one ``bad`` that may not: the clear parameter closest to
        ``bad`` and its overlaps."""
        assert self._sensor is not None
        for _ in range(10):
            mid = 0.5 * (ok + bad)
            o = self._sensor.overlaps(pose_at(mid))
            if self._solid_area(o) <= allowed:
                ok, over_ok = mid, o
            else:
                bad = mid
        return ok, over_ok

    def _resolve_solids(self, dx: float, dy: float, yaw1: float,
                        over1: dict[int, float]) -> tuple[float, float, float, dict[int, float]]:
        assert self._sensor is not None
        allowed = max(self.solid_contact_m2, self._solid_area(self._over))
        if self._solid_area(over1) <= allowed:
            return self._x + dx, self._y + dy, yaw1, over1
        sensor, x0, y0 = self._sensor, self._x, self._y
        # rotation alone, then the largest fraction of the translation
        over_r = sensor.overlaps((x0, y0, yaw1))
        if self._solid_area(over_r) <= allowed:
            # the largest fraction f of the move that stays clear (f = 0 is)
            f, best = self._bisect(lambda f: (x0 + f * dx, y0 + f * dy, yaw1), 0.0, 1.0, over_r, allowed)
            return x0 + f * dx, y0 + f * dy, yaw1, best
        # turning presses into a solid: push straight away from the overlap
        fp = Polygon(self.footprint.corners(x0, y0, yaw1))
        parts = [fp.intersection(self._polys[i]) for i in over_r if self._solid[i]]
        c = shapely.union_all(parts).centroid
        ux, uy = x0 - c.x, y0 - c.y
        norm = math.hypot(ux, uy)
        if norm > 1e-12:
            ux, uy = ux / norm, uy / norm
            o = sensor.overlaps((x0 + self.max_pushout_m * ux, y0 + self.max_pushout_m * uy, yaw1))
            if self._solid_area(o) <= allowed:
                # the shortest push d that clears (d = max_pushout_m does)
                d, best = self._bisect(lambda d: (x0 + d * ux, y0 + d * uy, yaw1), self.max_pushout_m, 0.0, o,
                                       allowed)
                return x0 + d * ux, y0 + d * uy, yaw1, best
        log.debug("kinematic: substep refused at (%.3f, %.3f): turning would press into a solid", x0, y0)
        return x0, y0, self._yaw, self._over
