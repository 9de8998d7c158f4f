"""Cameras' undistorted pixel rays and the ray / solid intersections of the studio renderer.

Notation (world: Z up, mm). Camera c has centre o and, for every pixel (u, v),
a unit ray d(u, v) = normalise(Rᵀ [x, y, 1]) where (x, y) are the *undistorted*
normalised coordinates of the pixel (:func:`fasttrack.vision.camera.pixel_rays`, which inverts
the camera's distortion by Newton's method to a checked residual), so that
``camera.project(o + s d(u, v)) == (u, v)`` for every s > 0: the lens
distortion of the image is exactly the camera's.

:class:`CameraView` holds the rays and gives each solid's screen rectangle (the distorted image
of the pinhole bounding rectangle of its bounding box, padded); the serial njit workers
(:func:`_hit_capsule`, :func:`_hit_ellipsoid`, :func:`_hit_box`) return the ray depth s of the
first hit (inf on a miss) for the kernels of :mod:`fasttrack.studio.render` and
:mod:`fasttrack.studio.scene`.
"""
from __future__ import annotations

import numpy as np

from .._jit import njit
from ..errors import InputError
from ..vision.camera import Camera, distort_normalized, pixel_rays, undistort


NEAR_MM = 50.0             # a box corner nearer than this to the camera plane: the solid's rectangle is the image
RECT_PAD_PX = 2            # padding of each screen rectangle, pixels
EDGE_SAMPLES = 9           # samples per edge when a normalised rectangle is mapped through the distortion
INF = np.inf


class CameraView:
    """A camera with its per-pixel unit rays ``rays`` (H, W, 3) from ``origin`` (3,) and distortion bounds."""

    def __init__(self, camera: Camera):
        self.camera = camera
        H, W = camera.height, camera.width
        v, u = np.mgrid[0:H, 0:W].astype(np.float64)
        origin, rays = pixel_rays(camera, u, v)
        self.rays = np.ascontiguousarray(rays)
        self.origin = np.ascontiguousarray(origin)
        # undistorted bounding rectangle of the image (pixel edges: one pixel beyond the centres)
        bu = np.concatenate([np.arange(-1, W + 1), np.full(H + 2, W), np.arange(-1, W + 1), np.full(H + 2, -1)])
        bv = np.concatenate([np.full(W + 2, -1), np.arange(-1, H + 1), np.full(W + 2, H), np.arange(-1, H + 1)])
        bx, by = undistort(camera, bu.astype(np.float64), bv.astype(np.float64))
        self.nbox = np.array([bx.min(), by.min(), bx.max(), by.max()])
        # the distortion must be one-to-one over that rectangle (radial factor increasing in r)
        rmax = np.hypot(np.abs(self.nbox[[0, 2]]).max(), np.abs(self.nbox[[1, 3]]).max()) * 1.25
        r = np.linspace(0.0, rmax, 256)
        k1, k2, _, _, k3 = camera.kc
        drd = 1.0 + 3.0 * k1 * r ** 2 + 5.0 * k2 * r ** 4 + 7.0 * k3 * r ** 6     # d(r·radial)/dr
        if np.any(drd <= 0.0):
            raise InputError(f"camera {camera.name}: lens distortion kc={list(camera.kc)} folds the image over "
                             f"near its corners; use a milder distortion")

    def rects(self, corners: np.ndarray) -> np.ndarray:
        """Screen rectangles (N, 4) int64 [u0, v0, u1, v1) covering the pinhole hulls of ``corners`` (N, K, 3).

        Each point set is projected (pinhole), its bounding rectangle clipped to the image's
        undistorted rectangle, the clipped rectangle's edges sampled, distorted and bounded,
        then padded by RECT_PAD_PX. Empty rectangles have u0 = u1.
        """
        cam = self.camera
        N = corners.shape[0]
        out = np.zeros((N, 4), dtype=np.int64)
        if N == 0:
            return out
        Xc = corners @ cam.R.T + cam.T
        z = Xc[..., 2]
        behind = np.all(z <= 0.0, axis=1)
        straddle = np.any(z < NEAR_MM, axis=1) & ~behind
        zs = np.where(z < NEAR_MM, NEAR_MM, z)
        xn, yn = Xc[..., 0] / zs, Xc[..., 1] / zs
        x0 = np.maximum(xn.min(1), self.nbox[0])
        y0 = np.maximum(yn.min(1), self.nbox[1])
        x1 = np.minimum(xn.max(1), self.nbox[2])
        y1 = np.minimum(yn.max(1), self.nbox[3])
        x0 = np.where(straddle, self.nbox[0], x0)
        y0 = np.where(straddle, self.nbox[1], y0)
        x1 = np.where(straddle, self.nbox[2], x1)
        y1 = np.where(straddle, self.nbox[3], y1)
        visible = ~behind & (x1 > x0) & (y1 > y0)
        s = np.linspace(0.0, 1.0, EDGE_SAMPLES)
        ex = np.concatenate([s, np.ones_like(s), s, np.zeros_like(s)])
        ey = np.concatenate([np.zeros_like(s), s, np.ones_like(s), s])
        px = x0[:, None] + ex[None] * (x1 - x0)[:, None]
        py = y0[:, None] + ey[None] * (y1 - y0)[:, None]
        xd, yd = distort_normalized(cam.kc, px, py)
        u = cam.fc[0] * (xd + cam.alpha * yd) + cam.cc[0]
        v = cam.fc[1] * yd + cam.cc[1]
        out[:, 0] = np.clip(np.floor(u.min(1)) - RECT_PAD_PX, 0, cam.width)
        out[:, 1] = np.clip(np.floor(v.min(1)) - RECT_PAD_PX, 0, cam.height)
        out[:, 2] = np.clip(np.ceil(u.max(1)) + 1 + RECT_PAD_PX, 0, cam.width)
        out[:, 3] = np.clip(np.ceil(v.max(1)) + 1 + RECT_PAD_PX, 0, cam.height)
        out[~visible] = 0
        return out


