"""Predictive sampling from a CRBM / imCRBM: one step (tracking) and roll-outs (synthesis).

Given histories h_p (P, N·D) (z-scored invariant frames, newest first), :func:`predict` draws
x_p ~ p(x | h_p) approximately by G alternating Gibbs steps started at x = x_{t−1} = h_p[:D]
(paper §3.1 and §4.1)::

    x = x_{t−1} + s·ε,  ε ~ N(0, I)           (start noise s; Taylor's genmix: 0.01; default 0)
    repeat G times:   k ~ p(q | x, h) at τ      (skipped for K = 1; with ``component_draw: once``
                                                 only at the first step, then held)
                      z ~ p_k(z | x, h)
                      x = ĉ_k + W_k z           (mean field, as in learning)
    optionally, once: x = ĉ_k + W_k σ(a_k)      (final mean-field pass with the hidden
                                                 probabilities of the last step, genmix's)

and returns the last x and k. ε is drawn from the particle's key at counters
:data:`START_NOISE_COUNTER` + 2i, + 2i + 1 (Box–Muller), disjoint from the Gibbs steps' counters, so the
sample still depends on the key alone. The history terms ĉ_k = C_k + h A_k and d̂_k = Dh_k + h B_k are
computed once per particle (one GEMM each for h A, h B before the loop, the biases added per block);
the loop is one parallel Numba kernel over blocks of particles (:func:`_predict_kernel`) whose random
numbers are counter-based (one key per particle, counters of
:func:`fasttrack.models.kernels.step_counter`), so the result does not depend on the thread count;
in float64 (the default) it equals :func:`fasttrack.models.naive.predict` fed the same numbers. A
float32 kernel is available (``model.settings.precision``): the visible–hidden products, the exp
and the visible means run on twice the lanes (``fasttrack bench models`` prints both, and how often
their samples agree on the same random numbers).
:func:`generate` rolls the prediction forward T frames to synthesise motion.
"""
from __future__ import annotations

import numpy as np
from numba import prange

from .._jit import njit, pjit, schedule
from ..errors import InputError
from . import kernels as kn
from .params import Params, single_blas_thread


#: blocks of particles handed to a thread at a time (dynamic scheduling of :func:`_predict_kernel`'s
#: blocks: a thread that shares its core with another process takes fewer; any value, same result)
SCHEDULE_BLOCKS = 2
#: first counter of the start noise ε (Box–Muller pairs); far above every Gibbs step's counters
START_NOISE_COUNTER = 1 << 40


def start_noise(keys, D: int) -> np.ndarray:
    """ε (P, D) ~ N(0, I) from the particles' keys: ε_i = √(−2 ln(1 − u₁)) cos(2π u₂) with
    u₁, u₂ the uniforms at counters START_NOISE_COUNTER + 2i, + 2i + 1."""
    keys = np.asarray(keys, dtype=np.uint64)
    c = START_NOISE_COUNTER + 2 * np.arange(D, dtype=np.int64)
    u1 = kn.uniforms_numpy(keys[:, None], c[None, :])
    u2 = kn.uniforms_numpy(keys[:, None], c[None, :] + 1)
    return np.sqrt(-2.0 * np.log1p(-u1)) * np.cos(2.0 * np.pi * u2)


