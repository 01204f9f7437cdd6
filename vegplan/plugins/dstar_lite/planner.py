"""Grid D* Lite, the optimised version of Koenig and Likhachev (2002), compiled with numba.

The search runs backwards from the goal, so ``g(s)`` is the cost-to-go of cell ``s``. When
``plan`` is called again with the same field and goal, the planner reads the field's change record
(through a ``field.change_cursor()``), re-evaluates ``rhs`` of every cell whose outgoing edges may have changed
(each changed cell and its 8 neighbours: a cell's cost enters the edges it ends and the diagonals
it flanks), adds the heuristic distance the start moved to ``km``, and repairs the search.

Cost increases are where D* Lite works hardest, for two reasons, both handled here. Each raised
cell is expanded twice, and every cell whose value came through it has its successors rescanned:
instead, the cells a raise reaches (within the start's key, where the search will need them) are
invalidated in one pass (:func:`_apply_changes`), which keeps D* Lite's invariants. And when the
start's cost rises, a search that stopped as soon as the start was settled must sweep the band of
its frontier between the old and the new start key, which with the octile heuristic on costly
ground can be a tenth of a search from scratch or more.

Settling, by default, is lazy (``settle="lazy"``): the first search of a goal is goal-directed and
stops at the start, as A* does, so the first plan costs about what A*'s does, where settling the
whole map costs many times more (``benchmarks/bench_scale.py`` measures both). The map is then settled only as far as later searches need it, the band a raise sweeps
included, which is the part of eager settling that a repair needed. ``settle="eager"`` settles
every reachable cell in the first call instead: a repair after a raise near the robot then expands
hundreds of cells instead of up to tens of thousands, for a first plan that settles the whole map
(``benchmarks/bench_grid.py``, ``benchmarks/bench_scale.py``). In a mission a belief update repaints a fifth of the
map and D* Lite searches afresh, goal-directed, whatever the mode (every replan of the built-in
missions does), so the eager first search mostly bought one thing: ties. Which of several optimal
paths is returned depends on which cells are settled; a lazy search therefore goes on through the
start's tie plateau (the cells whose first key equals the start's, within the tolerance) and
returns, to the bit, the path a settled map gives (see ``_compute``'s ``plateau``). A search from
scratch runs in :func:`_fresh`, on a heap without slots, then hands D* Lite its state.
"""

from __future__ import annotations

import logging
import math
import time
import weakref
from typing import Sequence

import numpy as np
from numba import njit

from vegplan.costs import ChangeCursor, GridCostField
from vegplan.plugins.planner import polyline_length, resolve_endpoints
from vegplan.plugins._gridkernels import (DC, DR, INF, SQRT2, _sift_down, cell_sides, lazy_key,
                                         lazy_pop, lazy_push, lazy_set, lazy_sift_down, move, neighbours, octile,
                                         pop, push, rekey, remove)
from vegplan.specs import check_heuristic_weight, parse_bool
from vegplan.types import PlanResult, PlanStatus, Pose

__all__ = ["DStarLitePlanner"]

log = logging.getLogger(__name__)

REPAIR_EXPANSIONS_PER_CHANGED_CELL = 12.0
"""What repairing costs per changed cell, in expansions of a fresh goal-directed search. Measured
by ``benchmarks/bench_grid.py`` (restart threshold) on a settled random-cost map with
obstacle-shaped changes, where repairing costs as much as a fresh search at about this many fresh
expansions per changed cell. With
``restart_fraction="auto"`` the planner repairs while ``changed cells x`` this constant stays
below the expansions its last fresh search needed to reach the start, and otherwise searches
afresh (goal-directed, not settling). Changes scattered cell by cell are the worst case for
repair (it costs more than a fresh search already at small fractions); belief updates change whole
obstacles."""

SETTLE_MODES = ("lazy", "eager", "none", "driving")
"""The values of the ``settle`` option (see :class:`DStarLitePlanner`)."""

_KEY_TOL = 1e-9
"""Relative tolerance under which a key counts as equal to the start's (see ``_compute``)."""

_TIE = 1e-12
"""A search from scratch ranks on ``g + w (1 + _TIE) h``, as A* does: among cells of equal cost
the one nearer the start goes first (rounding alone would order them at random), for a cost within
a factor ``1 + _TIE`` of the bound of ``w``, far inside ``_KEY_TOL``."""


@njit(cache=True, inline="always")
def _key(gr, cell, sr, sc, ncols, km, res, w, sgn):
    """D* Lite's key ``(min(g, rhs) + w h + km, sgn min(g, rhs))``: ``sgn`` 1 is the standard
    tie-break (smaller g first), -1 the deep one of a search from scratch (larger g first)."""
    v = min(gr[cell, 0], gr[cell, 1])
    if v == math.inf:
        return math.inf, math.inf
    r = cell // ncols
    return v + w * octile(sr, sc, r, cell - r * ncols, res) + km, sgn * v


