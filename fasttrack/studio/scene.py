"""The studio's room: the light, the scene of textured boxes and the background plates.

Background plate (once per camera): the first hit of each ray with the floor z = 0 (tiled,
grained) and a list of textured axis-aligned boxes (walls, ceiling, posters, furniture, tripods),
shaded ``albedo · (ambient + diffuse · max(0, n·l))`` with l the unit direction towards one
directional light, furniture shadows baked into the floor. The plate keeps each pixel's colour,
ray depth s_bg and whether the floor is what it sees.

``_plate_kernel`` is a ``prange`` driver over image rows; the per-row and per-ray workers are
serial. Every pixel is written by one row iteration only, so results do not depend on the thread
count. No randomness inside kernels (the scene's is drawn by :func:`make_scene` from its Generator).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import prange

from .._jit import njit, pjit
from .rays import CameraView, INF, _hit_box


SHADOW_EPS_MM = 0.5        # shadow rays start this far above the floor
LUMA = np.array([0.299, 0.587, 0.114])

# box pattern codes (Scene.style[:, 0])
PLAIN, STRIPES, CHECKER, POSTER, PLANKS, HSTRIPES = 0, 1, 2, 3, 4, 5
TEX_SIZE = 256             # grain texture, texels; one texel is GRAIN_MM
GRAIN_MM = 9.0
TILE_MM = 600.0            # floor tiles
GROUT = 0.018              # grout line width, fraction of a tile
GROUT_SHADE = 0.62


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
    # heavy: scipy.ndimage adds ~0.4 s to every start-up that loads the studio; only new scenes need it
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


def shadow_corners(corners: np.ndarray, light: Light) -> np.ndarray:
    """Corners (N, 8, 3) moved along the light onto the floor: X − (X_z / l_z) l."""
    ld = light.direction
    return corners - (corners[..., 2:3] / ld[2]) * ld
