"""CD-M learning of the CRBM and the imCRBM (paper §3.1, §4.1, Appendix steps 1–9).

One iteration for a window (h, x⁺), with k the active component (notation of
:mod:`fasttrack.models.kernels`)::

    1. k⁺ ~ p(q | x⁺, h) at τ            (labelled: k⁺ = the window's label; K = 1: k⁺ = 0)
    2. z⁺ ~ p_{k⁺}(z | x⁺, h)             (sampled)
    3. positive statistics with p_{k⁺}(z | x⁺, h)
    4. x⁻ = E_k[x | z, h]                 (mean field, paper footnote 2; k = the component of z)
    5. k⁻ ~ p(q | x⁻, h) at τ
    6. z⁻ ~ p_{k⁻}(z | x⁻, h)
    7. steps 4–6 M − 1 more times (CD-M); the last z⁻ is not needed
    8. negative statistics with p_{k⁻}(z | x⁻, h)
    9. update the parameters of k⁺ and k⁻

Statistics (summed over the mini-batch, each window adding its positive terms to k⁺ and
subtracting its negative ones from k⁻; p are hidden probabilities, r = x − ĉ_k for
``gradient: exact`` or x for ``gradient: code``)::

    ΔW_k ∝ Σ x pᵀ    ΔB_k ∝ Σ h pᵀ    ΔDh_k ∝ Σ p    ΔC_k ∝ Σ r    ΔA_k ∝ Σ h rᵀ

and the update, with batch size n, rate ε (ε_A for A), momentum μ and decay λ on W, A, B::

    Δθ ← μ Δθ + ε (g/n − λ θ);   θ ← θ + Δθ

Mini-batches are windows in a fresh random order every epoch. The CD chain (steps 1–8) runs in
one of two implementations with identical random numbers (counter-based, one key per window):
``fused`` — a parallel Numba kernel over blocks of windows (:func:`_cd_fused`; every component's
hidden inputs of a block in one pass over the concatenated weights, see
:mod:`fasttrack.models.kernels`); ``blas`` — per Gibbs step one OpenBLAS GEMM for the hidden inputs
of the whole mini-batch and every component, (B, D) @ (D, K·H), then a serial Numba pass over the
windows with the fused kernel's helpers (:func:`_cd_blas`, :func:`_gibbs_rows`; no parallel region).
The two differ only in the rounding of the hidden inputs (the GEMM's blocking and FMA): they take the
same decisions unless a uniform falls within rounding of its probability and then agree to ~1e-15,
not bit for bit, so the faster one is not picked per shape behind the default. On one
thread ``blas`` is 1.1–1.2× faster (D = 40, H = 100, batch 100, CPU time); ``fused`` also uses the
other cores. The statistics are then summed by GEMMs grouped per component (:func:`gradients`).
"""
from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np
from numba import prange

from .._jit import njit, pjit
from ..errors import InputError, RunError
from . import kernels as kn
from .params import DECAYED, NAMES, Params, init_params, single_blas_thread
from .settings import ModelSettings

KERNELS = ("fused", "blas")


# ----------------------------------------------------------------------------------------------
# the CD-M chain: fused kernel
# ----------------------------------------------------------------------------------------------

