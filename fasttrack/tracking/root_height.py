"""A learned prior's root height relative to the body's standing height (``tracker.root_height: relative``).

The invariant representation (fasttrack.motion.representation) keeps the root height z_t absolute
(mm), so a prior trained on one subject holds the root of a taller or shorter one at the training
subject's height (docs/RESULTS.md §4: +59 mm from subject 35 on subject 07). With ``relative`` the
prior sees the root height relative to the standing pelvis height h(B) of the body B
(:func:`fasttrack.body.model.standing_height`):

    z_rel = z − h(B)

For the training data that is z − h(B_train) with h(B_train) the frame-weighted mean standing
height of the training subjects (:func:`training_standing_height`); since the normaliser z-scores
each dimension, a prior trained on z_rel is the prior trained on z with its mean moved by
h(B_train), so the same stored model serves both: at tracking, the prior is handed

    z_model = z − Δ,   Δ = h(B_tracked) − h(B_train)

and its predictions are moved back by +Δ (:class:`RootHeightShift`, a wrapper of the dynamics).
For one training subject this is exactly the relative representation; for several of different
heights it uses their mean (the exact form would subtract each sequence's own h in training).
``absolute`` (default) is the representation of the paper and of every table.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from ..body.model import ROOT_Z, standing_height

#: the state entries of a dynamics that hold poses (their root height is moved)
POSE_KEYS = ("poses", "past")


def training_standing_height(sequences) -> float:
    """Frame-weighted mean standing pelvis height (mm) of the bodies of ``sequences`` (each ``.body``, ``.poses``)."""
    w = np.array([len(s.poses) for s in sequences], dtype=np.float64)
    h = np.array([standing_height(s.body) for s in sequences], dtype=np.float64)
    if not len(w) or w.sum() <= 0:
        raise ValueError("no training sequences to take the standing height from")
    return float((w * h).sum() / w.sum())


def root_offset(tracked_body, train_height: float) -> float:
    """Δ = h(B_tracked) − h(B_train), mm."""
    return float(standing_height(tracked_body) - float(train_height))


def shift_state(state: Mapping[str, np.ndarray], dz: float) -> dict:
    """A copy of ``state`` with the root height of every pose entry moved by ``dz`` mm."""
    out = dict(state)
    for k in POSE_KEYS:
        if k in state:
            x = np.array(state[k], dtype=np.float64)
            x[..., ROOT_Z] += dz
            out[k] = x
    return out


class RootHeightShift:
    """The dynamics ``dyn`` run in the frame z_model = z − ``dz``: states and poses given to it are
    moved by −dz, what it returns by +dz (so the tracker sees its own body's heights)."""

    def __init__(self, dyn, dz: float):
        self.dyn = dyn
        self.dz = float(dz)
        self.components = getattr(dyn, "components", 1)

    def init(self, poses0, P: int, rng) -> dict:
        x = np.array(poses0, dtype=np.float64)
        x[..., ROOT_Z] -= self.dz
        return shift_state(self.dyn.init(x, P, rng), self.dz)

    def propagate(self, state, rng) -> dict:
        return shift_state(self.dyn.propagate(shift_state(state, -self.dz), rng), self.dz)

    def diffuse(self, state, scale: float, rng) -> dict:
        return shift_state(self.dyn.diffuse(shift_state(state, -self.dz), scale, rng), self.dz)
