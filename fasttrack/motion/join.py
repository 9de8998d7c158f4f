"""Joining mocap clips into one synthetic sequence (a walk then a jog, ...), at the Clip level.

No shipped take holds an activity transition, so a transition test sequence is built from two
held-out takes played one after the other (DESIGN §4; the result is flagged ``synthetic``).

Notation (per clip, frames t; see :mod:`fasttrack.motion.skeleton` for the conventions):
``R_j(t)`` local rotation of joint j, ``r(t)`` root translation (mm, Z up), heading
``ψ(t) = atan2(f_y, f_x)`` with ``f = R_0(t) e_x`` (the root's forward axis; a rest skeleton faces +X).

For the next clip b after the joined clip a (``n_a`` frames, last frame ``a_e``):

* heading: b is turned about Z by ``Δψ = ψ_a(a_e) − ψ_b(0)``: ``R_0 ← Rz(Δψ) R_0`` and its ground
  velocities ``v_b(t) = r_b(t+1) − r_b(t)`` (xy) are turned by the same ``Rz(Δψ)``;
* root ground position: integrated from ``r_a(a_e)``, step ``s_k = (1−u_k) v_a + u_k Rz(Δψ) v_b(k−1)``
  (``v_a`` = a's last step; ``v_b(−1) := v_b(0)``), so the position is continuous and the speed blends;
* blend: for the first ``L = blend`` frames of b (k = 0..L−1), ``u_k = (k+1)/(L+1)``,
  ``q_j(n_a+k) = slerp(q_j^a(a_e), q_j^b(k), u_k)`` for every joint (root after the heading turn), and
  the root height ``z = (1−u_k) z_a(a_e) + u_k z_b(k)``; frames after the blend are b's own (u = 1).

The joined clip has ``n_a + n_b`` frames; ``segments = ((label_a, 0, n_a), (label_b, n_a, n_a + n_b))``.
Clips must share fps and joint names; the first clip's skeleton (offsets) is used for the result
(only local rotations and root motion are taken from the others).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import InputError
from .skeleton import Clip, matrix_to_quat, quat_to_matrix, rot_axis, slerp


def heading(R_root: np.ndarray) -> np.ndarray:
    """Yaw ψ (...) of root rotations (..., 3, 3): the angle of ``R e_x`` projected on the ground plane."""
    R = np.asarray(R_root, dtype=np.float64)
    return np.arctan2(R[..., 1, 0], R[..., 0, 0])


def blend_weights(blend: int) -> np.ndarray:
    """``u_k = (k+1)/(L+1)``, k = 0..L−1, the weight of the next clip over the ``L = blend`` seam frames."""
    return (np.arange(int(blend)) + 1.0) / (int(blend) + 1.0)


def _append(a: Clip, b: Clip, blend: int) -> Clip:
    """Clip ``b`` moved to continue ``a`` and blended over ``blend`` frames (module docstring)."""
    if b.skeleton.names != a.skeleton.names:
        raise InputError(f"{b.source}: cannot join to {a.source}: the skeletons have different joints; "
                         f"join takes of the same skeleton family (e.g. two CMU BVH or two AMC of one ASF)")
    if abs(a.fps - b.fps) > 1e-9:
        raise InputError(f"{b.source}: cannot join at {b.fps:g} fps to {a.source} at {a.fps:g} fps; resample first")
    if a.n_frames < 2 or b.n_frames < 2:
        raise InputError(f"{a.source if a.n_frames < 2 else b.source}: a joined part needs at least 2 frames")
    nb = b.n_frames
    L = min(int(blend), nb)
    dpsi = heading(a.rotations[-1, 0]) - heading(b.rotations[0, 0])
    Rz = rot_axis(2, dpsi)
    rot_b = b.rotations.copy()
    rot_b[:, 0] = Rz @ rot_b[:, 0]
    # ground velocities of b turned by Δψ; v_b(-1) := v_b(0)
    vb = np.diff(b.root_translation[:, :2], axis=0) @ Rz[:2, :2].T
    vb = np.vstack([vb[:1], vb])                           # (nb, 2): the step into frame k
    va = a.root_translation[-1, :2] - a.root_translation[-2, :2]
    u = np.ones(nb)
    u[:L] = blend_weights(L)
    steps = (1.0 - u)[:, None] * va + u[:, None] * vb
    xy = a.root_translation[-1, :2] + np.cumsum(steps, axis=0)
    z = b.root_translation[:, 2].copy()
    z[:L] = (1.0 - u[:L]) * a.root_translation[-1, 2] + u[:L] * z[:L]
    if L:
        qa = matrix_to_quat(a.rotations[-1])               # (J, 4)
        qb = matrix_to_quat(rot_b[:L])                     # (L, J, 4)
        rot_b[:L] = quat_to_matrix(slerp(np.broadcast_to(qa, qb.shape), qb,
                                         np.broadcast_to(u[:L, None], qb.shape[:2])))
    return dataclasses.replace(a, rotations=np.concatenate([a.rotations, rot_b]),
                               root_translation=np.concatenate([a.root_translation, np.column_stack([xy, z])]),
                               source=f"{a.source}+{b.source}")


def join_clips(clips, blend: int, labels) -> tuple[Clip, tuple[tuple[str, int, int], ...]]:
    """Play ``clips`` one after the other, each moved to continue the previous one (module docstring).

    Returns the joined Clip (the first clip's skeleton and fps) and its segments
    ``((label_0, 0, n_0), (label_1, n_0, n_0 + n_1), ...)`` in frames of the joined clip.
    """
    clips = list(clips)
    labels = [str(s) for s in labels]
    if len(clips) < 2:
        raise InputError(f"join: needs at least 2 clips, got {len(clips)}")
    if len(labels) != len(clips):
        raise InputError(f"join: {len(clips)} clips but {len(labels)} labels; give one label per part")
    if int(blend) < 0:
        raise InputError(f"join: blend {blend} must be >= 0 frames")
    out = clips[0]
    segments = [(labels[0], 0, clips[0].n_frames)]
    for clip, label in zip(clips[1:], labels[1:]):
        n0 = out.n_frames
        out = _append(out, clip, blend)
        segments.append((label, n0, out.n_frames))
    return out, tuple(segments)
