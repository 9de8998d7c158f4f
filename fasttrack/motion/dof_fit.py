"""Projection of a joint's relative rotation onto its DoF, and the Euler branches of 3-DoF joints
(step 3 of the retargeting, :mod:`fasttrack.motion.retarget`).

For 3-DoF joints the exact Euler decomposition in the DoF table's order, with the branch chosen
inside the joint's limits where one is (:func:`_euler3`; both branches: :func:`_euler3_both`); for
1- and 2-DoF joints the weighted least squares ``min_θ Σ_k w_k ‖R(θ) u_k − Rt u_k‖²`` over the
local axes ``u_k`` (:func:`project_dofs`): closed form for one DoF, Levenberg–Marquardt from an
Euler initial guess for two. The clavicles (2 DoF) point the shoulder exactly
(:func:`_point_clavicle`: ``Rx(a) Rz(b) v̂ = ŵ``).
"""
from __future__ import annotations

import numpy as np
from .._jit import njit
from .skeleton import matrix_to_euler, rot_axis, wrap


#: Levenberg–Marquardt iterations and damping for 2-DoF projections
LM_ITERS = 12
LM_DAMPING = 1e-9
_E = np.eye(3)
_SKEW = np.array([[[0, 0, 0], [0, 0, -1], [0, 1, 0]],
                  [[0, 0, 1], [0, 0, 0], [-1, 0, 0]],
                  [[0, -1, 0], [1, 0, 0], [0, 0, 0]]], dtype=np.float64)


def _dof_rotation(axes, theta):
    R = np.broadcast_to(np.eye(3), theta.shape[:1] + (3, 3)).copy()
    for i, ax in enumerate(axes):
        R = R @ rot_axis(ax, theta[:, i])
    return R


def _fit_cost(axes, theta, U, Rt, w):
    R = _dof_rotation(axes, theta)
    return np.sum(w * np.sum((R @ U - Rt @ U) ** 2, axis=-2), axis=-1)


def project_dofs(axes: tuple[int, ...], Rt: np.ndarray, weights, theta0=None) -> np.ndarray:
    """``argmin_θ Σ_k w_k ‖R(θ) e_k − Rt e_k‖²`` for ``R(θ) = Π_i R_{axes[i]}(θ_i)``; Rt (F,3,3) → θ (F,n).

    One DoF: closed form ``θ = atan2(Σ w r·(a×u), Σ w r·u⊥)``. Two DoF: Levenberg–Marquardt from
    ``theta0`` (default: the Euler decomposition with the missing axis in the middle, dropped).
    """
    w = np.asarray(weights, dtype=np.float64)
    F = Rt.shape[0]
    n = len(axes)
    if n == 1:
        a = axes[0]
        num = np.zeros(F)
        den = np.zeros(F)
        for k in range(3):
            u = _E[k]
            r = Rt[:, :, k]
            num += w[k] * (r @ np.cross(_E[a], u))
            den += w[k] * (r @ (u - u[a] * _E[a]))
        return np.arctan2(num, den)[:, None]
    if n != 2:
        raise ValueError("project_dofs: 1 or 2 axes (use the exact Euler decomposition for 3)")
    if theta0 is None:
        mid = 3 - axes[0] - axes[1]
        prin, _ = matrix_to_euler(Rt, "xyz"[axes[0]] + "xyz"[mid] + "xyz"[axes[1]])
        theta0 = prin[:, [0, 2]]
    theta = np.array(theta0, dtype=np.float64, copy=True)
    sw = np.sqrt(w)
    target = Rt * sw[None, None, :]                     # columns sqrt(w_k) Rt e_k
    cost = _fit_cost(axes, theta, _E, Rt, w)
    for _ in range(LM_ITERS):
        R0 = rot_axis(axes[0], theta[:, 0])
        R1 = rot_axis(axes[1], theta[:, 1])
        R = R0 @ R1
        res = (R * sw - target).reshape(F, 9)           # column-stacked residual
        J0 = (R0 @ _SKEW[axes[0]] @ R1 * sw).reshape(F, 9)
        J1 = (R0 @ R1 @ _SKEW[axes[1]] * sw).reshape(F, 9)
        Jm = np.stack([J0, J1], axis=-1)                # (F, 9, 2)
        A = np.einsum("fki,fkj->fij", Jm, Jm)
        g = np.einsum("fki,fk->fi", Jm, res)
        A[:, 0, 0] += LM_DAMPING + 1e-12
        A[:, 1, 1] += LM_DAMPING + 1e-12
        step = -np.linalg.solve(A, g[..., None])[..., 0]
        new = theta + step
        c_new = _fit_cost(axes, new, _E, Rt, w)
        better = c_new <= cost
        half = theta + 0.5 * step
        c_half = _fit_cost(axes, half, _E, Rt, w)
        use_half = ~better & (c_half < cost)
        theta = np.where(better[:, None], new, np.where(use_half[:, None], half, theta))
        cost = np.where(better, c_new, np.where(use_half, c_half, cost))
    return theta


