"""The simulator contract, for vegplan's own simulators and for third-party ones.

Run it on a simulator the way Gymnasium's ``check_env`` is run on an environment::

    from vegplan.sim.testing import check_simulator
    check_simulator("my-simulator")                                        # a registered name, or
    check_simulator(lambda: MySimulator(option=1), capabilities=("seeded",))  # a zero-argument factory

or parametrise pytest over :data:`SIMULATOR_CHECKS` for one test per check (vegplan's tests run
them over every registered simulator). Each check builds its own small world (open ground, a
vegetation zone of true slowdown 0.5, a solid wall), makes fresh simulators, closes them, and
raises ``AssertionError`` with a message on a violation:

- the sensing at ``reset`` is at rest, at the start, at time 0; every step's is finite and well
  formed (a :class:`~vegplan.sim.base.Proprioception` of finite floats, a wrapped heading,
  overlaps of valid obstacle indices with positive areas, in increasing index order);
- time advances by exactly ``dt_s`` per step, and a command within the limits is reported as
  commanded;
- one seed gives one trajectory, on two simulators stepped in turn and after another mission on
  the same simulator (``reset`` really resets), whatever numpy's global generator holds; a
  ``seeded`` simulator's trajectories differ between two seeds (its noise comes from the seed);
- the robot never moves faster than the simulator's ``max_speed_mps`` or turns faster than its
  ``max_omega_radps`` (the Husky's 1 m/s and 2 rad/s when it has none), however large the command,
  and does move, backwards and forwards, and turn as commanded;
- a solid stops the robot; vegetation of true slowdown ``s`` slows it to about ``(1 - s)`` of the
  command (within 0.2 of the command);
- ``step`` before ``reset`` or after ``close`` raises ``RuntimeError``, a bad ``dt_s`` or a
  command that is not finite raises ``ValueError``, and ``close`` may be called twice.

Comparisons of trajectories are exact: determinism means the same floats.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Callable, Iterable, Sequence

import numpy as np
from shapely.geometry import box

from ..scenario import Obstacle, ObstacleType, Scenario
from ..types import Pose
from .base import Command, Proprioception, SimWorld, Simulator, wrap_angle

__all__ = ["check_simulator", "simulator_factory", "SIMULATOR_CHECKS", "CONTRACT_SEED", "assert_well_formed",
           "contract_world", "open_world"]

Factory = Callable[[], Any]

CONTRACT_SEED = 20021
"""Seed given to the simulators in the determinism checks."""

HUSKY_MAX_SPEED_MPS = 1.0
"""Speed limit (m/s) a simulator without ``max_speed_mps`` is held to: the Husky's."""
HUSKY_MAX_OMEGA_RADPS = 2.0
"""Turn-rate limit (rad/s) a simulator without ``max_omega_radps`` is held to: the Husky's."""

_DT_S = 0.05
_SPEED_TOL = 0.05  # relative: a physics simulator may overshoot its wheel-speed target a little
_ZONE = (3.0, 9.0)  # x extent (m) of the vegetation zone of the contract world
_ZONE_SLOWDOWN = 0.5
_WALL_X = 16.0  # near face (m) of the contract world's solid wall

_TYPES = {
    "grass": ObstacleType("grass", 20.0, 15.0, _ZONE_SLOWDOWN, 0.0),
    "tree": ObstacleType("tree", 250.0, 6.0, 1.0, 0.0),
}


def _world(obstacles: Sequence[tuple[str, Any]], slowdowns: Sequence[float],
           bounds: tuple[float, float, float, float]) -> SimWorld:
    obs = tuple(Obstacle(f"o{i}", t, tuple((float(x), float(y)) for x, y in list(p.exterior.coords)[:-1]))
                for i, (t, p) in enumerate(obstacles))
    sc = Scenario("simulator-contract", bounds, 0.1, Pose(0.0, 0.0, 0.0), Pose(bounds[2] - 2.0, 0.0, 0.0),
                  _TYPES, obs)
    return SimWorld(sc, np.asarray(slowdowns, dtype=float))


