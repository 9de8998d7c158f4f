"""Free energies and conditionals of small CRBM / imCRBM models against brute-force enumeration."""
import math

import numba
import numpy as np
import pytest
from scipy.special import logsumexp

from fasttrack._jit import njit
from fasttrack.models import energy, kernels as kn, naive
from fasttrack.models.params import Params, init_params


def small_model(K, D, H, N, seed=0, scale=0.7):
    rng = np.random.default_rng(seed)
    p = init_params(K, D, H, N, rng, scale=scale)
    p.C[:] = rng.normal(size=p.C.shape)
    p.Dh[:] = rng.normal(size=p.Dh.shape)
    return p, rng


CASES = [(1, 2, 4, 1), (2, 3, 6, 1), (3, 2, 5, 2), (2, 1, 8, 2)]


@njit
def _kernel_energies(x, chat, dhat, W, F):
    K, D, H = W.shape
    a = np.empty(K * H)
    e = np.empty(K * H)
    kn.component_energies(x, chat, dhat, W, a, e, F)


@pytest.mark.parametrize("K,D,H,N", CASES)
def test_free_energy_matches_enumeration(K, D, H, N):
    p, rng = small_model(K, D, H, N)
    X = 1.5 * rng.normal(size=(6, D))
    Hh = rng.normal(size=(6, N * D))
    F = energy.free_energy(p, X, Hh)
    chat, dhat = p.history_terms(Hh)
    for t in range(6):
        exact = naive.exact_free_energy(p, X[t], Hh[t])
        np.testing.assert_allclose(F[t], exact, rtol=1e-12, atol=1e-12)
        Fk = np.empty(K)
        _kernel_energies(X[t], chat[t], dhat[t], p.W, Fk)
        np.testing.assert_allclose(Fk, exact, rtol=1e-12, atol=1e-12)
        # F_k is also −log Σ_z exp(−E) with E from energy.energy
        Z = naive.hidden_states(H)
        for k in range(K):
            E = energy.energy(p, np.repeat(X[t:t + 1], len(Z), 0), Z, np.repeat(Hh[t:t + 1], len(Z), 0), k)
            assert abs(-logsumexp(-E) - exact[k]) < 1e-10


def test_free_energy_is_stable_for_huge_inputs():
    p, rng = small_model(2, 2, 3, 1)
    p.W *= 1e3
    X = np.array([[50.0, -40.0], [-60.0, 30.0]])
    Hh = np.zeros((2, 2))
    F = energy.free_energy(p, X, Hh)
    assert np.all(np.isfinite(F))
    chat, dhat = p.history_terms(Hh)
    Fk = np.empty(2)
    _kernel_energies(X[0], chat[0], dhat[0], p.W, Fk)
    np.testing.assert_allclose(Fk, F[0], rtol=1e-13)


@pytest.mark.reference
@pytest.mark.parametrize("K,D,H,N", CASES)
@pytest.mark.parametrize("tau", [1.0, 100.0])
def test_component_posterior_matches_enumeration(K, D, H, N, tau):
    p, rng = small_model(K, D, H, N, seed=1)
    X = rng.normal(size=(4, D))
    Hh = rng.normal(size=(4, N * D))
    post = energy.component_posterior(p, X, Hh, tau)
    for t in range(4):
        F = naive.exact_free_energy(p, X[t], Hh[t])
        want = np.exp(-F / tau - logsumexp(-F / tau))
        np.testing.assert_allclose(post[t], want, rtol=1e-10)
    if tau == 1.0:   # τ = 1 is the model's own p(q | x, h): Σ_z p(x,z,q) / Σ_{z,q} p(x,z,q)
        Z = naive.hidden_states(H)
        for t in range(4):
            joint = np.array([logsumexp(-energy.energy(p, np.repeat(X[t:t + 1], len(Z), 0), Z,
                                                       np.repeat(Hh[t:t + 1], len(Z), 0), k)) for k in range(K)])
            np.testing.assert_allclose(post[t], np.exp(joint - logsumexp(joint)), rtol=1e-10)


