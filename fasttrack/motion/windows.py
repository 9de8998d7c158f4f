"""Training windows of the motion models from pose sequences (DESIGN §5, paper §6 "Learning").

A training case is a window of N+1 consecutive frames of one sequence (paper §6): the target
``x_t`` and its history ``h_t = [x_{t−1}, x_{t−2}, …, x_{t−N}]`` laid out as
``H[:, k·D:(k+1)·D] = x_{t−1−k}`` (k = 0 the most recent frame), over the z-scored invariant
frames ``x_t = (v_t − μ)/σ`` (:mod:`fasttrack.motion.representation`). Windows never cross a
sequence boundary, so a sequence of L invariant frames gives max(L − N, 0) windows; each takes
the activity label of its target frame (pose frame ``t + INVARIANT_OFFSET``).

* :func:`windows`, :func:`window_labels`, :func:`build_training_set`, :func:`training_set`
  (the sequences come from :mod:`fasttrack.motion.datasets`).
"""
from __future__ import annotations

import numpy as np

from ..body.model import N_DOF
from ..errors import InputError
from .datasets import INVARIANT_OFFSET, Sequence, train_sequences
from .representation import Normalizer, to_invariant


def windows(seqs_z, order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """All order-N windows of a list of (L_i, D) arrays.

    Returns X (n,D) = x_t, H (n,N·D) with ``H[:, k·D:(k+1)·D] = x_{t−1−k}``, and for each window
    the sequence index and t (row of that sequence). Rows t = N..L_i−1 of each sequence; none
    crosses a boundary; a sequence with L_i ≤ N gives none.
    """
    order = int(order)
    if order < 1:
        raise ValueError(f"windows: order must be >= 1, got {order}")
    arrs = [np.asarray(z, dtype=np.float64) for z in seqs_z]
    if any(a.ndim != 2 for a in arrs):
        raise ValueError("windows: every sequence must be a 2-D (L, D) array")
    D = arrs[0].shape[1] if arrs else N_DOF
    if any(a.shape[1] != D for a in arrs):
        raise ValueError(f"windows: all sequences must have the same width, got {[a.shape[1] for a in arrs]}")
    X, H, si, ti = [], [], [], []
    lags = 1 + np.arange(order)
    for s, z in enumerate(arrs):
        t = np.arange(order, z.shape[0])
        if t.size == 0:
            continue
        X.append(z[t])
        H.append(z[t[:, None] - lags[None, :]].reshape(t.size, order * D))
        si.append(np.full(t.size, s, dtype=np.int64))
        ti.append(t.astype(np.int64))
    if not X:
        return (np.zeros((0, D)), np.zeros((0, order * D)), np.zeros(0, np.int64), np.zeros(0, np.int64))
    return (np.ascontiguousarray(np.concatenate(X)), np.ascontiguousarray(np.concatenate(H)),
            np.concatenate(si), np.concatenate(ti))


def window_labels(seqs: list[Sequence], seq_index, t_index, label_names=None,
                  offset: int = INVARIANT_OFFSET) -> tuple[np.ndarray, tuple[str, ...]]:
    """Integer label (n,) of each window's target frame and the label names.

    The target of window (s, t) is pose frame ``t + offset`` of ``seqs[s]`` (offset 1 when the
    windows were made from :func:`to_invariant` rows). ``label_names`` default: labels in order
    of first appearance over the windows; a label missing from a given ``label_names`` is an error.
    """
    frame_labels = [s.frame_labels for s in seqs]
    names = [frame_labels[s][t + offset] for s, t in zip(np.asarray(seq_index), np.asarray(t_index))]
    if label_names is None:
        label_names = tuple(dict.fromkeys(names))
    label_names = tuple(label_names)
    lookup = {n: i for i, n in enumerate(label_names)}
    missing = sorted(set(names) - set(lookup))
    if missing:
        raise InputError(f"activity labels {missing} are not among the model's labels {list(label_names)}")
    return np.array([lookup[n] for n in names], dtype=np.int64), label_names


def build_training_set(seqs: list[Sequence], order: int, floor=None, where: str = "data.train"):
    """(X, H, labels, label_names, normalizer) from sequences: invariant → fit z-scoring on all frames → windows."""
    if not seqs:
        raise InputError(f"{where}: no training sequences; list at least one take under {where}")
    inv = [to_invariant(s.poses) for s in seqs]
    if sum(len(v) for v in inv) == 0:
        raise InputError(f"{where}: every training sequence has a single frame; velocities need at least 2")
    norm = Normalizer.fit([v for v in inv if len(v)], floor=floor)
    X, H, si, ti = windows([norm.encode(v) for v in inv], order)
    if X.shape[0] == 0:
        raise InputError(f"{where}: no training window of order {order}: every sequence has at most {order + 1} "
                         f"frames; use longer takes (at least {order + 2} frames) or a lower model.order")
    labels, names = window_labels(seqs, si, ti)
    return X, H, labels, names, norm


def training_set(cfg_data, order: int, cache_dir=None):
    """What ``fasttrack train`` needs: load ``data.train``, then :func:`build_training_set`."""
    return build_training_set(train_sequences(cfg_data, cache_dir), order)