def contract_world() -> SimWorld:
    """The contract's world: from the start at the origin facing +x, a vegetation zone (obstacle
    0, true slowdown 0.5) from x = 3 to 9 m, a patch (1, slowdown 0.2) from x = 8.5 to 10.5 m
    that overlaps its end, and a solid wall (2) from x = 16 to 16.5 m, all 6 m wide."""
    return _world([("grass", box(_ZONE[0], -3.0, _ZONE[1], 3.0)), ("grass", box(_ZONE[1] - 0.5, -3.0, _ZONE[1] + 1.5, 3.0)),
                   ("tree", box(_WALL_X, -3.0, _WALL_X + 0.5, 3.0))],
                  [_ZONE_SLOWDOWN, 0.2, 1.0], (-6.0, -8.0, 24.0, 8.0))


def open_world() -> SimWorld:
    """Open ground (one small grass patch far from the start, so that the world has an obstacle)."""
    return _world([("grass", box(18.0, 18.0, 19.0, 19.0))], [0.2], (-20.0, -20.0, 20.0, 20.0))


def _caps(make: Factory) -> frozenset[str]:
    return frozenset(getattr(make, "capabilities", ()))


def _limits(sim: Any) -> tuple[float, float]:
    return (float(getattr(sim, "max_speed_mps", HUSKY_MAX_SPEED_MPS)),
            float(getattr(sim, "max_omega_radps", HUSKY_MAX_OMEGA_RADPS)))


def _finite(name: str, v: Any) -> None:
    assert isinstance(v, (float, int)) and not isinstance(v, bool), \
        f"Proprioception.{name} must be a float, got {type(v).__name__}"
    assert math.isfinite(v), f"Proprioception.{name} must be finite, got {v!r}"


def assert_well_formed(obs: Any, n_obstacles: int) -> None:
    """Everything every :class:`~vegplan.sim.base.Proprioception` must satisfy in a world of
    ``n_obstacles`` obstacles."""
    assert isinstance(obs, Proprioception), f"reset() and step() must return a Proprioception, got {type(obs).__name__}"
    assert isinstance(obs.pose, Pose), f"Proprioception.pose must be a Pose, got {type(obs.pose).__name__}"
    for name in ("t_s", "commanded_mps", "achieved_mps", "wheel_mps", "commanded_radps"):
        _finite(name, getattr(obs, name))
    for name in ("x", "y", "yaw"):
        _finite(f"pose.{name}", getattr(obs.pose, name))
    assert -math.pi - 1e-9 <= obs.pose.yaw <= math.pi + 1e-9, f"the heading {obs.pose.yaw!r} is not wrapped"
    if obs.overlaps is None:
        return
    assert isinstance(obs.overlaps, Mapping), f"Proprioception.overlaps must be a mapping or None, got {obs.overlaps!r}"
    keys = list(obs.overlaps)
    assert all(isinstance(i, (int, np.integer)) and 0 <= i < n_obstacles for i in keys), \
        f"overlaps must be keyed by obstacle indices in [0, {n_obstacles}), got {keys}"
    assert keys == sorted(keys), f"overlaps must be in increasing index order, got {keys}"
    areas = list(obs.overlaps.values())
    assert all(isinstance(a, (float, int)) and math.isfinite(a) and a > 0 for a in areas), \
        f"overlap areas must be finite and positive (m^2), got {areas}"


class _Opened:
    """Simulators made for one check, closed when it ends (pass or fail)."""

    def __init__(self, make: Factory) -> None:
        self._make = make
        self._sims: list[Any] = []

    def __enter__(self) -> _Opened:
        return self

    def new(self) -> Any:
        sim = self._make()
        self._sims.append(sim)
        return sim

    def __exit__(self, *_exc: object) -> None:
        for sim in self._sims:
            sim.close()


def _drive(sim: Any, commands: Iterable[Command], n_obstacles: int, dt_s: float = _DT_S) -> list[Proprioception]:
    out = []
    for c in commands:
        obs = sim.step(c, dt_s)
        assert_well_formed(obs, n_obstacles)
        out.append(obs)
    return out


