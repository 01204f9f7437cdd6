"""The planner contract suite, for vegplan's own planners and for third-party ones.

(This module was ``vegplan.testing``, which re-exports it.)

Run it on your planner the way Gymnasium's ``check_env`` is run on an environment::

    from vegplan.plugins.testing import check_planner
    check_planner("my-planner")                      # a registered name, or
    check_planner(lambda: MyPlanner(option=1))       # a zero-argument factory

or parametrise pytest over :data:`CONTRACT_CHECKS` for one test per check. Each check builds its
own small seeded field, calls the planner and raises ``AssertionError`` with a message on a
violation. Checks that need optimality (exact costs) apply only to planners with the ``optimal``
capability; ``grid`` planners must report ``no_path`` (rather than ``timeout``) when there is none.
A ``seeded`` planner gets :data:`CONTRACT_SEED` unless a seed is given, and must then give the same
path twice: an anytime planner limited by time alone cannot, so pass it an iteration limit too
(``check_planner("ompl_rrtstar", iterations=300)``).
"""

from __future__ import annotations

import math
from typing import Any, Callable, Iterable

import numpy as np

from ..costs import LETHAL, GridCostField
from ..types import PlanResult, PlanStatus
from .planner import polyline_length

__all__ = ["check_planner", "planner_factory", "CONTRACT_CHECKS", "CONTRACT_SEED", "random_field",
           "assert_valid_result", "grid_graph", "reference_costs"]

Factory = Callable[[], Any]

CONTRACT_SEED = 20021
"""Seed given to planners with the ``seeded`` capability when the caller passes none."""


def random_field(seed: int, shape: tuple[int, int] = (24, 32), lethal_fraction: float = 0.15,
                 resolution: float = 0.5, origin: tuple[float, float] = (-3.0, 2.0),
                 max_cost: float = 220.0) -> GridCostField:
    """A seeded random field: uniform costs in ``[0, max_cost]`` with lethal cells sprinkled in,
    the corners kept passable. Also useful to plugin authors for their own tests."""
    rng = np.random.default_rng(seed)
    c = rng.uniform(0.0, max_cost, shape)
    c[rng.random(shape) < lethal_fraction] = LETHAL
    for r, k in ((0, 0), (-1, -1), (0, -1), (-1, 0)):
        c[r, k] = 0.0
    return GridCostField(c, resolution, origin)


def grid_graph(field: GridCostField) -> Any:
    """The field's 8-connected cell graph as a ``scipy.sparse`` CSR matrix, built with numpy
    straight from the cost model's formula (needs scipy, from the ``test`` extra).

    An oracle for grid planners that shares no code with them: edge ``a -> b`` weighs
    ``step * res * (m(a) + m(b)) / 2``; lethal ends and diagonals past a lethal side cell are
    left out.
    """
    from scipy.sparse import coo_matrix

    costs = field.costs
    nr, nc = costs.shape
    with np.errstate(divide="ignore"):
        m = np.where(costs >= LETHAL, np.inf, LETHAL / (LETHAL - np.minimum(costs, LETHAL)))
    idx = np.arange(nr * nc).reshape(nr, nc)
    rows, cols, w = [], [], []
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if dr == dc == 0:
                continue
            r0, r1, c0, c1 = max(0, -dr), nr - max(0, dr), max(0, -dc), nc - max(0, dc)
            a, b = m[r0:r1, c0:c1], m[r0 + dr:r1 + dr, c0 + dc:c1 + dc]
            ok = np.isfinite(a) & np.isfinite(b)
            step = 1.0
            if dr and dc:
                ok &= np.isfinite(m[r0:r1, c0 + dc:c1 + dc]) & np.isfinite(m[r0 + dr:r1 + dr, c0:c1])
                step = math.sqrt(2.0)
            rows.append(idx[r0:r1, c0:c1][ok])
            cols.append(idx[r0 + dr:r1 + dr, c0 + dc:c1 + dc][ok])
            w.append((step * field.resolution * (a + b) / 2.0)[ok])
    return coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(nr * nc, nr * nc)).tocsr()


def reference_costs(field: GridCostField, source: tuple[int, int]) -> np.ndarray:
    """Optimal cost from cell ``source`` to every cell, ``(rows, cols)``, by scipy's C Dijkstra
    over :func:`grid_graph` (``inf`` where unreachable). Moves are symmetric, so this is also
    the cost-to-go to ``source``."""
    from scipy.sparse.csgraph import dijkstra

    nc = field.shape[1]
    costs: np.ndarray = dijkstra(grid_graph(field), indices=source[0] * nc + source[1]).reshape(field.shape)
    return costs


