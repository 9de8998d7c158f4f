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
        - name: stand_walk_jog    # phase-matched (motion-graph) blends, ~1 s each; a held standing part
          method: phase
          blend_seconds: 1.0
          parts:
            - {file: .../35_29.amc, skeleton: .../35.asf, label: stand, hold: 2.0, start: 0, stop: 40}
            - {file: .../35_29.amc, skeleton: .../35.asf, label: walk}
            - {file: .../35_18.amc, skeleton: .../35.asf, label: jog}

Per-frame labels from a file (``labels:``): one integer code per ``1/label_rate`` seconds of the
*source file* (label i covers source time ``[i, i+1)/label_rate``; at the CMU 120 fps and
``label_rate: 10`` the AMC frames 12i..12i+11), named by ``label_names`` (default: the mocap6 code
table of :mod:`fasttrack.motion.labels`). A take frame f (after the T-pose drop of n₀ source
frames and resampling to ``data.fps``) gets label ``⌊(n₀/fps_src + f/fps)·label_rate⌋``.

Settings added after stamps were first written are left out of the stamps while they hold their
defaults (``STAMP_OMIT_AT_DEFAULT``), so every earlier config keeps its stamps.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Literal, Optional, Union

from ..schema import bounded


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
    segment covers keep ``label``. ``labels`` gives per-frame labels from a file (module docstring;
    ``segments`` are painted over them). ``hold`` (seconds) turns the take into a synthetic standing
    clip: its double-support frame within start:stop held, with a seeded postural sway of ``sway``
    mm (:func:`fasttrack.motion.join.standing_clip`).
    """
    STAMP_OMIT_AT_DEFAULT: ClassVar[tuple[str, ...]] = ("labels", "label_names", "label_rate", "hold", "sway",
                                                        "seed", "skeleton_map", "up", "forward", "units",
                                                        "rest_pose", "invalid")
    file: Path
    label: str = "walk"
    start: int = bounded(0, ge=0)
    stop: Optional[int] = None
    skeleton: Optional[Path] = None   # ASF for AMC files; BVH carries its own
    name: Optional[str] = None        # defaults to the file's stem
    segments: tuple[SegmentSpec, ...] = ()
    labels: Optional[Path] = None     # per-frame label codes (module docstring)
    label_names: Optional[dict[int, str]] = None   # code -> label; null = the mocap6 table
    label_rate: float = bounded(10.0, gt=0, doc="labels per second of source time in the labels file")
    hold: Optional[float] = bounded(None, gt=0, doc="seconds of a held standing pose made from this take")
    sway: float = bounded(5.0, ge=0, doc="postural sway amplitude (mm) of a held standing pose")
    seed: int = 0                     # seed of the postural sway
    # reading the take (fasttrack.motion.intake; README "Your own mocap"): null = detected / inferred
    skeleton_map: Optional[Path] = None    # a skeleton map YAML (or a shipped name: cmu, game22)
    up: Optional[str] = None               # the file's up axis, e.g. "+y"
    forward: Optional[str] = None          # the file's forward axis, e.g. "+z"
    units: Optional[Union[str, float]] = None   # mm, cm, m, inch, cmu or mm per unit
    rest_pose: Optional[str] = None        # auto | skeleton | "frame N"
    invalid: Literal["keep", "clamp", "widen", "drop"] = "keep"   # what to do with invalid frames

    def __post_init__(self):
        if self.stop is not None and self.stop <= self.start:
            raise ValueError(f"{self.file}: stop ({self.stop}) must be greater than start ({self.start})")
        if self.hold is not None and self.labels is not None:
            raise ValueError(f"{self.file}: a held standing clip (hold) takes no labels file; give label: stand")


@dataclass(frozen=True)
class JoinSpec:
    """A synthetic test sequence: ``parts`` played one after the other, each moved to continue the last.

    ``method: splice`` (the default): the joint angles are blended linearly over ``blend`` frames at
    each join (``data.blend`` when null). ``method: phase``: a phase-matched, time-warped blend of
    at least ``blend_seconds`` and one gait cycle with a smooth root-speed ramp
    (:func:`fasttrack.motion.join.phase_join_clips`); ``blend`` is not used.
    """
    STAMP_OMIT_AT_DEFAULT: ClassVar[tuple[str, ...]] = ("method", "blend_seconds")
    name: str
    parts: tuple[SequenceSpec, ...] = ()
    blend: Optional[int] = bounded(None, ge=0)
    method: Literal["splice", "phase"] = "splice"
    blend_seconds: float = bounded(1.0, gt=0, doc="least blend length (s) of a phase-matched join")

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
