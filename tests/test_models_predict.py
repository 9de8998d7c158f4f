"""Predictive sampling: the fused kernel against the NumPy reference, thread invariance, statistics, roll-outs."""
import numba
import numpy as np
import pytest
from scipy.special import expit

from fasttrack.errors import InputError
from fasttrack.models import kernels as kn, naive
from fasttrack.models.model import MotionModel
from fasttrack.models.params import init_params
from fasttrack.models.predict import (START_NOISE_COUNTER, _predict_kernel as predict_kernel, generate, predict,
                                      predict_keys, start_noise)
from fasttrack.models.settings import ModelSettings

TWO = min(2, numba.config.NUMBA_NUM_THREADS)


def random_model(K, D, H, N, seed=0, scale=0.6):
    rng = np.random.default_rng(seed)
    p = init_params(K, D, H, N, rng, scale=scale)
    p.C[:] = rng.normal(size=p.C.shape)
    p.Dh[:] = rng.normal(size=p.Dh.shape)
    return p, rng


@pytest.mark.parametrize("K,D,H,N", [(1, 3, 6, 1), (2, 2, 5, 2), (3, 4, 9, 1), (3, 3, 4, 2)])
@pytest.mark.parametrize("tau", [1.0, 4.0])
def test_predict_matches_reference(K, D, H, N, tau):
    p, rng = random_model(K, D, H, N)
    P, G = 37, 15
    hist = rng.normal(size=(P, N * D))
    keys = rng.integers(0, 2 ** 64, size=P, dtype=np.uint64)
    uq, uh = kn.step_uniforms(keys, G, H)
    x_ref, k_ref = naive.predict(p, hist, G, tau, uq, uh)
    x, k = predict_keys(p, hist, G, tau, keys)
    assert np.array_equal(k, k_ref)
    np.testing.assert_allclose(x, x_ref, rtol=1e-12, atol=1e-12)
    if K > 1:
        assert len(set(k.tolist())) > 1


def test_float32_kernel_agrees_with_reference():
    """Single precision: the same decisions except where a uniform falls within ~1e-6 of its probability."""
    p, rng = random_model(3, 4, 10, 2, seed=12)
    P, G = 400, 10
    hist = rng.normal(size=(P, 8))
    keys = rng.integers(0, 2 ** 64, size=P, dtype=np.uint64)
    uq, uh = kn.step_uniforms(keys, G, 10)
    x_ref, k_ref = naive.predict(p, hist, G, 1.0, uq, uh)
    x, k = predict_keys(p, hist, G, 1.0, keys, "float32")
    same = (k == k_ref) & np.all(np.abs(x - x_ref) < 1e-4, axis=1)
    assert same.mean() > 0.97, same.mean()
    assert x.dtype == np.float64


@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_predict_does_not_depend_on_thread_count(precision):
    p, rng = random_model(3, 5, 12, 2, seed=3)
    hist = rng.normal(size=(101, 10))
    before = numba.get_num_threads()
    try:
        outs = []
        for t in (1, TWO):
            numba.set_num_threads(t)
            outs.append(predict(p, hist, 20, 1.0, np.random.default_rng(4), precision))
    finally:
        numba.set_num_threads(before)
    assert np.array_equal(outs[0][0], outs[1][0]) and np.array_equal(outs[0][1], outs[1][1])


def test_one_step_hidden_draw_has_the_exact_mean():
    """K = 1, G = 1: x = ĉ + W z with z ~ Bernoulli(σ(x_{t-1} W + d̂)), so E[x] = ĉ + W σ(a) exactly."""
    p, rng = random_model(1, 3, 8, 1, seed=5, scale=0.8)
    h = rng.normal(size=(1, 3))
    P = 40000
    x, k = predict(p, np.repeat(h, P, 0), 1, 1.0, np.random.default_rng(6), "float32")
    chat, dhat = p.history_terms(h)
    prob = expit(h[0] @ p.W[0] + dhat[0, 0])
    mean = chat[0, 0] + p.W[0] @ prob
    se = np.sqrt((p.W[0] ** 2) @ (prob * (1 - prob)) / P)
    assert np.all(np.abs(x.mean(0) - mean) < 4 * se), (x.mean(0) - mean) / se
    assert np.all(k == 0)


