"""A 3D view of a tracked motion: the skeleton (and the truth where known) from a slowly orbiting viewpoint.

A virtual pinhole camera (:func:`fasttrack.vision.camera.look_at`, no distortion) circles the
motion's ground-plane centre at a radius that keeps the whole path in view, ``elevation`` degrees
above the horizontal, one turn per ``seconds_per_turn`` seconds of video, and looks at a point 0.9 m
above the floor. Each frame draws a floor grid (500 mm squares), the estimated body model's bones
(the 17 frame origins and the head, hand and foot ends; left side blue, right side red, the
centre line yellow) and, where the truth is given, its 15 markers as white dots joined by grey
lines. Rendered with OpenCV into an mp4 (``mp4v``); where this OpenCV cannot write mp4 the
video is an MJPG ``.avi`` beside it (the path returned says which).
"""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..body.kinematics import forward_kinematics, markers as fk_markers
from ..body.model import FRAME_PARENT, FRAMES, MARKER_INDEX, SEGMENT_FRAME, BodyShape
from ..errors import RunError
from ..io import atomic_path
from ..vision.camera import look_at

#: the bones drawn between true markers (names of fasttrack.body.model.MARKERS)
MARKER_BONES = (("pelvis", "thorax"), ("thorax", "head"),
                ("thorax", "l_shoulder"), ("l_shoulder", "l_elbow"), ("l_elbow", "l_wrist"),
                ("thorax", "r_shoulder"), ("r_shoulder", "r_elbow"), ("r_elbow", "r_wrist"),
                ("pelvis", "l_hip"), ("l_hip", "l_knee"), ("l_knee", "l_ankle"),
                ("pelvis", "r_hip"), ("r_hip", "r_knee"), ("r_knee", "r_ankle"))
SIZE = (640, 480)
GRID_MM = 500.0
LOOK_HEIGHT_MM = 900.0
COLOURS = {"l": (235, 140, 40), "r": (50, 60, 230), "c": (40, 210, 230)}     # BGR
TRUTH_COLOUR = (255, 255, 255)
TRUTH_BONE = (150, 150, 150)


def _side(frame_name: str) -> str:
    return frame_name[0] if frame_name[:2] in ("l_", "r_") else "c"


def skeleton_points(poses, body: BodyShape) -> tuple[np.ndarray, list[tuple[int, int, str]]]:
    """World points (T, 17 + 5, 3) — frame origins then the head, hand, foot ends — and the bones (i, j, side)."""
    R, t = forward_kinematics(poses, body)
    ends, bones = [], []
    for f in range(1, len(FRAMES)):
        bones.append((int(FRAME_PARENT[f]), f, _side(FRAMES[f])))
    for k, name in enumerate(("head", "l_hand", "r_hand", "l_foot", "r_foot")):
        f = FRAMES.index(name)
        s = int(np.flatnonzero(SEGMENT_FRAME == f)[0])
        ends.append(t[:, f] + R[:, f] @ (body.seg_axis[s] * body.seg_length[s]))
        bones.append((f, len(FRAMES) + k, _side(name)))
    return np.concatenate([t, np.stack(ends, axis=1)], axis=1), bones


def orbit_camera(centre, radius: float, azimuth_deg: float, elevation_deg: float, size=SIZE):
    """The virtual camera at ``azimuth_deg`` on the orbit (a :class:`~fasttrack.vision.camera.Camera`)."""
    a, e = np.radians(azimuth_deg), np.radians(elevation_deg)
    target = np.array([centre[0], centre[1], LOOK_HEIGHT_MM])
    pos = target + radius * np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    return look_at("view", pos, target, width=size[0], height=size[1], focal=0.9 * size[0])


