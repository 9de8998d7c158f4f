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

Lens distortion lives here and only here (the contract every stage relies on):

* :func:`distort` — the forward model above, normalised undistorted (x, y) → distorted
  (x_d, y_d), unitless (camera-plane coordinates at z = 1). One ``@njit`` function: the
  kernels (:mod:`~fasttrack.vision.project`, :mod:`~fasttrack.vision.outline`) call it
  inline, the NumPy paths call its Python body on arrays (:func:`distort_normalized`), so
  every projection evaluates the same expression in the same order.
* :func:`undistort` — the inverse, pixels (u, v) → normalised undistorted (x, y): skew and
  focal lengths are inverted exactly, the distortion by Newton's method on the 2×2 Jacobian
  (UNDISTORT_ITERS steps at most, stopping once every residual is below 0.01·UNDISTORT_TOL).
  Guarantee: ``|distort(x, y) − (x_d, y_d)| ≤ UNDISTORT_TOL`` (normalised units, ≈ 1e-9 px
  at f ≈ 1000 px) for every point, else one :class:`~fasttrack.errors.InputError` naming the
  camera, the worst pixel and its residual; :func:`undistort_normalized` returns the
  per-point flag instead of raising.
* :func:`pixel_rays` — world rays through pixels: origin = the optical centre ``−Rᵀ T``,
  unit direction ``d = normalise(Rᵀ [x, y, 1])`` with (x, y) = :func:`undistort`, so that
  ``project(o + s·d) = (u, v)`` for every s > 0.

Readers and writers of calibration files are in :mod:`fasttrack.vision.calibration`
(HumanEva ``.cal`` files use 1-based Matlab pixel coordinates and are converted
on read/write), the Numba projection kernel in :mod:`fasttrack.vision.project`.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .._jit import njit
from ..errors import InputError

UNDISTORT_ITERS = 30       # Newton steps of :func:`undistort` at most
UNDISTORT_TOL = 1e-12      # the residual |distort(x) − x_d| it guarantees, normalised units


@njit
def distort(x, y, k1, k2, p1, p2, k3):
    """(x_d, y_d) = Bouguet / OpenCV distortion of normalised (x, y) (module docstring).

    x_d = x (1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2x²),
    y_d = y (1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2y²) + 2 p2 x y,   r² = x² + y².
    """
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return xd, yd


#: the Python body of :func:`distort`, for NumPy arrays (the same expression, evaluated by NumPy)
_distort_array = getattr(distort, "py_func", distort)


def distort_normalized(kc, x, y) -> tuple[np.ndarray, np.ndarray]:
    """:func:`distort` of arrays x, y (any shape) with ``kc = (k1, k2, p1, p2, k3)``."""
    k1, k2, p1, p2, k3 = kc
    return _distort_array(x, y, k1, k2, p1, p2, k3)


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
        xd, yd = distort_normalized(self.kc, x, y)
        u = self.fc[0] * (xd + self.alpha * yd) + self.cc[0]
        v = self.fc[1] * yd + self.cc[1]
        return np.stack([u, v], axis=-1)


def perturbed(camera: "Camera", rvec_camera, centre_offset, focal_scale: float = 1.0) -> "Camera":
    """``camera`` with a calibration error: R' = rodrigues(rvec_camera)·R, C' = C + centre_offset, fc' = fc·focal_scale.

    ``rvec_camera`` (3,) radians is a rotation in the camera's own frame (about its x, y, z axes),
    ``centre_offset`` (3,) mm moves the optical centre in the world; T' = −R' C'. Principal point,
    distortion and skew are kept. A point on the optical axis at depth Z then moves by about
    fx·tan θ pixels for a rotation θ about the camera's y axis, and by fx·d / Z for a centre
    offset d along its x axis.
    """
    R = rodrigues(np.asarray(rvec_camera, dtype=np.float64)) @ camera.R
    C = camera.center + np.asarray(centre_offset, dtype=np.float64)
    return replace(camera, R=R, T=-R @ C, fc=camera.fc * float(focal_scale))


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


# ----------------------------------------------------------------------------------------------
# the inverse: pixels → normalised coordinates → rays
# ----------------------------------------------------------------------------------------------

def undistort_normalized(kc, xd, yd) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x, y, converged) with distort(x, y) = (x_d, y_d): Newton's method on arrays (module docstring).

    Starts at (x_d, y_d); all points step together until every residual is below 0.01·UNDISTORT_TOL
    (or UNDISTORT_ITERS steps). ``converged`` (bool, shape of x_d) is |distort(x, y) − (x_d, y_d)| ≤
    UNDISTORT_TOL and finite; it is False where the distortion folds over (no unique inverse).
    """
    xd = np.asarray(xd, dtype=np.float64)
    yd = np.asarray(yd, dtype=np.float64)
    k1, k2, p1, p2, k3 = kc
    x, y = xd.copy(), yd.copy()
    for _ in range(UNDISTORT_ITERS):
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        dradial = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)       # d radial / d r²
        fx = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x) - xd
        fy = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y - yd
        if xd.size == 0 or max(np.abs(fx).max(), np.abs(fy).max()) < 0.01 * UNDISTORT_TOL:
            break
        a = radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x      # ∂x_d/∂x
        b = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y             # ∂x_d/∂y = ∂y_d/∂x
        d = radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x      # ∂y_d/∂y
        det = a * d - b * b
        x = x - (d * fx - b * fy) / det
        y = y - (a * fy - b * fx) / det
    xr, yr = distort_normalized(kc, x, y)
    with np.errstate(invalid="ignore"):
        converged = np.hypot(xr - xd, yr - yd) <= UNDISTORT_TOL       # False for NaN
    return x, y, converged


def undistort(camera: Camera, u, v) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (u, v) (any shape, 0-based) → undistorted normalised (x, y), ``project ∘ rays = id``.

    y_d = (v − c_y)/f_y, x_d = (u − c_x)/f_x − α y_d, then :func:`undistort_normalized`; a point it
    cannot invert to UNDISTORT_TOL is a one-line InputError naming the camera, pixel and residual.
    """
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    yd = (v - camera.cc[1]) / camera.fc[1]
    xd = (u - camera.cc[0]) / camera.fc[0] - camera.alpha * yd
    x, y, ok = undistort_normalized(camera.kc, xd, yd)
    if not np.all(ok):
        xr, yr = distort_normalized(camera.kc, x, y)
        err = np.where(np.isfinite(xr + yr), np.hypot(xr - xd, yr - yd), np.inf)
        i = np.unravel_index(int(np.argmax(np.where(ok, -1.0, err))), np.shape(ok))
        uu, vv = np.broadcast_to(u, np.shape(ok))[i], np.broadcast_to(v, np.shape(ok))[i]
        raise InputError(f"camera {camera.name}: lens distortion kc={list(camera.kc)} cannot be inverted at pixel "
                         f"({uu:.1f}, {vv:.1f}) (residual {err[i]:.2g} > {UNDISTORT_TOL:g}); "
                         f"use a milder distortion")
    return x, y


def pixel_rays(camera: Camera, u, v) -> tuple[np.ndarray, np.ndarray]:
    """(origin (3,), unit directions (..., 3)) of the world rays through pixels (u, v) (any shape).

    d = normalise(Rᵀ [x, y, 1]) with (x, y) = :func:`undistort` (u, v), origin = ``camera.center``.
    """
    x, y = undistort(camera, u, v)
    dirs = np.stack([x, y, np.ones_like(x)], axis=-1) @ camera.R      # Rᵀ [x, y, 1]
    return camera.center, dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)
