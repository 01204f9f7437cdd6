import gc
import math
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from shapely.geometry import Polygon

from vegplan import GridCostField, InstanceCosts, PlannerOptionError, costmap_for, load_scenario, make_planner
from vegplan.costs import LETHAL
from vegplan.geometry import HUSKY
from vegplan.plugins.astar.planner import AStarPlanner
from vegplan.plugins.ompl_rrtstar import planner as ompl_planner
from vegplan.plugins.ompl_rrtstar._worker import Zygote, fork_available
from vegplan.plugins.ompl_rrtstar.planner import WorkerDied
from vegplan.plugins.ompl_rrtstar.kernels import path_integral, segment_integral


def test_kernel_equals_the_field_line_integral():
    rng = np.random.default_rng(0)
    c = rng.uniform(0, 250, (30, 30))
    c[rng.random(c.shape) < 0.1] = LETHAL
    f = GridCostField(c, 0.5, (-2.0, 1.0))
    m = np.ascontiguousarray(f.multipliers)
    checked = 0
    for i in range(6000):
        if i % 3 == 0:  # anywhere, including outside the grid
            p, q = rng.uniform(-3, 14, 2) + (0, 3), rng.uniform(-3, 14, 2) + (0, 3)
        else:  # between cell centres and along grid lines and through corners
            a = rng.integers(0, 30, 2)
            b = a + rng.integers(-3, 4, 2)
            p, q = np.array(f.cell_center(*a)), np.array(f.cell_center(*b))
            if i % 3 == 2:
                p, q = p + 0.25, q + 0.25
        want = f.segment_cost(p, q)
        got = segment_integral(m, 0.5, -2.0, 1.0, p[0], p[1], q[0], q[1])
        assert (want == got == math.inf) or math.isclose(want, got, rel_tol=1e-12, abs_tol=1e-12), (p, q, want, got)
        checked += math.isfinite(want)
    assert checked > 1000
    path = np.array([f.cell_center(0, 0), f.cell_center(0, 3), f.cell_center(2, 5)])
    assert path_integral(m, 0.5, -2.0, 1.0, path) == pytest.approx(f.path_cost(path), rel=1e-12)


def scenario_field(name="field", seed=0):
    s = load_scenario(name)
    state = InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), np.random.default_rng(seed))
    return s, costmap_for(s, state).field


def test_seed_and_iterations_reproduce_the_path():
    s, f = scenario_field()
    a = make_planner("ompl_rrtstar", iterations=400, seed=7, time_limit=30).plan(f, s.start, s.goal)
    b = make_planner("ompl_rrtstar", iterations=400, seed=7, time_limit=30).plan(f, s.start, s.goal)
    c = make_planner("ompl_rrtstar", iterations=400, seed=8, time_limit=30).plan(f, s.start, s.goal)
    assert a.ok and np.array_equal(a.path, b.path) and a.cost == b.cost
    assert not np.array_equal(a.path, c.path)


def test_se2_footprint_never_overlaps_lethal_polygons():
    s, f = scenario_field("field", seed=1)
    r = make_planner("ompl_rrtstar", iterations=1500, seed=2, time_limit=60).plan(f, s.start, s.goal)
    assert r.ok and math.isfinite(f.path_cost(r.path))
    lethal = [Polygon(p) for p in f.lethal_polygons()]
    assert lethal  # trees and rocks
    poses = r.extras["poses"]
    for (x0, y0, a0), (x1, y1, a1) in zip(poses[:-1], poses[1:]):
        da = math.remainder(a1 - a0, 2 * math.pi)
        for t in np.linspace(0, 1, 25):
            box = Polygon(HUSKY.corners(x0 + t * (x1 - x0), y0 + t * (y1 - y0), a0 + t * da))
            assert all(box.intersection(p).area < 1e-9 for p in lethal)


def test_start_footprint_overlapping_a_lethal_polygon_is_invalid():
    tree = [(5.0, 5.0), (5.4, 5.0), (5.4, 5.4), (5.0, 5.4)]
    f = GridCostField(np.zeros((20, 20)), 0.5, polygons=[tree], polygon_costs=[LETHAL])
    planner = make_planner("ompl_rrtstar", iterations=50, seed=1)
    # the cell at (5.75, 5.2) is free on this raster, but a Husky there touches the tree
    assert planner.plan(f, (5.75, 5.2, 0.0), (9.0, 9.0)).status.value == "invalid_start"
    assert planner.plan(f, (1.0, 1.0), (5.75, 5.2, 0.0)).status.value == "invalid_goal"
    r2 = make_planner("ompl_rrtstar", iterations=50, seed=1, space="r2").plan(f, (5.75, 5.2), (9.0, 9.0))
    assert r2.ok  # a point robot only sees the raster


