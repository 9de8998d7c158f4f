"""Weights, SIR and the annealed particle filter on models with known answers."""
import pickle

import numba
import numpy as np
import pytest

from fasttrack._jit import pjit, set_threads
from fasttrack.schema import from_dict
from fasttrack.errors import InputError
from fasttrack.tracking.dynamics import BaselineDynamics, Dynamics
from fasttrack.tracking.dynamics import gaussian_diffusion
from fasttrack.experiment.runner import Stopwatch
from fasttrack.tracking.beta import _ess_fraction, _ess_fraction_approx, anneal_beta, anneal_beta_reference
from fasttrack.tracking.filters import (SIR, AnnealedPF, make_filter, run_filter, take, weighted_counts,
                                        weighted_mean, weighted_variance)
from fasttrack.tracking.settings import TrackerSettings
from fasttrack.tracking.weights import Weights


# ----------------------------------------------------------------------------------------------
# Weights
# ----------------------------------------------------------------------------------------------

def test_ess_uniform_one_hot_and_minus_inf():
    w = Weights(np.full(7, -3.2))
    assert w.ESS == pytest.approx(7.0) and not w.degenerate
    np.testing.assert_allclose(w.W, 1 / 7)
    assert w.log_mean == pytest.approx(-3.2)
    w = Weights([-np.inf, 5.0, -np.inf])
    assert w.ESS == pytest.approx(1.0)
    np.testing.assert_array_equal(w.W, [0, 1, 0])
    # W ∝ (1, 3, 0, 0): ESS = 16 / 10; log mean = log(4/4)
    w = Weights([0.0, np.log(3.0), -np.inf, -np.inf])
    np.testing.assert_allclose(w.W, [0.25, 0.75, 0, 0])
    assert w.ESS == pytest.approx(1.6)
    assert w.log_mean == pytest.approx(0.0, abs=1e-15)


def test_weights_are_stable_and_immutable():
    w = Weights([1000.0, 1000.0, 999.0])                  # exp would overflow without the max shift
    np.testing.assert_allclose(w.W, np.array([1, 1, np.exp(-1)]) / (2 + np.exp(-1)))
    assert w.log_mean == pytest.approx(1000 + np.log((2 + np.exp(-1)) / 3))
    with pytest.raises(AttributeError):
        w.ESS = 3
    with pytest.raises(ValueError):
        w.W[0] = 0.0
    lw = np.zeros(3)
    w = Weights(lw)
    lw[0] = -np.inf                                       # a copy was taken
    assert w.ESS == pytest.approx(3)
    w = pickle.loads(pickle.dumps(Weights([0.0, -np.inf])))  # process pools pickle particle systems
    np.testing.assert_array_equal(w.W, [1, 0])


def test_all_minus_inf_falls_back_to_uniform_with_a_flag():
    w = Weights([-np.inf, np.nan, -np.inf, -np.inf])
    assert w.degenerate and w.ESS == 0.0 and w.log_mean == -np.inf
    np.testing.assert_allclose(w.W, 0.25)
    w = Weights([np.nan, 0.0])                            # NaN counts as zero weight
    np.testing.assert_array_equal(w.W, [0, 1])
    w = Weights([np.inf, 0.0, np.inf])
    np.testing.assert_array_equal(w.W, [0.5, 0, 0.5])
    w2 = Weights([0.0, 0.0]).add([-np.inf, np.log(2)])
    np.testing.assert_array_equal(w2.W, [0, 1])


# ----------------------------------------------------------------------------------------------
# augmented state
# ----------------------------------------------------------------------------------------------

def test_take_indexes_every_array():
    state = {"poses": np.arange(8.0).reshape(4, 2), "id": np.arange(4), "hist": np.arange(24).reshape(4, 3, 2)}
    out = take(state, [3, 3, 0, 1])
    np.testing.assert_array_equal(out["id"], [3, 3, 0, 1])
    np.testing.assert_array_equal(out["poses"], state["poses"][[3, 3, 0, 1]])
    np.testing.assert_array_equal(out["hist"][1], state["hist"][3])
    out["id"][0] = 99
    assert state["id"][3] == 3                           # new arrays


