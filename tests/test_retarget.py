"""Retargeting onto the 40-DoF body (fasttrack.motion.retarget) and the ``fasttrack retarget`` command."""
from __future__ import annotations

import dataclasses
import functools
import importlib.util
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize

from fasttrack.body.kinematics import pose_markers, validity
from fasttrack.body.model import DOF_INDEX, DOF_LOWER, DOF_UPPER, FRAME_INDEX, MARKERS
from fasttrack.cli import main as cli_main
from fasttrack.errors import InputError
from fasttrack.motion.retarget import load_take, retarget
from fasttrack.motion.unwrap import unwrap_into_limits
from fasttrack.motion.dof_fit import _euler3, project_dofs
from fasttrack.motion.skeleton import Clip, Skeleton, euler_to_matrix, read_mocap, rot_axis

ROOT = Path(__file__).resolve().parents[1]
CMU = ROOT / "data" / "mocap" / "cmu"
GAME22 = ROOT / "tests" / "data" / "game22_walk.bvh"
WALK_BVH = CMU / "bvh" / "07_01.bvh"
WALK_AMC = CMU / "amc" / "35" / "30fps" / "35_01.amc"


@functools.lru_cache(maxsize=None)
def take(path, fps=None):
    return load_take(path, fps)


def _generator():
    spec = importlib.util.spec_from_file_location("make_game22_bvh", ROOT / "tests" / "data" / "make_game22_bvh.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# --------------------------------------------------------------------------------------------------
# projection onto DoF
# --------------------------------------------------------------------------------------------------

def _cost(axes, th, Rt, w):
    R = np.eye(3)
    for a, x in zip(axes, th):
        R = R @ rot_axis(a, x)
    return sum(w[k] * np.sum((R[:, k] - Rt[:, k]) ** 2) for k in range(3))


@pytest.mark.parametrize("axes", [(1,), (0,), (1, 2), (0, 2)])
def test_project_dofs_matches_a_generic_minimiser(axes):
    rng = np.random.default_rng(4)
    n = 40
    th = rng.uniform(-1.2, 1.2, (n, len(axes)))
    # representable targets times a small off-DoF perturbation
    Rt = np.stack([euler_to_matrix(th[i], "".join("xyz"[a] for a in axes)) for i in range(n)])
    Rt = Rt @ euler_to_matrix(rng.normal(0, 0.15, (n, 3)), "XYZ")
    w = np.array([1.0, 2.0, 50.0])
    got = project_dofs(axes, Rt, w)
    for i in range(n):
        best = min((minimize(lambda x: _cost(axes, x, Rt[i], w), x0, method="Nelder-Mead",
                             options={"xatol": 1e-10, "fatol": 1e-14, "maxiter": 4000})
                    for x0 in (th[i], got[i], np.zeros(len(axes)))), key=lambda r: r.fun)
        assert _cost(axes, got[i], Rt[i], w) <= best.fun + 1e-9


def test_project_dofs_exact_when_representable():
    rng = np.random.default_rng(5)
    th = rng.uniform(-1.0, 1.0, (30, 2))
    Rt = euler_to_matrix(th, "YZ")
    np.testing.assert_allclose(project_dofs((1, 2), Rt, (1.0, 1.0, 100.0)), th, atol=1e-9)
    np.testing.assert_allclose(project_dofs((1,), euler_to_matrix(th[:, :1], "Y"), (1, 1, 1)), th[:, :1], atol=1e-12)


def test_euler_branch_follows_motion_through_ninety_degrees():
    """Shoulder order y, x, z with x passing 90° (arm raised over the head): no branch jump."""
    k = DOF_INDEX["l_shoulder_y"]
    t = np.linspace(0, 1, 50)
    truth = np.stack([0.3 * np.sin(3 * t), np.radians(60 + 80 * t), 0.2 * np.cos(2 * t)], axis=1)
    R = euler_to_matrix(truth, "YXZ")
    got = _euler3((1, 0, 2), R, DOF_LOWER[k:k + 3], DOF_UPPER[k:k + 3])
    poses = np.zeros((50, 40))
    poses[:, k:k + 3] = got
    np.testing.assert_allclose(unwrap_into_limits(poses)[:, k:k + 3], truth, atol=1e-9)


def test_unwrap_into_limits_shifts_by_two_pi():
    poses = np.zeros((5, 40))
    k = DOF_INDEX["l_shoulder_y"]                     # limits [-200°, 90°]
    poses[:, k] = np.radians([170, 175, 179, -178, -175])   # really −190 … −175
    poses[:, DOF_INDEX["root_yaw"]] = np.radians([170, 179, -179, -170, -160])
    out = unwrap_into_limits(poses)
    np.testing.assert_allclose(np.degrees(out[:, k]), [-190, -185, -181, -178, -175], atol=1e-9)
    np.testing.assert_allclose(np.degrees(out[:, DOF_INDEX["root_yaw"]]), [170, 179, 181, 190, 200], atol=1e-9)


# --------------------------------------------------------------------------------------------------
# the game22 fixture
# --------------------------------------------------------------------------------------------------

def test_game22_fixture_is_current(tmp_path):
    out = tmp_path / "g.bvh"
    _generator().main(out)
    assert out.read_text() == GAME22.read_text()


def test_game22_fixture_retargets_exactly():
    clip = read_mocap(GAME22)
    assert clip.skeleton.family == "game22" and clip.skeleton.n_joints == 22
    assert clip.n_frames == 60 and clip.fps == 30.0                    # T-pose frame dropped
    sk = clip.skeleton
    np.testing.assert_allclose(sk.offsets[sk.index("LeftLeg")], [0, 0, -430.0])    # cm inferred, Y up → Z up
    ret = take(GAME22)
    assert ret.residual_mm < 2.0 and ret.max_mm < 5.0
    assert validity(ret.poses, ret.body).all()
    gen = _generator()
    t = np.arange(60) / 30.0
    for side, sx, off in (("l", 1, 0.0), ("r", -1, np.pi)):
        ph = 2 * np.pi * t / gen.GAIT_S + off
        knee = np.radians(8 + 30 * np.maximum(0.0, np.sin(ph - 1.0)))
        elbow = np.radians(30 + 8 * (1 + np.sin(ph)))
        # hinge joints come out as written: knee flexion positive (exact: the hips are rigid in the
        # pelvis), elbow flexion negative (up to the model shoulder's ~0.1 mm offset from the source's)
        np.testing.assert_allclose(ret.poses[:, DOF_INDEX[f"{side}_knee_y"]], knee, atol=2e-5)
        np.testing.assert_allclose(ret.poses[:, DOF_INDEX[f"{side}_elbow_y"]], -elbow, atol=1e-3)
        # the hip abduction channel (2°, in XYZ order) is the model's hip_x (YXZ order), mirrored by side
        np.testing.assert_allclose(np.degrees(ret.poses[:, DOF_INDEX[f"{side}_hip_x"]]), sx * 2.0, atol=0.01)
    # the subject's stature is about 1.74 m; the head marker sits at the head end site
    assert 1650 < ret.body.height < 1850
    p = clip.end_positions()
    np.testing.assert_allclose(ret.markers[:, MARKERS.index("head")], p[:, sk.index("Head")])


# --------------------------------------------------------------------------------------------------
# CMU walks
# --------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("path", [WALK_BVH, WALK_AMC])
def test_cmu_walk_residual_below_20mm(path):
    ret = take(path)
    assert ret.residual_mm < 20.0
    assert ret.residual_mm < 2.0              # what it achieves (every shipped file is under 1 mm)
    assert np.mean(validity(ret.poses, ret.body)) > 0.95
    assert np.all(np.isfinite(ret.poses))
    # angles are continuous (no 2π or branch jumps) at 120 / 30 fps
    step = np.abs(np.diff(ret.poses[:, 3:], axis=0)).max()
    assert np.degrees(step) < 45
    # residual = mean ‖FK(poses) − markers‖ with the project's FK
    err = np.linalg.norm(pose_markers(ret.poses, ret.body) - ret.markers, axis=2)
    assert err.mean() == pytest.approx(ret.residual_mm)


def test_cmu_markers_are_the_source_joints():
    clip = read_mocap(WALK_BVH)
    ret = take(WALK_BVH)
    p = clip.joint_positions()
    sk = clip.skeleton
    for marker, joint in (("pelvis", "Hips"), ("thorax", "Neck"), ("l_shoulder", "LeftArm"), ("r_elbow", "RightForeArm"),
                          ("l_wrist", "LeftHand"), ("r_hip", "RightUpLeg"), ("l_knee", "LeftLeg"), ("r_ankle", "RightFoot")):
        np.testing.assert_array_equal(ret.markers[:, MARKERS.index(marker)], p[:, sk.index(joint)])
    # ASF: wrist = origin of lwrist (end of lradius), thorax = origin of lowerneck
    clip = read_mocap(WALK_AMC)
    ret = take(WALK_AMC)
    p = clip.joint_positions()
    np.testing.assert_array_equal(ret.markers[:, MARKERS.index("l_wrist")], p[:, clip.skeleton.index("lwrist")])
    np.testing.assert_array_equal(ret.markers[:, MARKERS.index("thorax")], p[:, clip.skeleton.index("lowerneck")])


def test_body_from_the_subject_skeleton():
    ret = take(WALK_AMC)
    b = ret.body
    u = 25.4 / 0.45
    # thigh and shin lengths are the ASF bone lengths (mean of both sides)
    assert b.seg_length[9] == pytest.approx((7.41015 + 7.61317) / 2 * u, rel=1e-6)
    assert b.seg_length[10] == pytest.approx((7.92551 + 7.99175) / 2 * u, rel=1e-6)
    # the left hip offset is the lhipjoint vector (in the pelvis frame: left, down)
    off = b.offsets[FRAME_INDEX["l_thigh"]]
    assert np.linalg.norm(off) == pytest.approx(2.63917 * u, rel=1e-4)
    assert off[1] > 0 > off[2]
    assert b.offsets[FRAME_INDEX["r_thigh"]][1] < 0


def test_retarget_is_invariant_to_a_world_turn():
    clip = read_mocap(WALK_AMC)
    yaw = np.radians(40.0)
    Rw = rot_axis(2, yaw)
    R = clip.rotations.copy()
    R[:, 0] = Rw @ R[:, 0]
    turned = dataclasses.replace(clip, rotations=R, root_translation=clip.root_translation @ Rw.T)
    a, b = retarget(clip), retarget(turned)
    np.testing.assert_allclose(b.poses[:, 4:], a.poses[:, 4:], atol=1e-7)
    np.testing.assert_allclose(b.poses[:, 3], a.poses[:, 3] + yaw, atol=1e-9)
    assert b.residual_mm == pytest.approx(a.residual_mm, rel=1e-6)


def test_load_take_resamples():
    ret = take(WALK_BVH, 30.0)
    assert ret.fps == 30.0 and ret.poses.shape == ((317 - 1 - 1) // 4 + 1, 40)
    assert ret.name == "07_01"


def test_unknown_skeleton_is_refused():
    sk = Skeleton(names=("a", "b"), parents=np.array([-1, 0]), offsets=np.ones((2, 3)), end_sites=np.zeros((2, 3)),
                  family="")
    clip = Clip(skeleton=sk, fps=30.0, rotations=np.broadcast_to(np.eye(3), (3, 2, 3, 3)),
                root_translation=np.zeros((3, 3)), source="odd.bvh")
    with pytest.raises(InputError, match="^odd.bvh: unknown skeleton family"):
        retarget(clip)


# --------------------------------------------------------------------------------------------------
# command
# --------------------------------------------------------------------------------------------------

def test_retarget_command(capsys, tmp_path):
    assert cli_main(["retarget", str(GAME22), "--verbose"]) == 0
    out, err = capsys.readouterr()
    lines = out.splitlines()
    assert lines[0].split() == ["file", "frames", "fps", "mean_mm", "max_mm", "valid"]
    row = lines[1].split()
    assert row[0] == "game22_walk.bvh" and row[1] == "60" and float(row[3]) < 2.0 and row[5] == "1.000"
    assert "family game22: +y up, +z forward, 10 mm per unit" in lines[2] and "stature 1.74 m" in lines[2]
    assert "l_knee=" in lines[3]
    assert "retarget [1/1]" in err
    bad = tmp_path / "bad.bvh"
    bad.write_text(GAME22.read_text().replace("OFFSET", "OFSET", 1))
    # every file is reported, a bad one as one error row; options anywhere; exit 2
    assert cli_main(["retarget", str(bad), "--fps", "15", str(GAME22), str(tmp_path / "none.bvh")]) == 2
    out, err = capsys.readouterr()
    rows = out.splitlines()
    assert rows[1].startswith("bad.bvh") and "error: bad.bvh: line 4: expected 'OFFSET', got 'OFSET'" in rows[1]
    assert rows[2].split()[:3] == ["game22_walk.bvh", "30", "15.00"]
    assert rows[3].startswith("none.bvh") and "no such mocap file" in rows[3]
    assert "2 of 3 files failed" in err and "Traceback" not in err


# --------------------------------------------------------------------------------------------------
# validity that tells
# --------------------------------------------------------------------------------------------------

def _bent_wrist():
    """The game22 walk with its left wrist bent 30° past the limit in frames 10..59 (83 % of the take)."""
    ret = take(GAME22)
    k = DOF_INDEX["l_wrist_y"]
    poses = ret.poses.copy()
    poses[10:, k] = DOF_UPPER[k] + np.radians(30)
    return dataclasses.replace(ret, poses=poses), k


def test_limit_report_names_the_dof_and_the_excess():
    from fasttrack.motion.limits import invalid_warning, limit_report
    ret, k = _bent_wrist()
    rep = limit_report(ret.poses, ret.body)
    assert rep.share == pytest.approx(10 / 60)
    assert rep.describe() == "l_wrist_y leaves [-100, 100] deg in 83% of frames by up to 30 deg"
    w = invalid_warning(ret.poses, ret.body, "x.bvh (data.train[0])")
    assert w.startswith("warning: x.bvh (data.train[0]): only 17% of frames are valid (l_wrist_y leaves")
    assert "invalid: clamp, widen or drop" in w and "\n" not in w
    assert invalid_warning(take(GAME22).poses, ret.body, "y") == ""


def test_invalid_actions():
    from fasttrack.motion.limits import limit_report
    from fasttrack.motion.retarget import apply_invalid
    ret, k = _bent_wrist()
    clamped = apply_invalid(ret, "clamp")
    assert limit_report(clamped.poses, clamped.body).share == 1.0
    assert clamped.poses[20, k] == DOF_UPPER[k]
    assert clamped.residual_mm == pytest.approx(ret.residual_mm)     # the hand carries no marker
    dropped = apply_invalid(ret, "drop")
    assert dropped.poses.shape[0] == 10 and np.array_equal(dropped.markers, ret.markers[:10])
    widened = apply_invalid(ret, "widen")
    assert np.array_equal(widened.poses, ret.poses) and "l_wrist_y leaves [-100, 100]" in widened.notes[-1]
    assert apply_invalid(ret, "keep") is ret
