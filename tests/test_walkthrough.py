"""README "Track your own footage", end to end on a studio take treated as foreign footage.

A tiny studio take (subject 35's walk 35_29, 8 frames at 30 fps, the quad rig's 4 cameras at
640×480) is rendered; only its videos and background plates are copied into a new folder (no
calibration, no rig.json, no truth). ``fasttrack calibrate --studio`` renders the same rig's
calibration boards (12 hand-held views per camera, 8 floor frames) and recovers the cameras
into that folder (bundle-adjusted over the floor frames); the take is tracked with
``tracker.init: search`` (Baseline, 200 particles, observations at quarter resolution, a
1750 mm body: no ground truth reaches the tracker), exported as BVH, read back with the project's
BVH reader, and its 15 markers are compared with the studio's truth; the 3D view and the grid of
all cameras with the overlay are written and linked from report.md.
"""
import shutil

import numpy as np
import pytest
import yaml

from fasttrack.cli import main
from fasttrack.evaluation.export import bvh_markers
from fasttrack.motion.bvh import read_bvh
from fasttrack.studio.boards import true_cameras
from fasttrack.take import read_rig_file, read_truth
from fasttrack.vision.calibrate import camera_errors, reprojection_rms

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

MOCAP = ROOT / "data" / "mocap" / "cmu" / "amc" / "35"
#: the bounds this test holds (README "Track your own footage" gives the measured figures)
CENTRE_MM, ROTATION_DEG, VOLUME_PX = 10.0, 0.2, 0.5     # the calibration targets (test_calibrate)
MARKER_MM = 250.0
VOLUME = np.stack(np.meshgrid(np.linspace(-2000, 2000, 9), np.linspace(-1500, 1500, 7),
                              np.linspace(0, 2000, 5)), -1).reshape(-1, 3)


def _studio_config(path, out):
    cfg = {"name": "walkthrough_studio", "output": str(out), "seed": 0, "data": {"fps": 30, "test": [
        {"file": str(MOCAP / "30fps" / "35_29.amc"), "skeleton": str(MOCAP / "35.asf"), "label": "walk"}]},
        "studio": {"rig": "quad", "fps": 30, "frames": 8, "seed": 3}}
    path.write_text(yaml.safe_dump(cfg))
    return path


def test_track_your_own_footage(tmp_path, capsys):
    studio_cfg = _studio_config(tmp_path / "studio.yaml", tmp_path / "studio_run")
    assert main(["render", str(studio_cfg), "--out", str(tmp_path / "rendered")]) == 0
    # 1. record: the foreign footage is just the videos and the empty-studio plates
    mine = tmp_path / "mine"
    for sub in ("video", "background"):
        shutil.copytree(tmp_path / "rendered" / sub, mine / sub)
    # 2. calibrate from (rendered) boards
    assert main(["calibrate", str(tmp_path / "calib"), "--studio", str(studio_cfg), "--out", str(mine)]) == 0
    out = capsys.readouterr().out
    assert "bundle adjustment: floor views RMS" in out
    truth_cams = {c.name: c for c in true_cameras(tmp_path / "calib")}
    errs = []
    for c in read_rig_file(mine / "rig.json").cameras:
        t = truth_cams[c.name]
        errs.append(camera_errors(c, t) + (reprojection_rms(c, t, VOLUME[t.in_view(VOLUME)]),))
    print("walkthrough cameras (centre mm, rotation deg, volume px):", [tuple(round(v, 3) for v in e) for e in errs])
    print([ln for ln in out.splitlines() if ln.startswith("bundle")][0])
    assert max(e[0] for e in errs) < CENTRE_MM and max(e[1] for e in errs) < ROTATION_DEG, errs
    assert max(e[2] for e in errs) < VOLUME_PX, errs
    # 3-4. background plates are in mine/background; track with the automatic start
    own = tmp_path / "mine.yaml"
    own.write_text(yaml.safe_dump({
        "name": "mine", "output": str(tmp_path / "runs" / "mine"),
        "data": {"take": str(mine)},
        "observe": {"scale": 0.25},
        "tracker": {"init": "search", "particles": 200, "frames": 8, "search": {"rounds": 2}},
        "evaluation": {"runs": 1},
        "methods": [{"name": "baseline", "dynamics": "baseline"}]}))
    assert main(["run", str(own)]) == 0
    run = tmp_path / "runs" / "mine"
    # 5. export, 6. look
    assert main(["export", str(run), "--method", "baseline", "--format", "bvh", "--out", str(tmp_path / "me.bvh")]) == 0
    assert main(["export", str(run), "--method", "baseline", "--format", "video"]) == 0
    assert (run / "export" / "baseline_s0.mp4").stat().st_size > 1000
    assert main(["export", str(run), "--method", "baseline", "--format", "grid"]) == 0
    assert (run / "export" / "baseline_s0_grid.mp4").stat().st_size > 1000
    report = (run / "report.md").read_text()
    assert "(export/baseline_s0.mp4)" in report and "(export/baseline_s0_grid.mp4)" in report
    clip = read_bvh(tmp_path / "me.bvh")
    truth = read_truth(tmp_path / "rendered" / "truth.h5")
    assert clip.fps == 30.0 and clip.n_frames >= 6
    assert main(["export", str(run), "--method", "baseline", "--format", "npz", "--out", str(tmp_path / "me.npz")]) == 0
    frames = np.load(tmp_path / "me.npz")["frames"]        # the tracked take frames
    assert len(frames) == clip.n_frames
    err = np.linalg.norm(bvh_markers(clip) - truth.markers[frames], axis=-1).mean()
    print(f"walkthrough: cameras within {max(e[0] for e in errs):.1f} mm, {max(e[1] for e in errs):.3f} deg; "
          f"15-marker error of the exported BVH {err:.0f} mm over {clip.n_frames} frames")
    assert err < MARKER_MM
