"""Lost and found without ground truth: per-frame signals of a track, the rule that calls it lost, re-starts.

Notation: x̄_t the estimate of frame t, S = S(x̄_t) its silhouette and F the observed foreground in
camera c, P particles. Signals of frame t (:class:`LostMonitor`, from one likelihood call on x̄_t):

* coverage  κ_t = mean over cameras with foreground of |F ∧ S| / |F| = 1 − (2 E_bi − E_sil)
  (the share of the person the estimated body covers);
* overlap   o_t = mean over those cameras of |S ∧ F| / |S| = 1 − E_sil (the share of the body on the person);
* the log-likelihood of x̄_t under the tracker's likelihood settings, and whether every weight was zero;
* facing    φ_t = (cos ψ_t, sin ψ_t) · v_t / |v_t|, ψ_t the estimate's heading (``root_yaw``) and v_t
  the travel of the foreground over the ``search.frames`` frames up to t (:class:`TravelWindow`,
  the least-squares slope of the search's triangulated foreground point), where that travel is
  decisive (|v_t|·(F−1) ≥ ``search.travel`` mm) and at least ``lost.facing_speed`` (0.5 m/s: walking
  pace); NaN otherwise (standing, in place, stepping about, too few frames);
* the coverage's fade κ̄_t / max_{s≤t} κ̄_s, κ̄_t the mean of the last ``lost.coverage_window`` (10)
  finite κ of the track since its (re)start (NaN until there are that many).

Rule (``tracker.lost``): frame t is *off* when κ_t < ``coverage`` or o_t < ``overlap`` or every
weight was zero, or φ_t < 0: the estimate faces against where the person goes (a front/back flip,
which the silhouettes hardly show: a Baseline started facing backwards stayed on the person at
≈ 270–300 mm with κ, o ≈ 0.8; docs/RESULTS.md §6). That is the search's assumption, a walking
person faces where they go; ``search.travel: 0`` (the travel never decides) turns it off for both.
A frame is also off when κ̄_t < ``coverage_ratio`` · max_{s≤t} κ̄_s (0.8: the estimate covers a fifth
less of the person than it did at its best on this track): a slow drift that the floor misses. The
Baselines on subject 02's jog lag the runner and slide off at 470–667 mm with κ falling from ≈ 0.77
to ≈ 0.55–0.6 at 200 mm and under 0.3 for one frame only, so rule 3 never called them lost without
truth; by the fade the rule fires on them at frames 26–31 (at 166–222 mm; the truth's error first
passes 200 mm at frames 17–44), while on none of the good tracks of the §6 runs (truth-started and
no-truth CRBMs, the Baselines on the walks and the boxing, the wrong starts once recovered) is κ̄
under 0.834 of its best for 5 frames in a row (the lowest: the boxing CRBM's arms) — measured on
the stored signals of those runs. ``coverage_ratio: 0`` turns the fade off.
The track is *lost* from the first of ``frames`` consecutive off frames, until the
first frame that is not off. ESS alone says little here: a flat likelihood far from the body keeps
ESS near P (issue 19: mean ESS 745 of 1000 for a CRBM 4 m off). With ``reinit`` the runner
re-starts the filter at the frame t the rule fires, from frame t and the ``search.frames`` frames
before it (none after t is read), at most ``max_reinit`` times a job: the one-frame search on frame
t (its front/back by the travel of the foreground over those frames; fasttrack.tracking.initial),
then :func:`restart_rows`, the search's step 6 run backwards in time, gives the rows of frames t−1
and t. :func:`run_with_recovery` is :func:`fasttrack.tracking.filters.run_filter` with that re-start
(the same numbers until the first one).

Why step 6 (docs/RESULTS.md §6, "Deliberately wrong starts"): re-started from the one-frame
search's pose alone (a refined rest pose, legs together, both rows that pose with the root one
travel step apart), the CRBM left the person at once — subject 02 re-started at frame 6, 78 mm
there, 156–167 mm on the next frames — while from rows carrying a walking pose it went on at
≈ 40 mm; the Baseline has no such jump (it adds noise to whatever pose it is given).
"""
from __future__ import annotations

