"""The HumanEva 15-marker pose error (Sigal, Balan & Black, IJCV 2010; paper §6 "Evaluation").

Notation: estimated markers m̂_{t,j} and ground truth m_{t,j} (mm, j over the 15
MARKERS of fasttrack.body.model), R runs of a method, T frames.

    e_{t,j} = ‖m̂_{t,j} − m_{t,j}‖₂                     marker error (mm)
    e_t     = (1/15) Σ_j e_{t,j}                        frame error
    E       = (1/T) Σ_t e_t                             sequence error (or over a segment's frames)
    E_r, r = 1..R  →  mean ± std over runs              the figure a table reports

``std`` over runs is the sample standard deviation (ddof = 1; 0 for a single
run). Ground-truth frames with missing markers (NaN, as in HumanEva's mocap
drop-outs) are left out of every mean; a frame with no valid marker has e_t = NaN.

A run is *lost* at the first frame t₀ that starts ``k`` consecutive frames with
e_t > threshold (:func:`lost_frame`), the usual reading of "fails after n
frames" in Balan et al. 2005.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..body.model import N_MARKERS
from ..errors import InputError


def _markers(a, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim < 2 or a.shape[-1] != 3 or a.shape[-2] != N_MARKERS:
        raise InputError(f"{name}: expected markers of shape (..., {N_MARKERS}, 3), got {a.shape} "
                         f"(use fasttrack.body.kinematics.pose_markers)")
    return a


def marker_errors(estimate, truth) -> np.ndarray:
    """e_{…,t,j} = ‖m̂ − m‖₂, shape (..., T, 15) for estimate (..., T, 15, 3) and truth (T, 15, 3)."""
    est = _markers(estimate, "estimate")
    gt = _markers(truth, "truth")
    if gt.ndim > est.ndim or est.shape[est.ndim - gt.ndim:] != gt.shape:
        raise InputError(f"estimate {est.shape} and truth {gt.shape} markers do not line up frame by frame; "
                         f"crop both to the tracked frames")
    return np.sqrt(((est - gt) ** 2).sum(axis=-1))


def _nanmean(a, axis):
    a = np.asarray(a, dtype=np.float64)
    n = np.sum(~np.isnan(a), axis=axis)
    s = np.nansum(a, axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, s / np.maximum(n, 1), np.nan)


def frame_errors(estimate, truth) -> np.ndarray:
    """e_t = mean over the 15 markers, shape (..., T) (NaN markers of the truth left out)."""
    return _nanmean(marker_errors(estimate, truth), axis=-1)


def sequence_error(frame_err, start: int = 0, stop: int | None = None) -> np.ndarray | float:
    """E = mean of e_t over frames [start, stop) (NaN frames left out); (...,) for (..., T) input."""
    e = np.asarray(frame_err, dtype=np.float64)
    out = _nanmean(e[..., start:stop], axis=-1)
    return float(out) if np.ndim(out) == 0 else out


def per_marker_error(marker_err) -> np.ndarray:
    """Mean over frames of e_{t,j}: (..., 15) for (..., T, 15)."""
    return _nanmean(np.asarray(marker_err, dtype=np.float64), axis=-2)


def mean_std(values) -> tuple[float, float]:
    """(mean, sample std with ddof = 1; 0 for one value) of the finite entries of ``values``."""
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0


def lost_frame(frame_err, threshold: float, k: int) -> int | None:
    """First t₀ with e_t > threshold for all t in [t₀, t₀ + k); None if the run never gets lost.

    NaN frames break a streak. A streak cut short by the end of the sequence does not count.
    """
    e = np.asarray(frame_err, dtype=np.float64).reshape(-1)
    k = int(k)
    if k < 1:
        raise ValueError("lost_frame: k must be >= 1")
    run = 0
    with np.errstate(invalid="ignore"):
        above = e > threshold
    for t, a in enumerate(above):
        run = run + 1 if a else 0
        if run == k:
            return t - k + 1
    return None


@dataclass(frozen=True)
class MethodErrors:
    """Marker errors of one method over R runs: ``marker`` (R, T, 15) mm."""
    method: str
    marker: np.ndarray

    def __post_init__(self):
        m = np.asarray(self.marker, dtype=np.float64)
        if m.ndim == 2:
            m = m[None]
        if m.ndim != 3 or m.shape[-1] != N_MARKERS:
            raise ValueError(f"MethodErrors({self.method!r}): marker errors must be (R, T, {N_MARKERS}), "
                             f"got {np.shape(self.marker)}")
        object.__setattr__(self, "marker", m)

    @classmethod
    def from_markers(cls, method: str, estimates, truth) -> "MethodErrors":
        """From estimated markers (R, T, 15, 3) (or one run (T, 15, 3)) and the truth (T, 15, 3)."""
        est = _markers(estimates, f"{method} estimates")
        if est.ndim == 3:
            est = est[None]
        return cls(method, marker_errors(est, truth))

    @property
    def runs(self) -> int:
        return self.marker.shape[0]

    @property
    def frames(self) -> int:
        return self.marker.shape[1]

    @property
    def frame(self) -> np.ndarray:
        """e_t per run, (R, T)."""
        return _nanmean(self.marker, axis=-1)

    def sequence(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """E per run over frames [start, stop), (R,)."""
        return np.atleast_1d(sequence_error(self.frame, start, stop))

    def summary(self, start: int = 0, stop: int | None = None) -> tuple[float, float]:
        """(mean, std) over runs of the sequence error."""
        return mean_std(self.sequence(start, stop))

    def per_marker(self) -> np.ndarray:
        """Mean over frames and runs of each marker's error, (15,)."""
        return _nanmean(per_marker_error(self.marker), axis=0)

    def lost(self, threshold: float, k: int) -> list[int | None]:
        """:func:`lost_frame` of every run."""
        return [lost_frame(e, threshold, k) for e in self.frame]

