"""``fasttrack bench track``: end-to-end tracking frames per second, split by stage.

Set-up (synthetic, no files): the default 1750 mm body walking forward, 4 cameras around a
3 × 4 m volume at 640×480, observed at half or quarter resolution (silhouettes rasterised from the
true pose, edges from the mask), P = 1000 particles (``--quick``: 200), G = 100 Gibbs steps, order 1,
D = 40, H = 100 priors with random parameters (speed does not depend on what was learned).

Rows: SIR with the Baseline, a CRBM and an imCRBM-10 at half resolution, the imCRBM-10 again with
its component drawn once per prediction (``model.component_draw: once``, an option), (the two priors again
with G = 30 and 10, :data:`FEWER_GIBBS`, not with ``--quick``); the annealed filter
(Baseline dynamics, 5 layers) at half resolution, at quarter resolution with the default likelihood
settings and with :data:`QUARTER_LIKELIHOOD`, and at half resolution twice more:
through the pre-fusion pipeline (three parallel FK / cones / validity kernels, the plain Python
bisection for β, diffusion with temporaries) as the in-process reference of the speed-up
("ratio"), and with FK + cones + validity as a pass of its own before the image kernel
(:class:`TwoPassLikelihood`; the tracker's PoseLikelihood scores each pose's cones inside the likelihood
kernel).

Columns (medians over the timed frames, ms per frame): the whole step; ``dynamics`` = prediction
(propagate, and the per-layer diffusion noise of the annealed filter); ``kinem`` = FK + cones +
validity when it is a pass of its own (else inside ``lik``); ``lik`` = the likelihood kernel
(:func:`fasttrack.tracking.scoring.pose_likelihood`, or :func:`fasttrack.vision.likelihood.log_likelihood`);
``beta`` = β by bisection + tempered weights; ``resample`` = resampling, state copies, estimate;
``rest`` = step − lik (everything that is not the image kernel); ``cpu1`` / ``cpu1rest`` = the
smallest CPU time of a step / of its rest on one Numba thread (robust to other load on the machine);
``x`` = cpu1 / total, the speed-up the row got from the threads (below the probes' figures when other
work shared a core during its frames).

The rows' frames are interleaved (one step of each row in turn), so that a slow spell of the machine
falls on every row alike and the ratios between rows hold even when the absolute figures move.

``--profile``: instead of the rows, the per-stage breakdown of a tracked frame (:func:`profile`) for
the CRBM and imCRBM-10 trackers (SIR) at half resolution and the annealed filter at quarter
resolution: prediction (the dynamics' propagate: history, the Gibbs kernel), FK + cones + validity
(as a pass of its own, :class:`TwoPassLikelihood`), the image kernel split into outlines (projection
and hulls of every cone in every camera), raster (scan-fill and popcount against the foreground) and
chamfer (the edge samples), β, resampling (state copies, estimate) and the rest — medians over the
frames at all threads and at one thread (:mod:`fasttrack.bench.profile`). The image kernel's split is measured on each frame's
scored cones by extra calls that run only the outlines, the outlines and the raster, and the
outlines and the chamfer (raster = the second − the first, chamfer = the third − the first); what
the kernel took beyond their sum is its own line ("likelihood, other").

The last quarter-resolution row uses :data:`QUARTER_LIKELIHOOD` on top of the default likelihood settings,
overridden by the environment variable ``FASTTRACK_BENCH_LIKELIHOOD`` (a YAML mapping of
``likelihood:`` keys, e.g. ``"{ellipse_samples: 6}"``); its label prints them.
"""
from __future__ import annotations

import copy
import dataclasses
import os
import time

import numba
import numpy as np

#: likelihood settings of the quarter-resolution annealed row (keys of the ``likelihood:`` section):
#: the small-cone rule, which at 160x120 outlines most cones with 4 points per end ellipse
QUARTER_LIKELIHOOD: dict = {"small_cone_px": 3.0}
#: the smaller Gibbs step counts of the extra prior rows (tracker.gibbs_steps; Taylor's generation uses 30)
FEWER_GIBBS = (30, 10)
#: environment variable with a YAML mapping that overrides QUARTER_LIKELIHOOD
LIKELIHOOD_ENV = "FASTTRACK_BENCH_LIKELIHOOD"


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


def quarter_settings():
    """LikelihoodSettings of the quarter-resolution row: defaults + QUARTER_LIKELIHOOD + $FASTTRACK_BENCH_LIKELIHOOD."""
    import yaml

    from ..config import from_dict, to_dict
    from ..errors import InputError
    from ..vision.settings import LikelihoodSettings
    data = dict(QUARTER_LIKELIHOOD)
    env = os.environ.get(LIKELIHOOD_ENV, "").strip()
    if env:
        extra = yaml.safe_load(env)
        if not isinstance(extra, dict):
            raise InputError(f"${LIKELIHOOD_ENV}: expected a YAML mapping of likelihood keys, got {env!r}")
        data.update(extra)
    base = to_dict(LikelihoodSettings())
    return from_dict(LikelihoodSettings, {**base, **data}, file=f"${LIKELIHOOD_ENV}", keypath="likelihood")


