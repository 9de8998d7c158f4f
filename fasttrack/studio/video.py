"""The studio's video files and its contact sheet: the lossless writer of a take's videos and plates,
the lossy round trip of the conditions' codec before it (``studio.degrade.video_codec``), and the
tiled, labelled views of one frame (``contact_sheet.png`` of :func:`fasttrack.studio.take.write_take`).
"""
from __future__ import annotations

import contextlib
from pathlib import Path

import cv2
import numpy as np

from ..errors import RunError
from ..io import atomic_path
from ..vision.camera import Camera
from .conditions import jpeg_round_trip, mp4v_round_trip, psnr


SHEET_SCALE = 0.5          # contact-sheet tiles are the images at this scale
SHEET_COLUMNS = 4
#: the lossless codec a take is stored in after the conditions' lossy codec
STORE_CODEC = "FFV1"


class _VideoOut:
    """An atomic video writer: frames go to a temporary .avi renamed on success."""

    def __init__(self, stack: contextlib.ExitStack, path: Path, camera: Camera, fps: float, codec: str):
        tmp = stack.enter_context(atomic_path(path))
        self.writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*codec), float(fps),
                                      (camera.width, camera.height), not camera.grey)
        if not self.writer.isOpened():
            raise RunError(f"{path}: OpenCV cannot write {codec} video here; choose another studio.codec")
        stack.callback(self.writer.release)
        self.count = 0

    def write(self, img: np.ndarray) -> None:
        self.writer.write(img)
        self.count += 1

    def finish(self) -> None:
        """Nothing to flush (the stack releases the writer)."""


class _LossyOut:
    """A video through the conditions' codec (MJPG at a JPEG quality, or mp4v), stored losslessly (FFV1).

    MJPG frames go through the JPEG codec one by one; mp4v frames are kept and sent through the
    mp4v writer and reader in :meth:`finish`. ``psnr`` is that of frame ``probe`` after the codec.
    """

    def __init__(self, stack, path: Path, camera: Camera, fps: float, cond, probe: int = 0):
        self.out = _VideoOut(stack, path, camera, fps, STORE_CODEC)
        self.cond, self.fps, self.probe = cond, fps, probe
        self.held: list[np.ndarray] = []
        self.psnr = float("nan")
        self.decoded = None            # frame ``probe`` after the codec
        self.count = 0

    def write(self, img: np.ndarray) -> None:
        if self.cond.video_codec == "MJPG":
            dec = jpeg_round_trip(img, self.cond.jpeg_quality)
            if self.count == self.probe:
                self.psnr, self.decoded = psnr(img, dec), dec
            self.out.write(dec)
        else:
            self.held.append(img)
        self.count += 1

    def finish(self) -> None:
        if self.held:
            dec = mp4v_round_trip(self.held, self.fps)
            k = min(self.probe, len(dec) - 1)
            self.psnr, self.decoded = psnr(self.held[k], dec[k]), dec[k]
            for im in dec:
                self.out.write(im)
            self.held = []


def _video_out(stack, path: Path, camera: Camera, fps: float, codec: str, cond, probe: int = 0):
    """The writer of one video: the plain one, or :class:`_LossyOut` when the conditions name a codec."""
    if cond is None or cond.video_codec == "none":
        return _VideoOut(stack, path, camera, fps, codec)
    return _LossyOut(stack, path, camera, fps, cond, probe)


def _label(img: np.ndarray, text: str, org, scale=0.5) -> None:
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)


def contact_sheet(images, names, frame: int, info: tuple[str, ...] = (), scale: float = SHEET_SCALE,
                  columns: int = SHEET_COLUMNS) -> np.ndarray:
    """All views of one frame tiled ``columns`` wide at ``scale``, each labelled; a last tile lists ``info``."""
    tiles = []
    for img, name in zip(images, names):
        im = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR) if img.ndim == 2 else img
        im = cv2.resize(im, (int(round(im.shape[1] * scale)), int(round(im.shape[0] * scale))),
                        interpolation=cv2.INTER_AREA)
        _label(im, f"{name}  frame {frame}", (6, 18))
        tiles.append(im)
    th = max(t.shape[0] for t in tiles)
    tw = max(t.shape[1] for t in tiles)
    if info:
        card = np.full((th, tw, 3), 40, dtype=np.uint8)
        step = min(20, (th - 12) // len(info))            # more lines than fit at 20 px: closer lines
        for k, line in enumerate(info):
            _label(card, line, (8, (22 if step == 20 else 16) + step * k), 0.45 if step >= 16 else 0.38)
        tiles.append(card)
    cols = min(columns, len(tiles))
    rows = -(-len(tiles) // cols)
    sheet = np.zeros((rows * th, cols * tw, 3), dtype=np.uint8)
    for k, t in enumerate(tiles):
        r, c = divmod(k, cols)
        sheet[r * th:r * th + t.shape[0], c * tw:c * tw + t.shape[1]] = t
    return sheet


def write_image(path, img: np.ndarray) -> None:
    """Write a PNG atomically."""
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), img, [cv2.IMWRITE_PNG_COMPRESSION, 9]):
            raise RunError(f"{path}: cannot write the image")