@pytest.mark.parametrize("tau", [1.0, 3.0])
def test_component_chain_has_its_stationary_law(tau):
    """W = 0: x = ĉ_k after each step, so q follows a K-state Markov chain T[k, l] = p(q=l | x=ĉ_k) at τ."""
    p, rng = random_model(3, 2, 4, 1, seed=8)
    p.W[:] = 0.0
    p.C[:] = rng.normal(size=p.C.shape) * 0.8
    h = rng.normal(size=(1, 2))
    chat, dhat = p.history_terms(h)
    from scipy.special import logsumexp
    sp = np.logaddexp(0, dhat[0]).sum(axis=1)                      # Σ_j softplus(d̂_kj), x-independent as W = 0
    T = np.empty((3, 3))
    for k in range(3):
        F = 0.5 * np.sum((chat[0, k] - chat[0]) ** 2, axis=1) - sp
        T[k] = np.exp(-F / tau - logsumexp(-F / tau))
    w, v = np.linalg.eig(T.T)
    pi = np.real(v[:, np.argmin(np.abs(w - 1))])
    pi /= pi.sum()
    P = 30000
    for precision, atol in (("float64", 1e-12), ("float32", 1e-5)):
        x, k = predict(p, np.repeat(h, P, 0), 30, tau, np.random.default_rng(9), precision)
        freq = np.bincount(k, minlength=3) / P
        assert np.all(np.abs(freq - pi) < 4 * np.sqrt(pi * (1 - pi) / P) + 1e-3), (precision, freq, pi)
        np.testing.assert_allclose(x, chat[0, k], atol=atol)


def test_generate_is_a_rollout_of_predict():
    p, rng = random_model(2, 3, 5, 2, seed=10)
    seed = rng.normal(size=6)
    x, k = generate(p, seed, 4, 7, 1.0, np.random.default_rng(3))
    assert x.shape == (4, 3) and k.shape == (4,)
    r = np.random.default_rng(3)
    h = seed[None].copy()
    for t in range(4):
        xt, kt = predict(p, h, 7, 1.0, r)
        np.testing.assert_array_equal(xt[0], x[t])
        assert kt[0] == k[t]
        h = np.concatenate([xt, h[:, :3]], axis=1)
    xs, ks = generate(p, np.stack([seed, seed]), 4, 7, 1.0, np.random.default_rng(3))
    assert xs.shape == (2, 4, 3) and ks.shape == (2, 4)


def test_model_predict_uses_settings_defaults():
    p, rng = random_model(2, 3, 4, 1, seed=2)
    m = MotionModel(p, settings=ModelSettings(components=2, hidden=4, gibbs_steps=6, tau_test=2.0))
    hist = rng.normal(size=(5, 3))
    a = m.predict(hist, rng=np.random.default_rng(1))
    b = predict(p, hist, 6, 2.0, np.random.default_rng(1), "float32")     # settings.precision default
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    c = MotionModel(p, settings=ModelSettings(components=2, hidden=4, gibbs_steps=6, tau_test=2.0,
                                              precision="float32")).predict(hist, rng=np.random.default_rng(1))
    d = predict(p, hist, 6, 2.0, np.random.default_rng(1), "float32")
    assert np.array_equal(c[0], d[0]) and np.array_equal(c[1], d[1])


def test_predict_input_errors():
    p, rng = random_model(1, 3, 4, 2)
    with pytest.raises(InputError, match="history must have shape"):
        predict(p, rng.normal(size=(4, 3)), 5, 1.0, rng)
    bad = rng.normal(size=(4, 6))
    bad[2, 1] = np.inf
    with pytest.raises(InputError, match="NaN or inf"):
        predict(p, bad, 5, 1.0, rng)
    with pytest.raises(InputError, match="G"):
        predict(p, rng.normal(size=(4, 6)), 0, 1.0, rng)
    x, k = predict(p, np.zeros((0, 6)), 5, 1.0, rng)
    assert x.shape == (0, 3) and k.shape == (0,)


@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_predict_kernel_does_not_depend_on_the_block_partition(precision):
    p, rng = random_model(3, 5, 9, 2, seed=14)
    P = 19
    hist = rng.normal(size=(P, 10))
    keys = rng.integers(0, 2 ** 64, size=P, dtype=np.uint64)
    dt = np.dtype(precision)
    W = p.W.astype(dt)
    Wt = np.ascontiguousarray(W.transpose(0, 2, 1))
    hA, hB = kn.history_products(p, hist)
    outs = []
    for nblk in (1, 3, P):
        x, comp = np.empty((P, 5), dt), np.empty(P, np.int64)
        predict_kernel(hist[:, :5].astype(dt), hA, hB, p.C, p.Dh.reshape(-1), W, Wt, kn.concat_weights(W), keys, 8,
                       1.0, False, False, nblk, x, comp)
        outs.append((x, comp))
    for x, comp in outs[1:]:
        assert np.array_equal(x, outs[0][0]) and np.array_equal(comp, outs[0][1])
    x, comp = predict_keys(p, hist, 8, 1.0, keys, precision)
    assert np.array_equal(x, outs[0][0].astype(np.float64)) and np.array_equal(comp, outs[0][1])


