"""tracker.init: files of initial poses (formats, checks, errors) and the automatic start's geometry and search."""
import h5py
import numpy as np
import pytest

from fasttrack.body.kinematics import pose_markers
from fasttrack.body.model import DOF_INDEX, ROOT_YAW, body_from_lengths, rest_pose
from fasttrack.config import load_config
from fasttrack.errors import InputError
from fasttrack.tracking.initial import foreground_point, heading_poses, search_initial_pose
from fasttrack.tracking.pose_files import INIT_FRAMES, check_initial_poses, initial_poses_from_file, read_pose_file
from fasttrack.tracking.scoring import PoseLikelihood
from fasttrack.tracking.settings import SearchSettings, TrackerSettings
from fasttrack.vision.camera import Camera, look_at, pixel_rays
from fasttrack.vision.naive import make_synthetic_observation
from fasttrack.vision.settings import LikelihoodSettings

BODY = body_from_lengths(1750.0)


def _poses(n=3):
    x = np.tile(rest_pose(BODY), (n, 1))
    x[:, 0] = np.arange(n) * 10.0
    x[:, DOF_INDEX["l_knee_y"]] = 0.3
    return x


def _walker(yaw=0.0, xy=(0.0, 0.0)):
    x = rest_pose(BODY)
    x[0], x[1], x[ROOT_YAW] = xy[0], xy[1], yaw
    for k, v in (("l_hip_y", -0.3), ("r_hip_y", 0.25), ("l_knee_y", 0.4), ("r_shoulder_y", 0.3)):
        x[DOF_INDEX[k]] = v
    return x


CAM_POSITIONS = [(3000, 0, 1800), (0, 3500, 1800), (-3000, 0, 1800), (0, -3500, 1800)]


def _cameras(n=4):
    return [look_at(f"C{i}", p, (0, 0, 950), focal=700.0) for i, p in enumerate(CAM_POSITIONS[:n])]


# ----------------------------------------------------------------------------------------------
# files
# ----------------------------------------------------------------------------------------------

def test_every_format_reads_the_same_poses(tmp_path):
    x = _poses(3)
    np.save(tmp_path / "p.npy", x)
    with h5py.File(tmp_path / "p.h5", "w") as f:
        f["poses"] = x
        f["other"] = np.zeros(2)
    text = "# initial poses\n" + ",".join(f"dof{i}" for i in range(40)) + "\n"
    text += "\n".join(",".join(repr(float(v)) for v in row) for row in x) + "\n\n"
    (tmp_path / "p.csv").write_text(text)
    (tmp_path / "w.csv").write_text("\n".join(" ".join(repr(float(v)) for v in row) for row in x) + "\n")
    for name in ("p.npy", "p.h5", "p.csv", "w.csv"):
        np.testing.assert_array_equal(read_pose_file(tmp_path / name), x)
    np.save(tmp_path / "one.npy", x[0])                        # a single pose is one row
    assert read_pose_file(tmp_path / "one.npy").shape == (1, 40)
    got = initial_poses_from_file(tmp_path / "p.h5", BODY)    # the first INIT_FRAMES rows, checked
    np.testing.assert_array_equal(got, x[:INIT_FRAMES])


@pytest.mark.parametrize("name, content, expect", [
    ("p.txt", None, r"unknown pose file format '.txt'"),
    ("missing.npy", None, r"no such file of initial poses"),
    ("p.h5", "nodata", r"no dataset 'poses' \(it has: q\)"),
    ("short.npy", np.zeros((2, 39)), r"shape \(2, 39\); expected \(frames, 40\)"),
    ("bad.csv", "1,2,x\n", r"line 1: 'x' is not a number"),
    ("few.csv", ",".join(["0"] * 40) + "\n" + ",".join(["0"] * 39) + "\n", r"line 2: 39 values"),
    ("text.npy", np.array(["a"] * 40), r"real numbers"),
])
def test_unreadable_files_are_one_line_errors(tmp_path, name, content, expect):
    path = tmp_path / name
    if isinstance(content, np.ndarray):
        np.save(path, content)
    elif content == "nodata":
        with h5py.File(path, "w") as f:
            f["q"] = np.zeros(3)
    elif content is not None:
        path.write_text(content)
    with pytest.raises(InputError, match=expect) as e:
        read_pose_file(path)
    assert str(path) in str(e.value) and "\n" not in str(e.value)


def test_invalid_poses_name_the_row_and_the_fix():
    x = _poses(2)
    bad = x.copy()
    bad[1, DOF_INDEX["r_elbow_y"]] = np.nan
    with pytest.raises(InputError, match=r"f\.npy: row 1, r_elbow_y: nan is not a finite number"):
        check_initial_poses(bad, BODY, "f.npy")
    bad = x.copy()
    bad[0, DOF_INDEX["l_knee_y"]] = -1.0                       # knees do not bend forwards
    with pytest.raises(InputError, match=r"row 0, l_knee_y = -1 rad is outside its joint limits \[-0\.2618, "):
        check_initial_poses(bad, BODY, "f.npy")
    bad = x.copy()
    bad[1, DOF_INDEX["l_hip_x"]], bad[1, DOF_INDEX["r_hip_x"]] = -0.4, 0.4   # crossed thighs
    with pytest.raises(InputError, match=r"row 1: segments l_thigh and r_thigh interpenetrate.*fix the pose"):
        check_initial_poses(bad, BODY, "f.npy")
    check_initial_poses(x, BODY, "f.npy")                      # valid rows pass


