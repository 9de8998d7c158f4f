"""Convex hulls of projected cone samples and their long sides (serial njit workers of the outline
kernel, fasttrack.vision.outline).

The outline of a cone is the convex hull of its 2M projected points, counter-clockwise in (u, v)
(positive shoelace area Σ u_i v_{i+1} − u_{i+1} v_i): Andrew's monotone chain in general
(:func:`convex_hull`), and a linear-time merge of the two convex end polygons when they are
separated along the cone's projected axis (:func:`split_hull`, :func:`two_polygon_hull`, the
common case; the same polygon).

The *long sides* of an outline are the hull edges joining a point of one end ellipse to a point
of the other (the "bridges"); the two longest are kept for chamfer edge sampling
(:func:`long_sides` of any hull, :func:`bridge_sides` of a split_hull one, from its n_A).

Speed notes (measured, kept): the loops have no floating-point reduction, and the hot helpers are
inlined (``inline="always"``) or have a single exit, so that no reference counting is left in the
kernels' loops.
"""
from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from .settings import HULL_TOL


@njit
def _cross(ox, oy, ax, ay, bx, by):
    """z of (a − o) × (b − o); > 0 for a left (counter-clockwise) turn."""
    return (ax - ox) * (by - oy) - (ay - oy) * (bx - ox)


@njit
def convex_hull(px, py, n, order, hx, hy, hidx, base):
    """Andrew's monotone chain of points (px, py)[:n] → hull (hx, hy)[base:base+h], source indices hidx.

    Counter-clockwise (positive shoelace area), no repeated first vertex, collinear points dropped.
    ``order`` (≥ n ints) is scratch; hx, hy, hidx need room for n + 1 entries after ``base``.
    Returns h.
    """
    # insertion sort of indices by (x, y)
    for i in range(n):
        order[i] = i
    for i in range(1, n):
        k = order[i]
        kx = px[k]
        ky = py[k]
        j = i - 1
        while j >= 0 and (px[order[j]] > kx or (px[order[j]] == kx and py[order[j]] > ky)):
            order[j + 1] = order[j]
            j -= 1
        order[j + 1] = k
    if n < 3:
        h = 0
        for i in range(n):
            k = order[i]
            if h == 0 or px[k] != hx[base + h - 1] or py[k] != hy[base + h - 1]:
                hx[base + h] = px[k]
                hy[base + h] = py[k]
                hidx[base + h] = k
                h += 1
        return h
    # lower chain, then upper chain; the last two hull vertices are kept in (ax, ay), (bx, by)
    hx[base + 0] = px[order[0]]
    hy[base + 0] = py[order[0]]
    hidx[base + 0] = order[0]
    h = 1
    ax = 0.0
    ay = 0.0
    bx = hx[base + 0]
    by = hy[base + 0]
    for i in range(1, n):                  # lower chain
        k = order[i]
        x = px[k]
        y = py[k]
        while h >= 2 and (bx - ax) * (y - ay) - (by - ay) * (x - ax) <= 0.0:
            h -= 1
            bx = ax
            by = ay
            if h >= 2:
                ax = hx[base + h - 2]
                ay = hy[base + h - 2]
        hx[base + h] = x
        hy[base + h] = y
        hidx[base + h] = k
        h += 1
        ax = bx
        ay = by
        bx = x
        by = y
    lower = h + 1
    for i in range(n - 2, -1, -1):          # upper chain
        k = order[i]
        x = px[k]
        y = py[k]
        while h >= lower and (bx - ax) * (y - ay) - (by - ay) * (x - ax) <= 0.0:
            h -= 1
            bx = ax
            by = ay
            if h >= 2:
                ax = hx[base + h - 2]
                ay = hy[base + h - 2]
        hx[base + h] = x
        hy[base + h] = y
        hidx[base + h] = k
        h += 1
        ax = bx
        ay = by
        bx = x
        by = y
    return h - 1                            # the last point repeats the first


@njit
def _wrap(k, M):
    """k mod M for k ∈ [−M, 2M)."""
    if k >= M:
        return k - M
    if k < 0:
        return k + M
    return k