@pytest.mark.parametrize("algorithm", ["RRTstar", "InformedRRTstar", "SORRTstar", "BITstar"])
def test_algorithms_within_reach_of_the_grid_optimum(algorithm):
    rng = np.random.default_rng(4)
    f = GridCostField(np.kron(rng.uniform(0, 200, (8, 8)), np.ones((5, 5))), 0.5)  # patches of 2.5 m
    start, goal = f.cell_center(1, 1), f.cell_center(38, 38)
    opt = AStarPlanner().plan(f, start, goal).cost
    r = make_planner("ompl_rrtstar", algorithm=algorithm, time_limit=3.0, iterations=3000, seed=3,
                     space="r2").plan(f, start, goal)
    assert r.ok and r.extras["algorithm"] == algorithm
    assert r.cost < 1.3 * opt, (r.cost, opt)


def test_progress_is_anytime_and_simplify_never_costs_more():
    s, f = scenario_field()
    kw = dict(iterations=600, seed=5, time_limit=60)
    plain = make_planner("ompl_rrtstar", **kw).plan(f, s.start, s.goal)
    simp = make_planner("ompl_rrtstar", simplify=True, **kw).plan(f, s.start, s.goal)
    prog = plain.extras["progress"]
    assert prog and all(b[2] < a[2] for a, b in zip(prog[:-1], prog[1:]))
    assert plain.extras["first_solution_s"] == prog[0][0]
    assert simp.cost <= plain.cost + 1e-9
    assert isinstance(simp.extras["simplified"], bool)
    assert plain.extras["motion_cost_calls"] > 0


def test_timeout_and_no_path():
    c = np.zeros((20, 20))
    c[8:13, 8:13] = LETHAL
    c[9:12, 9:12] = 0.0
    f = GridCostField(c, 0.5)
    t = make_planner("ompl_rrtstar", time_limit=0.3, space="r2").plan(f, (0.5, 0.5), (5.25, 5.25))
    assert t.status.value == "timeout" and len(t.path) == 0
    n = make_planner("ompl_rrtstar", iterations=200, seed=1, space="r2").plan(f, (0.5, 0.5), (5.25, 5.25))
    assert n.status.value == "no_path"


@pytest.mark.parametrize("opts, match", [
    ({"time_limit": 0}, "time_limit"), ({"iterations": 0}, "iterations"), ({"range": -1.0}, "range"),
    ({"goal_bias": 2.0}, "goal_bias"), ({"seed": -3}, "seed"), ({"space": "se3"}, "space"),
    ({"algorithm": "PRM"}, "algorithm"), ({"colour": 1}, "accepted options"),
])
def test_options_validated(opts, match):
    with pytest.raises(PlannerOptionError, match=match):
        make_planner("ompl_rrtstar", **opts)


# -- the worker processes: one zygote per planner, a fresh child per solve ----------------------

