"""The renderer's input: the actor's solids over frames, and what is done to them as a whole
(moved, interpolated in time, inflated, concatenated).

Per frame f and solid s:

* tapered capsule (kind 0) — the convex hull of the spheres (a, r_a) and (b, r_b)::

      params[f, s] = (a_x, a_y, a_z, b_x, b_y, b_z, r_a, r_b, 0, 0, 0, 0)

* ellipsoid (kind 1) — { p : |M (p − c)| ≤ 1 } with M = diag(1/σ) Aᵀ, A's columns
  the unit axes and σ the semi-axes::

      params[f, s] = (c_x, c_y, c_z, M_00, M_01, ..., M_22)

World frame: Z up, millimetres. The actor built from a mocap skeleton is :mod:`fasttrack.studio.actor`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError


KIND_CAPSULE = 0
KIND_ELLIPSOID = 1
N_PARAMS = 12


@dataclass(frozen=True)
class Solids:
    """Actor solids over ``F`` frames (see the module docstring for ``params``)."""
    kind: np.ndarray          # (S,) int64
    params: np.ndarray        # (F, S, 12) float64
    bounds: np.ndarray        # (F, S, 2, 3) axis-aligned box (min, max) of each solid, mm
    albedo: np.ndarray        # (S, 3) RGB in [0, 1]
    names: tuple[str, ...]
    parts: tuple[str, ...]    # clothing part of each solid

    @property
    def n_frames(self) -> int:
        return self.params.shape[0]

    @property
    def n_solids(self) -> int:
        return self.params.shape[1]

    def corners(self, f: int) -> np.ndarray:
        """(S, 8, 3) corners of each solid's bounding box at frame ``f``."""
        lo, hi = self.bounds[f, :, 0], self.bounds[f, :, 1]
        sel = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=bool)
        return np.where(sel[None], hi[:, None, :], lo[:, None, :])

    def frames(self, index) -> "Solids":
        """The solids at the frames ``index`` (slice or integer array)."""
        return Solids(self.kind, np.ascontiguousarray(self.params[index]), np.ascontiguousarray(self.bounds[index]),
                      self.albedo, self.names, self.parts)


