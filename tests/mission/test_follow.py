"""PurePursuit on an ideal unicycle integrated here (independent of the simulators)."""

import math

import numpy as np
import pytest

from vegplan.mission.follow import PurePursuit
from vegplan.types import Pose


def drive(f, pose, dt=0.05, t_max=60.0):
    """Integrate an ideal unicycle under ``f``; return the poses and commands."""
    poses, cmds = [pose], []
    for _ in range(int(t_max / dt)):
        if f.done:
            break
        c = f.command(pose)
        cmds.append(c)
        yaw = pose.yaw + c.omega_radps * dt
        mid = pose.yaw + 0.5 * c.omega_radps * dt
        pose = Pose(pose.x + c.v_mps * dt * math.cos(mid), pose.y + c.v_mps * dt * math.sin(mid), yaw)
        poses.append(pose)
    return poses, cmds


def test_reaches_the_end_of_a_straight_path_at_cruise_speed_then_stops():
    f = PurePursuit()
    f.set_path(np.array([[0.0, 0.0], [10.0, 0.0]]))
    poses, cmds = drive(f, Pose(0.0, 0.0, 0.0))
    assert f.done
    assert math.hypot(poses[-1].x - 10.0, poses[-1].y) <= f.goal_tolerance_m
    assert cmds[5].v_mps == pytest.approx(1.0)
    assert max(c.v_mps for c in cmds) == pytest.approx(1.0)
    # the stop: constant deceleration towards the end, v = sqrt(2 a d)
    assert cmds[-1].v_mps < 0.5
    assert f.command(poses[-1]) == type(cmds[0])(0.0, 0.0)
    # time: about 10 m at 1 m/s plus the braking (~1 s more than 10 s)
    assert 10.0 < 0.05 * len(cmds) < 12.5


def test_follows_an_l_path_and_slows_in_the_sharp_turn():
    path = np.array([[0.0, 0.0], [6.0, 0.0], [6.0, 6.0]])
    f = PurePursuit()
    f.set_path(path)
    poses, cmds = drive(f, Pose(0.0, 0.0, 0.0))
    assert f.done
    assert math.hypot(poses[-1].x - 6.0, poses[-1].y - 6.0) <= f.goal_tolerance_m
    near_corner = [c.v_mps for p, c in zip(poses, cmds) if math.hypot(p.x - 6.0, p.y) < 1.0]
    straight = [c.v_mps for p, c in zip(poses, cmds) if 1.0 < p.x < 4.0 and abs(p.y) < 0.05]
    assert min(straight) == pytest.approx(1.0)
    assert min(near_corner) < 0.75
    # never far off the path (the corner is cut by at most about the lookahead)
    from shapely.geometry import LineString, Point
    line = LineString(path)
    assert max(line.distance(Point(p.x, p.y)) for p in poses) < 0.5 * f.lookahead_m
    # turn-rate bound respected
    assert max(abs(c.omega_radps) for c in cmds) <= f.max_omega_radps + 1e-12


def test_turns_in_place_when_the_path_is_behind():
    f = PurePursuit()
    f.set_path(np.array([[0.0, 0.0], [-5.0, 0.0]]))
    c = f.command(Pose(0.0, 0.0, 0.0))
    assert c.v_mps == 0.0 and abs(c.omega_radps) == pytest.approx(f.max_omega_radps)
    poses, cmds = drive(f, Pose(0.0, 0.0, 0.0))
    assert f.done and poses[-1].x == pytest.approx(-5.0, abs=f.goal_tolerance_m)
    # it turned (v = 0) until facing within turn_in_place_rad, and never moved away from the path
    k = next(i for i, c in enumerate(cmds) if c.v_mps > 0)
    assert k > 5 and all(c.v_mps == 0.0 for c in cmds[:k])
    assert max(p.x for p in poses) < 1e-9


def test_progress_does_not_jump_on_a_self_approaching_path():
    # a hairpin: out along y = 0, back along y = 1.0 (closer than the lookahead's search)
    path = np.array([[0.0, 0.0], [8.0, 0.0], [8.0, 1.0], [0.0, 1.0]])
    f = PurePursuit()
    f.set_path(path)
    poses, cmds = drive(f, Pose(0.0, 0.0, 0.0))
    assert f.done
    assert math.hypot(poses[-1].x, poses[-1].y - 1.0) <= f.goal_tolerance_m
    assert max(p.x for p in poses) > 7.5  # it went round the hairpin, not across it
    # progress is monotone
    f.set_path(path)
    prog = []
    for p in poses[:-1]:
        f.command(p)
        prog.append(f.progress_m)
    assert np.all(np.diff(prog) >= 0)


