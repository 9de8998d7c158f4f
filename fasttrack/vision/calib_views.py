"""Reading calibration views: a camera's video, image or image folder, as frames with a label each.

The layout of a calibration folder (``intrinsics/<cam>``, ``floor/<cam>``) is read by
:mod:`fasttrack.vision.calibrate`; this module reads one camera's source.
"""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm")
VIDEO_SUFFIXES = (".avi", ".mp4", ".mov", ".mkv", ".mpg", ".mpeg", ".m4v")


def camera_sources(folder: Path) -> dict[str, Path]:
    """Camera name → its video file or image folder in ``folder`` (``<cam>.avi`` …, ``<cam>.png`` …, ``<cam>/``)."""
    out: dict[str, Path] = {}
    if not folder.is_dir():
        return out
    for p in sorted(folder.iterdir()):
        if p.name.startswith("."):
            continue
        if p.is_dir() or p.suffix.lower() in VIDEO_SUFFIXES + IMAGE_SUFFIXES:
            out.setdefault(p.stem if p.is_file() else p.name, p)
    return out


def read_views(source: Path, max_frames: int | None = None) -> tuple[list[np.ndarray], list[str]]:
    """The frames of a video, an image file or an image folder (sorted names), with a label per frame."""
    if source.is_dir():
        files = sorted(p for p in source.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and not p.name.startswith("."))
        if not files:
            raise InputError(f"{source}: no images ({', '.join(IMAGE_SUFFIXES)}); put the board photos of this "
                             f"camera here")
        imgs, labels = [], []
        for p in _spaced(files, max_frames):
            img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
            if img is None:
                raise InputError(f"{p}: cannot read the image (damaged or not an image)")
            imgs.append(_as_8bit(img, p))
            labels.append(str(p))
        return imgs, labels
    if source.suffix.lower() in IMAGE_SUFFIXES:
        img = cv2.imread(str(source), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise InputError(f"{source}: cannot read the image (damaged or not an image)")
        return [_as_8bit(img, source)], [str(source)]
    cap = cv2.VideoCapture(str(source))
    if not cap.isOpened():
        raise InputError(f"{source}: cannot open the video (damaged or an unsupported codec)")
    frames = []
    try:
        while True:
            ok, img = cap.read()
            if not ok:
                break
            frames.append(img)
    finally:
        cap.release()
    if not frames:
        raise InputError(f"{source}: the video holds no frames")
    idx = _spaced(list(range(len(frames))), max_frames)
    return [frames[i] for i in idx], [f"{source} frame {i}" for i in idx]


def _spaced(items: list, n: int | None) -> list:
    if n is None or len(items) <= n:
        return list(items)
    return [items[int(k)] for k in np.round(np.linspace(0, len(items) - 1, n)).astype(int)]


def _as_8bit(img: np.ndarray, path) -> np.ndarray:
    if img.dtype != np.uint8:
        raise InputError(f"{path}: {img.dtype} image; give 8-bit images")
    if img.ndim == 3 and img.shape[2] == 4:
        img = img[..., :3]
    return img


def is_grey(images) -> bool:
    """True when every image is single-channel or has three equal channels (a monochrome camera)."""
    for img in images:
        if img.ndim == 3 and not (np.array_equal(img[..., 0], img[..., 1]) and np.array_equal(img[..., 1], img[..., 2])):
            return False
    return True


def image_size(camera: str, images, labels) -> tuple[int, int]:
    """(width, height) shared by all ``images`` of ``camera`` (one-line InputError naming the odd file)."""
    w0, h0 = images[0].shape[1], images[0].shape[0]
    for img, lab in zip(images, labels):
        if (img.shape[1], img.shape[0]) != (w0, h0):
            raise InputError(f"{lab}: camera {camera}: image is {img.shape[1]}x{img.shape[0]}, but {labels[0]} is "
                             f"{w0}x{h0}; every view of a camera must have the same size")
    return w0, h0


def _files(labels) -> str:
    srcs = sorted({lab.split(" frame ")[0] for lab in labels})
    if len(srcs) == 1 and len(labels) > 1 and Path(srcs[0]).parent.exists():
        return srcs[0]
    shown = srcs[:3]
    return ", ".join(shown) + (f" and {len(srcs) - 3} more" if len(srcs) > 3 else "")
