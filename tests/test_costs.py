import math

import numpy as np
import pytest

from vegplan.costs import LETHAL, SQRT2, GridCostField, time_multiplier


def test_time_multiplier_values():
    assert time_multiplier(0.0) == 1.0
    assert time_multiplier(127.0) == 2.0
    assert time_multiplier(254.0) == math.inf
    np.testing.assert_allclose(time_multiplier(np.array([0.0, 190.5, 254.0])), [1.0, 4.0, np.inf])


def test_cell_geometry_convention():
    f = GridCostField(np.zeros((3, 5)), resolution=0.5, origin=(10.0, -2.0))
    assert f.cell_center(0, 0) == (10.25, -1.75)
    assert f.cell_center(2, 4) == (12.25, -0.75)  # col along x, row along y
    assert f.world_to_cell(12.3, -0.8) == (2, 4)
    assert f.world_to_cell(9.99, 0.0) == (4, -1)
    assert f.bounds == (10.0, -2.0, 12.5, -0.5)
    assert not f.in_bounds(3, 0) and f.is_lethal(3, 0)


def test_move_cost_formula_by_hand():
    c = np.zeros((3, 3))
    c[1, 1] = 127.0  # m = 2
    f = GridCostField(c, resolution=2.0)
    assert f.move_cost((0, 1), (1, 1)) == pytest.approx(2.0 * (1 + 2) / 2)
    assert f.move_cost((0, 0), (1, 1)) == pytest.approx(SQRT2 * 2.0 * (1 + 2) / 2)
    with pytest.raises(ValueError, match="not 8-neighbours"):
        f.move_cost((0, 0), (2, 2))


def test_no_corner_cutting():
    c = np.zeros((2, 2))
    c[0, 1] = LETHAL
    f = GridCostField(c)
    assert f.move_cost((0, 0), (1, 1)) == math.inf
    assert f.segment_cost(f.cell_center(0, 0), f.cell_center(1, 1)) == math.inf
    assert f.move_cost((0, 0), (1, 0)) == 1.0


def test_segment_cost_equals_grid_moves_everywhere():
    rng = np.random.default_rng(1)
    c = rng.uniform(0, 250, (12, 12))
    c[rng.random(c.shape) < 0.2] = LETHAL
    f = GridCostField(c, 0.3, (-1.0, 4.0))
    for r in range(1, 11):
        for k in range(1, 11):
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    if dr == dc == 0:
                        continue
                    a, b = (r, k), (r + dr, k + dc)
                    g = f.move_cost(a, b)
                    s = f.segment_cost(f.cell_center(*a), f.cell_center(*b))
                    assert (g == s == math.inf) or math.isclose(g, s, rel_tol=1e-12), (a, b, g, s)


def test_segment_cost_against_fine_sampling():
    rng = np.random.default_rng(2)
    f = GridCostField(rng.uniform(0, 200, (20, 20)), 0.5)
    m = f.multipliers
    for _ in range(20):
        p, q = rng.uniform(0.01, 9.99, 2), rng.uniform(0.01, 9.99, 2)
        n = 200_000
        t = (np.arange(n) + 0.5) / n
        pts = p + t[:, None] * (q - p)
        cells = np.floor(pts / 0.5).astype(int)
        ref = m[cells[:, 1], cells[:, 0]].mean() * np.linalg.norm(q - p)
        assert f.segment_cost(p, q) == pytest.approx(ref, rel=2e-4)


def test_segment_leaving_grid_or_crossing_lethal_is_infinite():
    c = np.zeros((5, 5))
    c[2, :] = LETHAL
    f = GridCostField(c)
    assert f.segment_cost((0.5, 0.5), (0.5, 4.5)) == math.inf
    assert f.segment_cost((0.5, 0.5), (-0.5, 0.5)) == math.inf
    assert f.segment_cost((0.5, 0.5), (4.5, 0.5)) == pytest.approx(4.0)
    assert f.path_cost([(0.5, 0.5), (4.5, 0.5), (4.5, 1.5)]) == pytest.approx(5.0)
    assert f.path_cost(np.empty((0, 2))) == math.inf


def test_edge_aligned_segment_takes_the_worse_side():
    c = np.zeros((2, 3))
    c[0, :] = 127.0
    f = GridCostField(c)
    assert f.segment_cost((0.0, 1.0), (3.0, 1.0)) == pytest.approx(6.0)


@pytest.mark.parametrize("costs, match", [
    (np.full((3, 3), np.nan), "finite"),
    (np.full((3, 3), -1.0), r"\[0, 254\]"),
    (np.full((3, 3), 255.0), r"\[0, 254\]"),
    (np.zeros(4), "2-D"),
    (np.zeros((0, 3)), "2-D"),
    ([["a"]], "numeric"),
])
def test_bad_costs_rejected(costs, match):
    with pytest.raises(ValueError, match=match):
        GridCostField(costs)


