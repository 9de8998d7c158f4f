"""Cameras: Numba projection vs cv2.projectPoints, conventions, calibration file round trips and errors."""
from __future__ import annotations

import json
from dataclasses import replace

import cv2
import numpy as np
import pytest

from fasttrack.errors import InputError
from fasttrack.vision.calibration import (cal_text, read_cal, read_camera, write_cal, write_camera,
                                          write_camera_json, write_camera_yaml)
from fasttrack.vision.camera import (UNDISTORT_TOL, Camera, distort, distort_normalized, look_at, pixel_rays,
                                    rodrigues, rotation_vector, undistort, undistort_normalized)
from fasttrack.vision.project import pack_camera, project_points


def random_camera(rng, distorted=True, skew=True, name="cam") -> Camera:
    c = look_at(name, rng.normal(0, 1, 3) * 500 + np.array([0.0, -4000.0, 1500.0]), rng.normal(0, 200, 3))
    kc = rng.normal(0, [0.2, 0.1, 0.003, 0.003, 0.02]) if distorted else np.zeros(5)
    return replace(c, fc=c.fc * rng.uniform(0.8, 1.2, 2), cc=c.cc + rng.normal(0, 10, 2), kc=kc,
                   alpha=float(rng.normal(0, 0.01)) if skew else 0.0)


def points_in_view(rng, n=200):
    return rng.normal(0, 1, (n, 3)) * np.array([400.0, 400.0, 500.0]) + np.array([0.0, 0.0, 900.0])


