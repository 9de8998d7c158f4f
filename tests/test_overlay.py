"""Tests of fasttrack.vision.overlay: cone outlines, drawing by body side, overlay videos."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from fasttrack.body.kinematics import pose_cones, pose_markers
from fasttrack.body.model import DOF_INDEX, SEGMENTS, body_from_lengths, rest_pose
from fasttrack.errors import InputError
from fasttrack.vision.camera import look_at
from fasttrack.vision.overlay import (MARKER_COLOUR, SIDE_COLOURS, cone_outlines, draw_pose, ellipse_points,
                                      segment_side, write_overlay_video)

BODY = body_from_lengths(1750.0)
W, H = 160, 120


def _camera():
    # in front of the actor (who faces +x), seeing the whole body
    return look_at("c1", (4500.0, 600.0, 1100.0), (0.0, 0.0, 900.0), width=W, height=H, focal=110.0)


def _pose(dx=0.0):
    p = rest_pose(950.0)
    p[DOF_INDEX["root_x"]] += dx
    return p


def test_outline_is_hull_of_projected_end_ellipses():
    cam = _camera()
    cones = pose_cones(_pose()[None], BODY)[0]
    hulls = cone_outlines(cones, BODY.radii, cam, samples=12)
    assert len(hulls) == 15
    for s, hull in enumerate(hulls):
        assert hull is not None and hull.shape[1] == 2
        uv = cam.project(ellipse_points(cones[s], BODY.radii[s], 12))
        # every projected sample is inside (or on) the hull, and the hull's vertices are samples
        inside = [cv2.pointPolygonTest(hull.astype(np.float32), (float(u), float(v)), True) for u, v in uv]
        assert min(inside) > -1e-3
        d = np.linalg.norm(hull[:, None] - uv[None], axis=2).min(axis=1)
        assert d.max() < 1e-3
        # the projected axis end points lie inside the outline
        for q in cam.project(cones[s, :2]):
            assert cv2.pointPolygonTest(hull.astype(np.float32), (float(q[0]), float(q[1])), False) >= 0


def test_ellipse_points_lie_on_the_end_ellipses():
    cones = pose_cones(_pose()[None], BODY)[0]
    s = SEGMENTS.index("l_thigh")
    pts = ellipse_points(cones[s], BODY.radii[s], 8)
    p0, p1, u, v = cones[s]
    a0, b0, a1, b1 = BODY.radii[s]
    e0, e1 = pts[:8] - p0, pts[8:] - p1
    np.testing.assert_allclose((e0 @ u / a0) ** 2 + (e0 @ v / b0) ** 2, 1.0)
    np.testing.assert_allclose((e1 @ u / a1) ** 2 + (e1 @ v / b1) ** 2, 1.0)
    np.testing.assert_allclose(e0 @ np.cross(u, v), 0.0, atol=1e-9)


def test_cones_behind_camera_are_not_drawn():
    away = look_at("back", (4500.0, 0.0, 1000.0), (9000.0, 0.0, 1000.0), width=W, height=H)
    assert all(h is None for h in cone_outlines(pose_cones(_pose()[None], BODY)[0], BODY.radii, away))
    frame = np.full((H, W, 3), 17, np.uint8)
    np.testing.assert_array_equal(draw_pose(frame, _pose(), BODY, away), frame)


def test_draw_pose_colours_by_body_side():
    cam = _camera()
    frame = np.zeros((H, W), np.uint8)                         # grey frame → BGR output
    out = draw_pose(frame, _pose(), BODY, cam)
    assert out.shape == (H, W, 3) and out.dtype == np.uint8 and frame.max() == 0
    hulls = cone_outlines(pose_cones(_pose()[None], BODY)[0], BODY.radii, cam)
    for side, colour in SIDE_COLOURS.items():
        lines = np.zeros((H, W), np.uint8)
        for name, hull in zip(SEGMENTS, hulls):
            if segment_side(name) == side:
                cv2.polylines(lines, [np.round(hull).astype(np.int32)], True, 1, 1)
        near = cv2.distanceTransform(1 - lines, cv2.DIST_L2, cv2.DIST_MASK_PRECISE) <= 2.0
        dominant = np.argmax(colour)
        others = [k for k in range(3) if k != dominant]
        this = (out[:, :, dominant] > 60) & np.all(out[:, :, others] < 0.6 * out[:, :, [dominant]], axis=2)
        assert this.sum() > 20
        assert near[this].mean() > 0.97                       # pixels of this colour sit on this side's outlines


def test_markers_drawn_as_dots():
    cam = _camera()
    m = pose_markers(_pose()[None], BODY)[0]
    out = draw_pose(np.zeros((H, W, 3), np.uint8), _pose(), BODY, cam, markers=m, marker_radius=2)
    for u, v in np.rint(cam.project(m)).astype(int):
        np.testing.assert_array_equal(out[v, u], MARKER_COLOUR)


def test_draw_pose_rejects_bad_input():
    cam = _camera()
    with pytest.raises(InputError, match="40 values"):
        draw_pose(np.zeros((H, W, 3), np.uint8), np.zeros(39), BODY, cam)
    bad = _pose()
    bad[3] = np.nan
    with pytest.raises(InputError, match="NaN"):
        draw_pose(np.zeros((H, W, 3), np.uint8), bad, BODY, cam)
    with pytest.raises(InputError, match="8-bit"):
        draw_pose(np.zeros((H, W, 3)), _pose(), BODY, cam)


def _frames(n, seed=0):
    rng = np.random.default_rng(seed)
    base = cv2.GaussianBlur(rng.integers(40, 200, (H, W, 3)).astype(np.uint8), (0, 0), 2.0)
    return [np.roll(base, 3 * i, axis=1) for i in range(n)]


def test_write_overlay_video_roundtrip(tmp_path):
    cam = _camera()
    poses = np.stack([_pose(dx) for dx in (0.0, 100.0, 200.0)])
    truth = pose_markers(poses, BODY)
    frames = _frames(3)
    path = write_overlay_video(tmp_path / "out" / "ov.avi", frames, poses, BODY, cam, fps=25.0, truth=truth)
    assert path.is_file() and [p.name for p in path.parent.iterdir()] == ["ov.avi"]
    cap = cv2.VideoCapture(str(path))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 3
    assert (cap.get(cv2.CAP_PROP_FRAME_WIDTH), cap.get(cv2.CAP_PROP_FRAME_HEIGHT)) == (W, H)
    back = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        back.append(f)
    cap.release()
    assert len(back) == 3
    for f, src, p, m in zip(back, frames, poses, truth):
        want = draw_pose(src, p, BODY, cam, m).astype(float)
        err = np.abs(f.astype(float) - want)
        assert err.mean() < 4.0                                 # MJPG is lossy
        drawn = (src != want).any(axis=2)                       # outline and marker pixels
        assert drawn.sum() > 50
        assert err[drawn].mean() < 0.5 * np.abs(f.astype(float) - src)[drawn].mean()

    # from a video file, starting at frame 1
    _write = cv2.VideoWriter(str(tmp_path / "cam.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (W, H))
    for f in _frames(4):
        _write.write(f)
    _write.release()
    calls = []
    write_overlay_video(tmp_path / "ov2.avi", tmp_path / "cam.avi", poses, BODY, cam, 25.0, start=1,
                        progress=lambda i, n: calls.append(i))
    assert calls == [1, 2, 3]


def test_write_overlay_video_errors(tmp_path):
    cam = _camera()
    poses = np.stack([_pose()] * 3)
    with pytest.raises(InputError, match=r"\.avi"):
        write_overlay_video(tmp_path / "ov.mp4", _frames(3), poses, BODY, cam, 25.0)
    with pytest.raises(InputError, match="poses must be"):
        write_overlay_video(tmp_path / "ov.avi", _frames(3), poses[:, :30], BODY, cam, 25.0)
    with pytest.raises(InputError, match="only 2 frames"):
        write_overlay_video(tmp_path / "ov.avi", _frames(2), poses, BODY, cam, 25.0)
    with pytest.raises(InputError, match="missing.avi: cannot open the video"):
        write_overlay_video(tmp_path / "ov.avi", tmp_path / "missing.avi", poses, BODY, cam, 25.0)
    with pytest.raises(InputError, match="truth markers"):
        write_overlay_video(tmp_path / "ov.avi", _frames(3), poses, BODY, cam, 25.0, truth=np.zeros((2, 15, 3)))
    assert not (tmp_path / "ov.avi").exists() and list(tmp_path.iterdir()) == []