@pytest.mark.parametrize("res", [0.0, -1.0, float("nan"), "x"])
def test_bad_resolution_rejected(res):
    with pytest.raises(ValueError, match="resolution"):
        GridCostField(np.zeros((2, 2)), res)


def test_change_record():
    f = GridCostField(np.zeros((4, 4)))
    v0 = f.version
    assert f.set_costs([1, 2], [1, 2], [10.0, 0.0]) == 1  # (2, 2) was already 0
    assert f.version == v0 + 1
    v1 = f.version
    assert f.set_costs([1], [1], 10.0) == 0 and f.version == v1  # no change, no new version
    f.set_costs([3, 0], [3, 0], LETHAL)
    rows, cols = f.changes_since(v0)
    assert sorted(zip(rows.tolist(), cols.tolist())) == [(0, 0), (1, 1), (3, 3)]
    rows, cols = f.changes_since(v1)
    assert sorted(zip(rows.tolist(), cols.tolist())) == [(0, 0), (3, 3)]
    assert f.multipliers[3, 3] == math.inf and f.multipliers[1, 1] == pytest.approx(254 / 244)
    assert f.changes_since(f.version)[0].size == 0


def test_set_costs_validation_and_readonly_view():
    f = GridCostField(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="out of bounds"):
        f.set_costs([3], [0], 1.0)
    with pytest.raises(ValueError, match="finite"):
        f.set_costs([0], [0], float("nan"))
    with pytest.raises(ValueError, match="same length"):
        f.set_costs([0, 1], [0], 1.0)
    with pytest.raises(ValueError):
        f.costs[0, 0] = 5.0
    assert f.version == 0


def _sequential(costs, rows, cols, values):
    """Brute force: write the cells one by one, in order (the last write wins)."""
    out = costs.copy()
    for r, c, v in zip(rows, cols, values):
        out[r, c] = v
    return out


@pytest.mark.parametrize("n", [5, 3000])  # few cells (sorted path) and many (grid scratch path)
def test_set_costs_last_write_wins_like_sequential_writes(n):
    rng = np.random.default_rng(n)
    base = rng.choice([0.0, 20.0, 140.0, LETHAL], (40, 50))
    f = GridCostField(base)
    rows, cols = rng.integers(0, 40, n), rng.integers(0, 50, n)
    rows[-3:], cols[-3:] = rows[0], cols[0]  # repeats, the last of them wins
    values = rng.choice([0.0, 20.0, 140.0, 200.0, LETHAL], n)
    want = _sequential(base, rows, cols, values)
    changed = f.set_costs(rows, cols, values)
    np.testing.assert_array_equal(f.costs, want)
    np.testing.assert_array_equal(f.multipliers, time_multiplier(want))
    assert changed == int((want != base).sum()) > 0
    r, c = f.changes_since(0)
    assert list(zip(r.tolist(), c.tolist())) == sorted(map(tuple, np.argwhere(want != base).tolist()))


def test_change_cursor_reads_each_change_once():
    f = GridCostField(np.zeros((5, 6)))
    f.set_costs([0], [0], 5.0)
    cur = f.change_cursor()
    assert cur.version == f.version == 1 and cur.pending() == 0 and cur.read()[0].size == 0
    f.set_costs([4, 1, 1], [5, 2, 2], [7.0, 3.0, 9.0])  # (1, 2) written twice: 9 wins
    f.set_costs([1, 2], [2, 0], [10.0, 254.0])
    assert cur.pending() == 4  # an upper bound: (1, 2) changed in both versions
    rows, cols = cur.read()
    assert list(zip(rows.tolist(), cols.tolist())) == [(1, 2), (2, 0), (4, 5)]  # unique, sorted
    assert cur.version == f.version == 3 and cur.pending() == 0 and cur.read()[0].size == 0
    assert f.costs[1, 2] == 10.0
    f.set_costs([3], [3], 1.0)
    assert [x.tolist() for x in cur.read()] == [[3], [3]]
    cur.close()
    cur.close()
    with pytest.raises(ValueError, match="closed"):
        cur.read()


def test_cursors_trim_the_record_and_changes_since_says_when_it_cannot_answer():
    f = GridCostField(np.zeros((10, 10)))
    a, b = f.change_cursor(), f.change_cursor()
    for k in range(5):
        f.set_costs([k], [k], 10.0 + k)
    assert f.oldest_version == 0 and f.changes_since(0)[0].tolist() == [0, 1, 2, 3, 4]
    a.read()  # b has not read: nothing can go yet
    assert f.oldest_version == 0
    assert b.pending() == 5 and b.read()[0].tolist() == [0, 1, 2, 3, 4]
    assert f.oldest_version == 5  # both have read everything
    with pytest.raises(ValueError, match=r"version 2\b.*oldest version still recorded is 5"):
        f.changes_since(2)
    f.set_costs([9], [9], 1.0)
    assert f.changes_since(5)[0].tolist() == [9] and a.read()[0].tolist() == [9]
    assert f.oldest_version == 5  # b still needs version 6
    b.close()
    assert f.oldest_version == 6
    del a  # held weakly: a dropped cursor no longer holds the record back
    import gc

    gc.collect()
    f.set_costs([8], [8], 1.0)
    assert f.changes_since(6)[0].tolist() == [8]  # no live cursor: kept within the budget


