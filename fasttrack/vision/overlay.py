"""Overlay drawing: a pose's projected cone outlines (and ground-truth markers) on video frames.

The outline of cone s in camera c is the convex hull of its two projected end ellipses
(DESIGN §7), sampled at M angles φ_m = 2πm/M:

    e0_m = p0 + a0 cos φ_m · u + b0 sin φ_m · v,    e1_m = p1 + a1 cos φ_m · u + b1 sin φ_m · v
    outline_s = hull(π_c(e0_1..M, e1_1..M))

with p0, p1, u, v from :func:`fasttrack.body.kinematics.pose_cones` and (a0, b0, a1, b1) =
``body.radii[s]``. A cone with any sample less than ``MIN_DEPTH`` mm in front of the camera is not
drawn. Colours (BGR) by body side: left segments blue, right red, the trunk and head green;
ground-truth markers are yellow dots.

This is plain NumPy + cv2 (one pose, one camera at a time), independent of the likelihood's
silhouette kernels.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable, Iterable

import cv2
import numpy as np

from ..body.kinematics import pose_cones
from ..body.model import N_DOF, N_SEGMENTS, SEGMENTS, BodyShape
from ..errors import InputError
from ..io import atomic_path
from .camera import Camera

#: BGR colours by body side
SIDE_COLOURS = {"l": (255, 128, 0), "r": (0, 0, 255), "c": (0, 200, 0)}
#: BGR colour of ground-truth marker dots
MARKER_COLOUR = (0, 255, 255)
#: cones with a sample closer than this (mm, camera z) are not drawn
MIN_DEPTH = 1.0
#: sub-pixel bits for cv2 drawing (coordinates × 2^SHIFT)
SHIFT = 4


def segment_side(name: str) -> str:
    """'l', 'r' or 'c' (centre) from a segment name."""
    return name[0] if name[:2] in ("l_", "r_") else "c"


SEGMENT_COLOURS = tuple(SIDE_COLOURS[segment_side(n)] for n in SEGMENTS)


def ellipse_points(cone: np.ndarray, radii: np.ndarray, samples: int = 16) -> np.ndarray:
    """World points (2M, 3) on the two end ellipses of one cone (rows p0, p1, u, v; radii a0 b0 a1 b1)."""
    phi = 2.0 * np.pi * np.arange(samples) / samples
    c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
    p0, p1, u, v = cone
    a0, b0, a1, b1 = radii
    e0 = p0 + a0 * c * u + b0 * s * v
    e1 = p1 + a1 * c * u + b1 * s * v
    return np.concatenate([e0, e1], axis=0)


def cone_outlines(cones: np.ndarray, radii: np.ndarray, camera: Camera, samples: int = 16) -> list:
    """Outline polygons of the 15 cones of one pose: a list of (n,2) float64 pixel hulls or None."""
    cones = np.asarray(cones, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    if cones.shape != (N_SEGMENTS, 4, 3) or radii.shape != (N_SEGMENTS, 4):
        raise ValueError(f"cone_outlines: expected cones (15,4,3) and radii (15,4), got {cones.shape}, "
                         f"{radii.shape}")
    out = []
    for s in range(N_SEGMENTS):
        pts = ellipse_points(cones[s], radii[s], samples)
        if np.any(camera.to_camera(pts)[:, 2] < MIN_DEPTH):
            out.append(None)
            continue
        uv = camera.project(pts)
        if not np.all(np.isfinite(uv)):
            out.append(None)
            continue
        hull = cv2.convexHull(uv.astype(np.float32)).reshape(-1, 2)
        out.append(hull.astype(np.float64))
    return out


def _as_pose(pose) -> np.ndarray:
    p = np.asarray(pose, dtype=np.float64)
    if p.shape != (N_DOF,):
        raise InputError(f"overlay: a pose must have {N_DOF} values, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InputError("overlay: the pose contains NaN or inf; pass finite pose estimates")
    return p


def _bgr(frame) -> np.ndarray:
    f = np.asarray(frame)
    if f.dtype != np.uint8:
        raise InputError(f"overlay: expected an 8-bit frame, got dtype {f.dtype}")
    if f.ndim == 2 or (f.ndim == 3 and f.shape[2] == 1):
        return cv2.cvtColor(f.reshape(f.shape[0], f.shape[1]), cv2.COLOR_GRAY2BGR)
    if f.ndim == 3 and f.shape[2] == 3:
        return f.copy()
    raise InputError(f"overlay: expected an (H,W) or (H,W,3) frame, got shape {f.shape}")


def _fixed(points: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(points) * (1 << SHIFT)).astype(np.int32)


def draw_pose(frame, pose, body: BodyShape, camera: Camera, markers=None, thickness: int = 1,
              samples: int = 16, colours=SEGMENT_COLOURS, marker_radius: int = 3) -> np.ndarray:
    """A BGR copy of ``frame`` with the pose's cone outlines (closed polylines) and optional markers.

    ``pose`` (40,); ``markers`` (15,3) world points (mm) drawn as filled dots; ``colours`` one BGR
    triple per segment (default: by body side, :data:`SIDE_COLOURS`).
    """
    img = _bgr(frame)
    cones = pose_cones(_as_pose(pose)[None], body)[0]
    for s, hull in enumerate(cone_outlines(cones, body.radii, camera, samples)):
        if hull is not None:
            cv2.polylines(img, [_fixed(hull)], True, colours[s], thickness, cv2.LINE_AA, SHIFT)
    if markers is not None:
        draw_markers(img, markers, camera, radius=marker_radius, out=img)
    return img


def draw_markers(frame, markers, camera: Camera, radius: int = 3, colour=MARKER_COLOUR, out=None) -> np.ndarray:
    """Dots at the projections of world points ``markers`` (M,3) in front of the camera."""
    img = _bgr(frame) if out is None else out
    pts = np.asarray(markers, dtype=np.float64).reshape(-1, 3)
    ok = np.all(np.isfinite(pts), axis=1)
    ok[ok] = camera.to_camera(pts[ok])[:, 2] >= MIN_DEPTH
    for uv in camera.project(pts[ok]):
        cv2.circle(img, tuple(int(c) for c in _fixed(uv)), radius << SHIFT, colour, -1, cv2.LINE_AA, SHIFT)
    return img


def _frames_from_video(path: Path, start: int, count: int):
    cap = cv2.VideoCapture(str(path))
    if not path.is_file() or not cap.isOpened():
        cap.release()
        raise InputError(f"{path}: cannot open the video (check the path and that it is a readable video)")
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    if start + count > n:
        cap.release()
        raise InputError(f"{path}: has {n} frames but the overlay needs frames {start}..{start + count - 1}; "
                         f"give fewer poses or a smaller start")

    def gen():
        try:
            for t in range(start + count):
                ok, frame = cap.read()
                if not ok:
                    raise InputError(f"{path}: frame {t}: cannot be read; re-encode the video")
                if t >= start:
                    yield frame
        finally:
            cap.release()
    return gen()


def write_overlay_video(path, frames, poses, body: BodyShape, camera: Camera, fps: float,
                        truth=None, start: int = 0, thickness: int = 1, samples: int = 16,
                        progress: Callable[[int, int], None] | None = None) -> Path:
    """Write an MJPG ``.avi`` (atomically) of ``poses`` (F,40) drawn over a camera's frames.

    ``frames``: the camera's video file (frames ``start … start+F−1`` are used) or an iterable of
    F frames (H,W[,3]) uint8. ``truth`` (F,15,3): optional ground-truth markers drawn as dots.
    """
    path = Path(path)
    if path.suffix.lower() != ".avi":
        raise InputError(f"{path}: overlay videos are MJPG .avi files; use a .avi file name")
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 2 or poses.shape[1] != N_DOF or poses.shape[0] < 1:
        raise InputError(f"overlay {path}: poses must be (F,{N_DOF}) with F >= 1, got {poses.shape}")
    F = poses.shape[0]
    if truth is not None:
        truth = np.asarray(truth, dtype=np.float64)
        if truth.shape[0] != F or truth.shape[1:] != (15, 3):
            raise InputError(f"overlay {path}: truth markers must be ({F},15,3), got {truth.shape}")
    if not fps > 0:
        raise InputError(f"overlay {path}: fps must be > 0, got {fps}")
    if isinstance(frames, (str, Path)):
        source: Iterable = _frames_from_video(Path(frames), int(start), F)
    else:
        source = frames
    with atomic_path(path) as tmp:
        writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"MJPG"), float(fps),
                                 (camera.width, camera.height))
        if not writer.isOpened():
            raise InputError(f"{path}: cannot open an MJPG video writer here; check the folder is writable")
        try:
            t = -1
            for t, frame in enumerate(source):
                if t >= F:
                    break
                f = np.asarray(frame)
                if f.shape[:2] != (camera.height, camera.width):
                    raise InputError(f"overlay {path}: frame {t} is {f.shape[1]}x{f.shape[0]} but camera "
                                     f"{camera.name} is {camera.width}x{camera.height}")
                img = draw_pose(f, poses[t], body, camera, None if truth is None else truth[t],
                                thickness=thickness, samples=samples)
                writer.write(img)
                if progress is not None:
                    progress(t + 1, F)
            if t + 1 < F:
                raise InputError(f"overlay {path}: {F} poses but only {t + 1} frames were given; give one "
                                 f"frame per pose")
        finally:
            writer.release()
    return path
