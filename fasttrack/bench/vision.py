"""Benchmark of the vision core: the likelihood of a particle cloud against one frame.

Scene: the body of :func:`~fasttrack.body.body_from_lengths` in a bent-arm, bent-knee pose, seen by
4 (or 1) 640×480 ``look_at`` cameras around a 3 × 4 m volume; synthetic observations
(:func:`~fasttrack.vision.naive.make_synthetic_observation`) at half (320×240) and quarter
(160×120) resolution. Particles: P = 1000 (``--quick``: 200) poses around the true one
(root σ 40 mm, joints σ 0.1 rad), i.e. a tracker's particle cloud.

Figures (medians over ``args.repeats`` repeats after a compiling warm-up, min in brackets, and the
min CPU time on one thread, which other processes on the machine disturb much less; the likelihood
rows are timed in interleaved rounds, one call of each row in turn):

* FK + cones of P poses (:func:`~fasttrack.body.kinematics.pose_cones`), for context;
* :func:`~fasttrack.vision.likelihood.log_likelihood` with the default settings (bidirectional
  silhouette + chamfer edge, M = 8 samples per end ellipse) per frame, for 4 and 1 cameras;
* the cv2 reference in the same run (:func:`~fasttrack.vision.naive.likelihood_reference` with
  cv2.convexHull outlines and cv2.fillConvexPoly full-frame masks), timed on ``REF_PARTICLES``
  particles and scaled linearly to P (it is linear in P); ratio = reference / kernel;
* x = 1-thread CPU / kernel median: the speed-up the row got from the threads (below the probes'
  figures when other work shared a core during its rounds);
* the same rows with the small-cone size rule (``small_cone_px`` = SMALL_CONE_PX, labelled
  "small-cone M=4 below 3 px"), and how much the rule changes the likelihood: max |Δ log p| over
  the cloud relative to its spread (max − min of log p), max |ΔE|, and the location of the
  maximum of sweeps of single DoFs through the true pose (SWEEPS), with and without the rule.
"""
from __future__ import annotations

import os
import time
from dataclasses import replace

import numba
import numpy as np

from . import timings
from .._jit import set_threads
from ..body import DOF_INDEX, body_from_lengths, pose_cones, rest_pose
from ..vision.camera import look_at
from ..vision.likelihood import log_likelihood
from ..vision.naive import likelihood_reference, make_synthetic_observation
from ..vision.settings import LikelihoodSettings

#: particles on which the (slow) cv2 reference is timed; its time is scaled to P
REF_PARTICLES = 50
#: the fast rows: the small-cone size rule (cones under SMALL_CONE_PX pixels of radius get
#: SMALL_CONE_SAMPLES points per end ellipse), off by default
SMALL_CONE_PX = 3.0
SMALL_CONE_SAMPLES = 4
#: width of the label column
LABEL = 58
#: DoFs (and step) of the sweeps that locate the likelihood maximum with and without the size rule
SWEEPS = (("root_x", 8.0), ("root_z", 8.0), ("root_yaw", 0.02), ("l_shoulder_x", 0.04), ("r_knee_y", 0.05),
          ("l_hip_y", 0.04))


def _times(fn, repeats: int) -> tuple[float, float]:
    """(median, min) wall seconds of ``fn()`` over ``repeats`` calls after one warm-up call."""
    ts = timings(fn, repeats)
    return float(np.median(ts)), float(np.min(ts))


def _interleaved(fns, repeats: int) -> tuple[list, list]:
    """Per function: (median, min) wall seconds and the min CPU seconds on one Numba thread, timed in
    ``repeats`` rounds that call every function once in turn (after a warm-up call each), so that a
    slow spell of the machine falls on every row alike rather than on whichever row it overlaps."""
    for f in fns:
        f()
    wall = [[] for _ in fns]
    for _ in range(repeats):
        for i, f in enumerate(fns):
            t0 = time.perf_counter()
            f()
            wall[i].append(time.perf_counter() - t0)
    cpu = [np.inf] * len(fns)
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        for _ in range(repeats):
            for i, f in enumerate(fns):
                t0 = time.thread_time()
                f()
                cpu[i] = min(cpu[i], time.thread_time() - t0)
    finally:
        numba.set_num_threads(before)
    return [(float(np.median(w)), float(np.min(w))) for w in wall], cpu


def scene():
    """(body, true pose (40,), four 640×480 cameras around a 3 × 4 m volume)."""
    body = body_from_lengths()
    pose = rest_pose()
    for k, v in (("l_shoulder_x", 0.5), ("r_shoulder_x", -0.4), ("l_knee_y", 0.6), ("l_hip_y", -0.3)):
        pose[DOF_INDEX[k]] = v
    cams = tuple(look_at(f"C{i + 1}", (x, y, 2000.0), (0.0, 0.0, 900.0))
                 for i, (x, y) in enumerate([(3500, 2800), (-3500, 2800), (-3500, -2800), (3500, -2800)]))
    return body, pose, cams


def particle_cloud(rng: np.random.Generator, pose: np.ndarray, P: int) -> np.ndarray:
    """P poses around ``pose``: root position σ 40 mm, every angle σ 0.1 rad."""
    x = np.tile(pose, (P, 1))
    x[:, :3] += rng.normal(0, 40.0, (P, 3))
    x[:, 3:] += rng.normal(0, 0.1, (P, x.shape[1] - 3))
    return x