@pjit
def _cd_fused(X, hA, hB, C, Dh, W, Wt, Wc, labels, keys, M, tau, nblk, kpos, ppos, xneg, kneg, pneg, cpos, cneg):
    """Steps 1–8 for every window, in nblk = kn.n_blocks(B) blocks (parallel over blocks; a block writes
    only its own rows of the outputs, and every window's numbers depend on its key alone, so any nblk
    gives the same result). hA, hB from kn.history_products, Dh flattened (K·H,), Wc = kn.concat_weights(W),
    Wt = W_kᵀ (K, H, D); cpos, cneg receive ĉ of k⁺ and of k⁻."""
    B = X.shape[0]
    K, D, H = W.shape
    NB = (B + nblk - 1) // nblk
    free = np.full(NB, -1, np.int64)
    for blk in prange(nblk):
        b0 = kn.block_start(blk, B, nblk)
        nb = kn.block_start(blk + 1, B, nblk) - b0
        ch = np.empty((NB, K, D))
        dh = np.empty((NB, K * H))
        a = np.empty((NB, K * H))
        e = np.empty((NB, K * H))
        F = np.empty((NB, K))
        idx = np.empty((NB, H), np.int32)
        na = np.empty(NB, np.int64)
        ks = np.empty(NB, np.int64)
        xs = xneg[b0:b0 + nb]
        kb = keys[b0:b0 + nb]
        kn.history_block(hA, hB, C, Dh, b0, nb, ch, dh)
        # steps 1-3: positive phase (component fixed to the label where labels >= 0)
        kn.block_components(X[b0:b0 + nb], nb, ch, dh, W, Wc, a, e, F, tau, kb, 0, labels[b0:b0 + nb], ks)
        for q in range(nb):
            k = ks[q]
            kpos[b0 + q] = k
            cpos[b0 + q] = ch[q, k]
            na[q] = kn.probs_and_sample(a[q], e[q], k * H, H, ppos[b0 + q], kb[q], 1, idx[q])
        # steps 4-7: M alternations
        for m in range(1, M + 1):
            c = m * (H + 1)
            for q in range(nb):
                k = ks[q]
                kn.visible_mean(ch[q, k], Wt[k], idx[q], na[q], xs[q])
            kn.block_components(xs, nb, ch, dh, W, Wc, a, e, F, tau, kb, c, free, ks)
            for q in range(nb):
                k = ks[q]
                if m < M:
                    na[q] = kn.probs_and_sample(a[q], e[q], k * H, H, pneg[b0 + q], kb[q], c + 1, idx[q])
                else:
                    kn.hidden_probs(a[q], e[q], k * H, H, pneg[b0 + q])
        for q in range(nb):
            kneg[b0 + q] = ks[q]
            cneg[b0 + q] = ch[q, ks[q]]


# ----------------------------------------------------------------------------------------------
# the CD-M chain: one BLAS GEMM per Gibbs step over the mini-batch
# ----------------------------------------------------------------------------------------------

@njit
def _gibbs_rows(a, dh, x, chat, Wt, keys, c, tau, fixed, ks, e, F, prob, idx, sample):
    """The rest of one Gibbs step after the GEMM a = x W_cat, window by window (serial, no parallel region):
    a[b] += d̂[b]; the component ks[b] (``fixed[b]`` if ≥ 0, 0 if K = 1, else a draw at counter c from
    F); prob[b] = p(z | x, h, k); if ``sample``: z with counters c + 1 + j (into idx[b]) and the mean-field
    visible x[b] = ĉ_k + W_k z. The same helpers and numbers as the fused kernel, whose hidden inputs
    differ from the GEMM's only by rounding."""
    B, KH = a.shape
    K, H, D = Wt.shape
    for b in range(B):
        ab = a[b]
        db = dh[b]
        for j in range(KH):
            ab[j] += db[j]
        eb = e[b]
        if K == 1:
            k = 0
            kn.exp_neg_abs(ab, 0, H, eb)
        elif fixed[b] >= 0:
            k = fixed[b]
            kn.exp_neg_abs(ab, k * H, (k + 1) * H, eb)
        else:
            kn.exp_neg_abs(ab, 0, KH, eb)
            Fb = F[b]
            for kk in range(K):
                Fb[kk] = kn.half_sq_dist(x[b], chat[b, kk]) - kn.softplus_sum(ab, eb, kk * H, (kk + 1) * H)
            k = kn.draw_component(Fb, tau, kn.uniform(keys[b], c))
        ks[b] = k
        if sample:
            n = kn.probs_and_sample(ab, eb, k * H, H, prob[b], keys[b], c + 1, idx[b])
            kn.visible_mean(chat[b, k], Wt[k], idx[b], n, x[b])
        else:
            kn.hidden_probs(ab, eb, k * H, H, prob[b])