def settings_label(settings) -> str:
    """M, K, d_max and every other field that differs from the defaults, e.g. ``M=8 K=5 d_max=6``."""
    import dataclasses
    default = type(settings)()
    parts = [f"M={settings.ellipse_samples}", f"K={settings.edge_samples}", f"d_max={settings.d_max:g}"]
    for f in dataclasses.fields(settings):
        if f.name in ("ellipse_samples", "edge_samples", "d_max"):
            continue
        v = getattr(settings, f.name)
        if v != getattr(default, f.name):
            parts.append(f"{f.name}={v:g}" if isinstance(v, float) else f"{f.name}={v}")
    return " ".join(parts)


class _Timed:
    """A dynamics whose propagate/diffuse wall time accumulates in ``seconds``."""

    def __init__(self, dyn):
        self.dyn = dyn
        self.init = dyn.init
        self.seconds = 0.0

    def propagate(self, state, rng):
        t0 = time.perf_counter()
        out = self.dyn.propagate(state, rng)
        self.seconds += time.perf_counter() - t0
        return out

    def diffuse(self, state, scale, rng):
        t0 = time.perf_counter()
        out = self.dyn.diffuse(state, scale, rng)
        self.seconds += time.perf_counter() - t0
        return out


class _ReferenceBaseline:
    """BaselineDynamics with the pre-optimisation diffusion x + (s·σ) ⊙ ε (same numbers, temporaries)."""

    def __init__(self, std):
        from ..tracking.dynamics import BaselineDynamics
        self.base = BaselineDynamics(std)
        self.std = self.base.std
        self.init = self.base.init

    def _diffuse(self, x, scale, rng):
        return x + (scale * self.std) * rng.standard_normal(x.shape)

    def propagate(self, state, rng):
        return {**state, "poses": self._diffuse(state["poses"], 1.0, rng)}

    def diffuse(self, state, scale, rng):
        return {**state, "poses": self._diffuse(state["poses"], scale, rng)}


class _ReferenceScorer:
    """FK, cones and validity as three kernels, then the image likelihood, with the scorer's timers
    (the old pipeline)."""

    def __init__(self, body, settings):
        self.body = body
        self.settings = settings
        self.seconds = {"kinematics": 0.0, "likelihood": 0.0}
        self.clock = time.perf_counter

    def bind(self, obs):
        from ..body.kinematics import cones, forward_kinematics, validity
        from ..vision.likelihood import log_likelihood

        def loglik(poses):
            t0 = self.clock()
            R, t = forward_kinematics(poses, self.body)
            c = cones(R, t, self.body)
            v = validity(poses, self.body, c)
            t1 = self.clock()
            out = log_likelihood(c, self.body.radii, v, obs, self.settings)
            self.seconds["kinematics"] += t1 - t0
            self.seconds["likelihood"] += self.clock() - t1
            return out
        return loglik


class TwoPassLikelihood:
    """The tracker's pose likelihood as two passes: FK + cones + validity in one kernel
    (:func:`fasttrack.body.kinematics.pose_cones_validity`), then the image kernel
    (:func:`fasttrack.vision.likelihood.log_likelihood`) — the same numbers as
    :class:`fasttrack.tracking.scoring.PoseLikelihood`, with the scorer's timers ("kinematics" the
    first pass). ``parallel_kinematics`` picks the FK driver (None: by P)."""

    def __init__(self, body, settings, parallel_kinematics: bool | None = None):
        self.body = body
        self.settings = settings
        self.parallel = parallel_kinematics
        self.seconds = {"kinematics": 0.0, "likelihood": 0.0}
        self.clock = time.perf_counter
        self.calls = 0
        self._cones = None
        self._valid = None

    def score(self, poses, obs) -> np.ndarray:
        from ..body.kinematics import pose_cones_validity
        from ..vision.likelihood import log_likelihood
        t0 = self.clock()
        self._cones, self._valid = pose_cones_validity(poses, self.body, self._cones, self._valid, self.parallel)
        t1 = self.clock()
        out = log_likelihood(self._cones, self.body.radii, self._valid, obs, self.settings)
        self.seconds["kinematics"] += t1 - t0
        self.seconds["likelihood"] += self.clock() - t1
        self.calls += 1
        return out

    def bind(self, obs):
        return lambda poses: self.score(poses, obs)


