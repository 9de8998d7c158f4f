"""The tracker's pose likelihood: one fused FK + cones + validity pass, then the image likelihood.

Notation as in :mod:`fasttrack.body.kinematics` and :mod:`fasttrack.vision.likelihood`: poses x
(P, 40) → frame rotations R_f and origins t_f (forward kinematics) → cones (P, 15, 4, 3) with rows
(p0, p1, u, v) → ``valid`` (P,) = inside the joint limits and no gross leg/arm interpenetration →
log p(y | x) (P,) by :func:`fasttrack.vision.likelihood.log_likelihood` (−inf where invalid).

:func:`pose_cones_validity` does the first three steps in ONE pass over the particles (one
launch instead of three parallel ones, serial below PARALLEL_MIN_POSES poses, no (P, 17, 3, 3)
intermediate, FK without the products by the 0s and 1s of the elementary rotations), with the arithmetic of
``forward_kinematics`` → ``cones`` → ``validity``: cones and ``valid`` are bit-identical to theirs,
except that a pose outside the joint limits is invalid without computing its FK (its cone rows are
zeros; the likelihood never reads the cones of an invalid particle). :func:`pose_log_likelihood`
is therefore bit-identical to :func:`fasttrack.vision.likelihood.pose_log_likelihood`.
"""
from __future__ import annotations

import time

import numpy as np
from numba import prange

from .._jit import njit, pjit
from ..body.kinematics import COLLISION_PAIRS, _as_poses, collision_min_distance
from ..body.model import (DOF_AXIS, DOF_LOWER, DOF_UPPER, FRAME_DOF_COUNT, FRAME_DOF_START, FRAME_PARENT,
                          N_SEGMENTS, SEGMENT_FRAME)

#: poses per prange item of the fused kernel (scratch is allocated once per chunk; results do not depend on it)
CHUNK = 32
#: below this many poses the serial driver runs (parallel=None). A parallel launch pays the wake-up
#: of the worker threads: ~0.03 ms on an idle machine, but ~5 ms (median, 200 launches) on this
#: 2-core machine under its usual nice-19 background load, against ~1.3 µs of work per pose.
PARALLEL_MIN_POSES = 4096


@njit
def _rotate_columns(M, axis, c, s):
    """M ← M · R_axis(θ) (c = cos θ, s = sin θ) on the two columns the rotation mixes.

    Value-identical to the dense product ``kinematics._matmul33(M, R_axis)`` for finite M, c, s:
    the dropped terms are products with the exact 0 and 1 of R_axis, which change no value (at most
    the sign of a zero). Columns (j, k) mixed: x → (1, 2), y → (2, 0) read as (0, 2), z → (0, 1).
    """
    if axis == 0:                       # col1 = M1 c + M2 s,  col2 = M1 (−s) + M2 c
        for i in range(3):
            a = M[i, 1]
            b = M[i, 2]
            M[i, 1] = a * c + b * s
            M[i, 2] = a * (-s) + b * c
    elif axis == 1:                     # col0 = M0 c + M2 (−s),  col2 = M0 s + M2 c
        for i in range(3):
            a = M[i, 0]
            b = M[i, 2]
            M[i, 0] = a * c + b * (-s)
            M[i, 2] = a * s + b * c
    else:                               # col0 = M0 c + M1 s,  col1 = M0 (−s) + M1 c
        for i in range(3):
            a = M[i, 0]
            b = M[i, 1]
            M[i, 0] = a * c + b * s
            M[i, 1] = a * (-s) + b * c


