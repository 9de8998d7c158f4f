"""Lost and found without ground truth: per-frame signals of a track, the rule that calls it lost, re-starts.

Notation: x̄_t the estimate of frame t, S = S(x̄_t) its silhouette and F the observed foreground in
camera c, P particles. Signals of frame t (:class:`LostMonitor`, from one likelihood call on x̄_t):

* coverage  κ_t = mean over cameras with foreground of |F ∧ S| / |F| = 1 − (2 E_bi − E_sil)
  (the share of the person the estimated body covers);
* overlap   o_t = mean over those cameras of |S ∧ F| / |S| = 1 − E_sil (the share of the body on the person);
* the log-likelihood of x̄_t under the tracker's likelihood settings, and whether every weight was zero.

Rule (``tracker.lost``): frame t is *off* when κ_t < ``coverage`` or o_t < ``overlap`` or every
weight was zero; the track is *lost* from the first of ``frames`` consecutive off frames, until the
first frame that is not off. ESS alone says little here: a flat likelihood far from the body keeps
ESS near P (issue 19: mean ESS 745 of 1000 for a CRBM 4 m off). With ``reinit`` the runner
re-starts the filter at the frame the rule fires by the one-frame search (its travel over the
``search.frames`` frames before; fasttrack.tracking.initial), at most ``max_reinit`` times a job;
:func:`run_with_recovery` is :func:`fasttrack.tracking.filters.run_filter` with that re-start (the
same numbers until the first one).
"""
from __future__ import annotations

import dataclasses
from typing import Callable, Iterable

import numpy as np

from .filters import FilterTrack


class LostMonitor:
    """Per-frame signals and the lost rule (module docstring) of one track of T frames.

    ``score(pose (1, 40), obs) -> (logp (1,), valid (1,), energies (1, C, 3))`` is
    :func:`fasttrack.tracking.scoring.pose_likelihood` bound to the body and to likelihood settings
    computing every term; ``weights`` (w_sil, w_bi, w_edge) and ``sigma`` are the tracker's.
    """

    def __init__(self, T: int, score, settings, weights, sigma: float):
        self.score = score
        self.settings = settings
        self.w = np.asarray(weights, dtype=np.float64)
        self.inv_s2 = 1.0 / float(sigma) ** 2
        self.coverage = np.full(T, np.nan)
        self.overlap = np.full(T, np.nan)
        self.loglik = np.full(T, np.nan)
        self.off = np.zeros(T, dtype=bool)
        self.lost = np.zeros(T, dtype=bool)
        self.run = 0                           # consecutive off frames

    def update(self, i: int, estimate, obs, degenerate: bool) -> bool:
        """Record frame i; True when the rule fires at i (the ``frames``-th consecutive off frame)."""
        _, valid, e = self.score(np.asarray(estimate, dtype=np.float64)[None], obs)
        seen = np.asarray(obs.fg).reshape(len(obs.cameras), -1).any(axis=1)
        if valid[0] and seen.any():
            es, eb = e[0, seen, 0], e[0, seen, 1]
            self.overlap[i] = float(np.mean(1.0 - es))
            self.coverage[i] = float(np.mean(1.0 - (2.0 * eb - es)))
            self.loglik[i] = float(-self.inv_s2 * np.sum(e[0] @ self.w))
        s = self.settings
        self.off[i] = bool(degenerate) or not (self.coverage[i] >= s.coverage and self.overlap[i] >= s.overlap)
        self.run = self.run + 1 if self.off[i] else 0
        if self.run >= s.frames:
            self.lost[i - self.run + 1:i + 1] = True
        return self.run == s.frames

    def reset(self):
        """After a re-start: count off frames afresh."""
        self.run = 0


def frame_ranges(flags, offset: int = 0) -> list[tuple[int, int]]:
    """[(first, last)] video frames (offset + index) of the runs of True in ``flags``."""
    f = np.asarray(flags, dtype=bool)
    out, i = [], 0
    while i < len(f):
        if f[i]:
            j = i
            while j + 1 < len(f) and f[j + 1]:
                j += 1
            out.append((offset + i, offset + j))
            i = j + 1
        else:
            i += 1
    return out


def ranges_text(ranges) -> str:
    """"12-30, 55-99" (a single frame as "12")."""
    return ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in ranges)


def run_with_recovery(filt, poses0, P: int, logliks: Iterable, rng, on_frame: Callable,
                      relocate: Callable) -> tuple[FilterTrack, np.ndarray]:
    """(track, restarted (T,) bool): :func:`run_filter`, re-starting where ``relocate(t, summary)`` gives poses.

    ``on_frame(t, summary) -> bool`` records frame t and says whether the track is lost there;
    then ``relocate(t, summary)`` returns initial poses (n0, 40) whose last row is frame t (or None):
    the filter restarts from them (``filt.start``) and frame t's estimate becomes that row.
    """
    particles = filt.start(poses0, P, rng)
    est, ess, lm, rs, dg, bt, again = [], [], [], [], [], [], []
    for t, loglik in enumerate(logliks):
        particles, s = filt.step(particles, loglik, rng)
        e = s.estimate
        restarted = False
        if on_frame(t, s):
            x = relocate(t, s)
            if x is not None:
                x = np.atleast_2d(np.asarray(x, dtype=np.float64))
                particles = filt.start(x, P, rng)
                e, restarted = np.array(x[-1]), True
        est.append(e)
        ess.append(s.ess)
        lm.append(s.log_mean)
        rs.append(s.resampled)
        dg.append(s.degenerate)
        bt.append(s.betas)
        again.append(restarted)
    D = particles.poses.shape[1]
    L = len(bt[0]) if bt else 0
    track = FilterTrack(np.array(est, dtype=np.float64).reshape(-1, D), np.array(ess, dtype=np.float64),
                        np.array(lm, dtype=np.float64), np.array(rs, dtype=bool), np.array(dg, dtype=bool),
                        np.array(bt, dtype=np.float64).reshape(len(bt), L), particles)
    return track, np.array(again, dtype=bool)


def monitor_settings(likelihood):
    """The likelihood settings of :class:`LostMonitor`'s call: every term computed (weights 1, edge as given)."""
    return dataclasses.replace(likelihood, silhouette=1.0, bidirectional=1.0, edge=max(likelihood.edge, 1e-9))
