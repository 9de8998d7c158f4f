"""Projected outlines of the body's truncated elliptical cones (DESIGN §7).

A cone (rows of :func:`fasttrack.body.kinematics.cones`: proximal centre p0, distal centre p1,
unit cross-section axes u, v) with semi-axes (a0, b0, a1, b1) has the end ellipses

    E_e(φ) = p_e + κ a_e cos φ · u + κ b_e sin φ · v,     e ∈ {0, 1},  φ_k = 2πk / M,

sampled at M points each. κ = sqrt(2π / (M sin(2π/M))) makes each inscribed M-gon's area equal to
its ellipse's (κ = 1.054 for M = 8), so that silhouettes are not biased small. The projected outline
of the cone is the convex hull of the 2M projected points, computed by Andrew's monotone chain
(counter-clockwise in (u, v), i.e. positive shoelace area Σ u_i v_{i+1} − u_{i+1} v_i). All 2M
points must be in front of the camera (z_c > NEAR_PLANE_MM); otherwise the cone has no outline
(vertex count −1).

The *long sides* of an outline are the hull edges joining a point of one end ellipse to a point
of the other (the "bridges"); the two longest are kept for chamfer edge sampling, at the points
``q0 + t (q1 − q0)``, ``t = (k + ½)/K``, k = 0 … K−1.

* :func:`cone_hull` — serial njit worker: one cone, one packed camera → hull vertices, end labels.
* :func:`long_sides` — serial njit worker: the two longest bridges of a hull.
* :func:`outline_kernel` — parallel driver over particles for one camera.
* :func:`cone_outlines` — public: validates and returns an :class:`Outlines`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import prange

from .._jit import njit, pjit
from ..errors import InputError
from .camera import Camera
from .project import camera_point, camera_vector, image_point, pack_camera
from .settings import COORD_LIMIT, HULL_TOL, NEAR_PLANE_MM


def ellipse_table(M: int) -> tuple[np.ndarray, np.ndarray]:
    """(κ cos φ_k, κ sin φ_k), k = 0 … M−1, with the area-preserving factor κ (module docstring)."""
    M = int(M)
    if M < 3:
        raise InputError(f"ellipse samples: need at least 3 points per ellipse, got {M}")
    kappa = math.sqrt(2.0 * math.pi / (M * math.sin(2.0 * math.pi / M)))
    phi = 2.0 * np.pi * np.arange(M) / M
    return np.ascontiguousarray(kappa * np.cos(phi)), np.ascontiguousarray(kappa * np.sin(phi))


@njit
def _cross(ox, oy, ax, ay, bx, by):
    """z of (a − o) × (b − o); > 0 for a left (counter-clockwise) turn."""
    return (ax - ox) * (by - oy) - (ay - oy) * (bx - ox)


@njit
def convex_hull(px, py, n, order, hx, hy, hidx):
    """Andrew's monotone chain of points (px, py)[:n] → hull (hx, hy)[:h], source indices hidx[:h].

    Counter-clockwise (positive shoelace area), no repeated first vertex, collinear points dropped.
    ``order`` (≥ n ints) is scratch; hx, hy, hidx need room for n + 1 entries. Returns h.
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
            if h == 0 or px[k] != hx[h - 1] or py[k] != hy[h - 1]:
                hx[h] = px[k]
                hy[h] = py[k]
                hidx[h] = k
                h += 1
        return h
    # lower chain, then upper chain; the last two hull vertices are kept in (ax, ay), (bx, by)
    hx[0] = px[order[0]]
    hy[0] = py[order[0]]
    hidx[0] = order[0]
    h = 1
    ax = 0.0
    ay = 0.0
    bx = hx[0]
    by = hy[0]
    for i in range(1, n):                  # lower chain
        k = order[i]
        x = px[k]
        y = py[k]
        while h >= 2 and (bx - ax) * (y - ay) - (by - ay) * (x - ax) <= 0.0:
            h -= 1
            bx = ax
            by = ay
            if h >= 2:
                ax = hx[h - 2]
                ay = hy[h - 2]
        hx[h] = x
        hy[h] = y
        hidx[h] = k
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
                ax = hx[h - 2]
                ay = hy[h - 2]
        hx[h] = x
        hy[h] = y
        hidx[h] = k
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


@njit
def _support(px, py, base, M, nx, ny):
    """Index k < M of the polygon vertex (px, py)[base + k] farthest in direction (nx, ny)."""
    best = 0
    bv = px[base] * nx + py[base] * ny
    for k in range(1, M):
        v = px[base + k] * nx + py[base + k] * ny
        if v > bv:
            bv = v
            best = k
    return best


