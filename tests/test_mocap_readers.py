"""Mocap readers (BVH, ASF/AMC), resampling and T-pose dropping (fasttrack.motion.skeleton/bvh/asf_amc/resample)."""
from __future__ import annotations

import functools
import re
from pathlib import Path

import numpy as np
import pytest

from fasttrack.errors import InputError
from fasttrack.motion.asf_amc import read_amc, read_asf
from fasttrack.motion.bvh import infer_units_mm, read_bvh, write_bvh
from fasttrack.motion.families import detect_family
from fasttrack.motion.resample import resample, sample_positions
from fasttrack.motion.skeleton import (CMU_UNIT_MM, Clip, Skeleton, euler_to_matrix, leading_tpose_frames,
                                       matrix_to_euler, matrix_to_quat, quat_to_matrix, read_mocap, rot_axis,
                                       rotation_angle)

ROOT = Path(__file__).resolve().parents[1]
CMU = ROOT / "data" / "mocap" / "cmu"
BVH_FILES = sorted((CMU / "bvh").glob("*.bvh"))
AMC30 = sorted((CMU / "amc" / "35" / "30fps").glob("*.amc"))
AMC120 = CMU / "amc" / "35" / "120fps" / "35_01.amc"
ASF = CMU / "amc" / "35" / "35.asf"
GAME22 = ROOT / "tests" / "data" / "game22_walk.bvh"


@functools.lru_cache(maxsize=None)
def bvh(path) -> Clip:
    return read_bvh(path)


@functools.lru_cache(maxsize=None)
def asf():
    return read_asf(ASF)


def _header_frames(path) -> int:
    with open(path) as fh:
        for line in fh:
            if line.startswith("Frames:"):
                return int(line.split()[1])
    raise AssertionError(path)


# --------------------------------------------------------------------------------------------------
# rotation helpers
# --------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("axes", ["XYZ", "ZYX", "YXZ", "ZXY", "XZY", "YZX"])
def test_euler_round_trip_both_branches(axes):
    rng = np.random.default_rng(1)
    ang = rng.uniform(-np.pi, np.pi, (200, 3))
    ang[:, 1] *= 0.49
    R = euler_to_matrix(ang, axes)
    prin, alt = matrix_to_euler(R, axes)
    np.testing.assert_allclose(prin, ang, atol=1e-12)
    np.testing.assert_allclose(euler_to_matrix(alt, axes), R, atol=1e-12)
    # gimbal lock still reproduces the matrix
    ang[:, 1] = np.pi / 2
    R = euler_to_matrix(ang, axes)
    np.testing.assert_allclose(euler_to_matrix(matrix_to_euler(R, axes)[0], axes), R, atol=1e-12)


