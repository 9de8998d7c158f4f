"""The take folder read back as one :class:`Take` (layout: :mod:`fasttrack.take`).

:func:`read_take` checks every piece the layout names and raises a one-line InputError naming
the first file that is missing or unreadable; ``truth.h5`` is optional (a user's own video) unless
``need_truth``. :func:`rig_document` is the ``rig.json`` a writer puts in the folder.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import h5py
import numpy as np

from ..body.model import BodyShape
from ..errors import InputError
from ..vision.camera import Camera
from .rig import read_rig_file
from .truth import TRUTH_FILE, Truth, read_truth

RIG_FILE = "rig.json"
VIDEO_DIR = "video"
BACKGROUND_DIR = "background"
CALIBRATION_DIR = "calibration"


def video_path(folder, camera: str) -> Path:
    """``<folder>/video/<camera>.avi``: the camera's take."""
    return Path(folder) / VIDEO_DIR / f"{camera}.avi"


def plate_path(folder, camera: str) -> Path:
    """``<folder>/background/<camera>.avi``: the camera's background plates (the empty scene)."""
    return Path(folder) / BACKGROUND_DIR / f"{camera}.avi"


def calibration_paths(folder, camera: str) -> tuple[Path, Path]:
    """(``calibration/<camera>.cal``, ``calibration/<camera>.json``): the camera in both formats."""
    base = Path(folder) / CALIBRATION_DIR
    return base / f"{camera}.cal", base / f"{camera}.json"


@dataclass(frozen=True)
class Take:
    """A take folder: cameras (rig order), video and plate paths, the ground truth if it has one."""
    path: Path
    name: str
    fps: float
    cameras: tuple[Camera, ...]
    videos: dict[str, Path]           # camera name → video/<cam>.avi (camera order)
    plates: dict[str, Path]           # camera name → background/<cam>.avi
    truth: Truth | None = None        # None: no truth.h5 (a user's own video)
    info: dict = field(default_factory=dict)     # rig.json's "take" block ({} when it has none)

    @property
    def has_truth(self) -> bool:
        """True iff the take has ground truth (errors can be computed)."""
        return self.truth is not None

    @property
    def n_frames(self) -> int:
        """Frames of the take: the truth's, else rig.json's ``take.frames``, else the first video's count."""
        if self.truth is not None:
            return self.truth.n_frames
        if "frames" in self.info:
            return int(self.info["frames"])
        cap = cv2.VideoCapture(str(self.videos[self.cameras[0].name]))
        try:
            return int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        finally:
            cap.release()

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.cameras)

    @property
    def markers(self) -> np.ndarray | None:
        return None if self.truth is None else self.truth.markers

    @property
    def poses(self) -> np.ndarray | None:
        return None if self.truth is None else self.truth.poses

    @property
    def body(self) -> BodyShape | None:
        return None if self.truth is None else self.truth.body

    @property
    def segments(self) -> tuple[tuple[str, int, int], ...]:
        """Activity segments ((label, start, stop), ...) in take frames; a plain take is one segment,
        a take without truth has none."""
        if self.truth is None:
            return ()
        if self.truth.segments:
            return tuple((str(l), int(a), int(b)) for l, a, b in self.truth.segments)
        return ((self.truth.label, 0, self.n_frames),)

    @property
    def synthetic(self) -> bool:
        """True for a joined (synthetic transition) sequence."""
        return self.truth is not None and bool(self.truth.synthetic)

    def _index(self, cam: str | int) -> int:
        if isinstance(cam, (int, np.integer)):
            return int(cam)
        if cam not in self.names:
            raise InputError(f"{self.path}: no camera {cam!r} in this take (cameras: {', '.join(self.names)})")
        return self.names.index(cam)

    def camera(self, cam: str | int) -> Camera:
        return self.cameras[self._index(cam)]

    def read_video(self, cam: str | int, grey: bool | None = None) -> np.ndarray:
        """All frames of camera ``cam``: (F, H, W) uint8 for grey cameras, else (F, H, W, 3) BGR."""
        c = self.camera(cam)
        return read_video(self.videos[c.name], c.grey if grey is None else grey)

    def read_plates(self, cam: str | int, grey: bool | None = None) -> np.ndarray:
        """The background plate frames of camera ``cam`` (as :meth:`read_video`)."""
        c = self.camera(cam)
        return read_video(self.plates[c.name], c.grey if grey is None else grey)

    def read_masks(self, cam: str | int) -> np.ndarray:
        """True actor masks (F, H, W) uint8, if the take was rendered with ``save_masks``."""
        name = self.camera(cam).name
        path = self.path / TRUTH_FILE
        if self.truth is None:
            raise InputError(f"{path}: missing; true masks need a studio take rendered with studio.save_masks: true")
        with h5py.File(path, "r") as h:
            if f"masks/{name}" not in h:
                raise InputError(f"{path}: no masks/{name}; render with studio.save_masks: true")
            return h[f"masks/{name}"][...]