def _cd_blas(params: Params, X, Hh, labels, keys, M, tau, Wt, kpos, ppos, xneg, kneg, pneg):
    """Steps 1–8 with the hidden inputs of every window and component as one GEMM per Gibbs step,
    (B, D) @ (D, K·H) with OpenBLAS, and the rest in :func:`_gibbs_rows`. Fills the outputs; returns
    ĉ (B, K, D) (a :func:`~fasttrack.models.kernels.workspace` array)."""
    B = X.shape[0]
    K, D, H = params.W.shape
    Wc = kn.concat_weights(params.W)
    hA, hB = kn.history_products(params, Hh, reuse=True)
    ch = kn.workspace("blas_chat", (B, K, D))
    dh = kn.workspace("blas_dhat", (B, K * H))
    kn.history_block(hA, hB, params.C, params.Dh.reshape(-1), 0, B, ch, dh)
    a = kn.workspace("blas_a", (B, K * H))
    e = kn.workspace("blas_e", (B, K * H))
    F = np.empty((B, K))
    idx = np.empty((B, H), np.int32)
    free = np.full(B, -1, np.int64)
    np.matmul(X, Wc, out=a)                                # step 1: a = x⁺ W_cat (+ d̂ in _gibbs_rows)
    xneg[...] = X
    _gibbs_rows(a, dh, xneg, ch, Wt, keys, 0, tau, labels, kpos, e, F, ppos, idx, True)
    for m in range(1, M + 1):                              # steps 4-7: xneg holds the mean-field visible
        np.matmul(xneg, Wc, out=a)
        _gibbs_rows(a, dh, xneg, ch, Wt, keys, m * (H + 1), tau, free, kneg, e, F, pneg, idx, m < M)
    return ch


# ----------------------------------------------------------------------------------------------
# statistics and update
# ----------------------------------------------------------------------------------------------

@dataclass
class CDStats:
    """What steps 1–8 leave for the update: components, hidden probabilities and the reconstruction."""
    kpos: np.ndarray    # (B,) int64
    ppos: np.ndarray    # (B,H) p(z|x⁺) under k⁺
    xneg: np.ndarray    # (B,D) x⁻ after M steps
    kneg: np.ndarray    # (B,) int64
    pneg: np.ndarray    # (B,H) p(z|x⁻) under k⁻
    cpos: np.ndarray    # (B,D) ĉ of k⁺ (for the exact C/A gradient)
    cneg: np.ndarray    # (B,D) ĉ of k⁻

    def recon_error(self, X) -> float:
        """Σ_b ‖x⁺_b − x⁻_b‖² over the mini-batch."""
        return float(np.sum((X - self.xneg) ** 2))


