"""Numba projection of point batches through Bouguet/OpenCV cameras (distortion and skew).

Notation as in :mod:`fasttrack.vision.camera`, which owns the distortion (:func:`~.camera.distort`)::

    X_c = R X + T,   x = X_c/z_c, y = Y_c/z_c,   r² = x² + y²
    x_d = x (1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2x²)
    y_d = y (1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2y²) + 2 p2 x y
    u = fx (x_d + α y_d) + cx,   v = fy y_d + cy          (0-based pixels, centres at integers)

Kernels take a camera as a packed float64 vector ``cam`` of length :data:`N_CAM` (layout below,
built by :func:`pack_camera` / :func:`pack_cameras`), so that C cameras are one (C, N_CAM) array.

* :func:`image_point`, :func:`project_point` — serial njit workers (one point; the distortion is
  :func:`fasttrack.vision.camera.distort`).
* :func:`project_kernel` — parallel driver over a point batch.
* :func:`project_points` — public: validates, returns pixels (..., 2) and depths (...).
"""
from __future__ import annotations

import numpy as np
from numba import prange

from .._jit import njit, pjit
from ..errors import InputError
from .camera import Camera, distort

# packed camera layout
FX, FY, CX, CY, ALPHA = 0, 1, 2, 3, 4
K1, K2, P1, P2, K3 = 5, 6, 7, 8, 9
R0 = 10          # R row-major in cam[10:19]
T0 = 19          # T in cam[19:22]
DISTORTED = 22   # 1.0 if any of k1 k2 p1 p2 k3 is non-zero
N_CAM = 23


def pack_camera(camera: Camera) -> np.ndarray:
    """The packed (N_CAM,) float64 vector of ``camera`` (layout: module constants)."""
    c = np.zeros(N_CAM)
    c[FX], c[FY] = camera.fc
    c[CX], c[CY] = camera.cc
    c[ALPHA] = camera.alpha
    c[K1:K3 + 1] = camera.kc
    c[R0:R0 + 9] = camera.R.ravel()
    c[T0:T0 + 3] = camera.T
    c[DISTORTED] = 1.0 if np.any(camera.kc != 0.0) else 0.0
    return c


def pack_cameras(cameras) -> np.ndarray:
    """(C, N_CAM) float64 for a sequence of cameras."""
    return np.ascontiguousarray(np.stack([pack_camera(c) for c in cameras])) if len(cameras) else \
        np.zeros((0, N_CAM))


@njit
def camera_point(cam, X, Y, Z):
    """World point → camera coordinates (x_c, y_c, z_c) = R X + T."""
    xc = cam[R0 + 0] * X + cam[R0 + 1] * Y + cam[R0 + 2] * Z + cam[T0 + 0]
    yc = cam[R0 + 3] * X + cam[R0 + 4] * Y + cam[R0 + 5] * Z + cam[T0 + 1]
    zc = cam[R0 + 6] * X + cam[R0 + 7] * Y + cam[R0 + 8] * Z + cam[T0 + 2]
    return xc, yc, zc


@njit
def camera_vector(cam, X, Y, Z):
    """World direction → camera direction R·(X, Y, Z) (no translation)."""
    xc = cam[R0 + 0] * X + cam[R0 + 1] * Y + cam[R0 + 2] * Z
    yc = cam[R0 + 3] * X + cam[R0 + 4] * Y + cam[R0 + 5] * Z
    zc = cam[R0 + 6] * X + cam[R0 + 7] * Y + cam[R0 + 8] * Z
    return xc, yc, zc


@njit
def image_point(cam, xc, yc, zc):
    """Camera coordinates → pixel (u, v) (normalise, distort, apply K with skew); needs z_c ≠ 0."""
    iz = 1.0 / zc
    x = xc * iz
    y = yc * iz
    if cam[DISTORTED] != 0.0:
        x, y = distort(x, y, cam[K1], cam[K2], cam[P1], cam[P2], cam[K3])
    u = cam[FX] * (x + cam[ALPHA] * y) + cam[CX]
    v = cam[FY] * y + cam[CY]
    return u, v


@njit
def project_point(cam, X, Y, Z):
    """World point → (u, v, z_c); u, v are meaningless when z_c ≤ 0 (behind the camera)."""
    xc, yc, zc = camera_point(cam, X, Y, Z)
    u, v = image_point(cam, xc, yc, zc)
    return u, v, zc


@pjit
def project_kernel(cam, X, uv, depth):
    """X (N,3) float64 → uv (N,2), depth (N,) for one packed camera; one point per prange item."""
    for i in prange(X.shape[0]):
        u, v, z = project_point(cam, X[i, 0], X[i, 1], X[i, 2])
        uv[i, 0] = u
        uv[i, 1] = v
        depth[i] = z


def project_points(camera: Camera, X) -> tuple[np.ndarray, np.ndarray]:
    """Project world points (..., 3) mm → pixels (..., 2) and camera depths z_c (..., ) mm.

    >>> from fasttrack.vision.camera import look_at
    >>> cam = look_at("c", (0, -4000, 1000), (0, 0, 1000))
    >>> uv, z = project_points(cam, [[0.0, 0.0, 1000.0], [100.0, 0.0, 1000.0]])
    >>> uv.round(3).tolist(), z.tolist()
    ([[319.5, 239.5], [339.5, 239.5]], [4000.0, 4000.0])
    """
    X = np.asarray(X, dtype=np.float64)
    if X.shape[-1:] != (3,):
        raise InputError(f"project_points: points must have shape (..., 3), got {X.shape}")
    flat = np.ascontiguousarray(X.reshape(-1, 3))
    uv = np.empty((flat.shape[0], 2))
    depth = np.empty(flat.shape[0])
    project_kernel(pack_camera(camera), flat, uv, depth)
    return uv.reshape(X.shape[:-1] + (2,)), depth.reshape(X.shape[:-1])