def test_init_setting_resolves_relative_to_the_config(tmp_path):
    (tmp_path / "cfg").mkdir()
    (tmp_path / "cfg" / "c.yaml").write_text("tracker: {init: starts/p.npy}\n")
    cfg = load_config(tmp_path / "cfg" / "c.yaml", {"output": str(tmp_path / "out")})
    assert cfg.tracker.init == tmp_path / "cfg" / "starts" / "p.npy"
    (tmp_path / "cfg" / "s.yaml").write_text("tracker: {init: search, search: {headings: 8}}\n")
    cfg = load_config(tmp_path / "cfg" / "s.yaml")
    assert cfg.tracker.init == "search" and cfg.tracker.search.headings == 8
    assert TrackerSettings().init == "truth"


# ----------------------------------------------------------------------------------------------
# the automatic start
# ----------------------------------------------------------------------------------------------

def test_the_start_rays_invert_the_projection_with_distortion_and_skew():
    cam = look_at("D", (2500, -1800, 1600), (0, 0, 900), focal=650.0)
    cam = Camera(cam.name, cam.width, cam.height, cam.fc, cam.cc, cam.R, cam.T,
                 kc=np.array([-0.2, 0.05, 0.001, -0.002, 0.01]), alpha=0.002)
    rng = np.random.default_rng(0)
    X = rng.uniform([-800, -800, 0], [800, 800, 1800], (20, 3))
    for p, (u, v) in zip(X, cam.project(X)):
        o, d = pixel_rays(cam, u, v)                           # what foreground_point casts
        assert d.shape == (3,) and abs(np.linalg.norm(d) - 1) < 1e-12
        off = (p - o) - ((p - o) @ d) * d                      # distance of p from the ray
        assert np.linalg.norm(off) < 1e-6 * np.linalg.norm(p - o)


def test_foreground_point_lies_over_the_body():
    x = _walker(0.7, (400.0, -250.0))
    obs = make_synthetic_observation(x, BODY, _cameras(4), scale=0.25)
    p = foreground_point(obs, 1000.0)
    assert np.linalg.norm(p[:2] - x[:2]) < 60.0 and 700 < p[2] < 1300
    one = make_synthetic_observation(x, BODY, _cameras(1), scale=0.25)
    q = foreground_point(one, 1000.0)                          # one camera: its ray meets z = 1000
    assert q[2] == pytest.approx(1000.0) and np.linalg.norm(q[:2] - x[:2]) < 400.0
    empty = make_synthetic_observation(x, BODY, _cameras(1), scale=0.25)
    empty.fg[...] = 0
    with pytest.raises(InputError, match="no foreground in any camera"):
        foreground_point(empty, 1000.0)


def test_heading_poses_are_rest_poses_around_the_point():
    h = heading_poses(BODY, (100.0, -50.0, 900.0), 8)
    np.testing.assert_allclose(h[:, ROOT_YAW], np.arange(8) * np.pi / 4)
    np.testing.assert_array_equal(h[:, :3], np.tile([100.0, -50.0, rest_pose(BODY)[2]], (8, 1)))
    assert np.all(h[:, 4:] == 0)


def test_search_finds_position_and_heading_axis_with_four_cameras():
    """Over 3 seeds: root within 120 mm and the heading axis (yaw mod π) within 0.5 rad; the front/back
    choice is the likelihood's (right in 4 of 6 seeds of this scene), so only the best run is held to
    a marker error well below the rest pose's."""
    x = _walker(-2.0, (0.0, 0.0))
    obs = make_synthetic_observation(x, BODY, _cameras(4), scale=0.25)
    lik = PoseLikelihood(BODY, LikelihoodSettings())
    rest = rest_pose(BODY)
    err_rest = np.linalg.norm(pose_markers(rest[None], BODY) - pose_markers(x[None], BODY), axis=-1).mean()
    errs = []
    for seed in range(3):
        est = search_initial_pose(obs, BODY, lik.bind(obs), SearchSettings(rounds=2), 120,
                                  np.random.default_rng(seed))
        axis = abs((2 * (est[ROOT_YAW] - x[ROOT_YAW]) + np.pi) % (2 * np.pi) - np.pi) / 2
        assert np.linalg.norm(est[:2] - x[:2]) < 120.0 and axis < 0.5, (seed, est[:2], axis)
        errs.append(np.linalg.norm(pose_markers(est[None], BODY) - pose_markers(x[None], BODY), axis=-1).mean())
    assert min(errs) < 0.6 * err_rest, (errs, err_rest)
