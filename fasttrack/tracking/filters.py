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
of it: the bisection for β runs in one compiled loop (:func:`anneal_beta`,
bit-identical to the plain :func:`anneal_beta_reference`) and ``AnnealedPF.seconds``
times the stages.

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

import time
from dataclasses import dataclass
from typing import Callable, Iterable, Mapping

import numpy as np

from .._jit import njit
from .dynamics import Dynamics
from .resampling import scheme as resampling_scheme
from .settings import ESTIMATES
from .weights import Weights

LogLik = Callable[[np.ndarray], np.ndarray]

#: bisection for the annealing exponent β (on log β)
BETA_ITERATIONS = 60
BETA_TOLERANCE = 1e-4          # |ESS/P - survival| accepted before the iterations run out
BETA_FLOOR = 1e-9              # smallest β·(max ll − min ll): weights uniform to 1e-9
BETA_CEIL_EXP = 745.0          # exp(-745) underflows: beyond β = 745 / (smallest gap) β changes nothing

#: the stages an annealed step times (AnnealedPF.seconds)
ANNEAL_STAGES = ("dynamics", "likelihood", "beta", "resample")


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


@njit
def _ess_fraction(d, beta, P):
    """ESS/P of W ∝ exp(β d): (Σ e)² / Σ e² / P with e = exp(β d) (serial; d ≤ 0, finite)."""
    s1 = 0.0
    s2 = 0.0
    for i in range(d.shape[0]):
        e = np.exp(beta * d[i])
        s1 += e
        s2 += e * e
    return s1 * s1 / s2 / P


def anneal_beta_reference(loglik, survival: float, beta_max: float | None = None) -> float:
    """The plain bisection :func:`anneal_beta` reproduces exactly (test oracle and its fallback)."""
    ll = np.asarray(loglik, dtype=np.float64).reshape(-1)
    P = ll.size
    if np.any(ll == np.inf):
        return 1.0 if beta_max is None else float(beta_max)
    d = ll[np.isfinite(ll)]
    if d.size == 0:
        return 1.0 if beta_max is None else float(beta_max)
    d = d - d.max()                                   # ≤ 0, max 0
    spread = -d.min()
    if spread == 0.0:
        return 1.0 if beta_max is None else float(beta_max)

    def ess_fraction(beta):
        return _ess_fraction(d, float(beta), P)

    lo = BETA_FLOOR / spread
    gap = -d[d < 0].max()                             # smallest non-zero distance to the maximum
    hi = BETA_CEIL_EXP / gap if beta_max is None else float(beta_max)
    if hi <= lo or ess_fraction(hi) >= survival:
        return float(hi)
    if ess_fraction(lo) <= survival:
        return float(lo)
    a, b = np.log(lo), np.log(hi)                     # ess_fraction(e^a) > survival > ess_fraction(e^b)
    for _ in range(BETA_ITERATIONS):
        c = 0.5 * (a + b)
        f = ess_fraction(np.exp(c))
        if abs(f - survival) < BETA_TOLERANCE:
            return float(np.exp(c))
        if f > survival:
            a = c
        else:
            b = c
    return float(np.exp(0.5 * (a + b)))


@njit
def _centred_finite(ll, d):
    """d[:n] = the finite ℓ minus their max, in order; returns (n, spread = −min d, gap, any +inf).

    ``gap`` = −max{d_i : d_i < 0} (0 when every finite ℓ ties). Serial worker.
    """
    m = -np.inf
    n = 0
    has_inf = False
    for i in range(ll.shape[0]):
        v = ll[i]
        if v == np.inf:
            has_inf = True
        elif v - v == 0.0:                            # finite (NaN and −inf fail)
            if v > m:
                m = v
            n += 1
    if has_inf or n == 0:
        return n, 0.0, 0.0, has_inf
    k = 0
    lo = 0.0
    near = -np.inf
    for i in range(ll.shape[0]):
        v = ll[i]
        if v - v == 0.0:
            x = v - m
            d[k] = x
            k += 1
            if x < lo:
                lo = x
            if x < 0.0 and x > near:
                near = x
    return n, -lo, -near, False