def _alive(pid):
    """True if ``pid`` runs (a zombie, waiting for its parent to reap it, counts as gone)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (FileNotFoundError, ProcessLookupError):
        return False


def _gone(pid, within_s=15.0):
    deadline = time.monotonic() + within_s
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    return not _alive(pid)


def _children(pid):
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as fh:
            return [int(p) for p in fh.read().split()]
    except FileNotFoundError:
        return []


needs_proc = pytest.mark.skipif(not os.path.exists(f"/proc/{os.getpid()}/stat"), reason="needs Linux /proc")


def test_replans_on_one_planner_match_fresh_processes(monkeypatch):
    """A mission's replans: the same planner and field, costs and polygon costs changing between
    calls. Each replan equals what a fresh planner in a fresh process (the spawned fallback, which
    shares no worker state) gives on a copy of the field; the FCL world is built once per set of
    lethal polygons; one zygote serves them all."""
    s, f = scenario_field("field", seed=1)
    kw = dict(iterations=300, seed=7, time_limit=60)
    planner = make_planner("ompl_rrtstar", **kw)
    first = planner.plan(f, s.start, s.goal)
    pid = planner.worker_pid
    again = planner.plan(f, s.start, s.goal)
    assert first.ok and np.array_equal(first.path, again.path) and first.cost == again.cost
    assert (first.extras["collision_world"], again.extras["collision_world"]) == ("built", "cached")

    # a non-lethal polygon re-priced and cells on the path re-priced: same world, new costs
    costs = np.array(f.polygon_costs)
    k = int(np.flatnonzero(costs < 200)[0])
    costs[k] = 150.0
    f.set_polygon_costs(costs)
    r, c = f.world_to_cell(*first.path[len(first.path) // 2])
    f.set_costs([r, r + 1], [c, c], 200.0)
    replan = planner.plan(f, s.start, s.goal)
    assert replan.extras["collision_world"] == "cached" and planner.worker_pid == pid
    assert (first.extras["multipliers_copied"], again.extras["multipliers_copied"],
            replan.extras["multipliers_copied"]) == ("full", "none", "cells")
    assert replan.cost == pytest.approx(f.path_cost(replan.path), rel=1e-12)

    # a polygon turned lethal (a measured trunk): the world changes, the footprint keeps clear
    on_path = [i for i, p in enumerate(f.polygons) if costs[i] < LETHAL
               and Polygon(p).distance(Polygon(HUSKY.corners(*first.extras["poses"][len(first.path) // 2]))) < 2.0]
    costs[on_path[:1] or [k]] = LETHAL
    f.set_polygon_costs(costs)
    blocked = planner.plan(f, s.start, s.goal)
    assert blocked.extras["collision_world"] == "built" and blocked.ok
    lethal = [Polygon(p) for p in f.lethal_polygons()]
    for x, y, a in blocked.extras["poses"]:
        assert all(Polygon(HUSKY.corners(x, y, a)).intersection(p).area < 1e-9 for p in lethal)

    fresh = make_planner("ompl_rrtstar", **kw)
    fresh_blocked = fresh.plan(f.copy(), s.start, s.goal)
    assert np.array_equal(blocked.path, fresh_blocked.path)
    monkeypatch.setattr(ompl_planner, "fork_available", lambda: False)  # a spawned process per solve
    spawned = make_planner("ompl_rrtstar", **kw).plan(f.copy(), s.start, s.goal)
    assert np.array_equal(blocked.path, spawned.path) and spawned.cost == blocked.cost
    assert spawned.extras.get("collision_world") is None  # no zygote there


@needs_proc
def test_worker_ends_with_its_planner():
    f = GridCostField(np.zeros((20, 20)), 0.5)
    planner = make_planner("ompl_rrtstar", iterations=500, seed=1, space="r2")
    assert planner.plan(f, (0.5, 0.5), (9.5, 9.5)).ok
    pid = planner.worker_pid
    assert pid is not None and _alive(pid)
    kids = _children(pid)  # the next solve's child, forked ahead
    assert kids
    planner.close()
    assert planner.worker_pid is None and _gone(pid) and all(_gone(k) for k in kids)
    assert planner.plan(f, (0.5, 0.5), (9.5, 9.5)).ok  # a new one on demand
    pid = planner.worker_pid
    kids = _children(pid)
    del planner
    gc.collect()
    assert _gone(pid) and all(_gone(k) for k in kids)


_SCRIPT = """
import os, signal, sys, threading, time
import numpy as np
from vegplan import GridCostField, make_planner
f = GridCostField(np.zeros((40, 40)), 0.5)
p = make_planner("ompl_rrtstar", iterations=500, seed=1, space="r2", time_limit=60)
assert p.plan(f, (0.5, 0.5), (19.5, 19.5)).ok
q = make_planner("ompl_rrtstar", iterations=500, seed=2, space="r2", time_limit=60)
assert q.plan(f, (0.5, 0.5), (19.5, 19.5)).ok  # a second zygote, forked after the first
zygote = p.worker_pid
def children(pid):
    return open(f"/proc/{pid}/task/{pid}/children").read().split()
print(q.worker_pid, *children(q.worker_pid), flush=True)  # a zygote and its ready child
if sys.argv[1] == "exit":
    print(zygote, *children(zygote), flush=True)
    sys.exit(0)
def kill_when_solving():
    time.sleep(0.5)  # well inside the minute of solving
    print(zygote, *children(zygote), flush=True)
    os.kill(os.getpid(), getattr(signal, sys.argv[1]))