def cd_statistics(params: Params, X, Hh, labels, keys, cd_steps: int, tau: float,
                  kernel: str = "fused", Wt=None) -> CDStats:
    """Run steps 1–8 of CD-M for a mini-batch (X (B,D), Hh (B,N·D), labels (B,) with −1 = sample).

    ``keys`` (B,) uint64 select the counter-based random numbers; both kernels use the same ones.
    """
    X = np.ascontiguousarray(X, dtype=np.float64)
    Hh = np.ascontiguousarray(Hh, dtype=np.float64)
    labels = np.ascontiguousarray(labels, dtype=np.int64)
    keys = np.ascontiguousarray(keys, dtype=np.uint64)
    B = X.shape[0]
    K, D, H = params.W.shape
    M = int(cd_steps)
    if X.shape != (B, D) or Hh.shape != (B, params.A.shape[1]) or labels.shape != (B,) or keys.shape != (B,):
        raise ValueError(f"cd_statistics: shapes X {X.shape}, H {Hh.shape}, labels {labels.shape}, keys "
                         f"{keys.shape} do not fit B={B}, D={D}, N*D={params.A.shape[1]}")
    if B and labels.max() >= K:
        raise ValueError(f"cd_statistics: labels must be < K={K} (or -1 to sample), got {labels.max()}")
    if M < 1:
        raise ValueError(f"cd_statistics: cd_steps must be >= 1, got {M}")
    if kernel not in KERNELS:
        raise ValueError(f"cd_statistics: kernel must be one of {KERNELS}, got {kernel!r}")
    kpos = np.empty(B, np.int64)
    kneg = np.empty(B, np.int64)
    ppos = np.empty((B, H))
    pneg = np.empty((B, H))
    xneg = np.empty((B, D))
    cpos = np.empty((B, D))
    cneg = np.empty((B, D))
    Wt = params.Wt() if Wt is None else Wt
    if B and kernel == "fused":
        hA, hB = kn.history_products(params, Hh, reuse=True)
        _cd_fused(X, hA, hB, params.C, params.Dh.reshape(K * H), params.W, Wt, kn.concat_weights(params.W), labels,
                  keys, M, float(tau), kn.n_blocks(B), kpos, ppos, xneg, kneg, pneg, cpos, cneg)
    elif B:
        chat = _cd_blas(params, X, Hh, labels, keys, M, float(tau), Wt, kpos, ppos, xneg, kneg, pneg)
        rows = np.arange(B)
        cpos[...], cneg[...] = chat[rows, kpos], chat[rows, kneg]
    return CDStats(kpos, ppos, xneg, kneg, pneg, cpos, cneg)


def gradients(params: Params, X, Hh, st: CDStats, gradient: str = "exact") -> Params:
    """Positive minus negative statistics summed per component (GEMMs over the rows of each component).

    W needs both phases' visibles; B, Dh, C and A multiply the history (or 1), which both phases of a
    window share, so a window with k⁺ = k⁻ adds one merged row (p⁺ − p⁻, r⁺ − r⁻) to them instead of
    two (every window for K = 1: half the history GEMMs).
    """
    K = params.K
    if gradient == "exact":
        Rp, Rn = X - st.cpos, st.xneg - st.cneg
    elif gradient == "code":
        Rp, Rn = X, st.xneg
    else:
        raise ValueError(f"gradients: gradient must be 'exact' or 'code', got {gradient!r}")
    g = params.zeros_like()
    if K == 1:
        Pm, Rm = st.ppos - st.pneg, Rp - Rn
        g.W[0] = X.T @ st.ppos - st.xneg.T @ st.pneg
        g.B[0] = Hh.T @ Pm
        g.Dh[0] = Pm.sum(axis=0)
        g.C[0] = Rm.sum(axis=0)
        g.A[0] = Hh.T @ Rm
        return g
    Y = np.concatenate([X, st.xneg])                       # visible of both phases
    P = np.concatenate([st.ppos, -st.pneg])                # signed hidden probabilities
    same = st.kpos == st.kneg                              # history rows: merged where k⁺ = k⁻
    other = np.flatnonzero(~same)
    Ph = np.concatenate([np.where(same[:, None], st.ppos - st.pneg, st.ppos), -st.pneg[other]])
    Rh = np.concatenate([np.where(same[:, None], Rp - Rn, Rp), -Rn[other]])
    Hs = np.concatenate([Hh, Hh[other]])

    def groups(comp):
        order = np.argsort(comp, kind="stable")
        bounds = np.searchsorted(comp[order], np.arange(K + 1))
        return [(k, order[bounds[k]:bounds[k + 1]]) for k in range(K) if bounds[k + 1] > bounds[k]]

    for k, sel in groups(np.concatenate([st.kpos, st.kneg])):
        g.W[k] = Y[sel].T @ P[sel]
    for k, sel in groups(np.concatenate([st.kpos, st.kneg[other]])):
        h, p, r = Hs[sel], Ph[sel], Rh[sel]
        g.B[k] = h.T @ p
        g.Dh[k] = p.sum(axis=0)
        g.C[k] = r.sum(axis=0)
        g.A[k] = h.T @ r
    return g


