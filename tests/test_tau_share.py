"""τ chosen on the training data (a method's ``tau_share``, a departure): the free-energy gap between a
mixture's two best components at a history's chain start, and the temperature that draws the runner-up
with the stated probability."""
import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from fasttrack.config import load_config
from fasttrack.errors import InputError
from fasttrack.experiment import plan, runner
from fasttrack.models import energy
from fasttrack.models.model import MotionModel
from fasttrack.models.params import init_params
from fasttrack.motion.datasets import train_sequences
from fasttrack.motion.representation import Normalizer, to_invariant

from conftest import TINY


def mixture(K=3, D=40, H=6, order=1, seed=0, scale=1.0):
    rng = np.random.default_rng(seed)
    p = init_params(K, D, H, order, rng)
    p = dataclasses.replace(p, W=p.W * 0 + rng.normal(0, scale, p.W.shape),
                            C=rng.normal(0, scale, p.C.shape), A=rng.normal(0, 0.1 * scale, p.A.shape))
    return MotionModel(p, normalizer=Normalizer(rng.normal(0, 0.1, D), rng.uniform(0.5, 2.0, D)))


def free_energy_loop(p, x, h, k):
    """F_k(x|h) = ½‖x − (C_k + h A_k)‖² − Σ_j log(1 + exp(x W_k[:, j] + Dh_k[j] + h B_k[:, j])), one item."""
    c = p.C[k] + h @ p.A[k]
    a = x @ p.W[k] + p.Dh[k] + h @ p.B[k]
    return 0.5 * float(np.sum((x - c) ** 2)) - float(sum(np.logaddexp(0.0, aj) for aj in a))


def test_gaps_are_the_runner_up_minus_the_best_free_energy_at_the_chain_start():
    m = mixture()
    p, D = m.params, m.dim
    h = np.random.default_rng(3).normal(0, 1, (7, D))
    gaps = energy.component_gaps(p, h)
    for i in range(len(h)):
        F = sorted(free_energy_loop(p, h[i, :D], h[i], k) for k in range(3))
        assert gaps[i] == pytest.approx(F[1] - F[0], rel=1e-10, abs=1e-9)
    assert np.all(gaps >= 0)
    single = mixture(K=1)
    with pytest.raises(ValueError, match="single CRBM"):
        energy.component_gaps(single.params, h)


def test_the_share_temperature_draws_the_runner_up_with_the_share_at_the_median_gap():
    gaps = np.array([10.0, 640.0, 600.0, 700.0, 5.0])
    tau = energy.share_temperature(gaps, 0.01)
    assert tau == pytest.approx(600.0 / np.log(100.0))
    # two components with a gap of the median: p(runner-up) / p(best) = exp(−600/τ) = 0.01
    m = mixture(K=2, seed=4)
    h = np.random.default_rng(5).normal(0, 1, (1, m.dim))
    post = m.component_posterior(h[:, :m.dim], h, tau=energy.share_temperature(energy.component_gaps(m.params, h), 0.05))
    assert post.min() / post.max() == pytest.approx(0.05, rel=1e-9)
    for bad in (0.0, 1.0, -0.2):
        with pytest.raises(ValueError, match="share must lie in"):
            energy.share_temperature(gaps, bad)


def test_training_temperature_reads_the_training_takes_with_the_priors_normaliser(tiny_run):
    cfg = load_config(TINY, {"output": str(tiny_run), "methods": [
        {"name": "mix", "dynamics": "model", "model": {"components": 3}, "tau_share": 0.02}]})
    method = plan.method_by_name(cfg, "mix")
    m = mixture(scale=0.3, seed=8)
    tau = runner.training_temperature(cfg, method, m)
    z = [m.normalizer.encode(to_invariant(s.poses)) for s in train_sequences(cfg.data)]
    gaps = []
    for zs in z:
        for t in range(1, len(zs)):
            h = zs[t - 1]
            gaps.append(np.diff(sorted(free_energy_loop(m.params, h, h, k) for k in range(3)))[0])
    assert tau == pytest.approx(np.median(gaps) / np.log(50.0), rel=1e-9)
    crbm = plan.method_by_name(load_config(TINY, {"output": str(tiny_run)}), "crbm")
    with pytest.raises(InputError, match="tau_share chooses a mixture's temperature"):
        runner.training_temperature(cfg, dataclasses.replace(crbm, tau_share=0.02), mixture(K=1))


@pytest.mark.parametrize("method, message", [
    ({"name": "t", "dynamics": "model", "tau_share": 1.5}, r"tau_share must lie in \(0, 1\)"),
    ({"name": "t", "dynamics": "model", "tau_share": 0.01, "tau": 100.0}, "give tau or tau_share, not both"),
    ({"name": "t", "dynamics": "baseline", "tau_share": 0.01}, "tau_share needs a learned prior"),
])
def test_a_bad_tau_share_is_a_one_line_error(tmp_path, method, message):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({"name": "c", "output": str(tmp_path / "out"), "methods": [method]}))
    with pytest.raises(InputError, match=r"c\.yaml: methods.*" + message):
        load_config(cfg)


def test_a_tau_share_track_records_and_reports_the_chosen_temperature(tmp_path):
    """End to end on the tiny config: the job file keeps the τ the method chose, the one
    :func:`training_temperature` gives for its prior, and report.md names it."""
    import h5py
    from fasttrack.experiment import artefacts
    from fasttrack.models.io import load_model
    cfg = load_config(TINY, {"output": str(tmp_path / "out"), "tracker": {"frames": 4},
                             "evaluation": {"runs": 1},
                             "methods": [{"name": "mix", "dynamics": "model", "model": {"components": 2},
                                          "tau_share": 0.05}]})
    report = runner.run_all(cfg)
    method = plan.method_by_name(cfg, "mix")
    want = runner.training_temperature(cfg, method, load_model(artefacts.method_models(cfg, method)[0]))
    job = next((tmp_path / "out" / "jobs").glob("mix__*.h5"))
    with h5py.File(job, "r") as f:
        assert float(f.attrs["prior_tau"]) == pytest.approx(want, rel=1e-12)
    assert f"mix τ {round(want, 1):g} (share 0.05)" in Path(report).read_text()