@njit
def fk_fast(pose, offsets, parent, dof_start, dof_count, dof_axis, R, t, rel):
    """FK of one finite pose into R (F,3,3), t (F,3); value-identical to ``kinematics.fk_single``.

    Same equations (R_f = R_parent · Π_k R_axis_k(θ_k), t_f = t_parent + R_parent · offset_f) and
    the same rounding: each elementary rotation is applied to its two columns only
    (:func:`_rotate_columns`); a frame with one rotational DoF applies it to a copy of R_parent
    (= the dense R_parent · R_axis), a frame with more builds R_rel and takes the dense product.
    ``rel`` (3,3) is scratch.
    """
    n_frames = parent.shape[0]
    for f in range(n_frames):
        for i in range(3):
            for j in range(3):
                rel[i, j] = 1.0 if i == j else 0.0
        trans0 = 0.0
        trans1 = 0.0
        trans2 = 0.0
        n_rot = 0
        last_ax = 0
        last_k = 0
        for k in range(dof_start[f], dof_start[f] + dof_count[f]):
            ax = dof_axis[k]
            if ax >= 3:
                if ax == 3:
                    trans0 = pose[k]
                elif ax == 4:
                    trans1 = pose[k]
                else:
                    trans2 = pose[k]
            else:
                n_rot += 1
                last_ax = ax
                last_k = k
        p = parent[f]
        if p >= 0:
            for i in range(3):
                t[f, i] = t[p, i] + R[p, i, 0] * offsets[f, 0] + R[p, i, 1] * offsets[f, 1] + R[p, i, 2] * offsets[f, 2]
        else:
            t[f, 0] = offsets[f, 0] + trans0
            t[f, 1] = offsets[f, 1] + trans1
            t[f, 2] = offsets[f, 2] + trans2
        if p >= 0 and n_rot == 1:
            # R_f = R_p · R_axis(θ): the dense product reduced to the two mixed columns
            for i in range(3):
                for j in range(3):
                    R[f, i, j] = R[p, i, j]
            th = pose[last_k]
            _rotate_columns(R[f], last_ax, np.cos(th), np.sin(th))
            continue
        for k in range(dof_start[f], dof_start[f] + dof_count[f]):
            ax = dof_axis[k]
            if ax < 3:
                th = pose[k]
                _rotate_columns(rel, ax, np.cos(th), np.sin(th))
        if p < 0:
            for i in range(3):
                for j in range(3):
                    R[f, i, j] = rel[i, j]
        else:
            for i in range(3):
                for j in range(3):
                    R[f, i, j] = R[p, i, 0] * rel[0, j] + R[p, i, 1] * rel[1, j] + R[p, i, 2] * rel[2, j]


@njit
def _axis_distance(c, a, b):
    """Shortest distance between the axes [p0, p1] of cones a and b of one pose's cones c (S,4,3).

    The arithmetic of ``kinematics._segment_distance`` (clamped closest points), read by index so
    that no array views are made.
    """
    d1x = c[a, 1, 0] - c[a, 0, 0]; d1y = c[a, 1, 1] - c[a, 0, 1]; d1z = c[a, 1, 2] - c[a, 0, 2]
    d2x = c[b, 1, 0] - c[b, 0, 0]; d2y = c[b, 1, 1] - c[b, 0, 1]; d2z = c[b, 1, 2] - c[b, 0, 2]
    rx = c[a, 0, 0] - c[b, 0, 0]; ry = c[a, 0, 1] - c[b, 0, 1]; rz = c[a, 0, 2] - c[b, 0, 2]
    aa = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    eps = 1e-12
    if aa <= eps and e <= eps:
        return np.sqrt(rx * rx + ry * ry + rz * rz)
    if aa <= eps:
        s = 0.0
        tt = min(max(f / e, 0.0), 1.0)
    else:
        cc = d1x * rx + d1y * ry + d1z * rz
        if e <= eps:
            tt = 0.0
            s = min(max(-cc / aa, 0.0), 1.0)
        else:
            bb = d1x * d2x + d1y * d2y + d1z * d2z
            den = aa * e - bb * bb
            s = min(max((bb * f - cc * e) / den, 0.0), 1.0) if den > eps else 0.0
            tt = (bb * s + f) / e
            if tt < 0.0:
                tt = 0.0
                s = min(max(-cc / aa, 0.0), 1.0)
            elif tt > 1.0:
                tt = 1.0
                s = min(max((bb - cc) / aa, 0.0), 1.0)
    dx = rx + d1x * s - d2x * tt
    dy = ry + d1y * s - d2y * tt
    dz = rz + d1z * s - d2z * tt
    return np.sqrt(dx * dx + dy * dy + dz * dz)


