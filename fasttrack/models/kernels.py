"""Serial Numba workers shared by CD-M training and predictive sampling, and their constants.

Notation (paper §3, §4, Appendix; DESIGN §6). Visible x ∈ R^D (a z-scored invariant pose), binary
hidden z ∈ {0,1}^H, component q = k ∈ {0..K−1}, history h ∈ R^{N·D} (newest frame first). Per
component k, with parameters W_k (D,H), A_k (N·D,D), B_k (N·D,H), C_k (D,), Dh_k (H,)::

    ĉ_k = C_k + h A_k                      dynamical visible bias   (Eq. 7)
    d̂_k = Dh_k + h B_k                     dynamical hidden bias    (Eq. 8)
    a_k = x W_k + d̂_k                      hidden input
    F_k(x|h) = ½‖x − ĉ_k‖² − Σ_j softplus(a_kj)                   (Eq. 15)
    p(q=k | x,h) ∝ exp(−F_k/τ)                                      (Eq. 16)
    p(z_j=1 | x,h,k) = σ(a_kj)                                      (Eq. 3)
    E[x | z,h,k] = ĉ_k + W_k z                                      (Eq. 4, mean field)

Stable forms used here, with e = exp(−|a|) ∈ (0, 1]::

    softplus(a) = max(a, 0) + log(1 + e)        Σ_j log(1 + e_j) = log Π_j (1 + e_j)
    σ(a) = 1/(1 + e) if a ≥ 0 else e/(1 + e)     (absolute error < 4.3e-18 from the clamp below)

The product has factors in (1, 2], so it is taken in blocks of :data:`PROD_BLOCK` terms (no
overflow) and costs one ``log`` per block instead of one per unit. ``exp`` is evaluated by
:func:`exp_neg_abs` — exp(x) = 2^(n/32)·exp(r), a 32-entry-per-octave table and a degree-6 Taylor
polynomial on |r| ≤ ln2/64 (relative error ≤ 2 ulp), the argument clamped at :data:`EXP_FLOOR`,
below which 1 + e rounds to 1 exactly;
it is plain arithmetic and a table look-up, so LLVM vectorises it (Numba here has no SVML, and
``math.exp`` in a loop is about 4× slower).

Random numbers are counter-based, so kernels need no generator state and give the same result
at any thread count: the uniform number ``c`` of item ``p`` (a training case or a particle) is
SplitMix64 (Steele, Lea & Flood 2014) applied to ``key_p + c·γ``, mapped to [0, 1) by its top 53
bits. Keys are drawn from the caller's ``numpy.random.Generator``. One Gibbs step ``s`` of an item
uses counters ``s·(H+1)`` (component draw) and ``s·(H+1) + 1 + j`` (hidden unit j); see
:func:`step_counter`. :func:`uniforms_numpy` computes the same numbers with NumPy (tests, references).
"""
from __future__ import annotations

import math

import numpy as np

from .._jit import njit

# ----------------------------------------------------------------------------------------------
# numeric constants (the only place that holds them)
# ----------------------------------------------------------------------------------------------

