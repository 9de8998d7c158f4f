"""Ray-cast renderer of the synthetic studio: background plates, the actor, its shadow, the sensor.

Notation (world: Z up, mm). Camera c has centre o and, for every pixel (u, v),
a unit ray d(u, v) = normalise(Rᵀ [x, y, 1]) where (x, y) are the *undistorted*
normalised coordinates of the pixel (:func:`fasttrack.vision.camera.pixel_rays`, which inverts
the camera's distortion by Newton's method to a checked residual), so that
``camera.project(o + s d(u, v)) == (u, v)`` for every s > 0: the lens
distortion of the image is exactly the camera's.

* Background plate (once per camera): the first hit of each ray with the floor
  z = 0 (tiled, grained) and a list of textured axis-aligned boxes (walls,
  ceiling, posters, furniture, tripods), shaded
  ``albedo · (ambient + diffuse · max(0, n·l))`` with l the unit direction towards
  one directional light, furniture shadows baked into the floor. The plate keeps
  each pixel's colour, ray depth s_bg and whether the floor is what it sees.
* Actor (per frame): a z-buffer over the actor's solids (:mod:`.actor`), each
  intersected only inside its screen rectangle — the distorted image of the
  pinhole bounding rectangle of its bounding box, padded — and kept where it is
  nearer than s_bg; same Lambertian shading. Floor shadow: a visible floor point
  p is darkened by ``1 − shadow_darkness`` when the ray p + s l hits a solid.
* Sensor: grey cameras take luma (0.299, 0.587, 0.114) (colour ones BGR, OpenCV's
  order), scaled to 0..255; then a Gaussian blur, then Gaussian noise of
  ``noise_sigma`` grey levels from a Generator per (camera, frame), then rounding
  to uint8.

Kernels: the public functions validate and allocate; ``_plate_kernel`` and
``_actor_kernel`` are ``prange`` drivers over image rows; the per-row and
per-ray workers are serial. Geometry is float64; image buffers are float32
(sensor values 0..255), which halves the cost of the per-frame copies and blur. Every pixel is written by one row iteration only,
so results do not depend on the thread count. No randomness inside kernels.
"""
from __future__ import annotations

import zlib
from dataclasses import dataclass

import cv2
import numpy as np
from numba import prange

from .._jit import njit, pjit
from ..errors import InputError
from ..vision.camera import Camera, distort_normalized, pixel_rays, undistort
from .actor import KIND_CAPSULE, Solids

NEAR_MM = 50.0             # a box corner nearer than this to the camera plane: the solid's rectangle is the image
RECT_PAD_PX = 2            # padding of each screen rectangle, pixels
EDGE_SAMPLES = 9           # samples per edge when a normalised rectangle is mapped through the distortion
SHADOW_EPS_MM = 0.5        # shadow rays start this far above the floor
LUMA = np.array([0.299, 0.587, 0.114])
INF = np.inf

# box pattern codes (Scene.style[:, 0])
PLAIN, STRIPES, CHECKER, POSTER, PLANKS, HSTRIPES = 0, 1, 2, 3, 4, 5
TEX_SIZE = 256             # grain texture, texels; one texel is GRAIN_MM
GRAIN_MM = 9.0
TILE_MM = 600.0            # floor tiles
GROUT = 0.018              # grout line width, fraction of a tile
GROUT_SHADE = 0.62


# ----------------------------------------------------------------------------------------------
# cameras: undistorted rays
# ----------------------------------------------------------------------------------------------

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


# ----------------------------------------------------------------------------------------------
# ray / solid intersections (serial workers)
# ----------------------------------------------------------------------------------------------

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


# ----------------------------------------------------------------------------------------------
# the actor kernel
# ----------------------------------------------------------------------------------------------

@njit
def _actor_row(y, rays, origin, kind, prm, albedo, rects, c0, c1, bg_depth, light, ambient, diffuse,
               img, mask, zbuf, ibuf):
    ox, oy, oz = origin[0], origin[1], origin[2]
    for c in range(c0, c1):
        zbuf[y, c] = bg_depth[y, c]
        ibuf[y, c] = -1
    for s in range(kind.shape[0]):
        if y < rects[s, 1] or y >= rects[s, 3]:
            continue
        for c in range(rects[s, 0], rects[s, 2]):
            t, _, _, _ = _hit_solid(kind[s], prm[s], ox, oy, oz, rays[y, c, 0], rays[y, c, 1], rays[y, c, 2])
            if t > 0.0 and t < zbuf[y, c]:
                zbuf[y, c] = t
                ibuf[y, c] = s
    for c in range(c0, c1):
        s = ibuf[y, c]
        if s < 0:
            continue
        _, nx, ny, nz = _hit_solid(kind[s], prm[s], ox, oy, oz, rays[y, c, 0], rays[y, c, 1], rays[y, c, 2])
        lam = nx * light[0] + ny * light[1] + nz * light[2]
        shade = ambient + diffuse * (lam if lam > 0.0 else 0.0)
        for k in range(img.shape[2]):
            img[y, c, k] = albedo[s, k] * shade
        mask[y, c] = 1


