"""Reading the take a config tracks: the studio render under ``cfg.output/take`` or ``data.take``.

A take folder (layout and reader: :mod:`fasttrack.take`) holds ``rig.json``, ``video/<cam>.avi``,
``background/<cam>.avi``, ``calibration/`` and, for a studio render, ``truth.h5``. A folder
without ``truth.h5`` (a user's own video) is tracked from a file or ``search`` start with the body of
``tracker.body`` (a height, lengths, or estimated from the video: fasttrack.experiment.body), and
its errors are skipped.
"""
from __future__ import annotations

from pathlib import Path

from ..take import Take, read_take


def take_dir(cfg) -> Path:
    """The take folder: ``data.take`` (user video) or the studio render under ``cfg.output/take``."""
    if getattr(cfg.data, "take", None):
        return Path(cfg.data.take)
    return Path(cfg.output) / "take"


def load_take(folder) -> Take:
    """The take folder as a :class:`fasttrack.take.Take` (``truth`` None for a user's own video)."""
    return read_take(folder)


def has_truth(take) -> bool:
    """True iff the take has ground-truth markers (errors can be computed)."""
    return take.has_truth


def take_body(cfg, take):
    """The tracked body (fasttrack.experiment.body.reported_body): the one ``tracker.body`` gives, else
    the take's own (studio takes), else the estimate kept by the jobs or one of ``tracker.body_height`` mm."""
    # cycle: experiment.body imports artefacts -> takes
    from .body import reported_body
    return reported_body(cfg, take)


def rig_camera_names(cfg) -> tuple[str, ...]:
    """Camera names of the config's take, in rig order."""
    return tuple(c.name for c in load_take(take_dir(cfg)).cameras)
