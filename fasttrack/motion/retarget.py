"""Retargeting a mocap clip onto the 40-DoF body model (DESIGN §4, paper §5.1).

Notation: ``R_f, t_f`` are the world rotation and origin of model frame f (17 frames,
:mod:`fasttrack.body.model`), ``m_k`` a source point (:mod:`fasttrack.motion.families`: the 15
markers and a few helpers), ``G_j`` the world rotation of source joint j (world-aligned at rest, so
``G_j e_x`` is the joint's "forward" axis and ``G_j e_y`` its "left" axis).

Per frame and frame f, in tree order (parent p first), vectorised over time:

1. origin: ``t_f = t_p + R_p o_f`` with the constant offset ``o_f = mean_t R_pᵀ (m_origin(f) − t_p)``
   (exact where the source point is rigid in the parent: hips, shoulders, limbs);
2. a *target* world orientation ``T_f`` built from source points so that the model's rest
   conventions hold (x forward, y left, z up; limbs along −z, feet along +x): the segment axis aims
   from the model's own origin ``t_f`` at the source point of the next marker, and the remaining
   twist comes either from the source joint frame (``G_j e_x``) or, for the thighs, upper arms and
   shins, from the plane of the next bend (the hinge axis ``(d1 × d2)`` signed to agree with
   ``G_j e_y`` and blended with it by :data:`HINGE_BLEND`, so a nearly straight limb falls back on
   the source twist) — then the 2-DoF knee/elbow can point the next segment exactly;
3. the relative rotation ``R_pᵀ T_f`` is projected onto the frame's DoF: exact Euler decomposition
   in the DoF table's order for 3-DoF joints (the branch continuous in time), and for 1- and
   2-DoF joints the weighted least squares ``min_θ Σ_k w_k ‖R(θ) u_k − R_pᵀ T_f u_k‖²`` over the
   local axes ``u_k`` (segment axis weight :data:`AXIS_WEIGHT`, the others 1): closed form for one
   DoF, Levenberg–Marquardt from an Euler initial guess for two. The clavicles (2 DoF) point the
   shoulder exactly: ``Rx(a) Rz(b) v̂ = ŵ(t)`` with v the mean torso-frame shoulder direction;
4. ``R_f = R_p · R(θ_f)`` — the *model's* rotation, so projection errors do not accumulate.

Angles are unwrapped over time (``np.unwrap``) and each series is shifted by a multiple of 2π
into its joint limits where that helps; then, for each joint whose series still leaves its limits,
:func:`continuous_into_limits` picks per frame among the equivalent angle sets (the other Euler
branch ``(a+π, π−b, c+π)`` and 2π shifts of each angle) the path that leaves the limits least
while every step stays within ±π (a dynamic programme): the same posture gets the same angle
after arm circles, at any frame rate, and series inside their limits are kept bit for bit.
Nothing is clipped unless ``invalid: clamp`` asks for it (:func:`apply_invalid`). Segment lengths and offsets are the
subject's own (mean over the take; left and right cone lengths share one value per kind, as
:class:`~fasttrack.body.model.BodyShape` does); stature is estimated from the vertical chain.
The ground-truth markers are the source points, and ``residual_mm`` is
``mean_{t,m} ‖FK(poses)_m − markers_m‖`` with the project's FK kernel.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from .._jit import njit
from ..body.kinematics import forward_kinematics, markers as fk_markers
from ..body.model import (DOF_AXIS, DOF_LOWER, DOF_UPPER, FRAME_DOF_COUNT, FRAME_DOF_START, FRAME_INDEX,
                          FRAME_PARENT, FRAMES, LENGTH_TABLE, MARKERS, N_DOF, N_FRAMES, BodyShape,
                          body_from_lengths)
from ..errors import InputError
from .families import POINT_KEYS, resolve_frames, resolve_points
from .limits import MOSTLY_INVALID, LimitReport, invalid_warning, limit_report  # noqa: F401
from .skeleton import Clip, matrix_to_euler, read_mocap, rot_axis, wrap

#: weight of the segment axis against the other local axes in the 1-/2-DoF least squares
AXIS_WEIGHT = 100.0
#: weight of the source twist axis added to the hinge axis (|d1 × d2| = sin of the bend angle)
HINGE_BLEND = 0.05
#: Levenberg–Marquardt iterations and damping for 2-DoF projections
LM_ITERS = 12
LM_DAMPING = 1e-9

_E = np.eye(3)


@dataclass(frozen=True)
class Retargeted:
    """A retargeted take: 40-D poses, ground-truth markers, the subject's body and the residual."""
    name: str
    fps: float
    poses: np.ndarray          # (F, 40) DOF layout, angles unwrapped
    markers: np.ndarray        # (F, 15, 3) ground truth (source skeleton joints, MARKERS order)
    body: BodyShape
    residual_mm: float         # mean over frames and markers of ‖FK(poses) − markers‖
    per_marker_mm: np.ndarray = field(default_factory=lambda: np.zeros(0))   # (15,) mean per marker
    max_mm: float = float("nan")   # largest single marker error
    source: str = ""
    notes: tuple = ()          # what reading inferred (axes, unit, rest pose) and what was done to invalid frames