@pjit
def _predict_kernel(x0, hA, hB, C, Dh, W, Wt, Wc, keys, G, tau, final_mf, hold, nblk, x_out, comp_out):
    """G Gibbs alternations for every particle, in nblk = kn.n_blocks(P) blocks (parallel over blocks;
    a block writes only its own rows, and a particle's numbers depend on its key alone, so any nblk
    gives the same result). hA, hB (float64) from kn.history_products, C (K, D) and Dh flattened
    (K·H,) float64; x0, W, Wt = W_kᵀ (K, H, D), Wc = kn.concat_weights(W) and x_out in the kernel's dtype.
    ``final_mf``: the last step's visible mean uses the hidden probabilities instead of the sample.
    ``hold``: the component drawn at the first step is kept for the other G − 1 (their component
    uniforms are left unused), so those steps compute only that component's hidden input."""
    P = x0.shape[0]
    K, D, H = W.shape
    NB = (P + nblk - 1) // nblk
    free = np.full(NB, -1, np.int64)
    for blk in prange(nblk):
        p0 = kn.block_start(blk, P, nblk)
        nb = kn.block_start(blk + 1, P, nblk) - p0
        ch = np.empty((NB, K, D), W.dtype)
        dh = np.empty((NB, K * H), W.dtype)
        a = np.empty((NB, K * H), W.dtype)
        e = np.empty((NB, K * H), W.dtype)
        F = np.empty((NB, K))
        idx = np.empty(H, np.int32)
        prob = np.empty(H, W.dtype)
        ks = np.empty(NB, np.int64)
        held = np.full(NB, -1, np.int64)
        xs = x_out[p0:p0 + nb]
        kb = keys[p0:p0 + nb]
        kn.history_block(hA, hB, C, Dh, p0, nb, ch, dh)
        for q in range(nb):
            for i in range(D):
                xs[q, i] = x0[p0 + q, i]
        for g in range(G):
            c = g * (H + 1)
            kn.block_components(xs, nb, ch, dh, W, Wc, a, e, F, tau, kb, c, held if hold and g > 0 else free, ks)
            if hold and g == 0:
                for q in range(nb):
                    held[q] = ks[q]
            last_mf = final_mf and g == G - 1
            for q in range(nb):
                k = ks[q]
                if last_mf:
                    kn.hidden_probs(a[q], e[q], k * H, H, prob)
                    _probability_mean(ch[q, k], Wt[k], prob, xs[q])
                else:
                    n = kn.sample_hidden_from(a[q], e[q], k * H, H, kb[q], c + 1, idx)
                    kn.visible_mean(ch[q, k], Wt[k], idx, n, xs[q])
        for q in range(nb):
            comp_out[p0 + q] = ks[q]


@njit
def _probability_mean(chat_k, Wt_k, prob, x):
    """x = ĉ_k + W_k p = ĉ_k + Σ_j p_j (W_kᵀ)[j] (the final mean-field pass), j in order."""
    H, D = Wt_k.shape
    for i in range(D):
        x[i] = chat_k[i]
    for j in range(H):
        pj = prob[j]
        w = Wt_k[j]
        for i in range(D):
            x[i] += pj * w[i]


PRECISIONS = ("float64", "float32")
#: ``model.component_draw``: the component drawn at every Gibbs step (Taylor's genmix, the paper) or once,
#: at the first step, and held (an option: K-fold less work per step for an imCRBM; the module docstring)
COMPONENT_DRAWS = ("step", "once")


def _kernel_arrays(model, precision: str):
    """(params, W, Wᵀ, W_cat) in the kernel's dtype (cached on a MotionModel)."""
    if isinstance(model, Params):
        W = model.W if precision == "float64" else model.W.astype(np.float32)
        return model, W, np.ascontiguousarray(W.transpose(0, 2, 1)), kn.concat_weights(W)
    W, Wt, Wc = model.kernel_weights(precision)
    return model.params, W, Wt, Wc


