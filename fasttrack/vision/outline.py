"""Projected outlines of the body's truncated elliptical cones (DESIGN §7).

A cone (rows of :func:`fasttrack.body.kinematics.cones`: proximal centre p0, distal centre p1,
unit cross-section axes u, v) with semi-axes (a0, b0, a1, b1) has the end ellipses

    E_e(φ) = p_e + κ a_e cos φ · u + κ b_e sin φ · v,     e ∈ {0, 1},  φ_k = 2πk / M,

sampled at M points each. κ = sqrt(2π / (M sin(2π/M))) makes each inscribed M-gon's area equal to
its ellipse's (κ = 1.054 for M = 8), so that silhouettes are not biased small. The projected outline
of the cone is the convex hull of the 2M projected points (counter-clockwise in (u, v), i.e.
positive shoelace area Σ u_i v_{i+1} − u_{i+1} v_i): Andrew's monotone chain in general
(:func:`convex_hull`), and a linear-time merge of the two convex end polygons when they are
separated along the cone's projected axis (:func:`two_polygon_hull`, the common case; the same
polygon). All 2M points must be in front of the camera (z_c > NEAR_PLANE_MM); otherwise the cone
has no outline (vertex count −1).

The *long sides* of an outline are the hull edges joining a point of one end ellipse to a point
of the other (the "bridges"); the two longest are kept for chamfer edge sampling, at the points
``q0 + t (q1 − q0)``, ``t = (k + ½)/K``, k = 0 … K−1.

Size rule (optional): a cone whose pixel radius ρ = max_e f·max(a_e, b_e)/z_e is below a threshold
is sampled with fewer points per ellipse (:func:`cone_pixel_radius`; κ follows the count).

Speed notes (measured, kept): the sample loops have no branch, early exit or floating-point
reduction and divide without a zero check, so LLVM vectorises them; the hot helpers are inlined
(``inline="always"``) or have a single exit, so that no reference counting is left in the
kernels' loops.

* :func:`convex_hull`, :func:`split_hull`, :func:`two_polygon_hull` — serial njit hull workers.
* :func:`project_cone` — serial njit worker: the 2M projected samples of one cone.
* :func:`cone_pixel_radius` — serial njit worker: the size rule's ρ of one cone.
* :func:`cone_hull` — serial njit worker: one cone, one packed camera → hull vertices, end labels
  (the likelihood kernel calls project_cone and split_hull itself).
* :func:`long_sides`, :func:`bridge_sides` — serial njit workers: the two longest bridges of a
  hull (of any hull; of a split_hull one, from its n_A).
* :func:`outline_kernel` — parallel driver over particles for one camera.
* :func:`ellipse_tables` — the checked sample tables of the size rule.
* :func:`cone_outlines` — public: validates and returns an :class:`Outlines`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import prange

from .._jit import njit, pjit
from ..errors import InputError
from .camera import Camera, distort
from .project import (ALPHA, CX, CY, DISTORTED, FX, FY, K1, K2, K3, P1, P2, camera_point, camera_vector,
                      pack_camera)
from .settings import COORD_LIMIT, HULL_TOL, NEAR_PLANE_MM


def ellipse_table(M: int) -> tuple[np.ndarray, np.ndarray]:
    """(κ cos φ_k, κ sin φ_k), k = 0 … M−1, with the area-preserving factor κ (module docstring)."""
    M = int(M)
    if M < 3:
        raise InputError(f"ellipse samples: need at least 3 points per ellipse, got {M}")
    kappa = math.sqrt(2.0 * math.pi / (M * math.sin(2.0 * math.pi / M)))
    phi = 2.0 * np.pi * np.arange(M) / M
    return np.ascontiguousarray(kappa * np.cos(phi)), np.ascontiguousarray(kappa * np.sin(phi))


def ellipse_tables(ellipse_samples: int, small_cone_px: float = 0.0, small_cone_samples: int = 4,
                   keypath: str = "") -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """Checked inputs of the size rule: (cos, sin) tables of ``ellipse_samples`` and of
    ``small_cone_samples`` points (:func:`ellipse_table`) and small_cone_px as a float. One-line
    errors name the setting under ``keypath`` (e.g. "likelihood.")."""
    cosp, sinp = ellipse_table(ellipse_samples)
    cosq, sinq = ellipse_table(small_cone_samples)
    small_px = float(small_cone_px)
    if not small_px >= 0.0:
        raise InputError(f"{keypath}small_cone_px: expected a pixel radius >= 0, got {small_cone_px}")
    if small_px > 0.0 and cosq.shape[0] > cosp.shape[0]:
        raise InputError(f"{keypath}small_cone_samples ({small_cone_samples}) must not exceed ellipse_samples "
                         f"({ellipse_samples}); lower it or set small_cone_px: 0")
    return cosp, sinp, cosq, sinq, small_px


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


@njit(inline="always")
def _pixel(x, y, fx, fy, alpha, ccx, ccy):
    """Pixel (u, v) of normalised image coordinates (x, y), as project.image_point, clamped to ±COORD_LIMIT."""
    u = fx * (x + alpha * y) + ccx
    v = fy * y + ccy
    return min(max(u, -COORD_LIMIT), COORD_LIMIT), min(max(v, -COORD_LIMIT), COORD_LIMIT)


@njit(error_model="numpy", inline="always")
def project_cone(cones_p, s, radii, cam, cosp, sinp, px, py):
    """Project the 2M end-ellipse samples of cone ``cones_p[s]`` (4,3), semi-axes ``radii[s]``,
    through packed camera ``cam`` into px, py (end 0 first).

    Returns 2M, or −1 if a sample is not in front of the camera (z_c ≤ NEAR_PLANE_MM; px, py are
    then meaningless). The undistorted and distorted cameras have separate sample loops, each
    computing sample k of both ends, with no branch, no early exit and no floating-point
    reduction, so that LLVM vectorises them even for a small M (``error_model="numpy"``: 1/z_c
    needs no zero-division check; a sample with z_c = 0 counts as behind; one loop with the
    distortion under a loop-invariant branch measured 1.65x slower on pinhole cameras: LLVM does not
    unswitch it). (Whole arrays and
    indices are passed, not per-cone views: creating views in the innermost loop costs
    reference counting.)
    """
    M = cosp.shape[0]
    us = np.uint64(s)                       # unsigned indices: no wrap-around arithmetic
    # camera parameters as scalars (loads hoisted out of the sample loops: the stores to px, py
    # could otherwise alias them)
    fx = cam[FX]
    fy = cam[FY]
    ccx = cam[CX]
    ccy = cam[CY]
    alpha = cam[ALPHA]
    distorted = cam[DISTORTED] != 0.0
    k1 = cam[K1]
    k2 = cam[K2]
    p1 = cam[P1]
    p2 = cam[P2]
    k3 = cam[K3]
    # camera coordinates of the axes R u, R v and of the centres R p + T
    ux, uy, uz = camera_vector(cam, cones_p[us, 2, 0], cones_p[us, 2, 1], cones_p[us, 2, 2])
    vx, vy, vz = camera_vector(cam, cones_p[us, 3, 0], cones_p[us, 3, 1], cones_p[us, 3, 2])
    # both ends' terms a_e R u, b_e R v and centres R p_e + T; one loop computes sample k of both
    # ends (2M samples in M iterations, so that a small M still fills the vector lanes)
    c0x, c0y, c0z = camera_point(cam, cones_p[us, 0, 0], cones_p[us, 0, 1], cones_p[us, 0, 2])
    c1x, c1y, c1z = camera_point(cam, cones_p[us, 1, 0], cones_p[us, 1, 1], cones_p[us, 1, 2])
    a0 = radii[us, 0]
    b0 = radii[us, 1]
    a1 = radii[us, 2]
    b1 = radii[us, 3]
    a0x = a0 * ux
    a0y = a0 * uy
    a0z = a0 * uz
    b0x = b0 * vx
    b0y = b0 * vy
    b0z = b0 * vz
    a1x = a1 * ux
    a1y = a1 * uy
    a1z = a1 * uz
    b1x = b1 * vx
    b1y = b1 * vy
    b1z = b1 * vz
    nbad = 0
    if not distorted:
        for k in range(M):
            c = cosp[np.uint64(k)]
            sn = sinp[np.uint64(k)]
            xc = c0x + c * a0x + sn * b0x
            yc = c0y + c * a0y + sn * b0y
            zc = c0z + c * a0z + sn * b0z
            xd = c1x + c * a1x + sn * b1x
            yd = c1y + c * a1y + sn * b1y
            zd = c1z + c * a1z + sn * b1z
            nbad += (zc <= NEAR_PLANE_MM) + (zd <= NEAR_PLANE_MM)
            iz = 1.0 / zc
            px[np.uint64(k)], py[np.uint64(k)] = _pixel(xc * iz, yc * iz, fx, fy, alpha, ccx, ccy)
            iz = 1.0 / zd
            px[np.uint64(M + k)], py[np.uint64(M + k)] = _pixel(xd * iz, yd * iz, fx, fy, alpha, ccx, ccy)
    else:
        for k in range(M):
            c = cosp[np.uint64(k)]
            sn = sinp[np.uint64(k)]
            xc = c0x + c * a0x + sn * b0x
            yc = c0y + c * a0y + sn * b0y
            zc = c0z + c * a0z + sn * b0z
            xd = c1x + c * a1x + sn * b1x
            yd = c1y + c * a1y + sn * b1y
            zd = c1z + c * a1z + sn * b1z
            nbad += (zc <= NEAR_PLANE_MM) + (zd <= NEAR_PLANE_MM)
            iz = 1.0 / zc
            x, y = distort(xc * iz, yc * iz, k1, k2, p1, p2, k3)
            px[np.uint64(k)], py[np.uint64(k)] = _pixel(x, y, fx, fy, alpha, ccx, ccy)
            iz = 1.0 / zd
            x, y = distort(xd * iz, yd * iz, k1, k2, p1, p2, k3)
            px[np.uint64(M + k)], py[np.uint64(M + k)] = _pixel(x, y, fx, fy, alpha, ccx, ccy)
    return -1 if nbad > 0 else 2 * M


@njit
def cone_hull(cones_p, s, radii, cam, cosp, sinp, px, py, order, hx, hy, hidx, base):
    """Outline of cone ``cones_p[s]`` in packed camera ``cam``: :func:`project_cone`, then
    :func:`two_polygon_hull` into hx, hy, hidx from ``base`` (hidx ≥ M ⇔ distal end).

    Returns the vertex count, or −1 if a sample is not in front of the camera.
    """
    if project_cone(cones_p, s, radii, cam, cosp, sinp, px, py) < 0:
        return -1
    return two_polygon_hull(px, py, cosp.shape[0], order, hx, hy, hidx, base, cam[DISTORTED] != 0.0)


@njit
def cone_pixel_radius(cones_p, s, radii, cam):
    """Pixel radius ρ of cone ``cones_p[s]`` in packed camera ``cam``: the larger over its ends of
    ρ_e = f · max(a_e, b_e) / z_e (f = max(f_x, f_y), z_e the camera depth of the end centre;
    distortion ignored), or +inf if an end centre is not in front (z_e ≤ NEAR_PLANE_MM).

    The size rule of :class:`~fasttrack.vision.settings.LikelihoodSettings.small_cone_px`
    (a cone with ρ < small_cone_px is outlined with small_cone_samples points per ellipse).
    """
    f = max(cam[FX], cam[FY])
    rho = 0.0
    for e in range(2):
        _, _, z = camera_point(cam, cones_p[s, e, 0], cones_p[s, e, 1], cones_p[s, e, 2])
        r = f * max(radii[s, 2 * e], radii[s, 2 * e + 1]) / z if z > NEAR_PLANE_MM else np.inf
        rho = max(rho, r)
    return rho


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


@pjit
def outline_kernel(cones, radii, cam, cosp, sinp, cosq, sinq, small_px, hulls, nverts, hidx, sides, nsides,
                   samples):
    """Outlines of cones (P,S,4,3) in one camera → hulls (P,S,2M,2), nverts (P,S), hidx (P,S,2M),
    sides (P,S,2,4), nsides (P,S), samples (P,S) (points per ellipse used); one particle per
    prange item. A cone with :func:`cone_pixel_radius` < small_px uses the table (cosq, sinq)."""
    P = cones.shape[0]
    S = cones.shape[1]
    M = max(cosp.shape[0], cosq.shape[0])
    V = 2 * M + 1
    for p in prange(P):
        px = np.empty(2 * M)
        py = np.empty(2 * M)
        order = np.empty(2 * M, dtype=np.int64)
        hx = np.empty(V)
        hy = np.empty(V)
        hi = np.empty(V, dtype=np.int64)
        sd = np.zeros((2, 4))
        cp = cones[p]
        for s in range(S):
            small = small_px > 0.0 and cone_pixel_radius(cp, s, radii, cam) < small_px
            tc = cosq if small else cosp
            ts = sinq if small else sinp
            Mc = tc.shape[0]
            n = cone_hull(cp, s, radii, cam, tc, ts, px, py, order, hx, hy, hi, 0)
            nverts[p, s] = n
            samples[p, s] = Mc
            nsides[p, s] = 0
            for i in range(2 * cosp.shape[0]):
                hulls[p, s, i, 0] = hx[i] if i < n else np.nan
                hulls[p, s, i, 1] = hy[i] if i < n else np.nan
                hidx[p, s, i] = hi[i] if i < n else -1
            m = long_sides(hx, hy, hi, 0, n, Mc, sd) if n > 0 else 0
            nsides[p, s] = m
            for q in range(2):
                for r in range(4):
                    sides[p, s, q, r] = sd[q, r] if q < m else np.nan


@dataclass(frozen=True)
class Outlines:
    """Projected cone outlines in one camera.

    hulls (P,S,2M,2) pixel vertices, counter-clockwise, NaN beyond ``nverts``; nverts (P,S)
    (−1: the cone is not in front of the camera); ends (P,S,2M) int8 end ellipse (0 proximal,
    1 distal) of each vertex, −1 beyond nverts; sides (P,S,2,2,2) the two longest long sides
    [side, endpoint, (u, v)], NaN where absent; nsides (P,S); samples (P,S) the points per end
    ellipse each cone was outlined with (M, or the small-cone count).
    """
    hulls: np.ndarray
    nverts: np.ndarray
    ends: np.ndarray
    sides: np.ndarray
    nsides: np.ndarray
    samples: np.ndarray

    def polygon(self, p: int, s: int) -> np.ndarray:
        """Vertices (n, 2) of particle p's segment s (empty when it has none)."""
        n = max(int(self.nverts[p, s]), 0)
        return self.hulls[p, s, :n]


