"""Plain NumPy references for the CRBM / imCRBM kernels, and exact inference for small models.

Nothing here is fast; everything is written to be obviously right, one item at a time, and is
what the Numba kernels and the BLAS path are tested against on the same random numbers
(``Uq``/``Uh`` from :func:`fasttrack.models.kernels.step_uniforms`).

Exact small models (H ≤ 12): with E(x,z,k|h) = ½‖x − ĉ_k‖² − zᵀd̂_k − xᵀW_k z the Gaussian
integral over x is closed-form, μ_kz = ĉ_k + W_k z::

    ∫ exp(−E) dx = (2π)^{D/2} exp(½‖μ_kz‖² − ½‖ĉ_k‖² + zᵀd̂_k)

so the log-partition log Z(h) and the exact conditional log-likelihood
log p(x|h) = log Σ_k exp(−F_k(x|h)) − log Z(h) follow from a sum over the K·2^H states.
"""
from __future__ import annotations

import itertools

import numpy as np
from scipy.special import expit, logsumexp

from .params import Params


def _sigmoid(a):
    return expit(a)


def _softplus(a):
    return np.logaddexp(0.0, a)


def _terms(params: Params, h):
    """ĉ (K,D), d̂ (K,H) for one history h (N·D,)."""
    chat = params.C + np.einsum("n,kni->ki", h, params.A)
    dhat = params.Dh + np.einsum("n,knj->kj", h, params.B)
    return chat, dhat


def _free_energies(params: Params, x, chat, dhat):
    F = np.empty(params.K)
    for k in range(params.K):
        a = x @ params.W[k] + dhat[k]
        F[k] = 0.5 * np.sum((x - chat[k]) ** 2) - np.sum(_softplus(a))
    return F


def draw_component(F, tau, u) -> int:
    """The kernels' rule: first k with u·Σw < Σ_{l≤k} w_l, w = exp(−(F − min F)/τ)."""
    w = np.exp(-(np.asarray(F) - np.min(F)) / tau)
    c = np.cumsum(w)
    hit = np.flatnonzero(u * c[-1] < c)
    return int(hit[0]) if hit.size else int(np.flatnonzero(w > 0)[-1])


# ----------------------------------------------------------------------------------------------
# CD-M statistics (Appendix steps 1–8) and the update (step 9)
# ----------------------------------------------------------------------------------------------

def cd_case(params: Params, x, h, label: int, uq, uh, M: int, tau: float):
    """One window: (k⁺, p(z|x⁺) (H,), x⁻ (D,), k⁻, p(z|x⁻) (H,)); uq (M+1,), uh (M+1, H)."""
    chat, dhat = _terms(params, h)
    K = params.K
    if label >= 0:
        k = int(label)                                        # labelled: positive component fixed
    elif K == 1:
        k = 0
    else:
        k = draw_component(_free_energies(params, x, chat, dhat), tau, uq[0])   # step 1
    kpos = k
    ppos = _sigmoid(x @ params.W[k] + dhat[k])                 # statistics of step 3
    z = (uh[0] < ppos).astype(np.float64)                      # step 2
    xm = x
    p = ppos
    for m in range(1, M + 1):
        xm = chat[k] + params.W[k] @ z                         # step 4, mean field
        if K > 1:
            k = draw_component(_free_energies(params, xm, chat, dhat), tau, uq[m])   # step 5
        p = _sigmoid(xm @ params.W[k] + dhat[k])
        if m < M:
            z = (uh[m] < p).astype(np.float64)                 # step 6
    return kpos, ppos, xm, k, p


def cd_statistics(params: Params, X, Hh, labels, Uq, Uh, M: int, tau: float):
    """:func:`cd_case` for every window: kpos (B,), ppos (B,H), xneg (B,D), kneg (B,), pneg (B,H)."""
    B = X.shape[0]
    out = [cd_case(params, X[b], Hh[b], int(labels[b]), Uq[b], Uh[b], M, tau) for b in range(B)]
    kpos = np.array([o[0] for o in out], dtype=np.int64)
    kneg = np.array([o[3] for o in out], dtype=np.int64)
    return kpos, np.array([o[1] for o in out]), np.array([o[2] for o in out]), kneg, np.array([o[4] for o in out])


def gradients(params: Params, X, Hh, kpos, ppos, xneg, kneg, pneg, gradient: str = "exact") -> Params:
    """Summed positive minus negative statistics per component (not divided by the batch size).

    W_k: x zᵀ, B_k: h zᵀ, Dh_k: z, C_k: r, A_k: h rᵀ with z the hidden probabilities and
    r = x − ĉ_k (``exact``) or x (``code``), each case adding its positive statistics to k⁺
    and subtracting its negative ones from k⁻.
    """
    g = params.zeros_like()
    for b in range(X.shape[0]):
        chat, _ = _terms(params, Hh[b])
        for sign, k, x, p in ((1.0, kpos[b], X[b], ppos[b]), (-1.0, kneg[b], xneg[b], pneg[b])):
            r = x - chat[k] if gradient == "exact" else x
            g.W[k] += sign * np.outer(x, p)
            g.B[k] += sign * np.outer(Hh[b], p)
            g.Dh[k] += sign * p
            g.C[k] += sign * r
            g.A[k] += sign * np.outer(Hh[b], r)
    return g


