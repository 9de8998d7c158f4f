"""Free energies and conditionals of the CRBM / imCRBM, vectorised over items (NumPy).

Notation as in :mod:`fasttrack.models.kernels`: for items p with visible x_p (D,) and history h_p
(N·D,), component k has ĉ_k = C_k + h A_k, d̂_k = Dh_k + h B_k and hidden input a_k = x W_k + d̂_k.
The energy of the imCRBM (Eq. 6) with component k active is::

    E(x, z, k | h) = ½‖x − ĉ_k‖² − zᵀ d̂_k − xᵀ W_k z

Summing out z gives the free energy (Eq. 15), stable through ``logaddexp``::

    F_k(x|h) = −log Σ_z exp(−E) = ½‖x − ĉ_k‖² − Σ_j softplus(a_kj)

and the conditionals used by Gibbs sampling: p(q=k|x,h) ∝ exp(−F_k/τ) (Eq. 16; τ = 1 is the
model's own posterior, τ > 1 the tempered one of learning), p(z_j=1|x,h,k) = σ(a_kj) (Eq. 3) and
x | z,h,k ~ N(ĉ_k + W_k z, I) (Eq. 4). These functions are the readable, exact forms; the hot loops
live in the Numba kernels of ``train`` and ``predict``.
"""
from __future__ import annotations

import numpy as np
from scipy.special import expit

from .params import Params


def softplus(a) -> np.ndarray:
    """softplus(a) = log(1 + exp(a)), stable for any a."""
    return np.logaddexp(0.0, a)


def _items(params: Params, x, hist):
    x = np.atleast_2d(np.asarray(x, dtype=np.float64))
    hist = np.atleast_2d(np.asarray(hist, dtype=np.float64))
    if x.shape[1] != params.D:
        raise ValueError(f"visible must be (P, {params.D}), got {x.shape}")
    if hist.shape[1] != params.order * params.D:
        raise ValueError(f"history must be (P, {params.order * params.D}), got {hist.shape}")
    if hist.shape[0] != x.shape[0]:
        hist = np.broadcast_to(hist, (x.shape[0], hist.shape[1]))
    return x, hist


def hidden_input(params: Params, x, dhat) -> np.ndarray:
    """a (P,K,H) = x W_k + d̂_k for every component."""
    return np.einsum("pi,kij->pkj", x, params.W) + dhat


def free_energy(params: Params, x, hist) -> np.ndarray:
    """F (P,K): F_k(x|h) = ½‖x − ĉ_k‖² − Σ_j softplus((x W_k)_j + d̂_kj)."""
    x, hist = _items(params, x, hist)
    chat, dhat = params.history_terms(hist)
    a = hidden_input(params, x, dhat)
    return 0.5 * np.sum((x[:, None, :] - chat) ** 2, axis=2) - np.sum(softplus(a), axis=2)


def component_posterior(params: Params, x, hist, tau: float = 1.0) -> np.ndarray:
    """p(q=k | x, h) (P,K) ∝ exp(−F_k/τ), normalised with the max subtracted."""
    F = free_energy(params, x, hist)
    logit = -F / float(tau)
    logit -= logit.max(axis=1, keepdims=True)
    w = np.exp(logit)
    return w / w.sum(axis=1, keepdims=True)


def _component_rows(arr, k):
    """arr (P,K,...) at component k (a scalar or a (P,) array)."""
    k = np.asarray(k, dtype=np.int64)
    if k.ndim == 0:
        return arr[:, int(k)]
    return arr[np.arange(arr.shape[0]), k]


def hidden_conditional(params: Params, x, hist, k) -> np.ndarray:
    """p(z_j = 1 | x, h, q = k) (P,H) = σ((x W_k)_j + d̂_kj); ``k`` a scalar or (P,)."""
    x, hist = _items(params, x, hist)
    _, dhat = params.history_terms(hist)
    return expit(_component_rows(hidden_input(params, x, dhat), k))


def visible_mean(params: Params, z, hist, k) -> np.ndarray:
    """E[x | z, h, q = k] (P,D) = ĉ_k + W_k z (the visible conditional is N(·, I))."""
    z = np.atleast_2d(np.asarray(z, dtype=np.float64))
    hist = np.atleast_2d(np.asarray(hist, dtype=np.float64))
    if hist.shape[0] != z.shape[0]:
        hist = np.broadcast_to(hist, (z.shape[0], hist.shape[1]))
    chat, _ = params.history_terms(hist)
    k = np.broadcast_to(np.asarray(k, dtype=np.int64), (z.shape[0],))
    return _component_rows(chat, k) + np.einsum("pij,pj->pi", params.W[k], z)


def energy(params: Params, x, z, hist, k) -> np.ndarray:
    """E(x, z, k | h) (P,) = ½‖x − ĉ_k‖² − zᵀd̂_k − xᵀW_k z (Eq. 6)."""
    x, hist = _items(params, x, hist)
    z = np.atleast_2d(np.asarray(z, dtype=np.float64))
    chat, dhat = params.history_terms(hist)
    k = np.broadcast_to(np.asarray(k, dtype=np.int64), (x.shape[0],))
    c, d = _component_rows(chat, k), _component_rows(dhat, k)
    return (0.5 * np.sum((x - c) ** 2, axis=1) - np.sum(z * d, axis=1)
            - np.einsum("pi,pij,pj->p", x, params.W[k], z))


def component_gaps(params: Params, hist) -> np.ndarray:
    """Δ_p = F_(2)(x_p|h_p) − F_(1)(x_p|h_p) ≥ 0 (n,): how much lower the preferred component's free
    energy is than the runner-up's at the start of a prediction's Gibbs chain, x_p = the newest frame
    of the history h_p (``hist[:, :D]``). Needs K ≥ 2 components."""
    hist = np.asarray(hist, dtype=np.float64)
    if params.W.shape[0] < 2:
        raise ValueError("component_gaps: a single CRBM has no runner-up component")
    F = np.sort(free_energy(params, hist[:, :params.D], hist), axis=1)
    return F[:, 1] - F[:, 0]


def share_temperature(gaps, share: float) -> float:
    """τ with exp(−median(Δ)/τ) = ``share``: at a typical history the runner-up component is drawn at
    the first Gibbs step with about that probability relative to the preferred one (Eq. 16 at τ),
    so about ``share`` of the particles can try another component in each frame."""
    if not 0.0 < share < 1.0:
        raise ValueError(f"share_temperature: share must lie in (0, 1), got {share}")
    g = float(np.median(np.asarray(gaps, dtype=np.float64)))
    return max(g, 1e-12) / float(np.log(1.0 / share))
