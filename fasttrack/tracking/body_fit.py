"""The body's size estimated from the first frames of the video, by the likelihood, jointly with the pose.

Parameters θ (``tracker.body.fit.params``): the ``stature`` H (mm; every width and every length of
the table of fasttrack.body.model scales with it) and three proportions — ``leg`` (hip drop, thigh,
shin), ``trunk`` (pelvis, torso) and ``arm`` (upper arm, forearm, hand), each a factor on the table's
lengths for H (:func:`fasttrack.body.model.proportioned_body`). The fit's bodies carry the shoulder
and hip placement of :data:`FIT_SHAPE` (shoulders above the neck base, hip joints in front of the
pelvis origin), and it starts from :data:`FIT_START`: both from the CMU skeleton of subject 07
(the training subject of the quickstart priors), fitted to its markers — the table's proportions
(a trunk twice the CMU skeletons') leave 117-124 mm between the true poses on the table's body and
the markers of subjects 02 and 07, these four parameters with this shape 18 mm (docs/RESULTS.md §6).
A given height fixes H, given lengths stay as given.

Procedure (:func:`fit_body`), after the automatic start with the first body has estimated the
poses of the search window (fasttrack.tracking.initial, step 6):

1. K = ``fit.frames`` frames spread over the window, with their estimated poses x_k;
2. a candidate θ is scored by s(θ) = (1/K) Σ_k log p(y_k | x̂_k(θ)), where x̂_k(θ) is x_k with its
   root height moved by the change of the standing pelvis height (the feet stay on the floor), then
   re-fitted by ``fit.rounds`` annealed steps of ``fit.layers`` layers with ``fit.particles``
   particles (Baseline diffusion σ = :data:`FIT_POSITION` mm / :data:`FIT_ANGLE` rad) on frame k
   with the candidate's body; every candidate of a sweep draws the same random numbers, so
   differences between candidates are not those of the draws;
3. a pattern search: per parameter p in turn, θ and θ with p × (1 ± δ_p) are scored; the best is
   kept and its re-fitted poses become the x_k; δ_p (first ``fit.step``) halves when neither move
   wins; ``fit.iterations`` sweeps; parameters stay inside :data:`FIT_BOUNDS`.

The job then runs the automatic start again with the fitted body (fasttrack.experiment.body).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..body.model import FRAME_INDEX, proportioned_body, standing_height, stature as body_stature
from ..body.settings import FIT_PARAMETERS
from .initial import refit_pose, search_start
from .settings import DiffusionSettings

#: shoulder and hip placement of the fit's bodies, as fractions of H: the clavicle drop (negative:
#: the shoulder joints above the neck base) and the hip joints' forward offset from the pelvis origin
FIT_SHAPE = {"clavicle_drop": -0.035, "hip_forward": 0.025}
#: where the fit starts (and the values of the parameters it does not estimate)
FIT_START = {"stature": 1700.0, "leg": 1.0, "trunk": 0.5, "arm": 0.85}
#: the range of every parameter
FIT_BOUNDS = {"stature": (1200.0, 2200.0), "leg": (0.6, 1.5), "trunk": (0.25, 1.3), "arm": (0.5, 1.4)}
#: options of ``tracker.search`` that shape the start alone: the fit's first search runs without them
#: (their defaults), so a config that sets them tracks with the body it had without them
START_ONLY = {"velocity": False, "anchor": False}
#: Baseline σ of a candidate's pose re-fit (mm for the root translation, rad for every rotation)
FIT_POSITION, FIT_ANGLE = 30.0, 0.08


def fit_shape_body(theta: dict, lengths: dict | None = None):
    """The fit's body for parameters ``theta`` (:data:`FIT_PARAMETERS`), with the lengths given kept."""
    th = {**FIT_START, **theta}
    H = float(th["stature"])
    kw = {"clavicle_drop": FIT_SHAPE["clavicle_drop"] * H}
    kw.update(lengths or {})
    base = proportioned_body(H, th["leg"], th["trunk"], th["arm"], **kw)
    F = FRAME_INDEX
    for side in ("l", "r"):
        o = base.offsets[F[f"{side}_thigh"]].copy()
        o[0] = FIT_SHAPE["hip_forward"] * H
        kw[f"{side}_hip_offset"] = o
    return proportioned_body(H, th["leg"], th["trunk"], th["arm"], **kw)


@dataclass(frozen=True)
class BodyFit:
    """The estimate: parameters, the body, its score and the first body's (mean log-likelihood per frame)."""
    theta: dict
    body: object
    score: float
    first_score: float
    frames: tuple[int, ...]
    evaluations: int
    history: list = field(default_factory=list)

    def describe(self) -> str:
        """One line: stature and the proportions, and the gain in log-likelihood."""
        t = self.theta
        return (f"estimated body: stature {body_stature(self.body):.0f} mm (H {t['stature']:.0f}), leg x{t['leg']:.2f}, "
                f"trunk x{t['trunk']:.2f}, arm x{t['arm']:.2f} of the table; log-likelihood {self.score:.2f} per frame "
                f"(first body {self.first_score:.2f}), frames {', '.join(map(str, self.frames))}")