@njit
def _tangent(px, py, M, ba, sa, bb, sb, i, j):
    """Walk the line P_i → Q_j (P at base ba, Q at base bb, orientation steps sa, sb = ±1) until the
    neighbours of both touching vertices lie on its left; returns (i, j, converged)."""
    for _ in range(4 * M):
        moved = False
        x0 = px[ba + i]
        y0 = py[ba + i]
        x1 = px[bb + j]
        y1 = py[bb + j]
        k = _wrap(i + sa, M)
        if _cross(x0, y0, x1, y1, px[ba + k], py[ba + k]) < 0.0:
            i = k
            moved = True
        else:
            k = _wrap(i - sa, M)
            if _cross(x0, y0, x1, y1, px[ba + k], py[ba + k]) < 0.0:
                i = k
                moved = True
        x0 = px[ba + i]
        y0 = py[ba + i]
        k = _wrap(j + sb, M)
        if _cross(x0, y0, x1, y1, px[bb + k], py[bb + k]) < 0.0:
            j = k
            moved = True
        else:
            k = _wrap(j - sb, M)
            if _cross(x0, y0, x1, y1, px[bb + k], py[bb + k]) < 0.0:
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


@njit
def two_polygon_hull(px, py, M, order, hx, hy, hidx):
    """Convex hull of two convex M-gons (px, py)[0:M] and [M:2M] (each in cyclic order, either sense).

    Finds the two bridges (common supporting lines) by a tangent walk from the vertices extreme
    across the centre line, checks that each supports all 2M points, and concatenates the
    polygons' outer arcs (counter-clockwise). Falls back to :func:`convex_hull` when a polygon is
    degenerate or contains the other. Same outputs as :func:`convex_hull` (except that collinear
    vertices on the arcs are kept).
    """
    n = 2 * M
    area0 = 0.0
    area1 = 0.0
    cx0 = 0.0
    cy0 = 0.0
    cx1 = 0.0
    cy1 = 0.0
    for k in range(M):
        k1 = k + 1 if k + 1 < M else 0
        area0 += px[k] * py[k1] - px[k1] * py[k]
        area1 += px[M + k] * py[M + k1] - px[M + k1] * py[M + k]
        cx0 += px[k]
        cy0 += py[k]
        cx1 += px[M + k]
        cy1 += py[M + k]
    dx = (cx1 - cx0) / M
    dy = (cy1 - cy0) / M
    if area0 == 0.0 or area1 == 0.0 or (dx == 0.0 and dy == 0.0):
        return convex_hull(px, py, n, order, hx, hy, hidx)
    s0 = 1 if area0 > 0.0 else -1
    s1 = 1 if area1 > 0.0 else -1
    # bridge A_i → B_j on the right of the centre line, bridge B_k → A_l on its left
    i = _support(px, py, 0, M, dy, -dx)
    j = _support(px, py, M, M, dy, -dx)
    i, j, ok1 = _tangent(px, py, M, 0, s0, M, s1, i, j)
    k = _support(px, py, M, M, -dy, dx)
    l = _support(px, py, 0, M, -dy, dx)
    k, l, ok2 = _tangent(px, py, M, M, s1, 0, s0, k, l)
    if not (ok1 and ok2 and _supports_all(px, py, n, px[i], py[i], px[M + j], py[M + j])
            and _supports_all(px, py, n, px[M + k], py[M + k], px[l], py[l])):
        return convex_hull(px, py, n, order, hx, hy, hidx)
    # arcs of A from l to i and of B from j to k; a reflex turn (strong distortion) → general hull
    h = 0
    m = l
    for _ in range(M):
        hx[h] = px[m]
        hy[h] = py[m]
        hidx[h] = m
        h += 1
        if m == i:
            break
        m = _wrap(m + s0, M)
    m = j
    for _ in range(M):
        hx[h] = px[M + m]
        hy[h] = py[M + m]
        hidx[h] = M + m
        h += 1
        if m == k:
            break
        m = _wrap(m + s1, M)
    for q in range(h):
        q1 = q + 1 if q + 1 < h else 0
        q2 = q1 + 1 if q1 + 1 < h else 0
        if _cross(hx[q], hy[q], hx[q1], hy[q1], hx[q2], hy[q2]) < 0.0:
            return convex_hull(px, py, n, order, hx, hy, hidx)
    return h


