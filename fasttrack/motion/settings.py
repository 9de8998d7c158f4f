"""Settings of the ``data:`` section (owned by fasttrack.motion).

Frame numbers (``start``, ``stop``, segment bounds) count frames of the take *after* the
leading T-pose is dropped and the take is resampled to ``data.fps``; ``stop`` is exclusive.

Example::

    data:
      fps: 30
      train:
        - {file: data/mocap/cmu/amc/35/30fps/35_01.amc, skeleton: data/mocap/cmu/amc/35/35.asf, label: walk}
      test:
        - {file: data/mocap/cmu/amc/35/30fps/35_29.amc, skeleton: data/mocap/cmu/amc/35/35.asf, label: walk}
      blend: 8
      join:                       # synthetic transition sequences (no shipped take holds one)
        - name: walk_to_jog
          parts:
            - {file: .../35_29.amc, skeleton: .../35.asf, label: walk}
            - {file: .../35_18.amc, skeleton: .../35.asf, label: jog}
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from ..config import bounded


@dataclass(frozen=True)
class SegmentSpec:
    """An activity label for take frames ``start:stop`` (``stop`` None = to the end of the take)."""
    label: str
    start: int = bounded(0, ge=0)
    stop: Optional[int] = None

    def __post_init__(self):
        if self.stop is not None and self.stop <= self.start:
            raise ValueError(f"segment {self.label!r}: stop ({self.stop}) must be greater than start ({self.start})")


@dataclass(frozen=True)
class SequenceSpec:
    """One mocap take: a file, its activity label and an optional frame range (after resampling).

    ``segments`` relabel parts of the take (take frame numbers, like start/stop); frames that no
    segment covers keep ``label``.
    """
    file: Path
    label: str = "walk"
    start: int = bounded(0, ge=0)
    stop: Optional[int] = None
    skeleton: Optional[Path] = None   # ASF for AMC files; BVH carries its own
    name: Optional[str] = None        # defaults to the file's stem
    segments: tuple[SegmentSpec, ...] = ()

    def __post_init__(self):
        if self.stop is not None and self.stop <= self.start:
            raise ValueError(f"{self.file}: stop ({self.stop}) must be greater than start ({self.start})")


@dataclass(frozen=True)
class JoinSpec:
    """A synthetic test sequence: ``parts`` played one after the other, each moved to continue the last.

    The joint angles are blended linearly over ``blend`` frames at each join (``data.blend`` when null).
    """
    name: str
    parts: tuple[SequenceSpec, ...] = ()
    blend: Optional[int] = bounded(None, ge=0)

    def __post_init__(self):
        if len(self.parts) < 2:
            raise ValueError(f"join {self.name!r}: needs at least 2 parts, got {len(self.parts)}")


@dataclass(frozen=True)
class DataSettings:
    fps: float = bounded(60.0, gt=0)
    train: tuple[SequenceSpec, ...] = ()
    test: tuple[SequenceSpec, ...] = ()
    join: tuple[JoinSpec, ...] = ()
    blend: int = bounded(8, ge=0, doc="frames of linear joint-angle blending at each join")
    cache: Optional[Path] = None      # folder for retargeted takes (reused across runs); null = memory only
    take: Optional[Path] = None       # a recorded take folder (rig.json, video/, ...) to track instead of a render
