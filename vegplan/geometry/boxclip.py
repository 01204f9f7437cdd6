"""The overlap of a polygon ring with an oriented box: area and boundary clearance, in one pass.

:class:`~vegplan.geometry.contact.ContactSensor` asks this for the obstacles near the robot's
footprint instead of shapely's (GEOS's) overlay, which costs about 10 us a polygon against about
1 us here. The ring is moved into the box's frame (x along the heading), clipped by the box's four
half-planes (Sutherland-Hodgman: exact for a convex clip window whatever the ring's shape; a
concave ring may leave zero-width bridges along the box's sides, which add no area) and its
shoelace area taken. The same pass gives the distance between the ring and the box's boundary
(zero where they touch or cross), which tells the sensor when the answer is decided without an
area at all: wholly inside, wholly outside, or the ring wholly inside the box.

Compiled by numba (cached on disk), as the polygon raster is.
"""

from __future__ import annotations

import math
import numpy as np
from numba import njit

__all__ = ["box_overlap"]


@njit(cache=True, inline="always")
def _seg_seg(ax: float, ay: float, bx: float, by: float, cx: float, cy: float, dx: float, dy: float) -> float:
    """Distance (m) between the segments ``a-b`` and ``c-d`` (0 when they cross or touch)."""
    # a proper crossing: each segment's endpoints strictly on both sides of the other's line
    o1 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    o2 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    o3 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    o4 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    if ((o1 > 0.0 and o2 < 0.0) or (o1 < 0.0 and o2 > 0.0)) and ((o3 > 0.0 and o4 < 0.0) or (o3 < 0.0 and o4 > 0.0)):
        return 0.0
    # otherwise the closest pair has an endpoint of one of them
    return min(_pt_seg(ax, ay, cx, cy, dx, dy), _pt_seg(bx, by, cx, cy, dx, dy),
               _pt_seg(cx, cy, ax, ay, bx, by), _pt_seg(dx, dy, ax, ay, bx, by))


@njit(cache=True, inline="always")
def _pt_seg(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    """Distance (m) from the point ``p`` to the segment ``a-b``."""
    ux, uy = bx - ax, by - ay
    wx, wy = px - ax, py - ay
    den = ux * ux + uy * uy
    t = (wx * ux + wy * uy) / den if den > 0.0 else 0.0
    t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
    ex, ey = wx - t * ux, wy - t * uy
    return math.sqrt(ex * ex + ey * ey)


@njit(cache=True)
def _clip(pu: np.ndarray, pv: np.ndarray, m: int, ou: np.ndarray, ov: np.ndarray, axis: int, sign: float,
          lim: float) -> int:
    """One Sutherland-Hodgman stage: the ring ``pu, pv`` (``m`` vertices) clipped to the half-plane
    ``sign * (u if axis == 0 else v) <= lim``, written into ``ou, ov``; returns its vertex count."""
    n = 0
    qu, qv = pu[m - 1], pv[m - 1]
    wq = sign * (qu if axis == 0 else qv)
    for j in range(m):
        cu, cv = pu[j], pv[j]
        wc = sign * (cu if axis == 0 else cv)
        if (wc <= lim) != (wq <= lim):  # the edge crosses the line: its point on the line
            t = (lim - wq) / (wc - wq)
            if axis == 0:
                ou[n], ov[n] = sign * lim, qv + t * (cv - qv)
            else:
                ou[n], ov[n] = qu + t * (cu - qu), sign * lim
            n += 1
        if wc <= lim:
            ou[n], ov[n] = cu, cv
            n += 1
        qu, qv, wq = cu, cv, wc
    return n


@njit(cache=True)
def box_overlap(xs: np.ndarray, ys: np.ndarray, i0: int, i1: int, x: float, y: float, cos_yaw: float,
                       sin_yaw: float, hl: float, hw: float) -> tuple[float, float, bool]:
    """Overlap of the ring ``xs[i0:i1], ys[i0:i1]`` with a box, and their clearance.

    Parameters
    ----------
    xs, ys : numpy.ndarray of float
        Ring vertices (m), not closed (the first vertex is not repeated).
    i0, i1 : int
        The ring's slice (at least 3 vertices).
    x, y : float
        The box's centre (m).
    cos_yaw, sin_yaw : float
        Its heading's cosine and sine.
    hl, hw : float
        Its half length (along the heading) and half width (m).

    Returns
    -------
    area : float
        Area (m^2) of the region the ring encloses within the box.
    gap : float
        Distance (m) between the ring and the box's boundary: 0 when they touch or cross.
    inner : bool
        The ring's first vertex lies strictly inside the box (with ``gap > 0``: the whole ring does).
    """
    m = i1 - i0
    cap = 2 * m + 8
    au, av = np.empty(cap), np.empty(cap)
    bu, bv = np.empty(cap), np.empty(cap)
    for j in range(m):
        dx, dy = xs[i0 + j] - x, ys[i0 + j] - y
        au[j] = dx * cos_yaw + dy * sin_yaw
        av[j] = dy * cos_yaw - dx * sin_yaw
    # the clearance: ring edges against the box's four sides (edges farther than the best so far skipped)
    gap = math.inf
    cu = (hl, -hl, -hl, hl)
    cv = (hw, hw, -hw, -hw)
    for j in range(m):
        k = j + 1 if j + 1 < m else 0
        pu, pv, qu, qv = au[j], av[j], au[k], av[k]
        lo_u, hi_u = min(pu, qu), max(pu, qu)
        lo_v, hi_v = min(pv, qv), max(pv, qv)
        if lo_u - hl >= gap or -hl - hi_u >= gap or lo_v - hw >= gap or -hw - hi_v >= gap:
            continue
        if -hl + gap <= lo_u and hi_u <= hl - gap and -hw + gap <= lo_v and hi_v <= hw - gap:
            continue  # deep inside the box
        for q in range(4):
            r = q + 1 if q < 3 else 0
            d = _seg_seg(pu, pv, qu, qv, cu[q], cv[q], cu[r], cv[r])
            if d < gap:
                gap = d
        if gap == 0.0:
            break
    inner = abs(au[0]) < hl and abs(av[0]) < hw
    # the area: the ring clipped by x <= hl, -x <= hl, y <= hw, -y <= hw
    n = _clip(au, av, m, bu, bv, 0, 1.0, hl)
    if n > 0:
        n = _clip(bu, bv, n, au, av, 0, -1.0, hl)
    if n > 0:
        n = _clip(au, av, n, bu, bv, 1, 1.0, hw)
    if n > 0:
        n = _clip(bu, bv, n, au, av, 1, -1.0, hw)
    twice = 0.0
    for j in range(n):
        k = j + 1 if j + 1 < n else 0
        twice += au[j] * av[k] - au[k] * av[j]
    return 0.5 * abs(twice), gap, inner