def fit_frames(window, k: int) -> list[int]:
    """k frames spread evenly over ``window`` (a list of frames), first and last included."""
    w = list(window)
    k = max(1, min(int(k), len(w)))
    if k == 1:
        return [w[0]]
    return [w[int(round(i * (len(w) - 1) / (k - 1)))] for i in range(k)]


def _refit(x0, loglik, fit, rng, survival: float, shrink: float, body):
    """(pose, score): ``fit.rounds`` annealed steps from x0 on one frame (step 2; never worse than x0)."""
    std = DiffusionSettings(position=FIT_POSITION, angle=FIT_ANGLE).std()
    return refit_pose(x0, loglik, body, std, fit.layers, fit.rounds, fit.particles, rng, survival, shrink)


def fit_body(observations, frames, poses, first_body, make_bind, fit, seed, survival: float = 0.5,
             shrink: float = 0.5, fixed: dict | None = None, lengths: dict | None = None, progress=None) -> BodyFit:
    """The pattern search of the module docstring.

    ``frames`` (K,) video frames and ``poses`` (K, 40) their estimates with ``first_body``;
    ``make_bind(body) -> bind(obs) -> loglik``; ``seed``: the generator seed (a sequence of ints) of
    every sweep's common random numbers; ``fixed``: parameters held (e.g. a given stature);
    ``lengths``: lengths (mm) given, kept in every candidate.
    """
    fixed = dict(fixed or {})
    theta = {**FIT_START, **fixed}
    free = [p for p in fit.params if p not in fixed]
    step = {p: float(fit.step) for p in free}
    base_poses = np.array(poses, dtype=np.float64)
    base_body = first_body
    evals = [0]
    seed = [int(s) for s in np.atleast_1d(seed)]

    def evaluate(th, sweep: int, cand: int):
        body = fit_shape_body(th, lengths)
        dz = standing_height(body) - standing_height(base_body)
        bind = make_bind(body)
        rng = np.random.default_rng(seed + [sweep])
        out, total = [], 0.0
        for k, t in enumerate(frames):
            x = base_poses[k].copy()
            x[2] += dz
            est, sc = _refit(x, bind(observations[int(t)]), fit, rng, survival, shrink, body)
            out.append(est)
            total += sc
        evals[0] += 1
        return total / len(frames), np.array(out), body

    first = None
    score, refit, body = evaluate(theta, 0, 0)
    first = score
    base_poses, base_body = refit, body
    history = [(dict(theta), score)]
    for sweep in range(1, int(fit.iterations) + 1):
        for p in free:
            cands = []
            for sign in (0.0, 1.0, -1.0):
                th = dict(theta)
                lo, hi = FIT_BOUNDS[p]
                th[p] = float(min(hi, max(lo, theta[p] * (1.0 + sign * step[p]))))
                if sign and th[p] == theta[p]:
                    continue
                cands.append((th,) + evaluate(th, sweep, len(cands)))
            best = max(range(len(cands)), key=lambda i: cands[i][1])
            th, sc, refit_b, body_b = cands[best]
            if best == 0:
                step[p] *= 0.5
            theta, score = th, sc
            base_poses, base_body = refit_b, body_b
            history.append((dict(theta), score))
        if progress is not None:
            progress(f"  body fit sweep {sweep}/{fit.iterations}: "
                     + ", ".join(f"{p} {theta[p]:.3g}" for p in FIT_PARAMETERS) + f", log-likelihood {score:.2f}")
    return BodyFit(theta=theta, body=fit_shape_body(theta, lengths), score=float(score), first_score=float(first),
                   frames=tuple(int(t) for t in frames), evaluations=evals[0], history=history)


def estimate_body(observations, start_body, make_bind, search, fit, particles: int, seed, diffusion_std,
                  survival: float = 0.5, shrink: float = 0.5, n_frames: int | None = None, fixed=None, lengths=None,
                  progress=None) -> BodyFit:
    """The automatic start with ``start_body`` (fasttrack.tracking.initial.search_start), then :func:`fit_body`
    on ``fit.frames`` frames of its window; ``seed`` (a list of ints) seeds the search and the fit."""
    seed = [int(s) for s in np.atleast_1d(seed)]
    rng = np.random.default_rng(seed)
    search = dataclasses.replace(search, **{k: v for k, v in START_ONLY.items() if hasattr(search, k)})
    res = search_start(observations, start_body, make_bind(start_body), search, particles, rng, diffusion_std,
                       survival, shrink, n_frames=n_frames)
    est = res.estimates if res.estimates is not None else res.poses[:1]
    window = list(range(res.start, res.start + est.shape[0]))
    chosen = fit_frames(window, fit.frames)
    poses = est[[window.index(t) for t in chosen]]
    if progress is not None:
        progress(f"  body fit: first start {res.describe()}; fitting on frames {', '.join(map(str, chosen))}")
    return fit_body(observations, chosen, poses, start_body, make_bind, fit, seed + [1], survival, shrink,
                    fixed=fixed, lengths=lengths, progress=progress)


def start_body(fixed: dict | None = None, lengths: dict | None = None):
    """The fit's first body: :data:`FIT_START` with the parameters held and the lengths given."""
    return fit_shape_body({**FIT_START, **(fixed or {})}, lengths)


__all__ = ["FIT_BOUNDS", "FIT_SHAPE", "FIT_START", "BodyFit", "estimate_body", "fit_body", "fit_frames",
           "fit_shape_body", "start_body"]
