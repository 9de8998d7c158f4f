"""README "Track your own footage", end to end on a studio take treated as foreign footage.

A tiny studio take (subject 35's walk 35_29, 8 frames at 30 fps, the quad rig's 4 cameras at
640×480) is rendered; only its videos and background plates are copied into a new folder (no
calibration, no rig.json, no truth). ``fasttrack calibrate --studio`` renders the same rig's
calibration boards and recovers the cameras into that folder; the take is tracked with
``tracker.init: search`` (Baseline, 200 particles, observations at quarter resolution, a
1750 mm body: no ground truth reaches the tracker), exported as BVH, read back with the project's
BVH reader, and its 15 markers are compared with the studio's truth.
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
from fasttrack.vision.calibrate import camera_errors

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

MOCAP = ROOT / "data" / "mocap" / "cmu" / "amc" / "35"
#: the bounds this test holds (README "Track your own footage" gives the measured figures)
CENTRE_MM, ROTATION_DEG = 20.0, 0.3      # test_calibrate holds the 10 mm / 0.2° targets; here one camera (BW2) is ~14 mm off
MARKER_MM = 250.0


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
    truth_cams = {c.name: c for c in true_cameras(tmp_path / "calib")}
    errs = [camera_errors(c, truth_cams[c.name]) for c in read_rig_file(mine / "rig.json").cameras]
    assert max(e[0] for e in errs) < CENTRE_MM and max(e[1] for e in errs) < ROTATION_DEG, errs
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