@njit
def _hit_capsule(p, ox, oy, oz, dx, dy, dz):
    """First hit s > 0 of o + s d with the round cone hull{(a, ra), (b, rb)}; (s, normal) or (-1, 0, 0, 0).

    Body: the cone tangent to both spheres, as the quadric in s of Quilez's "rounded cone"
    intersector; caps: the two spheres.
    """
    ax, ay, az, bx, by, bz, ra, rb = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7]
    bax, bay, baz = bx - ax, by - ay, bz - az
    oax, oay, oaz = ox - ax, oy - ay, oz - az
    obx, oby, obz = ox - bx, oy - by, oz - bz
    rr = ra - rb
    m0 = bax * bax + bay * bay + baz * baz
    m1 = bax * oax + bay * oay + baz * oaz
    m2 = bax * dx + bay * dy + baz * dz
    m3 = dx * oax + dy * oay + dz * oaz
    m5 = oax * oax + oay * oay + oaz * oaz
    m6 = obx * dx + oby * dy + obz * dz
    m7 = obx * obx + oby * oby + obz * obz
    d2 = m0 - rr * rr
    if d2 > 0.0:
        k2 = d2 - m2 * m2
        k1 = d2 * m3 - m1 * m2 + m2 * rr * ra
        k0 = d2 * m5 - m1 * m1 + m1 * rr * ra * 2.0 - m0 * ra * ra
        h = k1 * k1 - k0 * k2
        if h < 0.0:
            return -1.0, 0.0, 0.0, 0.0
        if k2 != 0.0:
            s = (-np.sqrt(h) - k1) / k2
            y = m1 - ra * rr + s * m2
            if y > 0.0 and y < d2 and s > 0.0:
                nx = d2 * (oax + s * dx) - bax * y
                ny = d2 * (oay + s * dy) - bay * y
                nz = d2 * (oaz + s * dz) - baz * y
                n = np.sqrt(nx * nx + ny * ny + nz * nz)
                return s, nx / n, ny / n, nz / n
    best, nx, ny, nz = -1.0, 0.0, 0.0, 0.0
    h1 = m3 * m3 - m5 + ra * ra
    if h1 > 0.0:
        s = -m3 - np.sqrt(h1)
        if s > 0.0:
            best = s
            nx, ny, nz = (oax + s * dx) / ra, (oay + s * dy) / ra, (oaz + s * dz) / ra
    h2 = m6 * m6 - m7 + rb * rb
    if h2 > 0.0:
        s = -m6 - np.sqrt(h2)
        if s > 0.0 and (best < 0.0 or s < best):
            best = s
            nx, ny, nz = (obx + s * dx) / rb, (oby + s * dy) / rb, (obz + s * dz) / rb
    return best, nx, ny, nz


