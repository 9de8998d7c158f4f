"""Where a track starts (``tracker.init``): initial poses from a file, or an automatic search on frame 0.

Notation: 40-D poses x (the DOF layout of fasttrack.body.model), world Z up, mm, radians; a file
holds initial poses X (T0, 40), rows = video frames 0, 1, …, T0−1 (at least frame 0). The tracker
starts from the first min(T0, INIT_FRAMES) rows — two rows give a learned prior one velocity, as
the paper's start from two ground-truth frames (§6 "Initialization") — and tracks the frames after.

Files of poses are read and checked by :mod:`fasttrack.tracking.pose_files`.

Automatic start (``init: search``, :func:`search_start`), on the first F = ``search.frames`` frames:

1. the foreground centroid (u_c, v_c) of each camera c → a ray o_c + s·d_c
   (:func:`fasttrack.vision.camera.pixel_rays`: the distortion inverted to a checked residual);
   the point p_t minimising Σ_c |(I − d_c d_cᵀ)(p_t − o_c)|² (two or more cameras; one camera: the
   ray meets the plane z = pelvis height of the rest pose), for t = 0..F−1;
2. the direction of travel: v = the least-squares slope of (p_t,x, p_t,y) over t (mm per frame,
   :func:`travel_velocity`); it is *decisive* when |v|·(F−1) ≥ ``search.travel`` mm;
3. the rest pose with its root at (p_0,x, p_0,y) (height: the rest pose's), yaw ψ_k = 2πk/K,
   k = 0..K−1 (K = ``search.headings``, forward = (cos ψ, sin ψ)), scored by log p(y_0 | x);
4. silhouettes hardly tell front from back, so the best heading ψ* and ψ* + π (and, when the travel
   is decisive, atan2(v_y, v_x) and its opposite) are each refined by ``search.rounds`` annealed
   steps on frame 0 (``search.layers`` layers, P particles, Baseline diffusion σ =
   ``search.position`` mm / ``search.angle`` rad, yaw σ ≥ π/K), each ending in the weighted mean
   of its last layer (its best particle if the mean is not valid);
5. the heading: a walking person faces where they go, so with a decisive travel the start is the
   best-scoring refined pose facing along v (forward · v > 0); otherwise the best-scoring one;
6. the joint angles over the first frames: an annealed filter with the tracker's Baseline
   diffusion runs forward over frames 1..F−1 and back to frame 0; its estimates of frames 0 and 1
   are the start (rows 0, 1), with the root's (x, y) and yaw replaced by a straight-line fit
   over the F backward estimates (the (x, y) slope: the travel v when decisive), so that the two
   rows carry a smooth velocity for a learned prior; with ``search.two_way`` the (x, y) line goes
   through the mean of the forward and the backward estimates (each pass lags the walker, in
   opposite directions). With ``search.velocity`` (and a decisive travel) the filter's particles
   move by v each frame before the step (−v backward), a constant-velocity Baseline that does not
   lag the walker; with ``search.anchor`` the root lines keep their slopes but pass through the
   frame-0 estimate's own (x, y) and yaw (its joint angles were fitted with that root, and the
   pelvis yaw swings with the gait, which a line through the window's mean does not follow).
7. with ``search.polish`` = R > 0, each start row is re-fitted on its frame by R annealed steps
   (``search.layers`` layers, P particles, Baseline σ = POLISH_POSITION mm / POLISH_ANGLE rad;
   never to a lower likelihood), the root's (x, y) step between the rows kept
   (:func:`polish_start`).

The body is the config's (``tracker.body_height`` for a take without ground truth); the search
reports its start as a :class:`SearchResult` (heading, score, the opposite heading's score, what
decided the heading, the travel velocity). :func:`search_initial_pose` is steps 1, 3, 4 and 5
on one frame (the start of a re-initialisation, fasttrack.tracking.lost, with the travel measured
over the frames before).

Measured (``search.frames: 1``, the search of one frame alone) on synthetic frames (640×480
cameras at half resolution, random walking-like poses, P = 300): with 4 cameras the root lands
within ~50 mm and the heading axis within ~0.4 rad, the front being right in about 4 of 5 takes;
the travel of steps 2 and 5 settles the front (tests/test_init_search.py: 8 directions of
walking). With 2 cameras the heading is often wrong; one camera gives no depth.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..body.model import ROOT_YAW, rest_pose
from ..errors import InputError
from ..vision.camera import pixel_rays
from .pose_files import INIT_FRAMES

#: how many of the best headings are refined (each with its opposite)
SEARCH_SEEDS = 1
#: rays whose normal matrix Σ (I − d dᵀ) has a larger condition number (near-parallel) fix no depth
MAX_CONDITION = 1e8


# ----------------------------------------------------------------------------------------------

def foreground_point(obs, z_plane: float, where: str = "frame 0") -> np.ndarray:
    """The world point (3,) nearest the rays through each camera's foreground centroid.

    Cameras without foreground are skipped; with one usable camera (or parallel rays) the ray
    meets the plane z = ``z_plane``. No foreground anywhere: InputError.
    """
    origins, dirs = [], []
    for c, cam in enumerate(obs.cameras):
        rows, cols = np.nonzero(obs.fg[c])
        if rows.size == 0:
            continue
        o, d = pixel_rays(cam, float(cols.mean()), float(rows.mean()))
        origins.append(o)
        dirs.append(d)
    if not origins:
        raise InputError(f"{where}: no foreground in any camera, so the automatic start cannot place the body; "
                         f"give tracker.init a file of initial poses")
    if len(origins) >= 2:
        A = np.zeros((3, 3))
        b = np.zeros(3)
        for o, d in zip(origins, dirs):
            M = np.eye(3) - np.outer(d, d)
            A += M
            b += M @ o
        # A is singular only when every ray is parallel (its null space is their common direction)
        if np.linalg.cond(A) < MAX_CONDITION:
            return np.linalg.solve(A, b)
    o, d = origins[0], dirs[0]
    if abs(d[2]) < 1e-9:
        raise InputError(f"{where}: the only camera ray with foreground is horizontal; cannot place the body "
                         f"on the ground; give tracker.init a file of initial poses")
    return o + ((z_plane - o[2]) / d[2]) * d


def heading_poses(body, point, headings: int) -> np.ndarray:
    """Rest poses (K, 40) standing at (point_x, point_y) with yaw 2πk/K, k = 0..K−1."""
    x = rest_pose(body)
    x[0] = float(point[0])
    x[1] = float(point[1])
    poses = np.tile(x, (int(headings), 1))
    poses[:, ROOT_YAW] = 2.0 * np.pi * np.arange(int(headings)) / int(headings)
    return poses


@dataclass(frozen=True)
class SearchResult:
    """The automatic start: poses (n0, 40) of frames start..start+n0−1 and how they were chosen."""
    poses: np.ndarray
    heading: float                # yaw ψ of poses[0] (rad; forward = (cos ψ, sin ψ))
    score: float                  # log p(y | poses[0]) on its frame (before the multi-frame refinement)
    opposite: float               # best score of a refined pose facing the other way (−inf: none)
    decided_by: str               # "travel" or "likelihood": what chose front from back
    travel: np.ndarray            # (2,) ground-plane velocity of the foreground, mm per frame
    point: np.ndarray             # (3,) the triangulated foreground point of the first frame
    start: int = 0                # the video frame of poses[0]
    estimates: np.ndarray | None = None   # (F, 40) step 6's estimates of the window's frames (None: one frame)
    forward: np.ndarray | None = None     # (F, 40) step 6's forward-pass estimates (row 0 NaN; None: one frame)
    first: np.ndarray | None = None       # (40,) the refined pose of the first frame (steps 4-5)

    def describe(self) -> str:
        """One line: heading in degrees, what decided it, the score and the travel speed."""
        return (f"heading {math.degrees(self.heading) % 360:.0f} deg (by {self.decided_by}), "
                f"log-likelihood {self.score:.2f} (facing the other way {self.opposite:.2f}), "
                f"travel {np.linalg.norm(self.travel):.1f} mm/frame")


def travel_velocity(observations, frames, z_plane: float) -> np.ndarray:
    """v (2,) mm per frame: the least-squares slope of the foreground point's (x, y) over ``frames``.

    Frames without foreground are skipped; fewer than two usable frames give v = 0.
    """
    ts, pts = [], []
    for t in frames:
        obs = observations[int(t)]
        if not obs.fg.any():
            continue
        pts.append(foreground_point(obs, z_plane, f"frame {int(t)}")[:2])
        ts.append(float(t))
    if len(ts) < 2:
        return np.zeros(2)
    t = np.asarray(ts) - np.mean(ts)
    P = np.asarray(pts)
    return (t @ (P - P.mean(axis=0))) / float(t @ t)


def decisive_travel(v, frames: int, min_travel: float) -> bool:
    """True when |v|·(frames − 1) ≥ min_travel mm (the person went somewhere over the window)."""
    return frames > 1 and min_travel > 0 and float(np.linalg.norm(v)) * (frames - 1) >= float(min_travel)


def _refine(seed, loglik, body, search, particles: int, rng, survival: float, shrink: float):
    """(pose, score): ``search.rounds`` annealed steps on one frame from ``seed`` (step 4)."""
    from ..body.kinematics import validity
    from .dynamics import BaselineDynamics
    from .filters import AnnealedPF, Particles
    from .settings import DiffusionSettings
    from .weights import Weights
    P = int(particles)
    std = DiffusionSettings(position=search.position, angle=search.angle).std()
    std[ROOT_YAW] = max(std[ROOT_YAW], math.pi / search.headings)
    filt = AnnealedPF(BaselineDynamics(std), layers=search.layers, survival=survival, shrink=shrink)
    parts = Particles({"poses": np.tile(seed, (P, 1))}, Weights.uniform(P))
    for _ in range(search.rounds):
        parts, s = filt.step(parts, loglik, rng)
    est = s.estimate
    if s.degenerate or not validity(est[None], body)[0]:
        est = np.array(s.weighted.poses[int(np.argmax(s.weighted.weights.W))])
    score = float(np.asarray(loglik(est[None]), dtype=np.float64)[0])
    return est, (score if np.isfinite(score) else -np.inf)


def with_joint_prior(loglik, sigma: float):
    """loglik(x) − ½ Σ_j (x_j / σ)² over the joint angles (DoF 6..39): the search's pull toward the rest pose.

    σ = 0 returns ``loglik`` itself. Silhouettes constrain arms at the body's side weakly, and a
    few hundred particles in 40 DoF let them wander; the pull keeps what the images do not fix.
    """
    if not sigma > 0:
        return loglik
    w = 0.5 / float(sigma) ** 2

    def scored(poses):
        x = np.asarray(poses, dtype=np.float64)
        return np.asarray(loglik(x), dtype=np.float64) - w * np.einsum("pj,pj->p", x[:, 6:], x[:, 6:])
    return scored


def search_frame(obs, body, loglik, search, particles: int, rng, survival: float = 0.5, shrink: float = 0.5,
                 travel=None, frames: int = 1, where: str = "frame 0") -> SearchResult:
    """Steps 3–5 of the module docstring on one frame; ``travel`` (2,) mm/frame over ``frames`` frames, or None."""
    loglik = with_joint_prior(loglik, getattr(search, "joint_prior", 0.0))
    x0 = rest_pose(body)
    p = foreground_point(obs, float(x0[2]), where)
    cand = heading_poses(body, p, search.headings)
    ll = np.asarray(loglik(cand), dtype=np.float64)
    if not np.any(np.isfinite(ll)):
        raise InputError(f"{where}: no heading of the rest pose at the foreground gets a finite likelihood; "
                         f"give tracker.init a file of initial poses")
    order = np.argsort(-np.where(np.isfinite(ll), ll, -np.inf), kind="stable")[:SEARCH_SEEDS]
    yaws = list(cand[order, ROOT_YAW])
    v = np.zeros(2) if travel is None else np.asarray(travel, dtype=np.float64)
    decisive = decisive_travel(v, frames, search.travel)
    if decisive:
        yaws.append(math.atan2(v[1], v[0]))
    seeds = []
    for yaw in yaws:                                     # silhouettes hardly tell front from back:
        for flip in (0.0, math.pi):                      # each heading is refined with its opposite
            x = cand[0].copy()
            x[ROOT_YAW] = yaw + flip
            seeds.append(x)
    found = [_refine(x, loglik, body, search, particles, rng, survival, shrink) for x in seeds]
    scores = np.array([sc for _, sc in found])
    if not np.any(np.isfinite(scores)):
        raise InputError(f"{where}: no refined start gets a finite likelihood; give tracker.init a file of "
                         f"initial poses")
    facing = np.array([math.cos(est[ROOT_YAW]) * v[0] + math.sin(est[ROOT_YAW]) * v[1] for est, _ in found])
    if decisive and np.any(np.isfinite(scores[facing > 0])):
        ok = facing > 0
        by = "travel"
    else:
        ok = np.ones(len(found), dtype=bool)
        by = "likelihood"
    k = int(np.argmax(np.where(ok, scores, -np.inf)))
    est = found[k][0]
    fwd = np.array([math.cos(est[ROOT_YAW]), math.sin(est[ROOT_YAW])])
    other = [sc for (e, sc) in found
             if math.cos(e[ROOT_YAW]) * fwd[0] + math.sin(e[ROOT_YAW]) * fwd[1] <= 0]
    return SearchResult(est[None], float(est[ROOT_YAW]), float(scores[k]), float(max(other, default=-np.inf)),
                        by, v, p)


def _moved(parts, velocity, dt: float):
    """``parts`` with every particle's root (x, y) moved by velocity·dt (the constant-velocity prediction)."""
    if velocity is None or dt == 0:
        return parts
    from .filters import Particles
    poses = np.array(parts.state["poses"], dtype=np.float64)
    poses[:, :2] += np.asarray(velocity, dtype=np.float64) * float(dt)
    return Particles({**parts.state, "poses": poses}, parts.weights)