def _check_frames(a, name, ndim):
    a = np.ascontiguousarray(np.asarray(a, dtype=np.float64))
    if a.ndim != ndim:
        raise ValueError(f"{name} must have {ndim} dimensions, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"actor: {name} holds NaN or inf values; check the source motion")
    return a


def capsules(ends, radii, albedo, names=None, parts=None) -> Solids:
    """Tapered capsules from bone end points ``ends`` (F, B, 2, 3) and radii (B, 2) mm; albedo (B, 3)."""
    ends = _check_frames(ends, "ends", 4)
    F, B = ends.shape[:2]
    radii = np.broadcast_to(np.asarray(radii, dtype=np.float64), (B, 2))
    if np.any(radii <= 0):
        raise ValueError("capsule radii must be positive")
    params = np.zeros((F, B, N_PARAMS))
    params[..., 0:3] = ends[:, :, 0]
    params[..., 3:6] = ends[:, :, 1]
    params[..., 6] = radii[:, 0]
    params[..., 7] = radii[:, 1]
    lo = np.minimum(ends[:, :, 0] - radii[None, :, 0:1], ends[:, :, 1] - radii[None, :, 1:2])
    hi = np.maximum(ends[:, :, 0] + radii[None, :, 0:1], ends[:, :, 1] + radii[None, :, 1:2])
    names = tuple(names) if names is not None else tuple(f"capsule{i}" for i in range(B))
    parts = tuple(parts) if parts is not None else ("",) * B
    return Solids(np.zeros(B, dtype=np.int64), params, np.ascontiguousarray(np.stack([lo, hi], axis=2)),
                  np.ascontiguousarray(np.broadcast_to(np.asarray(albedo, dtype=np.float64), (B, 3))),
                  names, parts)


def ellipsoids(centres, axes, semi, albedo, names=None, parts=None) -> Solids:
    """Ellipsoids: centres (F, E, 3), unit axes (F, E, 3, 3) as columns, semi-axes (E, 3) mm, albedo (E, 3)."""
    centres = _check_frames(centres, "centres", 3)
    axes = _check_frames(axes, "axes", 4)
    F, E = centres.shape[:2]
    semi = np.broadcast_to(np.asarray(semi, dtype=np.float64), (E, 3))
    if np.any(semi <= 0):
        raise ValueError("ellipsoid semi-axes must be positive")
    M = np.swapaxes(axes, -1, -2) / semi[None, :, :, None]          # diag(1/σ) Aᵀ
    params = np.zeros((F, E, N_PARAMS))
    params[..., 0:3] = centres
    params[..., 3:12] = M.reshape(F, E, 9)
    half = np.sqrt(np.sum((axes * semi[None, :, None, :]) ** 2, axis=-1))   # |row i of A diag(σ)|
    bounds = np.stack([centres - half, centres + half], axis=2)
    names = tuple(names) if names is not None else tuple(f"ellipsoid{i}" for i in range(E))
    parts = tuple(parts) if parts is not None else ("",) * E
    return Solids(np.ones(E, dtype=np.int64), params, np.ascontiguousarray(bounds),
                  np.ascontiguousarray(np.broadcast_to(np.asarray(albedo, dtype=np.float64), (E, 3))),
                  names, parts)


def concat(*parts: Solids) -> Solids:
    """All solids of ``parts`` (same frame count), in order."""
    F = {p.n_frames for p in parts}
    if len(F) != 1:
        raise ValueError(f"solids have different frame counts {sorted(F)}")
    return Solids(np.concatenate([p.kind for p in parts]), np.ascontiguousarray(np.concatenate([p.params for p in parts], 1)),
                  np.ascontiguousarray(np.concatenate([p.bounds for p in parts], 1)),
                  np.ascontiguousarray(np.concatenate([p.albedo for p in parts])),
                  sum((p.names for p in parts), ()), sum((p.parts for p in parts), ()))


def translated(solids: Solids, offset) -> Solids:
    """``solids`` moved by ``offset`` (3,) mm."""
    off = np.asarray(offset, dtype=np.float64)
    params = solids.params.copy()
    params[..., 0:3] += off
    caps = solids.kind == KIND_CAPSULE
    params[:, caps, 3:6] += off
    return Solids(solids.kind, params, solids.bounds + off, solids.albedo, solids.names, solids.parts)


def at_time(solids: Solids, t: float) -> Solids:
    """The solids at fractional frame ``t`` (clamped to the take) as one frame: parameters linear between
    frames ⌊t⌋ and ⌊t⌋ + 1 (for an ellipsoid its matrix M, an approximation for small inter-frame
    rotations), bounds the union of the two frames'. An integer ``t`` gives that frame exactly."""
    F = solids.n_frames
    t = min(max(float(t), 0.0), float(F - 1))
    f0 = int(np.floor(t))
    w = t - f0
    if w == 0.0:
        return solids.frames(slice(f0, f0 + 1))
    f1 = min(f0 + 1, F - 1)
    params = (1.0 - w) * solids.params[f0] + w * solids.params[f1]
    lo = np.minimum(solids.bounds[f0, :, 0], solids.bounds[f1, :, 0])
    hi = np.maximum(solids.bounds[f0, :, 1], solids.bounds[f1, :, 1])
    return Solids(solids.kind, np.ascontiguousarray(params[None]), np.ascontiguousarray(np.stack([lo, hi], 1)[None]),
                  solids.albedo, solids.names, solids.parts)


def inflated(solids: Solids, margin: float) -> Solids:
    """Every solid ``margin`` mm wider (loose clothing): capsule radii + margin, ellipsoid semi-axes + margin.

    An ellipsoid |M (x − c)| = 1 with M = U diag(1/a) Vᵀ gets M' = U diag(1/(a + margin)) Vᵀ; bounds
    grow by ``margin`` on every side (they contain the inflated solid: its support function is at
    most the old one + margin).
    """
    if margin == 0.0:
        return solids
    params = solids.params.copy()
    caps = solids.kind == KIND_CAPSULE
    params[:, caps, 6:8] += margin
    ell = ~caps
    if ell.any():
        M = params[:, ell, 3:12].reshape(solids.n_frames, -1, 3, 3)
        U, sv, Vt = np.linalg.svd(M)
        sv2 = 1.0 / (1.0 / sv + margin)
        params[:, ell, 3:12] = (U * sv2[..., None, :] @ Vt).reshape(solids.n_frames, -1, 9)
    bounds = solids.bounds.copy()
    bounds[..., 0, :] -= margin
    bounds[..., 1, :] += margin
    return Solids(solids.kind, np.ascontiguousarray(params), np.ascontiguousarray(bounds), solids.albedo,
                  solids.names, solids.parts)