def component_shares(st: CDStats, K: int) -> np.ndarray:
    """n_k = ½ (n⁺_k + n⁻_k) (K,): the windows of the mini-batch whose positive / negative phase
    the component k took, averaged over the two phases."""
    return 0.5 * (np.bincount(st.kpos, minlength=K) + np.bincount(st.kneg, minlength=K)).astype(np.float64)


def normalise_per_component(g: Params, st: CDStats, n: int) -> None:
    """``component_norm: own`` (a departure from the paper, which divides every component's statistics
    by the batch size n): g_k ← g_k · n / n_k, so that the update of component k is its statistics
    over its own share n_k of the batch (:func:`component_shares`; components with n_k = 0 have no
    statistics and are left alone). In place."""
    nk = component_shares(st, g.K)
    scale = np.where(nk > 0, n / np.maximum(nk, 1e-300), 1.0)
    for name in NAMES:
        arr = getattr(g, name)
        arr *= scale.reshape((-1,) + (1,) * (arr.ndim - 1))


@njit
def _momentum_step(theta, vel, grad, inv_n, lr, momentum, decay):
    """vel ← μ vel + ε (g/n − λ θ); θ ← θ + vel (flat arrays, in place)."""
    for i in range(theta.shape[0]):
        v = momentum * vel[i] + lr * (grad[i] * inv_n - decay * theta[i])
        vel[i] = v
        theta[i] += v


@njit
def _momentum_steps(thetas, vels, grads, lrs, decays, inv_n, momentum):
    """:func:`_momentum_step` for every parameter array (tuples of flat arrays and of their ε, λ): one call."""
    for a in range(len(thetas)):
        _momentum_step(thetas[a], vels[a], grads[a], inv_n, lrs[a], momentum, decays[a])


def apply_update(params: Params, velocity: Params, grads: Params, n: int, lr: float, lr_A: float,
                 momentum: float, weight_decay: float) -> None:
    """Step 9 with momentum and decay (in place); see the module docstring."""
    flat = [tuple(getattr(obj, name).reshape(-1) for name in NAMES) for obj in (params, velocity, grads)]
    lrs = tuple(float(lr_A if name == "A" else lr) for name in NAMES)
    decays = tuple(float(weight_decay if name in DECAYED else 0.0) for name in NAMES)
    _momentum_steps(*flat, lrs, decays, 1.0 / n, float(momentum))


def draw_keys(rng: np.random.Generator, n: int) -> np.ndarray:
    """n independent uint64 keys for the counter-based generator."""
    return rng.integers(0, 2 ** 64, size=n, dtype=np.uint64)


def train_step(params: Params, velocity: Params, X, Hh, labels, rng, s: ModelSettings, momentum: float,
               Wt=None) -> float:
    """One mini-batch: keys, (history noise), steps 1–9. Returns Σ‖x⁺ − x⁻‖² of the batch."""
    keys = draw_keys(rng, X.shape[0])
    if s.history_noise > 0:
        Hh = Hh + s.history_noise * rng.standard_normal(Hh.shape)
    with single_blas_thread():           # threaded OpenBLAS starves the fused kernel's workers
        st = cd_statistics(params, X, Hh, labels, keys, s.cd_steps, s.tau, s.kernel, Wt=Wt)
        g = gradients(params, X, Hh, st, s.gradient)
        if s.component_norm == "own" and params.K > 1:
            normalise_per_component(g, st, X.shape[0])
        apply_update(params, velocity, g, X.shape[0], s.lr, s.lr_A, momentum, s.weight_decay)
    return st.recon_error(X)