@njit
def _shadow_row(y, rays, origin, kind, prm, srects, c0, c1, bg_depth, bg_floor, light, factor, img, mask):
    for c in range(c0, c1):
        if bg_floor[y, c] == 0 or mask[y, c] != 0:
            continue
        t = bg_depth[y, c]
        px = origin[0] + t * rays[y, c, 0] + SHADOW_EPS_MM * light[0]
        py = origin[1] + t * rays[y, c, 1] + SHADOW_EPS_MM * light[1]
        pz = origin[2] + t * rays[y, c, 2] + SHADOW_EPS_MM * light[2]
        for s in range(kind.shape[0]):
            if y < srects[s, 1] or y >= srects[s, 3] or c < srects[s, 0] or c >= srects[s, 2]:
                continue
            th, _, _, _ = _hit_solid(kind[s], prm[s], px, py, pz, light[0], light[1], light[2])
            if th > 0.0:
                for k in range(img.shape[2]):
                    img[y, c, k] *= factor
                break


@pjit
def _actor_kernel(rays, origin, kind, prm, albedo, rects, srects, box, sbox, lo, hi, bg_depth, bg_floor, light,
                  ambient, diffuse, factor, img, mask, zbuf, ibuf):
    """Rows box[1]..box[3] get the actor, rows sbox[1]..sbox[3] its floor shadow (one row per iteration)."""
    for y in prange(lo, hi):
        if y >= box[1] and y < box[3]:
            _actor_row(y, rays, origin, kind, prm, albedo, rects, box[0], box[2], bg_depth, light, ambient,
                       diffuse, img, mask, zbuf, ibuf)
        if y >= sbox[1] and y < sbox[3]:
            _shadow_row(y, rays, origin, kind, prm, srects, sbox[0], sbox[2], bg_depth, bg_floor, light, factor,
                        img, mask)


# ----------------------------------------------------------------------------------------------
# lighting, scenes and plates
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Light:
    """One directional light: unit ``direction`` towards it, ambient and diffuse weights, shadow factor."""
    direction: np.ndarray
    ambient: float = 0.5
    diffuse: float = 0.55
    shadow_factor: float = 0.65        # floor brightness kept in a shadow (1 − shadow_darkness)

    @staticmethod
    def from_settings(st) -> "Light":
        az, el = np.deg2rad(st.light_azimuth), np.deg2rad(st.light_elevation)
        d = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        return Light(d, float(st.ambient), float(st.diffuse), 1.0 - float(st.shadow_darkness))


@dataclass(frozen=True)
class Scene:
    """The static studio: textured boxes over a tiled floor (z = 0)."""
    boxes: np.ndarray       # (B, 2, 3) min, max corners, mm
    colours: np.ndarray     # (B, 2, 3) primary and secondary albedo
    style: np.ndarray       # (B, 4) pattern code, period (mm), casts a shadow (0/1), grain amplitude
    floor: np.ndarray       # (2, 3) floor tile albedo and grout albedo
    floor_style: np.ndarray # (2,) tile size (mm; 0 = untiled), grain amplitude
    tiles: np.ndarray       # (T, T) per-tile brightness factor
    grain: np.ndarray       # (TEX_SIZE, TEX_SIZE) zero-mean texture in about [-1, 1]


def _smooth_noise(rng, n, sigma):
    """A periodic (n, n) texture: white noise smoothed by a Gaussian of ``sigma`` texels, scaled to [-1, 1]."""
    from scipy.ndimage import gaussian_filter
    g = gaussian_filter(rng.standard_normal((n, n)), sigma, mode="wrap")
    return g / max(np.abs(g).max(), 1e-12)