@njit
def _pose_cones_valid(pose, offsets, parent, dof_start, dof_count, dof_axis, seg_frame, seg_vec, seg_u, seg_v,
                      lower, upper, pairs, min_dist, R, t, rel, out):
    """Cones of one pose into out (S,4,3); True iff inside the limits and no pair interpenetrates.

    Serial worker; R (F,3,3), t (F,3) scratch. Limits first (NaN fails): an out-of-limits pose
    leaves zeros in ``out`` and skips its FK.
    """
    for k in range(pose.shape[0]):
        v = pose[k]
        if not (v >= lower[k] and v <= upper[k] and np.isfinite(v)):      # NaN and ±inf fail too
            for s in range(out.shape[0]):
                for r in range(4):
                    for i in range(3):
                        out[s, r, i] = 0.0
            return False
    fk_fast(pose, offsets, parent, dof_start, dof_count, dof_axis, R, t, rel)
    for s in range(seg_frame.shape[0]):                # = kinematics.cones_kernel
        f = seg_frame[s]
        for i in range(3):
            a = R[f, i, 0] * seg_vec[s, 0] + R[f, i, 1] * seg_vec[s, 1] + R[f, i, 2] * seg_vec[s, 2]
            out[s, 0, i] = t[f, i]
            out[s, 1, i] = t[f, i] + a
            out[s, 2, i] = R[f, i, 0] * seg_u[s, 0] + R[f, i, 1] * seg_u[s, 1] + R[f, i, 2] * seg_u[s, 2]
            out[s, 3, i] = R[f, i, 0] * seg_v[s, 0] + R[f, i, 1] * seg_v[s, 1] + R[f, i, 2] * seg_v[s, 2]
    for q in range(pairs.shape[0]):                    # = kinematics.validity_kernel
        a = pairs[q, 0]
        b = pairs[q, 1]
        if _axis_distance(out, a, b) < min_dist[q]:
            return False
    return True