import collections
import dataclasses
from typing import Callable, Iterable

import numpy as np

from ..body.model import ROOT_YAW
from ..errors import InputError
from .filters import FilterTrack
from .initial import decisive_travel, foreground_point, refine_over_frames, smooth_start

#: version of the rule and the re-start above, recorded in every job file (``lost_rule``) and stamped
#: into jobs that re-start (their estimates follow it): 1 coverage / overlap / zero weights, one-frame
#: re-start rows; 2 adds the facing signal and the step-6 re-start rows; 3 the facing signal only at
#: walking speed (``lost.facing_speed``: at rule 2 a boxer stepping back was called lost in every
#: track, truth-started ones included; docs/RESULTS.md §6); 4 adds the coverage's fade (κ̄ over
#: ``lost.coverage_window`` frames below ``lost.coverage_ratio`` × its best on the track: at rule 3
#: the jog Baselines drifting off to 470–667 mm were never called lost without truth)
LOST_RULE = 4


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
        self.facing = np.full(T, np.nan)
        self.coverage_mean = np.full(T, np.nan)   # κ̄_t
        self.off = np.zeros(T, dtype=bool)
        self.lost = np.zeros(T, dtype=bool)
        self.run = 0                           # consecutive off frames
        self.recent = collections.deque(maxlen=int(settings.coverage_window))   # the last finite κ
        self.best = -np.inf                    # max κ̄ since the (re)start

    def signals(self, estimate, obs) -> tuple[float, float, float]:
        """(coverage, overlap, log-likelihood) of one pose (40,) on obs; NaN where the pose is invalid
        or no camera has foreground. Nothing is recorded."""
        _, valid, e = self.score(np.asarray(estimate, dtype=np.float64)[None], obs)
        seen = np.asarray(obs.fg).reshape(len(obs.cameras), -1).any(axis=1)
        if not (valid[0] and seen.any()):
            return np.nan, np.nan, np.nan
        es, eb = e[0, seen, 0], e[0, seen, 1]
        return (float(np.mean(1.0 - (2.0 * eb - es))), float(np.mean(1.0 - es)),
                float(-self.inv_s2 * np.sum(e[0] @ self.w)))

    def on_person(self, estimate, obs) -> bool:
        """True when a pose is not off by the rule's coverage and overlap (nothing recorded)."""
        cov, ov, _ = self.signals(estimate, obs)
        return bool(cov >= self.settings.coverage and ov >= self.settings.overlap)

    def update(self, i: int, estimate, obs, degenerate: bool, travel=None) -> bool:
        """Record frame i; True when the rule fires at i (the ``frames``-th consecutive off frame).

        ``travel`` (2,) mm per frame: the decisive travel of the foreground up to frame i, or None."""
        self.coverage[i], self.overlap[i], self.loglik[i] = self.signals(estimate, obs)
        if travel is not None and np.linalg.norm(travel) > 0:
            psi = float(np.asarray(estimate, dtype=np.float64)[ROOT_YAW])
            self.facing[i] = float(np.dot([np.cos(psi), np.sin(psi)], travel) / np.linalg.norm(travel))
        s = self.settings
        if np.isfinite(self.coverage[i]):
            self.recent.append(self.coverage[i])
        if len(self.recent) == self.recent.maxlen:
            self.coverage_mean[i] = float(np.mean(self.recent))
            self.best = max(self.best, self.coverage_mean[i])
        faded = bool(self.coverage_mean[i] < s.coverage_ratio * self.best)
        self.off[i] = (bool(degenerate) or not (self.coverage[i] >= s.coverage and self.overlap[i] >= s.overlap)
                       or bool(self.facing[i] < 0.0) or faded)
        self.run = self.run + 1 if self.off[i] else 0
        if self.run >= s.frames:
            self.lost[i - self.run + 1:i + 1] = True
        return self.run == s.frames

    def reset(self):
        """After a re-start: count off frames afresh; the coverage's window and best start again."""
        self.run = 0
        self.recent.clear()
        self.best = -np.inf


