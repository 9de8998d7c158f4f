"""The invariant pose representation of the paper's §5.1 and its z-scoring.

A global pose ``p_t`` (40,) follows :data:`fasttrack.body.model.DOF`: ground position
``(x_t, y_t)`` (mm), height ``z_t``, heading (yaw) ``ψ_t``, pitch, roll and the 34 joint
angles. The motion models never see ``(x_t, y_t, ψ_t)``: they see the *invariant* frame
``v_t`` (40,), defined for ``t ≥ 1`` by

    [f_t, l_t] = R(−ψ_{t−1}) · [x_t − x_{t−1}, y_t − y_{t−1}]      (ROOT_X, ROOT_Y dims)
    ω_t        = wrap(ψ_t − ψ_{t−1})                                (ROOT_YAW dim)
    v_t[k]     = p_t[k]                                             (every other dim)

``f`` is the forward (anterior, along the heading) and ``l`` the lateral (to the body's
left) step in mm per frame; ``ω`` the yaw rate in rad per frame, ``wrap`` folds a difference
into [−π, π) only where it leaves that interval, so an unwrapped yaw track (steps below π)
is differenced exactly. Decoding integrates: ``ψ_t = ψ_{t−1} + ω_t`` and
``[x_t, y_t] = [x_{t−1}, y_{t−1}] + R(ψ_{t−1}) · [f_t, l_t]``. The heading is the yaw DoF,
which is the ground-plane direction of the body's x axis whenever |pitch| < 90°
(``R_0 = Rz(ψ)·Ry(θ)·Rx(φ)``).

Decoding a sequence from its first pose reproduces it to rounding error (the integration
sums T terms, so the error grows like T·eps·|x|). The decoded yaw is continuous: it equals
the input yaw exactly-in-rounding when the input was unwrapped, and modulo 2π when the input
was folded into (−π, π] (the pose, and its FK, are then the same).

:class:`Normalizer` z-scores each of the 40 invariant dimensions with training statistics,
``z = (v − μ) / σ``; σ is floored (per dimension: 1 mm for the translation dims, 1° for the
angle dims, see :data:`STD_FLOOR`) so that a DoF that never moves in the training data does
not turn small tracker perturbations into huge inputs.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..body.model import ANGLE_DOF, D2R, DOF_AXIS, DOF_LOWER, DOF_UPPER, N_DOF, ROOT_XY, ROOT_YAW, ROOT_Z

__all__ = ["to_invariant", "from_invariant", "step_to_invariant", "step_from_invariant", "wrap_angle", "Normalizer",
           "STD_FLOOR", "VELOCITY_DOF", "ABSOLUTE_DOF", "WRAPPED_DOF", "ROOT_XY", "ROOT_Z", "ROOT_YAW"]

_RX, _RY = ROOT_XY
#: invariant dims that hold frame-to-frame differences (forward, lateral, yaw rate)
VELOCITY_DOF = np.array([_RX, _RY, ROOT_YAW], dtype=np.int64)
#: invariant dims that hold the absolute pose value (height, pitch, roll, joint angles)
ABSOLUTE_DOF = np.setdiff1d(np.arange(N_DOF), VELOCITY_DOF)
#: angle DoF without a finite range narrower than a full turn (their values are only defined modulo 2π)
WRAPPED_DOF = np.array([k for k in ANGLE_DOF if not (DOF_UPPER[k] - DOF_LOWER[k] < 2 * np.pi)], dtype=np.int64)
#: default floor of the normaliser's σ per invariant dim: 1 mm (per frame) for translations, 1° for angles
STD_FLOOR = np.where(DOF_AXIS >= 3, 1.0, 1.0 * D2R)


def wrap_angle(d: np.ndarray) -> np.ndarray:
    """Fold angle differences into [−π, π) where they leave it; values already inside are returned untouched."""
    d = np.asarray(d, dtype=np.float64)
    return np.where((d >= -np.pi) & (d < np.pi), d, np.mod(d + np.pi, 2 * np.pi) - np.pi)


def _check(a, name: str, ndim: int) -> np.ndarray:
    x = np.asarray(a, dtype=np.float64)
    if x.ndim != ndim or x.shape[-1] != N_DOF:
        want = "(40,)" if ndim == 1 else ("(T, 40)" if ndim == 2 else f"({ndim}-D, 40)")
        raise ValueError(f"{name}: expected shape {want}, got {np.shape(a)}")
    return x


def step_to_invariant(cur, prev) -> np.ndarray:
    """Invariant frame v (…,40) of the step prev → cur for batches (…,40) (inverse of :func:`step_from_invariant`).

    ``[f, l] = R(−ψ_prev)·([x, y]_cur − [x, y]_prev)``, ``ω = wrap(ψ_cur − ψ_prev)``, other dims from ``cur``.
    """
    cur = np.asarray(cur, dtype=np.float64)
    prev = np.asarray(prev, dtype=np.float64)
    if cur.shape[-1] != N_DOF or prev.shape[-1] != N_DOF:
        raise ValueError(f"step_to_invariant: last axis must be {N_DOF}, got {cur.shape} and {prev.shape}")
    out = np.array(np.broadcast_to(cur, np.broadcast_shapes(cur.shape, prev.shape)), dtype=np.float64)
    psi = prev[..., ROOT_YAW]
    c, s = np.cos(psi), np.sin(psi)
    dx = cur[..., _RX] - prev[..., _RX]
    dy = cur[..., _RY] - prev[..., _RY]
    out[..., _RX] = c * dx + s * dy       # forward:  first row of R(−ψ)·d
    out[..., _RY] = -s * dx + c * dy      # lateral (left): second row
    out[..., ROOT_YAW] = wrap_angle(cur[..., ROOT_YAW] - psi)
    return out


def to_invariant(poses) -> np.ndarray:
    """Global poses (T,40) → invariant frames (T−1,40); row t−1 encodes the step p_{t−1} → p_t (module docstring)."""
    p = _check(poses, "poses", 2)
    return step_to_invariant(p[1:], p[:-1])


def step_from_invariant(inv, prev_pose) -> np.ndarray:
    """One decoding step for a batch: p_t (P,40) from invariant v_t (P,40) and p_{t−1} (P,40).

    ``ψ_t = ψ_{t−1} + ω_t``, ``[x, y]_t = [x, y]_{t−1} + R(ψ_{t−1})·[f_t, l_t]``, other dims copied from v_t.
    Broadcasts like NumPy (a single (40,) pose works too); inputs are not modified.
    """
    v = np.asarray(inv, dtype=np.float64)
    q = np.asarray(prev_pose, dtype=np.float64)
    if v.shape[-1] != N_DOF or q.shape[-1] != N_DOF:
        raise ValueError(f"step_from_invariant: last axis must be {N_DOF}, got {v.shape} and {q.shape}")
    out = np.array(np.broadcast_to(v, np.broadcast_shapes(v.shape, q.shape)), dtype=np.float64)
    psi = q[..., ROOT_YAW]
    c, s = np.cos(psi), np.sin(psi)
    f, lat = v[..., _RX], v[..., _RY]
    out[..., _RX] = q[..., _RX] + (c * f - s * lat)
    out[..., _RY] = q[..., _RY] + (s * f + c * lat)
    out[..., ROOT_YAW] = q[..., ROOT_YAW] + v[..., ROOT_YAW]
    return out


def from_invariant(inv, first_pose) -> np.ndarray:
    """Invariant frames (T−1,40) and the first global pose (40,) → global poses (T,40), row 0 == first_pose.

    The exact inverse of :func:`to_invariant`; identical (bit for bit) to applying
    :func:`step_from_invariant` T−1 times, but vectorised with running sums.
    """
    v = _check(inv, "inv", 2)
    p0 = _check(first_pose, "first_pose", 1)
    T = v.shape[0] + 1
    out = np.empty((T, N_DOF))
    out[0] = p0
    out[1:] = v
    # ψ_t = ψ_0 + ω_1 + ... + ω_t, accumulated left to right exactly as the step-wise decoder does
    yaw = np.cumsum(np.concatenate(([p0[ROOT_YAW]], v[:, ROOT_YAW])))
    out[:, ROOT_YAW] = yaw
    c, s = np.cos(yaw[:-1]), np.sin(yaw[:-1])
    f, lat = v[:, _RX], v[:, _RY]
    out[:, _RX] = np.cumsum(np.concatenate(([p0[_RX]], c * f - s * lat)))
    out[:, _RY] = np.cumsum(np.concatenate(([p0[_RY]], s * f + c * lat)))
    return out


@dataclass(frozen=True)
class Normalizer:
    """Per-dimension z-scoring ``z = (v − μ)/σ`` of invariant frames; ``decode(z) = z·σ + μ``.

    Build with :meth:`fit`; store with :meth:`to_dict` / :meth:`from_dict` (plain arrays, HDF5-friendly).
    """
    mean: np.ndarray   # (40,)
    std: np.ndarray    # (40,), every entry > 0

    def __post_init__(self):
        mean = np.ascontiguousarray(self.mean, dtype=np.float64)
        std = np.ascontiguousarray(self.std, dtype=np.float64)
        if mean.shape != (N_DOF,) or std.shape != (N_DOF,):
            raise ValueError(f"Normalizer: mean and std must have shape ({N_DOF},), got {mean.shape}, {std.shape}")
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(std)) and np.all(std > 0)):
            raise ValueError("Normalizer: mean must be finite and std finite and > 0")
        mean.setflags(write=False)
        std.setflags(write=False)
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "std", std)

    @classmethod
    def fit(cls, arrays, floor=None) -> "Normalizer":
        """μ, σ over the rows of all ``arrays`` (each (T_i,40)); ``σ = max(σ, floor)``, floor default STD_FLOOR."""
        arrays = [np.asarray(a, dtype=np.float64) for a in arrays]
        if not arrays or any(a.ndim != 2 or a.shape[1] != N_DOF for a in arrays):
            raise ValueError(f"Normalizer.fit: expected a non-empty list of (T, {N_DOF}) arrays")
        x = np.concatenate(arrays, axis=0)
        if x.shape[0] == 0:
            raise ValueError("Normalizer.fit: no frames to fit")
        if not np.all(np.isfinite(x)):
            raise ValueError("Normalizer.fit: data contain NaN or inf")
        floor = STD_FLOOR if floor is None else np.broadcast_to(np.asarray(floor, dtype=np.float64), (N_DOF,))
        return cls(mean=x.mean(axis=0), std=np.maximum(x.std(axis=0), floor))

    def encode(self, x) -> np.ndarray:
        """z = (x − μ)/σ over the last axis (…,40)."""
        return (np.asarray(x, dtype=np.float64) - self.mean) / self.std

    def decode(self, z) -> np.ndarray:
        """x = z·σ + μ over the last axis (…,40)."""
        return np.asarray(z, dtype=np.float64) * self.std + self.mean

    def to_dict(self) -> dict:
        return {"mean": np.array(self.mean), "std": np.array(self.std)}

    @classmethod
    def from_dict(cls, d) -> "Normalizer":
        return cls(mean=np.asarray(d["mean"], dtype=np.float64), std=np.asarray(d["std"], dtype=np.float64))

    def __eq__(self, other):
        return (isinstance(other, Normalizer) and np.array_equal(self.mean, other.mean)
                and np.array_equal(self.std, other.std))
