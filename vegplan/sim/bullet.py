"""The Husky in PyBullet (DIRECT, headless): real wheel-ground contact, vegetation as calibrated drag.

The world
---------
The ground, ``husky/husky.urdf`` from ``pybullet_data`` (50 kg), and every *solid* obstacle (true
slowdown 1) as static prisms 1.5 m tall over :func:`vegplan.geometry.collision.convex_parts` of
its polygon. The ground is ``pybullet_data``'s ``plane.urdf`` (a 200 m x 200 m box about the
origin, lateral friction 1) when the scenario's bounds plus ``ground_margin_m`` (10 m) lie within
it, else a static box of the same material covering them, wherever the map lies (a robot beyond
the plane's +-100 m used to drive off it). The solids are one static concave triangle mesh per
50 m tile (``solids="mesh"``, the default): Bullet's stepping cost grows about quadratically with
the number of static bodies, and one mesh of thousands of prisms steps as fast as an empty world.
``solids="convex"`` builds today's reference instead, one static convex body per part; the robot
stops against either within a millimetre or two (``tests/sim/``). The solids are inset by
``solid_inset_m`` (2.5 cm): the Husky's chassis
collision box (1.007 m x 0.571 m) and wheels reach 1 cm beyond the 0.99 m x 0.67 m footprint, so
without the inset the robot would stop before its footprint touched the polygon and contact
sensing would never see the obstacle that blocks it. With it, a blocked robot's footprint
overlaps the solid by about 1.5 cm. Vegetation has no body: it is a force.

Driving
-------
Differential drive by wheel velocity control (joints 2, 3, 4, 5: front left, front right, rear
left, rear right; radius 0.17775 m, track 0.5708 m) with ``wheel_torque_nm`` (40 N m) per wheel.
The command is first limited as on the real robot (1 m/s, 3 m/s^2; 2 rad/s, 6 rad/s^2). Skid
steering in Bullet turns sluggishly (about 0.7 of the commanded rate in place), so the wheel speed
difference gets a proportional correction ``yaw_gain * (omega_cmd - omega_gyro)`` from the base's
measured yaw rate (the Husky's IMU); the path follower closes the rest of the loop. Bullet's
friction cone stays on: with the pyramid approximation the traction limit depends on the heading
relative to the world axes (up to 1.4x at 45 degrees), and the drag calibration with it. The
wheels' lateral friction can be scaled (``lateral_friction_scale``, anisotropic friction: it
helps turning but makes the drag's steady speed depend on heading; default 1, off).

The drag model has a flaw that this simulator corrects: in a zone the tyres slide at the friction
limit, which leaves no friction for skid steering, so a robot in vegetation could hardly turn at
all and, straining, drove slower than the zone alone would make it. Real vegetation leaves the tyres gripping the soil. So a yaw-rate servo torque
``clip(turn_assist * (omega_cmd - omega_gyro), +-max_turn_assist_nm)`` (300 N m per rad/s, at most
250 N m) acts on the base, always: in a zone of slowdown 0.15 a 0.6 rad/s command then turns the
robot at about 0.4 rad/s, and in place on open ground at about 0.8 of the command. Set ``turn_assist=0`` for the bare physics. Physics runs at ``physics_hz`` (240 Hz); ``step(command, dt_s)`` runs as many
substeps as ``dt_s`` needs (the remainder carries over to the next step).

Vegetation
----------
While the footprint overlaps vegetation (checked with a :class:`~vegplan.geometry.ContactSensor`
``contact_hz`` times a second; a step's ``Proprioception.overlaps``, what the mission's meter reads,
is that check when it fell on the step's last substep, else one query at the step's end pose), every substep applies a horizontal drag ``-k v`` to the base with
``k = F_eff(s) / (v_cmd (1 - s))``, where ``s`` is the largest true slowdown of the overlapped
obstacles and ``v_cmd`` the current (limited) forward command, floored at 0.1 m/s. With a 40 N m
motor the traction is friction-limited, so the robot settles where traction balances drag,
``v = F_eff / k = (1 - s) v_cmd``. ``k`` is capped at ``0.8 m / h`` (mass over substep) for
the explicit force to stay stable.

The drag servo (``drag_servo_s``, 0.15 s): ``F_eff`` is calibrated driving straight, but in a
zone the tyres slide at the friction limit, and any yaw rate (a path follower's small
corrections, the yaw wobble of sliding tyres) spends part of that friction sideways, so the robot
went slower than ``(1 - s) v_cmd``, even in gentle turns the slowdown meter still samples, and
measurements in missions came out above the law. So while the forward command is not ramping,
``k`` is multiplied by a gain ``g <- g (v_forward / ((1 - s) v_cmd))^(h / drag_servo_s)``, kept
within [0.8, 1.25] (a sharp turn, which the meter does not sample, is left slower, and the gain
is back within a fraction of a second after it) and reset to 1 when the slowdown overlapped
changes. ``drag_servo_s=0`` gives the open-loop drag (the calibration runs that way).

Calibration of ``F_eff(s)`` (:func:`calibrate_drag`), once per process and per physics settings
(cached): in a physics client of its own, for each ``s`` of a grid (0.05 ... 0.95), drive the
robot straight at 1 m/s under drag ``k = F / (1 - s)`` and measure the steady speed (mean of the
last 0.75 s of 2.25 s); update ``F <- F * v_measured / (1 - s)`` (since ``v = F_true / k``),
starting from the traction measured at ``k = 2000``, for 3 rounds. ``F_eff`` is interpolated
linearly in ``s`` between grid points.

Sensing
-------
``achieved_mps``: the base's velocity projected on its heading (odometry), plus seeded Gaussian
noise ``odometry_noise_mps``. ``wheel_mps``: the mean wheel joint speed times the radius: larger
than ``achieved_mps`` when the wheels slip (in vegetation, against a solid). The pose is the
base's exact planar pose.

PyBullet prints on C-level stdout (its build time, URDF warnings): those calls run with file
descriptors 1 and 2 pointed at ``/dev/null``, and C's stdio buffers are flushed (``fflush``)
before they are restored, so that buffered text does not surface at exit.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import logging
import math
import time
import os
import sys
from typing import Iterator

import numpy as np
from shapely.geometry import Polygon

from .._checks import check_numbers
from ..specs import check_options
from . import PYBULLET_OPTIONS
from ..geometry.collision import convex_parts
from ..geometry.contact import ContactSensor, shared_sensor
from ..geometry.footprint import HUSKY
from .base import Command, Proprioception, SimWorld, limit_command, wrap_angle
from ..types import Pose, as_pose

__all__ = ["BulletSimulator", "calibrate_drag", "quiet_stdout"]

log = logging.getLogger(__name__)

WHEEL_JOINTS = (2, 3, 4, 5)  # front left, front right, rear left, rear right
WHEEL_RADIUS_M = 0.17775
TRACK_M = 0.5708
_CAL_S = (0.05, 0.2, 0.35, 0.5, 0.65, 0.8, 0.9, 0.95)
_F_GUESS_N = 480.0  # N, about the friction-limited traction: the starting guess
_SPAWN_Z_M = 0.2
_SOLID_HEIGHT_M = 1.5
_V_FLOOR_MPS = 0.1
_PLANE_HALF_M = 100.0  # pybullet_data's plane.urdf: a 200 m x 200 m x 10 m box, top face at z = 0
_PLANE_THICKNESS_M = 10.0
_PLANE_FRICTION = 1.0  # its <lateral_friction>
_MESH_MAX_VERTICES = 30_000  # per triangle-mesh shape (PyBullet refuses about 131k)
_K_GAIN_MAX = 1.25  # the drag servo scales k within [1 / 1.25, 1.25]
_MESH_TILE_M = 50.0  # solids are grouped into one static mesh body per tile of this side


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Point file descriptors 1 and 2 at ``/dev/null`` for the block (PyBullet prints from C)."""
    for f in (sys.stdout, sys.stderr):
        try:
            f.flush()
        except Exception:  # a closed or odd stream must not break the simulator
            pass
    saved = []
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in (1, 2):
            try:
                saved.append((fd, os.dup(fd)))
                os.dup2(devnull, fd)
            except OSError:
                pass
        yield
    finally:
        _flush_c_stdio()  # C's buffered stdout must drain into /dev/null, not at exit
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