def _route() -> list[Command]:
    """Commands (at ``_DT_S``) that speed up, weave and cross the contract world's zone."""
    return ([Command(0.8, 0.0)] * 30 + [Command(0.6, 0.5)] * 10 + [Command(0.6, -0.5)] * 10
            + [Command(1.0, 0.0)] * 50 + [Command(0.3, 0.2)] * 10)


def _trajectory(sim: Any, world: SimWorld, seed: int, commands: Sequence[Command]) -> list[Proprioception]:
    first = sim.reset(world, world.scenario.start, seed=seed)
    return [first] + _drive(sim, commands, len(world.scenario.obstacles))


def _first_difference(a: Sequence[Proprioception], b: Sequence[Proprioception]) -> str | None:
    if len(a) != len(b):
        return f"{len(a)} observations against {len(b)}"
    for k, (x, y) in enumerate(zip(a, b)):
        if x != y:
            return f"observation {k} (t = {x.t_s:.3f} s): {x} against {y}"
    return None


# -- the checks ------------------------------------------------------------------------------

def check_reset_at_rest(make: Factory) -> None:
    """``reset`` gives the sensing at rest at the start (within 5 cm and 0.05 rad), at time 0,
    well formed; the simulator has a ``name`` and meets the :class:`~vegplan.sim.base.Simulator`
    protocol."""
    world = contract_world()
    with _Opened(make) as sims:
        sim = sims.new()
        assert isinstance(sim, Simulator), f"{type(sim).__name__} lacks reset, step, close or name"
        assert isinstance(sim.name, str) and sim.name, f"a simulator's name must be a string, got {sim.name!r}"
        for start in (Pose(0.0, 0.0, 0.0), Pose(1.0, -0.5, 2.5), Pose(-2.0, 1.0, 7.0)):
            obs = sim.reset(world, start, seed=CONTRACT_SEED)
            assert_well_formed(obs, len(world.scenario.obstacles))
            assert obs.t_s == 0.0, f"reset() must restart time at 0, got t_s = {obs.t_s!r}"
            assert obs.commanded_mps == 0.0 and obs.commanded_radps == 0.0, "reset() must report no command"
            assert abs(obs.achieved_mps) <= 1e-6 and abs(obs.wheel_mps) <= 1e-6, \
                f"reset() must leave the robot at rest, got achieved {obs.achieved_mps!r}, wheels {obs.wheel_mps!r}"
            d = math.hypot(obs.pose.x - start.x, obs.pose.y - start.y)
            dyaw = abs(wrap_angle(obs.pose.yaw - start.yaw))
            assert d <= 0.05 and dyaw <= 0.05, f"reset() at {start} put the robot at {obs.pose}"


def check_time_advances_by_dt(make: Factory) -> None:
    """Each step's ``t_s`` is the previous one plus ``dt_s`` (steps of 0.01 to 0.2 s), and a
    command within the limits is reported as commanded."""
    world = contract_world()
    with _Opened(make) as sims:
        sim = sims.new()
        t = sim.reset(world, world.scenario.start, seed=CONTRACT_SEED).t_s
        v_max, w_max = _limits(sim)
        for k, dt in enumerate((0.05, 0.1, 0.02, 0.05, 0.2, 0.01, 0.05, 0.03) * 4):
            cmd = Command(0.5 * v_max * (1 if k % 5 else -1), 0.25 * w_max * (-1) ** k)
            obs = sim.step(cmd, dt)
            assert_well_formed(obs, len(world.scenario.obstacles))
            assert math.isclose(obs.t_s, t + dt, rel_tol=1e-12, abs_tol=1e-12), \
                f"step {k}: t_s went from {t!r} to {obs.t_s!r} in a step of {dt} s"
            assert obs.commanded_mps == cmd.v_mps and obs.commanded_radps == cmd.omega_radps, \
                f"step {k}: commanded {cmd}, reported {obs.commanded_mps!r} m/s, {obs.commanded_radps!r} rad/s"
            t = obs.t_s
        again = sim.reset(world, world.scenario.start, seed=CONTRACT_SEED)
        assert again.t_s == 0.0, f"a second reset() must restart time at 0, got {again.t_s!r}"
        assert math.isclose(sim.step(Command(0.2, 0.0), 0.05).t_s, 0.05), "time after a second reset() is off"