def test_new_path_restarts_at_the_closest_point():
    f = PurePursuit()
    f.set_path(np.array([[0.0, 0.0], [10.0, 0.0]]))
    f.command(Pose(5.0, 0.2, 0.0))
    assert f.progress_m == pytest.approx(5.0)
    f.set_path(np.array([[4.0, 0.0], [4.0, 10.0]]))
    f.command(Pose(4.1, 3.0, math.pi / 2))
    assert f.progress_m == pytest.approx(3.0)


def test_no_path_and_bad_paths():
    f = PurePursuit()
    assert f.done and f.command(Pose(0, 0, 0)).v_mps == 0.0
    for bad in (np.zeros((0, 2)), np.zeros((3, 3)), np.array([[0.0, np.nan]])):
        with pytest.raises(ValueError):
            f.set_path(bad)
    with pytest.raises(ValueError):
        PurePursuit(speed_mps=0.0)
    # a single point is a valid path: drive to it
    f.set_path(np.array([[2.0, 0.0]]))
    poses, _ = drive(f, Pose(0.0, 0.0, 0.0))
    assert f.done and poses[-1].x == pytest.approx(2.0, abs=f.goal_tolerance_m)


# -- the plain-float follower against the vectorised form it replaced ---------------------------

def _np_point_at(pts, cum, s):
    if s >= cum[-1]:
        return pts[-1]
    if s <= 0.0:
        return pts[0]
    i = int(np.searchsorted(cum, s, side="right")) - 1
    t = (s - cum[i]) / (cum[i + 1] - cum[i])
    return pts[i] + t * (pts[i + 1] - pts[i])


def _np_project(pts, cum, x, y, s_lo, s_hi):
    if len(pts) == 1:
        return 0.0
    i0 = max(int(np.searchsorted(cum, s_lo, side="right")) - 1, 0)
    i1 = min(int(np.searchsorted(cum, s_hi, side="left")), len(pts) - 1)
    a, b = pts[i0:i1], pts[i0 + 1:i1 + 1]
    if len(a) == 0:
        return min(max(s_lo, 0.0), float(cum[-1]))
    d = b - a
    c0, c1 = cum[i0:i1], cum[i0 + 1:i1 + 1]
    seg = c1 - c0
    t = np.clip(((x - a[:, 0]) * d[:, 0] + (y - a[:, 1]) * d[:, 1]) / (seg * seg), 0.0, 1.0)
    s = np.clip(c0 + t * seg, np.maximum(s_lo, c0), np.minimum(s_hi, c1))
    q = a + ((s - c0) / seg)[:, None] * d
    k = int(np.argmin((q[:, 0] - x) ** 2 + (q[:, 1] - y) ** 2))
    return float(s[k])


def test_projection_and_lookahead_are_bit_for_bit_the_vectorised_ones():
    rng = np.random.default_rng(11)
    for trial in range(60):
        n = int(rng.integers(1, 40))
        # grid-like paths (as the planners give) and random ones, with repeated points
        steps = rng.choice([-0.1, 0.0, 0.1], size=(n, 2)) if trial % 2 else rng.normal(0, 1.0, (n, 2))
        path = np.cumsum(steps, axis=0)
        f = PurePursuit()
        f.set_path(path)
        pts, cum = f._pts, f._cum
        for _ in range(40):
            x, y = rng.normal(path.mean(axis=0), 1.5)
            s_lo = float(rng.uniform(-0.5, cum[-1] + 0.5))
            s_hi = s_lo + float(rng.uniform(0.0, 3.0))
            assert f._project(x, y, s_lo, s_hi) == _np_project(pts, cum, x, y, s_lo, s_hi)
            s = float(rng.uniform(-0.5, cum[-1] + 0.5))
            assert tuple(f._point_at(s)) == tuple(float(v) for v in _np_point_at(pts, cum, s))