#: SplitMix64 increment (golden ratio) and finaliser multipliers
SPLITMIX_GAMMA = np.uint64(0x9E3779B97F4A7C15)
SPLITMIX_M1 = np.uint64(0xBF58476D1CE4E5B9)
SPLITMIX_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
#: 2^-53: a 53-bit integer times this is a double in [0, 1)
U53 = 1.0 / 9007199254740992.0
#: exp(x) for x below this is < 2^-57, so 1 + exp(x) == 1 in float64: clamping there is exact for softplus
EXP_FLOOR = -40.0
#: exp(x) = 2^(−m/EXP_TABLE_N) · exp(r): table steps per octave, Cody–Waite split of ln2/EXP_TABLE_N (fdlibm's ln 2)
EXP_TABLE_N = 32
EXP_INV_STEP = EXP_TABLE_N * 1.4426950408889634
EXP_STEP_HI = 6.93147180369123816490e-01 / EXP_TABLE_N
EXP_STEP_LO = 1.90821492927058770002e-10 / EXP_TABLE_N
#: EXP_TABLE[m] = 2^(−m/EXP_TABLE_N), m = 0 .. −EXP_FLOOR·EXP_INV_STEP (+1)
EXP_TABLE = np.exp2(-np.arange(int(np.ceil(-EXP_FLOOR * EXP_INV_STEP)) + 2) / EXP_TABLE_N)
#: Taylor coefficients 1/n!, n = 0..6 (|r| ≤ ln2/64: truncation < 4e-18 relative)
EXP_COEF = np.array([1.0 / math.factorial(n) for n in range(7)], dtype=np.float64)
#: the float32 twin of the exp constants (prediction kernel in single precision): 1 + e rounds to 1
#: below −17 (e^−17 < 2^−24); degree 3 suffices on |r| ≤ ln2/64 (truncation < 6e-10); ln 2 split
#: for float32 Cody–Waite (12-bit high part, so n·hi is exact for |n| < 2^12)
EXP32_FLOOR = np.float32(-17.0)
EXP32_INV_STEP = np.float32(EXP_TABLE_N * 1.4426950408889634)
EXP32_STEP_HI = np.float32(0.693145751953125 / EXP_TABLE_N)
EXP32_STEP_LO = np.float32(1.428606765330187045e-06 / EXP_TABLE_N)
EXP32_TABLE = np.exp2(-np.arange(int(np.ceil(17.0 * EXP_TABLE_N * 1.4426950408889634)) + 2) / EXP_TABLE_N).astype(np.float32)
EXP32_HALF, EXP32_ONE, EXP32_C2, EXP32_C3 = np.float32(0.5), np.float32(1.0), np.float32(0.5), np.float32(1.0 / 6.0)
#: terms per block of the softplus product Π (1 + e_j) (factors ≤ 2, so ≤ 2^512 per block)
PROD_BLOCK = 512


def step_counter(step: int, H: int) -> int:
    """First counter of Gibbs step ``step``: u[s·(H+1)] draws the component, u[s·(H+1)+1+j] hidden unit j."""
    return step * (H + 1)


# ----------------------------------------------------------------------------------------------
# counter-based uniforms
# ----------------------------------------------------------------------------------------------

@njit
def uniform(key, counter):
    """u = SplitMix64(key + counter·γ) · 2^-53 ∈ [0, 1) (key uint64, counter ≥ 0)."""
    z = key + np.uint64(counter) * SPLITMIX_GAMMA
    z = (z ^ (z >> _S30)) * SPLITMIX_M1
    z = (z ^ (z >> _S27)) * SPLITMIX_M2
    z = z ^ (z >> _S31)
    return np.float64(z >> _S11) * U53


def uniforms_numpy(keys, counters) -> np.ndarray:
    """NumPy twin of :func:`uniform`, broadcasting ``keys`` (uint64) against ``counters`` (int)."""
    keys = np.asarray(keys, dtype=np.uint64)
    c = np.asarray(counters, dtype=np.int64).astype(np.uint64)
    z = keys + c * SPLITMIX_GAMMA
    z = (z ^ (z >> _S30)) * SPLITMIX_M1
    z = (z ^ (z >> _S27)) * SPLITMIX_M2
    z = z ^ (z >> _S31)
    return (z >> _S11).astype(np.float64) * U53


def step_uniforms(keys, steps: int, H: int) -> tuple[np.ndarray, np.ndarray]:
    """The numbers a kernel draws for ``steps`` Gibbs steps: Uq (n, steps) and Uh (n, steps, H)."""
    keys = np.asarray(keys, dtype=np.uint64)
    s = np.arange(steps, dtype=np.int64)
    base = s * (H + 1)
    uq = uniforms_numpy(keys[:, None], base[None, :])
    uh = uniforms_numpy(keys[:, None, None], (base[:, None] + 1 + np.arange(H))[None, :, :])
    return uq, uh


@njit
def fill_step_uniforms(keys, steps, H, uq, uh):
    """Kernel twin of :func:`step_uniforms`: fills uq (n, steps) and uh (n, steps, H) in place."""
    for p in range(keys.shape[0]):
        key = keys[p]
        for s in range(steps):
            c = s * (H + 1)
            uq[p, s] = uniform(key, c)
            for j in range(H):
                uh[p, s, j] = uniform(key, c + 1 + j)


# ----------------------------------------------------------------------------------------------
# elementary maths
# ----------------------------------------------------------------------------------------------

