"""The wiring between the stages: mutations that a wrong connection makes, and that other tests miss.

* the runner tracks a model method with the learned prior (not with Baseline dynamics);
* ``fasttrack.kernels`` exports the very functions it names;
* the energy kernels agree with enumeration at sizes where every vector lane is used (D ≥ 8, H ≥ 8);
* the retargeting constants keep their documented values.
"""
import dataclasses
import math

import numpy as np
import pytest
from scipy.special import logsumexp

import fasttrack.kernels as kernels
from fasttrack.body import kinematics
from fasttrack.config import load_config
from fasttrack.experiment import artefacts, plan, runner, takes
from fasttrack.models import cd, energy, io as model_io, kernels as kn, naive, predict
from fasttrack.models.params import init_params
from fasttrack.motion import retarget
from fasttrack.tracking import scoring
from fasttrack.tracking.dynamics import BaselineDynamics
from fasttrack.tracking.prior_dynamics import PriorDynamics
from fasttrack.vision import likelihood, outline, project, raster
from fasttrack.vision.observe import StoredObservations

from conftest import TINY


# ----------------------------------------------------------------------------------------------
# the runner wires the prior
# ----------------------------------------------------------------------------------------------

def _track(cfg, take, method, seed=0):
    m = plan.method_by_name(cfg, method)
    with StoredObservations(artefacts.observations_path(cfg), take.cameras, ("BW1", "BW2")) as obs:
        res, _ = runner.track(cfg, m, artefacts.method_models(cfg, m), obs, take.poses, take.body, seed)
    return res


@pytest.fixture(scope="module")
def tiny_cfg(tiny_run):
    cfg = load_config(TINY, {"output": str(tiny_run)})
    return cfg, takes.load_take(takes.take_dir(cfg))


def test_model_method_is_tracked_with_the_learned_prior(tiny_cfg):
    cfg, take = tiny_cfg
    m = plan.method_by_name(cfg, "crbm")
    path, lower = artefacts.method_models(cfg, m)
    dyn = runner.make_dynamics(cfg, m, (path, lower))
    assert isinstance(dyn, PriorDynamics) and not isinstance(dyn, BaselineDynamics)
    stored = model_io.load_model(path)
    np.testing.assert_array_equal(dyn.model.params.W, stored.params.W)     # the prior trained for it
    assert isinstance(runner.make_dynamics(cfg, plan.method_by_name(cfg, "baseline"), (None, None)),
                      BaselineDynamics)
    base, crbm = _track(cfg, take, "baseline"), _track(cfg, take, "crbm")
    assert np.abs(base["estimates"] - crbm["estimates"]).max() > 10.0     # mm / rad: different tracks


def test_with_a_flat_likelihood_the_crbm_follows_the_priors_prediction(tiny_cfg):
    """σ → ∞: the weights are uniform, so each estimate is the mean of the dynamics' prediction.

    The walk moves ~30 mm per frame; a CRBM trained on walks predicts the motion forward, while the
    zero-order Baseline's mean stays where it started (its noise has zero mean).
    """
    cfg, take = tiny_cfg
    flat = dataclasses.replace(cfg, likelihood=dataclasses.replace(cfg.likelihood, sigma=1e6))
    x0 = take.poses[1, :2]
    base, crbm = _track(flat, take, "baseline"), _track(flat, take, "crbm")
    n = len(crbm["frames"])
    truth = take.poses[crbm["frames"], :2] - x0
    ahead = truth[-1] / np.linalg.norm(truth[-1])
    moved = (crbm["estimates"][:, :2] - x0) @ ahead                   # along the true walking direction
    assert np.all(np.diff(moved) > 15.0) and moved[-1] > 15.0 * n, moved
    assert np.abs(base["estimates"][:, :2] - x0).max() < 0.5 * moved[-1]
    # the first estimate is the mean of one prediction from the start (the filter's own draw order)
    dyn = runner.make_dynamics(flat, plan.method_by_name(flat, "crbm"),
                               artefacts.method_models(flat, plan.method_by_name(flat, "crbm")))
    rng = np.random.default_rng([int(flat.seed), 0])
    state = dyn.propagate(dyn.init(crbm["init_poses"], flat.tracker.particles, rng), rng)
    np.testing.assert_allclose(crbm["estimates"][0, :3], state["poses"][:, :3].mean(axis=0), atol=1.0)


# ----------------------------------------------------------------------------------------------
# fasttrack.kernels
# ----------------------------------------------------------------------------------------------