def _pix(cam, X):
    """Pixel positions (N, 2) int and in-front flags (N,) of world points X (N, 3)."""
    z = cam.to_camera(X)[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = cam.project(X)
    ok = (z > 1.0) & np.all(np.isfinite(uv), axis=1) & np.all(np.abs(uv) < 1e5, axis=1)
    return np.where(ok[:, None], np.round(uv), 0).astype(np.int64), ok


def draw_view(cam, points, bones, truth=None, grid=None, text: str = "") -> np.ndarray:
    """One BGR frame: floor grid segments ``grid`` (G, 2, 3), the skeleton, the true markers."""
    img = np.full((cam.height, cam.width, 3), 28, dtype=np.uint8)
    if grid is not None and len(grid):
        uv, ok = _pix(cam, grid.reshape(-1, 3))
        uv, ok = uv.reshape(-1, 2, 2), ok.reshape(-1, 2)
        for (a, b), (oa, ob) in zip(uv, ok):
            if oa and ob:
                cv2.line(img, tuple(map(int, a)), tuple(map(int, b)), (70, 70, 70), 1, cv2.LINE_AA)
    if truth is not None:
        uv, ok = _pix(cam, truth)
        for a, b in MARKER_BONES:
            i, j = MARKER_INDEX[a], MARKER_INDEX[b]
            if ok[i] and ok[j]:
                cv2.line(img, tuple(map(int, uv[i])), tuple(map(int, uv[j])), TRUTH_BONE, 1, cv2.LINE_AA)
        for p, o in zip(uv, ok):
            if o:
                cv2.circle(img, tuple(map(int, p)), 3, TRUTH_COLOUR, -1, cv2.LINE_AA)
    uv, ok = _pix(cam, points)
    for i, j, side in bones:
        if ok[i] and ok[j]:
            cv2.line(img, tuple(map(int, uv[i])), tuple(map(int, uv[j])), COLOURS[side], 2, cv2.LINE_AA)
    if text:
        cv2.putText(img, text, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (230, 230, 230), 1, cv2.LINE_AA)
    return img


def floor_grid(lo, hi) -> np.ndarray:
    """Grid segments (G, 2, 3) on z = 0 covering [lo, hi] (x, y) in GRID_MM steps."""
    x0, y0 = np.floor(np.asarray(lo) / GRID_MM) * GRID_MM
    x1, y1 = np.ceil(np.asarray(hi) / GRID_MM) * GRID_MM
    segs = [((x, y0, 0.0), (x, y1, 0.0)) for x in np.arange(x0, x1 + 1, GRID_MM)]
    segs += [((x0, y, 0.0), (x1, y, 0.0)) for y in np.arange(y0, y1 + 1, GRID_MM)]
    return np.array(segs, dtype=np.float64)


def _writer(tmp: Path, fps: float, fourcc: str):
    w = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*fourcc), float(fps), SIZE, True)
    return w if w.isOpened() else None


def write_view_video(path, poses, body: BodyShape, fps: float, truth=None, frames=None,
                     seconds_per_turn: float = 20.0, elevation_deg: float = 20.0, title: str = "") -> Path:
    """Write the orbiting 3D view of poses (T, 40) (module docstring); returns the video's path.

    ``truth`` (T, 15, 3) true markers or None; ``frames`` (T,) take frame numbers for the caption.
    """
    x = np.atleast_2d(np.asarray(poses, dtype=np.float64))
    T = len(x)
    pts, bones = skeleton_points(x, body)
    tr = None if truth is None else np.asarray(truth, dtype=np.float64).reshape(T, -1, 3)
    allp = pts.reshape(-1, 3) if tr is None else np.concatenate([pts.reshape(-1, 3), tr.reshape(-1, 3)])
    lo, hi = allp[:, :2].min(0) - 500.0, allp[:, :2].max(0) + 500.0
    centre = 0.5 * (lo + hi)
    radius = max(3500.0, 1.6 * float(np.linalg.norm(hi - lo)))
    grid = floor_grid(lo, hi)
    fr = np.arange(T) if frames is None else np.asarray(frames)
    path = Path(path)
    for suffix, fourcc in ((path.suffix or ".mp4", "mp4v"), (".avi", "MJPG")):
        target = path.with_suffix(suffix)
        try:
            with atomic_path(target) as tmp:
                w = _writer(tmp, fps, fourcc)
                if w is None:
                    raise _NoCodec
                try:
                    for k in range(T):
                        az = -90.0 + 360.0 * (k / float(fps)) / seconds_per_turn
                        cam = orbit_camera(centre, radius, az, elevation_deg)
                        caption = f"{title}  frame {int(fr[k])}" + ("  (white: truth)" if tr is not None else "")
                        w.write(draw_view(cam, pts[k], bones, None if tr is None else tr[k], grid, caption))
                finally:
                    w.release()
        except _NoCodec:
            continue
        return target
    raise RunError(f"{path}: this OpenCV writes neither mp4 (mp4v) nor MJPG .avi video; install opencv with FFmpeg")


class _NoCodec(Exception):
    """The video writer could not open with this codec (the temporary is removed)."""