threading.Thread(target=kill_when_solving, daemon=True).start()
p.time_limit = 60.0
p.iterations = None
p.plan(f, (0.5, 0.5), (19.5, 19.5))  # a minute of solving, cut short by the kill
"""


@needs_proc
@pytest.mark.parametrize("how", ["exit", "SIGKILL", "SIGTERM"])
def test_no_worker_outlives_the_process(how):
    """Whether the planner's process exits normally or is killed in the middle of a solve, the
    zygote and the solve child end too (issue 10: a SIGTERM to the CLI left the worker running)."""
    out = subprocess.run([sys.executable, "-c", _SCRIPT, how], capture_output=True, text=True, timeout=120)
    pids = [int(p) for p in out.stdout.split()]
    assert len(pids) >= 4 and "Error" not in out.stderr, (out.stdout, out.stderr)
    assert all(_gone(p) for p in pids), [p for p in pids if _alive(p)]


@needs_proc
def test_a_dead_worker_is_a_clear_error_not_a_hang():
    f = GridCostField(np.zeros((40, 40)), 0.5)
    planner = make_planner("ompl_rrtstar", iterations=500, seed=1, space="r2")
    assert planner.plan(f, (0.5, 0.5), (19.5, 19.5)).ok
    zygote = planner.worker_pid
    planner.iterations, planner.time_limit = None, 30.0

    def kill(target):
        # the zygote forks each solve's child ahead of time: during a solve it has one child
        time.sleep(0.5)  # well inside the 30 s solve
        for pid in [c for c in _children(zygote) if _alive(c)] if target == "child" else [zygote]:
            os.kill(pid, signal.SIGKILL)

    for target in ("child", "zygote"):
        t = threading.Thread(target=kill, args=(target,))
        t.start()
        with pytest.raises(WorkerDied, match="died"):
            planner.plan(f, (0.5, 0.5), (19.5, 19.5))
        t.join()
        assert _gone(zygote)  # never reused after a failure
        planner.iterations = 500
        assert planner.plan(f, (0.5, 0.5), (19.5, 19.5)).ok  # the next plan starts a new zygote
        zygote = planner.worker_pid
        planner.iterations = None


# -- issue 10: results are what they claim ------------------------------------------------------

@pytest.mark.parametrize("turns", [1, -1, 3])
def test_yaw_outside_pi_is_wrapped(turns):
    """A heading and the same heading plus whole turns are one pose: same status, same path."""
    s, f = scenario_field()
    planner = make_planner("ompl_rrtstar", iterations=300, seed=3, time_limit=60)
    gx, gy = s.goal.xy
    ref = planner.plan(f, (*s.start.xy, 2.8), (gx, gy, -2.9))
    shifted = planner.plan(f, (*s.start.xy, 2.8 + turns * 2 * math.pi), (gx, gy, -2.9 - turns * 2 * math.pi))
    assert ref.ok and shifted.status is ref.status and np.array_equal(ref.path, shifted.path)
    assert shifted.extras["poses"][0, 2] == pytest.approx(2.8, abs=1e-9)
    assert abs(math.remainder(shifted.extras["poses"][-1, 2] + 2.9, 2 * math.pi)) <= f.resolution / 2 + 1e-9


@pytest.mark.parametrize("bad", [0.0, -1.0, math.inf, math.nan, True, "1"])
def test_goal_tolerance_must_be_a_positive_finite_number(bad):
    with pytest.raises(PlannerOptionError, match="goal_tolerance"):
        make_planner("ompl_rrtstar", goal_tolerance=bad)


def test_goal_tolerance_is_bounded_by_the_field():
    f = GridCostField(np.zeros((20, 20)), 0.5)  # 10 m x 10 m: diagonal 14.14 m
    planner = make_planner("ompl_rrtstar", iterations=100, seed=1, goal_tolerance=1e9)
    for error in (PlannerOptionError, ValueError):
        with pytest.raises(error, match="goal_tolerance .* diagonal"):
            planner.plan(f, (1.0, 1.0), (9.0, 9.0))
    assert make_planner("ompl_rrtstar", goal_tolerance=14.0, iterations=10, seed=1).plan(
        f, (1.0, 1.0), (9.0, 9.0)).ok


@pytest.mark.parametrize("tol", [0.3, 2.0, 6.0])
def test_exact_paths_end_within_goal_tolerance(tol):
    s, f = scenario_field()
    goal = (*s.goal.xy, 0.5)
    for seed in (1, 2):
        r = make_planner("ompl_rrtstar", iterations=300, seed=seed, goal_tolerance=tol,
                         time_limit=60).plan(f, s.start, goal)
        if r.ok:
            x, y, a = r.extras["poses"][-1]
            assert math.hypot(x - goal[0], y - goal[1]) + abs(math.remainder(a - goal[2], 2 * math.pi)) <= tol + 1e-9
            assert np.array_equal(r.path[-1], (x, y))


def test_a_path_short_of_the_goal_is_never_exact(monkeypatch, caplog):
    """Whatever the solver says, the planner checks the end itself (issue 10: a path ending
    0.4 m from the start was 'exact')."""
    f = GridCostField(np.zeros((20, 20)), 0.5)
    planner = make_planner("ompl_rrtstar", iterations=50, seed=1, goal_tolerance=1.0)
    short = {"path": [(1.0, 1.0), (1.4, 1.0)], "poses": [(1.0, 1.0, 0.0), (1.4, 1.0, 0.0)],
             "iterations": 50, "stopped_by": "iterations", "ompl_status": "exact"}
    monkeypatch.setattr(planner, "_solve_in_zygote", lambda *a, **k: dict(short))
    with caplog.at_level("WARNING"):
        r = planner.plan(f, (1.0, 1.0), (9.0, 9.0))
    assert r.status.value == "no_path" and len(r.path) == 0 and "beyond goal_tolerance" in caplog.text
    short["path"] = [(1.0, 1.0), (8.5, 9.0)]
    short["poses"] = [(1.0, 1.0, 0.0), (8.5, 9.0, 0.0)]
    assert planner.plan(f, (1.0, 1.0), (9.0, 9.0)).ok  # 0.5 m off, within 1 m


@pytest.mark.skipif(not fork_available(), reason="the zygote needs os.fork")
def test_shared_multipliers_follow_every_change():
    """What the worker reads equals the field's multipliers after any sequence of changes:
    obstacles re-priced (or made lethal) through the costmap, cell edits on a plain field (few:
    copied cell by cell; many: the whole grid), and switches between the two fields."""
    s = load_scenario("field")
    rng = np.random.default_rng(3)
    cm = costmap_for(s, InstanceCosts.draw(s.prior_beliefs(), s.obstacle_types(), rng))
    plain = GridCostField(rng.uniform(0, 254, (30, 40)), 0.5)
    z = Zygote(cm.field.multipliers.nbytes)
    try:
        seen = []
        for step in range(60):
            if (step // 10) % 2 == 0:  # the costmap's field changes only through the costmap
                f = cm.field
                costs = cm.obstacle_costs
                for k in rng.integers(len(costs), size=rng.integers(1, 4)):
                    costs[k] = rng.choice([rng.uniform(0, 250), LETHAL])
                cm.update(costs)
            else:
                f = plain
                share = 0.002 if rng.random() < 0.7 else 0.3
                r, c = np.nonzero(rng.random(f.shape) < share)
                f.set_costs(r, c, rng.uniform(0, 254, r.size))
            seen.append(z.sync_multipliers(f))
            assert np.array_equal(z.shared_multipliers(f.shape), f.multipliers), (step, seen[-1])
            assert z.sync_multipliers(f) == "none"
        assert {"cells", "full"} <= set(seen)
    finally:
        z.close()


def test_iterations_alone_stop_the_solve():
    """Issue 10: with ``iterations`` and no ``time_limit`` no default time limit cuts the solve
    short (which made ``seed`` + ``iterations`` depend on the machine's load)."""
    assert make_planner("ompl_rrtstar").effective_time_limit == 1.0
    assert make_planner("ompl_rrtstar", iterations=10).effective_time_limit == math.inf
    assert make_planner("ompl_rrtstar", iterations=10, time_limit=2.5).effective_time_limit == 2.5
    s, f = scenario_field()
    runs = [make_planner("ompl_rrtstar", iterations=250, seed=4).plan(f, s.start, s.goal) for _ in range(2)]
    assert all(r.extras["stopped_by"] == "iterations" and r.extras["iterations"] == 250 for r in runs)
    assert runs[0].ok and np.array_equal(runs[0].path, runs[1].path)
    with pytest.raises(PlannerOptionError, match="time_limit"):
        make_planner("ompl_rrtstar", time_limit=math.inf)


@pytest.mark.parametrize("kw, needle", [({"time_limit": 1e300}, "time_limit"), ({"simplify": "maybe"}, "simplify"),
                                        ({"seed": -1}, "seed"), ({"seed": 2**64}, "seed")])
def test_constructor_options_follow_the_common_rules(kw, needle):
    """Built directly, not only through make_planner, the planner refuses what every planner refuses."""
    from vegplan.plugins.ompl_rrtstar.planner import OMPLRRTStarPlanner

    with pytest.raises(ValueError, match=needle):
        OMPLRRTStarPlanner(**kw)
    assert OMPLRRTStarPlanner(simplify="no").simplify is False
