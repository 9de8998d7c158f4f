"""Plain NumPy / cv2 references for the vision kernels, and synthetic observations.

Slow, obviously correct versions used by the tests and the benchmark:

* :func:`cone_points` — the 2M projected end-ellipse samples of every cone (NumPy, Camera.project).
* :func:`cone_pixel_radius`, :func:`cone_samples` — the small-cone size rule (points per ellipse of
  every cone), the same arithmetic as :func:`fasttrack.vision.outline.cone_pixel_radius`.
* :func:`polygon_mask` — full-frame mask of one convex polygon with the pixel rule of
  :mod:`fasttrack.vision.raster`, by rows in NumPy; :func:`union_mask` for several.
* :func:`cv2_union_mask` — the same silhouette drawn with ``cv2.fillConvexPoly`` (sub-pixel shift).
* :func:`cv2_outlines` — cone outlines with NumPy projection and ``cv2.convexHull``.
* :func:`likelihood_reference` — log p and the energies (E_sil, E_bi, E_edge) from full-frame masks.
* :func:`make_synthetic_observation` — a :class:`FrameObservation` of "true" poses: cv2 silhouettes of
  finely sampled cone hulls, Canny edges of the mask, their distance transform.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from ..body.kinematics import pose_cones
from .camera import Camera
from .likelihood import FrameObservation
from .outline import Outlines, check_cones, cone_outlines, ellipse_table
from .settings import LikelihoodSettings, NEAR_PLANE_MM

#: sub-pixel bits for cv2 drawing
CV2_SHIFT = 8


def cone_points(cones, radii, camera: Camera, M: int) -> tuple[np.ndarray, np.ndarray]:
    """End-ellipse samples projected: pixels (P,S,2M,2) and depths (P,S,2M) (end 0 first)."""
    c, r = check_cones(cones, radii)
    cosp, sinp = ellipse_table(M)
    pts = []
    for e in range(2):
        a = r[:, 2 * e][None, :, None, None]
        b = r[:, 2 * e + 1][None, :, None, None]
        X = (c[:, :, e][:, :, None, :] + a * cosp[None, None, :, None] * c[:, :, 2][:, :, None, :]
             + b * sinp[None, None, :, None] * c[:, :, 3][:, :, None, :])
        pts.append(X)
    X = np.concatenate(pts, axis=2)
    return camera.project(X), camera.to_camera(X)[..., 2]


def cone_pixel_radius(cones, radii, camera: Camera) -> np.ndarray:
    """(P,S) pixel radius ρ = max_e f·max(a_e, b_e)/z_e of every cone (+inf where an end centre has
    z_e ≤ NEAR_PLANE_MM); f = max(f_x, f_y), z_e = R[2]·p_e + T[2] evaluated left to right, as the kernel."""
    c, r = check_cones(cones, radii)
    f = max(float(camera.fc[0]), float(camera.fc[1]))
    R, T = camera.R, camera.T
    rho = np.zeros(c.shape[:2])
    for e in range(2):
        X, Y, Z = c[:, :, e, 0], c[:, :, e, 1], c[:, :, e, 2]
        z = R[2, 0] * X + R[2, 1] * Y + R[2, 2] * Z + T[2]
        m = np.maximum(r[:, 2 * e], r[:, 2 * e + 1])[None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            re = np.where(z > NEAR_PLANE_MM, f * m / z, np.inf)
        rho = np.maximum(rho, re)
    return rho


def cone_samples(cones, radii, camera: Camera, M: int, small_cone_px: float = 0.0,
                 small_cone_samples: int = 4) -> np.ndarray:
    """(P,S) points per end ellipse of every cone: ``small_cone_samples`` where
    :func:`cone_pixel_radius` < ``small_cone_px`` (0: never), else M."""
    if not small_cone_px > 0:
        return np.full(check_cones(cones, radii)[0].shape[:2], int(M))
    return np.where(cone_pixel_radius(cones, radii, camera) < small_cone_px, int(small_cone_samples), int(M))


def polygon_mask(poly, height: int, width: int) -> np.ndarray:
    """(H, W) uint8 mask of a counter-clockwise convex polygon (n, 2) by the raster pixel rule, in NumPy.

    Per row y: x_l = min of left-edge crossings, x_r = max of right-edge crossings (edges with
    half-open row ranges ⌈y_a⌉ ≤ y < ⌈y_b⌉); pixels ⌈x_l⌉ ≤ x < ⌈x_r⌉.
    """
    poly = np.asarray(poly, dtype=np.float64).reshape(-1, 2)
    mask = np.zeros((height, width), dtype=np.uint8)
    n = len(poly)
    if n < 3:
        return mask
    xl = np.full(height, np.inf)
    xr = np.full(height, -np.inf)
    r0 = max(math.ceil(poly[:, 1].min()), 0)
    r1 = min(math.ceil(poly[:, 1].max()), height)
    for i in range(n):
        (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % n]
        if y0 == y1:
            continue
        right = y0 < y1
        (xa, ya), (xb, yb) = ((x0, y0), (x1, y1)) if right else ((x1, y1), (x0, y0))
        rows = np.arange(max(math.ceil(ya), r0), min(math.ceil(yb), r1))
        if rows.size == 0:
            continue
        x = xa + (rows - ya) * ((xb - xa) / (yb - ya))
        if right:
            xr[rows] = np.maximum(xr[rows], x)
        else:
            xl[rows] = np.minimum(xl[rows], x)
    cols = np.arange(width)
    for y in range(r0, r1):
        a = math.ceil(min(max(xl[y], 0.0), width))
        b = math.ceil(min(max(xr[y], 0.0), width))
        mask[y] = (cols >= a) & (cols < b)
    return mask


def union_mask(polygons, height: int, width: int) -> np.ndarray:
    """Union of :func:`polygon_mask` over a list of polygons."""
    m = np.zeros((height, width), dtype=np.uint8)
    for p in polygons:
        m |= polygon_mask(p, height, width)
    return m


def cv2_union_mask(polygons, height: int, width: int, shift: int = CV2_SHIFT) -> np.ndarray:
    """Union mask drawn with cv2.fillConvexPoly (vertices rounded to 1/2^shift pixel)."""
    m = np.zeros((height, width), dtype=np.uint8)
    for p in polygons:
        p = np.asarray(p, dtype=np.float64).reshape(-1, 2)
        if len(p) >= 3:
            q = np.round(p * (1 << shift)).astype(np.int32)
            cv2.fillConvexPoly(m, q, 1, lineType=cv2.LINE_8, shift=shift)
    return m


def cv2_outlines(cones, radii, camera: Camera, M: int, small_cone_px: float = 0.0, small_cone_samples: int = 4):
    """Outlines with NumPy projection and cv2.convexHull: list (P) of lists (S) of (polygon (n,2) or
    None when behind the camera, long sides (k, 2, 2)); a cone of :func:`cone_samples` m uses m
    points per end ellipse."""
    counts = cone_samples(cones, radii, camera, M, small_cone_px, small_cone_samples)
    proj = {m: cone_points(cones, radii, camera, int(m)) for m in np.unique(counts)}
    out = []
    for p in range(counts.shape[0]):
        row = []
        for s in range(counts.shape[1]):
            m = int(counts[p, s])
            uv, z = proj[m]
            if not np.all(z[p, s] > NEAR_PLANE_MM):
                row.append((None, np.zeros((0, 2, 2))))
                continue
            pts = uv[p, s]
            idx = cv2.convexHull(pts.astype(np.float32), clockwise=False, returnPoints=False).ravel()
            poly = pts[idx]
            if _signed_area(poly) < 0:
                poly, idx = poly[::-1], idx[::-1]
            end = idx >= m
            nxt = np.roll(np.arange(len(idx)), -1)
            br = np.flatnonzero(end != end[nxt])
            L = np.linalg.norm(poly[nxt[br]] - poly[br], axis=1)
            keep = br[np.argsort(-L, kind="stable")[:2]]
            sides = np.stack([np.stack([poly[i], poly[nxt[i]]]) for i in keep]) if len(keep) else np.zeros((0, 2, 2))
            row.append((poly, sides))
        out.append(row)
    return out


def _signed_area(poly) -> float:
    """Shoelace area ½ Σ (x_i y_{i+1} − x_{i+1} y_i) (positive for the raster's counter-clockwise order)."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _kernel_outlines(cones, radii, camera, M, small_cone_px=0.0, small_cone_samples=4):
    o: Outlines = cone_outlines(cones, radii, camera, M, small_cone_px, small_cone_samples)
    out = []
    for p in range(o.hulls.shape[0]):
        row = []
        for s in range(o.hulls.shape[1]):
            if o.nverts[p, s] < 0:
                row.append((None, np.zeros((0, 2, 2))))
            else:
                row.append((o.polygon(p, s), o.sides[p, s, :o.nsides[p, s]]))
        out.append(row)
    return out


def edge_cost_table(edge_dt, d_max: float) -> np.ndarray:
    """min(dt, d_max)² / d_max² (float64), the chamfer cost of every pixel."""
    d = np.minimum(np.asarray(edge_dt, dtype=np.float64), d_max)
    return (d * d) / (d_max * d_max)


def side_points(sides, K: int) -> np.ndarray:
    """Chamfer sample points (k·K, 2) on long sides (k, 2, 2): q0 + t (q1 − q0), t = (j + ½)/K."""
    t = (np.arange(K) + 0.5) / K
    q0 = sides[:, 0][:, None, :]
    q1 = sides[:, 1][:, None, :]
    return (q0 + t[None, :, None] * (q1 - q0)).reshape(-1, 2)


def likelihood_reference(cones, radii, valid, obs: FrameObservation, settings: LikelihoodSettings,
                         rasterizer: str = "numpy", outlines: str = "kernel") -> tuple[np.ndarray, np.ndarray]:
    """Reference log p (P,) and energies (P, C, 3) = (E_sil, E_bi, E_edge) from full-frame masks
    (with the settings' small-cone rule, :func:`cone_samples`).

    ``rasterizer``: "numpy" (the raster pixel rule; equals the kernel exactly on the same polygons)
    or "cv2" (cv2.fillConvexPoly). ``outlines``: "kernel" (fasttrack.vision.outline) or "cv2"
    (NumPy projection + cv2.convexHull).
    """
    c, r = check_cones(cones, radii)
    valid = np.asarray(valid, dtype=bool)
    P = c.shape[0]
    C = len(obs.cameras)
    M, K = settings.ellipse_samples, settings.edge_samples
    w = np.array(settings.weights)
    E = np.full((P, C, 3), np.nan)
    for ci, cam in enumerate(obs.cameras):
        F = obs.fg[ci] != 0
        nF = int(F.sum())
        H, W = F.shape
        cost = edge_cost_table(obs.edge_dt[ci], settings.d_max)
        outl = (_kernel_outlines if outlines == "kernel" else cv2_outlines)(c, r, cam, M, settings.small_cone_px,
                                                                            settings.small_cone_samples)
        for p in range(P):
            if not valid[p]:
                continue
            row = outl[p]
            if any(poly is None for poly, _ in row):
                E[p, ci] = 1.0
                continue
            polys = [poly for poly, _ in row]
            S = union_mask(polys, H, W) if rasterizer == "numpy" else cv2_union_mask(polys, H, W)
            S = S != 0
            nS = int(S.sum())
            nSF = int((S & F).sum())
            e_sil = (nS - nSF) / nS if nS > 0 else 1.0
            e_f = (nF - nSF) / nF if nF > 0 else 0.0
            pts = [side_points(sd, K) for _, sd in row if len(sd)]
            if pts:
                q = np.concatenate(pts)
                ix = np.floor(q[:, 0] + 0.5)
                iy = np.floor(q[:, 1] + 0.5)
                inside = (ix >= 0) & (ix < W) & (iy >= 0) & (iy < H)
                vals = np.ones(len(q))
                vals[inside] = cost[iy[inside].astype(int), ix[inside].astype(int)]
                e_edge = float(np.add.accumulate(vals)[-1]) / len(q)    # sequential sum, as the kernel
            else:
                e_edge = 1.0
            E[p, ci] = (e_sil, 0.5 * e_sil + 0.5 * e_f, e_edge)
    logp = np.full(P, -np.inf)
    inv_s2 = 1.0 / float(settings.sigma) ** 2
    for p in np.flatnonzero(valid):
        total = 0.0
        for ci in range(C):
            total += w[0] * E[p, ci, 0] + w[1] * E[p, ci, 1] + w[2] * E[p, ci, 2]
        logp[p] = -inv_s2 * total
    return logp, E


def make_synthetic_observation(poses, body, cameras, scale: float = 0.5, ellipse_samples: int = 32,
                               dt_max: float = 50.0, canny: tuple[int, int] = (50, 150)):
    """FrameObservation(s) of "true" poses (40,) or (F, 40) seen by full-resolution ``cameras``.

    Silhouettes: cv2.fillConvexPoly of the cone hulls with ``ellipse_samples`` points per end
    ellipse, at ``scale`` × the camera resolution (cameras via Camera.scaled). Edges: cv2.Canny of
    the mask (×255); edge_dt: cv2.distanceTransform (L2, 5×5) of the non-edge pixels, truncated at
    ``dt_max``. Returns one FrameObservation for a single pose, a list for (F, 40).
    """
    poses = np.asarray(poses, dtype=np.float64)
    single = poses.ndim == 1
    poses = np.atleast_2d(poses)
    scaled = tuple(cam.scaled(scale) for cam in cameras)
    cone_arr = pose_cones(poses, body)
    frames = []
    for f in range(poses.shape[0]):
        fgs, dts = [], []
        for cam in scaled:
            outl = cv2_outlines(cone_arr[f:f + 1], body.radii, cam, ellipse_samples)[0]
            polys = [poly for poly, _ in outl if poly is not None]
            mask = cv2_union_mask(polys, cam.height, cam.width)
            edges = cv2.Canny(mask * 255, canny[0], canny[1])
            dt = cv2.distanceTransform((edges == 0).astype(np.uint8), cv2.DIST_L2, 5)
            fgs.append(mask)
            dts.append(np.minimum(dt, dt_max).astype(np.float32))
        frames.append(FrameObservation(fg=np.stack(fgs), edge_dt=np.stack(dts), cameras=scaled))
    return frames[0] if single else frames