def test_euler_order_semantics():
    a, b = 0.3, -0.7
    np.testing.assert_allclose(euler_to_matrix([a, b], "XY"), rot_axis(0, a) @ rot_axis(1, b))
    # Rz(90°) turns +x towards +y
    np.testing.assert_allclose(rot_axis(2, np.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-15)


def test_quaternion_round_trip():
    rng = np.random.default_rng(2)
    R = euler_to_matrix(rng.uniform(-np.pi, np.pi, (500, 3)), "ZXY")
    R[0] = np.diag([1.0, -1.0, -1.0])        # 180° turns: the non-trace branches
    R[1] = np.diag([-1.0, 1.0, -1.0])
    R[2] = np.diag([-1.0, -1.0, 1.0])
    np.testing.assert_allclose(quat_to_matrix(matrix_to_quat(R)), R, atol=1e-12)


# --------------------------------------------------------------------------------------------------
# every shipped file parses
# --------------------------------------------------------------------------------------------------

def test_every_shipped_bvh_parses():
    assert len(BVH_FILES) == 27
    for f in BVH_FILES:
        c = bvh(f)
        assert c.n_frames == _header_frames(f)
        assert c.fps == 120.0
        assert c.skeleton.family == "cmu"
        assert c.skeleton.n_joints == 31
        assert np.all(np.isfinite(c.rotations)) and np.all(np.isfinite(c.root_translation))
        # rotations stay rotations
        np.testing.assert_allclose(np.einsum("fjab,fjcb->fjac", c.rotations[:3], c.rotations[:3]),
                                   np.broadcast_to(np.eye(3), c.rotations[:3].shape), atol=1e-12)


def test_every_shipped_amc_parses():
    a = asf()
    assert a.skeleton.family == "cmu" and a.skeleton.names[0] == "root"
    assert a.units_mm == pytest.approx(25.4 / 0.45)
    assert len(AMC30) == 33
    for f in AMC30 + [AMC120]:
        c = read_amc(f, a)
        n_frames = sum(1 for line in open(f) if re.fullmatch(r"\d+", line.strip()))
        assert c.n_frames == n_frames
        assert c.fps == (120.0 if f == AMC120 else 30.0)
        assert np.all(np.isfinite(c.rotations))


def test_cmu_bvh_units_axes_and_bone_lengths():
    c = bvh(BVH_FILES[4])            # 07_01
    sk = c.skeleton
    # LeftLeg's offset in the file is (2.36836, -6.50702, 0) CMU units, Y up, facing +Z → (z, x, y)
    np.testing.assert_allclose(sk.offsets[sk.index("LeftLeg")], np.array([0.0, 2.36836, -6.50702]) * CMU_UNIT_MM,
                               rtol=1e-12)
    p = c.joint_positions()
    d = np.linalg.norm(p[:, sk.index("LeftFoot")] - p[:, sk.index("LeftLeg")], axis=1)
    np.testing.assert_allclose(d, np.hypot(2.53268, 6.95849) * CMU_UNIT_MM, rtol=1e-9)
    # the person walks on the floor, head up
    assert 0 < p[1:, sk.index("LeftToeBase"), 2].min() < 100
    assert p[1:, sk.index("Head"), 2].min() > 1200


def test_asf_bone_geometry():
    a = asf()
    c = read_amc(AMC30[0], a)
    sk = c.skeleton
    p = c.joint_positions()
    d = np.linalg.norm(p[:, sk.index("ltibia")] - p[:, sk.index("lfemur")], axis=1)
    np.testing.assert_allclose(d, 7.41015 * 25.4 / 0.45, rtol=1e-9)
    # lfemur direction (0.34202, -0.939693, 0): at rest the femur leans out to the left (+y world) and down
    v = sk.offsets[sk.index("ltibia")]
    np.testing.assert_allclose(v / np.linalg.norm(v), [0.0, 0.34202, -0.939693], atol=1e-5)


def test_amc_30fps_is_every_4th_frame_of_120fps():
    a = asf()
    c120 = read_amc(AMC120, a)
    c30 = read_amc(AMC30[0], a)
    assert c30.n_frames == (c120.n_frames + 3) // 4
    np.testing.assert_array_equal(c120.rotations[::4], c30.rotations)
    np.testing.assert_array_equal(c120.root_translation[::4], c30.root_translation)
    # resampling the 120 fps take to 30 fps gives the same frames
    r = resample(c120, 30.0)
    np.testing.assert_array_equal(r.rotations, c30.rotations)
    np.testing.assert_array_equal(r.root_translation, c30.root_translation)


def test_families_detected():
    assert detect_family(bvh(BVH_FILES[0]).skeleton.names) == "cmu"
    assert detect_family(asf().skeleton.names) == "cmu"
    assert detect_family(["mixamorig:" + n for n in read_bvh(GAME22).skeleton.names]) == "game22"
    assert detect_family(["a", "b"]) == ""


# --------------------------------------------------------------------------------------------------
# BVH semantics, round trip
# --------------------------------------------------------------------------------------------------

TINY = """HIERARCHY
ROOT Hips
{{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition {order}
  JOINT Child
  {{
    OFFSET 1 0 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {{
      OFFSET 0 2 0
    }}
  }}
}}
MOTION
Frames: 1
Frame Time: 0.04
1 2 3 {values} 0 0 0
"""


def test_bvh_channel_order_semantics(tmp_path):
    f = tmp_path / "tiny.bvh"
    # Zrotation 90 then Xrotation 90: R = Rz(90) Rx(90); child offset (1,0,0) → Rz turns x to y
    f.write_text(TINY.format(order="Zrotation Xrotation Yrotation", values="90 90 0"))
    c = read_bvh(f, units_mm=10.0)
    assert c.fps == 25.0
    p = c.joint_positions()[0]
    e = c.end_positions()[0]
    # file coordinates (x, y, z) → world (z, x, y); root at (1,2,3) cm → (30, 10, 20) mm
    np.testing.assert_allclose(p[0], [30, 10, 20])
    np.testing.assert_allclose(p[1] - p[0], [0, 0, 10], atol=1e-12)            # file +y
    # end site (0,2,0): Rz(90) Rx(90) (0,2,0) = Rz(90) (0,0,2) = (0,0,2) → world (2,0,0)·10
    np.testing.assert_allclose(e[1] - p[1], [20, 0, 0], atol=1e-12)
    # the other order: Xrotation 90 then Zrotation 90 → Rx(90) Rz(90) (1,0,0) = Rx(90) (0,1,0) = (0,0,1)
    f.write_text(TINY.format(order="Xrotation Zrotation Yrotation", values="90 90 0"))
    p = read_bvh(f, units_mm=10.0).joint_positions()[0]
    np.testing.assert_allclose(p[1] - p[0], [10, 0, 0], atol=1e-12)            # file +z → world +x


def _random_clip(rng, names, F=7):
    J = len(names)
    parents = np.array([-1] + [int(rng.integers(0, j)) for j in range(1, J)])
    offsets = rng.normal(0, 150, (J, 3))
    ends = np.zeros((J, 3))
    ends[J - 1] = (10.0, 20.0, 30.0)
    sk = Skeleton(names=tuple(names), parents=parents, offsets=offsets, end_sites=ends, family="")
    ang = rng.uniform(-np.pi, np.pi, (F, J, 3))
    ang[..., 1] *= 0.45
    R = euler_to_matrix(ang, "ZXY")
    t = rng.normal(0, 500, (F, 3))
    return Clip(skeleton=sk, fps=60.0, rotations=R, root_translation=t, source="random")


@pytest.mark.parametrize("orders", ["ZXY", "XYZ", "mixed"])
def test_bvh_write_read_round_trip(tmp_path, orders):
    rng = np.random.default_rng(3)
    names = [f"j{k}" for k in range(6)]
    clip = _random_clip(rng, names)
    if orders == "mixed":
        orders = ["ZXY", "XYZ", "ZXY", "XYZ", "ZXY", "XYZ"]
    f = tmp_path / "rt.bvh"
    write_bvh(f, clip, orders=orders, units_mm=10.0)
    text = f.read_text()
    first = orders if isinstance(orders, str) else orders[0]
    assert f"Xposition Yposition Zposition {' '.join(a + 'rotation' for a in first)}" in text
    back = read_bvh(f, units_mm=10.0)
    # the file lists joints depth-first: compare joint by joint through the names
    k = [back.skeleton.names.index(n) for n in clip.skeleton.names]
    assert sorted(back.skeleton.names) == sorted(clip.skeleton.names)
    par = [back.skeleton.names[q] if q >= 0 else None for q in back.skeleton.parents[k]]
    assert par == [clip.skeleton.names[q] if q >= 0 else None for q in clip.skeleton.parents]
    np.testing.assert_allclose(back.skeleton.offsets[k], clip.skeleton.offsets, atol=1e-6)
    np.testing.assert_allclose(back.rotations[:, k], clip.rotations, atol=1e-8)
    np.testing.assert_allclose(back.joint_positions()[:, k], clip.joint_positions(), atol=1e-5)
    np.testing.assert_allclose(back.end_positions()[:, k], clip.end_positions(), atol=1e-5)
    assert back.fps == clip.fps


def test_bvh_round_trip_of_a_cmu_file_infers_units(tmp_path):
    c = bvh(BVH_FILES[0]).frames(0, 20)
    f = tmp_path / "02_01_cm.bvh"
    write_bvh(f, c, orders="YZX", units_mm=10.0)          # now in cm: the unit must be inferred as cm
    back = read_bvh(f)
    assert back.skeleton.family == "cmu"
    np.testing.assert_allclose(back.joint_positions(), c.joint_positions(), atol=1e-4)


def test_unit_inference():
    assert infer_units_mm(1.72) == 1000.0
    assert infer_units_mm(172.0) == 10.0
    assert infer_units_mm(1720.0) == 1.0
    assert infer_units_mm(68.0) == 25.4
    assert infer_units_mm(30.0) == pytest.approx(CMU_UNIT_MM)


# --------------------------------------------------------------------------------------------------
# malformed files
# --------------------------------------------------------------------------------------------------

def _corrupt(tmp_path, src: Path, line_no: int, old: str, new: str) -> Path:
    lines = src.read_text().splitlines()
    assert old in lines[line_no - 1], lines[line_no - 1]
    lines[line_no - 1] = lines[line_no - 1].replace(old, new)
    out = tmp_path / src.name
    out.write_text("\n".join(lines) + "\n")
    return out


def test_bvh_malformed_names_the_line(tmp_path):
    f = _corrupt(tmp_path, BVH_FILES[0], 57, "OFFSET", "OFSET")
    with pytest.raises(InputError, match=r"^02_01\.bvh: line 57: expected 'OFFSET', got 'OFSET'"):
        read_bvh(f)
    lines = BVH_FILES[0].read_text().splitlines()
    bad = lines[:200] + [lines[200].replace(lines[200].split()[3], "abc", 1)] + lines[201:]
    (tmp_path / "02_01.bvh").write_text("\n".join(bad) + "\n")
    with pytest.raises(InputError, match=r"^02_01\.bvh: line 201: expected a number, got 'abc'"):
        read_bvh(tmp_path / "02_01.bvh")
    (tmp_path / "02_01.bvh").write_text("\n".join(lines[:300]) + "\n")
    with pytest.raises(InputError, match=r"^02_01\.bvh: line 300: expected 344 frames \(Frames: line 186\), found 113"):
        read_bvh(tmp_path / "02_01.bvh")
    short = lines[:250] + [" ".join(lines[250].split()[:-1])] + lines[251:]
    (tmp_path / "02_01.bvh").write_text("\n".join(short) + "\n")
    with pytest.raises(InputError, match=r"^02_01\.bvh: line 251: expected 96 channel values, got 95"):
        read_bvh(tmp_path / "02_01.bvh")
    (tmp_path / "x.bvh").write_text("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 2 Xrotation Wrotation\n}\n")
    with pytest.raises(InputError, match=r"^x\.bvh: line 6: no 'MOTION' section"):
        read_bvh(tmp_path / "x.bvh")
    (tmp_path / "x.bvh").write_text("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 2 Xrotation Wrotation\n"
                                    "}\nMOTION\nFrames: 0\nFrame Time: 0.1\n")
    with pytest.raises(InputError, match=r"^x\.bvh: line 5: unknown channel 'Wrotation'"):
        read_bvh(tmp_path / "x.bvh")


def test_asf_amc_malformed_names_the_line(tmp_path):
    f = _corrupt(tmp_path, ASF, 21, "direction 0.673618 -0.716094 0.182886", "direction 0.673618 oops 0.182886")
    with pytest.raises(InputError, match=r"^35\.asf: line 21: expected 3 numbers for the bone direction"):
        read_asf(f)
    f = _corrupt(tmp_path, ASF, 333, "rclavicle rhumerus", "rclavicle rhumerous")
    with pytest.raises(InputError, match=r"^35\.asf: line 333: hierarchy: unknown bone 'rhumerous'"):
        read_asf(f)
    src = AMC30[0]
    f = _corrupt(tmp_path, src, 8, "ltibia 22.5608", "ltibia 22.5608 3")
    with pytest.raises(InputError, match=r"^35_01\.amc: line 8: bone 'ltibia': expected 1 values \(rx\), got 2"):
        read_amc(f, asf())
    f = _corrupt(tmp_path, src, 8, "ltibia", "lknee")
    with pytest.raises(InputError, match=r"^35_01\.amc: line 8: unknown bone 'lknee'"):
        read_amc(f, asf())


def test_missing_files_and_formats(tmp_path):
    with pytest.raises(InputError, match="no such mocap file"):
        read_mocap(tmp_path / "none.bvh")
    (tmp_path / "a.c3d").write_text("x")
    with pytest.raises(InputError, match="unknown mocap format"):
        read_mocap(tmp_path / "a.c3d")
    (tmp_path / "35_01.amc").write_text(AMC30[0].read_text())
    with pytest.raises(InputError, match="no ASF skeleton found"):
        read_mocap(tmp_path / "35_01.amc")


def test_read_mocap_finds_the_asf():
    c = read_mocap(AMC30[0])
    assert c.skeleton.names == asf().skeleton.names and c.fps == 30.0


# --------------------------------------------------------------------------------------------------
# resampling
# --------------------------------------------------------------------------------------------------

def test_resample_120_to_60_and_40_are_frame_subsets():
    c = bvh(BVH_FILES[4])
    for fps, step in ((60.0, 2), (40.0, 3), (30.0, 4)):
        r = resample(c, fps)
        assert r.fps == fps
        assert r.n_frames == (c.n_frames - 1) // step + 1
        np.testing.assert_array_equal(r.rotations, c.rotations[::step])
        np.testing.assert_array_equal(r.root_translation, c.root_translation[::step])


def test_resample_slerp_midpoint_and_lerp():
    sk = Skeleton(names=("a", "b"), parents=np.array([-1, 0]), offsets=np.zeros((2, 3)), end_sites=np.zeros((2, 3)),
                  family="")
    th = np.radians(170.0)
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])

    def rodrigues(a):
        return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K
    R = np.stack([np.stack([np.eye(3), rodrigues(0.4)]), np.stack([rodrigues(th), rodrigues(0.4 - 1.0)])])
    t = np.array([[0.0, 0.0, 0.0], [10.0, -20.0, 30.0]])
    c = Clip(skeleton=sk, fps=10.0, rotations=R, root_translation=t, source="x")
    r = resample(c, 40.0)                      # frames at 0, 1/4, 1/2, 3/4, 1 of the interval
    assert r.n_frames == 5
    np.testing.assert_allclose(r.rotations[2, 0], rodrigues(th / 2), atol=1e-12)
    np.testing.assert_allclose(r.rotations[1, 0], rodrigues(th / 4), atol=1e-12)
    np.testing.assert_allclose(r.rotations[3, 1], rodrigues(0.4 - 0.75), atol=1e-12)
    np.testing.assert_allclose(r.root_translation[1], [2.5, -5.0, 7.5])
    np.testing.assert_array_equal(r.rotations[4], R[1])