#: every name of fasttrack.kernels and the function it must be (by identity)
KERNEL_OWNERS = {
    "fk_kernel": (kinematics, "fk_kernel"),
    "cones_kernel": (kinematics, "cones_kernel"),
    "validity_kernel": (kinematics, "validity_kernel"),
    "pose_cones_validity_kernel": (kinematics, "pose_cones_validity_kernel"),
    "cd_kernel": (cd, "_cd_fused"),
    "predict_kernel": (predict, "_predict_kernel"),
    "likelihood_kernel": (likelihood, "likelihood_kernel"),
    "pose_likelihood_kernel": (scoring, "pose_likelihood_kernel"),
    "project_kernel": (project, "project_kernel"),
    "outline_kernel": (outline, "outline_kernel"),
    "counts_kernel": (raster, "counts_kernel"),
    "raster_kernel": (raster, "raster_kernel"),
}


def test_kernels_exports_the_functions_it_names():
    assert sorted(kernels.__all__) == sorted(KERNEL_OWNERS)
    for name, (module, attr) in KERNEL_OWNERS.items():
        assert getattr(kernels, name) is getattr(module, attr), name


# ----------------------------------------------------------------------------------------------
# energy kernels at sizes that fill every lane (D ≥ 8, H ≥ 8)
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("n", [1, 3, 4, 5, 7, 8, 9, 11, 16, 17, 23, 40])
def test_half_sq_dist_sums_every_term(n):
    rng = np.random.default_rng(n)
    x, c = rng.normal(size=n), rng.normal(size=n)
    want = 0.5 * math.fsum((x - c) ** 2)
    assert kn.half_sq_dist(x, c) == pytest.approx(want, rel=1e-14)
    for i in range(n):                          # each term counts: a dropped lane drops some
        y = x.copy()
        y[i] += 1.0
        assert kn.half_sq_dist(y, c) == pytest.approx(want + (x[i] - c[i]) + 0.5, rel=1e-13)


@pytest.mark.parametrize("n", [8, 9, 16, 19, 40, 100])
def test_softplus_sum_sums_every_term(n):
    rng = np.random.default_rng(n)
    a = rng.normal(scale=3.0, size=n)
    e = np.exp(-np.abs(a))
    want = math.fsum(np.logaddexp(0.0, a))
    assert kn.softplus_sum(a, e, 0, n) == pytest.approx(want, rel=1e-13)
    assert kn.softplus_sum(a, e, 3, n) == pytest.approx(math.fsum(np.logaddexp(0.0, a[3:])), rel=1e-13)


BIG_CASES = [(1, 8, 8, 1), (2, 11, 9, 1), (2, 16, 10, 2), (3, 9, 8, 3)]


def _model(K, D, H, N, seed):
    rng = np.random.default_rng(seed)
    p = init_params(K, D, H, N, rng, scale=0.4)
    p.C[:] = rng.normal(size=p.C.shape)
    p.Dh[:] = rng.normal(size=p.Dh.shape)
    return p, rng


@pytest.mark.parametrize("K,D,H,N", BIG_CASES)
def test_free_energy_and_posterior_match_enumeration_at_full_width(K, D, H, N):
    p, rng = _model(K, D, H, N, seed=D + H)
    X = rng.normal(size=(3, D))
    Hh = rng.normal(size=(3, N * D))
    F = energy.free_energy(p, X, Hh)
    chat, dhat = p.history_terms(Hh)
    Z = naive.hidden_states(H)
    for t in range(3):
        Fk = np.empty(K)
        kn.component_energies(X[t], chat[t], dhat[t], p.W, np.empty(K * H), np.empty(K * H), Fk)
        for k in range(K):                      # F_k = −log Σ_z exp(−E(x, z, k)) over all 2^H states
            E = energy.energy(p, np.repeat(X[t:t + 1], len(Z), 0), Z, np.repeat(Hh[t:t + 1], len(Z), 0), k)
            exact = -logsumexp(-E)
            assert F[t, k] == pytest.approx(exact, rel=1e-11, abs=1e-10)
            assert Fk[k] == pytest.approx(exact, rel=1e-11, abs=1e-10)
            w = np.exp(-E - logsumexp(-E))
            np.testing.assert_allclose(energy.hidden_conditional(p, X[t:t + 1], Hh[t:t + 1], k)[0], w @ Z,
                                       rtol=1e-9, atol=1e-12)
        post = energy.component_posterior(p, X[t:t + 1], Hh[t:t + 1], 1.0)[0]
        exactF = naive.exact_free_energy(p, X[t], Hh[t])
        np.testing.assert_allclose(post, np.exp(-exactF - logsumexp(-exactF)), rtol=1e-10)


# ----------------------------------------------------------------------------------------------
# retargeting constants (documented in fasttrack.motion.retarget)
# ----------------------------------------------------------------------------------------------

def test_retargeting_constants_are_pinned():
    assert retarget.AXIS_WEIGHT == 100.0          # a segment's own axis counts 100× its cross axes
    assert retarget.HINGE_BLEND == 0.05           # a nearly straight limb's hinge falls back on the reference