@njit
def exp_neg_abs(a, lo, hi, e):
    """e[i] = exp(−|a[i]|) for i in [lo, hi), the argument clamped at EXP_FLOOR (vectorisable, ≤ 2 ulp)."""
    c2, c3, c4, c5, c6 = EXP_COEF[2], EXP_COEF[3], EXP_COEF[4], EXP_COEF[5], EXP_COEF[6]
    av = a[lo:hi]                                          # views indexed from 0: no wrap-around checks
    ev = e[lo:hi]
    for i in range(hi - lo):
        x = -abs(av[i])
        if x < EXP_FLOOR:
            x = EXP_FLOOR
        n = np.floor(x * EXP_INV_STEP + 0.5)              # n ≤ 0: exp(x) = 2^(n/32) · exp(r)
        r = (x - n * EXP_STEP_HI) - n * EXP_STEP_LO        # |r| ≤ ln2/64
        p = 1.0 + r * (1.0 + r * (c2 + r * (c3 + r * (c4 + r * (c5 + r * c6)))))
        ev[i] = EXP_TABLE[np.uint64(-n)] * p


@njit
def exp_neg_abs32(a, lo, hi, e):
    """float32 twin of :func:`exp_neg_abs` (relative error ≤ 2 float32 ulp, clamped at EXP32_FLOOR)."""
    av = a[lo:hi]
    ev = e[lo:hi]
    for i in range(hi - lo):
        x = -abs(av[i])
        if x < EXP32_FLOOR:
            x = EXP32_FLOOR
        n = np.floor(x * EXP32_INV_STEP + EXP32_HALF)
        r = (x - n * EXP32_STEP_HI) - n * EXP32_STEP_LO
        p = EXP32_ONE + r * (EXP32_ONE + r * (EXP32_C2 + r * EXP32_C3))
        ev[i] = EXP32_TABLE[np.uint32(-n)] * p


@njit
def exp_neg_abs_auto(a, lo, hi, e):
    """:func:`exp_neg_abs32` for float32 arrays, :func:`exp_neg_abs` otherwise."""
    if e.itemsize == 4:
        exp_neg_abs32(a, lo, hi, e)
    else:
        exp_neg_abs(a, lo, hi, e)


@njit
def softplus_sum(a, e, lo, hi):
    """Σ_{i∈[lo,hi)} softplus(a_i) = Σ max(a_i, 0) + log Π (1 + e_i), e = exp(−|a|) (8 partial sums and
    products over 0-based views in ``range`` loops, so LLVM drops Numba's negative-index checks)."""
    s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = 0.0
    logp = 0.0
    for b0 in range(lo, hi, PROD_BLOCK):
        b1 = min(b0 + PROD_BLOCK, hi)
        av = a[b0:b1]
        ev = e[b0:b1]
        n8 = (b1 - b0) // 8
        p0 = p1 = p2 = p3 = p4 = p5 = p6 = p7 = 1.0
        for t in range(n8):
            i = 8 * t
            x0, x1, x2, x3 = av[i], av[i + 1], av[i + 2], av[i + 3]
            x4, x5, x6, x7 = av[i + 4], av[i + 5], av[i + 6], av[i + 7]
            s0 += x0 if x0 > 0.0 else 0.0
            s1 += x1 if x1 > 0.0 else 0.0
            s2 += x2 if x2 > 0.0 else 0.0
            s3 += x3 if x3 > 0.0 else 0.0
            s4 += x4 if x4 > 0.0 else 0.0
            s5 += x5 if x5 > 0.0 else 0.0
            s6 += x6 if x6 > 0.0 else 0.0
            s7 += x7 if x7 > 0.0 else 0.0
            p0 *= 1.0 + ev[i]
            p1 *= 1.0 + ev[i + 1]
            p2 *= 1.0 + ev[i + 2]
            p3 *= 1.0 + ev[i + 3]
            p4 *= 1.0 + ev[i + 4]
            p5 *= 1.0 + ev[i + 5]
            p6 *= 1.0 + ev[i + 6]
            p7 *= 1.0 + ev[i + 7]
        for i in range(8 * n8, b1 - b0):
            x0 = av[i]
            s0 += x0 if x0 > 0.0 else 0.0
            p0 *= 1.0 + ev[i]
        logp += math.log(((p0 * p1) * (p2 * p3)) * ((p4 * p5) * (p6 * p7)))
    return (((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7))) + logp


@njit
def half_sq_dist(x, c):
    """½‖x − c‖² (4 partial sums)."""
    n = x.shape[0]
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    i = 0
    while i + 4 <= n:
        d0 = x[i] - c[i]
        d1 = x[i + 1] - c[i + 1]
        d2 = x[i + 2] - c[i + 2]
        d3 = x[i + 3] - c[i + 3]
        s0 += d0 * d0
        s1 += d1 * d1
        s2 += d2 * d2
        s3 += d3 * d3
        i += 4
    while i < n:
        d = x[i] - c[i]
        s0 += d * d
        i += 1
    return 0.5 * (((s0 + s1) + (s2 + s3)))