class TravelWindow:
    """The decisive travel v_t of the foreground over the ``frames`` frames up to t (facing, module docstring).

    v_t is :func:`fasttrack.tracking.initial.travel_velocity` over max(0, t − frames + 1) .. t, the
    foreground points kept per frame; ``z_plane`` the rest pelvis height (the one-camera fallback);
    ``min_speed`` (mm per frame) the least |v_t| that counts.
    """

    def __init__(self, observations, frames: int, z_plane: float, min_travel: float, min_speed: float = 0.0):
        self.observations = observations
        self.frames = int(frames)
        self.z = float(z_plane)
        self.min_travel = float(min_travel)
        self.min_speed = float(min_speed)          # mm per frame
        self.points: dict[int, np.ndarray | None] = {}

    def point(self, t: int):
        if t not in self.points:
            obs = self.observations[t]
            p = None
            if obs.fg.any():
                try:
                    p = foreground_point(obs, self.z, f"frame {t}")[:2]
                except InputError:
                    p = None
            self.points[t] = p
        return self.points[t]

    def velocity(self, t: int):
        """v_t (2,) mm per frame where decisive, else None."""
        window = range(max(0, int(t) - self.frames + 1), int(t) + 1)
        ts = [u for u in window if self.point(u) is not None]
        if len(ts) < 2:
            return None
        tt = np.asarray(ts, dtype=np.float64) - np.mean(ts)
        P = np.array([self.point(u) for u in ts])
        v = (tt @ (P - P.mean(axis=0))) / float(tt @ tt)
        if not decisive_travel(v, len(window), self.min_travel) or float(np.linalg.norm(v)) < self.min_speed:
            return None
        return v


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


def restart_rows(pose, observations, bind, t: int, frames: int, diffusion_std, layers: int, particles: int,
                 rng, survival: float = 0.5, shrink: float = 0.5, velocity=None,
                 accept: Callable | None = None) -> np.ndarray:
    """Re-start rows (2, 40) for video frames t−1, t from ``pose`` (40,), the one-frame search's on frame t.

    The window is frames t, t−1, …, max(0, t − ``frames`` + 1), time reversed: an annealed Baseline
    filter (:func:`fasttrack.tracking.initial.refine_over_frames`, ``diffusion_std`` the tracker's σ)
    starts at ``pose`` on frame t, runs back to the window's first frame and forward again to t; its
    estimates of frames t and t−1 are the rows (oldest first), the root's (x, y) and yaw replaced by a
    straight line over the window (:func:`fasttrack.tracking.initial.smooth_start`; the (x, y) slope
    ``velocity`` (2,) mm per frame when given, the foreground's travel). A window of one frame gives
    ``pose`` twice, the first row one ``velocity`` step behind; so do rows whose frame-t row
    ``accept(row) -> bool`` refuses (the runner's: the row is on the person by the lost rule's
    coverage and overlap, :meth:`LostMonitor.on_person`). ``bind(obs) -> loglik``.
    """
    x0 = np.asarray(pose, dtype=np.float64)
    window = list(range(int(t), max(0, int(t) - int(frames) + 1) - 1, -1))
    v = None if velocity is None else np.asarray(velocity, dtype=np.float64)
    one = np.repeat(x0[None], 2, axis=0)
    if v is not None:
        one[0, :2] -= v
    if len(window) < 2:
        return one
    est = refine_over_frames(x0, observations, bind, window, diffusion_std, layers, particles, rng,
                             survival, shrink)
    rows = np.ascontiguousarray(smooth_start(est, velocity=None if v is None else -v)[::-1])
    if accept is not None and not accept(rows[-1]):
        return one
    return rows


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