def test_resample_frame_times():
    i, s = sample_positions(121, 120.0, 50.0)       # 1 s → 51 frames at k/50 s
    assert i.size == 51
    np.testing.assert_allclose(i + s, np.arange(51) * 2.4, atol=1e-12)
    assert i[-1] + s[-1] == pytest.approx(120.0)
    with pytest.raises(InputError, match="must be positive"):
        resample(bvh(BVH_FILES[4]), 0.0)


# --------------------------------------------------------------------------------------------------
# T-pose
# --------------------------------------------------------------------------------------------------

def test_leading_tpose_detected():
    names = {f.name: f for f in BVH_FILES}
    expect = {name: 1 for name in names}
    expect["07_12.bvh"] = 2
    expect["09_10.bvh"] = 5
    for name, n in expect.items():
        assert leading_tpose_frames(bvh(names[name])) == n, name
    c = bvh(names["07_12.bvh"])
    assert read_mocap(names["07_12.bvh"]).n_frames == c.n_frames - 2
    # once the T-pose is gone, nothing else is dropped
    assert leading_tpose_frames(c.frames(2)) == 0
    assert leading_tpose_frames(read_amc(AMC120, asf())) == 0
    g = read_bvh(GAME22)
    assert leading_tpose_frames(g) == 1
    # the T-pose frames of a CMU BVH are near its rest pose (rotations near identity)
    assert np.degrees(rotation_angle(c.rotations[0, 1:])).mean() < 10


