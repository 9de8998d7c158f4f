"""Resampling a clip to a target frame rate: slerp for joint rotations, linear for the root translation.

Output frame k sits at time ``τ_k = k / fps`` after the first input frame, for
``k = 0 … ⌊(F−1)·fps/fps_in + ε⌋`` (the last output frame is never past the last input frame).
With ``u = τ_k · fps_in = i + s`` (``0 ≤ s < 1``)::

    q_k = slerp(q_i, q_{i+1}, s),      t_k = (1 − s) t_i + s t_{i+1}

so a rate that divides the input rate (120 → 60, 120 → 30) returns exactly every n-th frame.
Per-frame joint offsets (a translating non-root joint, ``Clip.joint_offsets``) are lerped like ``t``.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import InputError
from .skeleton import Clip, matrix_to_quat, quat_to_matrix, slerp

#: frame-time positions within this fraction of a frame of an input frame snap onto it
SNAP = 1e-6


def sample_positions(n_frames: int, fps_in: float, fps_out: float) -> tuple[np.ndarray, np.ndarray]:
    """Input frame index i (K,) and fraction s (K,) of each output frame (see the module docstring)."""
    ratio = fps_in / fps_out
    K = int(np.floor((n_frames - 1) / ratio + SNAP)) + 1 if n_frames > 0 else 0
    u = np.arange(K) * ratio
    i = np.floor(u + SNAP).astype(np.int64)
    s = u - i
    s[np.abs(s) < SNAP] = 0.0
    i = np.minimum(i, max(n_frames - 1, 0))
    s[i >= n_frames - 1] = 0.0
    return i, np.clip(s, 0.0, 1.0)


def resample(clip: Clip, fps: float) -> Clip:
    """``clip`` at ``fps`` frames per second (slerp rotations, lerp root translation)."""
    fps = float(fps)
    if not (fps > 0 and np.isfinite(fps)):
        raise InputError(f"{clip.source}: target frame rate must be positive, got {fps}")
    if abs(fps - clip.fps) < 1e-9 * clip.fps:
        return clip
    i, s = sample_positions(clip.n_frames, clip.fps, fps)
    j = np.minimum(i + 1, clip.n_frames - 1)
    exact = s == 0.0
    q = matrix_to_quat(clip.rotations)                     # (F, J, 4)
    qk = slerp(q[i], q[j], np.broadcast_to(s[:, None], (s.size, q.shape[1])))
    R = quat_to_matrix(qk)
    R[exact] = clip.rotations[i[exact]]                     # keep input frames bit-exact
    t = (1.0 - s)[:, None] * clip.root_translation[i] + s[:, None] * clip.root_translation[j]
    t[exact] = clip.root_translation[i[exact]]
    jo = clip.joint_offsets
    if jo is not None:
        jo = (1.0 - s)[:, None, None] * jo[i] + s[:, None, None] * jo[j]
    return dataclasses.replace(clip, fps=fps, rotations=R, root_translation=t, joint_offsets=jo)