# ----------------------------------------------------------------------------------------------
# the model's conditionals for one item
# ----------------------------------------------------------------------------------------------

@njit
def hidden_input(x, dhat_k, W_k, a, off):
    """a[off:off+H] = x W_k + d̂_k: axpys over the rows of W_k, eight rows per pass (vectorised along H)."""
    D, H = W_k.shape
    av = a[off:off + H]                    # 0-based view: no negative-index checks in the loops
    for j in range(H):
        av[j] = dhat_k[j]
    i = 0
    while i + 8 <= D:
        x0, x1, x2, x3, x4, x5, x6, x7 = x[i], x[i + 1], x[i + 2], x[i + 3], x[i + 4], x[i + 5], x[i + 6], x[i + 7]
        w0, w1, w2, w3, w4, w5, w6, w7 = W_k[i], W_k[i + 1], W_k[i + 2], W_k[i + 3], W_k[i + 4], W_k[i + 5], \
            W_k[i + 6], W_k[i + 7]
        for j in range(H):
            av[j] += (((x0 * w0[j] + x1 * w1[j]) + (x2 * w2[j] + x3 * w3[j]))
                      + ((x4 * w4[j] + x5 * w5[j]) + (x6 * w6[j] + x7 * w7[j])))
        i += 8
    while i < D:
        xi = x[i]
        w = W_k[i]
        for j in range(H):
            av[j] += xi * w[j]
        i += 1


@njit
def component_energies(x, chat, dhat, W, a, e, F):
    """For every k: a_k (into a[k·H:(k+1)·H]), e = exp(−|a_k|) and F[k] = F_k(x|h) (Eq. 15)."""
    K, D, H = W.shape
    for k in range(K):
        hidden_input(x, dhat[k], W[k], a, k * H)
    exp_neg_abs(a, 0, K * H, e)
    for k in range(K):
        F[k] = half_sq_dist(x, chat[k]) - softplus_sum(a, e, k * H, (k + 1) * H)


@njit
def draw_component(F, tau, u):
    """k with probability ∝ exp(−(F_k − min F)/τ): the first k with u·Σw < Σ_{l≤k} w_l."""
    K = F.shape[0]
    fmin = F[0]
    for k in range(1, K):
        if F[k] < fmin:
            fmin = F[k]
    total = 0.0
    for k in range(K):
        total += math.exp(-(F[k] - fmin) / tau)
    t = u * total
    c = 0.0
    last = 0
    for k in range(K):
        w = math.exp(-(F[k] - fmin) / tau)
        c += w
        if w > 0.0:
            last = k
        if t < c:
            return k
    return last


@njit
def hidden_probs(a, e, off, H, prob):
    """prob[j] = σ(a[off+j]) from e = exp(−|a|)."""
    av = a[off:off + H]
    ev = e[off:off + H]
    for j in range(H):
        num = 1.0 if av[j] >= 0.0 else ev[j]
        prob[j] = num / (1.0 + ev[j])


@njit
def compact_active(idx, H):
    """idx[:H] holds 0/1 draws; rewrite idx[:n] as the indices of the 1s (in order) and return n."""
    n = 0
    for j in range(H):
        f = idx[j]
        idx[n] = j
        n += f
    return n


@njit
def sample_hidden(prob, key, c0, idx):
    """Draw z_j = [u[c0 + j] < prob[j]] and list the active units: idx[:n] = {j : z_j = 1}; returns n.

    The draws go to idx first (a vectorisable pass), then idx is compacted in place.
    """
    H = prob.shape[0]
    for j in range(H):
        idx[j] = 1 if uniform(key, c0 + j) < prob[j] else 0
    return compact_active(idx, H)


@njit
def sample_hidden_from(a, e, off, H, key, c0, idx):
    """:func:`sample_hidden` with σ(a[off+j]) = num/(1 + e) from e = exp(−|a|), compared as
    u·(1 + e) < num (no division); the draws go to idx first (a vectorisable pass), then idx is
    compacted in place to the active units. Returns their number."""
    av = a[off:off + H]
    ev = e[off:off + H]
    for j in range(H):
        num = 1.0 if av[j] >= 0.0 else ev[j]
        idx[j] = 1 if uniform(key, c0 + j) * (1.0 + ev[j]) < num else 0
    return compact_active(idx, H)