@pytest.mark.parametrize("seed", range(4))
def test_projection_matches_cv2_without_skew(seed):
    rng = np.random.default_rng(seed)
    cam = random_camera(rng, distorted=seed > 0, skew=False)
    X = points_in_view(rng)
    uv, z = project_points(cam, X)
    ref, _ = cv2.projectPoints(X, cam.rvec, cam.T, cam.K, cam.kc)
    np.testing.assert_allclose(uv, ref[:, 0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(z, (X @ cam.R.T + cam.T)[:, 2], rtol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_projection_with_skew_matches_K_applied_to_cv2_distorted_coordinates(seed):
    rng = np.random.default_rng(10 + seed)
    cam = random_camera(rng, distorted=True, skew=True)
    assert cam.alpha != 0.0
    X = points_in_view(rng)
    # cv2 has no skew: distort with an identity matrix, then apply the full K (with skew)
    xd, _ = cv2.projectPoints(X, cam.rvec, cam.T, np.eye(3), cam.kc)
    h = np.concatenate([xd[:, 0], np.ones((len(X), 1))], axis=1) @ cam.K.T
    uv, _ = project_points(cam, X)
    np.testing.assert_allclose(uv, h[:, :2], rtol=0, atol=1e-6)
    np.testing.assert_allclose(cam.project(X), uv, rtol=0, atol=1e-8)   # NumPy method agrees


def test_look_at_conventions_and_scaling():
    cam = look_at("c", (0, -4000, 1000), (0, 0, 1000))
    uv, z = project_points(cam, [[0.0, 0.0, 1000.0], [100.0, 0.0, 1000.0], [0.0, 0.0, 1100.0]])
    np.testing.assert_allclose(uv, [[319.5, 239.5], [339.5, 239.5], [319.5, 219.5]], atol=1e-9)  # +x right, +z up
    np.testing.assert_allclose(z, 4000.0)
    np.testing.assert_allclose(cam.center, [0, -4000, 1000], atol=1e-9)
    half = cam.scaled(0.5)
    assert (half.width, half.height) == (320, 240)
    uv_half, _ = project_points(half, [[100.0, 0.0, 1000.0]])
    np.testing.assert_allclose(uv_half[0], (uv[1] + 0.5) * 0.5 - 0.5, atol=1e-9)
    inside = cam.in_view(np.array([[0.0, 0.0, 1000.0], [0.0, 0.0, 5000.0], [0.0, -5000.0, 1000.0]]))
    assert inside.tolist() == [True, False, False]


def test_packed_camera_layout():
    rng = np.random.default_rng(3)
    cam = random_camera(rng)
    c = pack_camera(cam)
    assert c.shape == (23,) and c[22] == 1.0
    np.testing.assert_array_equal(c[10:19], cam.R.ravel())
    assert pack_camera(replace(cam, kc=np.zeros(5)))[22] == 0.0


@pytest.mark.parametrize("angle", [0.0, 1e-9, 0.3, 2.0, np.pi - 1e-9, np.pi])
def test_rodrigues_round_trip_and_cv2(angle):
    rng = np.random.default_rng(4)
    axis = rng.normal(0, 1, 3)
    r = axis / np.linalg.norm(axis) * angle
    R = rodrigues(r)
    np.testing.assert_allclose(R, cv2.Rodrigues(r)[0], atol=1e-12)
    np.testing.assert_allclose(rodrigues(rotation_vector(R)), R, atol=1e-9)


def test_from_opencv_reads_skew_and_rejects_bad_matrices():
    K = np.array([[800.0, 4.0, 320.0], [0.0, 810.0, 240.0], [0.0, 0.0, 1.0]])
    cam = Camera.from_opencv("c", 640, 480, K, [0.1, 0.01, 0.0, 0.0], np.zeros(3), [0, 0, 4000])
    assert cam.alpha == pytest.approx(4.0 / 800.0)
    np.testing.assert_allclose(cam.K, K)
    np.testing.assert_array_equal(cam.kc, [0.1, 0.01, 0, 0, 0])
    with pytest.raises(ValueError):
        Camera.from_opencv("c", 640, 480, np.eye(3) * 2, np.zeros(5), np.eye(3), np.zeros(3))
    with pytest.raises(ValueError):
        Camera.from_opencv("c", 640, 480, K, [0, 0, 0, 0, 0, 0.5], np.eye(3), np.zeros(3))


def assert_same_camera(a: Camera, b: Camera, exact=True):
    assert (a.width, a.height) == (b.width, b.height)
    for f in ("fc", "cc", "R", "T", "kc"):
        if exact:
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
        else:
            np.testing.assert_allclose(getattr(a, f), getattr(b, f), rtol=1e-12, atol=1e-9, err_msg=f)
    assert a.alpha == pytest.approx(b.alpha, abs=0 if exact else 1e-15)


def test_cal_round_trip_and_one_based_cc(tmp_path):
    rng = np.random.default_rng(5)
    cam = random_camera(rng, name="C1")
    path = tmp_path / "C1.cal"
    write_cal(path, cam)
    back = read_cal(path, 640, 480)
    assert back.name == "C1"
    assert_same_camera(back, cam, exact=False)
    cc_file = [float(x) for x in path.read_text().splitlines()[1].split()]
    np.testing.assert_allclose(cc_file, cam.cc + 1.0)           # 1-based in the file
    back0 = read_cal(path, origin=0)
    np.testing.assert_allclose(back0.cc, cam.cc + 1.0)
    assert read_camera(path).width == 640                       # HumanEva default size


def test_cal_accepts_one_number_per_line_and_comments(tmp_path):
    cam = look_at("c", (0, -4000, 1500), (0, 0, 900))
    nums = cal_text(cam).split()
    path = tmp_path / "x.cal"
    path.write_text("% HumanEva camera\n" + "\n".join(nums) + "  # end\n")
    assert_same_camera(read_cal(path), cam, exact=False)


def test_cal_errors_name_file_and_line(tmp_path):
    cam = look_at("c", (0, -4000, 1500), (0, 0, 900))
    lines = cal_text(cam).splitlines()
    bad = tmp_path / "bad.cal"
    bad.write_text("\n".join(lines[:3] + ["0.1 zero 0 0 0"] + lines[4:]) + "\n")
    with pytest.raises(InputError, match=r"bad\.cal: line 4: 'zero' is not a number \(expected kc"):
        read_cal(bad)
    bad.write_text("\n".join(lines[:-1]) + "\n")
    with pytest.raises(InputError, match=r"bad\.cal: line 7: file ends after 19 of 22 numbers \(missing T\)"):
        read_cal(bad)
    bad.write_text("\n".join(lines + ["1.0"]) + "\n")
    with pytest.raises(InputError, match=r"bad\.cal: line 9: unexpected extra number"):
        read_cal(bad)
    bad.write_text("\n".join(lines[:4] + ["1 0 0", "0 2 0", "0 0 1"] + lines[7:]) + "\n")
    with pytest.raises(InputError, match=r"bad\.cal: line 5: R is not a rotation"):
        read_cal(bad)
    bad.write_text("\n".join(["nan 800"] + lines[1:]) + "\n")
    with pytest.raises(InputError, match=r"line 1: fc is 'nan'"):
        read_cal(bad)
    with pytest.raises(InputError, match="no such calibration file"):
        read_cal(tmp_path / "missing.cal")


@pytest.mark.parametrize("suffix", [".json", ".yaml"])
def test_json_and_yaml_round_trip(tmp_path, suffix):
    rng = np.random.default_rng(6)
    cam = random_camera(rng, name="C2")
    path = tmp_path / ("C2" + suffix)
    write_camera(path, cam)
    back = read_camera(path)
    assert back.name == "C2"
    assert_same_camera(back, cam, exact=True)


def test_yaml_is_opencv_filestorage_both_ways(tmp_path):
    rng = np.random.default_rng(7)
    cam = random_camera(rng)
    path = tmp_path / "c.yaml"
    write_camera_yaml(path, cam)
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    np.testing.assert_allclose(fs.getNode("camera_matrix").mat(), cam.K)
    np.testing.assert_allclose(fs.getNode("dist_coeffs").mat().ravel(), cam.kc)
    assert int(fs.getNode("width").real()) == cam.width
    fs.release()
    # a file written by cv2 itself, with rvec and OpenCV's key names
    out = tmp_path / "cv.yml"
    fs = cv2.FileStorage(str(out), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.write("camera_matrix", cam.K)
    fs.write("distortion_coefficients", cam.kc.reshape(1, 5))
    fs.write("rvec", cam.rvec.reshape(3, 1))
    fs.write("tvec", cam.T.reshape(3, 1))
    fs.release()
    back = read_camera(out)
    assert_same_camera(back, replace(cam, width=640, height=480), exact=False)


def test_json_pixel_origin_and_rvec(tmp_path):
    cam = look_at("c", (0, -4000, 1500), (0, 0, 900))
    d = {"camera_matrix": (cam.K + np.array([[0, 0, 1], [0, 0, 1], [0, 0, 0]])).tolist(),
         "dist_coeffs": [0, 0, 0, 0], "rvec": cam.rvec.tolist(), "T": cam.T.tolist(),
         "width": 640, "height": 480, "pixel_origin": 1}
    path = tmp_path / "c.json"
    path.write_text(json.dumps(d))
    assert_same_camera(read_camera(path), cam, exact=False)


def test_json_errors_name_file_and_line(tmp_path):
    cam = look_at("c", (0, -4000, 1500), (0, 0, 900))
    path = tmp_path / "c.json"
    write_camera_json(path, cam)
    good = json.loads(path.read_text())
    path.write_text(path.read_text().replace('"width": 640,', '"width": 640,,'))
    with pytest.raises(InputError, match=r"c\.json: line 3: invalid JSON"):
        read_camera(path)
    bad = dict(good, T=[1.0, 2.0])
    path.write_text(json.dumps(bad, indent=2))
    line = next(i for i, ln in enumerate(path.read_text().splitlines(), 1) if '"T"' in ln)
    with pytest.raises(InputError, match=rf"c\.json: line {line}: T: expected 3 numbers"):
        read_camera(path)
    bad = {k: v for k, v in good.items() if k not in ("R", "rvec")}
    path.write_text(json.dumps(bad, indent=2))
    with pytest.raises(InputError, match=r"c\.json: line 1: missing key 'R'"):
        read_camera(path)
    bad = dict(good, width=-3)
    path.write_text(json.dumps(bad, indent=2))
    with pytest.raises(InputError, match=r"width: expected a positive integer"):
        read_camera(path)
    with pytest.raises(InputError, match="unknown calibration format"):
        read_camera(tmp_path / "c.txt")


# ----------------------------------------------------------------------------------------------
# distortion and its inverse (the contract of fasttrack.vision.camera)
# ----------------------------------------------------------------------------------------------

#: a barrel lens far stronger than any preset (k1 −0.19 at most), still one-to-one over the image
STRONG_KC = np.array([-0.42, 0.21, 0.004, -0.003, -0.02])


def _lens_cameras():
    base = look_at("L", (0.0, -4000.0, 1500.0), (0.0, 0.0, 900.0), width=320, height=240, focal=300.0)
    mild = replace(base, name="mild", kc=np.array([-0.17, 0.06, 0.0008, -0.0006, 0.0]), alpha=0.003)
    strong = replace(base, name="strong", kc=STRONG_KC, alpha=-0.002, fc=np.array([300.0, 303.0]))
    return mild, strong


def _pixel_grid(cam, step=1):
    v, u = np.mgrid[0:cam.height:step, 0:cam.width:step].astype(np.float64)
    # the image's outer edges too (pixel edges at -0.5 and W - 0.5, H - 0.5)
    u = np.concatenate([u.ravel(), np.full(cam.height, -0.5), np.full(cam.height, cam.width - 0.5)])
    v = np.concatenate([v.ravel(), np.arange(cam.height), np.arange(cam.height)])
    return u, v


@pytest.mark.parametrize("which", [0, 1])
def test_undistort_inverts_distort_over_the_whole_image(which):
    cam = _lens_cameras()[which]
    u, v = _pixel_grid(cam)
    x, y = undistort(cam, u, v)
    xd, yd = distort_normalized(cam.kc, x, y)
    # back to pixels with the camera's own intrinsics: the round trip is exact to 1e-9 px
    uu = cam.fc[0] * (xd + cam.alpha * yd) + cam.cc[0]
    vv = cam.fc[1] * yd + cam.cc[1]
    assert np.abs(uu - u).max() < 1e-9 and np.abs(vv - v).max() < 1e-9
    # and the other way: undistort(distort(x)) == x for points spread over the image
    xs, ys = x[::37], y[::37]
    x2, y2, ok = undistort_normalized(cam.kc, *distort_normalized(cam.kc, xs, ys))
    assert ok.all()
    assert np.abs(x2 - xs).max() * cam.fc[0] < 1e-9 and np.abs(y2 - ys).max() * cam.fc[1] < 1e-9
    # the inverse is not the identity: the lens moves the corners by pixels
    assert np.abs((x - (u - cam.cc[0]) / cam.fc[0]) * cam.fc[0]).max() > (20.0 if which else 5.0)


def test_distort_kernel_and_numpy_forms_agree_bit_for_bit():
    rng = np.random.default_rng(5)
    x, y = rng.uniform(-0.6, 0.6, (2, 50))
    xa, ya = distort_normalized(STRONG_KC, x, y)
    for i in range(50):
        assert distort(x[i], y[i], *STRONG_KC) == (xa[i], ya[i])      # the @njit helper the kernels inline
    cam = _lens_cameras()[1]
    X = points_in_view(rng, 100)
    uv, _ = project_points(cam, X)        # (R X + T and 1/z are summed in another order: not bit-equal)
    assert np.abs(uv - cam.project(X)).max() < 1e-9


def test_an_inverse_that_does_not_converge_is_flagged_and_one_line_error():
    cam = replace(_lens_cameras()[0], name="fold", kc=np.array([-2.5, 0.0, 0.0, 0.0, 0.0]))
    u, v = _pixel_grid(cam, step=8)
    yd = (v - cam.cc[1]) / cam.fc[1]
    xd = (u - cam.cc[0]) / cam.fc[0] - cam.alpha * yd
    _, _, ok = undistort_normalized(cam.kc, xd, yd)
    assert not ok.all() and ok.any()                                 # the centre inverts, the corners do not
    centre = np.hypot(xd, yd) < 0.1
    assert ok[centre].all()
    with pytest.raises(InputError, match=r"camera fold: lens distortion .* cannot be inverted at pixel") as e:
        undistort(cam, u, v)
    assert "\n" not in str(e.value) and f"> {UNDISTORT_TOL:g}" in str(e.value)
    x, y = undistort(cam, cam.cc[0], cam.cc[1])                       # a converging point is no error
    assert abs(x) < 1e-12 and abs(y) < 1e-12


@pytest.mark.parametrize("which", [0, 1])
def test_pixel_rays_pass_through_the_points_they_image(which):
    cam = _lens_cameras()[which]
    u, v = _pixel_grid(cam, step=9)
    o, d = pixel_rays(cam, u, v)
    assert d.shape == u.shape + (3,) and np.array_equal(o, cam.center)
    assert np.abs(np.linalg.norm(d, axis=-1) - 1.0).max() < 1e-12
    for s in (300.0, 4000.0, 20000.0):                               # every depth along the ray
        uv = cam.project(o + s * d)
        assert np.abs(uv[..., 0] - u).max() < 1e-9 and np.abs(uv[..., 1] - v).max() < 1e-9
        assert (cam.to_camera(o + s * d)[..., 2] > 0).all()          # in front of the camera
    # scalar pixels give one ray (3,), the same as in a batch
    o1, d1 = pixel_rays(cam, u[5], v[5])
    assert d1.shape == (3,) and np.allclose(d1, d[5], rtol=0, atol=1e-15)
