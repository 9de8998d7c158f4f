"""fasttrack export --format grid: every camera side by side with the estimate's overlay, linked from report.md."""
import cv2
import h5py
import numpy as np
import pytest

from fasttrack.cli import main
from fasttrack.errors import InputError
from fasttrack.evaluation.grid import MAX_WIDTH, grid_shape, write_grid_video
from fasttrack.experiment.takes import load_take
from fasttrack.body.model import body_from_lengths


def test_grid_shape():
    assert grid_shape(1) == (1, 1) and grid_shape(2) == (1, 2) and grid_shape(4) == (2, 2)
    assert grid_shape(3) == (2, 2) and grid_shape(7) == (3, 3)


def test_export_grid_linked_from_report(tiny_run, capsys):
    job = sorted((tiny_run / "jobs").glob("crbm__*__s0.h5"))[0]
    with h5py.File(job, "r") as f:
        frames = f["frames"][()]
    take = load_take(tiny_run / "take")
    assert main(["export", str(tiny_run), "--method", "crbm", "--format", "grid"]) == 0
    video = tiny_run / "export" / "crbm_s0_grid.mp4"
    cap = cv2.VideoCapture(str(video))
    ok, img = cap.read()
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    cap.release()
    rows, cols = grid_shape(len(take.cameras))
    W, H = take.cameras[0].width, take.cameras[0].height
    scale = min(1.0, MAX_WIDTH / (cols * W))
    assert ok and n == len(frames)
    assert img.shape[:2] == (rows * (round(H * scale) // 2 * 2), cols * (round(W * scale) // 2 * 2))
    b, g, r = (img[..., k].astype(int) for k in range(3))
    assert np.sum((r > 150) & (g < 90) & (b < 90)) > 20         # the right side's red outlines
    assert np.sum((b > 150) & (r < 90)) > 20                     # the left side's blue ones
    report = (tiny_run / "report.md").read_text()
    assert "(export/crbm_s0_grid.mp4)" in report and "all cameras with the overlay and the true markers" in report
    assert main(["export", str(tiny_run), "--method", "crbm", "--format", "grid"]) == 0
    assert (tiny_run / "report.md").read_text().count("export/crbm_s0_grid.mp4") == 1
    capsys.readouterr()


def test_grid_bad_input(tiny_run, tmp_path):
    take = load_take(tiny_run / "take")
    body = body_from_lengths(1750.0)
    with h5py.File(sorted((tiny_run / "jobs").glob("crbm__*__s0.h5"))[0], "r") as f:
        est, frames = f["estimates"][()], f["frames"][()]
    videos = dict(take.videos)
    videos[take.cameras[-1].name] = tmp_path / "missing.avi"
    with pytest.raises(InputError, match="missing.avi: cannot open the video"):
        write_grid_video(tmp_path / "g.mp4", take.cameras, videos, est, body, 30.0, frames)
    with pytest.raises(InputError, match="frames must increase"):
        write_grid_video(tmp_path / "g.mp4", take.cameras, take.videos, est, body, 30.0, frames[::-1])
    with pytest.raises(InputError, match="reaches frame 9999"):
        write_grid_video(tmp_path / "g.mp4", take.cameras, take.videos, est[:1], body, 30.0, [9999])
    with pytest.raises(InputError, match="poses must be"):
        write_grid_video(tmp_path / "g.mp4", take.cameras, take.videos, est[:, :10], body, 30.0, frames)
    assert not list(tmp_path.glob("g*"))                     # nothing half-written