def predict_keys(model, hist_z, G: int, tau: float, keys, precision: str = "float64",
                 start_noise_std: float = 0.0, final_mean_field: bool = False, component_draw: str = "step"):
    """:func:`predict` with explicit per-particle keys (uint64, (P,)) instead of a generator."""
    if precision not in PRECISIONS:
        raise InputError(f"predict: precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    if component_draw not in COMPONENT_DRAWS:
        raise InputError(f"predict: component_draw must be one of {', '.join(COMPONENT_DRAWS)}, "
                         f"got {component_draw!r}")
    params, W, Wt, Wc = _kernel_arrays(model, precision)
    h = np.ascontiguousarray(hist_z, dtype=np.float64)
    if h.ndim != 2 or h.shape[1] != params.order * params.D:
        raise InputError(f"predict: history must have shape (P, order*D = {params.order * params.D}), "
                         f"got {np.shape(hist_z)}")
    if not np.all(np.isfinite(h)):
        raise InputError("predict: the history holds NaN or inf")
    if int(G) < 1:
        raise InputError(f"predict: G (Gibbs steps) must be >= 1, got {G}")
    if not float(tau) > 0:
        raise InputError(f"predict: tau must be > 0, got {tau}")
    if not float(start_noise_std) >= 0:
        raise InputError(f"predict: the start noise must be >= 0, got {start_noise_std}")
    P = h.shape[0]
    keys = np.ascontiguousarray(keys, dtype=np.uint64)
    if keys.shape != (P,):
        raise ValueError(f"predict_keys: keys must have shape ({P},), got {keys.shape}")
    dt = W.dtype
    x0 = h[:, :params.D]
    if start_noise_std > 0:
        x0 = x0 + float(start_noise_std) * start_noise(keys, params.D)
    x0 = np.ascontiguousarray(x0, dtype=dt)
    x = np.empty((P, params.D), dt)
    comp = np.empty(P, dtype=np.int64)
    if P:
        with single_blas_thread():                       # threaded, OpenBLAS starves the kernel's workers
            hA, hB = kn.history_products(params, h, reuse=True)     # float64 GEMMs (ĉ, d̂ in the kernel)
        with schedule(SCHEDULE_BLOCKS):
            _predict_kernel(x0, hA, hB, params.C, params.Dh.reshape(-1), W, Wt, Wc, keys, int(G), float(tau),
                            bool(final_mean_field), component_draw == "once", kn.n_blocks(P), x, comp)
    return x.astype(np.float64, copy=False), comp


def predict(model, hist_z, G: int, tau: float, rng: np.random.Generator, precision: str | None = None):
    """x_z (P,D) float64, comp (P,) int64: one predictive sample per history row of ``hist_z`` (P, N·D).

    ``model`` is a :class:`~fasttrack.models.model.MotionModel` (or bare :class:`Params`); G Gibbs
    alternations at component temperature ``tau`` (module docstring); ``rng`` draws one key per
    particle. ``precision`` of the kernel: ``float64`` (matches :func:`fasttrack.models.naive.predict`
    to rounding) or ``float32`` (decisions agree with float64 except where a uniform falls within
    ~1e-6 of its probability); default the model's ``settings.precision``, float64 for bare Params.
    The start noise, the final mean-field pass and the component draw are the model's
    ``settings.start_noise``, ``settings.final_mean_field`` and ``settings.component_draw`` (off /
    every step for bare Params).
    """
    bare = isinstance(model, Params)
    if precision is None:
        precision = "float64" if bare else model.settings.precision
    P = int(np.shape(hist_z)[0]) if np.ndim(hist_z) == 2 else 0
    keys = rng.integers(0, 2 ** 64, size=P, dtype=np.uint64)
    if bare:
        return predict_keys(model, hist_z, G, tau, keys, precision)
    return predict_keys(model, hist_z, G, tau, keys, precision, model.settings.start_noise,
                        model.settings.final_mean_field, model.settings.component_draw)


def generate(model, seed_hist_z, T: int, G: int, tau: float, rng: np.random.Generator,
             precision: str | None = None):
    """Roll out T frames: x_t ~ p(x | h_t), h_{t+1} = [x_t, h_t[:−D]]; returns (x (…,T,D), comp (…,T)).

    ``seed_hist_z`` is one history (N·D,) or P of them (P, N·D) (z-scored, newest first); the outputs
    have a leading P axis exactly when the seed does. Decode with the model's normalizer and
    :func:`fasttrack.motion.representation.from_invariant`.
    """
    params = model if isinstance(model, Params) else model.params
    seed = np.asarray(seed_hist_z, dtype=np.float64)
    single = seed.ndim == 1
    h = np.atleast_2d(seed).copy()
    D = params.D
    if h.shape[1] != params.order * D:
        raise InputError(f"generate: the seed history must have order*D = {params.order * D} values per row, "
                         f"got {h.shape[1]}")
    T = int(T)
    if T < 0:
        raise InputError(f"generate: frames must be >= 0, got {T}")
    xs = np.empty((h.shape[0], T, D))
    ks = np.empty((h.shape[0], T), dtype=np.int64)
    for t in range(T):
        x, k = predict(model, h, G, tau, rng, precision)
        xs[:, t], ks[:, t] = x, k
        h = np.concatenate([x, h[:, :-D]], axis=1) if params.order > 1 else x.copy()
    return (xs[0], ks[0]) if single else (xs, ks)
