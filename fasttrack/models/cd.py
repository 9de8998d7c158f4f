"""The CD-M step of the CRBM and the imCRBM: the Gibbs chain, its statistics, the gradients and the
momentum update of one mini-batch (paper §3.1, §4.1, Appendix steps 1–9; the algorithm and the
two implementations are described in :mod:`fasttrack.models.train`, which runs the epochs).

* :func:`_cd_fused` — the parallel Numba kernel of the chain over blocks of windows;
* :func:`_cd_blas`, :func:`_gibbs_rows` — one GEMM per Gibbs step over the mini-batch, then a
  serial Numba pass with the fused kernel's helpers;
* :func:`cd_statistics` → :class:`CDStats`; :func:`gradients`, :func:`normalise_per_component`,
  :func:`apply_update`; :func:`train_step` is the three of them on one mini-batch.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import prange

from .._jit import njit, pjit
from . import kernels as kn
from .params import DECAYED, NAMES, Params, single_blas_thread
from .settings import ModelSettings


KERNELS = ("fused", "blas")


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