@njit(inline="always")
def _tangent(px, py, M, ba, sa, bb, sb, i, j):
    """Walk the line P_i → Q_j (P at base ba, Q at base bb, orientation steps sa, sb = ±1) until the
    neighbours of both touching vertices lie on its left; returns (i, j, converged)."""
    for _ in range(4 * M):
        moved = False
        x0 = px[np.uint64(ba + i)]
        y0 = py[np.uint64(ba + i)]
        x1 = px[np.uint64(bb + j)]
        y1 = py[np.uint64(bb + j)]
        k = _wrap(i + sa, M)
        if _cross(x0, y0, x1, y1, px[np.uint64(ba + k)], py[np.uint64(ba + k)]) < 0.0:
            i = k
            moved = True
        else:
            k = _wrap(i - sa, M)
            if _cross(x0, y0, x1, y1, px[np.uint64(ba + k)], py[np.uint64(ba + k)]) < 0.0:
                i = k
                moved = True
        x0 = px[np.uint64(ba + i)]
        y0 = py[np.uint64(ba + i)]
        k = _wrap(j + sb, M)
        if _cross(x0, y0, x1, y1, px[np.uint64(bb + k)], py[np.uint64(bb + k)]) < 0.0:
            j = k
            moved = True
        else:
            k = _wrap(j - sb, M)
            if _cross(x0, y0, x1, y1, px[np.uint64(bb + k)], py[np.uint64(bb + k)]) < 0.0:
                j = k
                moved = True
        if not moved:
            return i, j, True
    return i, j, False


@njit
def _supports_all(px, py, n, x0, y0, x1, y1):
    """True if every point (px, py)[:n] is on the left of (or within HULL_TOL of) the line (x0,y0)→(x1,y1)."""
    dx = x1 - x0
    dy = y1 - y0
    L = math.sqrt(dx * dx + dy * dy)
    if not (L > 0.0):
        return False
    lim = -HULL_TOL * L
    for k in range(n):
        if dx * (py[k] - y0) - dy * (px[k] - x0) < lim:
            return False
    return True


@njit(inline="always")
def split_hull(px, py, M, order, hx, hy, hidx, base, check):
    """(h, n_A): convex hull of two convex M-gons (px, py)[0:M] and [M:2M] (each in cyclic order, either sense).

    Fast path for two convex polygons separated along their centre line d (max_A x·d < min_B x·d,
    the usual case of a cone seen from the side): their hull has exactly two bridges (common
    outer tangents), found by a tangent walk from the vertices extreme across d; the hull is the
    outer arc of each polygon between the bridges (counter-clockwise): n_A vertices of A, then
    h − n_A of B, so that the bridges are the hull edges n_A − 1 → n_A and h − 1 → 0. A pinhole
    camera maps the convex end polygons to convex polygons, so local tangency is global; with
    ``check`` (distorted cameras, whose images may be slightly non-convex) each bridge is verified
    to support all 2M points and the result to be convex. Everything else (overlapping or
    degenerate polygons, an unsettled walk, a failed check) goes to :func:`convex_hull`, with
    n_A = −1. Same polygon as :func:`convex_hull` (collinear vertices on the arcs are kept).
    """
    n = 2 * M
    # orientation (twice the signed areas) and centroids
    area0 = 0.0
    area1 = 0.0
    cx0 = 0.0
    cy0 = 0.0
    cx1 = 0.0
    cy1 = 0.0
    q = M - 1
    for k in range(M):
        area0 += px[np.uint64(q)] * py[np.uint64(k)] - px[np.uint64(k)] * py[np.uint64(q)]
        area1 += px[np.uint64(M + q)] * py[np.uint64(M + k)] - px[np.uint64(M + k)] * py[np.uint64(M + q)]
        cx0 += px[np.uint64(k)]
        cy0 += py[np.uint64(k)]
        cx1 += px[np.uint64(M + k)]
        cy1 += py[np.uint64(M + k)]
        q = k
    dx = (cx1 - cx0) / M
    dy = (cy1 - cy0) / M
    if area0 == 0.0 or area1 == 0.0 or (dx == 0.0 and dy == 0.0):
        return convex_hull(px, py, n, order, hx, hy, hidx, base), -1
    # separation along d (then the hull has exactly two bridges) and the vertices extreme across d:
    # bridge A_i → B_j on the right of d (normal (dy, −dx)), bridge B_k → A_l on its left
    # (the projections t = x·d and q = x·d⊥ of all 2M points first, in a loop LLVM vectorises, into
    # the hull slot as scratch; then the sequential extremes)
    for m in range(n):
        hx[np.uint64(base + m)] = px[np.uint64(m)] * dx + py[np.uint64(m)] * dy
        hy[np.uint64(base + m)] = px[np.uint64(m)] * dy - py[np.uint64(m)] * dx
    tA = -np.inf
    tB = np.inf
    qa_hi = -np.inf
    qa_lo = np.inf
    qb_hi = -np.inf
    qb_lo = np.inf
    i = 0
    j = 0
    k = 0
    l = 0
    for m in range(M):
        tA = max(tA, hx[np.uint64(base + m)])
        tB = min(tB, hx[np.uint64(base + M + m)])
        qa = hy[np.uint64(base + m)]
        qb = hy[np.uint64(base + M + m)]
        if qa > qa_hi:
            qa_hi = qa
            i = m
        if qa < qa_lo:
            qa_lo = qa
            l = m
        if qb > qb_hi:
            qb_hi = qb
            j = m
        if qb < qb_lo:
            qb_lo = qb
            k = m
    if not (tA < tB):
        return convex_hull(px, py, n, order, hx, hy, hidx, base), -1
    s0 = 1 if area0 > 0.0 else -1
    s1 = 1 if area1 > 0.0 else -1
    i, j, ok1 = _tangent(px, py, M, 0, s0, M, s1, i, j)
    k, l, ok2 = _tangent(px, py, M, M, s1, 0, s0, k, l)
    if not (ok1 and ok2):
        return convex_hull(px, py, n, order, hx, hy, hidx, base), -1
    if check and not (_supports_all(px, py, n, px[i], py[i], px[M + j], py[M + j])
                      and _supports_all(px, py, n, px[M + k], py[M + k], px[l], py[l])):
        return convex_hull(px, py, n, order, hx, hy, hidx, base), -1
    # arcs of A from l to i and of B from j to k; (check) a reflex turn → general hull
    h = 0
    m = l
    for _ in range(M):
        hx[np.uint64(base + h)] = px[np.uint64(m)]
        hy[np.uint64(base + h)] = py[np.uint64(m)]
        hidx[np.uint64(base + h)] = m
        h += 1
        if m == i:
            break
        m = _wrap(m + s0, M)
    m = j
    nA = h                                  # vertices on the arc of A; the arc of B follows
    for _ in range(M):
        hx[np.uint64(base + h)] = px[np.uint64(M + m)]
        hy[np.uint64(base + h)] = py[np.uint64(M + m)]
        hidx[np.uint64(base + h)] = M + m
        h += 1
        if m == k:
            break
        m = _wrap(m + s1, M)
    if not check:
        return h, nA
    for q in range(h):
        q1 = q + 1 if q + 1 < h else 0
        q2 = q1 + 1 if q1 + 1 < h else 0
        if _cross(hx[base + q], hy[base + q], hx[base + q1], hy[base + q1], hx[base + q2], hy[base + q2]) < 0.0:
            return convex_hull(px, py, n, order, hx, hy, hidx, base), -1
    return h, nA


