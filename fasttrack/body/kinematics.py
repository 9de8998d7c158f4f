"""Forward kinematics for batches of 40-D poses (conventions in :mod:`fasttrack.body.model`).

``R_f = R_parent(f) · Π_k R_axis_k(θ_k)``,  ``t_f = t_parent(f) + R_parent(f) · offset_f``.

* :func:`forward_kinematics` — public: validates, returns frame rotations (P,17,3,3) and origins (P,17,3).
* :func:`fk_kernel` — the ``@njit(parallel)`` worker (one pose per prange item, writes its own slot).
* :func:`fk_reference` — plain NumPy, obviously correct, used by the tests.
* :func:`markers`, :func:`cones` — the 15 virtual markers and the 15 cones in world coordinates.
* :func:`validity` — joint limits and gross interpenetration of the legs and of the arms.
* :func:`pose_cones_validity` — FK, cones and validity in ONE pass over the poses (the tracker's
  per-layer kinematics: one launch, serial below PARALLEL_MIN_POSES poses, no (P, 17, 3, 3)
  intermediate): cones and ``valid`` equal those of ``cones(forward_kinematics())`` and
  ``validity``, except that a pose outside the joint limits skips its FK (its cone rows are zeros).
"""
from __future__ import annotations

import numpy as np
from numba import prange

from .._jit import njit, pjit
from ..errors import InputError
from .model import (DOF_AXIS, DOF_LOWER, DOF_UPPER, FRAME_DOF_COUNT, FRAME_DOF_START, FRAME_PARENT,
                    MARKER_FRAME, N_DOF, N_FRAMES, N_SEGMENTS, SEGMENT_FRAME, SEGMENT_INDEX,
                    BodyShape)


@njit
def _rotate_columns(M, axis, c, s):
    """M ← M · R_axis(θ) (c = cos θ, s = sin θ) on the two columns the rotation mixes.

    Value-identical to the dense 3×3 product M · R_axis for finite M, c, s: the dropped terms are products with the exact 0 and 1 of R_axis, which change no value (at most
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
def fk_single(pose, offsets, parent, dof_start, dof_count, dof_axis, R, t, rel):
    """FK of one pose into R (F,3,3) and t (F,3); frames in topological order (parent < f).

    Equations (R_f = R_parent · Π_k R_axis_k(θ_k), t_f = t_parent + R_parent · offset_f) and
    rounding: each elementary rotation is applied to its two columns only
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


@pjit
def fk_kernel(poses, offsets, parent, dof_start, dof_count, dof_axis, R, t):
    """Batch FK: poses (P,40) float64 → R (P,F,3,3), t (P,F,3); one pose per prange item."""
    for n in prange(poses.shape[0]):
        rel = np.empty((3, 3))
        fk_single(poses[n], offsets, parent, dof_start, dof_count, dof_axis, R[n], t[n], rel)


def _as_poses(poses) -> tuple[np.ndarray, bool]:
    x = np.asarray(poses, dtype=np.float64)
    single = x.ndim == 1
    x = np.atleast_2d(x)
    if x.ndim != 2 or x.shape[1] != N_DOF:
        raise InputError(f"poses: expected shape (P, {N_DOF}), got {np.shape(poses)}")
    return np.ascontiguousarray(x), single


def forward_kinematics(poses, body: BodyShape) -> tuple[np.ndarray, np.ndarray]:
    """Frame rotations R (P,17,3,3) and origins t (P,17,3), mm, world Z up, for poses (P,40)."""
    x, _ = _as_poses(poses)
    P = x.shape[0]
    R = np.empty((P, N_FRAMES, 3, 3))
    t = np.empty((P, N_FRAMES, 3))
    fk_kernel(x, body.offsets, FRAME_PARENT, FRAME_DOF_START, FRAME_DOF_COUNT, DOF_AXIS, R, t)
    return R, t


def _rot_np(axis, theta):
    """Vectorised elementary rotation matrices (n,3,3) for angles ``theta`` (n,)."""
    c, s = np.cos(theta), np.sin(theta)
    o, z = np.ones_like(theta), np.zeros_like(theta)
    if axis == 0:
        m = [[o, z, z], [z, c, -s], [z, s, c]]
    elif axis == 1:
        m = [[c, z, s], [z, o, z], [-s, z, c]]
    else:
        m = [[c, -s, z], [s, c, z], [z, z, o]]
    return np.moveaxis(np.array(m), (0, 1), (-2, -1))