def _corner_points(f: GridCostField) -> tuple[tuple[float, float], tuple[float, float]]:
    r, c = f.shape
    return f.cell_center(0, 0), f.cell_center(r - 1, c - 1)


def assert_valid_result(f: GridCostField, res: PlanResult, start: Any, goal: Any) -> None:
    """Everything every successful result must satisfy on field ``f``."""
    assert isinstance(res, PlanResult), f"plan() must return a PlanResult, got {type(res).__name__}"
    assert res.status is PlanStatus.EXACT, f"expected status 'exact', got {res.status.value!r}"
    path = res.path
    assert path.ndim == 2 and path.shape[1] == 2 and len(path) >= 1, f"path must be (N, 2), got {path.shape}"
    tol = f.resolution * math.sqrt(2) / 2 + 1e-9
    assert math.dist(path[0], start[:2]) <= tol, f"path starts at {path[0]}, not at the start {start}"
    assert math.dist(path[-1], goal[:2]) <= tol, f"path ends at {path[-1]}, not at the goal {goal}"
    true_cost = f.path_cost(path)
    assert math.isfinite(true_cost), "the path crosses a lethal cell, cuts a lethal corner or leaves the grid"
    assert math.isclose(res.cost, true_cost, rel_tol=1e-9, abs_tol=1e-9), \
        f"reported cost {res.cost!r} differs from the field's cost of the returned path {true_cost!r}"
    assert math.isclose(res.length, polyline_length(path), rel_tol=1e-9, abs_tol=1e-9), \
        f"reported length {res.length!r} differs from the path's length {polyline_length(path)!r}"
    assert res.expansions >= 0 and res.time_s >= 0.0, "expansions and time_s must be non-negative"


def _caps(make: Factory) -> frozenset[str]:
    return frozenset(getattr(make, "capabilities", ()))


def check_open_ground(make: Factory) -> None:
    """A straight line on open ground: cost equals the Euclidean distance (m)."""
    f = GridCostField(np.zeros((10, 30)), 0.5, (1.0, -2.0))
    start, goal = f.cell_center(4, 2), f.cell_center(4, 26)
    res = make().plan(f, start, goal)
    assert_valid_result(f, res, start, goal)
    d = math.dist(start, goal)
    if "optimal" in _caps(make):
        assert math.isclose(res.cost, d, rel_tol=1e-9), f"open-ground cost {res.cost} != distance {d}"
    else:
        assert d - 1e-9 <= res.cost <= 1.25 * d, f"open-ground cost {res.cost} not within [d, 1.25 d], d = {d}"


def check_enclosed_goal(make: Factory) -> None:
    """A goal walled in by lethal cells gives ``no_path`` (``timeout`` allowed for non-grid planners)."""
    c = np.zeros((20, 20))
    c[8:13, 8:13] = LETHAL
    c[9:12, 9:12] = 0.0
    f = GridCostField(c, 0.5)
    res = make().plan(f, f.cell_center(1, 1), f.cell_center(10, 10))
    allowed = {PlanStatus.NO_PATH} if "grid" in _caps(make) else {PlanStatus.NO_PATH, PlanStatus.TIMEOUT}
    assert res.status in allowed, f"enclosed goal: expected {sorted(s.value for s in allowed)}, got {res.status.value!r}"
    assert len(res.path) == 0 and res.cost == math.inf, "a failed plan must have an empty path and infinite cost"


def check_start_is_goal(make: Factory) -> None:
    """Start equal to goal: ``exact``, cost 0, length 0."""
    f = random_field(3)
    p = f.cell_center(0, 0)
    res = make().plan(f, p, p)
    assert_valid_result(f, res, p, p)
    assert res.cost == 0.0 and res.length == 0.0, f"start == goal must cost 0, got {res.cost}"


def check_invalid_endpoints(make: Factory) -> None:
    """Lethal or out-of-bounds start/goal give ``invalid_start`` / ``invalid_goal``."""
    c = np.zeros((12, 12))
    c[5, 5] = LETHAL
    f = GridCostField(c, 1.0)
    free, lethal, outside = (1.5, 1.5), (5.5, 5.5), (-3.0, 4.0)
    cases = [(lethal, free, PlanStatus.INVALID_START), (outside, free, PlanStatus.INVALID_START),
             (free, lethal, PlanStatus.INVALID_GOAL), (free, (4.0, 40.0), PlanStatus.INVALID_GOAL)]
    for s, g, want in cases:
        res = make().plan(f, s, g)
        assert res.status is want, f"start {s}, goal {g}: expected {want.value!r}, got {res.status.value!r}"
        assert len(res.path) == 0