@njit
def _ess_fraction_approx(d, beta, P, e):
    """ESS/P of W ∝ exp(β d) to ~1e-9 absolute (d ≤ 0): a vectorisable exp, four partial sums.

    exp(x), x = β d ≤ 0: y = max(x, −700) / 2^16, Taylor degree 6 (|y| < 0.011, error < 1e-17),
    squared 16 times (relative error < 1e-10); e = 0 for x < −700 (true value < 1e-304 ≤ 1e-304 · Σe).
    ``e`` (≥ n) is scratch.
    """
    n = d.shape[0]
    for i in range(n):
        x = beta * d[i]
        y = max(x, -700.0) * (1.0 / 65536.0)
        q = 1.0 + y * (1.0 + y * (0.5 + y * (1.0 / 6.0 + y * (1.0 / 24.0 + y * (1.0 / 120.0 + y * (1.0 / 720.0))))))
        for _ in range(16):
            q = q * q
        e[i] = q if x > -700.0 else 0.0
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    a3 = 0.0
    b0 = 0.0
    b1 = 0.0
    b2 = 0.0
    b3 = 0.0
    m = n - n % 4
    for i in range(0, m, 4):
        a0 += e[i]
        a1 += e[i + 1]
        a2 += e[i + 2]
        a3 += e[i + 3]
        b0 += e[i] * e[i]
        b1 += e[i + 1] * e[i + 1]
        b2 += e[i + 2] * e[i + 2]
        b3 += e[i + 3] * e[i + 3]
    for i in range(m, n):
        a0 += e[i]
        b0 += e[i] * e[i]
    s1 = (a0 + a1) + (a2 + a3)
    s2 = (b0 + b1) + (b2 + b3)
    return s1 * s1 / s2 / P


@njit
def _bisect_log_beta(d, P, survival, lo, hi, log_lo, log_hi, iterations, tol, margin, e):
    """The bisection of :func:`anneal_beta_reference` on approximate ESS/P; returns (status, x).

    status 1: β = hi, 2: β = lo, 0: β = exp(x) (converged at x = c), 3: β = exp(x) (iterations
    spent, x = (a + b)/2), 4: some decision was within ``margin`` of its threshold — undecided here.
    The path of c values is the reference's whenever status < 4: every comparison there had a
    margin ≥ ``margin`` ≫ the error of the approximate ESS/P, and of e^c (libm) against NumPy's e^c.
    """
    f = _ess_fraction_approx(d, hi, P, e)
    if abs(f - survival) < margin:
        return 4, 0.0
    if f >= survival:
        return 1, 0.0
    f = _ess_fraction_approx(d, lo, P, e)
    if abs(f - survival) < margin:
        return 4, 0.0
    if f <= survival:
        return 2, 0.0
    a = log_lo
    b = log_hi
    for _ in range(iterations):
        c = 0.5 * (a + b)
        f = _ess_fraction_approx(d, np.exp(c), P, e)
        g = abs(f - survival)
        if abs(g - tol) < margin:
            return 4, 0.0
        if g < tol:
            return 0, c
        if f > survival:
            a = c
        else:
            b = c
    return 3, 0.5 * (a + b)


#: a bisection decision on the approximate ESS/P (error ≲ 1e-9) closer than this to its threshold is
#: taken again by the exact reference (so the returned β is always the reference's, bit for bit)
BETA_DECISION_MARGIN = 1e-7