def check_same_seed_same_trajectory(make: Factory) -> None:
    """Two simulators stepped in turn, reset with one seed and given the same commands, sense the
    same, whatever numpy's global generator holds; and so does one simulator after it drove
    another mission (another world, start and seed): ``reset`` really resets."""
    world, other = contract_world(), open_world()
    commands = _route()
    saved = np.random.get_state()
    try:
        with _Opened(make) as sims:
            a, b = sims.new(), sims.new()
            np.random.seed(1)
            ta = [a.reset(world, world.scenario.start, seed=CONTRACT_SEED)]
            np.random.seed(2)
            tb = [b.reset(world, world.scenario.start, seed=CONTRACT_SEED)]
            n = len(world.scenario.obstacles)
            for c in commands:  # in turn: state shared between instances shows
                ta += _drive(a, [c], n)
                np.random.seed(len(ta))
                tb += _drive(b, [c], n)
            diff = _first_difference(ta, tb)
            assert diff is None, f"one seed, one world, the same commands, two trajectories: {diff}"
            a.reset(other, Pose(3.0, -2.0, 1.0), seed=CONTRACT_SEED + 1)
            _drive(a, [Command(1.0, 0.7)] * 40, len(other.scenario.obstacles))
            again = _trajectory(a, world, CONTRACT_SEED, commands)
            diff = _first_difference(ta, again)
            assert diff is None, f"reset() did not reset: the same mission after another differs: {diff}"
    finally:
        np.random.set_state(saved)


def check_seed_matters(make: Factory) -> None:
    """A ``seeded`` simulator (its sensing is noisy) gives two trajectories for two seeds: its
    noise comes from the seed, not from a fixed or a global generator (others pass)."""
    if "seeded" not in _caps(make):
        return
    world = contract_world()
    commands = _route()[:40]
    with _Opened(make) as sims:
        sim = sims.new()
        first = _trajectory(sim, world, CONTRACT_SEED, commands)
        second = _trajectory(sim, world, CONTRACT_SEED + 1, commands)
    assert _first_difference(first, second) is not None, \
        "a seeded simulator gave the same trajectory for two seeds (it ignores its seed)"


def _max_rates(obs: Sequence[Proprioception]) -> tuple[float, float, float]:
    """Largest speed (m/s) and turn rate (rad/s) between consecutive poses, and largest wheel speed."""
    v = w = wheel = 0.0
    for p, q in zip(obs, obs[1:]):
        dt = q.t_s - p.t_s
        v = max(v, math.hypot(q.pose.x - p.pose.x, q.pose.y - p.pose.y) / dt)
        w = max(w, abs(wrap_angle(q.pose.yaw - p.pose.yaw)) / dt)
        wheel = max(wheel, abs(q.wheel_mps))
    return v, w, wheel


def check_limits(make: Factory) -> None:
    """However large the command (ten times the limits, forwards, backwards, turning), the robot
    moves no faster than ``max_speed_mps`` and turns no faster than ``max_omega_radps`` (5 %
    allowed), its wheels included."""
    world = open_world()
    n = len(world.scenario.obstacles)
    with _Opened(make) as sims:
        sim = sims.new()
        v_max, w_max = _limits(sim)
        for cmd in (Command(10 * v_max, 0.0), Command(-10 * v_max, 0.0), Command(0.0, 10 * w_max),
                    Command(0.0, -10 * w_max), Command(10 * v_max, 10 * w_max)):
            obs = [sim.reset(world, world.scenario.start, seed=CONTRACT_SEED)]
            obs += _drive(sim, [cmd] * 60, n)
            v, w, wheel = _max_rates(obs)
            assert v <= v_max * (1 + _SPEED_TOL), f"commanded {cmd}: moved at {v:.3f} m/s, limit {v_max} m/s"
            assert wheel <= v_max * (1 + _SPEED_TOL), f"commanded {cmd}: wheels at {wheel:.3f} m/s, limit {v_max}"
            assert w <= w_max * (1 + _SPEED_TOL), f"commanded {cmd}: turned at {w:.3f} rad/s, limit {w_max} rad/s"


