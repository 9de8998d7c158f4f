"""Tracking health: lost tracks and empty scenes are reported in every job, on the console and in report.md."""
import shutil

import cv2
import h5py
import numpy as np

from fasttrack.cli import main
from fasttrack.config import load_config
from fasttrack.experiment.runner import run_all
from fasttrack.experiment import takes
from fasttrack.studio.take import read_video

from conftest import TINY


def _job_attrs(out, key):
    with h5py.File(out / "jobs" / f"{key}.h5", "r") as f:
        return {k: f[k][()] for k in ("degenerate", "low_ess", "no_foreground", "ess")}, dict(f.attrs)


def test_a_good_run_reports_no_health_problem(tiny_run, capsys):
    assert main(["run", str(TINY), "--output", str(tiny_run), "--frames", "6"]) == 0
    assert "warning" not in capsys.readouterr().err
    assert "## Health" not in (tiny_run / "report.md").read_text()
    arrays, _ = _job_attrs(tiny_run, "crbm__BW1-BW2__s0")
    assert not arrays["degenerate"].any() and not arrays["no_foreground"].any()


def test_a_diverging_baseline_is_reported_and_can_be_stopped(tiny_run, tmp_path, capsys):
    out = tmp_path / "diverged"
    shutil.copytree(tiny_run, out, ignore=shutil.ignore_patterns("jobs", "report.md", "results.h5"))
    over = {"output": str(out), "evaluation": {"runs": 1},
            "tracker": {"frames": 6, "methods": ["baseline"], "diffusion": {"angle": 10.0}}}
    run_all(load_config(TINY, over))
    err = capsys.readouterr().err
    warnings = [ln for ln in err.splitlines() if "warning:" in ln]
    assert len(warnings) == 1 and "4 of 4 frames with ESS below 1%" in warnings[0]
    assert "4 with every weight zero" in warnings[0] and "likely lost" in warnings[0]
    arrays, _ = _job_attrs(out, "baseline__BW1-BW2__s0")
    assert arrays["degenerate"].all() and (arrays["ess"] == 0).all()
    report = (out / "report.md").read_text()
    assert "## Health" in report and "| baseline | 1 | 4 | 4 | 4 | 0 | 0 |" in report
    # tracker.stop_lost: the job stops after 2 frames with every weight zero
    over["tracker"]["stop_lost"] = 2
    run_all(load_config(TINY, over))
    warnings = [ln for ln in capsys.readouterr().err.splitlines() if "warning:" in ln]
    assert len(warnings) == 1 and "stopped after 2 frames" in warnings[0]
    arrays, attrs = _job_attrs(out, "baseline__BW1-BW2__s0")
    assert len(arrays["ess"]) == 2 and attrs["stopped"]
    assert "| baseline | 1 | 2 | 2 | 2 | 0 | 1 |" in (out / "report.md").read_text()


def test_a_scene_without_foreground_is_reported(tiny_run, tmp_path, capsys):
    take = takes.load_take(tiny_run / "take")
    blank = tmp_path / "blank"
    shutil.copytree(tiny_run / "take", blank, ignore=shutil.ignore_patterns("truth.h5*"))
    for cam in take.cameras:                                  # the video shows the empty studio
        plates = read_video(blank / "background" / f"{cam.name}.avi")[:8]
        w = cv2.VideoWriter(str(blank / "video" / f"{cam.name}.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 30.0,
                            (plates.shape[2], plates.shape[1]))
        for frame in plates:
            w.write(frame)
        w.release()
    np.save(tmp_path / "start.npy", take.poses[:2])
    (tmp_path / "blank.yaml").write_text(
        "name: blank\noutput: out\ndata: {take: blank}\nobserve: {scale: 0.5}\n"
        "tracker: {particles: 32, init: start.npy, frames: 5}\nevaluation: {runs: 1}\n"
        "methods: [{name: baseline, dynamics: baseline}]\n")
    assert main(["run", str(tmp_path / "blank.yaml")]) == 0
    warnings = [ln for ln in capsys.readouterr().err.splitlines() if "warning:" in ln]
    assert len(warnings) == 1 and "3 with no foreground in any camera" in warnings[0]
    report = (tmp_path / "out" / "report.md").read_text()
    assert "## Health" in report and "| baseline | 1 | 3 |" in report and "| 3 | 0 |" in report