# ----------------------------------------------------------------------------------------------
# prediction as Taylor's genmix: start noise and the final mean-field pass
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("K,D,H,N", [(1, 9, 8, 1), (3, 10, 12, 2)])
@pytest.mark.parametrize("final_mf", [False, True])
@pytest.mark.parametrize("noise", [0.0, 0.01, 0.5])
def test_genmix_options_match_reference(K, D, H, N, final_mf, noise):
    """Start noise and the final mean-field pass: kernel == NumPy reference on the same numbers."""
    p, rng = random_model(K, D, H, N, seed=21)
    P, G = 29, 7
    hist = rng.normal(size=(P, N * D))
    keys = rng.integers(0, 2 ** 64, size=P, dtype=np.uint64)
    uq, uh = kn.step_uniforms(keys, G, H)
    x0 = hist[:, :D] + noise * start_noise(keys, D)
    x_ref, k_ref = naive.predict(p, hist, G, 1.0, uq, uh, x0=x0, final_mean_field=final_mf)
    x, k = predict_keys(p, hist, G, 1.0, keys, "float64", noise, final_mf)
    assert np.array_equal(k, k_ref)
    np.testing.assert_allclose(x, x_ref, rtol=1e-12, atol=1e-12)


def test_final_mean_field_is_the_probability_mean_of_the_last_step():
    """With G = 1 and K = 1 the final pass gives x = ĉ + W σ(Wᵀx₀ + d̂) exactly (no hidden sample)."""
    p, rng = random_model(1, 8, 10, 1, seed=3)
    hist = rng.normal(size=(5, 8))
    keys = rng.integers(0, 2 ** 64, size=5, dtype=np.uint64)
    x, _ = predict_keys(p, hist, 1, 1.0, keys, "float64", 0.0, True)
    chat = p.C[0] + hist @ p.A[0]
    dhat = p.Dh[0] + hist @ p.B[0]
    expect = chat + expit(hist @ p.W[0] + dhat) @ p.W[0].T
    np.testing.assert_allclose(x, expect, rtol=1e-12, atol=1e-12)
    xs, _ = predict_keys(p, hist, 1, 1.0, keys, "float64", 0.0, False)
    assert not np.allclose(xs, expect)                      # a sampled pass is not the mean


def test_start_noise_is_standard_normal_and_keyed():
    keys = np.arange(1, 20001, dtype=np.uint64) * np.uint64(7919)
    e = start_noise(keys, 4)
    assert e.shape == (20000, 4)
    assert abs(e.mean()) < 0.02 and abs(e.std() - 1) < 0.02
    assert abs(np.corrcoef(e[:, 0], e[:, 1])[0, 1]) < 0.03
    np.testing.assert_array_equal(start_noise(keys[5:9], 4), e[5:9])      # a particle's noise is its key's
    u1 = kn.uniforms_numpy(keys[:1], START_NOISE_COUNTER)
    u2 = kn.uniforms_numpy(keys[:1], START_NOISE_COUNTER + 1)
    assert np.isclose(e[0, 0], np.sqrt(-2 * np.log1p(-u1[0])) * np.cos(2 * np.pi * u2[0]))


def test_start_noise_moves_the_start_by_its_std():
    """G = 1, K = 1: the sample depends on the start only through the hidden input, so a zero-weight
    model returns ĉ whatever the noise, and a start noise of s changes a strong model's samples."""
    p, rng = random_model(1, 8, 10, 1, seed=5)
    hist = rng.normal(size=(200, 8))
    keys = rng.integers(0, 2 ** 64, size=200, dtype=np.uint64)
    a, _ = predict_keys(p, hist, 3, 1.0, keys, "float64", 0.0, True)
    b, _ = predict_keys(p, hist, 3, 1.0, keys, "float64", 1.0, True)
    assert not np.allclose(a, b)
    c, _ = predict_keys(p, hist, 3, 1.0, keys, "float64", 1e-12, True)
    np.testing.assert_allclose(a, c, atol=1e-9)


def test_model_settings_carry_the_genmix_options():
    p, rng = random_model(2, 8, 9, 1, seed=8)
    hist = rng.normal(size=(11, 8))
    m = MotionModel(p, settings=ModelSettings(components=2, hidden=9, gibbs_steps=5, precision="float64",
                                              start_noise=0.3, final_mean_field=True))
    a = m.predict(hist, rng=np.random.default_rng(2))
    keys = np.random.default_rng(2).integers(0, 2 ** 64, size=11, dtype=np.uint64)
    b = predict_keys(p, hist, 5, 1.0, keys, "float64", 0.3, True)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