@njit
def cone_hull(cone, radii, cam, cosp, sinp, px, py, order, hx, hy, hidx):
    """Outline of one cone (4,3) with radii (4,) in packed camera ``cam`` (module docstring).

    Writes the 2M projected samples to px, py (end 0 first), the hull to hx, hy with source indices
    hidx (index ≥ M ⇔ distal end). Returns the vertex count, or −1 if a sample is not in front of
    the camera.
    """
    M = cosp.shape[0]
    # camera coordinates of the centres and of the axes (R p + T, R u, R v)
    ux, uy, uz = camera_vector(cam, cone[2, 0], cone[2, 1], cone[2, 2])
    vx, vy, vz = camera_vector(cam, cone[3, 0], cone[3, 1], cone[3, 2])
    for e in range(2):
        a = radii[2 * e]
        b = radii[2 * e + 1]
        cx, cy, cz = camera_point(cam, cone[e, 0], cone[e, 1], cone[e, 2])
        for k in range(M):
            ca = a * cosp[k]
            sb = b * sinp[k]
            xc = cx + ca * ux + sb * vx
            yc = cy + ca * uy + sb * vy
            zc = cz + ca * uz + sb * vz
            if not (zc > NEAR_PLANE_MM):
                return -1
            u, v = image_point(cam, xc, yc, zc)
            i = e * M + k
            px[i] = min(max(u, -COORD_LIMIT), COORD_LIMIT)
            py[i] = min(max(v, -COORD_LIMIT), COORD_LIMIT)
    return two_polygon_hull(px, py, M, order, hx, hy, hidx)


@njit
def long_sides(hx, hy, hidx, n, M, sides):
    """The two longest hull edges joining the two end ellipses → sides (2, 4) = (x0, y0, x1, y1).

    Returns how many were found (0, 1 or 2); the longer one is ``sides[0]``.
    """
    best0 = -1.0
    best1 = -1.0
    found = 0
    for i in range(n):
        j = i + 1 if i + 1 < n else 0
        if (hidx[i] >= M) != (hidx[j] >= M):
            dx = hx[j] - hx[i]
            dy = hy[j] - hy[i]
            L = dx * dx + dy * dy
            if L > best0:
                for q in range(4):
                    sides[1, q] = sides[0, q]
                best1 = best0
                best0 = L
                sides[0, 0] = hx[i]
                sides[0, 1] = hy[i]
                sides[0, 2] = hx[j]
                sides[0, 3] = hy[j]
            elif L > best1:
                best1 = L
                sides[1, 0] = hx[i]
                sides[1, 1] = hy[i]
                sides[1, 2] = hx[j]
                sides[1, 3] = hy[j]
            found += 1
    return min(found, 2)


@pjit
def outline_kernel(cones, radii, cam, cosp, sinp, hulls, nverts, hidx, sides, nsides):
    """Outlines of cones (P,S,4,3) in one camera → hulls (P,S,2M,2), nverts (P,S), hidx (P,S,2M),
    sides (P,S,2,4), nsides (P,S); one particle per prange item."""
    P = cones.shape[0]
    S = cones.shape[1]
    M = cosp.shape[0]
    for p in prange(P):
        px = np.empty(2 * M)
        py = np.empty(2 * M)
        order = np.empty(2 * M, dtype=np.int64)
        hx = np.empty(2 * M + 1)
        hy = np.empty(2 * M + 1)
        hi = np.empty(2 * M + 1, dtype=np.int64)
        sd = np.zeros((2, 4))
        for s in range(S):
            n = cone_hull(cones[p, s], radii[s], cam, cosp, sinp, px, py, order, hx, hy, hi)
            nverts[p, s] = n
            nsides[p, s] = 0
            for i in range(2 * M):
                hulls[p, s, i, 0] = hx[i] if i < n else np.nan
                hulls[p, s, i, 1] = hy[i] if i < n else np.nan
                hidx[p, s, i] = hi[i] if i < n else -1
            if n > 0:
                m = long_sides(hx, hy, hi, n, M, sd)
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
    [side, endpoint, (u, v)], NaN where absent; nsides (P,S).
    """
    hulls: np.ndarray
    nverts: np.ndarray
    ends: np.ndarray
    sides: np.ndarray
    nsides: np.ndarray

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


def cone_outlines(cones, radii, camera: Camera, ellipse_samples: int = 8) -> Outlines:
    """Outlines of cones (P,15,4,3) with radii (15,4) in ``camera`` (see :class:`Outlines`)."""
    c, r = check_cones(cones, radii)
    cosp, sinp = ellipse_table(ellipse_samples)
    M = cosp.shape[0]
    P, S = c.shape[:2]
    hulls = np.empty((P, S, 2 * M, 2))
    nverts = np.empty((P, S), dtype=np.int64)
    hidx = np.empty((P, S, 2 * M), dtype=np.int64)
    sides = np.empty((P, S, 2, 4))
    nsides = np.empty((P, S), dtype=np.int64)
    outline_kernel(c, r, pack_camera(camera), cosp, sinp, hulls, nverts, hidx, sides, nsides)
    ends = np.where(hidx < 0, -1, hidx >= M).astype(np.int8)
    return Outlines(hulls=hulls, nverts=nverts, ends=ends, sides=sides.reshape(P, S, 2, 2, 2), nsides=nsides)