@pytest.mark.reference
@pytest.mark.parametrize("K,D,H,N", CASES)
def test_hidden_conditional_matches_enumeration(K, D, H, N):
    p, rng = small_model(K, D, H, N, seed=2)
    x = rng.normal(size=(1, D))
    h = rng.normal(size=(1, N * D))
    Z = naive.hidden_states(H)
    for k in range(K):
        E = energy.energy(p, np.repeat(x, len(Z), 0), Z, np.repeat(h, len(Z), 0), k)
        w = np.exp(-E - logsumexp(-E))
        np.testing.assert_allclose(energy.hidden_conditional(p, x, h, k)[0], w @ Z, rtol=1e-10)


@pytest.mark.reference
def test_kernel_hidden_probs_match_sigmoid():
    rng = np.random.default_rng(3)
    a = np.concatenate([rng.normal(scale=20, size=200), [0.0, -0.0, 745.0, -745.0, 39.9, -40.1]])
    e = np.empty_like(a)
    prob = np.empty_like(a)

    @njit
    def run(a, e, prob):
        kn.exp_neg_abs(a, 0, a.shape[0], e)
        kn.hidden_probs(a, e, 0, a.shape[0], prob)

    run(a, e, prob)
    from scipy.special import expit
    np.testing.assert_allclose(e, np.exp(-np.minimum(np.abs(a), 40.0)), rtol=4e-16, atol=0)
    # σ(a) for a < EXP_FLOOR is e^EXP_FLOOR/(1 + e^EXP_FLOOR): an absolute error below 4.3e-18
    np.testing.assert_allclose(prob, expit(a), rtol=1e-15, atol=4.3e-18)


@pytest.mark.reference
@pytest.mark.parametrize("K,D,H,N", [(2, 2, 3, 1), (3, 1, 4, 2)])
def test_visible_conditional_mean_by_quadrature(K, D, H, N):
    """E[x | z, h, k] = ĉ_k + W_k z, checked by integrating x exp(−E) on a grid (D ≤ 2)."""
    p, rng = small_model(K, D, H, N, seed=4, scale=0.5)
    h = rng.normal(size=(1, N * D))
    grid = np.linspace(-12, 12, 321)
    pts = np.stack(np.meshgrid(*([grid] * D), indexing="ij"), -1).reshape(-1, D)
    for k in range(K):
        z = (rng.random((1, H)) < 0.5).astype(float)
        E = energy.energy(p, pts, np.repeat(z, len(pts), 0), np.repeat(h, len(pts), 0), k)
        w = np.exp(-(E - E.min()))
        mean = (w[:, None] * pts).sum(0) / w.sum()
        np.testing.assert_allclose(energy.visible_mean(p, z, h, k)[0], mean, atol=1e-8)


@pytest.mark.reference
def test_exact_likelihood_normalises():
    """Σ over a grid of exp(log p(x|h)) dx ≈ 1 for a D = 1 model (checks log Z)."""
    p, rng = small_model(2, 1, 5, 1, seed=5, scale=0.6)
    h = rng.normal(size=(1, 1))
    grid = np.linspace(-15, 15, 3001)[:, None]
    lp = naive.exact_log_likelihood(p, grid, np.repeat(h, len(grid), 0))
    assert abs(np.exp(lp).sum() * (grid[1, 0] - grid[0, 0]) - 1.0) < 1e-8


@pytest.mark.reference
def test_counter_uniforms_numpy_twin():
    keys = np.array([0, 1, 2 ** 63 + 5, 2 ** 64 - 1], dtype=np.uint64)
    uq, uh = kn.step_uniforms(keys, 3, 5)
    uq2, uh2 = np.empty_like(uq), np.empty_like(uh)

    @njit
    def fill(keys, uq, uh):
        kn.fill_step_uniforms(keys, 3, 5, uq, uh)

    fill(keys, uq2, uh2)
    assert np.array_equal(uq, uq2) and np.array_equal(uh, uh2)
    assert uq.min() >= 0 and uq.max() < 1
    big = kn.uniforms_numpy(np.uint64(12345), np.arange(200000))
    assert abs(big.mean() - 0.5) < 0.003 and abs(big.var() - 1 / 12) < 0.002
    assert abs(np.corrcoef(big[:-1], big[1:])[0, 1]) < 0.01