# ----------------------------------------------------------------------------------------------
# the training loop
# ----------------------------------------------------------------------------------------------

@dataclass
class TrainState:
    """Everything needed to continue a run exactly: parameters, momentum, epoch, generator state."""
    params: Params
    velocity: Params
    epoch: int = 0                                  # epochs completed
    recon: list = field(default_factory=list)      # mean ‖x⁺ − x⁻‖² per window, per epoch
    rng_state: Optional[dict] = None               # numpy bit generator state after `epoch` epochs
    seconds: float = 0.0

    def copy(self) -> "TrainState":
        return TrainState(self.params.copy(), self.velocity.copy(), self.epoch, list(self.recon),
                          None if self.rng_state is None else json.loads(json.dumps(self.rng_state)),
                          self.seconds)


@dataclass(frozen=True)
class TrainProgress:
    """Passed to ``progress`` after every epoch; ``str()`` is the one-line display."""
    epoch: int
    epochs: int
    recon: float
    seconds: float
    eta: float
    cases_per_s: float

    def __str__(self):
        return (f"epoch {self.epoch}/{self.epochs}  recon {self.recon:.4g}  "
                f"{self.cases_per_s:,.0f} cases/s  elapsed {_hms(self.seconds)}  left {_hms(self.eta)}")


def _hms(s: float) -> str:
    s = int(round(max(s, 0.0)))
    return f"{s // 3600:d}:{s // 60 % 60:02d}:{s % 60:02d}"


class DivergenceError(RunError):
    """Training diverged; ``epoch`` is the first bad epoch and ``last_good`` the state before it."""

    def __init__(self, message: str, epoch: int, last_good: TrainState):
        super().__init__(message)
        self.epoch = epoch
        self.last_good = last_good


def resolve_labels(settings: ModelSettings, labels, label_names, n: int):
    """(labels (n,) int64 with −1 = sample the positive component, component names (K,))."""
    K = settings.components
    names = None
    if labels is not None:
        labels = np.asarray(labels)
        if labels.shape != (n,):
            raise InputError(f"training labels: expected one label per window ({n}), got shape {labels.shape}")
        if labels.dtype.kind in "OUS":
            names = tuple(label_names) if label_names is not None else tuple(dict.fromkeys(labels.tolist()))
            lookup = {v: i for i, v in enumerate(names)}
            missing = sorted(set(labels.tolist()) - set(lookup))
            if missing:
                raise InputError(f"training labels {missing} are not among the label names {list(names)}")
            labels = np.array([lookup[v] for v in labels.tolist()], dtype=np.int64)
        else:
            labels = labels.astype(np.int64)
            names = tuple(label_names) if label_names is not None else tuple(
                f"label{i}" for i in range(int(labels.max()) + 1 if n else 0))
    if not settings.labelled:
        return np.full(n, -1, dtype=np.int64), tuple(f"q{k}" for k in range(K))
    if labels is None:
        raise InputError("model.labelled is true but the training windows have no activity labels; "
                         "label the takes (data.train[].label) or set model.labelled: false")
    if len(names) > K:
        raise InputError(f"model.labelled: {len(names)} activity labels ({', '.join(names)}) need at least "
                         f"{len(names)} components; set model.components >= {len(names)}")
    if n and (labels.min() < 0 or labels.max() >= K):
        raise InputError(f"training labels must lie in 0..{K - 1}, got {labels.min()}..{labels.max()}")
    return labels, tuple(names) + tuple(f"q{k}" for k in range(len(names), K))