# --------------------------------------------------------------------------------------------------
# small vector helpers (vectorised over frames)
# --------------------------------------------------------------------------------------------------

def _unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


def _perp(v, axis):
    """Component of v orthogonal to the unit vector ``axis`` (both (F,3))."""
    return v - np.sum(v * axis, axis=-1, keepdims=True) * axis


def _frame(primary, p_axis: int, p_sign: float, secondary, s_axis: int) -> np.ndarray:
    """Rotations (F,3,3) whose column ``p_axis`` is ``p_sign·primary`` and column ``s_axis`` lies along
    the part of ``secondary`` orthogonal to it (right-handed third column)."""
    a = _unit(p_sign * primary)
    b = _unit(_perp(secondary, a))
    R = np.empty(a.shape[:-1] + (3, 3))
    R[..., :, p_axis] = a
    R[..., :, s_axis] = b
    k = 3 - p_axis - s_axis
    # columns c_k = c_{k+1} × c_{k+2} (cyclic)
    c = {p_axis: a, s_axis: b}
    i1, i2 = (k + 1) % 3, (k + 2) % 3
    R[..., :, k] = np.cross(c[i1], c[i2])
    return R


def _hinge_axis(d1, d2, x_ref):
    """Hinge axis of the bend d1 → d2, signed to agree with the reference left axis and blended with it.

    The reference left axis is ``(−d̂1) × x_ref`` (y of the limb frame whose −z is d1 and whose x
    is the source joint's forward axis; rest T-pose arms have their source y along the bone).
    """
    y_ref = _frame(d1, 2, -1.0, x_ref, 0)[..., :, 1]
    c = np.cross(_unit(d1), _unit(d2))
    s = np.sign(np.sum(c * y_ref, axis=-1, keepdims=True))
    s[s == 0] = 1.0
    return c * s + HINGE_BLEND * _unit(y_ref)


def _mean_offset(Rp, tp, m):
    """``mean_t R_pᵀ (m − t_p)`` (3,)."""
    return np.einsum("fji,fj->fi", Rp, m - tp).mean(axis=0)


# --------------------------------------------------------------------------------------------------
# projection onto a joint's DoF
# --------------------------------------------------------------------------------------------------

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


def unwrap_into_limits(poses: np.ndarray) -> np.ndarray:
    """Unwrap every angle DoF over time, then shift each series by 2πk (|k| ≤ 2) to violate its limits least."""
    x = poses.copy()
    for d in range(N_DOF):
        if DOF_AXIS[d] >= 3:
            continue
        s = np.unwrap(x[:, d])
        lo, hi = DOF_LOWER[d], DOF_UPPER[d]
        if np.isfinite(lo) or np.isfinite(hi):
            best, best_k = None, 0
            for k in (0, -1, 1, -2, 2):
                y = s + 2 * np.pi * k
                v = np.sum(np.maximum(lo - y, 0) + np.maximum(y - hi, 0))
                if best is None or v < best - 1e-9:
                    best, best_k = v, k
            s = s + 2 * np.pi * best_k
        x[:, d] = s
    return x