def test_params_shape_checks():
    rng = np.random.default_rng(0)
    p = init_params(2, 3, 4, 2, rng)
    assert (p.K, p.D, p.H, p.order) == (2, 3, 4, 2)
    with pytest.raises(ValueError, match="B must have shape"):
        Params(W=p.W, A=p.A, B=p.B[:, :3], C=p.C, Dh=p.Dh)


# ----------------------------------------------------------------------------------------------
# block helpers of the parallel kernels: exact summation order (bit for bit) against plain Python
# ----------------------------------------------------------------------------------------------

def _softplus_sum_ref(a, e, lo, hi):
    """The scalar order of kn.softplus_sum in plain Python floats: lane r sums terms lo+r, lo+r+8, ..."""
    s = [0.0] * 8
    logp = 0.0
    for b0 in range(lo, hi, kn.PROD_BLOCK):
        b1 = min(b0 + kn.PROD_BLOCK, hi)
        n8 = (b1 - b0) // 8
        p = [1.0] * 8
        for t in range(n8):
            for r in range(8):
                x = float(a[b0 + 8 * t + r])
                s[r] += x if x > 0.0 else 0.0
                p[r] *= 1.0 + float(e[b0 + 8 * t + r])
        for i in range(b0 + 8 * n8, b1):
            x = float(a[i])
            s[0] += x if x > 0.0 else 0.0
            p[0] *= 1.0 + float(e[i])
        logp += math.log(((p[0] * p[1]) * (p[2] * p[3])) * ((p[4] * p[5]) * (p[6] * p[7])))
    return (((s[0] + s[1]) + (s[2] + s[3])) + ((s[4] + s[5]) + (s[6] + s[7]))) + logp


def _half_sq_dist_ref(x, c):
    """kn.half_sq_dist's order: d = x − c and d·d in the arrays' dtype, 4 lanes in float64."""
    s = [0.0] * 4
    n4 = len(x) // 4
    for i in range(len(x)):
        d = x[i] - c[i]                      # NumPy scalars: float32 arithmetic for float32 arrays
        s[i % 4 if i < 4 * n4 else 0] += float(d * d)
    return 0.5 * ((s[0] + s[1]) + (s[2] + s[3]))


@njit
def _lane_sums(a, e, lo, hi, x, c):
    return kn.softplus_sum(a, e, lo, hi), kn.half_sq_dist(x, c)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_vector_lane_sums_keep_the_scalar_order(dtype):
    rng = np.random.default_rng(6)
    for n in list(range(0, 19)) + [100, 513, 1030]:         # remainders, several PROD_BLOCKs
        a = (rng.normal(size=n + 3) * rng.choice([0.3, 5.0, 60.0])).astype(dtype)
        if n > 4:
            a[1], a[2] = -0.0, 0.0
        e = np.exp(-np.abs(a)).astype(dtype)
        x, c = a[:n].copy(), rng.normal(size=n).astype(dtype)
        for lo in (0, 3):
            sp, hs = _lane_sums(a, e, lo, lo + n, x, c)
            assert sp == _softplus_sum_ref(a, e, lo, lo + n), (n, lo)
            assert hs == _half_sq_dist_ref(x, c), n
            np.testing.assert_allclose(sp, np.sum(np.logaddexp(0.0, a[lo:lo + n].astype(float))), rtol=1e-6 if
                                       dtype == np.float32 else 1e-12, atol=1e-9)


@njit
def _block_inputs(xs, nb, dhat, W, Wc, a_blk, a_one):
    K, D, H = W.shape
    kn.hidden_inputs_block(xs, nb, dhat, Wc, a_blk)
    for q in range(nb):
        for k in range(K):
            kn.hidden_input(xs[q], dhat[q, k * H:(k + 1) * H], W[k], a_one[q], k * H)