def _check_data(X, H, order: int):
    X = np.ascontiguousarray(X, dtype=np.float64)
    H = np.ascontiguousarray(H, dtype=np.float64)
    if X.ndim != 2 or X.shape[0] == 0:
        raise InputError(f"training data: expected windows X of shape (n >= 1, D), got {X.shape}")
    n, D = X.shape
    if H.shape != (n, order * D):
        raise InputError(f"training data: history must have shape ({n}, order*D = {order * D}) for model.order "
                         f"{order}, got {H.shape}")
    for name, arr in (("X", X), ("H", H)):
        bad = np.flatnonzero(~np.isfinite(arr).all(axis=1))
        if bad.size:
            raise InputError(f"training data: window {int(bad[0])} of {name} holds NaN or inf; clean the takes")
    return X, H


def train(settings: ModelSettings, X, H, labels=None, rng: Optional[np.random.Generator] = None,
          progress: Optional[Callable] = None, *, label_names=None, normalizer=None, state: TrainState = None,
          checkpoint: Optional[Callable] = None, config_text: str = ""):
    """Train a CRBM (K = 1) or imCRBM on windows X (n,D), H (n,N·D) by CD-M; returns a MotionModel.

    ``labels`` (n,) activity labels (ints or strings; used when ``settings.labelled``), ``rng`` the
    generator of everything random (seeded from ``settings.seed`` when None), ``progress(info)``
    is called after every epoch with a :class:`TrainProgress`, ``checkpoint(model, state)`` every
    ``settings.checkpoint_every`` epochs and, with the last good state, before a
    :class:`DivergenceError` is raised or a KeyboardInterrupt is passed on. ``state`` continues an interrupted run (its generator state included).
    """
    from .model import MotionModel
    s = settings
    if s.kernel not in KERNELS:
        raise InputError(f"model.kernel: {s.kernel!r}; choose one of {', '.join(KERNELS)}")
    X, H = _check_data(X, H, s.order)
    n, D = X.shape
    lab, names = resolve_labels(s, labels, label_names, n)
    if rng is None:
        rng = np.random.default_rng(s.seed)

    if state is None:
        p0 = init_params(s.components, D, s.hidden, s.order, rng, s.init_scale, s.bias_init_scale)
        state = TrainState(p0, p0.zeros_like(), 0, [], rng.bit_generator.state, 0.0)
    else:
        P = state.params
        if (P.K, P.D, P.H, P.order) != (s.components, D, s.hidden, s.order):
            raise InputError(f"resume: the checkpoint has K={P.K}, D={P.D}, H={P.H}, order {P.order} but the "
                             f"settings and data ask for K={s.components}, D={D}, H={s.hidden}, order {s.order}; "
                             f"start afresh without --resume")
        state = state.copy()
        if state.rng_state is not None:
            rng.bit_generator.state = state.rng_state

    def make_model(st: TrainState):
        return MotionModel(st.params.copy(), settings=s, normalizer=normalizer, labels=names,
                           config_text=config_text, recon=np.array(st.recon, dtype=np.float64))

    params, velocity = state.params, state.velocity
    last_good = state.copy()
    first = state.recon[0] if state.recon else None
    t_start = time.perf_counter() - state.seconds
    done_before = state.epoch
    for epoch in range(state.epoch, s.epochs):
        t0 = time.perf_counter()
        perm = rng.permutation(n)
        mom = 0.0 if epoch < s.warmup_epochs else s.momentum
        total = 0.0
        try:
            for b0 in range(0, n, s.batch):
                idx = perm[b0:b0 + s.batch]
                total += train_step(params, velocity, X[idx], H[idx], lab[idx], rng, s, mom)
                if not math.isfinite(total):
                    break
        except KeyboardInterrupt:           # keep what the completed epochs learned
            if checkpoint is not None:
                checkpoint(make_model(last_good), last_good)
            raise
        recon = total / n
        bad = not math.isfinite(recon) or not params.is_finite()
        if not bad and first is not None and recon > s.divergence * first:
            bad = True
        if bad:
            why = "is not finite" if not math.isfinite(recon) or not params.is_finite() else \
                f"{recon:.3g} exceeds {s.divergence:g} × the first epoch's {first:.3g}"
            if checkpoint is not None:
                checkpoint(make_model(last_good), last_good)
            raise DivergenceError(
                f"training diverged at epoch {epoch + 1}: the reconstruction error {why}; lower model.lr "
                f"(now {s.lr:g}) or model.lr_A (now {s.lr_A:g}); the last good parameters are those of epoch "
                f"{last_good.epoch}" + (" (saved to the checkpoint)" if checkpoint is not None else ""),
                epoch + 1, last_good)
        if first is None:
            first = recon
        state.recon.append(recon)
        state.epoch = epoch + 1
        state.rng_state = rng.bit_generator.state
        state.seconds = time.perf_counter() - t_start
        last_good = state.copy()
        if progress is not None:
            dt = time.perf_counter() - t0
            rate = state.seconds / max(state.epoch - done_before, 1)
            progress(TrainProgress(state.epoch, s.epochs, recon, state.seconds, rate * (s.epochs - state.epoch),
                                   n / max(dt, 1e-12)))
        if checkpoint is not None and s.checkpoint_every and state.epoch % s.checkpoint_every == 0 \
                and state.epoch < s.epochs:
            checkpoint(make_model(state), state)
    return make_model(state)