def make_scene(rng: np.random.Generator, style: str = "cluttered", cameras=(), room=(7500.0, 7000.0, 3200.0)
               ) -> Scene:
    """A closed room of half sizes ``room`` (x, y) and height ``room[2]`` (mm), cluttered along its walls.

    Clutter (posters, cabinets, shelves, tables, crates, a door) stays within 1.2 m of the walls,
    outside every camera-to-volume line of sight; each camera in ``cameras`` gets a tripod pole
    and a body box. ``style="plain"`` gives bare walls and an untiled floor.
    """
    X, Y, Z = room
    th = 200.0
    boxes, cols, sty = [], [], []

    def box(lo, hi, c0, c1=(0.0, 0.0, 0.0), pattern=PLAIN, period=0.0, shadow=1, grain=0.06):
        boxes.append((lo, hi))
        cols.append((c0, c1))
        sty.append((pattern, period, shadow, grain))

    wall_palette = np.array([[0.82, 0.80, 0.74], [0.74, 0.77, 0.78], [0.80, 0.76, 0.66], [0.70, 0.74, 0.70],
                             [0.86, 0.84, 0.82]])
    plain = style == "plain"
    # walls: +x, -x, +y, -y (each seen from inside), ceiling
    walls = [((X, -Y - th, 0), (X + th, Y + th, Z + th)), ((-X - th, -Y - th, 0), (-X, Y + th, Z + th)),
             ((-X - th, Y, 0), (X + th, Y + th, Z + th)), ((-X - th, -Y - th, 0), (X + th, -Y, Z + th))]
    for lo, hi in walls:
        c = wall_palette[rng.integers(len(wall_palette))] * rng.uniform(0.92, 1.05)
        box(lo, hi, np.clip(c, 0, 1), shadow=0, grain=0.0 if plain else 0.05)
    box((-X - th, -Y - th, Z), (X + th, Y + th, Z + th), (0.88, 0.88, 0.86), shadow=0, grain=0.02)
    floor_col = np.clip(rng.uniform([0.40, 0.38, 0.34], [0.58, 0.55, 0.50]), 0, 1)
    T = 64
    if plain:
        scene = Scene(_arr(boxes), _arr(cols), np.asarray(sty, dtype=np.float64).reshape(-1, 4),
                      np.array([floor_col, floor_col]), np.array([0.0, 0.0]), np.ones((T, T)),
                      np.zeros((TEX_SIZE, TEX_SIZE)))
        return scene
    grain = _smooth_noise(rng, TEX_SIZE, 1.2)
    tiles = 1.0 + 0.10 * rng.uniform(-1.0, 1.0, (T, T))
    # skirting boards
    for lo, hi in [((X - 25, -Y, 0), (X, Y, 110)), ((-X, -Y, 0), (-X + 25, Y, 110)),
                   ((-X, Y - 25, 0), (X, Y, 110)), ((-X, -Y, 0), (X, -Y + 25, 110))]:
        box(lo, hi, (0.25, 0.22, 0.2), shadow=1, grain=0.03)
    # each wall: (axis along the wall, fixed coordinate, inward sign)
    sides = [(1, X, -1.0), (1, -X, 1.0), (0, Y, -1.0), (0, -Y, 1.0)]
    door_side = int(rng.integers(4))
    for w, (along, fixed, inward) in enumerate(sides):
        half = Y if along == 1 else X
        # slots along the wall, each holding one piece of furniture (or nothing)
        edges = np.linspace(-half + 300, half - 300, 7)
        for i in range(len(edges) - 1):
            a0, a1 = edges[i] + rng.uniform(50, 250), edges[i + 1] - rng.uniform(50, 250)
            kind = rng.choice(["cabinet", "shelf", "table", "crates", "none"], p=[0.28, 0.24, 0.2, 0.18, 0.1])
            if w == door_side and i == 2:
                kind = "door"
            depth = rng.uniform(380.0, 600.0)
            _furniture(box, rng, kind, along, fixed, inward, a0, a1, depth)
        # posters high on the wall
        for i in range(int(rng.integers(3, 6))):
            c = rng.uniform(-half + 800, half - 800)
            wdt, hgt = rng.uniform(400, 1100), rng.uniform(350, 850)
            z0 = rng.uniform(1500, 2950 - hgt)
            pat = int(rng.choice([POSTER, POSTER, CHECKER, STRIPES]))
            c0 = np.clip(rng.uniform(0.05, 0.95, 3), 0, 1)
            c1 = np.clip(1.0 - c0 * rng.uniform(0.3, 1.0), 0, 1)
            _wall_item(box, along, fixed, inward, c - wdt / 2, c + wdt / 2, z0, z0 + hgt, 12.0, c0, c1, pat,
                       rng.uniform(60, 180))
    # camera tripods
    for cam in cameras:
        cx, cy, cz = cam.center
        box((cx - 60, cy - 60, cz - 55), (cx + 60, cy + 60, cz + 55), (0.12, 0.12, 0.13), grain=0.02)
        box((cx - 18, cy - 18, 0), (cx + 18, cy + 18, cz - 55), (0.18, 0.18, 0.19), grain=0.02)
        box((cx - 250, cy - 250, 0), (cx + 250, cy + 250, 25), (0.15, 0.15, 0.15), grain=0.02)
    return Scene(_arr(boxes), _arr(cols), np.asarray(sty, dtype=np.float64), np.array([floor_col, floor_col * GROUT_SHADE]),
                 np.array([TILE_MM, 0.10]), tiles, grain)


def _arr(x):
    return np.ascontiguousarray(np.asarray(x, dtype=np.float64))


def _wall_box(along, fixed, inward, a0, a1, z0, z1, depth):
    """Box against the wall: ``along`` in [a0, a1], from the wall plane ``fixed`` inwards by ``depth``."""
    n0, n1 = sorted((fixed, fixed + inward * depth))
    if along == 1:      # wall of constant x
        return (n0, a0, z0), (n1, a1, z1)
    return (a0, n0, z0), (a1, n1, z1)


def _wall_item(box, along, fixed, inward, a0, a1, z0, z1, depth, c0, c1, pattern, period):
    lo, hi = _wall_box(along, fixed, inward, a0, a1, z0, z1, depth)
    box(lo, hi, c0, c1, pattern, period, 0, 0.03)