def refine_over_frames(pose0, observations, bind, frames, diffusion_std, layers: int, particles: int, rng,
                       survival: float = 0.5, shrink: float = 0.5, forward: bool = False, velocity=None):
    """Step 6: estimates (F, 40) of ``frames`` (F ≥ 2) from an annealed Baseline filter run forward and back.

    ``bind(obs) -> loglik``; the forward pass starts at ``pose0`` on frames[0] and runs to frames[−1],
    the backward pass runs from there to frames[0]; returned are the backward estimates, oldest first,
    and with ``forward`` also the forward ones (F, 40; row 0 NaN: frame 0 is where it starts).
    ``velocity`` (2,) mm per frame, when given: before each step the particles' root (x, y) moves by
    it times the frame step (forward +, backward −), so the filter does not lag a walker.
    """
    from .dynamics import BaselineDynamics
    from .filters import AnnealedPF
    filt = AnnealedPF(BaselineDynamics(diffusion_std), layers=layers, survival=survival, shrink=shrink)
    frames = [int(t) for t in frames]
    parts = filt.start(pose0, int(particles), rng)
    fwd = [np.full(np.shape(pose0)[-1], np.nan)]
    prev = frames[0]
    for t in frames[1:]:
        parts = _moved(parts, velocity, t - prev)
        parts, s = filt.step(parts, bind(observations[t]), rng)
        fwd.append(s.estimate)
        prev = t
    back = []
    for t in frames[::-1]:
        parts = _moved(parts, velocity, t - prev)
        parts, s = filt.step(parts, bind(observations[t]), rng)
        back.append(s.estimate)
        prev = t
    if forward:
        return np.array(back[::-1]), np.array(fwd)
    return np.array(back[::-1])