@njit
def visible_mean(chat_k, Wt_k, idx, n, x):
    """x = ĉ_k + W_k z = ĉ_k + Σ_{j active} (W_kᵀ)[j] over the n active units idx[:n], four rows per pass
    (added in idx order, pairwise within a pass; vectorised along D)."""
    D = Wt_k.shape[1]
    for i in range(D):
        x[i] = chat_k[i]
    q = 0
    while q + 4 <= n:
        w0, w1, w2, w3 = Wt_k[idx[q]], Wt_k[idx[q + 1]], Wt_k[idx[q + 2]], Wt_k[idx[q + 3]]
        for i in range(D):
            x[i] += (w0[i] + w1[i]) + (w2[i] + w3[i])
        q += 4
    while q < n:
        w = Wt_k[idx[q]]
        for i in range(D):
            x[i] += w[i]
        q += 1


@njit
def hidden_inputs_block(xs, nb, dhat, W, a):
    """a[q, k·H:(k+1)·H] = xs[q] W_k + d̂[q, k] for items q < nb and every k.

    Items share each pass over eight rows of W_k (kept in L1 while the nb items use them), so W is
    read from L2 once per block instead of once per item; each item's sums are formed in the same
    order as :func:`hidden_input`, so the result does not depend on the block size.
    """
    K, D, H = W.shape
    for k in range(K):
        off = k * H
        for q in range(nb):
            dq = dhat[q, k]
            aq = a[q, off:off + H]         # 0-based views: no negative-index checks in the loops
            for j in range(H):
                aq[j] = dq[j]
        i = 0
        while i + 8 <= D:
            Wk = W[k]
            w0, w1, w2, w3, w4, w5, w6, w7 = Wk[i], Wk[i + 1], Wk[i + 2], Wk[i + 3], Wk[i + 4], Wk[i + 5], \
                Wk[i + 6], Wk[i + 7]
            for q in range(nb):
                xq = xs[q]
                x0, x1, x2, x3 = xq[i], xq[i + 1], xq[i + 2], xq[i + 3]
                x4, x5, x6, x7 = xq[i + 4], xq[i + 5], xq[i + 6], xq[i + 7]
                aq = a[q, off:off + H]
                for j in range(H):
                    aq[j] += (((x0 * w0[j] + x1 * w1[j]) + (x2 * w2[j] + x3 * w3[j]))
                              + ((x4 * w4[j] + x5 * w5[j]) + (x6 * w6[j] + x7 * w7[j])))
            i += 8
        while i < D:
            w = W[k, i]
            for q in range(nb):
                xi = xs[q, i]
                aq = a[q, off:off + H]
                for j in range(H):
                    aq[j] += xi * w[j]
            i += 1


@njit
def block_components(xs, nb, chat, dhat, W, a, e, F, tau, keys, c, fixed, ks):
    """One component draw for items q < nb of a block at visibles xs (Appendix steps 1 and 5).

    Fills a (all k, or only the fixed ones when every item of the block has one), e = exp(−|a|)
    (for the k used) and ks[q]: 0 if K = 1, ``fixed[q]`` if ≥ 0 (a labelled positive phase), else
    a draw from p(q | x, h) at τ with uniform counter ``c``.
    """
    K, D, H = W.shape
    all_fixed = K > 1
    for q in range(nb):
        if fixed[q] < 0:
            all_fixed = False
    if all_fixed:                  # a labelled positive phase: only each item's own component is needed
        for q in range(nb):
            hidden_input(xs[q], dhat[q, fixed[q]], W[fixed[q]], a[q], fixed[q] * H)
    else:
        hidden_inputs_block(xs, nb, dhat, W, a)
    for q in range(nb):
        if K == 1:
            exp_neg_abs_auto(a[q], 0, H, e[q])
            ks[q] = 0
        elif fixed[q] >= 0:
            k = fixed[q]
            exp_neg_abs_auto(a[q], k * H, (k + 1) * H, e[q])
            ks[q] = k
        else:
            aq = a[q]
            eq = e[q]
            exp_neg_abs_auto(aq, 0, K * H, eq)
            for k in range(K):
                F[q, k] = half_sq_dist(xs[q], chat[q, k]) - softplus_sum(aq, eq, k * H, (k + 1) * H)
            ks[q] = draw_component(F[q], tau, uniform(keys[q], c))


#: items per block of the parallel kernels (they share each pass over W; any value gives the same result)
BLOCK = 8