# ----------------------------------------------------------------------------------------------
# training from a config (``fasttrack train`` and the experiment runner)
# ----------------------------------------------------------------------------------------------

def training_data(cfg, settings: ModelSettings):
    """(X, H, labels, label_names, normalizer) of ``cfg.data.train`` via fasttrack.motion.datasets."""
    from ..motion import datasets   # lazy: the mocap stack is only needed here
    return datasets.training_set(cfg.data, settings.order)


def throttle(fn: Callable, every_s: float = 2.0) -> Callable:
    """``fn(str(info))`` at most every ``every_s`` seconds, and always for the first and last epoch."""
    last = [-math.inf]

    def call(info):
        now = time.perf_counter()
        final = getattr(info, "epoch", 0) == getattr(info, "epochs", -1) or getattr(info, "epoch", 0) == 1
        if final or now - last[0] >= every_s:
            last[0] = now
            fn(str(info))
    return call


def checkpoint_path(model_path) -> Path:
    """``checkpoint.h5`` beside ``model.h5`` (``<stem>.checkpoint.h5`` beside any other name)."""
    p = Path(model_path)
    return p.with_name(p.stem + ".checkpoint.h5") if p.name != "model.h5" else p.with_name("checkpoint.h5")


def train_from_data(cfg, settings: ModelSettings, path, progress: Optional[Callable] = None,
                    resume: bool = False, rng: Optional[np.random.Generator] = None):
    """Train on ``cfg.data.train`` with ``settings`` and write the model to ``path`` (atomically).

    Checkpoints go to ``checkpoint.h5`` beside ``model.h5`` (``<stem>.checkpoint.h5`` for other names);
    ``resume`` continues from it. ``progress`` receives display strings (throttled). Returns the model.
    """
    from ..config import dump_config
    from .io import load_checkpoint, save_checkpoint, save_model
    X, H, labels, names, norm = training_data(cfg, settings)
    ck = checkpoint_path(path)
    state = None
    if resume:
        if not ck.is_file():
            raise InputError(f"{ck}: no checkpoint to resume from; run without --resume")
        _, state = load_checkpoint(ck)
    if rng is None:
        rng = np.random.default_rng(cfg.seed if settings.seed is None else settings.seed)
    text = dump_config(dataclasses.replace(cfg, model=settings))
    try:
        model = train(settings, X, H, labels, rng, throttle(progress) if progress else None, label_names=names,
                      normalizer=norm, state=state, config_text=text,
                      checkpoint=lambda m, st: save_checkpoint(ck, m, st))
    except DivergenceError as e:
        raise DivergenceError(f"{e}: {ck} (continue from it with --resume after lowering the rates)",
                              e.epoch, e.last_good) from None
    save_model(model, path)
    return model