def smooth_start(estimates: np.ndarray, n0: int = INIT_FRAMES, velocity=None, forward=None,
                 anchor: bool = False) -> np.ndarray:
    """The first n0 rows of ``estimates`` (F, 40), root (x, y) and yaw replaced by a line fit over all F rows.

    ``velocity`` (2,) mm per frame, when given, is the slope of the root's (x, y) line (the line
    passes through the estimates' mean position at their mean frame): the foreground's travel is a
    direct measurement, while a Baseline filter lags behind a moving body. ``forward`` (F, 40), the
    forward pass's estimates (NaN rows skipped), when given: the root's (x, y) line is fitted to the
    mean of both passes where both are (the backward pass lags ahead of a walker, the forward one
    behind it, by the same diffusion), else to the backward estimates. ``anchor``: the lines keep
    their slopes but pass through row 0's own (x, y) and yaw (the first frame's root as estimated
    together with its joint angles; the pelvis yaw swings with the gait, which a line through the
    window's mean does not follow).
    """
    E = np.asarray(estimates, dtype=np.float64)
    F = E.shape[0]
    out = np.array(E[:n0])
    if F < 2:
        return out
    t = np.arange(F, dtype=np.float64)
    both = None
    if forward is not None:
        Fw = np.asarray(forward, dtype=np.float64)
        both = np.flatnonzero(np.all(np.isfinite(Fw[:, :2]), axis=1))
        if both.size < 2:
            both = None
    for k in (0, 1, ROOT_YAW):
        tk, ek = t, E[:, k]
        if both is not None and k < 2:
            tk, ek = t[both], 0.5 * (E[both, k] + Fw[both, k])
        slope, icpt = np.polyfit(tk, ek, 1)
        if velocity is not None and k < 2:
            slope = float(velocity[k])
            icpt = float(ek.mean() - slope * tk.mean())
        if anchor:
            icpt = float(E[0, k])
        out[:, k] = icpt + slope * t[:n0]
    return out