@pytest.mark.reference
def test_block_hidden_inputs_equal_per_component_inputs():
    """Tiles that cross component boundaries, a partial block and D % 8 ≠ 0: the same bits as item by item."""
    rng = np.random.default_rng(7)
    K, D, H, NB, nb = 3, 11, 150, 7, 5                        # K·H = 450 > HI_TILE
    W = rng.normal(size=(K, D, H))
    xs, dhat = rng.normal(size=(NB, D)), rng.normal(size=(NB, K * H))
    a_blk, a_one = np.full((NB, K * H), np.nan), np.full((NB, K * H), np.nan)
    _block_inputs(xs, nb, dhat, W, kn.concat_weights(W), a_blk, a_one)
    assert np.array_equal(a_blk[:nb], a_one[:nb]) and np.isnan(a_blk[nb:]).all()
    want = np.einsum("qi,kij->qkj", xs[:nb], W).reshape(nb, K * H) + dhat[:nb]
    np.testing.assert_allclose(a_blk[:nb], want, rtol=1e-12, atol=1e-12)


@njit
def _history_block(hA, hB, C, Dh, p0, nb, ch, dh):
    kn.history_block(hA, hB, C, Dh, p0, nb, ch, dh)


@pytest.mark.reference
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_history_block_equals_history_terms(dtype):
    p, rng = small_model(3, 4, 5, 2, seed=8)
    hist = rng.normal(size=(9, 8))
    chat, dhat = p.history_terms(hist)
    for reuse in (False, True):
        hA, hB = kn.history_products(p, hist, reuse=reuse)
        ch, dh = np.empty((4, 3, 4), dtype), np.empty((4, 15), dtype)
        _history_block(hA, hB, p.C, p.Dh.reshape(-1), 2, 4, ch, dh)
        assert np.array_equal(ch, chat[2:6].astype(dtype))
        assert np.array_equal(dh, dhat[2:6].reshape(4, 15).astype(dtype))


def test_workspace_is_reused_and_grows():
    a = kn.workspace("test_ws", (3, 4))
    b = kn.workspace("test_ws", (2, 5))
    assert b.base is a.base and b.flags.c_contiguous and b.shape == (2, 5)
    c = kn.workspace("test_ws", (10, 10))
    assert c.shape == (10, 10) and c.base is not a.base
    assert kn.workspace("test_ws", (2,), np.int64).dtype == np.int64


def test_blocks_cover_items_evenly():
    for n in (1, 7, 37, 100, 1000):
        nblk = kn.n_blocks(n)
        assert nblk % min(numba.get_num_threads(), n) == 0 or nblk == n
        sizes = np.diff([kn.block_start(b, n, nblk) for b in range(nblk + 1)])
        assert sizes.sum() == n and sizes.min() >= 1 and sizes.max() <= kn.BLOCK and sizes.max() - sizes.min() <= 1


@njit
def _draw(F, tau, u):
    return kn.draw_component(F, tau, u)


@pytest.mark.reference
def test_draw_component_leaves_the_weights():
    rng = np.random.default_rng(9)
    for _ in range(50):
        F = rng.normal(scale=3, size=5)
        u, tau = rng.random(), rng.choice([0.5, 1.0, 10.0])
        w = F.copy()
        assert _draw(w, tau, u) == naive.draw_component(F, tau, u)
        assert w.tolist() == [math.exp(-(f - F.min()) / tau) for f in F]


@njit
def _visible_mean(chat, Wt, idx, n, x):
    kn.visible_mean(chat, Wt, idx, n, x)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_visible_mean_keeps_the_pass_order(dtype):
    """ĉ + Σ rows, four per pass as (w0 + w1) + (w2 + w3), then one by one: every D (vector chunks and tail)."""
    rng = np.random.default_rng(10)
    H = 23
    for D in (1, 3, 4, 8, 13, 40, 43, 77):
        Wt = (rng.normal(size=(H, D)) * 10.0 ** rng.integers(-3, 4, size=(H, 1))).astype(dtype)
        c = rng.normal(size=D).astype(dtype)
        for n in (0, 1, 4, 6, 9, H):
            idx = np.zeros(H, np.int32)
            idx[:n] = np.sort(rng.choice(H, n, replace=False))
            want = c.copy()
            q = 0
            while q + 4 <= n:
                w = Wt[idx[q:q + 4]]
                want = want + ((w[0] + w[1]) + (w[2] + w[3]))
                q += 4
            for j in idx[q:n]:
                want = want + Wt[j]
            x = np.full(D, np.nan, dtype)
            _visible_mean(c, Wt, idx, n, x)
            assert np.array_equal(x, want), (D, n)