def check_moves_as_commanded(make: Factory) -> None:
    """On open ground the robot drives forwards and backwards along its heading and turns
    counter-clockwise for a positive turn rate: at least half of what the command asks over 3 s."""
    world = open_world()
    n = len(world.scenario.obstacles)
    with _Opened(make) as sims:
        sim = sims.new()
        v_max, w_max = _limits(sim)
        for v, w in ((0.5 * v_max, 0.0), (-0.5 * v_max, 0.0), (0.0, 0.5 * w_max)):
            start = sim.reset(world, world.scenario.start, seed=CONTRACT_SEED).pose
            obs = _drive(sim, [Command(v, w)] * 60, n)
            along = (obs[-1].pose.x - start.x) * math.cos(start.yaw) + (obs[-1].pose.y - start.y) * math.sin(start.yaw)
            turned = sum(wrap_angle(q.pose.yaw - p.pose.yaw) for p, q in zip(obs, obs[1:]))
            asked_m, asked_rad = v * 2.9, w * 2.9
            moved = along / asked_m if v else 1.0  # the fraction of the asked distance, signs included
            assert moved >= 0.5, f"commanded {v} m/s for 3 s: moved {along:.2f} m along the heading"
            if w > 0:
                assert turned >= 0.5 * asked_rad, f"commanded {w} rad/s for 3 s: turned {turned:.2f} rad"


def check_a_solid_stops_the_robot(make: Factory) -> None:
    """Driven from the vegetation at a solid wall, the robot reaches it and stops there: its
    centre never passes the wall's near face, and over the last second it moves less than 0.1 m/s."""
    world = contract_world()
    n = len(world.scenario.obstacles)
    with _Opened(make) as sims:
        sim = sims.new()
        v_max, _ = _limits(sim)
        sim.reset(world, Pose(_ZONE[1] - 1.0, 0.0, 0.0), seed=CONTRACT_SEED)
        obs = _drive(sim, [Command(v_max, 0.0)] * int(16.0 / _DT_S), n)
        furthest = max(o.pose.x for o in obs)
        assert furthest < _WALL_X, f"the robot's centre passed the solid wall at x = {_WALL_X} m (x = {furthest:.2f})"
        assert furthest >= _WALL_X - 1.2, f"the robot never reached the wall at x = {_WALL_X} m (x = {furthest:.2f})"
        last = obs[-int(1.0 / _DT_S)]
        speed = math.hypot(obs[-1].pose.x - last.pose.x, obs[-1].pose.y - last.pose.y) / (obs[-1].t_s - last.t_s)
        assert speed < 0.1, f"against a solid wall the robot still moves at {speed:.2f} m/s"