def _furniture(box, rng, kind, along, fixed, inward, a0, a1, depth):
    """One piece of furniture against a wall, between ``a0`` and ``a1`` along it."""
    wood = np.clip(rng.uniform([0.35, 0.22, 0.12], [0.62, 0.42, 0.26]), 0, 1)
    metal = np.clip(np.full(3, rng.uniform(0.3, 0.7)) + rng.uniform(-0.05, 0.05, 3), 0, 1)
    if kind == "door":
        lo, hi = _wall_box(along, fixed, inward, a0, min(a1, a0 + 950), 0, 2100, 35)
        box(lo, hi, wood, wood * 0.8, PLANKS, 160.0, 0, 0.08)
    elif kind == "cabinet":
        h = rng.uniform(700, 2000)
        lo, hi = _wall_box(along, fixed, inward, a0, a1, 0, h, depth)
        c0 = wood if rng.random() < 0.5 else metal
        box(lo, hi, c0, c0 * 0.7, int(rng.choice([PLANKS, STRIPES, PLAIN])), rng.uniform(250, 500), 1, 0.06)
    elif kind == "shelf":
        h = rng.uniform(1400, 2100)
        lo, hi = _wall_box(along, fixed, inward, a0, a1, 0, h, 25)
        box(lo, hi, wood * 0.7, (0, 0, 0), PLAIN, 0, 1, 0.05)                     # back board
        for a in (a0, a1 - 30):
            lo, hi = _wall_box(along, fixed, inward, a, a + 30, 0, h, depth)
            box(lo, hi, wood, (0, 0, 0), PLAIN, 0, 1, 0.05)
        levels = np.linspace(80, h - 30, int(rng.integers(3, 6)))
        for z in levels:
            lo, hi = _wall_box(along, fixed, inward, a0, a1, z, z + 28, depth)
            box(lo, hi, wood, (0, 0, 0), PLAIN, 0, 1, 0.05)
            a = a0 + 40
            while True:                                                           # books / boxes on the shelf
                wdt = rng.uniform(40, 220)
                if a + wdt > a1 - 40 or z + 40 > h - 60:
                    break
                hh = min(rng.uniform(120, 300), np.diff(levels).min() - 60 if len(levels) > 1 else 200)
                if hh > 40:
                    lo, hi = _wall_box(along, fixed, inward, a, a + wdt, z + 28, z + 28 + hh, depth * 0.8)
                    box(lo, hi, np.clip(rng.uniform(0.05, 0.9, 3), 0, 1), (0, 0, 0), PLAIN, 0, 1, 0.04)
                a += wdt + rng.uniform(0, 60)
    elif kind == "table":
        h = rng.uniform(700, 780)
        lo, hi = _wall_box(along, fixed, inward, a0, a1, h - 35, h, depth + 150)
        box(lo, hi, wood, (0, 0, 0), PLANKS, 120.0, 1, 0.06)
        for a in (a0 + 20, a1 - 60):
            for dd in (20.0, depth + 110):
                box(*_leg(along, fixed, inward, a, dd, h - 35), metal, (0, 0, 0), PLAIN, 0, 1, 0.02)
        if rng.random() < 0.7:                                                    # something on the table
            aa = rng.uniform(a0, max(a0 + 1, a1 - 400))
            lo, hi = _wall_box(along, fixed, inward, aa, aa + rng.uniform(150, 400), h, h + rng.uniform(80, 350),
                               rng.uniform(150, depth))
            box(lo, hi, np.clip(rng.uniform(0.05, 0.95, 3), 0, 1), (0, 0, 0), PLAIN, 0, 1, 0.04)
    elif kind == "crates":
        a = a0
        while a < a1 - 300:
            s = rng.uniform(300, 600)
            s = min(s, a1 - a)
            stack = int(rng.integers(1, 4))
            z = 0.0
            for _ in range(stack):
                hgt = rng.uniform(250, 500)
                lo, hi = _wall_box(along, fixed, inward, a, a + s, z, z + hgt, min(depth, s))
                card = np.clip(np.array([0.62, 0.48, 0.30]) * rng.uniform(0.8, 1.15), 0, 1)
                box(lo, hi, card, card * 0.75, HSTRIPES if rng.random() < 0.3 else PLAIN, 60.0, 1, 0.07)
                z += hgt
            a += s + rng.uniform(30, 200)


def _leg(along, fixed, inward, a, dist, h):
    """A 40 x 40 mm leg ``dist`` mm from the wall."""
    n = fixed + inward * dist
    n0, n1 = sorted((n, n + inward * 40.0))
    if along == 1:
        return (n0, a, 0.0), (n1, a + 40.0, h)
    return (a, n0, 0.0), (a + 40.0, n1, h)


@njit
def _grain(tex, u, v):
    n = tex.shape[0]
    i = int(np.floor(u / GRAIN_MM)) % n
    j = int(np.floor(v / GRAIN_MM)) % n
    return tex[i, j]


