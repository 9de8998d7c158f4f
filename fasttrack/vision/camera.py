"""Pinhole cameras with skew and Bouguet / OpenCV distortion.

Notation (Bouguet's toolbox, as in HumanEva's ``.cal`` files):

    X_c = R · X_w + T                      world (mm, Z up) → camera (mm, z forward)
    x_n = (X_c[0] / X_c[2], X_c[1] / X_c[2]),  r² = |x_n|²
    x_d = (1 + k1 r² + k2 r⁴ + k3 r⁶) x_n + [2 p1 x y + p2 (r² + 2x²),  p1 (r² + 2y²) + 2 p2 x y]
    u   = fc[0] (x_d[0] + alpha · x_d[1]) + cc[0],   v = fc[1] x_d[1] + cc[1]

``kc = (k1, k2, p1, p2, k3)`` is OpenCV's ``distCoeffs`` order. Pixel
coordinates are 0-based with pixel centres at integers (OpenCV's rule): the
top-left pixel covers [-0.5, 0.5)², the image [-0.5, W-0.5) × [-0.5, H-0.5).
The OpenCV intrinsic matrix is ``K = [[fx, α·fx, cx], [0, fy, cy], [0, 0, 1]]``
(:attr:`Camera.K`, :meth:`Camera.from_opencv`).

Readers and writers of calibration files are in :mod:`fasttrack.vision.calibration`
(HumanEva ``.cal`` files use 1-based Matlab pixel coordinates and are converted
on read/write), the Numba projection kernel in :mod:`fasttrack.vision.project`.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np


@dataclass(frozen=True)
class Camera:
    """A calibrated camera. Arrays are float64; ``R`` is a rotation, world → camera."""
    name: str
    width: int
    height: int
    fc: np.ndarray                      # (2,) focal lengths, pixels
    cc: np.ndarray                      # (2,) principal point, pixels (0-based)
    R: np.ndarray                       # (3, 3)
    T: np.ndarray                       # (3,) mm
    kc: np.ndarray = field(default_factory=lambda: np.zeros(5))   # (5,) k1 k2 p1 p2 k3
    alpha: float = 0.0                  # skew
    grey: bool = False                  # monochrome sensor (HumanEva BW cameras)

    def __post_init__(self):
        for name, shape in (("fc", (2,)), ("cc", (2,)), ("R", (3, 3)), ("T", (3,)), ("kc", (5,))):
            a = np.ascontiguousarray(np.asarray(getattr(self, name), dtype=np.float64))
            if a.shape != shape:
                raise ValueError(f"camera {self.name}: {name} must have shape {shape}, got {a.shape}")
            object.__setattr__(self, name, a)

    @property
    def center(self) -> np.ndarray:
        """Optical centre in world coordinates, ``-Rᵀ T``."""
        return -self.R.T @ self.T

    @property
    def K(self) -> np.ndarray:
        """Intrinsic matrix ``[[fx, alpha·fx, cx], [0, fy, cy], [0, 0, 1]]``."""
        return np.array([[self.fc[0], self.alpha * self.fc[0], self.cc[0]],
                         [0.0, self.fc[1], self.cc[1]], [0.0, 0.0, 1.0]])

    @classmethod
    def from_opencv(cls, name: str, width: int, height: int, K, dist, R, T, **kw) -> "Camera":
        """From OpenCV's K (3,3), distCoeffs (≤5: k1 k2 p1 p2 [k3]), R (3,3) or rvec (3,), T (3,).

        Skew is ``alpha = K[0,1] / K[0,0]``; ``K[1,0]``, ``K[2,:2]`` must be 0 and ``K[2,2]`` 1.
        """
        K = np.asarray(K, dtype=np.float64).reshape(3, 3)
        if K[1, 0] != 0.0 or K[2, 0] != 0.0 or K[2, 1] != 0.0 or K[2, 2] != 1.0 or K[0, 0] == 0.0:
            raise ValueError(f"camera {name}: camera matrix must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]]")
        d = np.ravel(np.asarray(dist, dtype=np.float64))
        if d.size > 5:
            if np.any(d[5:] != 0.0):
                raise ValueError(f"camera {name}: only 5 distortion coefficients (k1 k2 p1 p2 k3) are supported")
            d = d[:5]
        kc = np.zeros(5)
        kc[:d.size] = d
        R = np.asarray(R, dtype=np.float64)
        if R.size == 3:
            R = rodrigues(R)
        return cls(name=name, width=int(width), height=int(height), fc=np.array([K[0, 0], K[1, 1]]),
                   cc=np.array([K[0, 2], K[1, 2]]), R=R.reshape(3, 3), T=np.ravel(T), kc=kc,
                   alpha=float(K[0, 1] / K[0, 0]), **kw)

    @property
    def rvec(self) -> np.ndarray:
        """Rotation vector (3,) of ``R`` (axis · angle, OpenCV's Rodrigues form)."""
        return rotation_vector(self.R)

    def rotation_error(self) -> float:
        """max |Rᵀ R − I| plus |det R − 1| (0 for an exact rotation)."""
        return float(np.abs(self.R.T @ self.R - np.eye(3)).max() + abs(np.linalg.det(self.R) - 1.0))

    def in_view(self, X, margin: float = 0.0) -> np.ndarray:
        """Boolean (...,): the world point is in front of the camera and projects inside the image
        (grown by ``margin`` pixels)."""
        Xc = self.to_camera(X)
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = self.project(X)
        lo = -0.5 - margin
        return ((Xc[..., 2] > 0) & (uv[..., 0] >= lo) & (uv[..., 0] < self.width - 0.5 + margin)
                & (uv[..., 1] >= lo) & (uv[..., 1] < self.height - 0.5 + margin))

    def scaled(self, s: float) -> "Camera":
        """The same camera for images resized by ``s`` (pixel centres map as (u + 0.5)·s − 0.5)."""
        w = int(round(self.width * s))
        h = int(round(self.height * s))
        return replace(self, width=w, height=h, fc=self.fc * s, cc=(self.cc + 0.5) * s - 0.5)

    def to_camera(self, X) -> np.ndarray:
        """World points (..., 3) → camera coordinates (..., 3)."""
        return np.asarray(X, dtype=np.float64) @ self.R.T + self.T

    def project(self, X) -> np.ndarray:
        """World points (..., 3) → pixels (..., 2) (plain NumPy; see the module docstring)."""
        Xc = self.to_camera(X)
        x = Xc[..., 0] / Xc[..., 2]
        y = Xc[..., 1] / Xc[..., 2]
        k1, k2, p1, p2, k3 = self.kc
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        u = self.fc[0] * (xd + self.alpha * yd) + self.cc[0]
        v = self.fc[1] * yd + self.cc[1]
        return np.stack([u, v], axis=-1)


def rodrigues(rvec) -> np.ndarray:
    """Rotation matrix (3,3) of a rotation vector: R = I + sinθ [k]× + (1 − cosθ) [k]×², θ = |rvec|."""
    r = np.asarray(rvec, dtype=np.float64).ravel()
    theta = float(np.linalg.norm(r))
    if theta < 1e-300:
        return np.eye(3)
    k = r / theta
    Kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(theta) * Kx + (1.0 - np.cos(theta)) * (Kx @ Kx)


def rotation_vector(R) -> np.ndarray:
    """Rotation vector (3,) of a rotation matrix (inverse of :func:`rodrigues`, θ ∈ [0, π]).

    θ = atan2(|w|/2, (tr R − 1)/2) with w = (R32 − R23, R13 − R31, R21 − R12); the axis is w/|w|,
    or near θ = π the dominant column of R − cos θ·I = (1 − cos θ) k kᵀ, signed by w.
    """
    R = np.asarray(R, dtype=np.float64)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = 0.5 * float(np.linalg.norm(w))
    c = 0.5 * (float(np.trace(R)) - 1.0)
    theta = float(np.arctan2(s, c))
    if theta < 1e-12:
        return 0.5 * w
    if theta < np.pi - 1e-3:
        return w * (theta / (2.0 * s))
    B = (R + R.T) / 2.0 - c * np.eye(3)          # (1 − c) k kᵀ
    i = int(np.argmax(np.diag(B)))
    k = B[:, i] / np.sqrt(max(B[i, i] * (1.0 - c), 1e-300))
    k /= np.linalg.norm(k)
    if k @ w < 0:
        k = -k
    return k * theta


def look_at(name: str, position, target, width: int = 640, height: int = 480, focal: float = 800.0,
            up=(0.0, 0.0, 1.0), **kw) -> Camera:
    """A camera at ``position`` (mm) looking at ``target``, image y pointing down, no distortion."""
    c = np.asarray(position, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - c
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return Camera(name=name, width=width, height=height, fc=np.array([focal, focal]),
                  cc=np.array([(width - 1) / 2.0, (height - 1) / 2.0]), R=R, T=-R @ c, **kw)
