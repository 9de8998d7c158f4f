"""Resampling schemes: ancestor indices from normalised weights.

Notation: ``W`` (N,) normalised weights, ``M`` the number of draws, ``A`` (M,)
the ancestor indices in 0..N-1, ``N_n = #{m : A_m = n}`` the offspring counts.
Every scheme is unbiased, E[N_n] = M W_n, and shares one signature::

    A = scheme(W, M, rng)            # rng: numpy.random.Generator

``multinomial``  A_m iid ~ Cat(W): M sorted uniforms from normalised exponential spacings.
``stratified``   u_m = (m + U_m) / M, U_m iid U[0, 1)   (Kitagawa 1996).
``systematic``   u_m = (m + U) / M, a single U          (Carpenter et al. 1999); N_n ∈ {⌊M W_n⌋, ⌈M W_n⌉}.
``residual``     ⌊M W_n⌋ deterministic copies, then the R = M − Σ⌊M W_n⌋ others by *systematic*
                 resampling of the residuals r_n ∝ M W_n − ⌊M W_n⌋ (residual-systematic, Whitley 1994):
                 N_n ∈ {⌊M W_n⌋, ⌈M W_n⌉}. (Liu & Chen's residual draws the rest multinomially; this
                 variant keeps the unbiasedness and has no larger variance.)

All of them end in :func:`inverse_cdf` — A_m = min{n : Σ_{j≤n} W_j ≥ u_m} for sorted u —
a serial Numba worker; the uniforms are drawn outside it, so results depend only
on the generator. Schemes are looked up by name with :func:`scheme`.
"""
from __future__ import annotations

import numpy as np

from .._jit import njit
from ..errors import InputError

#: relative tolerance on Σ W = 1 accepted at the boundary (W is renormalised exactly after the check)
SUM_TOLERANCE = 1e-6


@njit
def inverse_cdf(su, W, last):
    """A_m = min{n : Σ_{j≤n} W_j ≥ su_m} for sorted su in [0, 1), clipped to ``last`` (the last n with W_n > 0).

    Plain form: ``np.searchsorted(np.cumsum(W), su, side="left")``; the clip keeps rounding
    (Σ W slightly below su_m) from ever picking a trailing zero-weight particle.
    """
    M = su.shape[0]
    A = np.empty(M, dtype=np.int64)
    j = 0
    s = W[0]
    for m in range(M):
        while su[m] > s and j < last:
            j += 1
            s += W[j]
        A[m] = j
    return A


def _check(W, M) -> tuple[np.ndarray, int, int]:
    W = np.ascontiguousarray(W, dtype=np.float64).reshape(-1)
    if W.size == 0:
        raise ValueError("resampling needs at least one weight")
    if not np.all(np.isfinite(W)) or W.min() < 0:
        raise ValueError("resampling weights must be finite and non-negative (use Weights(lw).W)")
    total = W.sum()
    if abs(total - 1.0) > SUM_TOLERANCE:
        raise ValueError(f"resampling weights must sum to 1 (got {total!r}); pass Weights(lw).W")
    W = W / total
    M = int(M)
    if M < 1:
        raise ValueError(f"resampling needs M >= 1 draws, got {M}")
    last = int(np.flatnonzero(W > 0)[-1])
    return W, M, last


def multinomial(W, M, rng) -> np.ndarray:
    """A_m iid ~ Cat(W): sorted uniforms u_(m) = Σ_{i≤m} E_i / Σ_{i≤M+1} E_i, E_i iid Exp(1)."""
    W, M, last = _check(W, M)
    E = rng.standard_exponential(M + 1)
    su = np.cumsum(E[:M]) / E.sum()
    return inverse_cdf(su, W, last)


def stratified(W, M, rng) -> np.ndarray:
    """u_m = (m + U_m) / M with U_m iid U[0, 1)."""
    W, M, last = _check(W, M)
    su = (np.arange(M) + rng.random(M)) / M
    return inverse_cdf(su, W, last)


def systematic(W, M, rng) -> np.ndarray:
    """u_m = (m + U) / M with one U ~ U[0, 1)."""
    W, M, last = _check(W, M)
    su = (np.arange(M) + rng.random()) / M
    return inverse_cdf(su, W, last)


def residual(W, M, rng) -> np.ndarray:
    """⌊M W_n⌋ copies of n, then R = M − Σ⌊M W_n⌋ systematic draws from r_n = (M W_n − ⌊M W_n⌋) / R."""
    W, M, last = _check(W, M)
    MW = M * W
    floors = np.floor(MW).astype(np.int64)
    A_det = np.repeat(np.arange(W.size, dtype=np.int64), floors)
    R = M - int(floors.sum())
    if R <= 0:
        return A_det[:M]
    r = MW - floors
    r /= r.sum()
    su = (np.arange(R) + rng.random()) / R
    A_res = inverse_cdf(su, r, int(np.flatnonzero(r > 0)[-1]))
    return np.sort(np.concatenate([A_det, A_res]), kind="stable")


SCHEMES = {"systematic": systematic, "stratified": stratified, "multinomial": multinomial, "residual": residual}


def scheme(name: str):
    """The resampling function called ``name`` (one of :data:`SCHEMES`)."""
    try:
        return SCHEMES[name]
    except (KeyError, TypeError):
        raise InputError(f"tracker.resampling: unknown resampling scheme {name!r}; "
                         f"use one of {', '.join(SCHEMES)}") from None


def resample(name: str, W, M, rng) -> np.ndarray:
    """A = scheme(name)(W, M, rng)."""
    return scheme(name)(W, M, rng)