def momentum_update(params: Params, velocity: Params, grads: Params, n: int, lr: float, lr_A: float,
                    momentum: float, weight_decay: float) -> None:
    """Δθ ← μ Δθ + ε_θ (g_θ/n − λ θ) (λ only on W, A, B); θ ← θ + Δθ (in place)."""
    for name in ("W", "A", "B", "C", "Dh"):
        th, v, g = getattr(params, name), getattr(velocity, name), getattr(grads, name)
        eps = lr_A if name == "A" else lr
        lam = weight_decay if name in ("W", "A", "B") else 0.0
        v[...] = momentum * v + eps * (g / n - lam * th)
        th += v


# ----------------------------------------------------------------------------------------------
# prediction
# ----------------------------------------------------------------------------------------------

def predict(params: Params, hist, G: int, tau: float, Uq, Uh, x0=None, final_mean_field: bool = False,
            component_draw: str = "step"):
    """G alternations from x = x0 (default h[:D]) for every particle: (x (P,D), k (P,)); Uq (P,G),
    Uh (P,G,H). ``final_mean_field``: the last step sets x = ĉ_k + W_k σ(a_k) (no hidden sample).
    ``component_draw``: "step" draws k at every step from Uq[p, g]; "once" only at g = 0, then holds it."""
    P = hist.shape[0]
    D, K = params.D, params.K
    xs = np.empty((P, D))
    ks = np.empty(P, dtype=np.int64)
    for p in range(P):
        chat, dhat = _terms(params, hist[p])
        x = (hist[p, :D] if x0 is None else x0[p]).copy()
        k = 0
        for g in range(G):
            if K > 1 and (g == 0 or component_draw == "step"):
                k = draw_component(_free_energies(params, x, chat, dhat), tau, Uq[p, g])
            prob = _sigmoid(x @ params.W[k] + dhat[k])
            if final_mean_field and g == G - 1:
                x = chat[k] + params.W[k] @ prob
                continue
            z = (Uh[p, g] < prob).astype(np.float64)
            x = chat[k] + params.W[k] @ z
        xs[p], ks[p] = x, k
    return xs, ks


# ----------------------------------------------------------------------------------------------
# exact inference for small models
# ----------------------------------------------------------------------------------------------

def hidden_states(H: int) -> np.ndarray:
    """All 2^H binary vectors (2^H, H)."""
    if H > 16:
        raise ValueError(f"hidden_states: 2^{H} states is too many to enumerate")
    return np.array(list(itertools.product((0.0, 1.0), repeat=H)))


def exact_free_energy(params: Params, x, h) -> np.ndarray:
    """F_k(x|h) (K,) = −log Σ_z exp(−E(x,z,k|h)) by enumerating z."""
    chat, dhat = _terms(params, h)
    Z = hidden_states(params.H)
    F = np.empty(params.K)
    for k in range(params.K):
        negE = -0.5 * np.sum((x - chat[k]) ** 2) + Z @ dhat[k] + Z @ (params.W[k].T @ x)
        F[k] = -logsumexp(negE)
    return F


def exact_log_joint_states(params: Params, h) -> np.ndarray:
    """log ∫ exp(−E(x,z,k|h)) dx (K, 2^H) for every (k, z)."""
    chat, dhat = _terms(params, h)
    Z = hidden_states(params.H)
    D = params.D
    out = np.empty((params.K, Z.shape[0]))
    for k in range(params.K):
        mu = chat[k][None, :] + Z @ params.W[k].T
        out[k] = 0.5 * D * np.log(2 * np.pi) + 0.5 * np.sum(mu ** 2, axis=1) - 0.5 * chat[k] @ chat[k] + Z @ dhat[k]
    return out


def exact_log_partition(params: Params, h) -> float:
    """log Z(h) = log Σ_k Σ_z ∫ exp(−E) dx."""
    return float(logsumexp(exact_log_joint_states(params, h)))


def exact_log_likelihood(params: Params, X, Hh) -> np.ndarray:
    """log p(x_t | h_t) (n,) of the model (τ = 1), exactly."""
    out = np.empty(X.shape[0])
    for t in range(X.shape[0]):
        out[t] = logsumexp(-exact_free_energy(params, X[t], Hh[t])) - exact_log_partition(params, Hh[t])
    return out


def exact_component_marginal(params: Params, h) -> np.ndarray:
    """p(q = k | h) (K,), x and z summed out."""
    L = exact_log_joint_states(params, h)
    lk = logsumexp(L, axis=1)
    return np.exp(lk - logsumexp(lk))


def exact_mean(params: Params, h) -> np.ndarray:
    """E[x | h] (D,) = Σ_{k,z} p(k,z|h) μ_kz."""
    chat, _ = _terms(params, h)
    L = exact_log_joint_states(params, h)
    w = np.exp(L - logsumexp(L))
    Z = hidden_states(params.H)
    return sum(w[k] @ (chat[k][None, :] + Z @ params.W[k].T) for k in range(params.K))


def exact_sample(params: Params, Hh, rng: np.random.Generator):
    """Exact draws x_t ~ p(x|h_t) (n,D) and their components (n,): (k,z) from p(k,z|h), then N(μ_kz, I)."""
    Z = hidden_states(params.H)
    n = Hh.shape[0]
    X = np.empty((n, params.D))
    ks = np.empty(n, dtype=np.int64)
    for t in range(n):
        chat, _ = _terms(params, Hh[t])
        L = exact_log_joint_states(params, Hh[t]).ravel()
        w = np.exp(L - logsumexp(L))
        s = rng.choice(L.size, p=w / w.sum())
        k, zi = divmod(int(s), Z.shape[0])
        X[t] = chat[k] + params.W[k] @ Z[zi] + rng.standard_normal(params.D)
        ks[t] = k
    return X, ks