@njit(cache=True)
def _update_vertex(gr, hc, hk1, hk2, pos, size, cell, sr, sc, ncols, km, res, w, tl, sgn):
    if gr[cell, 0] != gr[cell, 1]:
        a, b = _key(gr, cell, sr, sc, ncols, km, res, w, sgn)
        if pos[cell] >= 0:
            rekey(hc, hk1, hk2, pos, size, cell, a, b)
        else:
            if pos[cell] == -1:  # first time queued since the reset: remember to reset it
                tl[0] += 1
                tl[tl[0]] = cell
            size = push(hc, hk1, hk2, pos, size, cell, a, b)
    elif pos[cell] >= 0:
        size = remove(hc, hk1, hk2, pos, size, cell)
    return size


@njit(cache=True)
def _min_succ(m, gr, cell, ncols, res, nb_c, nb_w):
    """min over the successors s' of c(cell, s') + g(s'): the rhs of ``cell`` (``nb_c``/``nb_w``
    are scratch)."""
    best = INF
    for j in range(neighbours(m, cell, ncols, res, nb_c, nb_w)):
        t = nb_w[j] + gr[nb_c[j], 0]
        if t < best:
            best = t
    return best


@njit(cache=True)
def _compute(m, res, sr, sc, goal, km, w, gr, hc, hk1, hk2, pos, size, tl, exhaust=False, deep=False,
             plateau=False):
    """ComputeShortestPath; returns (heap size, expansions). With ``exhaust`` it runs until the
    queue is empty (every reachable cell settled) instead of stopping once the start is.

    ``deep`` is for a search from scratch (every cell unexpanded, the queue holding the goal), and
    for its continuation after start moves with no cost change:
    among equal first keys the cell with the larger g goes first, as A* breaks ties towards the
    deeper node, and the search stops once the start is consistent and no cell's first key is
    below the start's. On open ground, where every octile path between two points costs the same,
    the standard order (smaller g first) expands the whole plateau of cells whose first key
    equals the start's before the start; the deep order dives through it. Which cell of a tie
    goes first does not matter to a search from scratch (a cell leaves the queue with its
    optimal value whatever the order), and the state it leaves meets D* Lite's invariants; its
    queue must be re-keyed to the standard order (:func:`_standard_keys`) before a repair.

    ``plateau`` (with ``deep``) stops as the standard order does instead: only once no cell's first
    key is within the tolerance of the start's, the tie plateau expanded. A cell on an optimal path
    from the start has a first key at most the start's (plus rounding), so every such cell is then
    expanded with the value an exhaustive search gives it (the expansions so far are a prefix of
    that search's, in the same order), and the path followed from the start (the first neighbour,
    in a fixed order, of least ``c + g``) is the one a settled map gives: a cell left unexpanded has
    ``g`` inf, at least its settled value, and is never on it."""
    sgn = -1.0 if deep else 1.0
    w = w * (1.0 + _TIE) if deep else w  # deep: smaller h first, above the rounding of the sums
    ncols = m.shape[1]
    s = sr * ncols + sc
    expansions = 0
    nb_c = np.empty(8, dtype=np.int64)
    nb_w = np.empty(8)
    sc_c = np.empty(8, dtype=np.int64)  # scratch of _min_succ inside the loops over nb_c
    sc_w = np.empty(8)
    while size > 0:
        top = hc[0]
        t1, t2 = hk1[0], hk2[0]
        ks1, ks2 = _key(gr, s, sr, sc, ncols, km, res, w, sgn)
        if deep:
            # a tie with the start's first key (within rounding) is expanded only if it goes
            # before the start (a larger g); stopping at a tie leaves the start within the
            # tolerance of its optimum (every value is the cost of a real path)
            tol = _KEY_TOL * max(1.0, ks1)
            if plateau:  # through the whole tie plateau, as the standard order's rule below
                top_less = ks1 == INF or t1 <= ks1 + tol
            else:
                top_less = ks1 == INF or t1 < ks1 - tol or (t1 <= ks1 + tol and t2 < ks2)
        else:
            # A cell on an optimal path from the start has k1 equal to the start's in exact
            # arithmetic (g + h along a straight run of open ground), and its smaller k2 must get it
            # expanded; rounding (km, sums in another order) can put it a few ulps above. Within a
            # relative tolerance, treat the top as below the start: expanding one cell too many is
            # always safe.
            top_less = ks1 == INF or t1 <= ks1 + _KEY_TOL * max(1.0, ks1)
        if not exhaust and not top_less and gr[s, 1] == gr[s, 0]:  # the start itself must be consistent
            break
        kn1, kn2 = _key(gr, top, sr, sc, ncols, km, res, w, sgn)
        if t1 < kn1 or (t1 == kn1 and t2 < kn2):
            rekey(hc, hk1, hk2, pos, size, top, kn1, kn2)
            continue
        expansions += 1
        cnt = neighbours(m, top, ncols, res, nb_c, nb_w)  # symmetric: c(p, top) = c(top, p)
        if gr[top, 0] > gr[top, 1]:
            gr[top, 0] = gr[top, 1]
            _, size = pop(hc, hk1, hk2, pos, size)  # top is the heap's minimum
            gu = gr[top, 0]
            for j in range(cnt):
                p = nb_c[j]
                # UpdateVertex only where rhs changed: elsewhere it would leave the state as it is
                if p != goal and nb_w[j] + gu < gr[p, 1]:
                    gr[p, 1] = nb_w[j] + gu
                    size = _update_vertex(gr, hc, hk1, hk2, pos, size, p, sr, sc, ncols, km, res, w, tl, sgn)
        else:
            g_old = gr[top, 0]
            gr[top, 0] = INF
            for j in range(cnt):
                p = nb_c[j]
                if p != goal and gr[p, 1] == nb_w[j] + g_old:
                    gr[p, 1] = _min_succ(m, gr, p, ncols, res, sc_c, sc_w)
                    size = _update_vertex(gr, hc, hk1, hk2, pos, size, p, sr, sc, ncols, km, res, w, tl, sgn)
            if top != goal:
                gr[top, 1] = _min_succ(m, gr, top, ncols, res, sc_c, sc_w)
            size = _update_vertex(gr, hc, hk1, hk2, pos, size, top, sr, sc, ncols, km, res, w, tl, sgn)
    return size, expansions