def _flush_c_stdio() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except Exception:  # no C library to flush (not POSIX): nothing buffered we can reach
        pass


with quiet_stdout():  # "pybullet build time: ..." is printed on import
    import pybullet as pb
    import pybullet_data


def _connect() -> int:
    with quiet_stdout():
        cid = int(pb.connect(pb.DIRECT))
    if cid < 0:
        raise RuntimeError("could not start a PyBullet physics server")
    return cid


def _ground_extent(bounds: tuple[float, float, float, float] | None, margin_m: float
                   ) -> tuple[float, float, float, float] | None:
    """The ground box ``(cx, cy, half_x, half_y)`` (m) for a map of ``bounds`` plus ``margin_m``,
    or None when pybullet_data's 200 m x 200 m ``plane.urdf`` centred on the origin covers it."""
    if bounds is None:
        return None
    xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    xmin, ymin, xmax, ymax = xmin - margin_m, ymin - margin_m, xmax + margin_m, ymax + margin_m
    if -_PLANE_HALF_M <= xmin and xmax <= _PLANE_HALF_M and -_PLANE_HALF_M <= ymin and ymax <= _PLANE_HALF_M:
        return None
    return 0.5 * (xmin + xmax), 0.5 * (ymin + ymax), 0.5 * (xmax - xmin), 0.5 * (ymax - ymin)


