"""Joint-angle series over time brought into the joint limits (the last part of the retargeting,
:mod:`fasttrack.motion.retarget`).

Angles are unwrapped over time (``np.unwrap``) and each series is shifted by a multiple of 2π
into its joint limits where that helps (:func:`unwrap_into_limits`); then, for each joint whose
series still leaves its limits, :func:`continuous_into_limits` picks per frame among the
equivalent angle sets (the other Euler branch ``(a+π, π−b, c+π)`` and 2π shifts of each angle)
the path that leaves the limits least while every step stays within ±π (a dynamic programme,
:func:`_limit_path`): the same posture gets the same angle after arm circles, at any frame rate,
and series inside their limits are kept bit for bit.
"""
from __future__ import annotations

import numpy as np
from .._jit import njit
from ..body.model import DOF_AXIS, DOF_LOWER, DOF_UPPER, N_DOF
from .skeleton import wrap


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
