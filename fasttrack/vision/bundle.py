"""Bundle adjustment of a calibrated rig: every camera's pose (and intrinsics) refined jointly.

:func:`fasttrack.vision.calibrate.camera_poses` places each camera from one view of the floor
board (frame 0, or a chain); its pose then carries that one view's error, chiefly along the
camera's axis (a planar view trades depth for focal length). Here all the floor frames that two
or more cameras see tie the cameras together, and (``refine_intrinsics``) every camera's hand-held
views keep its intrinsics honest while they move:

    minimise  Σ_floor ρ(‖π_c(R_c (R_k X + T_k) + t_c) − u‖²) + Σ_hand ρ(‖π_c(R_h X + t_h) − u‖²)

over the camera poses (R_c, t_c), the floor boards' world poses (R_k, T_k) of frames k ≥ 1
(frame 0 *is* the world: R_0 = I, T_0 = 0), and with ``refine_intrinsics`` each camera's fx, fy,
cx, cy, k1, k2, p1, p2 (k3 kept) and its hand-held boards' poses (R_h, t_h). π_c is OpenCV's
pinhole with radial-tangential distortion, ρ the Huber loss at 1 px on a corner's reprojection
distance (a misdetected corner pulls linearly, not quadratically). Solved by Levenberg–Marquardt
(:func:`levenberg_marquardt`: the Jacobian by finite differences over its sparsity pattern — each
residual sees one camera and one board — and the small normal equations solved densely),
rotations as Rodrigues vectors. The figures (:class:`BundleResult`): the floor views' RMS reprojection before and after
(and the hand-held views' where refined).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np
from scipy.optimize._numdiff import approx_derivative, group_columns
from scipy.sparse import coo_matrix

from .calibrate import Pose, as_view

#: Huber loss scale (px)
HUBER_PX = 1.0
#: the intrinsics refined per camera (k3 stays as calibrated)
N_INTR = 8


@dataclass
class BundleResult:
    """Refined intrinsics and poses, and the RMS reprojection (px) before / after."""
    intrinsics: dict
    poses: dict
    floor_before: float
    floor_after: float
    hand_before: float
    hand_after: float
    floor_corners: int
    floor_frames: int
    hand_views: int
    refined: str

    def summary(self) -> str:
        s = (f"floor views RMS {self.floor_before:.3f} -> {self.floor_after:.3f} px over {self.floor_corners} "
             f"corners in {self.floor_frames} frames")
        if self.hand_views:
            s += (f", hand-held views RMS {self.hand_before:.3f} -> {self.hand_after:.3f} px over "
                  f"{self.hand_views} views")
        return s + f" ({self.refined} refined)"


def rodrigues(r: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of Rodrigues vectors (N, 3)."""
    r = np.asarray(r, dtype=np.float64).reshape(-1, 3)
    th = np.linalg.norm(r, axis=1)
    k = r / np.where(th > 1e-12, th, 1.0)[:, None]
    K = np.zeros((len(r), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
    s, c = np.sin(th)[:, None, None], np.cos(th)[:, None, None]
    return np.eye(3)[None] + s * K + (1.0 - c) * (K @ K)


def project(Xc: np.ndarray, intr: np.ndarray, k3: np.ndarray) -> np.ndarray:
    """OpenCV's projection of camera points (N, 3) with per-point intrinsics (N, 8) and k3 (N,)."""
    x, y = Xc[:, 0] / Xc[:, 2], Xc[:, 1] / Xc[:, 2]
    fx, fy, cx, cy, k1, k2, p1, p2 = intr.T
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return np.stack([fx * xd + cx, fy * yd + cy], axis=1)


def _huber_weights(r: np.ndarray) -> np.ndarray:
    """IRLS weights (per residual) of the Huber loss on each point's reprojection distance."""
    d = np.linalg.norm(r.reshape(-1, 2), axis=1)
    w = np.where(d <= HUBER_PX, 1.0, HUBER_PX / np.maximum(d, 1e-12))
    return np.repeat(w, 2)


def _huber_cost(r: np.ndarray) -> float:
    d = np.linalg.norm(r.reshape(-1, 2), axis=1)
    return float(np.sum(np.where(d <= HUBER_PX, 0.5 * d * d, HUBER_PX * (d - 0.5 * HUBER_PX))))


def levenberg_marquardt(fun, x0: np.ndarray, sparsity, max_iter: int = 60, tol: float = 1e-10):
    """Minimise the Huber cost of the residuals ``fun(x)`` (points' (u, v) pairs) from ``x0``: returns (x, r).

    Levenberg–Marquardt on the normal equations (J'WJ + λ diag(J'WJ)) δ = −J'W r with the IRLS weights W
    of the Huber loss; J by forward differences over the sparsity pattern's column groups (a residual
    sees one camera and one board, so a few dozen evaluations give all columns). The normal matrix is
    as small as the parameters (a few hundred), so each step is one small dense solve.
    """
    groups = group_columns(sparsity)
    x = np.asarray(x0, dtype=np.float64).copy()
    r = fun(x)
    cost = _huber_cost(r)
    lam = 1e-3
    for _ in range(max_iter):
        J = approx_derivative(fun, x, method="2-point", f0=r, sparsity=(sparsity, groups)).tocsr()
        w = _huber_weights(r)
        JW = J.multiply(w[:, None]).tocsr()
        A = (J.T @ JW).toarray()
        g = J.T @ (w * r)
        D = np.maximum(np.diag(A), 1e-12)
        improved = False
        for _ in range(12):
            try:
                dx = np.linalg.solve(A + lam * np.diag(D), -g)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            rn = fun(x + dx)
            cn = _huber_cost(rn)
            if np.isfinite(cn) and cn < cost:
                x, r, done = x + dx, rn, (cost - cn) < tol * max(cost, 1e-30)
                cost, lam, improved = cn, max(lam / 10.0, 1e-9), True
                break
            lam *= 10.0
        if not improved or done:
            break
    return x, r


def _intr_vector(it) -> np.ndarray:
    K, d = it.K, it.dist
    return np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2], d[0], d[1], d[2], d[3]], dtype=np.float64)