@njit(cache=True, inline="always")
def _live(gr, c, k2):
    """Whether an entry ``(c, key)`` of the heap of :func:`_fresh` is current: its cell is
    inconsistent and the entry carries its value (``k2 = -rhs``; each improvement of rhs pushes a
    new entry)."""
    return gr[c, 0] != gr[c, 1] and -k2 == gr[c, 1]


@njit(cache=True)
def _compact(lk, lc, size, gr):
    """Keep the current entries of the heap of :func:`_fresh` (one per queued cell) and restore
    heap order bottom-up; returns the new size."""
    n = 0
    for i in range(size):
        k1, k2 = lazy_key(lk, i, True)
        if _live(gr, lc[i], k2):
            lazy_set(lk, lc, n, lc[i], k1, k2, True)
            n += 1
    for i in range(n // 2 - 1, -1, -1):
        k1, k2 = lazy_key(lk, i, True)
        lazy_sift_down(lk, lc, i, n, lc[i], k1, k2, True)
    return n


@njit(cache=True, inline="always")
def _fresh_done(gr, s, t1, t2, plateau):
    """The stopping rule of ``_compute``'s deep order, for the top key ``(t1, t2)`` against the
    start ``s``'s key (``h`` is 0 there): the start is consistent and the top is not below it."""
    vs = gr[s, 1]
    if vs == INF or gr[s, 0] != vs:
        return False
    tol = _KEY_TOL * max(1.0, vs)
    if plateau:
        return not t1 <= vs + tol
    return not (t1 < vs - tol or (t1 <= vs + tol and t2 < -vs))


@njit(cache=True)
def _hand_over(gr, hc, hk1, hk2, pos, tl, lk, lc, size):
    """Leave D* Lite's state after :func:`_fresh`: a queued cell holds its slot in the indexed heap
    (the current entries of the lazy one, in heap order), a cell queued before and not now -2.
    Returns the indexed heap's size."""
    for i in range(1, tl[0] + 1):
        pos[tl[i]] = -2
    size = _compact(lk, lc, size, gr)
    for i in range(size):
        hc[i] = lc[i]
        hk1[i], hk2[i] = lazy_key(lk, i, True)
        pos[lc[i]] = i
    return size


@njit(cache=True)
def _fresh(m, res, sr, sc, goal, w, gr, hc, hk1, hk2, pos, tl, plateau, lk, lc):
    """A search from scratch, as ``_compute(..., deep=True, plateau=plateau)`` after a reset does it
    (the goal's rhs 0, ``km`` 0, every other cell untouched): the same cells expanded in the same
    order (the same total order of keys), the same g and rhs, and the state it leaves is D* Lite's
    (``pos`` and ``tl`` as ``_update_vertex`` keeps them, the queue an indexed heap in the deep
    order). It is cheaper: while it runs, the queue is the shared lazy heap (a cell improved is
    pushed again and its old entry skipped when it comes up, as A* does), so a sift moves no
    ``pos`` entries; the slots are written once at the end, for the cells still queued, and the two
    keys of an entry sit side by side (``lk``, with the cells in ``lc``). ``lk`` and ``lc`` need
    room for more than ``n`` entries (``2 n + 1`` in the planner): when they fill, the entries no
    longer current are dropped (at most ``n`` are current); their pages are touched only as far
    as the heap grows. Returns (heap size, expansions)."""
    ncols = m.shape[1]
    s = sr * ncols + sc
    wt = w * (1.0 + _TIE)
    room = lc.size
    half = 0.5 * res
    diag = SQRT2 * half
    gr[goal, 1] = 0.0
    size = lazy_push(lk, lc, 0, goal, wt * octile(sr, sc, goal // ncols, goal % ncols, res), -0.0, True)
    nt = tl[0]
    expansions = 0
    while size > 0:
        top = lc[0]
        t1, t2 = lazy_key(lk, 0, True)
        if not _live(gr, top, t2):
            size = lazy_pop(lk, lc, size, True)
            continue
        if _fresh_done(gr, s, t1, t2, plateau):
            break
        expansions += 1
        size = lazy_pop(lk, lc, size, True)
        gu = gr[top, 1]
        gr[top, 0] = gu
        ur = top // ncols
        uc = top - ur * ncols
        sides = cell_sides(m, ur, uc)
        for k in range(8):  # the shared moves, as neighbours() prices them (symmetric)
            wc, p, pr, pc = move(m, top, ur, uc, k, sides, half, diag)
            if wc == INF:
                continue
            v = wc + gu
            rp = gr[p, 1]
            if v < rp and p != goal:
                if rp == INF:  # first queued since the reset: remember to reset it
                    nt += 1
                    tl[nt] = p
                gr[p, 1] = v
                # (an expanded cell improved, by rounding, is queued again: g > rhs)
                if size >= room:
                    size = _compact(lk, lc, size, gr)
                size = lazy_push(lk, lc, size, p, v + wt * octile(sr, sc, pr, pc, res), -v, True)
    tl[0] = nt
    return _hand_over(gr, hc, hk1, hk2, pos, tl, lk, lc, size), expansions


@njit(cache=True)
def _reset(gr, pos, tl):
    """Undo a search: every cell queued since the last reset (listed in ``tl[1:tl[0] + 1]``) gets
    g = rhs = inf and leaves the heap; the others never left that state. Costs what was touched;
    when that is most of the map (after a search that settled it), one sequential sweep over the
    arrays is cheaper than the list's scattered writes."""
    if 4 * tl[0] > pos.size:
        gr[:] = INF
        pos[:] = -1
    else:
        for i in range(1, tl[0] + 1):
            c = tl[i]
            gr[c, 0] = INF
            gr[c, 1] = INF
            pos[c] = -1
    tl[0] = 0


@njit(cache=True)
def _standard_keys(gr, hc, hk1, hk2, pos, size, sr, sc, ncols, km, res, w):
    """Re-key the queue left by a ``deep`` search (its start ``(sr, sc)``, ``km``) to the keys a
    standard one would have left, and restore heap order, bottom-up in O(size)."""
    for i in range(size):
        hk1[i], hk2[i] = _key(gr, hc[i], sr, sc, ncols, km, res, w, 1.0)
    for i in range(size // 2 - 1, -1, -1):
        _sift_down(hc, hk1, hk2, pos, i, size, hc[i], hk1[i], hk2[i])


@njit(cache=True, inline="always")
def _around(r0, c0, k, nrows, ncols):
    """Flat index of the ``k``-th cell (0..7: the 8 neighbours, 8: the cell itself) around
    ``(r0, c0)``, or -1 off the grid."""
    r = r0 + (DR[k] if k < 8 else 0)
    c = c0 + (DC[k] if k < 8 else 0)
    return r * ncols + c if 0 <= r < nrows and 0 <= c < ncols else -1


@njit(cache=True)
def _apply_changes(m, res, rows, cols, goal, sr, sc, km, w, gr, hc, hk1, hk2, pos, size, tl, mark, buf):
    """Bring rhs and the queue in line with changed cell costs.

    The cells whose outgoing edges may have changed are the changed cells and their 8 neighbours
    (a cell's cost enters the edges it ends and the diagonals it flanks). Where a candidate's
    value can only fall (its new rhs <= g), rhs is updated and the cell queued as in D* Lite.
    Where it would rise, the cell and every cell whose rhs was derived from it, transitively
    (its subtree in the shortest-path tree to the goal), are invalidated at once: g = inf and
    rhs recomputed, queued where finite. This replaces D* Lite's cell-by-cell propagation of
    underconsistency (each raised cell expanded twice, with a full successor scan for each
    dependant) by one pass over the affected cells, as in Ramalingam and Reps's incremental
    shortest paths, and leaves D* Lite's invariants intact: rhs(s) = min c(s, s') + g(s') for
    every cell, and the queue holds exactly the inconsistent cells.

    ``mark`` (uint8, one per cell, all zero) and ``buf`` (int64, one per cell) are scratch.
    """
    nrows, ncols = m.shape
    nb_c = np.empty(8, dtype=np.int64)
    nb_w = np.empty(8)
    nseeds = 0
    s = sr * ncols + sc
    # Only cells whose old key lies below the start's are invalidated: the search never needs
    # the others before the start is settled. A dependant past that bound keeps its g and is
    # queued as underconsistent, for D* Lite's own raise handling should it ever be reached.
    ks = min(gr[s, 0], gr[s, 1]) + km
    if ks != INF:
        ks += _KEY_TOL * max(1.0, ks)  # as in _compute: err towards invalidating
    # 1. candidates: falling values are handled now, rising ones become raise seeds
    for i in range(rows.size):
        for k in range(9):
            u = _around(rows[i], cols[i], k, nrows, ncols)
            if u < 0 or mark[u] != 0:
                continue
            if u == goal:
                mark[u] = 1
                continue
            new_rhs = _min_succ(m, gr, u, ncols, res, nb_c, nb_w)
            if new_rhs > gr[u, 0] and gr[u, 0] != INF and \
                    gr[u, 0] + w * octile(sr, sc, u // ncols, u % ncols, res) + km < ks:
                mark[u] = 2  # a raise seed
                buf[nseeds] = u
                nseeds += 1
            else:
                mark[u] = 1
                gr[u, 1] = new_rhs
                size = _update_vertex(gr, hc, hk1, hk2, pos, size, u, sr, sc, ncols, km, res, w, tl, 1.0)
    # 2. the subtree of the seeds: every cell whose rhs came through an affected cell (old g);
    # invalidated cells fill buf from the front, bound cells from the back
    n = nrows * ncols
    count = nseeds
    nbound = 0
    head = 0
    while head < count:
        u = buf[head]
        head += 1
        g_old = gr[u, 0]
        cnt = neighbours(m, u, ncols, res, nb_c, nb_w)
        for j in range(cnt):
            v = nb_c[j]
            if mark[v] >= 2 or v == goal:
                continue
            if gr[v, 1] == nb_w[j] + g_old:
                vr = v // ncols
                if gr[v, 0] + w * octile(sr, sc, vr, v - vr * ncols, res) + km < ks:
                    mark[v] = 2  # invalidated, and its own dependants examined
                    buf[count] = v
                    count += 1
                else:
                    mark[v] = 3  # past the bound: keeps g, rhs recomputed below
                    buf[n - 1 - nbound] = v
                    nbound += 1
    # 3. invalidate the affected cells, then recompute their rhs (and the bound cells') and queue
    for i in range(count):
        gr[buf[i], 0] = INF
    for i in range(count):
        u = buf[i]
        gr[u, 1] = _min_succ(m, gr, u, ncols, res, nb_c, nb_w)
        size = _update_vertex(gr, hc, hk1, hk2, pos, size, u, sr, sc, ncols, km, res, w, tl, 1.0)
    for i in range(nbound):
        u = buf[n - 1 - i]
        gr[u, 1] = _min_succ(m, gr, u, ncols, res, nb_c, nb_w)
        size = _update_vertex(gr, hc, hk1, hk2, pos, size, u, sr, sc, ncols, km, res, w, tl, 1.0)
        mark[u] = 0
    # clear the scratch marks (only the cells touched)
    for i in range(rows.size):
        for k in range(9):
            u = _around(rows[i], cols[i], k, nrows, ncols)
            if u >= 0:
                mark[u] = 0
    for i in range(count):
        mark[buf[i]] = 0
    return size, count


@njit(cache=True)
def _extract(m, res, sr, sc, goal, gr):
    """Follow argmin c(s, s') + g(s') from the start; returns (cells, cost) or (empty, inf)."""
    nrows, ncols = m.shape
    n = nrows * ncols
    out = np.empty((n, 2), dtype=np.int64)
    nb_c = np.empty(8, dtype=np.int64)
    nb_w = np.empty(8)
    u = sr * ncols + sc
    out[0, 0] = sr
    out[0, 1] = sc
    count = 1
    cost = 0.0
    while u != goal:
        if count >= n:
            return out[:0], math.inf
        cnt = neighbours(m, u, ncols, res, nb_c, nb_w)
        best = INF
        bw = 0.0
        bv = -1
        for j in range(cnt):
            t = nb_w[j] + gr[nb_c[j], 0]
            if t < best:
                best = t
                bw = nb_w[j]
                bv = nb_c[j]
        if bv < 0 or best == math.inf:
            return out[:0], math.inf
        cost += bw
        u = bv
        out[count, 0] = u // ncols
        out[count, 1] = u % ncols
        count += 1
    return out[:count], cost


class DStarLitePlanner:
    """D* Lite on the shared cost model.

    Parameters
    ----------
    heuristic_weight : float
        epsilon in [1, 1e6] on the octile heuristic; 1 is optimal. Above 1, a replan after the
        costs changed searches afresh (the bound ``cost <= epsilon * optimum`` holds for a search,
        not through D* Lite's repair of one); start moves alone are still repaired.
    restart_fraction : float or "auto"
        When to search afresh instead of repairing after the field changed. ``"auto"`` (default):
        repair while the changed cells times :data:`REPAIR_EXPANSIONS_PER_CHANGED_CELL` stay
        below the expansions the last fresh search needed to reach the start (what a fresh
        search would cost again), so a belief update that redraws a whole obstacle type (a
        fifth of a dense map) restarts and the change of one obstacle repairs. A number in
        ``[0, 1]``: repair when at most that fraction of the grid's cells changed (``1``: always
        repair, ``0``: always start over).
    settle : {"lazy", "eager", "none"}
        How much of the map the first search of a goal settles. ``"lazy"`` (default): it stops at
        the start once every cell whose first key ties with the start's is expanded (a plateau on
        open ground), and the rest is settled only as later searches need it; its path is the one
        a settled map gives. ``"eager"``: it goes on until every reachable cell is settled, which
        costs the whole map (many times a goal-directed search: ``benchmarks/bench_scale.py``)
        and makes a repair after a cost *increase* near the robot local (no frontier band to
        sweep; ``benchmarks/bench_grid.py``); a settled map is exact whatever
        ``heuristic_weight``. ``"none"``: it stops as soon as the start is settled, diving through
        the tie plateau like A* (on open ground a few hundred cells instead of the plateau's tens
        of thousands); among optimal paths it may return another one. ``"driving"``: the first
        search is lazy, and what ``"eager"`` settles in it is settled by :meth:`between_plans`,
        which a mission calls after each plan while the robot drives on the path: the first plan
        at the lazy search's cost, the repairs of ``"eager"``, and the plans of ``"eager"`` to the
        bit. Searches afresh forced later
        by large changes are goal-directed in every mode: settling again would cost many times a
        fresh A* at each belief update.
    settle_all : bool, optional
        (``true/false/yes/no/1/0``.) The earlier name: true is ``settle="eager"``, false
        ``settle="none"``; given with a different ``settle`` it is an error.

    Notes
    -----
    State between calls: 44 bytes per cell mapped (g and rhs side by side, two heap keys: 8 each;
    heap cell, heap slot and the list of cells touched: 4 each), 40 more for the heap of a search
    from scratch (room for 2 entries per cell: 16 bytes of keys and 4 of cell each), plus 5 bytes
    per cell of scratch once it has repaired; resident are g, rhs, the slots and what the heaps and
    the lists reach (about 25 bytes per cell). Starting over resets only the cells the previous search touched (in one
    sweep of the arrays when that was most of the map).
    It starts over when the field object, its shape or the goal cell changes. Key comparisons
    against the start's key allow a relative rounding tolerance of 1e-9, erring towards
    expanding (``_compute``). A search from scratch breaks ties between equal keys towards the
    start, as A* does towards the goal, so that on open ground it goes straight through the cells
    whose octile paths all cost the same instead of expanding every one of them; repairs use D*
    Lite's own order. ``extras`` reports ``repaired`` (bool), ``settled`` (bool: this call settled
    every reachable cell, ``settle="eager"``),
    ``changed_cells``, ``invalidated`` and ``km``.

    Examples
    --------
    >>> import numpy as np
    >>> from vegplan import GridCostField
    >>> f = GridCostField(np.zeros((10, 100)))
    >>> p = DStarLitePlanner()
    >>> p.plan(f, (0.5, 0.5), (80.5, 0.5)).cost
    80.0
    >>> _ = f.set_costs([0], [40], 254.0)  # one cell: repaired
    >>> r = p.plan(f, (0.5, 0.5), (80.5, 0.5))
    >>> r.extras["repaired"], round(r.cost, 4)
    (True, 80.8284)
    """

    name = "dstar_lite"

    def __init__(self, heuristic_weight: float = 1.0, restart_fraction: float | str = "auto",
                 settle_all: bool | None = None, settle: str | None = None) -> None:
        w = check_heuristic_weight(heuristic_weight)
        rf: float | str = "auto"
        if restart_fraction is not None and restart_fraction != "auto":
            try:
                rf = math.nan if isinstance(restart_fraction, bool) else float(restart_fraction)
            except (TypeError, ValueError, OverflowError):
                rf = math.nan
            if not 0.0 <= rf <= 1.0:  # NaN too
                raise ValueError(f"restart_fraction must be 'auto' or a number in [0, 1], got {restart_fraction!r}")
        mode = None if settle is None else (settle.strip().lower() if isinstance(settle, str) else settle)
        if mode is not None and mode not in SETTLE_MODES:
            raise ValueError(f"settle must be one of {', '.join(SETTLE_MODES)}, got {settle!r}")
        if settle_all is not None:
            eager = parse_bool(settle_all, "settle_all")
            if mode is not None and mode != ("eager" if eager else "none"):
                raise ValueError(f"settle_all={settle_all!r} contradicts settle={settle!r} (settle_all true is "
                                 "settle=eager, false is settle=none)")
            mode = "eager" if eager else "none"
        self.heuristic_weight = w
        self.restart_fraction = rf
        self.settle: str = mode or "lazy"
        self._settle_due = False  # a first search of "driving" whose settling between_plans does
        self._field_ref: weakref.ref[GridCostField] | None = None
        self._shape: tuple[int, int] | None = None
        self._goal = -1
        self._last = (0, 0)
        self._km = 0.0
        self._size = 0
        self._fresh_expansions = 0  # expansions the last fresh search needed to reach the start
        self._cursor: ChangeCursor | None = None
        self._deep = False  # the queue holds the keys of a search from scratch (see _compute)
        self._mark: np.ndarray | None = None  # repair scratch, allocated on the first repair
        self._buf = np.empty(0, dtype=np.int32)

    def warm_up(self) -> float:
        """Compile the search and repair (or load them from numba's disk cache), on a private
        planner so that this one's state is untouched; returns the seconds taken."""
        t0 = time.perf_counter()
        f = GridCostField(np.zeros((3, 3)))
        p = DStarLitePlanner(restart_fraction=1.0, settle="eager")  # every kernel's signature, compiled
        p.plan(f, (0.5, 0.5), (2.5, 2.5))
        f.set_costs([1], [1], 100.0)
        p.plan(f, (0.5, 1.5), (2.5, 2.5))  # a repair
        p.plan(f, (0.5, 1.5), (2.5, 0.5))  # another goal: starting over resets the settled map
        return time.perf_counter() - t0

    def settle_now(self) -> dict[str, float | int | bool]:
        """Settle now every reachable cell of the last plan's search: what ``settle="eager"`` does in
        the first plan, done when the caller chooses, between plans (while the robot drives on
        the path it got).

        With the default lazy first search, a call after the first plan of a goal gives both: the
        first plan at a goal-directed search's cost, and repairs afterwards as local as
        ``settle="eager"`` makes them (a cost increase near the robot no longer sweeps the band of
        the search frontier). The state it leaves is the one the eager first search leaves, to the
        bit, so later plans return what ``settle="eager"`` returns. A second call costs nothing (the
        queue is empty); a call before any plan, or after the costs changed since the last plan (a
        repair must read them first: the next ``plan`` does), does nothing.

        Returns
        -------
        dict
            ``settled`` (bool: the map is now settled), ``expansions`` and ``time_s`` (s).
        """
        t0 = time.perf_counter()
        field = self._field_ref() if self._field_ref is not None else None
        if field is None or self._cursor is None or self._shape != field.shape or self._cursor.pending():
            return {"settled": False, "expansions": 0, "time_s": time.perf_counter() - t0}
        sr, sc = self._last
        self._size, exp = _compute(field.multipliers, field.resolution, sr, sc, self._goal, self._km,
                                   self.heuristic_weight, self._gr, self._hc, self._hk1, self._hk2, self._pos,
                                   self._size, self._tl, True, self._deep, True)
        return {"settled": True, "expansions": int(exp), "time_s": time.perf_counter() - t0}

    def between_plans(self) -> dict[str, float | int | bool] | None:
        """Work to do while the robot drives on the last plan's path (a mission calls it after
        each plan): with ``settle="driving"``, after the first search of a goal, the settling
        ``settle="eager"`` does inside it (:meth:`settle_now`); otherwise nothing (None)."""
        if not self._settle_due:
            return None
        self._settle_due = False
        return self.settle_now()

    def reset(self) -> None:
        """Forget the search; the next ``plan`` starts afresh."""
        self._field_ref = None

    def _start_over(self, field: GridCostField, goal: int) -> None:
        n = field.shape[0] * field.shape[1]
        if self._shape != field.shape:
            self._gr = np.full((n, 2), math.inf)  # g and rhs side by side: one cache line per cell
            self._pos = np.full(n, -1, dtype=np.int32)
            self._tl = np.zeros(n + 1, dtype=np.int32)  # cells queued since the last reset
            # the heap's arrays are only mapped: pages are touched as far as the heap grows
            self._hk1 = np.empty(n)
            self._hk2 = np.empty(n)
            self._hc = np.empty(n, dtype=np.int32)
            # the heap of a search from scratch (_fresh), room for 2 n entries: only mapped
            self._lk = np.empty(2 * (2 * n + 1))  # two keys per entry, side by side
            self._lc = np.empty(2 * n + 1, dtype=np.int32)
        else:
            _reset(self._gr, self._pos, self._tl)  # costs what the last search touched, not the map
        self._gr[goal, 1] = 0.0  # (and the goal queued by _fresh)
        self._tl[0] = 1
        self._tl[1] = goal
        self._km = 0.0
        self._size = 0
        if self._cursor is not None:
            self._cursor.close()
        self._cursor = field.change_cursor()
        self._field_ref = weakref.ref(field)
        self._shape = field.shape
        self._goal = goal

    def _should_repair(self, changed: int, ncells: int) -> bool:
        if changed and self.heuristic_weight > 1.0:
            # an inflated heuristic keeps its bound through a search, not through D* Lite's repair
            # of one (that needs Anytime D*'s bookkeeping): a weighted search starts over
            return False
        if self.restart_fraction != "auto":
            return changed <= float(self.restart_fraction) * ncells
        return changed * REPAIR_EXPANSIONS_PER_CHANGED_CELL <= self._fresh_expansions

    def plan(self, field: GridCostField, start: Pose | Sequence[float], goal: Pose | Sequence[float]) -> PlanResult:
        t0 = time.perf_counter()
        ends = resolve_endpoints(field, start, goal)
        if isinstance(ends, PlanResult):
            return ends
        (sr, sc), (gr, gc) = ends
        ncols = field.shape[1]
        gcell = gr * ncols + gc
        w = self.heuristic_weight
        res = field.resolution
        m = field.multipliers
        same_goal = (self._field_ref is not None and self._field_ref() is field and self._shape == field.shape
                     and self._goal == gcell)
        changed = 0
        invalidated = 0
        repaired = False
        if same_goal:
            assert self._cursor is not None
            changed = self._cursor.pending()  # an upper bound, cheap: what the decision needs
            repaired = self._should_repair(changed, m.size)
            if repaired and changed:
                rows, cols = self._cursor.read()
                changed = int(rows.size)
        if repaired:
            if self._deep and changed:
                # costs changed since a search from scratch: its queue is re-keyed to D* Lite's own
                # order, which the repair needs. With the start moved and nothing changed, the queue
                # holds only the frontier of that search (every value the cost of a path found), and
                # the search goes on in its order: with settle="none" the tie plateau it dived
                # through stays unexpanded
                _standard_keys(self._gr, self._hc, self._hk1, self._hk2, self._pos, self._size, self._last[0],
                               self._last[1], ncols, self._km, res, w)
                self._deep = False
            # (in the deep order keys carry w (1 + _TIE): km, in w, lags that by 1e-12 relative,
            # far inside _KEY_TOL)
            self._km += w * octile(self._last[0], self._last[1], sr, sc, res)
            if changed:
                if self._mark is None or self._mark.size != m.size:
                    self._mark = np.zeros(m.size, dtype=np.uint8)
                    self._buf = np.empty(m.size, dtype=np.int32)
                self._size, invalidated = _apply_changes(m, res, rows, cols, gcell, sr, sc, self._km, w, self._gr,
                                                         self._hc, self._hk1, self._hk2, self._pos, self._size,
                                                         self._tl, self._mark, self._buf)
        else:
            self._start_over(field, gcell)
        self._last = (sr, sc)
        fresh = not repaired  # a search from scratch, in the deep tie-break (see _compute)
        self._deep = fresh or self._deep
        plateau = self.settle != "none"  # through the start's tie plateau: the path a settled map gives
        if fresh:
            self._size, exp = _fresh(m, res, sr, sc, gcell, w, self._gr, self._hc, self._hk1, self._hk2, self._pos,
                                     self._tl, plateau, self._lk, self._lc)
        else:
            self._size, exp = _compute(m, res, sr, sc, gcell, self._km, w, self._gr, self._hc, self._hk1,
                                       self._hk2, self._pos, self._size, self._tl, False, self._deep, plateau)
        settled = False
        self._settle_due = False
        if fresh:
            self._fresh_expansions = exp
            self._settle_due = self.settle == "driving" and not same_goal
            if self.settle == "eager" and not same_goal:
                # settle every reachable cell now, so that a later cost increase is not followed by
                # a sweep along the whole search frontier (see the class notes)
                self._size, more = _compute(m, res, sr, sc, gcell, self._km, w, self._gr, self._hc, self._hk1,
                                            self._hk2, self._pos, self._size, self._tl, True, True, True)
                exp += more
                settled = True
        extras = {"repaired": repaired, "settled": settled, "changed_cells": changed, "invalidated": invalidated,
                  "km": self._km, "heuristic_weight": w}
        if self._gr[sr * ncols + sc, 0] == math.inf:
            return PlanResult.failure(PlanStatus.NO_PATH, expansions=exp, time_s=time.perf_counter() - t0,
                                      extras=extras)
        cells_rc, cost = _extract(m, res, sr, sc, gcell, self._gr)
        dt = time.perf_counter() - t0
        if cost == math.inf:  # cannot happen for a consistent search; never return a bad path
            log.error("dstar_lite: path extraction failed after repair (a bug: please report it); searching afresh")
            self.reset()
            return self.plan(field, start, goal)
        path = field.cell_centers(cells_rc[:, 0], cells_rc[:, 1])
        return PlanResult(PlanStatus.EXACT, path, cost, polyline_length(path), exp, dt,
                          {**extras, "cells": len(cells_rc)})