def check_cost_matches_field(make: Factory) -> None:
    """On random fields, the reported cost equals the field's cost of the returned path, and the
    path never crosses a lethal cell."""
    for seed in range(4):
        f = random_field(100 + seed)
        start, goal = _corner_points(f)
        res = make().plan(f, start, goal)
        if res.status is PlanStatus.EXACT:
            assert_valid_result(f, res, start, goal)
        else:
            assert res.status in (PlanStatus.NO_PATH, PlanStatus.TIMEOUT), f"seed {seed}: {res.status.value!r}"


def check_deterministic(make: Factory) -> None:
    """Two planners made the same way give the same path on the same field."""
    f = random_field(7)
    start, goal = _corner_points(f)
    a, b = make().plan(f, start, goal), make().plan(f, start, goal)
    assert a.status is b.status, f"status differs between runs: {a.status.value} vs {b.status.value}"
    assert np.array_equal(a.path, b.path), "the same planner options and field gave different paths"
    assert a.cost == b.cost or (math.isnan(a.cost) and math.isnan(b.cost))


def check_replan_after_change(make: Factory) -> None:
    """Calling ``plan`` again after the field changed plans on the new costs (and, for optimal
    planners, finds the same cost as a fresh planner)."""
    f = random_field(11, lethal_fraction=0.05)
    start, goal = _corner_points(f)
    planner = make()
    first = planner.plan(f, start, goal)
    assert first.status is PlanStatus.EXACT, f"expected a path, got {first.status.value!r}"
    rng = np.random.default_rng(5)
    for _ in range(3):
        # block the middle of the current path and re-price a patch of cells
        mid = first.path[len(first.path) // 2]
        r, c = f.world_to_cell(*mid)
        rr, cc = np.meshgrid(np.arange(max(r - 1, 1), min(r + 2, f.shape[0] - 1)),
                             np.arange(max(c - 1, 1), min(c + 2, f.shape[1] - 1)), indexing="ij")
        f.set_costs(rr.ravel(), cc.ravel(), LETHAL)
        pr, pc = rng.integers(0, f.shape[0], 30), rng.integers(0, f.shape[1], 30)
        keep = ~(((pr == 0) & (pc == 0)) | ((pr == f.shape[0] - 1) & (pc == f.shape[1] - 1)))
        f.set_costs(pr[keep], pc[keep], rng.uniform(0, 200, int(keep.sum())))
        again = planner.plan(f, start, goal)
        if again.status is PlanStatus.EXACT:
            assert_valid_result(f, again, start, goal)
        fresh = make().plan(f, start, goal)
        if "optimal" in _caps(make):
            assert again.status is fresh.status, f"replan {again.status.value} vs fresh {fresh.status.value}"
            if fresh.ok:
                assert math.isclose(again.cost, fresh.cost, rel_tol=1e-9), \
                    f"replanned cost {again.cost} differs from a fresh plan's {fresh.cost}"
        if again.ok:
            first = again


CONTRACT_CHECKS: dict[str, Callable[[Factory], None]] = {
    "open_ground": check_open_ground,
    "enclosed_goal": check_enclosed_goal,
    "start_is_goal": check_start_is_goal,
    "invalid_endpoints": check_invalid_endpoints,
    "cost_matches_field": check_cost_matches_field,
    "deterministic": check_deterministic,
    "replan_after_change": check_replan_after_change,
}
"""Every contract check by name; each takes a zero-argument planner factory."""


def planner_factory(planner: str | Factory, capabilities: Iterable[str] | None = None, **options: Any) -> Factory:
    """A zero-argument factory for a registered planner name (with ``options``) or a callable.

    For a callable, pass its ``capabilities`` (e.g. ``("grid", "optimal")``) to enable the
    checks that need them.
    """
    if isinstance(planner, str):
        from ..registry import NamedFactory, get_registry

        if "seeded" in get_registry().planner(planner).spec.capabilities and "seed" not in options:
            options = {**options, "seed": CONTRACT_SEED}  # the determinism check needs one
        f = NamedFactory("planner", planner, options)
        if capabilities is not None:
            f.capabilities = tuple(capabilities)
        return f
    if options:
        raise TypeError("options are only accepted with a registered planner name")

    def make() -> Any:
        return planner()

    make.capabilities = tuple(capabilities or ())  # type: ignore[attr-defined]
    return make


def check_planner(planner: str | Factory, capabilities: Iterable[str] | None = None, **options: Any) -> None:
    """Run every contract check on a planner; raises ``AssertionError`` naming the failed check."""
    make = planner_factory(planner, capabilities, **options)
    for name, check in CONTRACT_CHECKS.items():
        try:
            check(make)
        except AssertionError as e:
            raise AssertionError(f"contract check {name!r} failed: {e}") from e