@njit
def _hit_ellipsoid(p, ox, oy, oz, dx, dy, dz):
    """First hit s > 0 of o + s d with |M (x − c)| = 1; (s, normal ∝ Mᵀ M (x − c)) or (-1, 0, 0, 0)."""
    qx, qy, qz = ox - p[0], oy - p[1], oz - p[2]
    q0x = p[3] * qx + p[4] * qy + p[5] * qz
    q0y = p[6] * qx + p[7] * qy + p[8] * qz
    q0z = p[9] * qx + p[10] * qy + p[11] * qz
    qdx = p[3] * dx + p[4] * dy + p[5] * dz
    qdy = p[6] * dx + p[7] * dy + p[8] * dz
    qdz = p[9] * dx + p[10] * dy + p[11] * dz
    a = qdx * qdx + qdy * qdy + qdz * qdz
    b = q0x * qdx + q0y * qdy + q0z * qdz
    c = q0x * q0x + q0y * q0y + q0z * q0z - 1.0
    h = b * b - a * c
    if h < 0.0 or a <= 0.0:
        return -1.0, 0.0, 0.0, 0.0
    s = (-b - np.sqrt(h)) / a
    if s <= 0.0:
        return -1.0, 0.0, 0.0, 0.0
    lx, ly, lz = q0x + s * qdx, q0y + s * qdy, q0z + s * qdz
    nx = p[3] * lx + p[6] * ly + p[9] * lz
    ny = p[4] * lx + p[7] * ly + p[10] * lz
    nz = p[5] * lx + p[8] * ly + p[11] * lz
    n = np.sqrt(nx * nx + ny * ny + nz * nz)
    return s, nx / n, ny / n, nz / n


@njit
def _hit_solid(kind, p, ox, oy, oz, dx, dy, dz):
    if kind == 0:
        return _hit_capsule(p, ox, oy, oz, dx, dy, dz)
    return _hit_ellipsoid(p, ox, oy, oz, dx, dy, dz)


@njit
def _hit_box(bmin, bmax, ox, oy, oz, dx, dy, dz):
    """Slab test: entry s > 0 of o + s d into the box and the entry face (axis 0..2, sign ±1); s = -1 if none."""
    t0, t1, axis, sign = -INF, INF, -1, 0.0
    o = (ox, oy, oz)
    d = (dx, dy, dz)
    for k in range(3):
        if d[k] == 0.0:
            if o[k] < bmin[k] or o[k] > bmax[k]:
                return -1.0, -1, 0.0
            continue
        inv = 1.0 / d[k]
        ta = (bmin[k] - o[k]) * inv
        tb = (bmax[k] - o[k]) * inv
        sg = -1.0
        if ta > tb:
            ta, tb = tb, ta
            sg = 1.0
        if ta > t0:
            t0, axis, sign = ta, k, sg
        if tb < t1:
            t1 = tb
    if t0 > t1 or t0 <= 0.0:
        return -1.0, -1, 0.0
    return t0, axis, sign