def _stages(filt, scorer, timed) -> dict:
    """The cumulative stage counters of a filter + scorer (+ timed dynamics for SIR)."""
    s = {"kinem": scorer.seconds["kinematics"], "lik": scorer.seconds["likelihood"]}
    if hasattr(filt, "seconds"):                     # annealed: the filter times its own stages
        s.update(dynamics=filt.seconds["dynamics"], beta=filt.seconds["beta"], resample=filt.seconds["resample"])
    else:
        s.update(dynamics=timed.seconds, beta=0.0, resample=np.nan)
    return s


class _Row:
    """One benchmark row: a filter, its scorer and observation, stepped one frame at a time so that the
    rows' frames can be interleaved (machine noise then falls on every row alike)."""

    def __init__(self, name, filt, scorer, timed, obs, x, P, seed):
        self.name, self.filt, self.scorer, self.timed, self.obs = name, filt, scorer, timed, obs
        self.rng = np.random.default_rng(seed)
        self.loglik = scorer.bind(obs)
        self.particles = filt.start(np.stack([x, x]), P, self.rng)
        self.rows, self.cpu, self.cpu_rest = [], [], []

    def step(self):
        self.particles, _ = self.filt.step(self.particles, self.loglik, self.rng)

    def timed_step(self):
        """One step on the current threads: wall seconds of the step and of each stage."""
        a = _stages(self.filt, self.scorer, self.timed)
        t0 = time.perf_counter()
        self.step()
        total = time.perf_counter() - t0
        b = _stages(self.filt, self.scorer, self.timed)
        row = {k: b[k] - a[k] for k in a}
        row["total"] = total
        self.rows.append(row)

    def cpu_step(self):
        """One step on one Numba thread: CPU seconds of the step and of its rest (step − likelihood)."""
        self.scorer.clock = time.thread_time
        try:
            lik0 = self.scorer.seconds["likelihood"]
            t0 = time.thread_time()
            self.step()
            self.cpu.append(time.thread_time() - t0)
            self.cpu_rest.append(self.cpu[-1] - (self.scorer.seconds["likelihood"] - lik0))
        finally:
            self.scorer.clock = time.perf_counter

    def summary(self) -> dict:
        """Median ms per frame of the step and of each stage, and the 1-thread CPU minima."""
        rows = self.rows
        out = {k: 1e3 * float(np.median([r[k] for r in rows])) for k in rows[0]}
        out["rest"] = 1e3 * float(np.median([r["total"] - r["lik"] for r in rows]))
        if not hasattr(self.filt, "seconds"):
            out["resample"] = 1e3 * float(np.median([r["total"] - r["lik"] - r["kinem"] - r["dynamics"]
                                                    for r in rows]))
        out["cpu1"] = 1e3 * min(self.cpu)
        out["cpu1rest"] = 1e3 * min(self.cpu_rest)
        return out


def _time_rows(rows, frames: int) -> None:
    """Warm every row, then ``frames`` rounds of one timed step per row, then as many rounds on one thread."""
    for r in rows:
        r.step()                                             # warm-up / compile
    for _ in range(frames):
        for r in rows:
            r.timed_step()
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        for _ in range(max(3, frames)):
            for r in rows:
                r.cpu_step()
    finally:
        numba.set_num_threads(before)