class _Tagged:
    """Deterministic dynamics: pose_p = 1000·id_p + t, and a history of the particle's own last 3 poses."""

    def init(self, poses0, P, rng):
        return {"poses": np.zeros((P, 1)), "id": np.arange(P), "t": np.zeros(P, dtype=np.int64),
                "hist": np.full((P, 3), -1.0)}

    def propagate(self, state, rng):
        t = state["t"] + 1
        hist = np.concatenate([state["poses"], state["hist"][:, :-1]], axis=1)
        return {"poses": (1000.0 * state["id"] + t)[:, None], "id": state["id"], "t": t, "hist": hist}

    def diffuse(self, state, scale, rng):
        return dict(state)


def test_augmented_arrays_follow_their_particles():
    assert isinstance(_Tagged(), Dynamics)
    P = 50
    # favour particles with an even id, strongly: resampling must duplicate and drop some
    loglik = lambda poses: np.where((poses[:, 0] // 1000) % 2 == 0, 0.0, -2.0)
    for filt in (SIR(_Tagged(), "multinomial"), AnnealedPF(_Tagged(), layers=3)):
        seen = []
        tr = run_filter(filt, np.zeros(1), P, [loglik] * 6, np.random.default_rng(0),
                        on_frame=lambda t, s: seen.append(s.weighted.state["id"].copy()))
        st = tr.final.state
        assert len(np.unique(st["id"])) < P                              # resampling did happen
        np.testing.assert_array_equal(st["poses"][:, 0], 1000.0 * st["id"] + 6)
        for k in range(3):                                               # hist[:, k] = pose at t − 1 − k
            np.testing.assert_array_equal(st["hist"][:, k], 1000.0 * st["id"] + 5 - k)
        assert len(seen) == 6 and tr.resampled.all()


# ----------------------------------------------------------------------------------------------
# SIR against the Kalman filter
# ----------------------------------------------------------------------------------------------

F = np.array([[1.0, 1.0], [0.0, 1.0]])             # constant velocity
Q = np.array([[1 / 3, 1 / 2], [1 / 2, 1.0]]) * 0.5
H = np.array([[1.0, 0.0]])
RV = 1.0
M0, P0 = np.array([0.0, 1.0]), np.diag([1.0, 0.5])


class _LinearGaussian:
    """x_t = F x_{t-1} + N(0, Q); x_0 ~ N(M0, P0)."""

    def init(self, poses0, P, rng):
        return {"poses": M0 + rng.standard_normal((P, 2)) @ np.linalg.cholesky(P0).T}

    def propagate(self, state, rng):
        x = state["poses"]
        return {"poses": x @ F.T + rng.standard_normal(x.shape) @ np.linalg.cholesky(Q).T}

    def diffuse(self, state, scale, rng):
        return dict(state)


def _kalman(ys):
    m, P = M0.copy(), P0.copy()
    out = []
    for y in ys:
        m, P = F @ m, F @ P @ F.T + Q
        S = H @ P @ H.T + RV
        K = P @ H.T / S
        m = m + (K * (y - H @ m)).ravel()
        P = (np.eye(2) - K @ H) @ P
        out.append((m.copy(), np.diag(P).copy()))
    return out


def test_sir_matches_kalman_mean_and_variance():
    """P = 2000, 25 frames of a 2-D constant-velocity model observed in position.

    Tolerances: at every frame |Δmean| ≤ 0.3 σ_KF and |var / var_KF − 1| ≤ 0.35; averaged over frames
    0.08 σ_KF and 0.1. Over 40 seeds the worst frame reached 0.25 σ and 0.28 (after an outlying
    observation with ESS ≈ 120), the typical Monte Carlo error being σ_KF / √ESS ≈ 0.03 σ_KF."""
    rng = np.random.default_rng(11)
    x = M0 + np.linalg.cholesky(P0) @ rng.standard_normal(2)
    ys = []
    for _ in range(25):
        x = F @ x + np.linalg.cholesky(Q) @ rng.standard_normal(2)
        ys.append(x[0] + np.sqrt(RV) * rng.standard_normal())
    kf = _kalman(ys)
    logliks = [(lambda poses, y=y: -0.5 * (poses[:, 0] - y) ** 2 / RV) for y in ys]
    var = []
    tr = run_filter(SIR(_LinearGaussian()), None, 2000, logliks, np.random.default_rng(12),
                    on_frame=lambda t, s: var.append(weighted_variance(s.weighted.poses, s.weighted.weights.W)))
    m_kf = np.array([m for m, _ in kf])
    v_kf = np.array([v for _, v in kf])
    z = np.abs(tr.estimates - m_kf) / np.sqrt(v_kf)                 # (T, 2) mean error in units of σ_KF
    r = np.abs(np.array(var) / v_kf - 1)                            # (T, 2) relative variance error
    assert z.max() <= 0.3 and r.max() <= 0.35, (z.max(), r.max())
    assert z.mean() < 0.08 and r.mean() < 0.1, (z.mean(), r.mean())
    assert np.all(tr.ess > 100) and not tr.degenerate.any()


def test_sir_log_mean_is_the_marginal_likelihood_and_threshold_zero_accumulates():
    dyn = BaselineDynamics(0.0)                           # particles stay where they start
    x0 = np.array([0.5])
    P = 6
    # frame t scores a particle by -(t+1)·x²: weights stay uniform, log_mean = -(t+1)·0.25
    logliks = [(lambda poses, t=t: -(t + 1) * poses[:, 0] ** 2) for t in range(3)]
    tr = run_filter(SIR(dyn, ess_threshold=0.0), x0, P, logliks, np.random.default_rng(0))
    np.testing.assert_allclose(tr.log_mean, [-0.25, -0.5, -0.75])
    assert not tr.resampled.any()
    np.testing.assert_allclose(tr.final.weights.lw, -1.5)     # lw accumulates without resampling
    tr = run_filter(SIR(dyn), x0, P, logliks, np.random.default_rng(0))
    assert tr.resampled.all()
    np.testing.assert_allclose(tr.final.weights.lw, 0.0)


def test_mean_map_and_component_counts():
    poses = np.array([[0.0, 1.0], [2.0, 3.0], [4.0, -1.0]])
    W = np.array([0.5, 0.25, 0.25])
    np.testing.assert_allclose(weighted_mean(poses, W), [1.5, 1.0])
    filt = SIR(BaselineDynamics(0.0), estimate="map")
    np.testing.assert_array_equal(filt.estimate({"poses": poses}, Weights(np.log(W))), [0.0, 1.0])
    np.testing.assert_allclose(weighted_counts([1, 0, 1], W, 3), [0.25, 0.75, 0.0])


def test_degenerate_frame_does_not_stop_the_filter():
    filt = SIR(BaselineDynamics(0.1))
    lls = [lambda p: np.zeros(len(p)), lambda p: np.full(len(p), -np.inf), lambda p: -p[:, 0] ** 2]
    tr = run_filter(filt, np.zeros(2), 20, lls, np.random.default_rng(0))
    np.testing.assert_array_equal(tr.degenerate, [False, True, False])
    assert tr.ess[1] == 0.0 and np.isfinite(tr.estimates).all() and tr.log_mean[1] == -np.inf


# ----------------------------------------------------------------------------------------------
# annealing
# ----------------------------------------------------------------------------------------------

def test_anneal_beta_hits_the_survival_rate():
    rng = np.random.default_rng(0)
    ll = -0.5 * rng.standard_normal(400) ** 2 * 1e4
    for target in (0.2, 0.5, 0.8):
        b = anneal_beta(ll, target)
        assert Weights(b * ll).ESS / 400 == pytest.approx(target, abs=2e-4)
    ll_inf = ll.copy()
    ll_inf[:300] = -np.inf                                # only 100 / 400 finite: ESS/P ≤ 0.25 at any β
    b = anneal_beta(ll_inf, 0.5)
    assert Weights(b * ll_inf).ESS == pytest.approx(100, rel=1e-6)
    assert anneal_beta(np.full(5, -3.0), 0.5) == 1.0      # ties: nothing to choose
    assert anneal_beta(np.full(5, -np.inf), 0.5) == 1.0
    assert anneal_beta(ll, 0.5, beta_max=1e-9) == 1e-9    # capped
    assert anneal_beta([0.0, -1.0], 0.9) > 0              # ESS/P ≥ 0.5 for any β: the largest useful β


def _beta_cases(rng):
    """Log-likelihood vectors of many shapes: Gaussian, heavy-tailed, ties, −inf / NaN holes, tiny P."""
    for trial in range(600):
        P = int(rng.choice([2, 3, 17, 200, 1000]))
        kind = trial % 6
        scale = 10 ** rng.uniform(-3, 6)
        if kind == 0:
            ll = -0.5 * rng.standard_normal(P) ** 2 * scale
        elif kind == 1:
            ll = -rng.exponential(1.0, P) * scale
        elif kind == 2:
            ll = rng.normal(0, 1, P) * scale
            ll[rng.random(P) < 0.3] = -np.inf
        elif kind == 3:
            ll = np.round(rng.normal(0, 3, P))                                  # ties
        elif kind == 4:
            ll = -rng.standard_normal(P) ** 2 * 1e4
            ll[rng.random(P) < 0.5] = np.nan
        else:
            ll = -np.abs(rng.standard_cauchy(P)) * scale
        yield ll, float(rng.choice([0.1, 0.5, 0.9])), (None if trial % 4 else 10 ** rng.uniform(-6, 3))


def test_fast_anneal_beta_is_bit_identical_to_the_plain_bisection():
    rng = np.random.default_rng(1)
    n = 0
    for ll, survival, beta_max in _beta_cases(rng):
        a = anneal_beta(ll, survival, beta_max)
        b = anneal_beta_reference(ll, survival, beta_max)
        assert a == b, (ll[:5], survival, beta_max, a, b)
        n += 1
    assert n == 600
    assert anneal_beta([0.0, np.inf, -1.0], 0.5) == anneal_beta_reference([0.0, np.inf, -1.0], 0.5) == 1.0


def test_approximate_ess_is_within_its_error_bound():
    rng = np.random.default_rng(2)
    e = np.empty(1000)
    for beta in (1e-6, 1e-2, 0.3, 3.0, 30.0, 700.0):
        d = -rng.exponential(1.0, 1000) * 10 ** rng.uniform(-2, 2)
        d[rng.integers(1000)] = 0.0
        assert abs(_ess_fraction_approx(d, beta, 1000, e) - _ess_fraction(d, beta, 1000)) < 1e-9


def test_diffusion_draws_the_same_numbers_as_the_plain_formula():
    x = np.random.default_rng(0).normal(size=(50, 7))
    std = np.linspace(0.1, 2.0, 7)
    got = gaussian_diffusion(x, std, np.random.default_rng(5), scale=0.25)
    want = x + (0.25 * std) * np.random.default_rng(5).standard_normal(x.shape)
    np.testing.assert_array_equal(got, want)
    assert got is not x and not np.shares_memory(got, x)


@pytest.mark.parametrize("kind", ["sir", "annealed"])
def test_a_stopwatch_around_dynamics_and_likelihood_changes_no_number(kind):
    def loglik(x):
        return -(x ** 2).sum(axis=1)

    def make(dyn):
        return AnnealedPF(dyn, layers=3) if kind == "annealed" else SIR(dyn)

    plain = run_filter(make(BaselineDynamics(0.1)), np.zeros((2, 2)), 40, [loglik] * 3, np.random.default_rng(0))
    watch = Stopwatch()
    timed = run_filter(make(watch.dynamics(BaselineDynamics(0.1))), np.zeros((2, 2)), 40,
                       [watch.likelihood(loglik)] * 3, np.random.default_rng(0))
    np.testing.assert_array_equal(timed.estimates, plain.estimates)
    np.testing.assert_array_equal(timed.ess, plain.ess)
    assert watch.seconds["predict"] > 0 and watch.seconds["likelihood"] > 0
    assert not hasattr(make(BaselineDynamics(0.1)), "seconds")          # the filter holds no clock


def test_annealed_filter_recovers_a_static_state():
    target = np.array([1.0, -2.0, 0.5])
    loglik = lambda poses: -0.5 * ((poses - target) ** 2).sum(axis=1) / 0.05 ** 2
    filt = AnnealedPF(BaselineDynamics(0.3, init_std=1.0), layers=5, survival=0.5, shrink=0.5)
    layer_ess = []
    tr = run_filter(filt, np.zeros(3), 300, [loglik] * 8, np.random.default_rng(3),
                    on_frame=lambda t, s: layer_ess.append(s.layer_ess))
    assert np.linalg.norm(tr.estimates[-1] - target) < 0.04, tr.estimates[-1]
    np.testing.assert_allclose(np.array(layer_ess) / 300, 0.5, atol=2e-4)   # every layer at the survival rate
    assert tr.betas.shape == (8, 5) and np.all(np.diff(tr.betas, axis=1) > 0)  # sharper as the cloud narrows
    assert np.linalg.norm(tr.estimates[0] - target) > np.linalg.norm(tr.estimates[-1] - target)


# ----------------------------------------------------------------------------------------------
# settings, construction, reproducibility
# ----------------------------------------------------------------------------------------------

def test_make_filter_from_settings():
    s = from_dict(TrackerSettings, {"filter": "annealed", "annealing": {"layers": 3, "survival": 0.4},
                                    "resampling": "residual", "diffusion": {"position": 10.0, "angle": 0.1}})
    dyn = BaselineDynamics(s.diffusion.std())
    f = make_filter(s, dyn)
    assert isinstance(f, AnnealedPF) and f.layers == 3 and f.survival == 0.4 and f.resampling == "residual"
    std = s.diffusion.std()
    assert std.shape == (40,) and np.all(std[:3] == 10.0) and np.all(std[3:] == 0.1)
    assert isinstance(make_filter(TrackerSettings(), dyn), SIR)
    s = from_dict(TrackerSettings, {"prior_diffusion": {"angle": 0.02}})   # a partial section keeps its defaults
    assert (s.prior_diffusion.position, s.prior_diffusion.angle) == (2.0, 0.02)
    with pytest.raises(InputError, match="tracker.resampling"):
        SIR(dyn, resampling="stratifed")
    with pytest.raises(InputError, match=r"tracker\.annealing\.survival"):
        from_dict(TrackerSettings, {"annealing": {"survival": 1.5}}, file="x.yaml", keypath="tracker")


@pjit
def _ll_kernel(poses, out):
    for p in numba.prange(poses.shape[0]):
        s = 0.0
        for d in range(poses.shape[1]):
            s += (poses[p, d] - 0.3) ** 2
        out[p] = -s / 0.02


def _parallel_loglik(poses):
    out = np.empty(poses.shape[0])
    _ll_kernel(np.ascontiguousarray(poses), out)
    return out


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 Numba threads")
@pytest.mark.parametrize("kind", ["sir", "annealed"])
def test_same_seed_same_result_at_1_and_2_threads(kind):
    s = TrackerSettings(particles=64, filter=kind)
    results = []
    before = numba.get_num_threads()
    try:
        for n in (1, 2):
            set_threads(n)
            filt = make_filter(s, BaselineDynamics(0.1))
            tr = run_filter(filt, np.zeros(4), s.particles, [_parallel_loglik] * 5, np.random.default_rng(42))
            results.append(tr)
    finally:
        set_threads(before)
    a, b = results
    np.testing.assert_array_equal(a.estimates, b.estimates)
    np.testing.assert_array_equal(a.ess, b.ess)
    np.testing.assert_array_equal(a.final.poses, b.final.poses)
    c = run_filter(make_filter(s, BaselineDynamics(0.1)), np.zeros(4), 64, [_parallel_loglik] * 5,
                   np.random.default_rng(43))
    assert not np.array_equal(a.estimates, c.estimates)


# ----------------------------------------------------------------------------------------------
# the tracker's pose likelihood (fasttrack.tracking.scoring)
# ----------------------------------------------------------------------------------------------

def test_pose_likelihood_equals_fk_cones_validity_then_the_image_likelihood():
    from fasttrack.body.kinematics import cones, forward_kinematics, validity
    from fasttrack.body.model import body_from_lengths, rest_pose
    from fasttrack.tracking.scoring import PoseLikelihood
    from fasttrack.vision.camera import look_at
    from fasttrack.bench.track import TwoPassLikelihood
    from fasttrack.vision.likelihood import log_likelihood
    from fasttrack.vision.naive import make_synthetic_observation
    from fasttrack.vision.settings import LikelihoodSettings
    body = body_from_lengths(1750.0)
    x = rest_pose(body)
    cams = [look_at("A", (3000, 0, 1800), (0, 0, 950), focal=700.0), look_at("B", (0, 3500, 1800), (0, 0, 950))]
    obs = make_synthetic_observation(x, body, cams, scale=0.25)
    poses = x + np.random.default_rng(0).normal(0, 0.15, (64, 40)) * np.r_[[300.0] * 3, [1.0] * 37]
    st = LikelihoodSettings()
    R, t = forward_kinematics(poses, body)
    c = cones(R, t, body)
    want = log_likelihood(c, body.radii, validity(poses, body, c), obs, st)       # three separate kernels
    assert np.isfinite(want).any() and not np.isfinite(want).all()
    lik = PoseLikelihood(body, st)                                                # one fused kernel
    np.testing.assert_array_equal(lik.bind(obs)(poses), want)
    assert lik.calls == 1 and lik.seconds["kinematics"] == 0 and lik.seconds["likelihood"] > 0
    two = TwoPassLikelihood(body, st)                                             # FK pass, then the image kernel
    np.testing.assert_array_equal(two.bind(obs)(poses), want)
    assert two.seconds["kinematics"] > 0 and two.seconds["likelihood"] > 0


def test_fused_pose_likelihood_gives_the_validity_and_energies_of_the_separate_passes():
    from fasttrack.body.kinematics import pose_cones_validity
    from fasttrack.body.model import body_from_lengths, rest_pose
    from fasttrack.tracking.scoring import pose_likelihood
    from fasttrack.vision.camera import look_at
    from fasttrack.vision.likelihood import likelihood_energies
    from fasttrack.vision.naive import make_synthetic_observation
    from fasttrack.vision.settings import LikelihoodSettings
    body = body_from_lengths(1600.0)
    x = rest_pose(body)
    cams = [look_at("A", (3000, 500, 1800), (0, 0, 950)), look_at("B", (-500, 3500, 1500), (0, 0, 950))]
    obs = make_synthetic_observation(x, body, cams, scale=0.25)
    poses = x + np.random.default_rng(1).normal(0, 0.2, (40, 40)) * np.r_[[200.0] * 3, [1.0] * 37]
    poses[5, 10] = np.nan                                                         # invalid: NaN
    poses[6, 12] = 50.0                                                           # invalid: outside a limit
    st = LikelihoodSettings(silhouette=0.5, bidirectional=1.0, edge=0.7)          # every term computed
    c, v = pose_cones_validity(poses, body)
    want_logp, want_e = likelihood_energies(c, body.radii, v, obs, st)
    logp, valid, e = pose_likelihood(poses, body, obs, st)
    np.testing.assert_array_equal(valid, v)
    assert not valid[5] and not valid[6] and valid.sum() > 20
    np.testing.assert_array_equal(logp, want_logp)
    np.testing.assert_array_equal(np.isnan(e), np.isnan(want_e))
    np.testing.assert_array_equal(e[valid], want_e[valid])
    # reused buffers of the right shape are filled, not replaced
    vb, eb = np.zeros(40, dtype=bool), np.zeros((40, 2, 3))
    _, v2, e2 = pose_likelihood(poses, body, obs, st, vb, eb)
    assert v2 is vb and e2 is eb and np.array_equal(vb, v)