#: cost per radian·frame of leaving a joint limit, against the squared steps (rad²) of the path
LIMIT_COST = 1.0
#: cost per second of a 3-DoF joint on its non-principal Euler branch (|middle angle| > π/2): where
#: both branches lie inside the limits, the path returns to the principal one (same posture, same
#: angles) when a switch (steps of about π in the outer angles, cost ≈ 2π²) pays off within seconds
ALT_BRANCH_COST = 5.0
#: the 2π shifts tried per angle and frame, and the passes (each can undo one more turn)
SHIFTS = (-1, 0, 1)
MAX_PASSES = 8


@njit
def _limit_path(cand, pen, lower, upper, limit_cost, shifts, out_state):
    """Viterbi over states (branch b, shifts k_i): cand (F,B,n) values, state value cand[t,b] + 2π k.

    cost = Σ_t limit_cost·violation(t) + pen[t,b] + Σ_t ‖Δ_t‖² with every |Δ_t,i| ≤ π (else not allowed),
    plus 1e-9 per frame off state 0 (branch 0, no shift: the series as given) to break ties towards it.
    """
    F, B, n = cand.shape
    K = shifts.shape[0]
    nk = K ** n
    S = B * nk
    two_pi = 2.0 * np.pi
    val = np.empty((S, n))
    prev_val = np.empty((S, n))
    cost = np.empty(S)
    new = np.empty(S)
    back = np.empty((F, S), dtype=np.int64)
    zero_k = 0
    for i in range(n):
        zero_k = zero_k * K + (K // 2)
    for t in range(F):
        for s in range(S):
            b = s // nk
            r = s % nk
            v = 0.0
            for i in range(n - 1, -1, -1):
                k = shifts[r % K]
                r //= K
                x = cand[t, b, i] + two_pi * k
                val[s, i] = x
                if x < lower[i]:
                    v += lower[i] - x
                elif x > upper[i]:
                    v += x - upper[i]
            own = limit_cost * v + pen[t, b] + (0.0 if s == zero_k else 1e-9)
            if t == 0:
                new[s] = own
                back[t, s] = -1
            else:
                best = np.inf
                arg = -1
                for q in range(S):
                    if not np.isfinite(cost[q]):
                        continue
                    c = cost[q]
                    ok = True
                    for i in range(n):
                        d = val[s, i] - prev_val[q, i]
                        if d > np.pi + 1e-9 or d < -np.pi - 1e-9:
                            ok = False
                            break
                        c += d * d
                    if ok and c < best:
                        best = c
                        arg = q
                new[s] = best + own
                back[t, s] = arg
        for s in range(S):
            cost[s] = new[s]
            for i in range(n):
                prev_val[s, i] = val[s, i]
    s_best = 0
    for s in range(S):
        if cost[s] < cost[s_best]:
            s_best = s
    for t in range(F - 1, -1, -1):
        out_state[t] = s_best
        s_best = back[t, s_best]


def _violation(x, lo, hi):
    return np.maximum(lo - x, 0.0) + np.maximum(x - hi, 0.0)


def continuous_into_limits(poses: np.ndarray, others: dict, fps: float = 30.0) -> np.ndarray:
    """Per joint leaving its limits: the path of equivalent angle sets (module docstring) that leaves them least.

    ``others`` maps a 3-DoF joint's DoF indices (tuple) to its other Euler branch (F,3); every other
    limited angle DoF is treated alone (2π shifts only). A joint's series is replaced only where the
    path lowers its total violation; steps stay within ±π.
    """
    x = poses.copy()
    groups = [(tuple(ix), oth) for ix, oth in others.items()]
    grouped = {i for ix, _ in groups for i in ix}
    groups += [((d,), None) for d in range(N_DOF) if DOF_AXIS[d] < 3 and d not in grouped]
    shifts = np.array(SHIFTS, dtype=np.int64)
    two_pi = 2.0 * np.pi
    for ix, oth in groups:
        ix_a = np.array(ix)
        lo, hi = DOF_LOWER[ix_a], DOF_UPPER[ix_a]
        if not (np.all(np.isfinite(lo)) or np.all(np.isfinite(hi))) and len(ix) == 1:
            continue
        cur = x[:, ix_a]
        before = _violation(cur, lo, hi).sum()
        for _ in range(MAX_PASSES):        # each pass undoes up to one more turn of winding
            if before <= 0.0:
                break
            if oth is None:
                cand = cur[:, None, :]
            else:
                near = oth + two_pi * np.round((cur - oth) / two_pi)
                cand = np.stack([cur, near], axis=1)
            pen = np.zeros(cand.shape[:2])
            if oth is not None:
                pen[np.abs(wrap(cand[:, :, 1])) > 0.5 * np.pi + 1e-9] = ALT_BRANCH_COST / fps
            state = np.empty(x.shape[0], dtype=np.int64)
            _limit_path(np.ascontiguousarray(cand), pen, np.ascontiguousarray(lo), np.ascontiguousarray(hi),
                        LIMIT_COST, shifts, state)
            K, n = len(SHIFTS), len(ix)
            nk = K ** n
            b = state // nk
            r = state % nk
            ks = np.empty((x.shape[0], n))
            for i in range(n - 1, -1, -1):
                ks[:, i] = shifts[r % K]
                r //= K
            path = cand[np.arange(x.shape[0]), b] + two_pi * ks
            after = _violation(path, lo, hi).sum()
            if not after < before - 1e-9:
                break
            cur, before = path, after
            if oth is not None:            # the other branch of the new path's frames
                oth = np.where((b == 1)[:, None], x[:, ix_a], oth)
                x[:, ix_a] = path
            else:
                x[:, ix_a] = path
    return x


# --------------------------------------------------------------------------------------------------
# retargeting
# --------------------------------------------------------------------------------------------------

_FRAME_KEYS = ("pelvis", "torso", "head", "l_clavicle", "l_upper_arm", "l_lower_arm", "l_hand", "l_thigh",
               "l_shin", "l_foot", "r_clavicle", "r_upper_arm", "r_lower_arm", "r_hand", "r_thigh", "r_shin",
               "r_foot")
#: model frame → the source point at its origin
ORIGIN_POINT = {"pelvis": "pelvis", "torso": "spine_mid", "head": "thorax"}
for _s in "lr":
    ORIGIN_POINT.update({f"{_s}_clavicle": f"{_s}_clavicle", f"{_s}_upper_arm": f"{_s}_shoulder",
                         f"{_s}_lower_arm": f"{_s}_elbow", f"{_s}_hand": f"{_s}_wrist", f"{_s}_thigh": f"{_s}_hip",
                         f"{_s}_shin": f"{_s}_knee", f"{_s}_foot": f"{_s}_ankle"})
#: marker m → source point (the MARKERS order)
MARKER_POINT = tuple(MARKERS)


def _frame_dofs(f):
    s = FRAME_DOF_START[f]
    idx = [k for k in range(s, s + FRAME_DOF_COUNT[f]) if DOF_AXIS[k] < 3]
    return idx, tuple(int(DOF_AXIS[k]) for k in idx)


def retarget(clip: Clip) -> Retargeted:
    """Retarget ``clip`` onto the 40-DoF model (see the module docstring)."""
    sk = clip.skeleton
    src = clip.source or "<clip>"
    if clip.n_frames < 1:
        raise InputError(f"{src}: no frames to retarget")
    P = resolve_points(sk, POINT_KEYS, src)
    REF = resolve_frames(sk, tuple(k for k in _FRAME_KEYS), src)
    G, p = clip.global_transforms()
    ends = clip.end_positions(G, p)
    m = {k: (ends if is_end else p)[:, j] for k, (j, is_end) in P.items()}
    rest = sk.rest_positions()
    rest_pt = {k: (rest[j] + (sk.end_sites[j] if is_end else 0.0)) for k, (j, is_end) in P.items()}
    x_ref = {k: G[:, j, :, 0] for k, j in REF.items()}
    y_ref = {k: G[:, j, :, 1] for k, j in REF.items()}
    Fn = clip.n_frames
    if not np.all(np.isfinite(p)):
        raise InputError(f"{src}: frame {int(np.flatnonzero(~np.isfinite(p).all(axis=(1, 2)))[0])}: "
                         "joint positions are not finite")

    R = np.zeros((Fn, N_FRAMES, 3, 3))
    t = np.zeros((Fn, N_FRAMES, 3))
    off = np.zeros((N_FRAMES, 3))
    poses = np.zeros((Fn, N_DOF))
    others = {}                      # 3-DoF joint → its other Euler branch (continuous_into_limits)
    F_ = FRAME_INDEX

    # --- pelvis: the source root frame, aligned at rest (z up, y along the hip line)
    hip_line = rest_pt["l_hip"] - rest_pt["r_hip"]
    hip_line[2] = 0.0
    M0 = _frame(np.array([0.0, 0.0, 1.0])[None], 2, 1.0, hip_line[None], 1)[0]
    T0 = G[:, P["pelvis"][0]] @ M0
    idx, axes = _frame_dofs(0)
    poses[:, idx], others[tuple(idx)] = _euler3_both(axes, T0, DOF_LOWER[idx], DOF_UPPER[idx])
    poses[:, 0:3] = m["pelvis"]
    R[:, 0] = _dof_rotation(axes, poses[:, idx])
    t[:, 0] = m["pelvis"]

    def place(f):
        pa = FRAME_PARENT[f]
        off[f] = _mean_offset(R[:, pa], t[:, pa], m[ORIGIN_POINT[FRAMES[f]]])
        t[:, f] = t[:, pa] + R[:, pa] @ off[f]

    def solve(f, T, weights=None):
        """Project the target world orientation T onto frame f's DoF and set R_f."""
        pa = FRAME_PARENT[f]
        rel = np.swapaxes(R[:, pa], 1, 2) @ T
        idx, axes = _frame_dofs(f)
        if len(axes) == 3:
            th, others[tuple(idx)] = _euler3_both(axes, rel, DOF_LOWER[idx], DOF_UPPER[idx])
        else:
            th = project_dofs(axes, rel, weights)
        poses[:, idx] = th
        R[:, f] = R[:, pa] @ _dof_rotation(axes, th)

    seg_w = {"z": (1.0, 1.0, AXIS_WEIGHT), "x": (AXIS_WEIGHT, 1.0, 1.0)}

    # --- torso and head: axis at the next marker, twist from the source thorax / head frame
    f = F_["torso"]
    place(f)
    solve(f, _frame(m["thorax"] - t[:, f], 2, 1.0, x_ref["torso"], 0))
    f = F_["head"]
    place(f)
    solve(f, _frame(m["head"] - t[:, f], 2, 1.0, x_ref["head"], 0))
    head_len = float(np.mean(np.linalg.norm(m["head"] - t[:, f], axis=1)))

    lengths = {}
    for s in "lr":
        # --- clavicle: points the shoulder exactly (2 DoF)
        fc = F_[f"{s}_clavicle"]
        place(fc)
        tor = F_["torso"]
        wv = np.einsum("fji,fj->fi", R[:, tor], m[f"{s}_shoulder"] - t[:, fc])
        v = _unit(wv.mean(axis=0))
        idx, axes = _frame_dofs(fc)
        assert axes == (0, 2), "clavicle DoF are expected to be (x, z)"
        th0 = _point_clavicle(v, _unit(wv))
        poses[:, idx] = th0
        R[:, fc] = R[:, tor] @ _dof_rotation(axes, th0)
        # --- upper arm: axis at the elbow, twist from the elbow's bend plane
        fu = F_[f"{s}_upper_arm"]
        place(fu)
        d1 = m[f"{s}_elbow"] - t[:, fu]
        hinge = _hinge_axis(d1, m[f"{s}_wrist"] - m[f"{s}_elbow"], x_ref[f"{s}_upper_arm"])
        solve(fu, _frame(d1, 2, -1.0, hinge, 1))
        # --- lower arm (2 DoF): axis at the wrist, twist from the source wrist/forearm frame
        fl = F_[f"{s}_lower_arm"]
        place(fl)
        solve(fl, _frame(m[f"{s}_wrist"] - t[:, fl], 2, -1.0, x_ref[f"{s}_lower_arm"], 0), seg_w["z"])
        # --- hand (1 DoF)
        fh = F_[f"{s}_hand"]
        place(fh)
        solve(fh, _frame(m[f"{s}_hand_end"] - t[:, fh], 2, -1.0, x_ref[f"{s}_hand"], 0), seg_w["z"])
        lengths.setdefault("hand", []).append(np.mean(np.linalg.norm(m[f"{s}_hand_end"] - m[f"{s}_wrist"], axis=1)))
        # --- thigh: axis at the knee, twist from the knee's bend plane
        ft = F_[f"{s}_thigh"]
        place(ft)
        d1 = m[f"{s}_knee"] - t[:, ft]
        hinge = _hinge_axis(d1, m[f"{s}_ankle"] - m[f"{s}_knee"], x_ref[f"{s}_thigh"])
        solve(ft, _frame(d1, 2, -1.0, hinge, 1))
        # --- shin (2 DoF): axis at the ankle, twist from the foot's plane (so the 1-DoF ankle can aim the foot)
        fs = F_[f"{s}_shin"]
        place(fs)
        d1 = m[f"{s}_ankle"] - t[:, fs]
        hinge = _hinge_axis(d1, m[f"{s}_toe"] - m[f"{s}_ankle"], x_ref[f"{s}_shin"])
        solve(fs, _frame(d1, 2, -1.0, hinge, 1), seg_w["z"])
        # --- foot (1 DoF): +x at the toe
        ff = F_[f"{s}_foot"]
        place(ff)
        solve(ff, _frame(m[f"{s}_toe"] - t[:, ff], 0, 1.0, y_ref[f"{s}_foot"], 1), seg_w["x"])
        lengths.setdefault("foot", []).append(float(np.linalg.norm(rest_pt[f"{s}_toe_end"] - rest_pt[f"{s}_ankle"])))

    poses = unwrap_into_limits(poses)
    # the other branch, unwrapped alongside (continuous_into_limits brings it next to the series)
    poses = continuous_into_limits(poses, others, clip.fps)
    body = _body(off, head_len, lengths)
    truth = np.stack([m[k] for k in MARKER_POINT], axis=1)
    Rk, tk = forward_kinematics(poses, body)
    est = fk_markers(Rk, tk, body)
    err = np.linalg.norm(est - truth, axis=2)
    return Retargeted(name=clip.name, fps=clip.fps, poses=poses, markers=truth, body=body,
                      residual_mm=float(err.mean()), per_marker_mm=err.mean(axis=0), max_mm=float(err.max()),
                      source=clip.source)


def _body(off: np.ndarray, head_len: float, lengths: dict) -> BodyShape:
    """BodyShape from the fitted offsets (all given as vectors) and segment lengths."""
    F_ = FRAME_INDEX
    L = {}

    def side_mean(frame_suffix):
        return float(np.mean([np.linalg.norm(off[F_[f"{s}_{frame_suffix}"]]) for s in "lr"]))
    L["pelvis"] = max(float(off[F_["torso"], 2]), 1.0)
    L["torso"] = float(np.linalg.norm(off[F_["head"]]))
    L["head"] = head_len
    L["clavicle"] = side_mean("upper_arm")
    L["upper_arm"] = side_mean("lower_arm")
    L["lower_arm"] = side_mean("hand")
    L["hand"] = float(np.mean(lengths["hand"]))
    L["thigh"] = side_mean("shin")
    L["shin"] = side_mean("foot")
    L["foot"] = float(np.mean(lengths["foot"]))
    hip_drop = -float(np.mean([off[F_[f"{s}_thigh"], 2] for s in "lr"]))
    # stature: vertical chain ankle → head top, plus the table's ankle height (a fraction of H)
    chain = L["shin"] + L["thigh"] + hip_drop + L["pelvis"] + L["torso"] + L["head"]
    height = chain / (1.0 - LENGTH_TABLE["ankle_height"])
    L["hip_width"] = float(np.mean([abs(off[F_[f"{s}_thigh"], 1]) for s in "lr"]))
    L["hip_drop"] = hip_drop
    kw = {f"{FRAMES[f]}_offset": off[f].copy() for f in range(1, N_FRAMES)}
    return body_from_lengths(height, **L, **kw)


def load_take(path, fps: float | None, skeleton=None, name=None, options=None) -> Retargeted:
    """Read a take (:func:`fasttrack.motion.intake.read_take`: map, axes, unit, rest pose, leading T-pose
    dropped), resample to ``fps`` (None: keep the file's rate), retarget, apply ``options.invalid``."""
    from .intake import TakeOptions, read_take
    from .resample import resample
    opts = options if options is not None else TakeOptions()
    clip, notes = read_take(path, skeleton=skeleton, options=opts)
    if fps is not None:
        clip = resample(clip, fps)
    ret = retarget(clip)
    ret = dataclasses.replace(ret, notes=tuple(notes))
    ret = apply_invalid(ret, opts.invalid)
    if name is not None:
        ret = dataclasses.replace(ret, name=str(name))
    return ret


# --------------------------------------------------------------------------------------------------
# validity that tells
# --------------------------------------------------------------------------------------------------

def _residuals(poses, markers, body):
    Rk, tk = forward_kinematics(poses, body)
    err = np.linalg.norm(fk_markers(Rk, tk, body) - markers, axis=2)
    return float(err.mean()), err.mean(axis=0), float(err.max())


def apply_invalid(ret: Retargeted, action: str) -> Retargeted:
    """What to do with a take's invalid frames: ``keep`` (as retargeted), ``clamp`` (each DoF clipped into
    its limits; the residual is recomputed), ``widen`` (kept; the note says which limits to widen in
    the DoF table, :mod:`fasttrack.body.model`, and by how much), ``drop`` (only the longest run of
    valid frames is kept)."""
    if action == "keep":
        return ret
    rep = limit_report(ret.poses, ret.body)
    n_bad = int(np.sum(~rep.valid))
    if n_bad == 0:
        return ret
    src = Path(ret.source).name if ret.source else ret.name
    if action == "clamp":
        poses = np.clip(ret.poses, DOF_LOWER, DOF_UPPER)
        mean, per, mx = _residuals(poses, ret.markers, ret.body)
        note = f"{src}: invalid: clamp: {int(np.sum(np.any(rep._out_mask, axis=1)))} frames clipped into the limits"
        return dataclasses.replace(ret, poses=poses, residual_mm=mean, per_marker_mm=per, max_mm=mx,
                                   notes=ret.notes + (note,))
    if action == "widen":
        note = f"{src}: invalid: widen: {n_bad} invalid frames kept ({rep.describe(top=N_DOF) or 'collisions only'})"
        return dataclasses.replace(ret, notes=ret.notes + (note,))
    if action == "drop":
        v = rep.valid.astype(np.int8)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], v, [0]])))
        runs = edges.reshape(-1, 2)
        if runs.size == 0:
            raise InputError(f"{src}: invalid: drop: no valid frame left ({rep.describe()}); use clamp or widen")
        a, b = runs[np.argmax(runs[:, 1] - runs[:, 0])]
        poses, markers = ret.poses[a:b], ret.markers[a:b]
        mean, per, mx = _residuals(poses, markers, ret.body)
        note = f"{src}: invalid: drop: kept frames {a}:{b} (the longest valid run) of {ret.poses.shape[0]}"
        return dataclasses.replace(ret, poses=poses, markers=markers, residual_mm=mean, per_marker_mm=per, max_mm=mx,
                                   notes=ret.notes + (note,))
    raise InputError(f"invalid: {action!r}: expected keep, clamp, widen or drop")
