"""Projected outlines of the body's truncated elliptical cones (DESIGN §7).

A cone (rows of :func:`fasttrack.body.kinematics.cones`: proximal centre p0, distal centre p1,
unit cross-section axes u, v) with semi-axes (a0, b0, a1, b1) has the end ellipses

    E_e(φ) = p_e + κ a_e cos φ · u + κ b_e sin φ · v,     e ∈ {0, 1},  φ_k = 2πk / M,

sampled at M points each. κ = sqrt(2π / (M sin(2π/M))) makes each inscribed M-gon's area equal to
its ellipse's (κ = 1.054 for M = 8), so that silhouettes are not biased small. The projected outline
of the cone is the convex hull of the 2M projected points (counter-clockwise in (u, v), i.e.
positive shoelace area; the hull workers are in :mod:`fasttrack.vision.hull`). All 2M points must be in front of the camera (z_c > NEAR_PLANE_MM); otherwise the cone
has no outline (vertex count −1).

The *long sides* of an outline are the hull edges joining a point of one end ellipse to a point
of the other (the "bridges", :func:`fasttrack.vision.hull.long_sides`); the two longest are kept for chamfer edge sampling, at the points
``q0 + t (q1 − q0)``, ``t = (k + ½)/K``, k = 0 … K−1.

Size rule (optional): a cone whose pixel radius ρ = max_e f·max(a_e, b_e)/z_e is below a threshold
is sampled with fewer points per ellipse (:func:`cone_pixel_radius`; κ follows the count).

Speed notes (measured, kept): the sample loops have no branch, early exit or floating-point
reduction and divide without a zero check, so LLVM vectorises them; the hot helpers are inlined
(``inline="always"``) or have a single exit, so that no reference counting is left in the
kernels' loops.

* :func:`project_cone` — serial njit worker: the 2M projected samples of one cone.
* :func:`cone_pixel_radius` — serial njit worker: the size rule's ρ of one cone.
* :func:`cone_hull` — serial njit worker: one cone, one packed camera → hull vertices, end labels
  (the likelihood kernel calls project_cone and split_hull itself).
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
# split_hull and bridge_sides are re-exported for the likelihood kernel (fasttrack.vision.likelihood)
from .hull import bridge_sides, long_sides, split_hull, two_polygon_hull  # noqa: F401
from .project import (ALPHA, CX, CY, DISTORTED, FX, FY, K1, K2, K3, P1, P2, camera_point, camera_vector,
                      pack_camera)
from .settings import COORD_LIMIT, NEAR_PLANE_MM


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