def test_record_without_cursors_keeps_about_one_grid_of_cells():
    f = GridCostField(np.zeros((20, 20)))  # 400 cells
    rng = np.random.default_rng(0)
    sizes = []
    for k in range(12):
        flat = rng.choice(400, 150, replace=False)
        sizes.append(f.set_costs(flat // 20, flat % 20, 10.0 + k))
    kept = sum(e.size for _, e in f._log)
    assert 0 < kept <= 400 and kept + sizes[len(sizes) - len(f._log) - 1] > 400  # the oldest beyond it went
    v = f.oldest_version
    assert v == 12 - len(f._log) and v > 0
    r, c = f.changes_since(v)
    want = set()
    for _, e in f._log:
        want |= set(e.tolist())
    assert sorted(want) == (r * 20 + c).tolist()
    with pytest.raises(ValueError, match=f"version {v - 1}.*oldest version still recorded is {v}"):
        f.changes_since(v - 1)
    cur = f.change_cursor()  # a new cursor starts at the current version and reads from there
    f.set_costs([0], [0], 200.0)
    assert cur.read()[0].tolist() == [0]


def test_field_pickles_with_its_record_but_not_its_cursors():
    import pickle

    f = GridCostField(np.zeros((4, 4)), 0.5, (1.0, 2.0))
    cur = f.change_cursor()
    f.set_costs([1, 2], [3, 0], [20.0, LETHAL])
    g = pickle.loads(pickle.dumps(f))
    np.testing.assert_array_equal(g.costs, f.costs)
    np.testing.assert_array_equal(g.multipliers, f.multipliers)
    assert g.version == 1 and g.changes_since(0)[0].tolist() == [1, 2]
    h = g.change_cursor()
    g.set_costs([0], [0], 5.0)
    assert h.read()[0].tolist() == [0] and cur.read()[0].tolist() == [1, 2]  # each reads its own field


def _oracle_segments(f, rng, n):
    """Segments of every kind: anywhere (also off the grid), between cell centres, along grid
    lines, through cell corners, from and to cell edges, and zero-length ones."""
    x0, y0, x1, y1 = f.bounds
    res = f.resolution
    rows, cols = f.shape
    for i in range(n):
        kind = i % 5
        if kind == 0:
            p = rng.uniform((x0 - 1, y0 - 1), (x1 + 1, y1 + 1))
            q = rng.uniform((x0 - 1, y0 - 1), (x1 + 1, y1 + 1))
        else:
            a = rng.integers((0, 0), (rows, cols))
            b = a + rng.integers(-4, 5, 2)
            p, q = np.array(f.cell_center(*a)), np.array(f.cell_center(*b))
            if kind == 2:  # along grid lines and through corners
                p, q = p + res / 2, q + res / 2
            elif kind == 3:  # from a cell edge
                p = p + (res / 2, 0.0)
            elif kind == 4 and i % 10 == 4:
                q = p
        yield p, q


@pytest.mark.parametrize("seed", range(3))
def test_segment_cost_matches_the_numpy_oracle(seed):
    """The compiled line integral (the one implementation) against the numpy version it
    replaced, on random per-cell costs and on a polygon costmap (plateaus of equal cost)."""
    from oracles.segment import path_cost as oracle_path_cost
    from oracles.segment import segment_cost as oracle_segment_cost

    from vegplan.beliefs import InstanceCosts
    from vegplan.costmap import costmap_for
    from vegplan.generate import random_scenario

    rng = np.random.default_rng(seed)
    c = rng.uniform(0, 250, (30, 40))
    c[rng.random(c.shape) < 0.15] = LETHAL
    sc = random_scenario(seed, size_m=(12.0, 8.0), n_obstacles=15, resolution=0.2)
    state = InstanceCosts.draw(sc.prior_beliefs(), sc.obstacle_types(), rng)
    fields = [GridCostField(c, 0.3, (-2.0, 1.5)), costmap_for(sc, state).field]
    finite = 0
    for f in fields:
        m = np.ascontiguousarray(f.multipliers)
        for p, q in _oracle_segments(f, rng, 3000):
            want = oracle_segment_cost(m, f.resolution, f.origin, p, q)
            got = f.segment_cost(p, q)
            assert got == want or math.isclose(got, want, rel_tol=1e-12, abs_tol=1e-12), (p, q, got, want)
            finite += math.isfinite(want)
        path = np.array([f.cell_center(1, 1), f.cell_center(1, 5), f.cell_center(6, 9), f.cell_center(7, 2)])
        assert f.path_cost(path) == pytest.approx(oracle_path_cost(m, f.resolution, f.origin, path), rel=1e-12)
        assert f.path_cost(path[:1]) == oracle_path_cost(m, f.resolution, f.origin, path[:1])
    assert finite > 2000