def read_video(path, grey: bool = False) -> np.ndarray:
    """Every frame of a video file: (F, H, W) uint8 if ``grey`` else (F, H, W, 3) BGR."""
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise InputError(f"{path}: cannot open video (missing file or unsupported codec)")
    frames = []
    try:
        while True:
            ok, img = cap.read()
            if not ok:
                break
            frames.append(img[..., 0] if grey and img.ndim == 3 else img)
    finally:
        cap.release()
    if not frames:
        raise InputError(f"{path}: the video holds no frames; render the take again")
    return np.stack(frames)


def read_take(folder, need_truth: bool = False) -> Take:
    """The take folder ``folder`` (layout: :mod:`fasttrack.take`) as a :class:`Take`.

    Each missing piece is a one-line InputError naming its file: ``rig.json``, a camera's
    calibration, video or plates; ``truth.h5`` too when ``need_truth``. The name is the truth's,
    else the folder's.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: no such take folder; render one with fasttrack render or give data.take "
                         f"a folder holding {RIG_FILE}, {VIDEO_DIR}/, {BACKGROUND_DIR}/ and {CALIBRATION_DIR}/")
    rig_file = folder / RIG_FILE
    if not rig_file.is_file():
        raise InputError(f"{rig_file}: missing, so {folder} is not a take folder; render one with fasttrack render "
                         f"or lay out {RIG_FILE}, {VIDEO_DIR}/, {BACKGROUND_DIR}/, {CALIBRATION_DIR}/")
    rig = read_rig_file(rig_file)
    try:
        doc = json.loads(rig_file.read_text())
    except ValueError:
        doc = {}                        # a YAML-style rig.json read above; it has no take block
    videos = {c.name: video_path(folder, c.name) for c in rig.cameras}
    plates = {c.name: plate_path(folder, c.name) for c in rig.cameras}
    for what, paths in (("video", videos), ("background plates", plates)):
        for name, p in paths.items():
            if not p.is_file():
                raise InputError(f"{p}: missing {what} of camera {name}; every camera of {rig_file} needs "
                                 f"{VIDEO_DIR}/<camera>.avi and {BACKGROUND_DIR}/<camera>.avi")
    truth = None
    if need_truth or (folder / TRUTH_FILE).is_file():
        truth = read_truth(folder / TRUTH_FILE)
    info = doc.get("take") if isinstance(doc, dict) else None
    return Take(path=folder, name=truth.name if truth is not None else folder.name, fps=float(rig.fps),
                cameras=tuple(rig.cameras), videos=videos, plates=plates, truth=truth, info=info or {})


def rig_document(name: str, fps: float, cameras, info: dict | None = None) -> dict:
    """The ``rig.json`` of a take folder: rig name, fps, image size, each camera (size, grey flag,
    calibration paths relative to the folder) and the writer's ``take`` block."""
    doc = {"name": name, "fps": float(fps),
           "width": int(cameras[0].width), "height": int(cameras[0].height),
           "cameras": [{"name": c.name, "width": int(c.width), "height": int(c.height), "grey": bool(c.grey),
                        "calibration": f"{CALIBRATION_DIR}/{c.name}.cal", "json": f"{CALIBRATION_DIR}/{c.name}.json"}
                       for c in cameras]}
    if info is not None:
        doc["take"] = info
    return doc
