"""CD-M training: kernels against the NumPy reference, thread invariance, learning behaviour, errors."""
import dataclasses

import numba
import numpy as np
import pytest

from fasttrack.schema import from_dict
from fasttrack.errors import InputError, RunError
from fasttrack.models import cd, kernels as kn, naive, train as tr
from fasttrack.models.params import NAMES, init_params
from fasttrack.models.settings import ModelSettings

TWO = min(2, numba.config.NUMBA_NUM_THREADS)


def random_model(K, D, H, N, seed=0, scale=0.6):
    rng = np.random.default_rng(seed)
    p = init_params(K, D, H, N, rng, scale=scale)
    p.C[:] = rng.normal(size=p.C.shape)
    p.Dh[:] = rng.normal(size=p.Dh.shape)
    return p, rng


def assert_params_close(a, b, rtol=1e-10, atol=1e-12):
    for n in NAMES:
        np.testing.assert_allclose(getattr(a, n), getattr(b, n), rtol=rtol, atol=atol, err_msg=n)


@pytest.mark.parametrize("K,D,H,N,labelled", [(1, 3, 7, 1, False), (2, 3, 5, 2, False), (3, 2, 9, 1, True),
                                              (3, 4, 4, 2, False), (2, 3, 6, 1, "all")])
@pytest.mark.parametrize("kernel", ["fused", "blas"])
def test_cd_statistics_match_reference(K, D, H, N, labelled, kernel):
    p, rng = random_model(K, D, H, N)
    B, M, tau = 37, 4, 3.0          # 37: several kernel blocks and a partial one
    X = 1.3 * rng.normal(size=(B, D))
    Hh = rng.normal(size=(B, N * D))
    labels = np.full(B, -1)
    if labelled == "all":
        labels[:] = rng.integers(0, K, size=B)
    elif labelled:
        labels[::2] = rng.integers(0, K, size=labels[::2].size)
    keys = cd.draw_keys(rng, B)
    uq, uh = kn.step_uniforms(keys, M + 1, H)
    kpos, ppos, xneg, kneg, pneg = naive.cd_statistics(p, X, Hh, labels, uq, uh, M, tau)
    st = cd.cd_statistics(p, X, Hh, labels, keys, M, tau, kernel)
    assert np.array_equal(st.kpos, kpos) and np.array_equal(st.kneg, kneg)
    if labelled:
        assert np.array_equal(st.kpos[labels >= 0], labels[labels >= 0])
    if K > 1:
        assert len(set(st.kneg.tolist())) > 1       # the chain really visits several components
    np.testing.assert_allclose(st.ppos, ppos, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(st.xneg, xneg, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(st.pneg, pneg, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("gradient", ["exact", "code"])
def test_gradients_match_reference(gradient):
    p, rng = random_model(3, 3, 5, 2)
    B = 40
    X, Hh = rng.normal(size=(B, 3)), rng.normal(size=(B, 6))
    keys = cd.draw_keys(rng, B)
    st = cd.cd_statistics(p, X, Hh, np.full(B, -1), keys, 3, 2.0)
    g = cd.gradients(p, X, Hh, st, gradient)
    want = naive.gradients(p, X, Hh, st.kpos, st.ppos, st.xneg, st.kneg, st.pneg, gradient)
    assert_params_close(g, want, rtol=1e-12, atol=1e-12)


def test_exact_and_code_gradients_agree_only_for_one_component():
    for K, same in ((1, True), (2, False)):
        p, rng = random_model(K, 3, 4, 1, seed=7)
        X, Hh = rng.normal(size=(60, 3)), rng.normal(size=(60, 3))
        st = cd.cd_statistics(p, X, Hh, np.full(60, -1), cd.draw_keys(rng, 60), 2, 1.0)
        ge, gc = cd.gradients(p, X, Hh, st, "exact"), cd.gradients(p, X, Hh, st, "code")
        assert np.allclose(ge.C, gc.C, atol=1e-12) == same
        assert np.allclose(ge.A, gc.A, atol=1e-12) == same
        np.testing.assert_allclose(ge.W, gc.W)      # W, B, Dh do not depend on the choice


def test_update_rule_matches_reference():
    p, rng = random_model(2, 3, 4, 2)
    v = p.zeros_like()
    for n in NAMES:
        getattr(v, n)[...] = rng.normal(size=getattr(v, n).shape)
    g = p.zeros_like()
    for n in NAMES:
        getattr(g, n)[...] = rng.normal(size=getattr(g, n).shape)
    p2, v2 = p.copy(), v.copy()
    cd.apply_update(p, v, g, 50, 1e-2, 1e-4, 0.9, 2e-4)
    naive.momentum_update(p2, v2, g, 50, 1e-2, 1e-4, 0.9, 2e-4)
    assert_params_close(p, p2, rtol=1e-14, atol=1e-15)
    assert_params_close(v, v2, rtol=1e-14, atol=1e-15)


def _toy_data(n=600, D=3, N=1, seed=3):
    rng = np.random.default_rng(seed)
    H = rng.normal(size=(n, N * D))
    X = 0.5 * H[:, :D] + rng.normal(size=(n, D))
    return X, H


def test_fused_and_blas_training_agree():
    X, H = _toy_data()
    s = ModelSettings(components=2, hidden=6, cd_steps=3, epochs=3, lr=1e-2, lr_A=1e-3, tau=10.0,
                      weight_decay=2e-4, history_noise=0.5, kernel="fused")
    a = tr.train(s, X, H, rng=np.random.default_rng(1))
    b = tr.train(dataclasses.replace(s, kernel="blas"), X, H, rng=np.random.default_rng(1))
    assert_params_close(a.params, b.params, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a.recon, b.recon, rtol=1e-9)


def test_results_do_not_depend_on_thread_count():
    X, H = _toy_data()
    s = ModelSettings(components=3, hidden=5, cd_steps=2, epochs=2, lr=1e-2, batch=50)
    before = numba.get_num_threads()
    try:
        out = []
        for t in (1, TWO):
            numba.set_num_threads(t)
            out.append(tr.train(s, X, H, rng=np.random.default_rng(5)))
    finally:
        numba.set_num_threads(before)
    for n in NAMES:
        assert np.array_equal(getattr(out[0].params, n), getattr(out[1].params, n)), n


@pytest.mark.parametrize("K,tau", [(1, 1.0), (2, 1.0)])
def test_cd_raises_exact_heldout_likelihood(K, tau):
    """Data drawn exactly from a known small model: CD-10 training raises the exact log p(x|h) of held-out data."""
    teacher, rng = random_model(K, 2, 4, 1, seed=11, scale=1.0)
    teacher.A *= 0.5
    Htr, Hte = rng.normal(size=(3000, 2)), rng.normal(size=(400, 2))
    Xtr, _ = naive.exact_sample(teacher, Htr, rng)
    Xte, _ = naive.exact_sample(teacher, Hte, rng)
    s = ModelSettings(components=K, hidden=4, cd_steps=10, epochs=12, lr=1e-2, lr_A=1e-2, tau=tau,
                      init_scale=0.1)
    rng_train = np.random.default_rng(2)
    p0 = init_params(K, 2, 4, 1, np.random.default_rng(2), 0.1)   # the student's initial parameters
    model = tr.train(s, Xtr, Htr, rng=rng_train)
    ll0 = naive.exact_log_likelihood(p0, Xte, Hte).mean()
    ll1 = naive.exact_log_likelihood(model.params, Xte, Hte).mean()
    llt = naive.exact_log_likelihood(teacher, Xte, Hte).mean()
    assert ll1 > ll0 + 0.3 * (llt - ll0), (ll0, ll1, llt)
    assert ll1 < llt + 0.05                 # no better than the truth (up to sampling noise)
    assert model.recon.size == 12 and np.all(np.isfinite(model.recon))


def _regimes(n_seq, T, rng):
    """Two linear dynamics x_t = 0.95 R(±1.5) x_{t-1} + ε (unit noise); label 0 / 1 (Bayes accuracy ≈ 97%)."""
    seqs, labels = [], []
    for i in range(n_seq):
        lab = i % 2
        th = 1.5 if lab == 0 else -1.5
        A = 0.95 * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        x = np.zeros((T, 2))
        x[0] = rng.normal(size=2) * 2
        for t in range(1, T):
            x[t] = A @ x[t - 1] + rng.normal(size=2)
        seqs.append(x)
        labels.append(lab)
    X = np.concatenate([s[1:] for s in seqs])
    H = np.concatenate([s[:-1] for s in seqs])
    L = np.concatenate([np.full(T - 1, l) for l in labels])
    return X, H, L


def test_labelled_training_separates_regimes():
    rng = np.random.default_rng(21)
    X, H, L = _regimes(8, 300, rng)
    Xte, Hte, Lte = _regimes(4, 200, rng)
    s = ModelSettings(components=2, hidden=5, labelled=True, cd_steps=3, epochs=6, lr=1e-2, lr_A=1e-2,
                      init_scale=0.05)
    model = tr.train(s, X, H, np.where(L == 0, "left", "right"), rng=np.random.default_rng(0))
    assert model.labels == ("left", "right")
    post = model.component_posterior(Xte, Hte, tau=1.0)
    acc = np.mean(np.argmax(post, axis=1) == Lte)
    assert acc > 0.9, acc


def test_divergence_stops_with_epoch_and_keeps_last_good():
    X, H = _toy_data(300)
    saved = []
    s = ModelSettings(hidden=5, cd_steps=2, epochs=20, lr=1e3, lr_A=1e3)
    with pytest.raises(RunError, match=r"diverged at epoch \d+") as ei:
        tr.train(s, X, H, rng=np.random.default_rng(0), checkpoint=lambda m, st: saved.append(st))
    err = ei.value
    assert isinstance(err, tr.DivergenceError) and err.epoch >= 1
    assert saved and saved[-1].epoch == err.epoch - 1 and saved[-1].params.is_finite()
    assert "lower model.lr" in str(err)


def test_resume_continues_exactly():
    X, H = _toy_data(400)
    s = ModelSettings(components=2, hidden=4, cd_steps=2, epochs=4, lr=1e-2, checkpoint_every=2, batch=64)
    states = []
    full = tr.train(s, X, H, rng=np.random.default_rng(9), checkpoint=lambda m, st: states.append(st.copy()))
    assert [st.epoch for st in states] == [2]
    resumed = tr.train(s, X, H, rng=np.random.default_rng(12345), state=states[0])
    for n in NAMES:
        assert np.array_equal(getattr(full.params, n), getattr(resumed.params, n)), n
    assert np.array_equal(full.recon, resumed.recon)


def test_warmup_means_no_momentum():
    X, H = _toy_data(300)
    s = ModelSettings(hidden=4, cd_steps=1, epochs=2, lr=1e-2)
    a = tr.train(dataclasses.replace(s, warmup_epochs=2), X, H, rng=np.random.default_rng(0))
    b = tr.train(dataclasses.replace(s, momentum=0.0), X, H, rng=np.random.default_rng(0))
    c = tr.train(s, X, H, rng=np.random.default_rng(0))
    assert np.array_equal(a.params.W, b.params.W)
    assert not np.allclose(a.params.W, c.params.W)


def test_progress_reports_every_epoch():
    X, H = _toy_data(200)
    seen = []
    tr.train(ModelSettings(hidden=3, cd_steps=1, epochs=3), X, H, rng=np.random.default_rng(0), progress=seen.append)
    assert [p.epoch for p in seen] == [1, 2, 3]
    assert "epoch 3/3" in str(seen[-1]) and "left" in str(seen[-1])


def test_label_and_data_errors():
    X, H = _toy_data(100)
    with pytest.raises(InputError, match="no activity labels"):
        tr.train(ModelSettings(components=2, labelled=True, epochs=1), X, H, rng=np.random.default_rng(0))
    with pytest.raises(InputError, match="need at least 3"):
        tr.train(ModelSettings(components=2, labelled=True, epochs=1), X, H, np.arange(100) % 3,
                 rng=np.random.default_rng(0))
    bad = X.copy()
    bad[7, 1] = np.nan
    with pytest.raises(InputError, match="window 7"):
        tr.train(ModelSettings(epochs=1), bad, H, rng=np.random.default_rng(0))
    with pytest.raises(InputError, match="history must have shape"):
        tr.train(ModelSettings(order=2, epochs=1), X, H, rng=np.random.default_rng(0))


def test_settings_defaults_and_strict_loading():
    s = ModelSettings()
    assert (s.hidden, s.cd_steps, s.epochs, s.lr, s.lr_A, s.momentum, s.tau, s.tau_test, s.batch) == \
        (100, 10, 5000, 1e-3, 1e-5, 0.9, 100.0, 1.0, 100)
    assert (s.weight_decay, s.warmup_epochs, s.history_noise, s.gradient) == (0.0, 0, 0.0, "exact")
    s2 = from_dict(ModelSettings, {"components": 2, "lr": "1e-2", "gradient": "code"})
    assert s2.lr == 1e-2 and s2.gradient == "code"
    with pytest.raises(InputError, match="did you mean 'epochs'"):
        from_dict(ModelSettings, {"epoch": 3})
    with pytest.raises(InputError, match="gradient"):
        from_dict(ModelSettings, {"gradient": "fast"})


@pytest.mark.parametrize("gradient", ["exact", "code"])
def test_train_step_matches_reference_pipeline(gradient):
    """One full mini-batch step (keys, history noise, CD-3, gradients, momentum update) against naive.py."""
    p, rng = random_model(2, 3, 5, 2, seed=13)
    v = p.zeros_like()
    X, Hh = rng.normal(size=(30, 3)), rng.normal(size=(30, 6))
    labels = np.full(30, -1)
    s = ModelSettings(components=2, hidden=5, order=2, cd_steps=3, tau=5.0, lr=0.05, lr_A=0.01, weight_decay=1e-3,
                      history_noise=0.3, gradient=gradient)
    p_ref, v_ref = p.copy(), v.copy()
    err = cd.train_step(p, v, X, Hh, labels, np.random.default_rng(4), s, 0.5)
    r = np.random.default_rng(4)
    keys = cd.draw_keys(r, 30)
    Hn = Hh + 0.3 * r.standard_normal(Hh.shape)
    uq, uh = kn.step_uniforms(keys, 4, 5)
    st = naive.cd_statistics(p_ref, X, Hn, labels, uq, uh, 3, 5.0)
    g = naive.gradients(p_ref, X, Hn, *st, gradient)
    naive.momentum_update(p_ref, v_ref, g, 30, 0.05, 0.01, 0.5, 1e-3)
    assert_params_close(p, p_ref, rtol=1e-12, atol=1e-13)
    assert abs(err - np.sum((X - st[2]) ** 2)) < 1e-9


@pytest.mark.parametrize("K,labelled", [(1, False), (2, True), (3, False)])
def test_gradients_merge_rows_of_equal_components(K, labelled):
    """The merged history rows (k⁺ = k⁻) give the per-phase sums, with both kinds of window present."""
    p, rng = random_model(K, 4, 6, 2, seed=11)
    B = 50
    X, Hh = rng.normal(size=(B, 4)), rng.normal(size=(B, 8))
    labels = rng.integers(0, K, B) if labelled else np.full(B, -1)
    st = cd.cd_statistics(p, X, Hh, labels, cd.draw_keys(rng, B), 2, 100.0)   # hot: k⁻ often ≠ k⁺
    if K > 1:
        assert 0 < np.sum(st.kpos == st.kneg) < B
    g = cd.gradients(p, X, Hh, st, "exact")
    want = naive.gradients(p, X, Hh, st.kpos, st.ppos, st.xneg, st.kneg, st.pneg, "exact")
    assert_params_close(g, want, rtol=1e-12, atol=1e-12)


def test_single_blas_thread_restores_the_count():
    from fasttrack.models import params as pm
    get, set_ = pm._openblas()
    if get is None:
        pytest.skip("no bundled OpenBLAS")
    n = get()
    a = np.random.default_rng(0).normal(size=(300, 300))
    with pm.single_blas_thread():
        assert get() == 1
        inside = a @ a
    assert get() == n
    np.testing.assert_allclose(inside, a @ a, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("labelled", [False, True])
def test_fused_kernel_does_not_depend_on_the_block_partition(labelled):
    """Any number of blocks (one window each, all in one, uneven) gives the same bits, ĉ of k± included."""
    K, D, H, N, B, M = 3, 5, 9, 2, 23, 3
    p, rng = random_model(K, D, H, N, seed=17)
    X, Hh = rng.normal(size=(B, D)), rng.normal(size=(B, N * D))
    labels = rng.integers(0, K, B) if labelled else np.full(B, -1)
    keys = cd.draw_keys(rng, B)
    hA, hB = kn.history_products(p, Hh)
    outs = []
    for nblk in (1, 2, 5, B):
        o = [np.empty(B, np.int64), np.empty((B, H)), np.empty((B, D)), np.empty(B, np.int64), np.empty((B, H)),
             np.empty((B, D)), np.empty((B, D))]
        cd._cd_fused(X, hA, hB, p.C, p.Dh.reshape(-1), p.W, p.Wt(), kn.concat_weights(p.W), labels, keys, M, 2.0,
                     nblk, *o)
        outs.append(o)
    for o in outs[1:]:
        assert all(np.array_equal(a, b) for a, b in zip(outs[0], o))
    chat, _ = p.history_terms(Hh)
    rows = np.arange(B)
    assert np.array_equal(outs[0][5], chat[rows, outs[0][0]]) and np.array_equal(outs[0][6], chat[rows, outs[0][3]])
    st = cd.cd_statistics(p, X, Hh, labels, keys, M, 2.0, "blas")
    assert np.array_equal(st.cpos, chat[rows, st.kpos]) and np.array_equal(st.cneg, chat[rows, st.kneg])


def test_component_norm_own_divides_each_component_by_its_share():
    """``component_norm: own``: each component's step is its statistics over n_k = ½(n⁺_k + n⁻_k) windows
    instead of the batch size (train_step against the batch-normalised step with ε scaled per k)."""
    p, rng = random_model(3, 4, 6, 1, seed=17)
    B = 40
    X, Hh = rng.normal(size=(B, 4)), rng.normal(size=(B, 4))
    labels = np.r_[np.zeros(25, int), np.ones(10, int), np.full(5, 2)]
    s_batch = ModelSettings(components=3, hidden=6, cd_steps=2, tau=5.0, lr=0.05, lr_A=0.05, labelled=True)
    s_own = dataclasses.replace(s_batch, component_norm="own")
    pa, pb = p.copy(), p.copy()
    cd.train_step(pa, p.zeros_like(), X, Hh, labels, np.random.default_rng(2), s_batch, 0.0)
    cd.train_step(pb, p.zeros_like(), X, Hh, labels, np.random.default_rng(2), s_own, 0.0)
    st = cd.cd_statistics(p, X, Hh, labels, cd.draw_keys(np.random.default_rng(2), B), 2, 5.0)
    nk = cd.component_shares(st, 3)
    assert nk.sum() == B and np.all(nk > 0)
    for name in NAMES:
        da, db = getattr(pa, name) - getattr(p, name), getattr(pb, name) - getattr(p, name)
        for k in range(3):
            np.testing.assert_allclose(db[k], da[k] * B / nk[k], rtol=1e-9, atol=1e-14, err_msg=f"{name}[{k}]")


def test_component_norm_leaves_the_crbm_alone():
    p, rng = random_model(1, 3, 5, 1, seed=18)
    X, Hh = rng.normal(size=(20, 3)), rng.normal(size=(20, 3))
    s = ModelSettings(components=1, hidden=5, cd_steps=2, lr=0.05)
    pa, pb = p.copy(), p.copy()
    cd.train_step(pa, p.zeros_like(), X, Hh, np.full(20, -1), np.random.default_rng(3), s, 0.0)
    cd.train_step(pb, p.zeros_like(), X, Hh, np.full(20, -1), np.random.default_rng(3),
                  dataclasses.replace(s, component_norm="own"), 0.0)
    assert_params_close(pa, pb, rtol=0, atol=0)