def _load_ground(cid: int, extent: tuple[float, float, float, float] | None) -> int:
    """Load the ground: ``plane.urdf`` (a 200 m x 200 m x 10 m box, top at z = 0, lateral friction
    1) when ``extent`` is None, else a static box of the same material, thickness and top face
    centred at ``(cx, cy)`` with half sides ``(half_x, half_y)`` (m); return its body id."""
    if extent is None:
        return int(pb.loadURDF("plane.urdf", physicsClientId=cid))
    cx, cy, hx, hy = extent
    shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[hx, hy, 0.5 * _PLANE_THICKNESS_M],
                                    physicsClientId=cid)
    body = pb.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=shape,
                              basePosition=[cx, cy, -0.5 * _PLANE_THICKNESS_M], physicsClientId=cid)
    pb.changeDynamics(body, -1, lateralFriction=_PLANE_FRICTION, physicsClientId=cid)
    return int(body)


def _covering_bounds(bounds: tuple[float, float, float, float], start: Pose
                     ) -> tuple[float, float, float, float]:
    """The scenario's bounds (m), grown to hold the start pose."""
    xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    return min(xmin, start.x), min(ymin, start.y), max(xmax, start.x), max(ymax, start.y)


def _prism_mesh(xy: np.ndarray, height_m: float) -> tuple[np.ndarray, np.ndarray]:
    """A closed prism over the convex polygon ``xy`` (m) from z = 0 to ``height_m``, as triangles.

    Returns
    -------
    vertices : (2n, 3) ndarray
        The bottom ring then the top ring (m).
    triangles : (4n - 4, 3) ndarray of int
        Vertex indices, counter-clockwise seen from outside.
    """
    xy = np.asarray(xy, dtype=float)
    x, y = xy[:, 0], xy[:, 1]
    if float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)) < 0:
        xy = xy[::-1]
    n = len(xy)
    verts = np.vstack([np.column_stack([xy, np.zeros(n)]), np.column_stack([xy, np.full(n, height_m)])])
    fan = np.arange(1, n - 1)
    top = np.column_stack([np.full(n - 2, n), n + fan, n + fan + 1])
    bottom = np.column_stack([np.zeros(n - 2, dtype=int), fan + 1, fan])
    i = np.arange(n)
    j = (i + 1) % n
    sides = np.vstack([np.column_stack([i, j, n + j]), np.column_stack([i, n + j, n + i])])
    return verts, np.vstack([top, bottom, sides]).astype(np.int64)


def _load_husky(cid: int, physics_hz: float, lateral_friction_scale: float, x: float = 0.0, y: float = 0.0,
                yaw: float = 0.0, ground: tuple[float, float, float, float] | None = None) -> int:
    """Reset the client's world to the ground (see :func:`_load_ground`) and a Husky at
    ``(x, y, yaw)``; return the Husky's id."""
    with quiet_stdout():
        pb.resetSimulation(physicsClientId=cid)
        pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=cid)
        pb.setGravity(0.0, 0.0, -9.81, physicsClientId=cid)
        pb.setTimeStep(1.0 / physics_hz, physicsClientId=cid)
        # overlapping pairs sorted: the same physics whether the solids are one mesh, tiles or one
        # body per part (unsorted, the mere overlap of the Husky's box with a far mesh's reordered
        # the solver and moved a grass measurement by 0.009 slowdown on `field`)
        pb.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=cid)
        _load_ground(cid, ground)
        h = pb.loadURDF("husky/husky.urdf", [x, y, _SPAWN_Z_M],
                        pb.getQuaternionFromEuler([0.0, 0.0, yaw]), physicsClientId=cid)
    if lateral_friction_scale != 1.0:
        for j in WHEEL_JOINTS:
            pb.changeDynamics(h, j, anisotropicFriction=[1.0, lateral_friction_scale, 1.0], physicsClientId=cid)
    return int(h)


