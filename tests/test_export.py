"""fasttrack export: the BVH of the body model read back by the project's reader, CSV, NPZ, the 3D view."""
import csv

import cv2
import h5py
import numpy as np
import pytest

from fasttrack.body.kinematics import pose_markers
from fasttrack.body.model import DOF, DOF_LOWER, DOF_UPPER, FRAMES, body_from_lengths, rest_pose
from fasttrack.cli import main
from fasttrack.evaluation import export as ex
from fasttrack.motion.bvh import read_bvh


def random_poses(rng, T=25):
    lo = np.where(np.isfinite(DOF_LOWER), DOF_LOWER, -np.pi)
    hi = np.where(np.isfinite(DOF_UPPER), DOF_UPPER, np.pi)
    x = rng.uniform(lo, hi, size=(T, 40))
    x[:, 0:3] = rng.normal([0, 0, 950], 800, (T, 3))
    x[:, 3] = rng.uniform(-8, 8, T)               # several turns of yaw
    return x


def test_bvh_round_trip_markers_within_1mm(tmp_path):
    body = body_from_lengths(1630.0, thigh=410.0, upper_arm=300.0)
    x = random_poses(np.random.default_rng(4))
    path = tmp_path / "m.bvh"
    ex.write_motion_bvh(path, x, body, 60.0)
    clip = read_bvh(path)
    assert clip.n_frames == len(x) and clip.fps == 60.0
    assert clip.skeleton.names == ex.BVH_NAMES
    err = np.linalg.norm(ex.bvh_markers(clip) - pose_markers(x, body), axis=-1)
    assert err.max() < 1.0
    assert err.max() < 1e-3                         # 10 significant digits: far inside the 1 mm bound


def test_bvh_layout_and_bone_lengths(tmp_path):
    body = body_from_lengths(1750.0)
    path = tmp_path / "rest.bvh"
    ex.write_motion_bvh(path, rest_pose(body)[None].repeat(3, 0), body, 30.0)
    text = path.read_text()
    assert "ROOT Hips" in text and "JOINT LeftForeArm" in text and "JOINT RightUpLeg" in text
    assert "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation" in text
    assert text.count("CHANNELS 3 Zrotation Xrotation Yrotation") == len(FRAMES) - 1
    assert "Frame Time: 0.0333333333333" in text
    clip = read_bvh(path)
    # bone lengths are the body's (cm in the file, mm after reading), rest pose = zero rotations
    np.testing.assert_allclose(clip.skeleton.offsets[1:], body.offsets[1:], atol=1e-6)
    np.testing.assert_allclose(clip.rotations, np.broadcast_to(np.eye(3), clip.rotations.shape), atol=1e-9)
    rows = text.split("Frame Time:")[1].splitlines()[1:]
    vals = np.array([r.split() for r in rows], dtype=float)
    assert vals.shape == (3, 6 + 3 * (len(FRAMES) - 1))
    assert np.allclose(vals[:, 3:], 0.0) and np.isclose(vals[0, 1], rest_pose(body)[2] / 10.0)


def test_csv_columns_and_units(tmp_path):
    body = body_from_lengths(1700.0)
    x = random_poses(np.random.default_rng(1), T=4)
    path = tmp_path / "m.csv"
    ex.write_motion_csv(path, x, body, [10, 11, 12, 13], 50.0)
    rows = list(csv.reader(path.open()))
    head, data = rows[0], np.array(rows[1:], dtype=float)
    assert head[:3] == ["frame", "time_s", "pelvis_x_mm"] and len(head) == 2 + 45 + 40
    assert head[-1] == "r_ankle_y_deg" and "root_z_mm" in head
    np.testing.assert_allclose(data[:, 0], [10, 11, 12, 13])
    np.testing.assert_allclose(data[:, 1], np.array([10, 11, 12, 13]) / 50.0)
    np.testing.assert_allclose(data[:, 2:47].reshape(4, 15, 3), pose_markers(x, body), atol=1e-5)
    k = head.index("l_knee_y_deg") - 47
    assert DOF[k].name == "l_knee_y"
    np.testing.assert_allclose(data[:, head.index("l_knee_y_deg")], np.degrees(x[:, k]), atol=1e-5)


def _one_line_error(capsys, argv, *needles):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in err, err


def test_export_command_formats(tiny_run, tmp_path, capsys):
    with h5py.File(sorted((tiny_run / "jobs").glob("crbm__*__s1.h5"))[0], "r") as f:
        est, frames, stored = f["estimates"][()], f["frames"][()], f["markers"][()]
    out = tmp_path / "x.bvh"
    assert main(["export", str(tiny_run), "--method", "crbm", "--run", "1", "--format", "bvh", "--out", str(out)]) == 0
    clip = read_bvh(out)
    assert clip.n_frames == len(est) and clip.fps == 30.0         # the take's rate (configs/tiny.yaml)
    assert np.linalg.norm(ex.bvh_markers(clip) - stored, axis=-1).max() < 1.0
    assert main(["export", str(tiny_run), "--method", "crbm", "--run", "1", "--format", "npz",
                 "--out", str(tmp_path / "x.npz")]) == 0
    z = np.load(tmp_path / "x.npz")
    np.testing.assert_allclose(z["poses"], est)
    np.testing.assert_array_equal(z["frames"], frames)
    assert z["truth_markers"].shape == (len(est), 15, 3) and float(z["fps"]) == 30.0
    assert main(["export", str(tiny_run), "--method", "baseline", "--format", "csv"]) == 0
    assert (tiny_run / "export" / "baseline_s0.csv").is_file()
    capsys.readouterr()


def test_export_video_linked_from_report(tiny_run, capsys):
    assert main(["export", str(tiny_run), "--method", "crbm", "--format", "video"]) == 0
    video = tiny_run / "export" / "crbm_s0.mp4"
    cap = cv2.VideoCapture(str(video))
    ok, img = cap.read()
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    cap.release()
    assert ok and img.shape == (480, 640, 3) and n == 4
    assert img.std() > 5                                          # grid, skeleton and truth drawn
    report = (tiny_run / "report.md").read_text()
    assert "## 3D views" in report and "(export/crbm_s0.mp4)" in report
    assert main(["export", str(tiny_run), "--method", "crbm", "--format", "video"]) == 0
    assert (tiny_run / "report.md").read_text().count("export/crbm_s0.mp4") == 1
    capsys.readouterr()


def test_export_bad_input_one_line(tiny_run, tmp_path, capsys):
    base = ["export", str(tiny_run), "--format", "bvh"]
    _one_line_error(capsys, base + ["--method", "crbx"], "no jobs of that method", "baseline, crbm")
    _one_line_error(capsys, base + ["--method", "crbm", "--run", "7"], "--run 7", "2 run(s)")
    _one_line_error(capsys, ["export", str(tmp_path / "nowhere"), "--method", "crbm", "--format", "bvh"],
                    "no such run folder")
    (tmp_path / "empty").mkdir()
    _one_line_error(capsys, ["export", str(tmp_path / "empty"), "--method", "crbm", "--format", "csv"],
                    "no job files")
    _one_line_error(capsys, base + ["--method", "crbm", "--cameras", "BW3"], "no job on that camera set")
