"""Settings of the ``studio:`` section (owned by fasttrack.studio).

The studio turns a mocap take into what a calibrated multi-camera rig records
(DESIGN §8). Colours are RGB albedos in [0, 1] (the video stores shaded albedo
× 255, no gamma); angles in degrees; noise in grey levels of the 8-bit output;
blur in pixels.

Example::

    studio:
      rig: humaneva            # "humaneva" (4 grey + 3 colour) or "quad" (the 4 grey); or rig_file: my_rig.yaml
      seed: 3
      frames: 120              # render at most this many frames of the take (null: all)
      cameras: [BW1, BW2, C1]  # a subset of the rig (empty: all)
      noise_sigma: 2.0
      clothing: {shirt: [0.6, 0.15, 0.1]}
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, Optional

from ..config import bounded

RGB = tuple[float, float, float]


@dataclass(frozen=True)
class ClothingSettings:
    """Albedo (linear RGB, 0..1) of each clothing part of the actor."""
    shirt: RGB = bounded((0.18, 0.30, 0.58), ge=0.0, le=1.0)
    trousers: RGB = bounded((0.20, 0.19, 0.18), ge=0.0, le=1.0)
    skin: RGB = bounded((0.86, 0.66, 0.53), ge=0.0, le=1.0)
    shoes: RGB = bounded((0.07, 0.07, 0.08), ge=0.0, le=1.0)
    hair: RGB = bounded((0.16, 0.10, 0.07), ge=0.0, le=1.0)
    sleeves: Literal["short", "long"] = "short"


@dataclass(frozen=True)
class StudioSettings:
    rig: str = "humaneva"                 # preset: "humaneva" or "quad" (a rig file path here: relative to cwd)
    seed: int = 0
    rig_file: Optional[Path] = None       # a rig YAML/JSON file (relative to the config); overrides rig                         # scene clutter, sensor noise: everything random derives from it
    fps: float = bounded(60.0, gt=0)      # camera rate; the take is resampled to it
    frames: Optional[int] = bounded(None, ge=1)          # at most this many frames (null: the whole range)
    cameras: tuple[str, ...] = ()         # subset of the rig's cameras, in this order (empty: all)
    image_size: Optional[tuple[int, int]] = None         # (width, height); null: the rig's own (intrinsics scale)
    noise_sigma: float = bounded(2.0, ge=0.0)            # Gaussian sensor noise, grey levels
    blur_sigma: float = bounded(0.6, ge=0.0)             # Gaussian optical blur, pixels (0: none)
    clothing: ClothingSettings = field(default_factory=ClothingSettings)
    background: Literal["cluttered", "plain"] = "cluttered"
    shadow: bool = True                   # the actor's shadow on the floor
    shadow_darkness: float = bounded(0.35, ge=0.0, le=1.0)   # fraction of floor brightness a shadow removes
    light_azimuth: float = 35.0           # direction towards the light, degrees from world +x towards +y
    light_elevation: float = bounded(60.0, gt=0.0, le=90.0)  # degrees above the floor
    ambient: float = bounded(0.5, ge=0.0)                # shading = albedo (ambient + diffuse max(0, n.l))
    diffuse: float = bounded(0.55, ge=0.0)
    background_frames: int = bounded(10, ge=1)           # frames per background plate video
    codec: Literal["MJPG", "FFV1", "XVID"] = "MJPG"     # .avi video codec (FFmpeg's default quality; FFV1: lossless)
    center: bool = True                   # move the take's mean ground position to the volume centre
    save_masks: bool = False              # also store the true actor masks in truth.h5 (for evaluation only)