#: Baseline σ of the final polish of the start rows (``search.polish``): mm for the root translation,
#: rad for every rotation
POLISH_POSITION, POLISH_ANGLE = 30.0, 0.08


def refit_pose(x0, loglik, body, std, layers: int, rounds: int, particles: int, rng, survival: float = 0.5,
               shrink: float = 0.5):
    """(pose, score): ``rounds`` annealed steps (``layers`` layers, Baseline σ ``std`` (40,)) from x0 on one
    frame; the weighted mean of the last layer (its best particle if the mean is not valid), or x0
    itself when that scores better (the result is never worse than x0)."""
    from ..body.kinematics import validity
    from .dynamics import BaselineDynamics
    from .filters import AnnealedPF, Particles
    from .weights import Weights
    P = int(particles)
    filt = AnnealedPF(BaselineDynamics(np.asarray(std, dtype=np.float64)), layers=layers, survival=survival,
                      shrink=shrink)
    parts = Particles({"poses": np.tile(x0, (P, 1))}, Weights.uniform(P))
    for _ in range(int(rounds)):
        parts, s = filt.step(parts, loglik, rng)
    est = np.array(s.estimate)
    if s.degenerate or not validity(est[None], body)[0]:
        est = np.array(s.weighted.poses[int(np.argmax(s.weighted.weights.W))])
    cand = np.stack([est, x0])
    ll = np.asarray(loglik(cand), dtype=np.float64)
    ll = np.where(np.isfinite(ll), ll, -np.inf)
    k = int(np.argmax(ll))
    return cand[k], float(ll[k])