@njit
def _box_albedo(b, boxes, colours, style, grain, px, py, pz, axis, out):
    """Albedo of box ``b`` at the surface point p on its face normal to ``axis`` (see the pattern codes)."""
    if axis == 0:
        u, v = py, pz
        u0, v0, su, sv = boxes[b, 0, 1], boxes[b, 0, 2], boxes[b, 1, 1] - boxes[b, 0, 1], boxes[b, 1, 2] - boxes[b, 0, 2]
    elif axis == 1:
        u, v = px, pz
        u0, v0, su, sv = boxes[b, 0, 0], boxes[b, 0, 2], boxes[b, 1, 0] - boxes[b, 0, 0], boxes[b, 1, 2] - boxes[b, 0, 2]
    else:
        u, v = px, py
        u0, v0, su, sv = boxes[b, 0, 0], boxes[b, 0, 1], boxes[b, 1, 0] - boxes[b, 0, 0], boxes[b, 1, 1] - boxes[b, 0, 1]
    fu = (u - u0) / su if su > 0 else 0.0
    fv = (v - v0) / sv if sv > 0 else 0.0
    pattern = int(style[b, 0])
    period = style[b, 1]
    second = False
    shade = 1.0
    if pattern == STRIPES and period > 0:
        second = ((u - u0) / period) % 1.0 < 0.5
    elif pattern == HSTRIPES and period > 0:
        second = ((v - v0) / period) % 1.0 < 0.25
    elif pattern == CHECKER and period > 0:
        second = (int(np.floor((u - u0) / period)) + int(np.floor((v - v0) / period))) % 2 == 1
    elif pattern == POSTER:
        if fu < 0.06 or fu > 0.94 or fv < 0.06 or fv > 0.94:
            for k in range(3):
                out[k] = 0.92
            return
        if fv < 0.62:
            second = fu > 0.12 and fu < 0.88 and ((fv - 0.1) * 9.0) % 1.0 < 0.45
        else:
            cx, cy = (fu - 0.5) * su, (fv - 0.8) * sv
            second = cx * cx + cy * cy < (0.16 * min(su, sv)) ** 2
    elif pattern == PLANKS and period > 0:
        plank = int(np.floor((u - u0) / period))
        shade = 0.85 + 0.3 * (0.5 + 0.5 * grain[plank % grain.shape[0], 7])
        if ((u - u0) / period) % 1.0 < 0.03:
            shade *= 0.6
    g = 1.0 + style[b, 3] * _grain(grain, u * (2.0 if axis == 2 else 1.0), v)
    for k in range(3):
        out[k] = (colours[b, 1, k] if second else colours[b, 0, k]) * shade * g


@njit
def _plate_pixel(y, c, ox, oy, oz, dx, dy, dz, boxes, colours, style, rects, srects, floor, floor_style, tiles,
                 grain, light, ambient, diffuse, factor, out):
    """Colour (into out[0:3]), depth and floor flag of the background ray of pixel (row y, column c).

    Box b is only intersected where its screen rectangle ``rects[b]`` (shadow rays: ``srects[b]``,
    its floor shadow's rectangle) holds the pixel.
    """
    best, which, axis, sign = INF, -2, -1, 0.0
    if dz < 0.0:
        best, which = -oz / dz, -1
    for b in range(boxes.shape[0]):
        if y < rects[b, 1] or y >= rects[b, 3] or c < rects[b, 0] or c >= rects[b, 2]:
            continue
        t, ax, sg = _hit_box(boxes[b, 0], boxes[b, 1], ox, oy, oz, dx, dy, dz)
        if t > 0.0 and t < best:
            best, which, axis, sign = t, b, ax, sg
    if which == -2:
        for k in range(3):
            out[k] = 0.0
        return INF, 0
    px, py, pz = ox + best * dx, oy + best * dy, oz + best * dz
    if which == -1:
        tile = floor_style[0]
        shade = 1.0
        grout = False
        if tile > 0:
            fx, fy = px / tile, py / tile
            ix, iy = int(np.floor(fx)), int(np.floor(fy))
            shade = tiles[ix % tiles.shape[0], iy % tiles.shape[1]]
            grout = (fx - ix) < GROUT or (fy - iy) < GROUT
        g = 1.0 + floor_style[1] * _grain(grain, px, py)
        lit = ambient + diffuse * (light[2] if light[2] > 0.0 else 0.0)
        for b in range(boxes.shape[0]):         # furniture shadows on the floor
            if style[b, 2] == 0 or y < srects[b, 1] or y >= srects[b, 3] or c < srects[b, 0] or c >= srects[b, 2]:
                continue
            t, _, _ = _hit_box(boxes[b, 0], boxes[b, 1], px, py, pz + SHADOW_EPS_MM, light[0], light[1], light[2])
            if t > 0.0:
                lit *= factor
                break
        for k in range(3):
            base = floor[1, k] if grout else floor[0, k] * shade
            out[k] = base * g * lit
        return best, 1
    _box_albedo(which, boxes, colours, style, grain, px, py, pz, axis, out)
    n = [0.0, 0.0, 0.0]
    n[axis] = sign
    lam = n[0] * light[0] + n[1] * light[1] + n[2] * light[2]
    lit = ambient + diffuse * (lam if lam > 0.0 else 0.0)
    for k in range(3):
        out[k] *= lit
    return best, 0


@pjit
def _plate_kernel(rays, origin, boxes, colours, style, rects, srects, floor, floor_style, tiles, grain, light,
                  ambient, diffuse, factor, img, depth, is_floor):
    H, W = rays.shape[0], rays.shape[1]
    for y in prange(H):
        px = np.empty(3)
        for c in range(W):
            t, f = _plate_pixel(y, c, origin[0], origin[1], origin[2], rays[y, c, 0], rays[y, c, 1], rays[y, c, 2],
                                boxes, colours, style, rects, srects, floor, floor_style, tiles, grain, light,
                                ambient, diffuse, factor, px)
            depth[y, c] = t
            is_floor[y, c] = f
            for k in range(3):
                img[y, c, k] = px[k]