def _point_clavicle(v, w):
    """(a, b) with ``Rx(a) Rz(b) v = w`` for unit v (3,) and unit w (F,3); the solution with the smaller |b|."""
    rho = np.hypot(v[0], v[1])
    phi = np.arctan2(v[1], v[0])
    c = np.clip(w[:, 0] / max(rho, 1e-12), -1.0, 1.0)
    cands = np.stack([np.arccos(c) - phi, -np.arccos(c) - phi], axis=1)
    cands = wrap(cands)
    b = np.where(np.abs(cands[:, 0]) <= np.abs(cands[:, 1]), cands[:, 0], cands[:, 1])
    # after Rz(b): (.., rho sin(b+phi), vz) in the y-z plane; Rx(a) turns it onto (wy, wz)
    a = np.arctan2(w[:, 2], w[:, 1]) - np.arctan2(v[2], rho * np.sin(b + phi))
    return np.stack([wrap(a), b], axis=1)


@njit
def _pick_branches(A, B, lower, upper, out):
    """Per frame, the Euler branch (A or B, (F,3)) nearest the previous pick; frame 0 by limit violation."""
    F = A.shape[0]
    two_pi = 2.0 * np.pi
    for t in range(F):
        if t == 0:
            va = 0.0
            vb = 0.0
            for k in range(3):
                for src in range(2):
                    x = A[0, k] if src == 0 else B[0, k]
                    best = 1e300
                    for m in range(-2, 3):
                        y = x + m * two_pi
                        v = 0.0
                        if y < lower[k]:
                            v = lower[k] - y
                        elif y > upper[k]:
                            v = y - upper[k]
                        if v < best:
                            best = v
                    if src == 0:
                        va += best
                    else:
                        vb += best
            use_b = vb < va - 1e-12
        else:
            da = 0.0
            db = 0.0
            for k in range(3):
                d = A[t, k] - out[t - 1, k]
                d = d - two_pi * np.floor((d + np.pi) / two_pi)
                da += d * d
                d = B[t, k] - out[t - 1, k]
                d = d - two_pi * np.floor((d + np.pi) / two_pi)
                db += d * d
            use_b = db < da
        for k in range(3):
            out[t, k] = B[t, k] if use_b else A[t, k]


def _euler3(axes: tuple[int, ...], Rrel, lower, upper):
    return _euler3_both(axes, Rrel, lower, upper)[0]


def _euler3_both(axes: tuple[int, ...], Rrel, lower, upper):
    """(picked branch, the other branch) (F,3) of the Euler decomposition in ``axes``."""
    prin, alt = matrix_to_euler(Rrel, "".join("xyz"[a] for a in axes))
    out = np.empty_like(prin)
    _pick_branches(np.ascontiguousarray(prin), np.ascontiguousarray(alt), np.ascontiguousarray(lower),
                   np.ascontiguousarray(upper), out)
    other = np.where(np.all(out == prin, axis=1, keepdims=True), alt, prin)
    return out, other