def anneal_beta(loglik, survival: float, beta_max: float | None = None) -> float:
    """β such that ESS(W ∝ exp(β ℓ)) / P = survival, by bisection on log β.

    ESS/P falls from F/P (F = number of finite ℓ) at β → 0 to (number of maxima)/P as β → ∞.
    If the target is below that range the nearest end is returned: a tiny β (uniform over the
    finite particles) when F/P ≤ survival, ``beta_max`` (or the β beyond which nothing changes)
    when even the largest β keeps ESS/P above it. Ties (all finite ℓ equal) give
    ``beta_max`` or 1.

    Bit-identical to :func:`anneal_beta_reference` (the plain bisection, BETA_ITERATIONS steps to
    BETA_TOLERANCE): the same path of midpoints runs in one compiled loop on a fast approximate
    ESS/P, every decision closer than BETA_DECISION_MARGIN to its threshold hands over to the
    reference, and β = e^c is taken with NumPy's exp as there.
    """
    ll = np.ascontiguousarray(loglik, dtype=np.float64).reshape(-1)
    P = ll.size
    d = np.empty(P)
    n, spread, gap, has_inf = _centred_finite(ll, d)
    if has_inf or n == 0 or spread == 0.0:
        return 1.0 if beta_max is None else float(beta_max)
    d = d[:n]
    lo = BETA_FLOOR / spread
    hi = BETA_CEIL_EXP / gap if beta_max is None else float(beta_max)
    if hi <= lo:
        return float(hi)
    status, x = _bisect_log_beta(d, P, float(survival), float(lo), float(hi), float(np.log(lo)), float(np.log(hi)),
                                 BETA_ITERATIONS, BETA_TOLERANCE, BETA_DECISION_MARGIN, np.empty(n))
    if status == 1:
        return float(hi)
    if status == 2:
        return float(lo)
    if status == 4:
        return anneal_beta_reference(ll, survival, beta_max)
    return float(np.exp(np.float64(x)))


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
        #: wall seconds per stage of the steps so far (see :meth:`step`)
        self.seconds = dict.fromkeys(ANNEAL_STAGES, 0.0)

    def step(self, particles: Particles, loglik: LogLik, rng) -> tuple[Particles, FrameSummary]:
        """propagate; for l = 0..L-1: [diffuse(shrink^l)], weight by p(y|x)^β_l, resample.

        Wall seconds accumulate in ``self.seconds`` under "dynamics" (propagate + diffuse),
        "likelihood" (the ``loglik`` calls), "beta" (β and the tempered weights) and "resample"
        (resampling, the state copies and the estimate).
        """
        sec = self.seconds
        clock = time.perf_counter
        t0 = clock()
        if particles.weights.ESS < particles.P * (1.0 - 1e-12):
            particles, _ = self.resample(particles.state, particles.weights, rng, force=True)
        t1 = clock()
        state = self.generate(particles, rng)
        t2 = clock()
        sec["resample"] += t1 - t0
        sec["dynamics"] += t2 - t1
        betas, layer_ess = [], []
        log_mean, degenerate = -np.inf, False
        for layer in range(self.layers):
            t0 = clock()
            if layer > 0:
                state = dict(self.dynamics.diffuse(state, self.shrink ** layer, rng))
            t1 = clock()
            ll = _loglik(loglik, state["poses"])
            t2 = clock()
            if layer == 0:
                log_mean = Weights(ll).log_mean
            beta = self._beta(ll, self.survival, self.beta_max)
            with np.errstate(invalid="ignore"):
                weights = Weights(beta * ll)
            betas.append(beta)
            layer_ess.append(weights.ESS)
            degenerate = weights.degenerate
            t3 = clock()
            if layer < self.layers - 1:
                state = take(state, self._resample(weights.W, weights.P, rng))
            sec["dynamics"] += t1 - t0
            sec["likelihood"] += t2 - t1
            sec["beta"] += t3 - t2
            sec["resample"] += clock() - t3
        t0 = clock()
        estimate = self.estimate(state, weights)
        weighted = Particles(state, weights)
        particles, _ = self.resample(state, weights, rng, force=True)
        sec["resample"] += clock() - t0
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
    from ..errors import InputError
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