def bundle_adjust(intrinsics: dict, poses: dict, floor_views: dict, board_world: dict, floor_board,
                  hand_board=None, refine_intrinsics: bool = True) -> BundleResult:
    """Refine the rig jointly (module docstring).

    ``floor_views[cam][k]``: (ids, corners), a whole board's corners, or None; ``board_world[k]``:
    the floor board's world pose (R, T) in frame k (as :func:`~fasttrack.vision.calibrate.camera_poses`
    leaves it). Hand-held views come from each camera's :class:`~fasttrack.vision.calibrate.Intrinsics`.
    """
    names = list(poses)
    ci = {c: i for i, c in enumerate(names)}
    n_frames = max(len(v) for v in floor_views.values())
    seen = {k: [c for c in names if k < len(floor_views[c]) and floor_views[c][k] is not None] for k in range(n_frames)}
    frames = [k for k in range(1, n_frames) if len(seen[k]) >= 2 and k in board_world]
    fi = {k: i + 1 for i, k in enumerate(frames)}                  # 0: the world board (fixed)
    # observations: per point its camera, floor frame slot (or -1) and hand view (or -1)
    obj, uv, cam, frm, hv = [], [], [], [], []
    for k in [0] + frames:
        for c in seen[k]:
            ids, pts = as_view(floor_views[c][k], floor_board)
            obj.append(floor_board.object_points(ids))
            uv.append(pts)
            cam += [ci[c]] * len(ids)
            frm += [0 if k == 0 else fi[k]] * len(ids)
            hv += [-1] * len(ids)
    n_floor = len(cam)
    hand = []                                                      # (camera, rvec, tvec)
    if refine_intrinsics and hand_board is not None:
        for c in names:
            it = intrinsics[c]
            for (ids, pts), r, t in zip(it.views, it.rvecs, it.tvecs):
                obj.append(hand_board.object_points(ids))
                uv.append(pts)
                cam += [ci[c]] * len(ids)
                frm += [-1] * len(ids)
                hv += [len(hand)] * len(ids)
                hand.append((ci[c], np.ravel(r), np.ravel(t)))
    obj, uv = np.concatenate(obj), np.concatenate(uv)
    cam, frm, hv = np.array(cam), np.array(frm), np.array(hv)
    is_floor = hv < 0
    C, F, Hn = len(names), len(frames), len(hand)
    k3 = np.array([intrinsics[c].dist[4] for c in names])[cam]

    # parameter layout: cameras (6 C) | floor boards (6 F) | intrinsics (8 C) | hand boards (6 H)
    o_f, o_i = 6 * C, 6 * C + 6 * F
    o_h = o_i + (N_INTR * C if refine_intrinsics else 0)
    x0 = np.zeros(o_h + 6 * Hn)
    for c in names:
        x0[6 * ci[c]:6 * ci[c] + 3] = cv2.Rodrigues(poses[c].R)[0].ravel()
        x0[6 * ci[c] + 3:6 * ci[c] + 6] = poses[c].T
    for k in frames:
        R, T = board_world[k]
        j = o_f + 6 * (fi[k] - 1)
        x0[j:j + 3], x0[j + 3:j + 6] = cv2.Rodrigues(np.asarray(R))[0].ravel(), T
    fixed_intr = np.stack([_intr_vector(intrinsics[c]) for c in names])
    if refine_intrinsics:
        x0[o_i:o_h] = fixed_intr.ravel()
    for h, (_, r, t) in enumerate(hand):
        x0[o_h + 6 * h:o_h + 6 * h + 3], x0[o_h + 6 * h + 3:o_h + 6 * h + 6] = r, t

    fp, hp = np.flatnonzero(is_floor), np.flatnonzero(~is_floor)

    def residuals(x):
        Rc, tc = rodrigues(x[:o_f].reshape(C, 6)[:, :3]), x[:o_f].reshape(C, 6)[:, 3:]
        bf = x[o_f:o_i].reshape(F, 6)
        RB = np.concatenate([np.eye(3)[None], rodrigues(bf[:, :3])]) if F else np.eye(3)[None]
        TB = np.concatenate([np.zeros((1, 3)), bf[:, 3:]]) if F else np.zeros((1, 3))
        intr = x[o_i:o_h].reshape(C, N_INTR) if refine_intrinsics else fixed_intr
        Xc = np.empty_like(obj)
        f = frm[fp]
        Xw = np.einsum("nij,nj->ni", RB[f], obj[fp]) + TB[f]
        Xc[fp] = np.einsum("nij,nj->ni", Rc[cam[fp]], Xw) + tc[cam[fp]]
        if Hn:
            bh = x[o_h:].reshape(Hn, 6)
            h = hv[hp]
            Xc[hp] = np.einsum("nij,nj->ni", rodrigues(bh[:, :3])[h], obj[hp]) + bh[h, 3:]
        return (project(Xc, intr[cam], k3) - uv).ravel()

    N = len(obj)
    rr, cc = [], []

    def block(points, first_col, width):
        for a in range(width):
            for r in (2 * points, 2 * points + 1):
                rr.append(r)
                cc.append(first_col + a)
    ff = fp[frm[fp] > 0]
    block(fp, 6 * cam[fp], 6)
    block(ff, o_f + 6 * (frm[ff] - 1), 6)
    block(hp, o_h + 6 * hv[hp], 6)
    if refine_intrinsics:
        block(np.arange(N), o_i + N_INTR * cam, N_INTR)
    rr, cc = np.concatenate(rr), np.concatenate(cc)
    S = coo_matrix((np.ones(len(rr), dtype=np.int8), (rr, cc)), shape=(2 * N, len(x0))).tocsr()

    def rms(res, sel):
        e = res.reshape(-1, 2)[sel]
        return float(np.sqrt(np.mean(np.sum(e * e, axis=1)))) if len(e) else float("nan")

    r0 = residuals(x0)
    x, r1 = levenberg_marquardt(residuals, x0, S)
    new_intr, new_poses = {}, {}
    for c in names:
        i = ci[c]
        it = intrinsics[c]
        if refine_intrinsics:
            fx, fy, cx, cy, k1, k2, p1, p2 = x[o_i + N_INTR * i:o_i + N_INTR * (i + 1)]
            K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
            d = np.array([k1, k2, p1, p2, it.dist[4]])
            it = replace(it, K=K, dist=d)
        new_intr[c] = it
        R = cv2.Rodrigues(x[6 * i:6 * i + 3])[0]
        new_poses[c] = Pose(R, x[6 * i + 3:6 * i + 6].copy(), poses[c].how + ", bundle-adjusted",
                            rms(r1, is_floor & (cam == i)))
    return BundleResult(new_intr, new_poses, rms(r0, is_floor), rms(r1, is_floor), rms(r0, ~is_floor),
                        rms(r1, ~is_floor), n_floor, 1 + F, Hn,
                        "poses, floor boards and intrinsics" if refine_intrinsics else "poses and floor boards")