# ----------------------------------------------------------------------------------------------
# component_draw: once (the component drawn at the first step and held)
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("K,D,H,N", [(1, 3, 6, 1), (3, 4, 9, 1), (4, 5, 7, 2)])
@pytest.mark.parametrize("final_mf", [False, True])
def test_component_held_matches_reference(K, D, H, N, final_mf):
    """component_draw "once": kernel == NumPy reference on the same numbers, at 1 and 2 threads."""
    p, rng = random_model(K, D, H, N, seed=41)
    P, G = 53, 9
    hist = rng.normal(size=(P, N * D))
    keys = rng.integers(0, 2 ** 64, size=P, dtype=np.uint64)
    uq, uh = kn.step_uniforms(keys, G, H)
    x_ref, k_ref = naive.predict(p, hist, G, 2.0, uq, uh, final_mean_field=final_mf, component_draw="once")
    before = numba.get_num_threads()
    try:
        for t in (1, TWO):
            numba.set_num_threads(t)
            x, k = predict_keys(p, hist, G, 2.0, keys, "float64", 0.0, final_mf, "once")
            assert np.array_equal(k, k_ref)
            np.testing.assert_allclose(x, x_ref, rtol=1e-12, atol=1e-12)
    finally:
        numba.set_num_threads(before)


def test_component_held_is_the_first_draw():
    """The held component is the one a one-step prediction draws on the same keys; drawn at every step,
    the components of a longer chain differ from it; for K = 1 both draws give the same samples."""
    p, rng = random_model(3, 4, 9, 1, seed=43, scale=0.3)
    P = 400
    hist = rng.normal(size=(P, 4))
    keys = rng.integers(0, 2 ** 64, size=P, dtype=np.uint64)
    _, k1 = predict_keys(p, hist, 1, 4.0, keys, "float64")
    _, k_once = predict_keys(p, hist, 12, 4.0, keys, "float64", 0.0, False, "once")
    _, k_step = predict_keys(p, hist, 12, 4.0, keys, "float64", 0.0, False, "step")
    assert np.array_equal(k_once, k1)
    assert np.mean(k_step != k1) > 0.05
    q, _ = random_model(1, 4, 9, 1, seed=44)
    a = predict_keys(q, hist, 6, 1.0, keys, "float64", 0.0, False, "once")
    b = predict_keys(q, hist, 6, 1.0, keys, "float64", 0.0, False, "step")
    np.testing.assert_array_equal(a[0], b[0])


def test_model_settings_carry_the_component_draw():
    p, rng = random_model(3, 8, 9, 1, seed=45)
    hist = rng.normal(size=(21, 8))
    m = MotionModel(p, settings=ModelSettings(components=3, hidden=9, gibbs_steps=5, precision="float64",
                                              component_draw="once"))
    a = m.predict(hist, rng=np.random.default_rng(4))
    keys = np.random.default_rng(4).integers(0, 2 ** 64, size=21, dtype=np.uint64)
    b = predict_keys(p, hist, 5, 1.0, keys, "float64", 0.0, False, "once")
    np.testing.assert_array_equal(a[0], b[0])
    with pytest.raises(InputError, match="component_draw must be one of step, once"):
        predict_keys(p, hist, 5, 1.0, keys, "float64", 0.0, False, "sometimes")


def test_predict_rejects_negative_start_noise():
    p, rng = random_model(1, 3, 4, 1)
    with pytest.raises(InputError, match="start noise"):
        predict_keys(p, rng.normal(size=(2, 3)), 2, 1.0, np.ones(2, np.uint64), "float64", -0.1)


def test_genmix_options_do_not_depend_on_thread_count():
    p, rng = random_model(3, 9, 12, 1, seed=31)
    hist = rng.normal(size=(67, 9))
    keys = rng.integers(0, 2 ** 64, size=67, dtype=np.uint64)
    before = numba.get_num_threads()
    try:
        outs = []
        for t in (1, TWO):
            numba.set_num_threads(t)
            outs.append(predict_keys(p, hist, 9, 1.0, keys, "float32", 0.05, True))
    finally:
        numba.set_num_threads(before)
    assert np.array_equal(outs[0][0], outs[1][0]) and np.array_equal(outs[0][1], outs[1][1])


@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_predict_does_not_depend_on_the_schedule(precision, monkeypatch):
    """Blocks handed out dynamically (any number at a time) or as one share per thread: same samples."""
    import fasttrack.models.predict as pr
    p, rng = random_model(3, 5, 12, 2, seed=8)
    hist = rng.normal(size=(203, 10))
    keys = rng.integers(0, 2 ** 64, size=203, dtype=np.uint64)
    before = numba.get_num_threads()
    outs = []
    try:
        numba.set_num_threads(TWO)
        for n in (0, 1, 2, 7):
            monkeypatch.setattr(pr, "SCHEDULE_BLOCKS", n)
            outs.append(predict_keys(p, hist, 9, 1.0, keys, precision))
            assert numba.get_parallel_chunksize() == 0          # restored after the call
    finally:
        numba.set_num_threads(before)
    for x, k in outs[1:]:
        assert np.array_equal(x, outs[0][0]) and np.array_equal(k, outs[0][1])
