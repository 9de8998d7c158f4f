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
      conditions: humaneva    # capture conditions of a real lab (below); "clean" (default): none
      degrade: {calib_rotation_deg: 0.5, occluder: pillar}    # single degradations, over the preset

Capture conditions
------------------
``conditions`` names a preset of degradations and ``degrade`` sets single ones over it (a null
field takes the preset's value; ``clean`` has every degradation off, and a take rendered with it is
bit-identical to one rendered before conditions existed). Each is applied by producing the degraded
video (:mod:`fasttrack.studio.conditions`); the calibration error and the body-shape mismatch
change what the tracker is *given* (the take's calibration files and truth.h5 body), while the
render keeps the true cameras and actor.

======================  =====  ===============================================================
degrade field           unit   meaning
======================  =====  ===============================================================
calib_rotation_deg      deg    each camera's given R is off by this angle about a seeded random axis
calib_centre_mm         mm     each camera's given optical centre is off by this distance (seeded direction)
calib_focal_pct         %      each camera's given focal lengths are off by ± this (seeded sign)
time_offset_frames      frame  camera k ≥ 1 records the actor at t + δ_k, δ_k uniform in ±this (seeded)
noise_sigma             grey   Gaussian sensor noise σ (replaces studio.noise_sigma)
flicker_pct             %      per-frame gain of each camera: 1 + N(0, (this / 100)²)
lighting_pct            %      the take is this much brighter (negative: darker) than the plates
shutter                 frame  open shutter interval (0..1 of the frame period), centred on the frame
shutter_samples         —      sub-frames averaged over the open shutter (motion blur)
video_codec             —      none, MJPG or mp4v: every frame and plate encoded and decoded (OpenCV);
                               the take then stores the decoded video losslessly (FFV1)
video_quality           —      MJPG (JPEG) quality 1..100; mp4v: OpenCV's fixed bitrate (null only)
grey                    —      every camera records grey (luma)
distractor              path   another mocap take rendered as a second person, never tracked
distractor_start        frame  its first frame (at studio.fps)
distractor_offset_mm    mm     (x, y) where the centre of its ground path goes
occluder                —      none, pillar (floor to ceiling) or box, in front of each camera
occluder_width_mm       mm     its width (a square footprint)
occluder_height_mm      mm     the box's height (a pillar reaches the ceiling)
occluder_distance_mm    mm     its distance from the capture-volume centre, on the line to the camera
occluder_cameras        —      cameras that get one (empty: all)
prop                    —      none, ball or barrel: a solid moving across the floor during the take, in the
                               video only (not the plates: background subtraction sees it as foreground;
                               never in the truth); it may pass between a camera and the actor
prop_size_mm            mm     its diameter (default 500)
prop_height_mm          mm     the barrel's height, at least its diameter (an upright cylinder with round
                               ends; default 900)
prop_start_mm           mm     (x, y) of its centre on the floor at the take's first frame (default (1800, 1200))
prop_speed_mps          m/s    its constant ground speed (default 1.5)
prop_heading_deg        deg    its direction of travel, from world +x towards +y (default 180)
clothing_margin_mm      mm     every actor solid is this much wider than the skeleton's (loose clothes)
body_scale_pct          %      the tracker's body (truth.h5) is scaled by 1 + this / 100 against the actor
======================  =====  ===============================================================

A lower resolution or frame rate is ``studio.image_size`` (the intrinsics scale with it) and
``studio.fps`` (the take is resampled to it; ``data.fps`` should match for the prior).

The ``humaneva`` preset, value by value (an approximation of HumanEva-I's grey cameras, our
choice of magnitudes, see docs/RESULTS.md §7): grey cameras, 640×480 (the rig's own) at
studio.fps (60 Hz in every shipped config); noise σ 4 grey levels; flicker 1 % per frame;
the take 4 % darker than the plates; shutter 0.5 frame (8.3 ms at 60 Hz, 3 sub-frames); MJPG at
JPEG quality 75; calibration error 0.1° rotation, 5 mm centre, 0.3 % focal length per camera.
Its background subtraction is imperfect through those (noise, flicker, lighting change,
compression, the floor shadow); no distractor, occluder or shape mismatch.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar, Literal, Optional

from ..schema import bounded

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
class DegradeSettings:
    """Single capture degradations (units: module docstring); null: the value of ``studio.conditions``."""
    calib_rotation_deg: Optional[float] = bounded(None, ge=0.0, le=20.0)
    calib_centre_mm: Optional[float] = bounded(None, ge=0.0, le=1000.0)
    calib_focal_pct: Optional[float] = bounded(None, ge=0.0, le=50.0)
    time_offset_frames: Optional[float] = bounded(None, ge=0.0, le=60.0)
    noise_sigma: Optional[float] = bounded(None, ge=0.0, le=100.0)
    flicker_pct: Optional[float] = bounded(None, ge=0.0, le=50.0)
    lighting_pct: Optional[float] = bounded(None, ge=-90.0, le=200.0)
    shutter: Optional[float] = bounded(None, ge=0.0, le=1.0)
    shutter_samples: Optional[int] = bounded(None, ge=1, le=64)
    video_codec: Optional[Literal["none", "MJPG", "mp4v"]] = None
    video_quality: Optional[int] = bounded(None, ge=1, le=100)
    grey: Optional[bool] = None
    distractor: Optional[Path] = None
    distractor_start: Optional[int] = bounded(None, ge=0)
    distractor_offset_mm: Optional[tuple[float, float]] = None
    occluder: Optional[Literal["none", "pillar", "box"]] = None
    occluder_width_mm: Optional[float] = bounded(None, gt=0.0, le=5000.0)
    occluder_height_mm: Optional[float] = bounded(None, gt=0.0, le=3000.0)
    occluder_distance_mm: Optional[float] = bounded(None, ge=0.0, le=20000.0)
    occluder_cameras: Optional[tuple[str, ...]] = None
    prop: Optional[Literal["none", "ball", "barrel"]] = None
    prop_size_mm: Optional[float] = bounded(None, gt=0.0, le=3000.0)
    prop_height_mm: Optional[float] = bounded(None, gt=0.0, le=3000.0)
    prop_start_mm: Optional[tuple[float, float]] = None
    prop_speed_mps: Optional[float] = bounded(None, ge=0.0, le=20.0)
    prop_heading_deg: Optional[float] = bounded(None, ge=-360.0, le=360.0)
    clothing_margin_mm: Optional[float] = bounded(None, ge=0.0, le=300.0)
    body_scale_pct: Optional[float] = bounded(None, ge=-50.0, le=100.0)

    #: fields added after degraded takes were first stamped: left out of the stamp while null
    STAMP_OMIT_AT_DEFAULT: ClassVar[tuple[str, ...]] = ("prop", "prop_size_mm", "prop_height_mm", "prop_start_mm",
                                                        "prop_speed_mps", "prop_heading_deg")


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
    conditions: str = "clean"             # capture-conditions preset: "clean" or "humaneva" (module docstring)
    degrade: DegradeSettings = DegradeSettings()   # single degradations over the preset (a frozen default: stamps omit it)

    STAMP_OMIT_AT_DEFAULT: ClassVar[tuple[str, ...]] = ("conditions", "degrade")