@njit(inline="always")
def two_polygon_hull(px, py, M, order, hx, hy, hidx, base, check):
    """Convex hull of two convex M-gons (px, py)[0:M] and [M:2M] → its vertex count h
    (:func:`split_hull` without n_A)."""
    h, _ = split_hull(px, py, M, order, hx, hy, hidx, base, check)
    return h


@njit
def long_sides(hx, hy, hidx, base, n, M, sides):
    """The two longest hull edges joining the two end ellipses → sides (2, 4) = (x0, y0, x1, y1).

    The hull is (hx, hy, hidx)[base:base+n]. Returns how many were found (0, 1 or 2); the longer
    one is ``sides[0]``.
    """
    best0 = -1.0
    best1 = -1.0
    found = 0
    for i in range(n):
        j = i + 1 if i + 1 < n else 0
        if (hidx[base + i] >= M) != (hidx[base + j] >= M):
            x0 = hx[base + i]
            y0 = hy[base + i]
            x1 = hx[base + j]
            y1 = hy[base + j]
            L = (x1 - x0) * (x1 - x0) + (y1 - y0) * (y1 - y0)
            if L > best0:
                for q in range(4):
                    sides[1, q] = sides[0, q]
                best1 = best0
                best0 = L
                sides[0, 0] = x0
                sides[0, 1] = y0
                sides[0, 2] = x1
                sides[0, 3] = y1
            elif L > best1:
                best1 = L
                sides[1, 0] = x0
                sides[1, 1] = y0
                sides[1, 2] = x1
                sides[1, 3] = y1
            found += 1
    return min(found, 2)


@njit
def bridge_sides(hx, hy, base, h, nA, sides):
    """:func:`long_sides` of a :func:`split_hull` outline with n_A ≥ 1 (its only bridges are the
    edges n_A − 1 → n_A and h − 1 → 0, found in this order; the longer goes first, a tie keeps
    the first) → sides (2, 4). Returns 2."""
    i = base + nA - 1
    x0 = hx[i]
    y0 = hy[i]
    x1 = hx[i + 1]
    y1 = hy[i + 1]
    x2 = hx[base + h - 1]
    y2 = hy[base + h - 1]
    x3 = hx[base]
    y3 = hy[base]
    L0 = (x1 - x0) * (x1 - x0) + (y1 - y0) * (y1 - y0)
    L1 = (x3 - x2) * (x3 - x2) + (y3 - y2) * (y3 - y2)
    q = 1 if L1 > L0 else 0
    sides[q, 0] = x0
    sides[q, 1] = y0
    sides[q, 2] = x1
    sides[q, 3] = y1
    sides[1 - q, 0] = x2
    sides[1 - q, 1] = y2
    sides[1 - q, 2] = x3
    sides[1 - q, 3] = y3
    return 2