TINY_ASF = """:version 1.10
:name tiny
:units
  mass 1.0
  length 0.5
  angle deg
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name arm
     direction 1 0 0
     length 2
     axis 0 0 90  XYZ
    dof rx
    limits (-180.0 180.0)
  end
  begin
     id 2
     name hand
     direction 1 0 0
     length 1
     axis 0 0 0  XYZ
  end
:hierarchy
  begin
    root arm
    arm hand
  end
"""


def test_asf_amc_axis_semantics(tmp_path):
    """R_b = C M Cᵀ: 'axis 0 0 90' makes the bone's local x the file's y, so rx turns the bone about file y."""
    (tmp_path / "tiny.asf").write_text(TINY_ASF)
    (tmp_path / "tiny_01.amc").write_text(":FULLY-SPECIFIED\n:DEGREES\n1\nroot 1 2 3 0 0 0\narm 90\n"
                                          "2\nroot 1 2 3 0 0 90\narm 0\n")
    a = read_asf(tmp_path / "tiny.asf")
    assert a.units_mm == pytest.approx(50.8)
    c = read_amc(tmp_path / "tiny_01.amc", a, fps=10.0)
    assert c.fps == 10.0 and c.n_frames == 2
    p = c.joint_positions()
    # frame 1: root at file (1,2,3) → world (3,1,2)·50.8
    np.testing.assert_allclose(p[0, 0], np.array([3.0, 1.0, 2.0]) * 50.8)
    # the hand starts at the arm's end: Ry(90)(2,0,0) = (0,0,-2) in the file → world (-2,0,0)
    np.testing.assert_allclose(p[0, 2] - p[0, 1], np.array([-2.0, 0.0, 0.0]) * 50.8, atol=1e-9)
    # frame 2: root RZ 90 turns the arm (file +x) to file +y → world +z
    np.testing.assert_allclose(p[1, 2] - p[1, 1], np.array([0.0, 0.0, 2.0]) * 50.8, atol=1e-9)
    # radians
    (tmp_path / "tiny_02.amc").write_text(f":RADIANS\n1\nroot 0 0 0 0 0 0\narm {np.pi / 2}\n")
    p2 = read_amc(tmp_path / "tiny_02.amc", a).joint_positions()
    np.testing.assert_allclose(p2[0, 2] - p2[0, 1], np.array([-2.0, 0.0, 0.0]) * 50.8, atol=1e-9)
