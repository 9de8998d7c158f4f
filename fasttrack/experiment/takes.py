"""Reading the take a config tracks: the studio render under ``cfg.output/take`` or ``data.take``.

A take folder (layout: :mod:`fasttrack.studio.take`) holds ``rig.json``, ``video/<cam>.avi``,
``background/<cam>.avi``, ``calibration/`` and, for a studio render, ``truth.h5``. A folder
without ``truth.h5`` (a user's own video) reads as a :class:`TakeWithoutTruth`: it is tracked from
a file or ``search`` start with a body of ``tracker.body_height`` mm, and its errors are skipped.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..body.model import body_from_lengths
from ..errors import InputError
from ..studio.rig import read_rig_file
from ..studio.take import RIG_FILE, TRUTH_FILE, load_take_folder


def take_dir(cfg) -> Path:
    """The take folder: ``data.take`` (user video) or the studio render under ``cfg.output/take``."""
    if getattr(cfg.data, "take", None):
        return Path(cfg.data.take)
    return Path(cfg.output) / "take"


@dataclass
class TakeWithoutTruth:
    """A take folder with cameras, video and plates but no ``truth.h5`` (a user's own video).

    The fields the runner reads of a StudioTake; ``poses``, ``markers`` and ``body`` are None.
    """
    path: Path
    name: str
    fps: float
    cameras: tuple
    videos: dict
    plates: dict
    poses: None = None
    markers: None = None
    body: None = None
    segments: tuple = ()
    synthetic: bool = False

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.cameras)


def load_take(folder):
    """The take folder: a studio.take.StudioTake when it has ``truth.h5``, else a :class:`TakeWithoutTruth`."""
    folder = Path(folder)
    if (folder / TRUTH_FILE).is_file() or not (folder / RIG_FILE).is_file():
        return load_take_folder(folder)
    rig = read_rig_file(folder / RIG_FILE)
    videos = {c.name: folder / "video" / f"{c.name}.avi" for c in rig.cameras}
    plates = {c.name: folder / "background" / f"{c.name}.avi" for c in rig.cameras}
    for p in list(videos.values()) + list(plates.values()):
        if not p.is_file():
            raise InputError(f"{p}: missing video of the take; every camera of {folder / RIG_FILE} needs "
                             f"video/<camera>.avi and background/<camera>.avi")
    return TakeWithoutTruth(path=folder, name=folder.name, fps=float(rig.fps), cameras=tuple(rig.cameras),
                            videos=videos, plates=plates)


def has_truth(take) -> bool:
    """True iff the take has ground-truth markers (errors can be computed)."""
    return getattr(take, "markers", None) is not None


def take_body(cfg, take):
    """The tracked body: the take's own (studio takes), else one of ``tracker.body_height`` mm."""
    if getattr(take, "body", None) is not None:
        return take.body
    return body_from_lengths(float(cfg.tracker.body_height))


def rig_camera_names(cfg) -> tuple[str, ...]:
    """Camera names of the config's take, in rig order."""
    return tuple(c.name for c in load_take(take_dir(cfg)).cameras)