def fk_reference(poses, body: BodyShape) -> tuple[np.ndarray, np.ndarray]:
    """Plain NumPy forward kinematics (the test oracle for :func:`fk_kernel`)."""
    x, _ = _as_poses(poses)
    P = x.shape[0]
    R = np.zeros((P, N_FRAMES, 3, 3))
    t = np.zeros((P, N_FRAMES, 3))
    for f in range(N_FRAMES):
        rel = np.broadcast_to(np.eye(3), (P, 3, 3)).copy()
        trans = np.zeros((P, 3))
        for k in range(FRAME_DOF_START[f], FRAME_DOF_START[f] + FRAME_DOF_COUNT[f]):
            ax = DOF_AXIS[k]
            if ax >= 3:
                trans[:, ax - 3] = x[:, k]
            else:
                rel = rel @ _rot_np(ax, x[:, k])
        p = FRAME_PARENT[f]
        if p < 0:
            R[:, f] = rel
            t[:, f] = body.offsets[f] + trans
        else:
            R[:, f] = R[:, p] @ rel
            t[:, f] = t[:, p] + R[:, p] @ body.offsets[f]
    return R, t


def markers(R: np.ndarray, t: np.ndarray, body: BodyShape) -> np.ndarray:
    """The 15 virtual markers (P,15,3): ``t_f + R_f · marker_offset`` (see MARKERS)."""
    mo = body.marker_offsets
    return t[:, MARKER_FRAME] + np.einsum("pmij,mj->pmi", R[:, MARKER_FRAME], mo)


def pose_markers(poses, body: BodyShape) -> np.ndarray:
    """Markers (P,15,3) straight from poses (P,40)."""
    R, t = forward_kinematics(poses, body)
    return markers(R, t, body)


@pjit
def cones_kernel(R, t, seg_frame, seg_vec, seg_u, seg_v, out):
    """out[n, s] = (t_f, t_f + R_f·seg_vec_s, R_f·u_s, R_f·v_s) with f = seg_frame[s]; one pose per prange item."""
    for n in prange(R.shape[0]):
        for s in range(seg_frame.shape[0]):
            f = seg_frame[s]
            for i in range(3):
                a = R[n, f, i, 0] * seg_vec[s, 0] + R[n, f, i, 1] * seg_vec[s, 1] + R[n, f, i, 2] * seg_vec[s, 2]
                out[n, s, 0, i] = t[n, f, i]
                out[n, s, 1, i] = t[n, f, i] + a
                out[n, s, 2, i] = R[n, f, i, 0] * seg_u[s, 0] + R[n, f, i, 1] * seg_u[s, 1] + R[n, f, i, 2] * seg_u[s, 2]
                out[n, s, 3, i] = R[n, f, i, 0] * seg_v[s, 0] + R[n, f, i, 1] * seg_v[s, 1] + R[n, f, i, 2] * seg_v[s, 2]


def cones_reference(R: np.ndarray, t: np.ndarray, body: BodyShape) -> np.ndarray:
    """Plain NumPy twin of :func:`cones` (the test oracle)."""
    Rs = R[:, SEGMENT_FRAME]
    p0 = t[:, SEGMENT_FRAME]
    out = np.empty((R.shape[0], N_SEGMENTS, 4, 3))
    out[:, :, 0] = p0
    out[:, :, 1] = p0 + np.einsum("psij,sj->psi", Rs, body.seg_axis * body.seg_length[:, None])
    out[:, :, 2] = np.einsum("psij,sj->psi", Rs, body.seg_u)
    out[:, :, 3] = np.einsum("psij,sj->psi", Rs, body.seg_v)
    return out


def cones(R: np.ndarray, t: np.ndarray, body: BodyShape) -> np.ndarray:
    """World cones (P,15,4,3): rows are proximal centre p0, distal centre p1, unit axes u, v.

    The cross-section at fraction s ∈ [0,1] along the axis is the ellipse
    ``p(s) + a(s)·cosφ·u + b(s)·sinφ·v`` with ``a(s) = a0 + s(a1−a0)``, ``b`` likewise,
    semi-axes from ``body.radii``.
    """
    R = np.ascontiguousarray(R, dtype=np.float64)
    t = np.ascontiguousarray(t, dtype=np.float64)
    out = np.empty((R.shape[0], N_SEGMENTS, 4, 3))
    cones_kernel(R, t, SEGMENT_FRAME, np.ascontiguousarray(body.seg_axis * body.seg_length[:, None]),
                 np.ascontiguousarray(body.seg_u), np.ascontiguousarray(body.seg_v), out)
    return out