def check_cones(cones, radii) -> tuple[np.ndarray, np.ndarray]:
    """Validate and convert cones (P,S,4,3) and radii (S,4) to C-contiguous float64."""
    c = np.asarray(cones, dtype=np.float64)
    if c.ndim == 3:
        c = c[None]
    if c.ndim != 4 or c.shape[2:] != (4, 3):
        raise InputError(f"cones: expected shape (P, 15, 4, 3) (rows p0, p1, u, v), got {np.shape(cones)}")
    r = np.asarray(radii, dtype=np.float64)
    if r.shape != (c.shape[1], 4):
        raise InputError(f"radii: expected shape ({c.shape[1]}, 4) = (a0, b0, a1, b1), got {r.shape}")
    if np.any(~(r >= 0)):
        raise InputError("radii: semi-axes must be non-negative numbers")
    return np.ascontiguousarray(c), np.ascontiguousarray(r)


def cone_outlines(cones, radii, camera: Camera, ellipse_samples: int = 8, small_cone_px: float = 0.0,
                  small_cone_samples: int = 4) -> Outlines:
    """Outlines of cones (P,15,4,3) with radii (15,4) in ``camera`` (see :class:`Outlines`).

    A cone whose :func:`cone_pixel_radius` is below ``small_cone_px`` (0: none) is outlined with
    ``small_cone_samples`` points per end ellipse instead of ``ellipse_samples`` (at most as many).
    """
    c, r = check_cones(cones, radii)
    cosp, sinp, cosq, sinq, small_px = ellipse_tables(ellipse_samples, small_cone_px, small_cone_samples)
    M = cosp.shape[0]
    P, S = c.shape[:2]
    hulls = np.empty((P, S, 2 * M, 2))
    nverts = np.empty((P, S), dtype=np.int64)
    hidx = np.empty((P, S, 2 * M), dtype=np.int64)
    sides = np.empty((P, S, 2, 4))
    nsides = np.empty((P, S), dtype=np.int64)
    samples = np.empty((P, S), dtype=np.int64)
    outline_kernel(c, r, pack_camera(camera), cosp, sinp, cosq, sinq, small_px, hulls, nverts, hidx,
                   sides, nsides, samples)
    ends = np.where(hidx < 0, -1, hidx >= samples[:, :, None]).astype(np.int8)
    return Outlines(hulls=hulls, nverts=nverts, ends=ends, sides=sides.reshape(P, S, 2, 2, 2), nsides=nsides,
                    samples=samples)
