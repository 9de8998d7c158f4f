"""Free energies and conditionals of small CRBM / imCRBM models against brute-force enumeration."""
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


def test_exact_likelihood_normalises():
    """Σ over a grid of exp(log p(x|h)) dx ≈ 1 for a D = 1 model (checks log Z)."""
    p, rng = small_model(2, 1, 5, 1, seed=5, scale=0.6)
    h = rng.normal(size=(1, 1))
    grid = np.linspace(-15, 15, 3001)[:, None]
    lp = naive.exact_log_likelihood(p, grid, np.repeat(h, len(grid), 0))
    assert abs(np.exp(lp).sum() * (grid[1, 0] - grid[0, 0]) - 1.0) < 1e-8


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