def run(args) -> None:
    from ..tracking.dynamics import BaselineDynamics
    from ..tracking.beta import anneal_beta_reference
    from ..tracking.filters import SIR, AnnealedPF
    from ..tracking.prior_dynamics import PriorDynamics
    from ..tracking.scoring import PoseLikelihood
    from ..tracking.settings import DiffusionSettings
    from ..vision.settings import LikelihoodSettings
    quick = getattr(args, "quick", False)
    P = 200 if quick else 1000
    frames = max(3, int(getattr(args, "repeats", 5) or 5))
    rng = np.random.default_rng(0)
    body, x, obs_half = _setup(P, 4, 0.5)
    _, _, obs_quarter = _setup(P, 4, 0.25)
    half = LikelihoodSettings()
    quarter = quarter_settings()
    std = DiffusionSettings().std()
    prior_std = DiffusionSettings(position=2.0, angle=0.01).std()

    def sir(dyn):
        t = _Timed(dyn)
        return SIR(t), t

    def annealed(dyn, reference=False):
        t = _Timed(dyn)                     # the filter holds no clock: β and resampling are the rest
        f = AnnealedPF(t, layers=5)
        if reference:
            f._beta = anneal_beta_reference
        return f, t

    models = {K: _random_model(K, 1, rng) for K in ((1,) if quick else (1, 10))}
    if getattr(args, "profile", False):
        spec = [(("CRBM (SIR)" if K == 1 else f"imCRBM-{K} (SIR)") + ", 1/2 res",
                 lambda m=model: sir(PriorDynamics(m, prior_std, 100, 1.0)), obs_half, half)
                for K, model in models.items()]
        spec.append((f"APF-5 1/4 res {settings_label(half)}", lambda: annealed(BaselineDynamics(std)), obs_quarter,
                     half))
        print(f"P = {P} particles, 4 cameras 640x480, G = 100, order 1; threads {numba.get_num_threads()}; "
              f"load average {', '.join(f'{v:.1f}' for v in os.getloadavg())} on {os.cpu_count()} cores")
        from .profile import profile  # cycle: bench.profile builds on this module's rows
        profile(args, spec, body, x, P)
        return
    half_label = f"1/2 res {settings_label(half)}"
    rows = [("baseline (SIR)", lambda: sir(BaselineDynamics(std)), PoseLikelihood, obs_half, half)]
    for K, model in models.items():
        name = "CRBM (SIR)" if K == 1 else f"imCRBM-{K} (SIR)"
        rows.append((name, lambda m=model: sir(PriorDynamics(m, prior_std, 100, 1.0)), PoseLikelihood, obs_half, half))
    for K, model in models.items():                       # model.component_draw: once (an option; docs/SPEED.md)
        if K > 1:
            held = copy.copy(model)
            held.settings = dataclasses.replace(model.settings, component_draw="once")
            rows.append((f"imCRBM-{K} (SIR), component drawn once", lambda m=held: sir(PriorDynamics(m, prior_std, 100, 1.0)),
                         PoseLikelihood, obs_half, half))
    if not quick:
        for K, model in models.items():                   # the tracker's G against its speed (docs/SPEED.md)
            for G in FEWER_GIBBS:
                name = ("CRBM (SIR)" if K == 1 else f"imCRBM-{K} (SIR)") + f", G = {G}"
                rows.append((name, lambda m=model, G=G: sir(PriorDynamics(m, prior_std, G, 1.0)), PoseLikelihood,
                             obs_half, half))
    rows += [
        (f"APF-5 {half_label} (before)", lambda: annealed(_ReferenceBaseline(std), True), _ReferenceScorer,
         obs_half, half),
        (f"APF-5 {half_label}", lambda: annealed(BaselineDynamics(std)), PoseLikelihood, obs_half, half),
        (f"APF-5 {half_label}, FK as its own pass", lambda: annealed(BaselineDynamics(std)),
         TwoPassLikelihood, obs_half, half),
        (f"APF-5 1/4 res {settings_label(half)}", lambda: annealed(BaselineDynamics(std)), PoseLikelihood,
         obs_quarter, half),
        (f"APF-5 1/4 res {settings_label(quarter)}", lambda: annealed(BaselineDynamics(std)), PoseLikelihood,
         obs_quarter, quarter),
    ]
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    print(f"P = {P} particles, 4 cameras 640x480 (bidirectional silhouette + edge), G = 100, order 1; "
          f"threads {numba.get_num_threads()}; median over {frames} frames; load average {load} on "
          f"{os.cpu_count()} cores")
    print("APF-5 = annealed filter, Baseline dynamics, 5 layers; ms per frame; rest = step - lik; "
          "cpu1 (cpu1rest) = min CPU ms of a step (of its rest) on 1 thread")
    cols = ("total", "dynamics", "kinem", "lik", "beta", "resample", "rest", "cpu1", "cpu1rest")
    print(f"{'method':50s} {'frames/s':>8s} " + " ".join(f"{c:>8s}" for c in cols) + f" {'x':>5s}"
          + f" {'ratio rest, cpu1rest':>12s}")
    ref = None
    made = []
    for i, (name, make, scorer_cls, obs, settings) in enumerate(rows):
        filt, timed = make()
        made.append(_Row(name, filt, scorer_cls(body, settings), timed, obs, x, P, seed=i))
    _time_rows(made, frames)
    for row in made:
        name, filt, obs, r = row.name, row.filt, row.obs, row.summary()
        ratio = ""
        if name.endswith("(before)"):
            ref = r
        elif ref is not None and obs is obs_half and isinstance(filt, AnnealedPF):
            ratio = f"{ref['rest'] / r['rest']:5.1f}x {ref['cpu1rest'] / r['cpu1rest']:4.1f}x"
        print(f"{name:50s} {1e3 / r['total']:8.2f} " + " ".join(
            "       –" if not np.isfinite(r[c]) else f"{r[c]:8.1f}" for c in cols) + f" {r['cpu1'] / r['total']:5.2f}"
              + f" {ratio:>12s}")
    print("ratio = rest (before) / rest and cpu1rest (before) / cpu1rest, same process and resolution")
