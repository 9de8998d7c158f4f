"""Particle filters — SIR and the annealed particle filter — for any dynamics and likelihood.

Notation (paper §5, Eq. 13): P particles x̂_t^(p) with log-weights lw_t^(p).
The augmented state x̂_t is a dict of per-particle arrays (P, ...) owned by the
dynamics (see fasttrack.tracking.dynamics); ``state["poses"]`` (P, D) is the
current pose x_t. A likelihood is any callable ``loglik(poses (P, D)) -> (P,)``
returning log p(y_t | x_t) up to a constant (-inf or NaN: zero weight), bound to
frame t by the caller. The filter knows nothing of RBMs or images.

SIR, one frame (``SIR.step``)::

    x̂_t^(p) ~ p(x̂_t | x̂_{t-1}^(p))              generate   (dynamics.propagate)
    lw_t^(p) = lw_{t-1}^(p) + log p(y_t | x_t^(p))    reweight   (loglik)
    x̄_t = Σ_p W_t^(p) x_t^(p)  or  x_t^(argmax W)    estimate   ("mean" | "map")
    if ESS_t < ess_threshold · P:  A ~ scheme(W_t), x̂_t ← x̂_t^(A), lw_t ← 0     resample

With the default threshold 1.0 it resamples every frame, so lw_{t-1} = 0 and
the weights are the likelihoods (Eq. 13). Resampling indexes *every* array of
the state with the same ancestors, so histories, global position/heading and
mixture components follow their particles.

Annealed particle filter (Deutscher & Reid 2005; ``AnnealedPF.step``): after
``propagate``, L layers l = 0..L-1 each score the current particles with the
tempered likelihood p(y_t|x)^β_l, β_l chosen by bisection so that the survival
rate ESS/P after weighting equals the target α (0.5); resample; and (for l > 0,
before scoring) diffuse with ``dynamics.diffuse(state, shrink**l)``. The
estimate uses the last layer's weights, which are then resampled for t+1.
Each frame costs L likelihood evaluations of P particles; everything else in a
step (β, resampling, copies; the diffusion is the dynamics') is a few per cent
of it: the bisection for β runs in one compiled loop (fasttrack.tracking.beta).
The filters hold no clocks: a caller that wants stage times wraps the dynamics
and the likelihoods it passes in (fasttrack.experiment.runner.Stopwatch).

Estimates: the weighted mean treats every DoF, angles included, as a real
number. Angles are unwrapped (the dynamics never wrap them) and the particle
cloud spans a small arc, so the mean of angles equals the circular mean to
second order in the spread; it is wrong only for clouds wider than ~π, where
a track is lost anyway. ``"map"`` returns the particle of largest weight (for
SIR, whose particles come from the prior, the largest-likelihood sample).

Reproducibility: every random number comes from the one ``numpy.random.Generator``
passed in, in a fixed order, and the resampling worker is serial, so for a
seed the results are identical at any Numba thread count (given dynamics and
likelihoods with the same property).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable, Mapping

import numpy as np

from ..errors import InputError
from .beta import anneal_beta
from .dynamics import Dynamics
from .resampling import scheme as resampling_scheme
from .settings import ESTIMATES
from .weights import Weights

LogLik = Callable[[np.ndarray], np.ndarray]

# ----------------------------------------------------------------------------------------------
# particle systems
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Particles:
    """A weighted particle system: the augmented ``state`` (dict of (P, ...) arrays) and its ``weights``."""
    state: Mapping[str, np.ndarray]
    weights: Weights

    @property
    def P(self) -> int:
        return self.weights.P

    @property
    def poses(self) -> np.ndarray:
        return self.state["poses"]


def state_size(state: Mapping[str, np.ndarray]) -> int:
    """P, checking that ``state`` has ``poses`` (P, D) and every array has leading dimension P."""
    if "poses" not in state:
        raise ValueError(f"a particle state needs a 'poses' array (P, D); it has {sorted(state)}")
    poses = np.asarray(state["poses"])
    if poses.ndim != 2:
        raise ValueError(f"state['poses'] must be (P, D), got shape {poses.shape}")
    P = poses.shape[0]
    for k, v in state.items():
        if np.ndim(v) < 1 or np.shape(v)[0] != P:
            raise ValueError(f"state[{k!r}] has shape {np.shape(v)}; every state array must be (P={P}, ...)")
    return P


def take(state: Mapping[str, np.ndarray], A) -> dict:
    """x̂^(A): every array of ``state`` indexed by the ancestors A (M,) along axis 0 (new arrays)."""
    A = np.asarray(A, dtype=np.int64)
    return {k: np.ascontiguousarray(np.asarray(v)[A]) for k, v in state.items()}


# ----------------------------------------------------------------------------------------------
# estimates and summaries
# ----------------------------------------------------------------------------------------------

def weighted_mean(poses, W) -> np.ndarray:
    """x̄ = Σ_p W_p x_p (D,)."""
    return np.asarray(W, dtype=np.float64) @ np.asarray(poses, dtype=np.float64)


def map_estimate(poses, W) -> np.ndarray:
    """x_{p*}, p* = argmax_p W_p (the first one on ties) (D,)."""
    return np.array(np.asarray(poses, dtype=np.float64)[int(np.argmax(W))])


ESTIMATORS = {"mean": weighted_mean, "map": map_estimate}
assert tuple(ESTIMATORS) == ESTIMATES


def weighted_counts(labels, W, K: int) -> np.ndarray:
    """π_k = Σ_p W_p [labels_p = k] (K,) — e.g. the imCRBM component posterior of paper Fig. 3b.

    With uniform W (after resampling) it is the normalised count of particles per component.
    """
    labels = np.asarray(labels, dtype=np.int64).reshape(-1)
    return np.bincount(labels, weights=np.asarray(W, dtype=np.float64), minlength=int(K))[:int(K)]


def weighted_variance(poses, W) -> np.ndarray:
    """Σ_p W_p (x_p − x̄)² per DoF (D,)."""
    x = np.asarray(poses, dtype=np.float64)
    m = weighted_mean(x, W)
    return np.asarray(W, dtype=np.float64) @ (x - m) ** 2


# ----------------------------------------------------------------------------------------------
# filters
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class FrameSummary:
    """What one filter step reports for frame t.

    ``weighted`` is the weighted particle system the estimate came from (before the resampling
    that ends the step): use it for per-frame statistics such as ``weighted_counts``.
    For the annealed filter ``ess`` is that of the last layer, ``log_mean`` that of the first
    (untempered, on the predicted particles) and ``betas`` / ``layer_ess`` list every layer.
    """
    estimate: np.ndarray          # (D,)
    ess: float                    # ESS after reweighting, in [0, P] (0: degenerate)
    log_mean: float               # log p̂(y_t | y_{1:t-1}) = log Σ_p W_{t-1}^(p) p(y_t | x_t^(p))
    resampled: bool
    degenerate: bool              # every particle had zero likelihood: uniform weights were used
    weighted: Particles
    betas: tuple = ()
    layer_ess: tuple = ()


def _loglik(loglik: LogLik, poses: np.ndarray) -> np.ndarray:
    ll = np.asarray(loglik(poses), dtype=np.float64).reshape(-1)
    if ll.size != poses.shape[0]:
        raise ValueError(f"the likelihood returned {ll.size} values for {poses.shape[0]} particles")
    return ll


class SIR:
    """Sequential importance resampling (paper Eq. 13) in log-weights, for any :class:`Dynamics`.

    ``resampling`` names a scheme of fasttrack.tracking.resampling; resample when
    ESS < ``ess_threshold`` · P (1.0: every frame; a degenerate frame always resamples);
    ``estimate`` is "mean" or "map".
    """

    def __init__(self, dynamics: Dynamics, resampling: str = "systematic", ess_threshold: float = 1.0,
                 estimate: str = "mean"):
        if not 0.0 <= float(ess_threshold) <= 1.0:
            raise ValueError(f"ess_threshold must be in [0, 1], got {ess_threshold}")
        if estimate not in ESTIMATORS:
            raise ValueError(f"estimate must be one of {', '.join(ESTIMATORS)}, got {estimate!r}")
        self.dynamics = dynamics
        self.resampling = resampling
        self._resample = resampling_scheme(resampling)
        self.ess_threshold = float(ess_threshold)
        self.estimator = estimate

    # -- the four moves of a step -------------------------------------------------------------
    def start(self, poses0, P: int, rng) -> Particles:
        """x̂_0^(p) from ``dynamics.init(poses0, P, rng)``, uniform weights."""
        state = dict(self.dynamics.init(poses0, int(P), rng))
        if state_size(state) != int(P):
            raise ValueError(f"dynamics.init made {state_size(state)} particles, asked for {P}")
        return Particles(state, Weights.uniform(P))

    def generate(self, particles: Particles, rng) -> dict:
        """x̂_t ~ p(x̂_t | x̂_{t-1}) (dynamics.propagate)."""
        state = dict(self.dynamics.propagate(particles.state, rng))
        if state_size(state) != particles.P:
            raise ValueError("dynamics.propagate changed the number of particles")
        return state

    def reweight(self, weights: Weights, state: Mapping[str, np.ndarray], loglik: LogLik) -> Weights:
        """lw_t = lw_{t-1} + log p(y_t | x_t)."""
        return weights.add(_loglik(loglik, state["poses"]))

    def estimate(self, state: Mapping[str, np.ndarray], weights: Weights) -> np.ndarray:
        """Weighted mean or MAP pose (D,)."""
        return ESTIMATORS[self.estimator](state["poses"], weights.W)

    def resample(self, state: Mapping[str, np.ndarray], weights: Weights, rng, force: bool = False):
        """(Particles, resampled): resample every array of the state when ESS < threshold · P."""
        P = weights.P
        if force or weights.degenerate or self.ess_threshold >= 1.0 or weights.ESS < self.ess_threshold * P:
            A = self._resample(weights.W, P, rng)
            return Particles(take(state, A), Weights.uniform(P)), True
        return Particles(dict(state), weights), False

    # -- one frame ----------------------------------------------------------------------------
    def step(self, particles: Particles, loglik: LogLik, rng) -> tuple[Particles, FrameSummary]:
        """generate → reweight → estimate → resample, for one frame."""
        state = self.generate(particles, rng)
        weights = self.reweight(particles.weights, state, loglik)
        estimate = self.estimate(state, weights)
        log_mean = weights.log_mean - particles.weights.log_mean if not weights.degenerate else -np.inf
        weighted = Particles(state, weights)
        particles, resampled = self.resample(state, weights, rng)
        return particles, FrameSummary(estimate, weights.ESS, float(log_mean), resampled, weights.degenerate,
                                       weighted)


class AnnealedPF(SIR):
    """Annealed particle filter: ``layers`` tempered weight–resample–diffuse layers per frame.

    β_l by :func:`anneal_beta` to the ``survival`` rate; layer l > 0 first applies
    ``dynamics.diffuse(state, shrink**l, rng)``. It resamples after every layer (the
    ESS threshold does not apply); ``beta_max`` caps β (None: unbounded).
    """

    def __init__(self, dynamics: Dynamics, layers: int = 5, survival: float = 0.5, shrink: float = 0.5,
                 beta_max: float | None = None, resampling: str = "systematic", estimate: str = "mean"):
        super().__init__(dynamics, resampling=resampling, ess_threshold=1.0, estimate=estimate)
        if int(layers) < 1 or not 0.0 < float(survival) < 1.0 or not 0.0 < float(shrink) <= 1.0:
            raise ValueError("AnnealedPF needs layers >= 1, 0 < survival < 1 and 0 < shrink <= 1")
        self.layers = int(layers)
        self.survival = float(survival)
        self.shrink = float(shrink)
        self.beta_max = None if beta_max is None else float(beta_max)
        #: the β solver, (ℓ, survival, beta_max) -> β (anneal_beta_reference gives the same β, slower)
        self._beta = anneal_beta

    def step(self, particles: Particles, loglik: LogLik, rng) -> tuple[Particles, FrameSummary]:
        """propagate; for l = 0..L-1: [diffuse(shrink^l)], weight by p(y|x)^β_l, resample."""
        if particles.weights.ESS < particles.P * (1.0 - 1e-12):
            particles, _ = self.resample(particles.state, particles.weights, rng, force=True)
        state = self.generate(particles, rng)
        betas, layer_ess = [], []
        log_mean, degenerate = -np.inf, False
        for layer in range(self.layers):
            if layer > 0:
                state = dict(self.dynamics.diffuse(state, self.shrink ** layer, rng))
            ll = _loglik(loglik, state["poses"])
            if layer == 0:
                log_mean = Weights(ll).log_mean
            beta = self._beta(ll, self.survival, self.beta_max)
            with np.errstate(invalid="ignore"):
                weights = Weights(beta * ll)
            betas.append(beta)
            layer_ess.append(weights.ESS)
            degenerate = weights.degenerate
            if layer < self.layers - 1:
                state = take(state, self._resample(weights.W, weights.P, rng))
        estimate = self.estimate(state, weights)
        weighted = Particles(state, weights)
        particles, _ = self.resample(state, weights, rng, force=True)
        return particles, FrameSummary(estimate, weights.ESS, float(log_mean), True, degenerate, weighted,
                                       tuple(betas), tuple(layer_ess))


def make_filter(settings, dynamics: Dynamics) -> SIR:
    """The filter named by ``settings.filter`` (a TrackerSettings) around ``dynamics``."""
    if settings.filter == "sir":
        return SIR(dynamics, settings.resampling, settings.ess_threshold, settings.estimate)
    if settings.filter == "annealed":
        a = settings.annealing
        return AnnealedPF(dynamics, a.layers, a.survival, a.shrink, a.beta_max, settings.resampling,
                          settings.estimate)
    raise InputError(f"tracker.filter: unknown filter {settings.filter!r}; use one of sir, annealed")


# ----------------------------------------------------------------------------------------------
# a whole sequence
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class FilterTrack:
    """Per-frame outputs of :func:`run_filter` over T tracked frames."""
    estimates: np.ndarray         # (T, D)
    ess: np.ndarray               # (T,)
    log_mean: np.ndarray          # (T,); Σ_t is the log marginal likelihood estimate (SIR)
    resampled: np.ndarray         # (T,) bool
    degenerate: np.ndarray        # (T,) bool
    betas: np.ndarray             # (T, L) annealing exponents; (T, 0) for SIR
    final: Particles              # the particle system after the last frame


def run_filter(filt: SIR, poses0, P: int, logliks: Iterable[LogLik], rng,
               on_frame: Callable[[int, FrameSummary], None] | None = None) -> FilterTrack:
    """Start from ``poses0`` and step once per likelihood in ``logliks`` (frame t = 0, 1, ...).

    ``on_frame(t, summary)`` is called after every step (e.g. to record the component posterior
    ``weighted_counts(summary.weighted.state["component"], summary.weighted.weights.W, K)``).
    """
    particles = filt.start(poses0, P, rng)
    est, ess, lm, rs, dg, bt = [], [], [], [], [], []
    for t, loglik in enumerate(logliks):
        particles, s = filt.step(particles, loglik, rng)
        est.append(s.estimate)
        ess.append(s.ess)
        lm.append(s.log_mean)
        rs.append(s.resampled)
        dg.append(s.degenerate)
        bt.append(s.betas)
        if on_frame is not None:
            on_frame(t, s)
    D = particles.poses.shape[1]
    L = len(bt[0]) if bt else 0
    return FilterTrack(np.array(est, dtype=np.float64).reshape(-1, D), np.array(ess, dtype=np.float64),
                       np.array(lm, dtype=np.float64), np.array(rs, dtype=bool), np.array(dg, dtype=bool),
                       np.array(bt, dtype=np.float64).reshape(len(bt), L), particles)