def polish_start(poses, observations, frames, bind, body, rounds: int, layers: int, particles: int, rng,
                 survival: float = 0.5, shrink: float = 0.5) -> np.ndarray:
    """Each start row re-fitted on its frame (:func:`refit_pose`, σ = POLISH_POSITION / POLISH_ANGLE), the
    root's (x, y) step between the rows kept as it was (a learned prior reads its velocity from them)."""
    from .settings import DiffusionSettings
    std = DiffusionSettings(position=POLISH_POSITION, angle=POLISH_ANGLE).std()
    x = np.array(poses, dtype=np.float64)
    out = x.copy()
    for r, t in enumerate(frames):
        out[r], _ = refit_pose(x[r], bind(observations[int(t)]), body, std, layers, rounds, particles, rng,
                               survival, shrink)
    out[1:, :2] = out[0, :2] + (x[1:, :2] - x[0, :2])
    return out


def search_start(observations, body, bind, search, particles: int, rng, diffusion_std, survival: float = 0.5,
                 shrink: float = 0.5, start: int = 0, n_frames: int | None = None) -> SearchResult:
    """The automatic start (module docstring, steps 1–6) on frames start..start+F−1 of ``observations``.

    ``bind(obs) -> loglik(poses (P, 40)) -> (P,)``; ``diffusion_std`` (40,) the tracker's Baseline σ;
    ``n_frames`` the frames available (default ``observations.n_frames``, or its length). ``search.frames: 1`` is the
    one-frame search (one row, no travel).
    """
    total = int(n_frames if n_frames is not None else getattr(observations, "n_frames", None) or len(observations))
    F = max(1, min(int(search.frames), total - int(start)))
    window = list(range(int(start), int(start) + F))
    z = float(rest_pose(body)[2])
    v = travel_velocity(observations, window, z) if F > 1 else np.zeros(2)
    obs0 = observations[window[0]]
    res = search_frame(obs0, body, bind(obs0), search, particles, rng, survival, shrink, v, F,
                       where=f"frame {window[0]}")
    if F < 2:
        return dataclasses.replace(res, start=int(start))
    sigma = search.joint_prior
    vel = res.travel if decisive_travel(res.travel, F, search.travel) else None
    est, fwd = refine_over_frames(res.poses[0], observations, lambda o: with_joint_prior(bind(o), sigma), window,
                                  diffusion_std, search.layers, particles, rng, survival, shrink, forward=True,
                                  velocity=vel if getattr(search, "velocity", False) else None)
    two_way = fwd if getattr(search, "two_way", False) else None
    poses = smooth_start(est, velocity=vel, forward=two_way, anchor=getattr(search, "anchor", False))
    if getattr(search, "polish", 0) > 0:
        poses = polish_start(poses, observations, window[:poses.shape[0]], bind, body, search.polish,
                             search.layers, particles, rng, survival, shrink)
    return dataclasses.replace(res, poses=poses, start=int(start), estimates=est, forward=fwd, first=res.poses[0])


def search_initial_pose(obs, body, loglik, search, particles: int, rng, survival: float = 0.5,
                        shrink: float = 0.5) -> np.ndarray:
    """The one-frame automatic start (40,) on one frame's observations (steps 1, 3–5; no travel)."""
    return search_frame(obs, body, loglik, search, particles, rng, survival, shrink).poses[0]
