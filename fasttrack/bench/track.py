"""``fasttrack bench track``: end-to-end tracking frames per second, split by stage.

Set-up (synthetic, no files): the default 1750 mm body walking forward, 4 cameras around a
3 × 4 m volume at 640×480 observed at half resolution (silhouettes rasterised from the true pose,
edges from the mask), P = 1000 particles, G = 100 Gibbs steps, order 1, D = 40, H = 100 priors
with random parameters (speed does not depend on what was learned). Per method it times whole SIR
steps (prediction + likelihood + resampling) over several frames and reports the median frame
time and its split; the annealed filter runs the Baseline dynamics with 5 layers.
"""
from __future__ import annotations

import time

import numpy as np


def _setup(P: int, cams: int, scale: float):
    from ..body.model import DOF_INDEX, body_from_lengths, rest_pose
    from ..vision.camera import look_at
    from ..vision.naive import make_synthetic_observation
    body = body_from_lengths(1750.0)
    x = rest_pose(body)
    x[DOF_INDEX["l_hip_y"]] = -0.3
    x[DOF_INDEX["r_hip_y"]] = 0.25
    x[DOF_INDEX["l_knee_y"]] = 0.4
    positions = [(3000, 0, 1800), (0, 3500, 1800), (-3000, 0, 1800), (0, -3500, 1800)][:cams]
    cameras = [look_at(f"BW{i + 1}", p, (0, 0, 950), focal=700.0) for i, p in enumerate(positions)]
    obs = make_synthetic_observation(x, body, cameras, scale=scale)
    return body, x, obs


def _random_model(K: int, order: int, rng):
    from ..models.model import MotionModel
    from ..models.params import init_params
    from ..motion.representation import Normalizer
    params = init_params(K, 40, 100, order, rng)
    params.W[...] = rng.normal(0, 0.05, params.W.shape)
    norm = Normalizer(np.zeros(40), np.full(40, 0.1))
    return MotionModel(params, normalizer=norm)


def _time_filter(filt, loglik, x, P, frames, rng, timer):
    particles = filt.start(np.stack([x, x]), P, rng)
    particles, _ = filt.step(particles, loglik, rng)          # warm-up / compile
    for k in timer:
        timer[k] = []
    times = []
    for _ in range(frames):
        t0 = time.perf_counter()
        particles, _ = filt.step(particles, loglik, rng)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def run(args) -> None:
    from ..tracking.dynamics import BaselineDynamics
    from ..tracking.filters import SIR, AnnealedPF
    from ..tracking.prior_dynamics import PriorDynamics
    from ..tracking.settings import DiffusionSettings
    from ..vision.likelihood import pose_log_likelihood
    from ..vision.settings import LikelihoodSettings
    quick = getattr(args, "quick", False)
    P = 200 if quick else 1000
    frames = max(3, int(getattr(args, "repeats", 5)))
    rng = np.random.default_rng(0)
    body, x, obs = _setup(P, 4, 0.5)
    settings = LikelihoodSettings()
    stage = {"predict": [], "likelihood": []}

    def loglik(poses):
        t0 = time.perf_counter()
        out = pose_log_likelihood(poses, body, obs, settings)
        stage["likelihood"].append(time.perf_counter() - t0)
        return out

    class Timed:
        def __init__(self, dyn):
            self.dyn = dyn
            self.init = dyn.init

        def propagate(self, state, rng):
            t0 = time.perf_counter()
            out = self.dyn.propagate(state, rng)
            stage["predict"].append(time.perf_counter() - t0)
            return out

        def diffuse(self, state, scale, rng):
            t0 = time.perf_counter()
            out = self.dyn.diffuse(state, scale, rng)
            stage["predict"].append(time.perf_counter() - t0)
            return out

    base = BaselineDynamics(DiffusionSettings().std())
    prior_std = DiffusionSettings(position=2.0, angle=0.01).std()
    methods = [("baseline (SIR)", lambda: SIR(Timed(base)))]
    for K in (1, 10):
        model = _random_model(K, 1, rng)
        name = "CRBM (SIR)" if K == 1 else f"imCRBM-{K} (SIR)"
        methods.append((name, lambda m=model: SIR(Timed(PriorDynamics(m, prior_std, 100, 1.0)))))
    methods.append(("annealed, baseline, 5 layers", lambda: AnnealedPF(Timed(base), layers=5)))
    print(f"P = {P} particles, 4 cameras 640x480 at half resolution (bidirectional silhouette + edge), "
          f"G = 100, order 1; median over {frames} frames")
    print(f"{'method':32s} {'frames/s':>9s} {'ms/frame':>9s} {'predict':>9s} {'likelihood':>11s} {'resample+rest':>14s}")
    for name, make in methods:
        filt = make()
        med = _time_filter(filt, loglik, x, P, frames, rng, stage)
        n_lik = max(1, len(stage["likelihood"]) // frames)
        pr = float(np.median(stage["predict"])) * (len(stage["predict"]) // frames) if stage["predict"] else 0.0
        lk = float(np.median(stage["likelihood"])) * n_lik
        print(f"{name:32s} {1.0 / med:9.2f} {med * 1e3:9.1f} {pr * 1e3:9.1f} {lk * 1e3:11.1f} "
              f"{max(med - pr - lk, 0.0) * 1e3:14.1f}")