def check_vegetation_slows(make: Factory) -> None:
    """Inside a zone of true slowdown 0.5, driven straight at half the speed limit, the robot
    moves at ``(1 - 0.5)`` of the command, within 0.2 of the command; its sensed overlaps, when it
    senses any, name the zone."""
    world = contract_world()
    n = len(world.scenario.obstacles)
    with _Opened(make) as sims:
        sim = sims.new()
        v_max, _ = _limits(sim)
        v = 0.5 * v_max
        sim.reset(world, Pose(_ZONE[0] + 1.0, 0.0, 0.0), seed=CONTRACT_SEED)
        obs = _drive(sim, [Command(v, 0.0)] * int(4.0 / _DT_S), n)
        a, b = obs[len(obs) // 2], obs[-1]  # the second half: past the acceleration
        speed = (b.pose.x - a.pose.x) / (b.t_s - a.t_s)
        want = (1.0 - _ZONE_SLOWDOWN) * v
        assert abs(speed - want) <= 0.2 * v, \
            f"in a zone of slowdown {_ZONE_SLOWDOWN} at {v} m/s commanded the robot moved at {speed:.3f} m/s"
        sensed = [o.overlaps for o in obs if o.overlaps is not None]
        assert all(0 in o for o in sensed), "inside the zone the sensed overlaps do not name it"


def check_bad_calls(make: Factory) -> None:
    """``step`` before ``reset`` raises ``RuntimeError``; a ``dt_s`` that is not finite and
    positive, or a command that is not finite, raises ``ValueError``."""
    world = contract_world()
    with _Opened(make) as sims:
        sim = sims.new()
        try:
            sim.step(Command(0.5, 0.0), _DT_S)
        except RuntimeError:
            pass
        else:
            raise AssertionError("step() before reset() must raise RuntimeError")
        sim.reset(world, world.scenario.start, seed=CONTRACT_SEED)
        for cmd, dt in ((Command(0.5, 0.0), 0.0), (Command(0.5, 0.0), -0.05), (Command(0.5, 0.0), math.nan),
                        (Command(0.5, 0.0), math.inf), (Command(math.nan, 0.0), _DT_S),
                        (Command(0.5, math.inf), _DT_S)):
            try:
                sim.step(cmd, dt)
            except ValueError:
                continue
            raise AssertionError(f"step({cmd}, {dt}) must raise ValueError")


def check_close_twice(make: Factory) -> None:
    """``close`` may be called twice, also on a simulator never reset; after it, ``step`` and
    ``reset`` raise ``RuntimeError``."""
    world = contract_world()
    never = make()
    sim = make()
    sim.reset(world, world.scenario.start, seed=CONTRACT_SEED)
    sim.step(Command(0.5, 0.0), _DT_S)
    for s, what in ((never, "a simulator never reset"), (sim, "a simulator")):
        s.close()
        try:
            s.close()
        except Exception as e:  # noqa: BLE001  (any exception breaks the contract)
            raise AssertionError(f"a second close() of {what} raised {type(e).__name__}: {e}") from e
    calls: tuple[tuple[str, Callable[[], object]], ...] = (
        ("step", lambda: sim.step(Command(0.5, 0.0), _DT_S)),
        ("reset", lambda: sim.reset(world, world.scenario.start, seed=CONTRACT_SEED)))
    for what, call in calls:
        try:
            call()
        except RuntimeError:
            continue
        raise AssertionError(f"{what}() after close() must raise RuntimeError")


SIMULATOR_CHECKS: dict[str, Callable[[Factory], None]] = {
    "reset_at_rest": check_reset_at_rest,
    "time_advances_by_dt": check_time_advances_by_dt,
    "same_seed_same_trajectory": check_same_seed_same_trajectory,
    "seed_matters": check_seed_matters,
    "limits": check_limits,
    "moves_as_commanded": check_moves_as_commanded,
    "a_solid_stops_the_robot": check_a_solid_stops_the_robot,
    "vegetation_slows": check_vegetation_slows,
    "bad_calls": check_bad_calls,
    "close_twice": check_close_twice,
}
"""Every simulator contract check by name; each takes a zero-argument simulator factory."""


def simulator_factory(simulator: str | Factory, capabilities: Iterable[str] | None = None,
                      **options: Any) -> Factory:
    """A zero-argument factory for a registered simulator name (with ``options``) or a callable.

    A registered simulator's capabilities come from its specification; for a callable, pass its
    ``capabilities`` (``("seeded",)`` when its sensing is noisy and drawn from the seed), or they
    are read from its ``capabilities`` attribute (a factory this function made has one).
    """
    if isinstance(simulator, str):
        from ..registry import NamedFactory

        f = NamedFactory("simulator", simulator, options)
        if capabilities is not None:
            f.capabilities = tuple(capabilities)
        return f
    if options:
        raise TypeError("options are only accepted with a registered simulator name")

    def make() -> Any:
        return simulator()

    if capabilities is None:  # a factory made here already says
        capabilities = getattr(simulator, "capabilities", ())
    make.capabilities = tuple(capabilities)  # type: ignore[attr-defined]
    return make


def check_simulator(simulator: str | Factory, capabilities: Iterable[str] | None = None, **options: Any) -> None:
    """Run every check of :data:`SIMULATOR_CHECKS` on a simulator; raises ``AssertionError``
    naming the failed check."""
    make = simulator_factory(simulator, capabilities, **options)
    for name, check in SIMULATOR_CHECKS.items():
        try:
            check(make)
        except AssertionError as e:
            raise AssertionError(f"simulator contract check {name!r} failed: {e}") from e