def _mass(cid: int, h: int) -> float:
    return float(sum(pb.getDynamicsInfo(h, j, physicsClientId=cid)[0]
                     for j in range(-1, pb.getNumJoints(h, physicsClientId=cid))))


def _drive(cid: int, h: int, v: float, omega: float, torque: float, yaw_gain: float,
           assist: float = 0.0, assist_max: float = 0.0) -> None:
    wz = pb.getBaseVelocity(h, physicsClientId=cid)[1][2]
    if assist > 0.0:
        tz = max(-assist_max, min(assist_max, assist * (omega - wz)))
        pb.applyExternalTorque(h, -1, [0.0, 0.0, tz], pb.WORLD_FRAME, physicsClientId=cid)
    d = omega + yaw_gain * (omega - wz)
    vl, vr = v - 0.5 * d * TRACK_M, v + 0.5 * d * TRACK_M
    pb.setJointMotorControlArray(h, WHEEL_JOINTS, pb.VELOCITY_CONTROL,
                                 targetVelocities=[vl / WHEEL_RADIUS_M, vr / WHEEL_RADIUS_M,
                                                   vl / WHEEL_RADIUS_M, vr / WHEEL_RADIUS_M],
                                 forces=[torque] * 4, physicsClientId=cid)


def _zone_world(slowdown: float) -> SimWorld:
    """A world that is one large vegetation zone of ``slowdown`` around the origin."""
    from ..scenario import Obstacle, ObstacleType, Scenario

    t = ObstacleType("zone", 0.0, 1.0, slowdown)
    zone = Obstacle("zone", "zone", ((-50.0, -50.0), (50.0, -50.0), (50.0, 50.0), (-50.0, 50.0)))
    sc = Scenario("drag-calibration", (-50.0, -50.0, 50.0, 50.0), 1.0, Pose(0.0, 0.0), Pose(10.0, 0.0),
                  {"zone": t}, (zone,))
    return SimWorld(sc, np.array([slowdown]))


def _steady_ratio(sim: "BulletSimulator", slowdown: float, v_cmd: float = 1.0, t_settle_s: float = 1.0,
                  t_avg_s: float = 3.0, dt_s: float = 0.05) -> float:
    """Mean achieved / commanded speed driving straight in a zone, after ``t_settle_s``."""
    sim.reset(_zone_world(slowdown), Pose(0.0, 0.0, 0.0), seed=0)
    for _ in range(round(t_settle_s / dt_s)):
        sim.step(Command(v_cmd, 0.0), dt_s)
    n = round(t_avg_s / dt_s)
    return sum(sim.step(Command(v_cmd, 0.0), dt_s).achieved_mps for _ in range(n)) / (n * v_cmd)