@pjit
def pose_cones_validity_kernel(poses, offsets, parent, dof_start, dof_count, dof_axis, seg_frame, seg_vec, seg_u,
                               seg_v, lower, upper, pairs, min_dist, cones, valid):
    """Parallel driver: cones (P,S,4,3) and valid (P,) of poses (P,40); prange over chunks of CHUNK poses."""
    P = poses.shape[0]
    F = parent.shape[0]
    for ch in prange((P + CHUNK - 1) // CHUNK):
        R = np.empty((F, 3, 3))
        t = np.empty((F, 3))
        rel = np.empty((3, 3))
        for n in range(ch * CHUNK, min(P, (ch + 1) * CHUNK)):
            valid[n] = _pose_cones_valid(poses[n], offsets, parent, dof_start, dof_count, dof_axis, seg_frame,
                                         seg_vec, seg_u, seg_v, lower, upper, pairs, min_dist, R, t, rel, cones[n])


@njit
def pose_cones_validity_serial(poses, offsets, parent, dof_start, dof_count, dof_axis, seg_frame, seg_vec, seg_u,
                               seg_v, lower, upper, pairs, min_dist, cones, valid):
    """Serial driver, same outputs as :func:`pose_cones_validity_kernel` (one scratch set)."""
    F = parent.shape[0]
    R = np.empty((F, 3, 3))
    t = np.empty((F, 3))
    rel = np.empty((3, 3))
    for n in range(poses.shape[0]):
        valid[n] = _pose_cones_valid(poses[n], offsets, parent, dof_start, dof_count, dof_axis, seg_frame,
                                     seg_vec, seg_u, seg_v, lower, upper, pairs, min_dist, R, t, rel, cones[n])


class _BodyTables:
    """The per-body constant arrays of the kernel, C-contiguous float64 (made once per body)."""

    def __init__(self, body):
        self.body = body
        self.offsets = np.ascontiguousarray(body.offsets, dtype=np.float64)
        self.seg_vec = np.ascontiguousarray(body.seg_axis * body.seg_length[:, None], dtype=np.float64)
        self.seg_u = np.ascontiguousarray(body.seg_u, dtype=np.float64)
        self.seg_v = np.ascontiguousarray(body.seg_v, dtype=np.float64)
        self.min_dist = np.ascontiguousarray(collision_min_distance(body), dtype=np.float64)


_TABLES: dict = {}


def _tables(body) -> _BodyTables:
    tab = _TABLES.get(id(body))
    if tab is None or tab.body is not body:
        if len(_TABLES) > 16:
            _TABLES.clear()
        tab = _TABLES[id(body)] = _BodyTables(body)
    return tab


def pose_cones_validity(poses, body, cones_out: np.ndarray | None = None, valid_out: np.ndarray | None = None,
                        parallel: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(cones (P,15,4,3), valid (P,) bool) of poses (P,40) in one pass (module docstring).

    ``cones_out`` / ``valid_out`` are optional buffers of exactly those shapes and dtypes, reused.
    ``parallel``: the parallel or the serial driver (same results); None: parallel from
    PARALLEL_MIN_POSES poses.
    """
    x, _ = _as_poses(poses)
    P = x.shape[0]
    c = cones_out
    if c is None or c.shape != (P, N_SEGMENTS, 4, 3) or c.dtype != np.float64 or not c.flags.c_contiguous:
        c = np.empty((P, N_SEGMENTS, 4, 3))
    v = valid_out
    if v is None or v.shape != (P,) or v.dtype != np.bool_:
        v = np.empty(P, dtype=np.bool_)
    tab = _tables(body)
    if parallel is None:
        parallel = P >= PARALLEL_MIN_POSES
    driver = pose_cones_validity_kernel if parallel else pose_cones_validity_serial
    driver(x, tab.offsets, FRAME_PARENT, FRAME_DOF_START, FRAME_DOF_COUNT, DOF_AXIS,
                               SEGMENT_FRAME, tab.seg_vec, tab.seg_u, tab.seg_v, DOF_LOWER, DOF_UPPER,
                               COLLISION_PAIRS, tab.min_dist, c, v)
    return c, v


class PoseLikelihood:
    """log p(y | x) of poses for one body and likelihood settings, with reused buffers and stage timings.

    ``score(poses, obs)`` = :func:`pose_cones_validity` then ``vision.likelihood.log_likelihood``;
    ``seconds`` accumulates wall time under "kinematics" (FK + cones + validity) and
    "likelihood" (the image kernel). ``parallel_kinematics`` picks the FK driver (None: by P).
    Not thread-safe (one per job).
    """

    def __init__(self, body, settings, parallel_kinematics: bool | None = None):
        self.body = body
        self.settings = settings
        self.parallel = parallel_kinematics
        self.seconds = {"kinematics": 0.0, "likelihood": 0.0}
        #: the clock of ``seconds`` (time.thread_time gives CPU seconds of this thread)
        self.clock = time.perf_counter
        self.calls = 0
        self._cones = None
        self._valid = None

    def score(self, poses, obs) -> np.ndarray:
        from ..vision.likelihood import log_likelihood
        clock = self.clock
        t0 = clock()
        c, v = pose_cones_validity(poses, self.body, self._cones, self._valid, self.parallel)
        self._cones, self._valid = c, v
        t1 = clock()
        out = log_likelihood(c, self.body.radii, v, obs, self.settings)
        t2 = clock()
        self.seconds["kinematics"] += t1 - t0
        self.seconds["likelihood"] += t2 - t1
        self.calls += 1
        return out

    def bind(self, obs):
        """The likelihood callable ``loglik(poses) -> (P,)`` of one frame (what a filter takes)."""
        return lambda poses: self.score(poses, obs)


def pose_log_likelihood(poses, body, obs, settings) -> np.ndarray:
    """log p(y | x) (P,) of poses (P,40); bit-identical to vision.likelihood.pose_log_likelihood."""
    from ..vision.likelihood import log_likelihood
    c, v = pose_cones_validity(poses, body)
    return log_likelihood(c, body.radii, v, obs, settings)