@dataclass(frozen=True)
class Plate:
    """A camera's background: colour (H, W, 3) RGB in [0, 1], ray depth (H, W) mm, floor flag (H, W) uint8,
    and ``image`` (H, W, C) float32 in sensor space (see :func:`to_sensor`)."""
    colour: np.ndarray
    depth: np.ndarray
    floor: np.ndarray
    image: np.ndarray


def to_sensor(rgb: np.ndarray, grey: bool) -> np.ndarray:
    """RGB in [0, 1] (..., 3) → sensor values in [0, 255] (..., C): grey = 255 · luma (C = 1), else 255 · BGR.

    Image buffers are float32 (geometry stays float64): blur and the per-frame copies run twice as fast.
    """
    x = rgb @ LUMA if grey else rgb[..., ::-1]
    x = np.asarray(x * 255.0, dtype=np.float32)
    return np.ascontiguousarray(x[..., None] if grey else x)


def render_plate(view: CameraView, scene: Scene, light: Light) -> Plate:
    """The noiseless background image of ``scene`` seen by ``view``."""
    H, W = view.camera.height, view.camera.width
    img = np.empty((H, W, 3))
    depth = np.empty((H, W))
    floor = np.empty((H, W), dtype=np.uint8)
    boxes = _arr(scene.boxes).reshape(-1, 2, 3)
    sel = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=bool)
    corners = np.where(sel[None], boxes[:, 1:2, :], boxes[:, 0:1, :])
    rects = view.rects(corners)
    srects = view.rects(shadow_corners(corners, light)) if light.direction[2] > 0 else np.zeros_like(rects)
    _plate_kernel(view.rays, view.origin, boxes, _arr(scene.colours), _arr(scene.style), rects, srects,
                  _arr(scene.floor), _arr(scene.floor_style), _arr(scene.tiles), _arr(scene.grain),
                  _arr(light.direction), float(light.ambient), float(light.diffuse), float(light.shadow_factor),
                  img, depth, floor)
    return Plate(img, depth, floor, to_sensor(img, view.camera.grey))


# ----------------------------------------------------------------------------------------------
# the actor over a plate
# ----------------------------------------------------------------------------------------------

def _union(rects):
    live = rects[rects[:, 2] > rects[:, 0]]
    if len(live) == 0:
        return np.zeros(4, dtype=np.int64)
    return np.array([live[:, 0].min(), live[:, 1].min(), live[:, 2].max(), live[:, 3].max()], dtype=np.int64)


def shadow_corners(corners: np.ndarray, light: Light) -> np.ndarray:
    """Corners (N, 8, 3) moved along the light onto the floor: X − (X_z / l_z) l."""
    ld = light.direction
    return corners - (corners[..., 2:3] / ld[2]) * ld