@functools.lru_cache(maxsize=8)
def calibrate_drag(physics_hz: float = 240.0, wheel_torque_nm: float = 40.0, lateral_friction_scale: float = 1.0,
                   yaw_gain: float = 3.0, turn_assist: float = 300.0, max_turn_assist_nm: float = 250.0,
                   rounds: int = 1) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Calibrate the drag's effective traction ``F_eff(s)`` (N) for these physics settings.

    Returns
    -------
    (s_grid, f_eff) : tuple of tuples of float
        Slowdowns and the traction (N) at each: drag ``k = F_eff(s) / (v_cmd (1 - s))`` gives a
        steady straight-line speed ``(1 - s) v_cmd``. Cached per process and settings. See the
        module's notes for the procedure.
    """
    sim = BulletSimulator(odometry_noise_mps=0.0, physics_hz=physics_hz, wheel_torque_nm=wheel_torque_nm,
                          lateral_friction_scale=lateral_friction_scale, yaw_gain=yaw_gain,
                          turn_assist=turn_assist, max_turn_assist_nm=max_turn_assist_nm, drag_servo_s=0.0)
    try:
        grid = np.asarray(_CAL_S)
        f = np.full(len(grid), _F_GUESS_N)
        for _ in range(rounds):
            sim._cal = (grid, f.copy())
            ratios = np.array([_steady_ratio(sim, float(s)) for s in grid])
            f = f * ratios / (1.0 - grid)  # v = F_true / k with k = F / (1 - s): F_true = F v / (1 - s)
        log.debug("drag calibration: F_eff(s) = %s N",
                  ", ".join(f"{s:.2f}: {x:.1f}" for s, x in zip(grid, f)))
        return tuple(float(v) for v in grid), tuple(float(v) for v in f)
    finally:
        sim.close()


class BulletSimulator:
    """The Husky in PyBullet, DIRECT mode (see the module for the physics and the calibration).

    Parameters
    ----------
    odometry_noise_mps : float
        Standard deviation (m/s) of the Gaussian noise on ``achieved_mps``.
    physics_hz : float
        Physics rate (Hz).
    wheel_torque_nm : float
        Torque limit per wheel motor (N m).
    max_speed_mps, max_accel_mps2, max_omega_radps, max_alpha_radps2 : float
        Command limits (m/s, m/s^2, rad/s, rad/s^2), as the Husky's velocity smoother.
    contact_hz : float
        How often (Hz) the footprint's vegetation contacts are checked for the drag (120: every
        second substep at 240 Hz; chosen with ``benchmarks/bench_sensing.py --sims pybullet
        --pybullet-option contact_hz=...``, which measures the sensing error and the time).
    solid_inset_m : float
        How much smaller (m) the solid bodies are than their polygons.
    lateral_friction_scale : float
        Scale of the wheels' lateral friction (skid steering).
    yaw_gain : float
        Gyro feedback gain on the wheel speed difference.
    turn_assist : float
        Gain (N m per rad/s) of the yaw-rate servo torque on the base (0: off).
    max_turn_assist_nm : float
        Its limit (N m).
    solids : {"mesh", "convex"}
        How solid obstacles are built: ``"mesh"`` (default), all of them as static triangle
        meshes, one body per 50 m tile, which steps as fast as an empty world whatever their
        number; ``"convex"``, one static convex body per convex part of each solid (stepping
        grows about quadratically with their number; kept as the reference the mesh is tested
        against).
    ground_margin_m : float
        The ground reaches at least this far (m) beyond the scenario's bounds.
    drag_servo_s : float
        Time constant (s) of the drag servo: in vegetation, ``k`` is scaled by an integral
        correction of the forward speed towards ``(1 - s) v_cmd`` (see the module); 0 turns it
        off (the open-loop calibrated drag alone, as the calibration itself runs).

    Attributes
    ----------
    timings : dict of str to float
        After :meth:`reset`: ``load_s`` (ground and Husky) and ``solids_s`` (the solids' bodies),
        wall-clock seconds.
    """

    name = "pybullet"

    def __init__(self, odometry_noise_mps: float = 0.02, physics_hz: float = 240.0, wheel_torque_nm: float = 40.0,
                 max_speed_mps: float = 1.0, max_accel_mps2: float = 3.0, max_omega_radps: float = 2.0,
                 max_alpha_radps2: float = 6.0, contact_hz: float = 120.0, solid_inset_m: float = 0.025,
                 lateral_friction_scale: float = 1.0, yaw_gain: float = 3.0, turn_assist: float = 300.0,
                 max_turn_assist_nm: float = 250.0, solids: str = "mesh", ground_margin_m: float = 10.0,
                 drag_servo_s: float = 0.15) -> None:
        check_numbers([("odometry_noise_mps", odometry_noise_mps)])
        check_numbers((("physics_hz", physics_hz), ("wheel_torque_nm", wheel_torque_nm),
                       ("max_speed_mps", max_speed_mps), ("max_accel_mps2", max_accel_mps2),
                       ("max_omega_radps", max_omega_radps), ("max_alpha_radps2", max_alpha_radps2),
                       ("contact_hz", contact_hz), ("lateral_friction_scale", lateral_friction_scale)), strict=True)
        check_numbers((("solid_inset_m", solid_inset_m), ("yaw_gain", yaw_gain), ("turn_assist", turn_assist),
                       ("max_turn_assist_nm", max_turn_assist_nm), ("drag_servo_s", drag_servo_s)))
        check_options("simulator", self.name, PYBULLET_OPTIONS, dict(  # the ranges (a huge physics_hz would hang)
            odometry_noise_mps=odometry_noise_mps, physics_hz=physics_hz, wheel_torque_nm=wheel_torque_nm,
            max_speed_mps=max_speed_mps, max_accel_mps2=max_accel_mps2, max_omega_radps=max_omega_radps,
            max_alpha_radps2=max_alpha_radps2, contact_hz=contact_hz, solid_inset_m=solid_inset_m,
            lateral_friction_scale=lateral_friction_scale, yaw_gain=yaw_gain, turn_assist=turn_assist,
            max_turn_assist_nm=max_turn_assist_nm, solids=solids, ground_margin_m=ground_margin_m,
            drag_servo_s=drag_servo_s))
        self.odometry_noise_mps = float(odometry_noise_mps)
        self.physics_hz = float(physics_hz)
        self.wheel_torque_nm = float(wheel_torque_nm)
        self.max_speed_mps = float(max_speed_mps)
        self.max_accel_mps2 = float(max_accel_mps2)
        self.max_omega_radps = float(max_omega_radps)
        self.max_alpha_radps2 = float(max_alpha_radps2)
        self.contact_hz = float(contact_hz)
        self.solid_inset_m = float(solid_inset_m)
        self.lateral_friction_scale = float(lateral_friction_scale)
        self.yaw_gain = float(yaw_gain)
        self.turn_assist = float(turn_assist)
        self.max_turn_assist_nm = float(max_turn_assist_nm)
        self.solids = solids
        self.ground_margin_m = float(ground_margin_m)
        self.drag_servo_s = float(drag_servo_s)
        self.timings: dict[str, float] = {}
        self._solid_bodies = 0
        self._h = 1.0 / self.physics_hz
        self._contact_every = max(1, round(self.physics_hz / self.contact_hz))
        self._cid: int | None = None
        self._world: SimWorld | None = None
        self._sensor: ContactSensor | None = None
        self._sensor_key: object = None
        self._cal: tuple[np.ndarray, np.ndarray] | None = None
        self._closed = False

    # -- calibration -----------------------------------------------------------------------------
    def warm_up(self) -> float:
        """Calibrate the drag now (cached per process and settings) so that no mission pays it,
        e.g. before forking workers; returns the seconds taken."""
        t0 = time.perf_counter()
        self._calibration()
        return time.perf_counter() - t0

    def _calibration(self) -> tuple[np.ndarray, np.ndarray]:
        if self._cal is None:
            s, f = calibrate_drag(self.physics_hz, self.wheel_torque_nm, self.lateral_friction_scale, self.yaw_gain,
                                  self.turn_assist, self.max_turn_assist_nm)
            self._cal = (np.asarray(s), np.asarray(f))
        return self._cal

    def drag_coefficient(self, slowdown: float, v_cmd_mps: float) -> float:
        """The drag ``k`` (N s/m) applied for ``slowdown`` at forward command ``v_cmd_mps`` (m/s)."""
        if slowdown <= 0.0:
            return 0.0
        s_grid, f_grid = self._calibration()
        f = float(np.interp(min(slowdown, 0.999), s_grid, f_grid))
        k = f / (max(abs(v_cmd_mps), _V_FLOOR_MPS) * max(1.0 - slowdown, 1e-3))
        return min(k, self._k_max)

    # -- Simulator protocol ----------------------------------------------------------------------
    def reset(self, world: SimWorld, start: Pose, *, seed: int | None = None) -> Proprioception:
        """Build the world afresh (plane, Husky, solids) with the robot at rest at ``start``."""
        if self._closed:
            raise RuntimeError("simulator is closed")
        start = as_pose(start, "start")
        if self._cid is None:
            self._cid = _connect()
        cid = self._cid
        t0 = time.perf_counter()
        ground = _ground_extent(_covering_bounds(world.scenario.bounds, start), self.ground_margin_m)
        self._husky = _load_husky(cid, self.physics_hz, self.lateral_friction_scale, start.x, start.y, start.yaw,
                                  ground)
        self._k_max = 0.8 * _mass(cid, self._husky) / self._h
        key = id(world.scenario)
        if self._sensor is None or self._sensor_key != key:
            # shared by the simulators of this process (a bench worker's runs of one scenario)
            self._sensor = shared_sensor([o.vertices for o in world.scenario.obstacles], HUSKY)
            self._sensor_key = key
        self._world = world
        self._slow = np.asarray(world.true_slowdowns, dtype=float)
        self._veg = {i for i in range(len(self._slow)) if 0.0 < self._slow[i] < 1.0}
        if self._veg and self._cal is None:
            self._calibration()
        t1 = time.perf_counter()
        solids = [world.scenario.obstacles[int(i)].polygon for i in np.flatnonzero(self._slow >= 1.0)]
        if self.solids == "convex":
            for poly in solids:
                self._add_solid(poly)
            self._solid_bodies = len(solids)
        else:
            self._solid_bodies = self._add_solid_meshes(solids)
        t2 = time.perf_counter()
        self.timings = {"load_s": t1 - t0, "solids_s": t2 - t1}
        self._rng = np.random.default_rng(seed)
        # settle on the suspension, wheels held, before time 0
        for _ in range(int(0.5 * self.physics_hz)):
            _drive(cid, self._husky, 0.0, 0.0, self.wheel_torque_nm, 0.0)
            pb.stepSimulation(physicsClientId=cid)
        self._v = 0.0
        self._w = 0.0
        self._t = 0.0
        self._t_phys = 0.0
        self._k_gain = 1.0
        self._s_now = 0.0
        self._substep = 0
        self._over: dict[int, float] = {}
        self._update_contacts()
        return Proprioception(0.0, self.pose, 0.0, 0.0, 0.0, overlaps=self._over)

    def _inset(self, poly: Polygon) -> Polygon:
        inset = poly.buffer(-self.solid_inset_m) if self.solid_inset_m > 0 else poly
        if inset.is_empty or inset.geom_type != "Polygon":
            inset = poly
        return inset

    def _add_solid(self, poly: Polygon) -> None:
        """One static body per convex part of the (inset) solid ``poly`` (``solids="convex"``)."""
        for part in convex_parts(self._inset(poly)):
            verts = [(float(x), float(y), z) for x, y in part for z in (0.0, _SOLID_HEIGHT_M)]
            shape = pb.createCollisionShape(pb.GEOM_MESH, vertices=verts, physicsClientId=self._cid)
            pb.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=shape, physicsClientId=self._cid)

    def _add_solid_meshes(self, polys: list[Polygon]) -> int:
        """All solids as static triangle meshes, one body per ``_MESH_TILE_M`` tile (more when a
        tile holds over ``_MESH_MAX_VERTICES`` vertices); returns the number of bodies."""
        tiles: dict[tuple[int, int], list[np.ndarray]] = {}
        for poly in polys:
            inset = self._inset(poly)
            c = inset.centroid
            key = (math.floor(c.x / _MESH_TILE_M), math.floor(c.y / _MESH_TILE_M))
            tiles.setdefault(key, []).extend(convex_parts(inset))
        bodies = 0
        for key in sorted(tiles):
            parts = tiles[key]
            verts: list[np.ndarray] = []
            tris: list[np.ndarray] = []
            nv = 0
            for i, part in enumerate(parts):
                v, t = _prism_mesh(part, _SOLID_HEIGHT_M)
                if nv + len(v) > _MESH_MAX_VERTICES and verts:
                    self._add_mesh_body(np.vstack(verts), np.vstack(tris))
                    bodies += 1
                    verts, tris, nv = [], [], 0
                verts.append(v)
                tris.append(t + nv)
                nv += len(v)
            if verts:
                self._add_mesh_body(np.vstack(verts), np.vstack(tris))
                bodies += 1
        return bodies

    def _add_mesh_body(self, verts: np.ndarray, tris: np.ndarray) -> None:
        shape = pb.createCollisionShape(pb.GEOM_MESH, vertices=verts.tolist(), indices=tris.ravel().tolist(),
                                        physicsClientId=self._cid)
        if shape < 0:
            raise RuntimeError(f"PyBullet refused a triangle mesh of {len(verts)} vertices")
        pb.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=shape, physicsClientId=self._cid)

    def _update_contacts(self) -> None:
        assert self._sensor is not None
        self._over = self._sensor.overlaps(self.pose)
        self._over_substep = self._substep
        s_now = max((float(self._slow[i]) for i in self._over if i in self._veg), default=0.0)
        if s_now != self._s_now:
            self._k_gain = 1.0  # the servo starts afresh in each new slowdown
        self._s_now = s_now

    def step(self, command: Command, dt_s: float) -> Proprioception:
        """Apply ``command`` (m/s, rad/s) for ``dt_s`` s of simulated time; return the sensing."""
        if self._cid is None or self._world is None:
            raise RuntimeError("call reset() before step()" if not self._closed else "simulator is closed")
        v_tgt, w_tgt = limit_command(command, dt_s, self.max_speed_mps, self.max_omega_radps)
        v_cmd, w_cmd = float(command.v_mps), float(command.omega_radps)  # reported as commanded
        cid, h, hb = self._cid, self._husky, self._h
        self._t += dt_s
        n = 0
        while self._t_phys + 0.5 * hb <= self._t:
            dv, dw = self.max_accel_mps2 * hb, self.max_alpha_radps2 * hb
            self._v = min(max(v_tgt, self._v - dv), self._v + dv)
            self._w = min(max(w_tgt, self._w - dw), self._w + dw)
            _drive(cid, h, self._v, self._w, self.wheel_torque_nm, self.yaw_gain, self.turn_assist,
                   self.max_turn_assist_nm)
            self._drag(v_tgt)
            pb.stepSimulation(physicsClientId=cid)
            self._t_phys += hb
            self._substep += 1
            n += 1
            if self._substep % self._contact_every == 0:
                self._update_contacts()
        pose = self.pose
        (vx, vy, _), _w = pb.getBaseVelocity(h, physicsClientId=cid)
        achieved = vx * math.cos(pose.yaw) + vy * math.sin(pose.yaw)
        if self.odometry_noise_mps > 0:
            achieved += float(self._rng.normal(0.0, self.odometry_noise_mps))
        js = pb.getJointStates(h, WHEEL_JOINTS, physicsClientId=cid)
        wheel = WHEEL_RADIUS_M * sum(j[1] for j in js) / 4.0
        # the contact at the step's end pose: the drag's last check when it was made there (the
        # drag's own state is left alone otherwise)
        assert self._sensor is not None
        over = self._over if self._over_substep == self._substep else self._sensor.overlaps(pose)
        return Proprioception(self._t, pose, v_cmd, achieved, wheel, w_cmd, over)

    def _drag(self, v_tgt: float) -> None:
        """The vegetation's drag on the base for the coming substep, and the drag servo's gain
        (module notes); ``v_tgt`` is the step's (limited) forward command, m/s."""
        if self._s_now <= 0.0:
            self._k_gain = 1.0
            return
        cid, h, hb = self._cid, self._husky, self._h
        k = min(self.drag_coefficient(self._s_now, self._v) * self._k_gain, self._k_max)
        (vx, vy, _), _w = pb.getBaseVelocity(h, physicsClientId=cid)
        pos, q = pb.getBasePositionAndOrientation(h, physicsClientId=cid)
        pb.applyExternalForce(h, -1, [-k * vx, -k * vy, 0.0], pos, pb.WORLD_FRAME, physicsClientId=cid)
        if self.drag_servo_s > 0.0 and self._v >= _V_FLOOR_MPS and self._v == v_tgt:
            # traction lost to sideways sliding (turning, yaw wobble) slows the robot below
            # the target: scale k by (v_forward / v_target)^(h / tau), an integral servo,
            # only while the command is not ramping (no wind-up in accelerations)
            yaw = pb.getEulerFromQuaternion(q)[2]
            v_fwd = vx * math.cos(yaw) + vy * math.sin(yaw)
            v_goal = (1.0 - self._s_now) * self._v
            if v_fwd > 0.0 and v_goal > 0.0:
                g = self._k_gain * (v_fwd / v_goal) ** (hb / self.drag_servo_s)
                self._k_gain = min(max(g, 1.0 / _K_GAIN_MAX), _K_GAIN_MAX)

    def close(self) -> None:
        """Disconnect the physics server; the simulator may not be stepped again."""
        self._closed = True
        cid, self._cid = getattr(self, "_cid", None), None
        self._world = None
        if cid is not None:
            try:
                if pb is not None and pb.isConnected(physicsClientId=cid):
                    pb.disconnect(physicsClientId=cid)
            except Exception:  # interpreter shutdown
                pass

    def __del__(self) -> None:
        self.close()

    # -- extras ----------------------------------------------------------------------------------
    @property
    def pose(self) -> Pose:
        """The base's planar pose (m, rad)."""
        if self._cid is None:
            raise RuntimeError("no physics server (call reset(), or the simulator is closed)")
        (x, y, _), q = pb.getBasePositionAndOrientation(self._husky, physicsClientId=self._cid)
        return Pose(x, y, wrap_angle(pb.getEulerFromQuaternion(q)[2]))

    @property
    def contacts(self) -> dict[int, float]:
        """Obstacle index -> overlap area (m^2) of the footprint, as last checked."""
        return dict(self._over)
