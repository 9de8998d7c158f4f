"""`fasttrack run` end to end on configs/tiny.yaml: studio → observations → CRBM → tracking → report."""
import dataclasses
from pathlib import Path

import h5py
import numpy as np
import pytest

from fasttrack._jit import set_threads
from fasttrack.cli import main
from fasttrack.config import load_config
from fasttrack.tracking import runner

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "configs" / "tiny.yaml"


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny")
    rc = main(["run", str(TINY), "--output", str(out), "--frames", "6"])
    assert rc == 0
    return out


def test_run_writes_report_results_plots_overlay(tiny_run):
    out = tiny_run
    report = (out / "report.md").read_text()
    assert "| baseline |" in report and "| crbm |" in report
    assert (out / "errors.png").stat().st_size > 1000
    assert sorted(p.name for p in out.glob("overlay_*.avi")) == ["overlay_baseline_BW1.avi", "overlay_crbm_BW1.avi"]
    with h5py.File(out / "results.h5", "r") as f:
        keys = sorted(k for k in f.keys() if "__" in k)
        assert keys == ["baseline__BW1-BW2__s0", "baseline__BW1-BW2__s1", "crbm__BW1-BW2__s0", "crbm__BW1-BW2__s1"]
        g = f["crbm__BW1-BW2__s0"]
        T = g["errors"].shape[0]
        assert T == 4                                   # frames 2..5 tracked from the first two true poses
        assert g["estimates"].shape == (T, 40) and g["posterior"].shape == (T, 1)
        assert np.all(np.isfinite(g["errors"][()])) and np.all(g["errors"][()] < 500)
        # per-frame error is the mean over the 15 markers of the stored marker errors
        np.testing.assert_allclose(g["errors"][()], g["marker_errors"][()].mean(axis=1))
        assert "tiny" in f.attrs["config"]


def test_rerun_reuses_everything(tiny_run, capsys):
    jobs = sorted((tiny_run / "jobs").glob("*.h5"))
    mtimes = [p.stat().st_mtime_ns for p in jobs]
    assert main(["run", str(TINY), "--output", str(tiny_run), "--frames", "6"]) == 0
    assert [p.stat().st_mtime_ns for p in jobs] == mtimes
    err = capsys.readouterr().err
    assert "reusing" in err and "training" not in err


def test_same_seed_same_result_at_1_and_2_threads(tiny_run):
    cfg = load_config(TINY, {"output": str(tiny_run)})
    cfg = dataclasses.replace(cfg, tracker=dataclasses.replace(cfg.tracker, frames=5))
    take = runner.load_truth(runner.take_dir(cfg))
    method = runner.method_by_name(cfg, "crbm")
    models = runner.method_models(cfg, method)
    results = []
    for threads in (1, 2):
        set_threads(threads)
        obs = runner.StoredObservations(runner.observations_path(cfg), take.cameras, ("BW1", "BW2"))
        res, _ = runner.track(cfg, method, models, obs, take.poses, take.body, seed=3, frames=5)
        obs.close()
        results.append(res)
    np.testing.assert_array_equal(results[0]["estimates"], results[1]["estimates"])
    np.testing.assert_array_equal(results[0]["ess"], results[1]["ess"])


def test_unknown_method_is_a_one_line_error(tiny_run, capsys):
    assert main(["track", str(TINY), "--output", str(tiny_run), "--method", "crbn"]) == 2
    err = capsys.readouterr().err
    assert "no method named 'crbn'" in err and err.count("\n") == 1


def test_changed_settings_rerun_stale_jobs(tiny_run):
    jobs = sorted((tiny_run / "jobs").glob("*.h5"))
    mtimes = [p.stat().st_mtime_ns for p in jobs]
    assert main(["run", str(TINY), "--output", str(tiny_run), "--frames", "6", "--particles", "32"]) == 0
    assert all(p.stat().st_mtime_ns != m for p, m in zip(jobs, mtimes))
    cfg = load_config(TINY, {"output": str(tiny_run), "tracker": {"frames": 6, "particles": 32}})
    assert all(runner.job_is_current(cfg, j) for j in runner.plan_jobs(cfg))
    cfg_old = load_config(TINY, {"output": str(tiny_run), "tracker": {"frames": 6}})
    assert not any(runner.job_is_current(cfg_old, j) for j in runner.plan_jobs(cfg_old))