def render_actor(view: CameraView, plate: Plate, solids: Solids, f: int, light: Light, shadow: bool = True,
                 bounded: bool = True, tracked: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Frame ``f`` of ``solids`` over ``plate``: (sensor image (H, W, C) float32, actor mask (H, W) uint8).

    ``bounded=False`` intersects every solid over the whole image (a reference for the rectangles);
    ``tracked``: the mask holds only pixels whose nearest solid is one of the first ``tracked``
    (the tracked actor, not a distractor concatenated after it).
    """
    cam = view.camera
    H, W = cam.height, cam.width
    prm = np.ascontiguousarray(solids.params[f])
    corners = solids.corners(f)
    full = np.array([[0, 0, W, H]] * len(prm), dtype=np.int64)
    rects = view.rects(corners) if bounded else full
    do_shadow = shadow and light.direction[2] > 0
    srects = (view.rects(shadow_corners(corners, light)) if bounded else full) if do_shadow else \
        np.zeros_like(rects)
    img = plate.image.copy()
    albedo = np.ascontiguousarray(to_sensor(solids.albedo, cam.grey), dtype=np.float64)
    mask = np.zeros((H, W), dtype=np.uint8)
    zbuf = np.empty((H, W))
    ibuf = np.empty((H, W), dtype=np.int64)
    box, sbox = _union(rects), _union(srects)
    spans = [(b[1], b[3]) for b in (box, sbox) if b[3] > b[1] and b[2] > b[0]]
    lo = min(s[0] for s in spans) if spans else 0
    hi = max(s[1] for s in spans) if spans else 0
    _actor_kernel(view.rays, view.origin, solids.kind, prm, albedo, rects, srects, box, sbox,
                  int(lo), int(hi), plate.depth, plate.floor, _arr(light.direction), float(light.ambient),
                  float(light.diffuse), float(light.shadow_factor), img, mask, zbuf, ibuf)
    if tracked is not None and tracked < len(prm):
        hit = mask > 0
        mask = (hit & (np.where(hit, ibuf, 0) < tracked)).astype(np.uint8)
    return img, mask


#: inverse normal CDF at the centres of 2¹⁶ equal-probability bins: noise = NORMAL_TABLE[16-bit uniform]
NORMAL_TABLE = None


def _normal_table() -> np.ndarray:
    global NORMAL_TABLE
    if NORMAL_TABLE is None:
        from scipy.special import ndtri
        NORMAL_TABLE = np.ascontiguousarray(ndtri((np.arange(65536) + 0.5) / 65536.0), dtype=np.float32)
    return NORMAL_TABLE


@njit
def _quantise_row(y, x, u, table, sigma, out):
    W, C = x.shape[1], x.shape[2]
    for c in range(W):
        for k in range(C):
            v = np.floor(x[y, c, k] + sigma * table[u[y, c, k]] + np.float32(0.5))
            out[y, c, k] = 0 if v < 0 else (255 if v > 255 else np.uint8(v))


@njit
def _quantise_kernel(x, u, table, sigma, out):
    """out = clip(round(x + σ Φ⁻¹(u)), 0, 255) with u 16-bit uniforms drawn outside.

    Serial on purpose: it is memory-bound (about 2 ms per 640×480×3 image on one core), and a
    parallel loop measured 1.2× faster on idle cores but 3× slower on busy ones.
    """
    for y in range(x.shape[0]):
        _quantise_row(y, x, u, table, sigma, out)


def sensor(img: np.ndarray, blur_sigma: float, noise_sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Sensor image (H, W, C) float32 → uint8 (H, W) if C = 1 else (H, W, 3): blur, Gaussian noise, round.

    Noise is N(0, noise_sigma²) per pixel and channel, sampled by inverting the normal CDF at
    16-bit uniforms from ``rng`` (so its tails stop at ±4.3σ).
    """
    x = img
    if blur_sigma > 0:
        x = cv2.GaussianBlur(img, (0, 0), blur_sigma, borderType=cv2.BORDER_REFLECT)
        x = x.reshape(img.shape)
    x = np.ascontiguousarray(x, dtype=np.float32)
    u = rng.integers(0, 65536, size=x.shape, dtype=np.uint16)
    out = np.empty(x.shape, dtype=np.uint8)
    _quantise_kernel(x, u, _normal_table(), np.float32(noise_sigma), out)
    return out[..., 0] if out.shape[2] == 1 else out


# ----------------------------------------------------------------------------------------------
# the studio renderer (all cameras)
# ----------------------------------------------------------------------------------------------

STREAM_SCENE, STREAM_FRAME, STREAM_PLATE = 1, 2, 3


def stream(seed: int, *key: int) -> np.random.Generator:
    """The Generator of one random stream (scene, or a camera's frame / plate) derived from ``seed``."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=tuple(int(k) for k in key)))


def camera_key(name: str) -> int:
    """A stable integer for a camera name (CRC-32), so that a camera's noise does not depend on the rig subset."""
    return zlib.crc32(name.encode())


class Studio:
    """Render a rig's views of an actor: plates once per camera, then frames.

    ``settings`` is a :class:`~fasttrack.studio.settings.StudioSettings`; everything random derives
    from ``settings.seed``: the room's clutter from stream (SCENE,), frame f of camera c from
    (FRAME, camera_key(c), f), plate frame k from (PLATE, camera_key(c), k) — so a frame's noise is
    the same whatever other frames or cameras are rendered with it (the room holds a tripod for each
    camera of the rig, so the background does depend on the rig).
    """

    def __init__(self, cameras, settings, scene: Scene | None = None, conditions=None):
        from .conditions import occluder_boxes, resolve, time_offsets, with_occluders
        from .rig import VOLUME_TARGET
        self.settings = settings
        self.conditions = conditions if conditions is not None else resolve(settings)
        self.cameras = tuple(cameras)
        self.views = [CameraView(c) for c in self.cameras]
        self.light = Light.from_settings(settings)
        self.scene = scene if scene is not None else make_scene(stream(settings.seed, STREAM_SCENE),
                                                                settings.background, self.cameras)
        self.occluders = occluder_boxes(self.cameras, self.conditions, VOLUME_TARGET)
        #: the plates without the occluders (only with occluders): the actor's unoccluded masks
        self.open_plates = None
        if self.occluders:
            self.open_plates = [render_plate(v, self.scene, self.light) for v in self.views]
            self.scene = with_occluders(self.scene, self.occluders, self.conditions)
        self.plates = [render_plate(v, self.scene, self.light) for v in self.views]
        self.offsets = time_offsets(self.cameras, self.conditions, settings.seed)

    def frame(self, solids: Solids, f: int, frame_number: int | None = None, index=None, tracked: int | None = None
              ) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Images (uint8) and actor masks of solids frame ``f`` for every camera (or ``index``)."""
        images, masks, _ = self.frame_layers(solids, f, frame_number, index, tracked)
        return images, masks

    def frame_layers(self, solids: Solids, f: int, frame_number: int | None = None, index=None,
                     tracked: int | None = None):
        """(images uint8, masks of the tracked actor, its unoccluded masks or None) of frame ``f``.

        The conditions act here: each camera's exposure times (time offset, open shutter; one render
        per time, averaged), its gain (lighting, flicker), its noise σ. Masks: pixels the tracked
        actor (the first ``tracked`` solids; all when None) covers at least half the exposure; the
        unoccluded masks (occluders only) render it over the plates without the occluders, at the
        exposure's middle time.
        """
        from .actor import at_time
        from .conditions import exposure_times, gain
        st, cond = self.settings, self.conditions
        n = f if frame_number is None else frame_number
        images, masks, opened = [], [], ([] if self.open_plates is not None else None)
        for i in (range(len(self.views)) if index is None else index):
            view, plate, name = self.views[i], self.plates[i], self.cameras[i].name
            times = exposure_times(f, float(self.offsets[i]), cond)
            if len(times) == 1 and times[0] == f:
                img, mask = render_actor(view, plate, solids, f, self.light, st.shadow, tracked=tracked)
                middle = solids.frames(slice(f, f + 1))
            else:
                acc, votes = None, None
                for t in times:
                    one = at_time(solids, t)
                    im, mk = render_actor(view, plate, one, 0, self.light, st.shadow, tracked=tracked)
                    acc = im if acc is None else acc + im
                    votes = mk.astype(np.int32) if votes is None else votes + mk
                img = acc if len(times) == 1 else acc * np.float32(1.0 / len(times))
                mask = (2 * votes >= len(times)).astype(np.uint8)
                middle = at_time(solids, float(np.mean(times)))
            g = gain(cond, st.seed, name, n)
            if g != 1.0:
                img = img * np.float32(g)
            images.append(sensor(img, st.blur_sigma, cond.noise_sigma, stream(st.seed, STREAM_FRAME, camera_key(name), n)))
            masks.append(mask)
            if opened is not None:
                opened.append(render_actor(view, self.open_plates[i], middle, 0, self.light, False,
                                           tracked=tracked)[1])
        return images, masks, opened

    def plate_frames(self, i: int, count: int) -> list[np.ndarray]:
        """``count`` noisy frames of camera ``i``'s empty studio (with the conditions' flicker and noise)."""
        from .conditions import gain
        st, cond = self.settings, self.conditions
        name = self.cameras[i].name
        key = camera_key(name)
        out = []
        for k in range(count):
            g = gain(cond, st.seed, name, k, plate=True)
            img = self.plates[i].image if g == 1.0 else self.plates[i].image * np.float32(g)
            out.append(sensor(img, st.blur_sigma, cond.noise_sigma, stream(st.seed, STREAM_PLATE, key, k)))
        return out


# ----------------------------------------------------------------------------------------------
# plain NumPy reference (tests, benchmarks)
# ----------------------------------------------------------------------------------------------

def _np_capsule(p, o, d):
    """Vectorised NumPy version of :func:`_hit_capsule` over rays d (N, 3): depths (N,), inf on a miss."""
    a, b, ra, rb = p[0:3], p[3:6], p[6], p[7]
    ba, oa, ob = b - a, o - a, o - b
    rr = ra - rb
    m0, m1, m5, m7 = ba @ ba, ba @ oa, oa @ oa, ob @ ob
    m2, m3, m6 = d @ ba, d @ oa, d @ ob
    out = np.full(len(d), np.inf)
    body = np.zeros(len(d), dtype=bool)
    d2 = m0 - rr * rr
    if d2 > 0:
        k2 = d2 - m2 * m2
        k1 = d2 * m3 - m1 * m2 + m2 * rr * ra
        k0 = d2 * m5 - m1 * m1 + m1 * rr * ra * 2.0 - m0 * ra * ra
        h = k1 * k1 - k0 * k2
        with np.errstate(invalid="ignore", divide="ignore"):
            s = (-np.sqrt(h) - k1) / k2
            y = m1 - ra * rr + s * m2
            body = (h >= 0) & (k2 != 0) & (y > 0) & (y < d2) & (s > 0)
            out[body] = s[body]
            miss = h < 0
    else:
        miss = np.zeros(len(d), dtype=bool)
    with np.errstate(invalid="ignore"):
        s1 = -m3 - np.sqrt(m3 * m3 - m5 + ra * ra)
        s2 = -m6 - np.sqrt(m6 * m6 - m7 + rb * rb)
    for s in (s1, s2):
        ok = ~body & ~miss & np.isfinite(s) & (s > 0) & (s < out)
        out[ok] = s[ok]
    return out


def _np_ellipsoid(p, o, d):
    M = p[3:12].reshape(3, 3)
    q0 = M @ (o - p[0:3])
    qd = d @ M.T
    a = np.sum(qd * qd, 1)
    b = qd @ q0
    c = q0 @ q0 - 1.0
    h = b * b - a * c
    with np.errstate(invalid="ignore"):
        s = (-b - np.sqrt(h)) / a
    return np.where((h >= 0) & (s > 0), s, np.inf)


def reference_mask(view: CameraView, solids: Solids, f: int, bg_depth=None) -> tuple[np.ndarray, np.ndarray]:
    """Plain NumPy z-buffer over the whole image: (index of the nearest solid or -1 (H, W), depth (H, W))."""
    H, W = view.camera.height, view.camera.width
    d = view.rays.reshape(-1, 3)
    z = np.full(H * W, np.inf) if bg_depth is None else bg_depth.reshape(-1).copy()
    idx = np.full(H * W, -1, dtype=np.int64)
    for s in range(solids.n_solids):
        p = solids.params[f, s]
        t = _np_capsule(p, view.origin, d) if solids.kind[s] == KIND_CAPSULE else _np_ellipsoid(p, view.origin, d)
        near = t < z
        z[near] = t[near]
        idx[near] = s
    return idx.reshape(H, W), z.reshape(H, W)