def pose_cones(poses, body: BodyShape) -> np.ndarray:
    """World cones (P,15,4,3) straight from poses (P,40)."""
    R, t = forward_kinematics(poses, body)
    return cones(R, t, body)


# --------------------------------------------------------------------------------------------------
# validity
# --------------------------------------------------------------------------------------------------

def _pairs():
    S = SEGMENT_INDEX
    legs_l = [S["l_thigh"], S["l_shin"], S["l_foot"]]
    legs_r = [S["r_thigh"], S["r_shin"], S["r_foot"]]
    arms_l = [S["l_lower_arm"], S["l_hand"]]
    arms_r = [S["r_lower_arm"], S["r_hand"]]
    pairs = [(a, b) for a in legs_l for b in legs_r] + [(a, b) for a in arms_l for b in arms_r]
    return np.array(pairs, dtype=np.int64)


COLLISION_PAIRS = _pairs()
#: two segments interpenetrate grossly when their axes come closer than this fraction of the sum
#: of their mean radii
COLLISION_FRACTION = 0.5


@njit
def _axis_distance(c, a, b):
    """Shortest distance between the axes [p0, p1] of cones a and b of one pose's cones c (S,≥2,3)
    (clamped closest points of two 3D segments; read by index, so no array views are made)."""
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


@pjit
def validity_kernel(poses, cone_ends, lower, upper, pairs, min_dist, out):
    """out[n] = True iff pose n is within joint limits and no pair of cones interpenetrates."""
    for n in prange(poses.shape[0]):
        ok = True
        for k in range(poses.shape[1]):
            v = poses[n, k]
            if not (v >= lower[k] and v <= upper[k]):  # NaN fails too
                ok = False
                break
        if ok:
            for q in range(pairs.shape[0]):
                a = pairs[q, 0]
                b = pairs[q, 1]
                if _axis_distance(cone_ends[n], a, b) < min_dist[q]:
                    ok = False
                    break
        out[n] = ok


def collision_min_distance(body: BodyShape) -> np.ndarray:
    """Per collision pair, the axis distance below which the pair counts as interpenetrating."""
    mean_r = body.radii.mean(axis=1)
    return COLLISION_FRACTION * (mean_r[COLLISION_PAIRS[:, 0]] + mean_r[COLLISION_PAIRS[:, 1]])


def validity(poses, body: BodyShape, cone_array: np.ndarray | None = None) -> np.ndarray:
    """Boolean (P,) — inside the joint limits of DOF and no gross leg/arm interpenetration."""
    x, _ = _as_poses(poses)
    if cone_array is None:
        cone_array = pose_cones(x, body)
    out = np.empty(x.shape[0], dtype=np.bool_)
    validity_kernel(x, np.ascontiguousarray(cone_array[:, :, :2]), DOF_LOWER, DOF_UPPER, COLLISION_PAIRS,
                    collision_min_distance(body), out)
    return out


# ----------------------------------------------------------------------------------------------
# one pass: FK + cones + validity (the tracker's per-layer kinematics)
# ----------------------------------------------------------------------------------------------

#: poses per prange item of the fused kernel (scratch is allocated once per chunk; results do not depend on it)
CHUNK = 32
#: below this many poses :func:`pose_cones_validity` runs the serial driver (parallel=None): a parallel
#: launch pays the wake-up of the worker threads, ~0.03 ms on an idle machine (~5 ms under heavy
#: background load), against ~1.3 µs of work per pose.
PARALLEL_MIN_POSES = 256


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
    fk_single(pose, offsets, parent, dof_start, dof_count, dof_axis, R, t, rel)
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


def kinematic_tables(body) -> tuple:
    """The body-side inputs of :func:`_pose_cones_valid` in its argument order, from ``offsets`` to
    ``min_dist`` (C-contiguous; made once per body), for kernels that call it per pose."""
    tab = _tables(body)
    return (tab.offsets, FRAME_PARENT, FRAME_DOF_START, FRAME_DOF_COUNT, DOF_AXIS, SEGMENT_FRAME, tab.seg_vec,
            tab.seg_u, tab.seg_v, DOF_LOWER, DOF_UPPER, COLLISION_PAIRS, tab.min_dist)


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
    if parallel is None:
        parallel = P >= PARALLEL_MIN_POSES
    driver = pose_cones_validity_kernel if parallel else pose_cones_validity_serial
    driver(x, *kinematic_tables(body), c, v)
    return c, v
