"""A grid video of a tracked take: every camera's frames side by side with the estimated body drawn over.

Cells in camera order, ``⌈√n⌉`` to a row, each camera's frame with the estimate's cone outlines
(:func:`fasttrack.vision.overlay.draw_pose`: left side blue, right red, the trunk green) and,
where the truth is known, its 15 markers as yellow dots; a caption names the camera and the take
frame (cameras the job did not track say so). Cells are scaled so that the grid is at most
:data:`MAX_WIDTH` pixels wide. The videos are read once, frame by frame, all cameras together.
Written atomically as an mp4 (``mp4v``), or an MJPG ``.avi`` beside it where this OpenCV cannot
write mp4 (the path returned says which).
"""
from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from ..body.model import N_DOF, BodyShape
from ..errors import InputError, RunError
from ..io import atomic_path
from ..vision.overlay import draw_pose

#: the grid's width at most (pixels)
MAX_WIDTH = 1280
CAPTION = (230, 230, 230)


def grid_shape(n: int) -> tuple[int, int]:
    """(rows, columns) of a grid of ``n`` cells, ``⌈√n⌉`` columns."""
    cols = max(1, math.ceil(math.sqrt(n)))
    return math.ceil(n / cols), cols


def _open(path: Path, last: int):
    cap = cv2.VideoCapture(str(path))
    if not Path(path).is_file() or not cap.isOpened():
        cap.release()
        raise InputError(f"{path}: cannot open the video (check the take folder's video/ files)")
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    if n and last >= n:
        cap.release()
        raise InputError(f"{path}: has {n} frames but the tracked motion reaches frame {last}; give the take's "
                         f"own videos")
    return cap


def write_grid_video(path, cameras, videos: dict, poses, body: BodyShape, fps: float, frames, truth=None,
                     tracked=None, title: str = "") -> Path:
    """Write the grid video (module docstring) of ``poses`` (T, 40) at take ``frames`` (T,); returns its path.

    ``cameras``: the take's cameras (order of the cells); ``videos``: camera name → video file;
    ``truth`` (T, 15, 3) or None; ``tracked``: the names the job tracked (default all).
    """
    poses = np.asarray(poses, dtype=np.float64)
    frames = np.asarray(frames, dtype=np.int64)
    if poses.ndim != 2 or poses.shape[1] != N_DOF or len(poses) < 1 or len(frames) != len(poses):
        raise InputError(f"grid video {path}: poses must be (T,{N_DOF}) with one take frame each, got "
                         f"{poses.shape} and {frames.shape}")
    if np.any(np.diff(frames) <= 0) or frames[0] < 0:
        raise InputError(f"grid video {path}: the take frames must increase, got {frames.tolist()}")
    if truth is not None:
        truth = np.asarray(truth, dtype=np.float64).reshape(len(poses), -1, 3)
    if not fps > 0:
        raise InputError(f"grid video {path}: fps must be > 0, got {fps}")
    cameras = tuple(cameras)
    tracked = set(tracked) if tracked else {c.name for c in cameras}
    rows, cols = grid_shape(len(cameras))
    W = max(c.width for c in cameras)
    H = max(c.height for c in cameras)
    scale = min(1.0, MAX_WIDTH / float(cols * W))
    cw, ch = int(round(W * scale)) // 2 * 2, int(round(H * scale)) // 2 * 2
    size = (cols * cw, rows * ch)
    index = {int(f): k for k, f in enumerate(frames)}
    path = Path(path)
    for suffix, fourcc in ((path.suffix or ".mp4", "mp4v"), (".avi", "MJPG")):
        target = path.with_suffix(suffix)
        caps = [_open(Path(videos[c.name]), int(frames[-1])) for c in cameras]
        try:
            with atomic_path(target) as tmp:
                w = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*fourcc), float(fps), size, True)
                if not w.isOpened():
                    raise _NoCodec
                try:
                    for t in range(int(frames[-1]) + 1):
                        imgs = []
                        for cap, c in zip(caps, cameras):
                            ok, img = cap.read()
                            if not ok:
                                raise InputError(f"{videos[c.name]}: frame {t} cannot be read; re-encode the video")
                            imgs.append(img)
                        if t in index:
                            w.write(_compose(imgs, cameras, poses[index[t]], body,
                                             None if truth is None else truth[index[t]], tracked,
                                             (rows, cols), (cw, ch), f"{title}  frame {t}"))
                finally:
                    w.release()
        except _NoCodec:
            continue
        finally:
            for cap in caps:
                cap.release()
        return target
    raise RunError(f"{path}: this OpenCV writes neither mp4 (mp4v) nor MJPG .avi video; install opencv with FFmpeg")


def _compose(imgs, cameras, pose, body, markers, tracked, shape, cell, caption) -> np.ndarray:
    rows, cols = shape
    cw, ch = cell
    out = np.zeros((rows * ch, cols * cw, 3), dtype=np.uint8)
    for k, (img, cam) in enumerate(zip(imgs, cameras)):
        drawn = draw_pose(img, pose, body, cam, markers)
        small = cv2.resize(drawn, (cw, ch), interpolation=cv2.INTER_AREA)
        label = cam.name + ("" if cam.name in tracked else " (not tracked)")
        _text(small, label, (6, 16))
        r, c = divmod(k, cols)
        out[r * ch:(r + 1) * ch, c * cw:(c + 1) * cw] = small
    _text(out, caption.strip(), (6, out.shape[0] - 8))
    return out


def _text(img, text: str, at) -> None:
    """Light text with a dark outline (readable on the floor and on the walls)."""
    cv2.putText(img, text, at, cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, text, at, cv2.FONT_HERSHEY_SIMPLEX, 0.45, CAPTION, 1, cv2.LINE_AA)


class _NoCodec(Exception):
    """The video writer could not open with this codec (the temporary is removed)."""
