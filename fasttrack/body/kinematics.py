"""Forward kinematics for batches of 40-D poses (conventions in :mod:`fasttrack.body.model`).

``R_f = R_parent(f) · Π_k R_axis_k(θ_k)``,  ``t_f = t_parent(f) + R_parent(f) · offset_f``.

* :func:`forward_kinematics` — public: validates, returns frame rotations (P,17,3,3) and origins (P,17,3).
* :func:`fk_kernel` — the ``@njit(parallel)`` worker (one pose per prange item, writes its own slot).
* :func:`fk_reference` — plain NumPy, obviously correct, used by the tests.
* :func:`markers`, :func:`cones` — the 15 virtual markers and the 15 cones in world coordinates.
* :func:`validity` — joint limits and gross interpenetration of the legs and of the arms.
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
def _rot_axis(axis, theta, out):
    """Elementary right-handed rotation about x (0), y (1) or z (2) into ``out`` (3,3)."""
    c = np.cos(theta)
    s = np.sin(theta)
    for i in range(3):
        for j in range(3):
            out[i, j] = 0.0
    if axis == 0:
        out[0, 0] = 1.0
        out[1, 1] = c; out[1, 2] = -s
        out[2, 1] = s; out[2, 2] = c
    elif axis == 1:
        out[1, 1] = 1.0
        out[0, 0] = c; out[0, 2] = s
        out[2, 0] = -s; out[2, 2] = c
    else:
        out[2, 2] = 1.0
        out[0, 0] = c; out[0, 1] = -s
        out[1, 0] = s; out[1, 1] = c


@njit
def _matmul33(a, b, out):
    for i in range(3):
        for j in range(3):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]


@njit
def fk_single(pose, offsets, parent, dof_start, dof_count, dof_axis, R, t):
    """FK of one pose into R (F,3,3) and t (F,3); frames in topological order (parent < f)."""
    n_frames = parent.shape[0]
    rel = np.empty((3, 3))
    el = np.empty((3, 3))
    tmp = np.empty((3, 3))
    for f in range(n_frames):
        # relative rotation: product of the frame's rotational DoF in table order
        for i in range(3):
            for j in range(3):
                rel[i, j] = 1.0 if i == j else 0.0
        trans0 = 0.0
        trans1 = 0.0
        trans2 = 0.0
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
                _rot_axis(ax, pose[k], el)
                _matmul33(rel, el, tmp)
                for i in range(3):
                    for j in range(3):
                        rel[i, j] = tmp[i, j]
        p = parent[f]
        if p < 0:
            for i in range(3):
                for j in range(3):
                    R[f, i, j] = rel[i, j]
            t[f, 0] = offsets[f, 0] + trans0
            t[f, 1] = offsets[f, 1] + trans1
            t[f, 2] = offsets[f, 2] + trans2
        else:
            for i in range(3):
                t[f, i] = t[p, i] + R[p, i, 0] * offsets[f, 0] + R[p, i, 1] * offsets[f, 1] + R[p, i, 2] * offsets[f, 2]
            for i in range(3):
                for j in range(3):
                    R[f, i, j] = R[p, i, 0] * rel[0, j] + R[p, i, 1] * rel[1, j] + R[p, i, 2] * rel[2, j]


@pjit
def fk_kernel(poses, offsets, parent, dof_start, dof_count, dof_axis, R, t):
    """Batch FK: poses (P,40) float64 → R (P,F,3,3), t (P,F,3); one pose per prange item."""
    for n in prange(poses.shape[0]):
        fk_single(poses[n], offsets, parent, dof_start, dof_count, dof_axis, R[n], t[n])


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
def _segment_distance(p0, p1, q0, q1):
    """Shortest distance between 3D segments [p0,p1] and [q0,q1] (clamped closest points), scalar code."""
    d1x = p1[0] - p0[0]; d1y = p1[1] - p0[1]; d1z = p1[2] - p0[2]
    d2x = q1[0] - q0[0]; d2y = q1[1] - q0[1]; d2z = q1[2] - q0[2]
    rx = p0[0] - q0[0]; ry = p0[1] - q0[1]; rz = p0[2] - q0[2]
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    eps = 1e-12
    if a <= eps and e <= eps:
        return np.sqrt(rx * rx + ry * ry + rz * rz)
    if a <= eps:
        s = 0.0
        tt = min(max(f / e, 0.0), 1.0)
    else:
        c = d1x * rx + d1y * ry + d1z * rz
        if e <= eps:
            tt = 0.0
            s = min(max(-c / a, 0.0), 1.0)
        else:
            b = d1x * d2x + d1y * d2y + d1z * d2z
            den = a * e - b * b
            s = min(max((b * f - c * e) / den, 0.0), 1.0) if den > eps else 0.0
            tt = (b * s + f) / e
            if tt < 0.0:
                tt = 0.0
                s = min(max(-c / a, 0.0), 1.0)
            elif tt > 1.0:
                tt = 1.0
                s = min(max((b - c) / a, 0.0), 1.0)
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
                d = _segment_distance(cone_ends[n, a, 0], cone_ends[n, a, 1], cone_ends[n, b, 0], cone_ends[n, b, 1])
                if d < min_dist[q]:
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
