"""The annealing exponent β of the annealed particle filter: ESS(W ∝ exp(β ℓ)) / P = survival.

Deutscher & Reid's annealed filter weights layer l by p(y|x)^β_l, with β_l chosen so that the
survival rate ESS/P after weighting equals a target α. :func:`anneal_beta` finds β by bisection on
log β in one compiled loop on a fast approximate ESS/P, handing every decision closer than
:data:`BETA_DECISION_MARGIN` to its threshold to the plain bisection :func:`anneal_beta_reference`,
so the two return the same β bit for bit.
"""
from __future__ import annotations

import numpy as np

from .._jit import njit

#: bisection for the annealing exponent β (on log β)
BETA_ITERATIONS = 60
BETA_TOLERANCE = 1e-4          # |ESS/P - survival| accepted before the iterations run out
BETA_FLOOR = 1e-9              # smallest β·(max ll − min ll): weights uniform to 1e-9
BETA_CEIL_EXP = 745.0          # exp(-745) underflows: beyond β = 745 / (smallest gap) β changes nothing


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
