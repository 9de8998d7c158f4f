"""`fasttrack run` end to end on configs/tiny.yaml: studio → observations → CRBM → tracking → report."""
import dataclasses
from pathlib import Path

import h5py
import numpy as np
import pytest

from fasttrack._jit import set_threads
from fasttrack.cli import main
from fasttrack.config import load_config
from fasttrack.experiment import artefacts, plan, runner, takes
from fasttrack.vision.observe import StoredObservations

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "configs" / "tiny.yaml"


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


@pytest.mark.parametrize("method, filt", [("crbm", "sir"), ("baseline", "annealed")])
def test_same_seed_same_result_at_1_and_2_threads(tiny_run, method, filt):
    cfg = load_config(TINY, {"output": str(tiny_run)})
    cfg = dataclasses.replace(cfg, tracker=dataclasses.replace(cfg.tracker, frames=5, filter=filt))
    take = takes.load_take(takes.take_dir(cfg))
    method = plan.method_by_name(cfg, method)
    models = artefacts.method_models(cfg, method)
    results = []
    for threads in (1, 2):
        set_threads(threads)
        obs = StoredObservations(artefacts.observations_path(cfg), take.cameras, ("BW1", "BW2"))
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
    assert all(artefacts.job_is_current(cfg, j) for j in plan.plan_jobs(cfg))
    cfg_old = load_config(TINY, {"output": str(tiny_run), "tracker": {"frames": 6}})
    assert not any(artefacts.job_is_current(cfg_old, j) for j in plan.plan_jobs(cfg_old))


# ----------------------------------------------------------------------------------------------
# tracker.init: a file of initial poses, a take without ground truth, the automatic search
# ----------------------------------------------------------------------------------------------

def _track(cfg, method="baseline", seed=3, frames=5, **kw):
    take = takes.load_take(takes.take_dir(cfg))
    obs = StoredObservations(artefacts.observations_path(cfg), take.cameras, ("BW1", "BW2"))
    try:
        res, _ = runner.track(cfg, plan.method_by_name(cfg, method), artefacts.method_models(cfg, plan.method_by_name(cfg, method)),
                              obs, take.poses, takes.take_body(cfg, take), seed=seed, frames=frames, **kw)
    finally:
        obs.close()
    return res


def test_init_file_of_the_true_poses_gives_the_truth_start(tiny_run, tmp_path):
    cfg = load_config(TINY, {"output": str(tiny_run)})
    take = takes.load_take(takes.take_dir(cfg))
    ref = _track(cfg, "crbm")
    np.save(tmp_path / "init.npy", take.poses[:5])            # extra rows are ignored: the first two start it
    cfg_file = dataclasses.replace(cfg, tracker=dataclasses.replace(cfg.tracker, init=tmp_path / "init.npy"))
    res = _track(cfg_file, "crbm")
    np.testing.assert_array_equal(res["frames"], ref["frames"])
    np.testing.assert_array_equal(res["estimates"], ref["estimates"])
    np.testing.assert_array_equal(res["init_poses"], take.poses[:2])
    np.save(tmp_path / "one.npy", take.poses[0])              # one pose: track from frame 1
    res1 = _track(dataclasses.replace(cfg, tracker=dataclasses.replace(cfg.tracker, init=tmp_path / "one.npy")))
    assert res1["frames"][0] == 1 and res1["estimates"].shape == (4, 40)
    # the stamp follows the file's content; init: truth keeps the stamps of before the key existed
    job = plan.plan_jobs(cfg)[0]
    assert artefacts.job_stamp(cfg, job) != artefacts.job_stamp(cfg_file, job)
    assert "init" not in artefacts.tracker_stamp_part(cfg.tracker)


def _take_without_truth(tiny_run, dest):
    import shutil
    shutil.copytree(tiny_run / "take", dest, ignore=shutil.ignore_patterns("truth.h5*"))
    return dest


def test_take_without_ground_truth_tracks_and_reports(tiny_run, tmp_path, capsys):
    take = takes.load_take(tiny_run / "take")
    _take_without_truth(tiny_run, tmp_path / "mytake")
    np.savetxt(tmp_path / "start.csv", take.poses[:2], delimiter=",", header=",".join(f"d{i}" for i in range(40)))
    cfg_text = ("name: own\noutput: out\ndata: {take: mytake}\nobserve: {scale: 0.5}\n"
                "tracker: {particles: 32, init: start.csv, frames: 5}\nevaluation: {runs: 1}\n"
                "methods: [{name: baseline, dynamics: baseline}]\n")
    (tmp_path / "own.yaml").write_text(cfg_text)
    assert main(["run", str(tmp_path / "own.yaml")]) == 0
    out = tmp_path / "out"
    report = (out / "report.md").read_text()
    assert "No ground truth" in report and "| baseline | 1 | 3 |" in report and "Sequence error" not in report
    assert "Initial poses: file" in report and not (out / "errors.png").exists()
    with h5py.File(out / "results.h5", "r") as f:
        g = f["baseline__BW1-BW2__s0"]
        assert g["estimates"].shape == (3, 40) and g["ess"].shape == (3,) and "errors" not in g
        assert "truth_markers" not in f and not f.attrs["has_truth"]
        assert np.all(np.isfinite(g["estimates"][()]))
    assert (out / "overlay_baseline_BW1.avi").stat().st_size > 1000
    # init: truth on such a take is a one-line error, before any tracking
    (tmp_path / "own2.yaml").write_text(cfg_text.replace("init: start.csv", "init: truth"))
    capsys.readouterr()
    assert main(["run", str(tmp_path / "own2.yaml")]) == 2
    lines = [ln for ln in capsys.readouterr().err.splitlines() if "error" in ln]
    assert len(lines) == 1 and "tracker.init: truth" in lines[0] and "no truth.h5" in lines[0]


def test_bad_init_file_is_a_one_line_error(tiny_run, tmp_path, capsys):
    bad = np.zeros((1, 40))
    bad[0, 31] = 5.0                                          # l_knee_y beyond its limit
    np.save(tmp_path / "bad.npy", bad)
    args = ["track", str(TINY), "--output", str(tiny_run), "--method", "baseline", "--init", str(tmp_path / "bad.npy")]
    assert main(args) == 2
    lines = [ln for ln in capsys.readouterr().err.splitlines() if "error" in ln]
    assert len(lines) == 1 and "bad.npy" in lines[0] and "row 0, l_knee_y = 5 rad" in lines[0]
    assert "joint limits" in lines[0] and "fix the pose" in lines[0]


def test_search_init_places_the_body_on_the_take(tiny_run):
    cfg = load_config(TINY, {"output": str(tiny_run), "tracker": {"init": "search", "particles": 48,
                                                                  "search": {"rounds": 2}}})
    take = takes.load_take(takes.take_dir(cfg))
    res = _track(cfg, frames=4)
    assert res["frames"][0] == 2 and np.isfinite(res["estimates"]).all()   # the search gives frames 0-1, as the truth
    x0 = res["init_poses"][0]
    # two cameras at 160x120: the ground position is found; the heading may not be
    assert np.linalg.norm(x0[:2] - take.poses[0, :2]) < 150.0, (x0[:2], take.poses[0, :2])
    assert artefacts.tracker_stamp_part(cfg.tracker)["search"]["rounds"] == 2