def _label(C: int, W: int, H: int, s: LikelihoodSettings) -> str:
    terms = "+".join(n for n, w in (("sil", s.silhouette), ("bi", s.bidirectional), ("edge", s.edge)) if w > 0)
    label = f"{C} cam {W}x{H} {terms} M={s.ellipse_samples}"
    if s.small_cone_px > 0:
        label += f", small-cone M={s.small_cone_samples} below {s.small_cone_px:g} px"
    return label


def _rule_effect(body, pose, cams, cones, st: LikelihoodSettings, fast: LikelihoodSettings, scale: float) -> None:
    """Print how much the small-cone rule changes log p on the cloud and where sweeps peak."""
    from ..body import DOF_INDEX
    from ..vision.likelihood import likelihood_energies
    from ..vision.outline import cone_outlines
    obs = make_synthetic_observation(pose, body, cams, scale)
    H, W = obs.fg.shape[1:]
    l0, E0 = likelihood_energies(cones, body.radii, None, obs, st)
    l1, E1 = likelihood_energies(cones, body.radii, None, obs, fast)
    small = np.mean([(cone_outlines(cones[:100], body.radii, c, fast.ellipse_samples, fast.small_cone_px,
                                    fast.small_cone_samples).samples < fast.ellipse_samples).mean()
                     for c in obs.cameras])
    spread = float(l0.max() - l0.min())
    print(f"small-cone rule at {W}x{H} ({100 * small:.0f}% of cones small): max |d log p| / spread "
          f"{np.abs(l1 - l0).max() / spread:.4f} (spread {spread:.1f}), max |dE| sil/bi/edge "
          + "/".join(f"{v:.4f}" for v in np.abs(E1 - E0).max(axis=(0, 1)))
          + f", argmax of the cloud {'same' if np.argmax(l0) == np.argmax(l1) else 'differs'}")
    parts = []
    for dof, step in SWEEPS:
        k = DOF_INDEX[dof]
        d = step * np.arange(-20, 21)
        poses = np.tile(pose, (len(d), 1))
        poses[:, k] += d
        c = pose_cones(poses, body)
        a0 = d[np.argmax(log_likelihood(c, body.radii, None, obs, st))]
        a1 = d[np.argmax(log_likelihood(c, body.radii, None, obs, fast))]
        parts.append(f"{dof} {a0:+g} -> {a1:+g}")
    print("  sweep maximum (offset from the true pose, default -> rule): " + ", ".join(parts))


def run(args) -> None:
    repeats = max(1, int(getattr(args, "repeats", 5) or 5))
    quick = bool(getattr(args, "quick", False))
    P = 200 if quick else 1000
    set_threads(getattr(args, "threads", 0))
    rng = np.random.default_rng(0)
    body, pose, cams = scene()
    poses = particle_cloud(rng, pose, P)
    st = LikelihoodSettings()
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"load average {load} on {os.cpu_count()} cores (other processes slow the parallel figures)")
    print(f"threads {numba.get_num_threads()}, P = {P} particles, repeats {repeats}; "
          f"terms: bidirectional {st.bidirectional}, edge {st.edge}, silhouette {st.silhouette}; "
          f"M = {st.ellipse_samples}, K = {st.edge_samples}")
    med, mn = _times(lambda: pose_cones(poses, body), repeats)
    print(f"{'FK + cones':<{LABEL}} {1e3 * med:9.2f} ms ({1e3 * mn:.2f})")
    cones = pose_cones(poses, body)
    Pr = min(REF_PARTICLES, P)
    print(f"{'likelihood per frame':<{LABEL}} {'kernel ms':>9}  {'(min)':>7} {'1-thr CPU':>9} {'x':>5} "
          f"{'cv2 ref ms':>11} {'ratio':>7}")
    fast = replace(st, small_cone_px=SMALL_CONE_PX, small_cone_samples=SMALL_CONE_SAMPLES)
    rows = [(4, 0.5, st), (4, 0.5, fast), (4, 0.25, st), (4, 0.25, fast), (1, 0.5, st), (1, 0.25, st)]
    if not quick:
        rows += [(1, 0.25, fast), (4, 0.5, replace(st, edge=0.0)), (4, 0.5, replace(st, bidirectional=0.0)),
                 (4, 0.25, replace(st, ellipse_samples=6)), (4, 0.25, replace(st, ellipse_samples=12))]
    made = []
    for C, scale, s in rows:
        obs = make_synthetic_observation(pose, body, cams[:C], scale)
        made.append((C, obs, s, lambda obs=obs, s=s: log_likelihood(cones, body.radii, None, obs, s)))
    wall, cpu = _interleaved([f for *_, f in made], repeats)
    for (C, obs, s, _), (med, mn), cpu1 in zip(made, wall, cpu):
        H, W = obs.fg.shape[1:]
        valid = np.ones(Pr, dtype=bool)
        ref, _ = _times(lambda: likelihood_reference(cones[:Pr], body.radii, valid, obs, s, rasterizer="cv2",
                                                     outlines="cv2"), max(1, repeats // 3))
        ref *= P / Pr
        label = _label(C, W, H, s)
        print(f"{label:<{LABEL}} {1e3 * med:9.2f}  {1e3 * mn:7.2f} {1e3 * cpu1:9.2f} {cpu1 / med:5.2f} "
              f"{1e3 * ref:11.1f} {ref / med:7.0f}x")
    _rule_effect(body, pose, cams, cones, st, fast, 0.25)
