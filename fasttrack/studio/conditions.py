"""Capture conditions: the degradations of a real lab, each applied by producing the degraded video.

A :class:`Conditions` holds every degradation at a concrete level in a physical unit (the table
of :mod:`fasttrack.studio.settings`); :func:`resolve` makes it from ``studio.conditions`` (a
preset of :data:`PRESETS`) and the non-null fields of ``studio.degrade``. Every level 0 leaves the
studio's output bit-identical to a render without conditions (``tests/test_conditions.py``).

Notation: camera k of the rig, frame f of the take (studio.fps), t a time in frames; every draw
comes from a stream of ``studio.seed`` keyed by the camera's name (``streams.camera_key``), so it
does not depend on the rig subset or on the frames rendered.

* calibration error (what the tracker is given; the render keeps the true cameras):
  R'_k = exp([θ a_k]) R_k with a_k a uniform unit axis in the camera frame, θ = calib_rotation_deg;
  C'_k = C_k + calib_centre_mm · b_k (b_k uniform unit); f'_k = f_k (1 ± calib_focal_pct / 100);
* time offset: camera k ≥ 1 records the actor at t = f + δ_k, δ_k ~ U(−x, x), x = time_offset_frames;
* motion blur: the image is the mean of ``shutter_samples`` renders at t + shutter · ((j + ½)/n − ½);
  the actor's solids are interpolated linearly between frames (:func:`fasttrack.studio.solids.at_time`);
* gain: image × (1 + lighting_pct/100) (take only, not the plates) × (1 + flicker_pct/100 · z),
  z ~ N(0, 1) per camera and frame (plates too), before the sensor's blur, noise and rounding;
* lossy video: each frame through OpenCV's JPEG codec at ``video_quality`` (MJPG is one JPEG per
  frame) or through OpenCV's mp4v writer and reader (its own fixed bitrate); the decoded frames are
  stored losslessly, so the tracker reads exactly the codec's output (PSNR recorded in rig.json);
* distractor: a second actor from another mocap take, in the image and the plates' absence, never in
  the truth; occluders: boxes added to the scene (and the plates), the share of the actor they hide
  measured on the rendered masks; loose clothing: every solid of the actor inflated by a margin;
  body-shape mismatch: the truth.h5 body (the tracker's) scaled by 1 + body_scale_pct / 100;
* moving prop: a solid on the floor whose ground centre at time t = f / fps (s) is
  p(t) = prop_start_mm + 1000 · prop_speed_mps · t · (cos h, sin h), h = prop_heading_deg — a ball of
  diameter ``prop_size_mm`` or a barrel (an upright cylinder with round ends, that diameter,
  ``prop_height_mm`` tall). Like the distractor it is rendered with the actor (after it: the z-buffer
  puts it in front of or behind the actor, it casts a shadow, the time offsets and the open shutter
  act on it) and is in neither the plates nor the truth's masks; no randomness.
"""
from __future__ import annotations

import tempfile
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Optional

import cv2
import numpy as np

from ..errors import InputError, RunError
from ..vision.camera import Camera, perturbed
from .scene import PLAIN, PLANKS, Scene
from .solids import Solids, capsules, ellipsoids
from .streams import camera_key, stream

#: random streams of the conditions (beside the studio's STREAM_SCENE, STREAM_FRAME, STREAM_PLATE)
STREAM_CALIB, STREAM_SYNC, STREAM_GAIN, STREAM_PLATE_GAIN = 11, 12, 13, 14
#: the room's height (mm), which a pillar reaches (scene.make_scene's default room)
ROOM_HEIGHT_MM = 3200.0
#: JPEG quality of MJPG when ``video_quality`` is null
DEFAULT_JPEG_QUALITY = 90
#: closest approach (mm) of an occluder's footprint to the actor's bounding boxes, or of the two actors' pelvises
CLEARANCE_MM = 100.0
PILLAR_ALBEDO = (0.62, 0.60, 0.56)
BOX_ALBEDO = (0.46, 0.34, 0.22)
#: albedo of the moving props (unlike the actor's clothes and the room)
PROP_ALBEDO = {"ball": (0.80, 0.62, 0.16), "barrel": (0.20, 0.42, 0.30)}


@dataclass(frozen=True)
class Conditions:
    """Every degradation at a concrete level (units: :mod:`fasttrack.studio.settings`); defaults: off."""
    name: str = "clean"
    calib_rotation_deg: float = 0.0
    calib_centre_mm: float = 0.0
    calib_focal_pct: float = 0.0
    time_offset_frames: float = 0.0
    noise_sigma: Optional[float] = None        # None: studio.noise_sigma
    flicker_pct: float = 0.0
    lighting_pct: float = 0.0
    shutter: float = 0.0
    shutter_samples: int = 5
    video_codec: str = "none"
    video_quality: Optional[int] = None
    grey: bool = False
    distractor: Optional[Path] = None
    distractor_start: int = 0
    distractor_offset_mm: tuple[float, float] = (0.0, 2500.0)
    occluder: str = "none"
    occluder_width_mm: float = 300.0
    occluder_height_mm: float = 900.0
    occluder_distance_mm: float = 2500.0
    occluder_cameras: tuple[str, ...] = ()
    prop: str = "none"
    prop_size_mm: float = 500.0
    prop_height_mm: float = 900.0
    prop_start_mm: tuple[float, float] = (1800.0, 1200.0)
    prop_speed_mps: float = 1.5
    prop_heading_deg: float = 180.0
    clothing_margin_mm: float = 0.0
    body_scale_pct: float = 0.0

    @property
    def jpeg_quality(self) -> int:
        return DEFAULT_JPEG_QUALITY if self.video_quality is None else int(self.video_quality)


#: presets: the fields each sets (the rest stay off); documented value by value in studio/settings.py
PRESETS: dict[str, dict] = {
    "clean": {},
    "humaneva": dict(grey=True, noise_sigma=4.0, flicker_pct=1.0, lighting_pct=-4.0, shutter=0.5,
                     shutter_samples=3, video_codec="MJPG", video_quality=75, calib_rotation_deg=0.1,
                     calib_centre_mm=5.0, calib_focal_pct=0.3),
}

#: (field, unit, contact-sheet label) of each degradation, in the order they are listed
UNITS = (("calib_rotation_deg", "deg", "calib rot"), ("calib_centre_mm", "mm", "calib centre"),
         ("calib_focal_pct", "%", "calib focal"), ("time_offset_frames", "frames", "sync"),
         ("noise_sigma", "grey", "noise"), ("flicker_pct", "%", "flicker"), ("lighting_pct", "%", "lighting"),
         ("shutter", "frame", "shutter"), ("video_codec", "", "codec"), ("grey", "", "grey"),
         ("distractor", "", "distractor"), ("occluder", "", "occluder"), ("prop", "", "prop"),
         ("clothing_margin_mm", "mm", "clothing"),
         ("body_scale_pct", "%", "body scale"))


def resolve(st) -> Conditions:
    """The conditions of a StudioSettings: preset ``st.conditions``, then ``st.degrade``'s non-null fields."""
    name = str(getattr(st, "conditions", "clean"))
    if name not in PRESETS:
        raise InputError(f"studio.conditions: {name!r} is not a preset; use one of {', '.join(PRESETS)}")
    c = replace(Conditions(name=name), **PRESETS[name])
    deg = getattr(st, "degrade", None)
    if deg is not None:
        c = replace(c, **{f.name: getattr(deg, f.name) for f in fields(deg) if getattr(deg, f.name) is not None})
    if c.noise_sigma is None:
        c = replace(c, noise_sigma=float(st.noise_sigma))
    if c.video_codec == "mp4v":
        if deg is not None and deg.video_quality is not None:
            raise InputError("studio.degrade.video_quality: OpenCV's mp4v writer has no quality setting (it uses "
                             "its own bitrate); leave video_quality null or use video_codec: MJPG")
        c = replace(c, video_quality=None)
    if c.prop == "barrel" and c.prop_height_mm < c.prop_size_mm:
        raise InputError(f"studio.degrade.prop_height_mm: a barrel {c.prop_size_mm:g} mm across is at least as tall "
                         f"({c.prop_height_mm:g} mm given); raise prop_height_mm or use prop: ball")
    return c


def active(c: Conditions, st) -> list[tuple[str, object, str, str]]:
    """The degradations of ``c`` that are on: (field, value, unit, label), in :data:`UNITS` order."""
    base = Conditions()
    out = []
    for name, unit, label in UNITS:
        v = getattr(c, name)
        off = (v == float(st.noise_sigma)) if name == "noise_sigma" else (v == getattr(base, name))
        if not off:
            out.append((name, v, unit, label))
    return out


def is_clean(c: Conditions, st) -> bool:
    """True iff no degradation is on (the studio's output is that of a render without conditions)."""
    return not active(c, st)


def describe(c: Conditions, st) -> tuple[str, ...]:
    """Short ASCII lines naming the conditions (contact sheet); () when clean."""
    on = active(c, st)
    if not on:
        return ()
    parts = []
    for name, v, unit, label in on:
        if name == "video_codec":
            parts.append(f"{v} q{c.jpeg_quality}" if v == "MJPG" else f"{v}")
        elif name == "shutter":
            parts.append(f"shutter {v:g} ({c.shutter_samples} sub)")
        elif name == "grey":
            parts.append("grey")
        elif name == "distractor":
            parts.append(f"distractor {Path(v).stem}")
        elif name == "occluder":
            parts.append(f"{v} {c.occluder_width_mm:g} mm")
        elif name == "prop":
            parts.append(f"prop {v} {c.prop_size_mm:g} mm {c.prop_speed_mps:g} m/s")
        elif name == "noise_sigma":
            parts.append(f"noise sigma {v:g}")
        else:
            parts.append(f"{label} {v:g}{'' if unit in ('', 'frame') else ' ' + unit}")
    lines, line = [f"conditions {c.name}"], ""
    for p in parts:
        if line and len(line) + len(p) + 2 > 40:
            lines.append(line)
            line = p
        else:
            line = f"{line}, {p}" if line else p
    return tuple(lines + [line])


def record(c: Conditions, st) -> dict:
    """The JSON-able record of the conditions (rig.json's ``take.conditions``)."""
    out = {"preset": c.name}
    for name, v, unit, _ in active(c, st):
        out[name] = str(v) if isinstance(v, Path) else v
        if name == "shutter":
            out["shutter_samples"] = int(c.shutter_samples)
        if name == "video_codec" and v == "MJPG":
            out["video_quality"] = c.jpeg_quality
        if name == "distractor":
            out["distractor_start"] = int(c.distractor_start)
            out["distractor_offset_mm"] = [float(x) for x in c.distractor_offset_mm]
        if name == "occluder":
            out.update(occluder_width_mm=c.occluder_width_mm, occluder_height_mm=c.occluder_height_mm,
                       occluder_distance_mm=c.occluder_distance_mm, occluder_cameras=list(c.occluder_cameras))
        if name == "prop":
            out.update(prop_size_mm=c.prop_size_mm, prop_start_mm=[float(x) for x in c.prop_start_mm],
                       prop_speed_mps=c.prop_speed_mps, prop_heading_deg=c.prop_heading_deg)
            if v == "barrel":
                out["prop_height_mm"] = c.prop_height_mm
    return out


# ----------------------------------------------------------------------------------------------
# calibration error and time offsets (per camera, seeded)
# ----------------------------------------------------------------------------------------------

def _unit(rng) -> np.ndarray:
    v = rng.standard_normal(3)
    return v / np.linalg.norm(v)


def calibration_error(camera: Camera, c: Conditions, seed: int) -> tuple[np.ndarray, np.ndarray, float]:
    """(rotation vector (3,) rad in the camera frame, centre offset (3,) mm, focal scale) of ``camera``."""
    rng = stream(seed, STREAM_CALIB, camera_key(camera.name))
    axis, direction = _unit(rng), _unit(rng)
    sign = 1.0 if rng.uniform() < 0.5 else -1.0
    return (axis * np.deg2rad(c.calib_rotation_deg), direction * c.calib_centre_mm,
            1.0 + sign * c.calib_focal_pct / 100.0)


def given_cameras(cameras, c: Conditions, seed: int) -> tuple[Camera, ...]:
    """The cameras the tracker is given: ``cameras`` with their calibration errors (themselves when none)."""
    if c.calib_rotation_deg == 0.0 and c.calib_centre_mm == 0.0 and c.calib_focal_pct == 0.0:
        return tuple(cameras)
    out = []
    for cam in cameras:
        rvec, dC, s = calibration_error(cam, c, seed)
        out.append(perturbed(cam, rvec, dC, s))
    return tuple(out)


def time_offsets(cameras, c: Conditions, seed: int) -> np.ndarray:
    """(C,) offsets δ_k in frames: 0 for the first camera, U(−x, x) for the others (all 0 when x = 0)."""
    out = np.zeros(len(cameras))
    if c.time_offset_frames > 0.0:
        for k, cam in enumerate(cameras):
            if k > 0:
                out[k] = stream(seed, STREAM_SYNC, camera_key(cam.name)).uniform(-1.0, 1.0) * c.time_offset_frames
    return out


def exposure_times(f: int, delta: float, c: Conditions) -> np.ndarray:
    """Times (frames) averaged into frame ``f`` of a camera with offset ``delta``: the open shutter's sub-frames."""
    n = int(c.shutter_samples) if c.shutter > 0.0 else 1
    if n == 1:
        return np.array([f + delta])
    return f + delta + c.shutter * ((np.arange(n) + 0.5) / n - 0.5)


def gain(c: Conditions, seed: int, camera: str, frame: int, plate: bool = False) -> float:
    """The sensor gain of one frame: (1 + lighting/100, take only) × (1 + flicker/100 · z), z ~ N(0, 1)."""
    g = 1.0
    if c.lighting_pct != 0.0 and not plate:
        g *= 1.0 + c.lighting_pct / 100.0
    if c.flicker_pct > 0.0:
        z = stream(seed, STREAM_PLATE_GAIN if plate else STREAM_GAIN, camera_key(camera), frame).standard_normal()
        g *= 1.0 + c.flicker_pct / 100.0 * z
    return max(g, 0.0)


# ----------------------------------------------------------------------------------------------
# occluders
# ----------------------------------------------------------------------------------------------

def occluder_boxes(cameras, c: Conditions, target) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(camera name, min corner, max corner) of each occluder: a square footprint of ``occluder_width_mm``
    centred ``occluder_distance_mm`` from the volume centre ``target`` towards the camera (ground plane)."""
    if c.occluder == "none":
        return []
    names = [cam.name for cam in cameras]
    unknown = [n for n in c.occluder_cameras if n not in names]
    if unknown:
        raise InputError(f"studio.degrade.occluder_cameras: {', '.join(map(repr, unknown))} not in the rig "
                         f"(cameras: {', '.join(names)})")
    top = ROOM_HEIGHT_MM if c.occluder == "pillar" else c.occluder_height_mm
    out = []
    for cam in cameras:
        if c.occluder_cameras and cam.name not in c.occluder_cameras:
            continue
        d = cam.center[:2] - np.asarray(target[:2], dtype=np.float64)
        p = np.asarray(target[:2], dtype=np.float64) + d / np.linalg.norm(d) * c.occluder_distance_mm
        h = 0.5 * c.occluder_width_mm
        out.append((cam.name, np.array([p[0] - h, p[1] - h, 0.0]), np.array([p[0] + h, p[1] + h, top])))
    return out


def check_clear(boxes, bounds: np.ndarray) -> None:
    """One-line InputError when an occluder stands in the actor's way: ``bounds`` (F, S, 2, 3) of its solids."""
    lo, hi = bounds[..., 0, :], bounds[..., 1, :]
    for name, blo, bhi in boxes:
        overlap = np.all((lo[..., :2] < bhi[:2] + CLEARANCE_MM) & (hi[..., :2] > blo[:2] - CLEARANCE_MM), axis=-1) & \
            (lo[..., 2] < bhi[2])
        if overlap.any():
            f = int(np.argwhere(overlap)[0, 0])
            raise InputError(f"studio.degrade.occluder_distance_mm: the occluder in front of camera {name} stands "
                             f"in the actor's path (frame {f}); raise occluder_distance_mm or narrow the occluder")


def with_occluders(scene, boxes, c: Conditions):
    """``scene`` with the occluder boxes appended (plain pillars, planked boxes; they cast shadows)."""
    if not boxes:
        return scene
    add = np.array([[lo, hi] for _, lo, hi in boxes], dtype=np.float64)
    col = PILLAR_ALBEDO if c.occluder == "pillar" else BOX_ALBEDO
    cols = np.array([[col, (0.0, 0.0, 0.0)]] * len(boxes), dtype=np.float64)
    sty = np.array([[PLAIN if c.occluder == "pillar" else PLANKS, 0.0 if c.occluder == "pillar" else 120.0, 1.0,
                     0.04]] * len(boxes), dtype=np.float64)
    return Scene(np.ascontiguousarray(np.concatenate([scene.boxes.reshape(-1, 2, 3), add])),
                 np.ascontiguousarray(np.concatenate([scene.colours.reshape(-1, 2, 3), cols])),
                 np.ascontiguousarray(np.concatenate([scene.style.reshape(-1, 4), sty])),
                 scene.floor, scene.floor_style, scene.tiles, scene.grain)


# ----------------------------------------------------------------------------------------------
# moving prop
# ----------------------------------------------------------------------------------------------

def prop_path(c: Conditions, fps: float, n_frames: int) -> np.ndarray:
    """(F, 2) ground centre (mm) of the prop at frames 0..F−1: start + speed · t · (cos h, sin h), t = f / fps."""
    h = np.deg2rad(c.prop_heading_deg)
    t = np.arange(n_frames, dtype=np.float64) / float(fps)
    return np.asarray(c.prop_start_mm, dtype=np.float64) + \
        (1000.0 * c.prop_speed_mps * t)[:, None] * np.array([np.cos(h), np.sin(h)])


def prop_solids(c: Conditions, fps: float, n_frames: int) -> Solids | None:
    """The moving prop of the conditions as solids on the floor (None when ``prop`` is none): a ball
    (a sphere of diameter ``prop_size_mm``) or a barrel (a capsule of that diameter, ``prop_height_mm`` tall)."""
    if c.prop == "none":
        return None
    xy = prop_path(c, fps, n_frames)
    r = 0.5 * c.prop_size_mm
    col = [PROP_ALBEDO[c.prop]]
    if c.prop == "ball":
        centres = np.concatenate([xy, np.full((n_frames, 1), r)], axis=1)[:, None]
        axes = np.broadcast_to(np.eye(3), (n_frames, 1, 3, 3))
        return ellipsoids(centres, axes, [[r, r, r]], col, names=("prop",), parts=("prop",))
    lo = np.concatenate([xy, np.full((n_frames, 1), r)], axis=1)
    hi = np.concatenate([xy, np.full((n_frames, 1), c.prop_height_mm - r)], axis=1)
    return capsules(np.stack([lo, hi], axis=1)[:, None], [[r, r]], col, names=("prop",), parts=("prop",))


def check_prop_clear(prop: Solids, bounds: np.ndarray, what: str = "actor") -> None:
    """One-line InputError when the prop's footprint comes within CLEARANCE_MM of the ``what``'s solids
    (``bounds`` (F, S, 2, 3)) in the same frame."""
    plo, phi = prop.bounds[:, 0, 0, :2], prop.bounds[:, 0, 1, :2]
    lo, hi = bounds[..., 0, :2].min(1), bounds[..., 1, :2].max(1)
    near = np.all((plo < hi + CLEARANCE_MM) & (phi > lo - CLEARANCE_MM), axis=-1)
    if near.any():
        f = int(np.flatnonzero(near)[0])
        raise InputError(f"studio.degrade.prop_start_mm: the prop runs into the {what} (frame {f}); move its path "
                         f"(prop_start_mm, prop_heading_deg) or change prop_speed_mps")


# ----------------------------------------------------------------------------------------------
# lossy video
# ----------------------------------------------------------------------------------------------

def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """Peak signal-to-noise ratio (dB) of 8-bit images: 10 log10(255² / mean((a − b)²)); inf when equal."""
    mse = float(np.mean((np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)) ** 2))
    return float("inf") if mse == 0.0 else float(10.0 * np.log10(255.0 ** 2 / mse))


def jpeg_round_trip(img: np.ndarray, quality: int) -> np.ndarray:
    """``img`` (uint8 grey or BGR) encoded and decoded by OpenCV's JPEG codec at ``quality`` (one MJPG frame)."""
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise RunError("OpenCV cannot encode JPEG here; set studio.degrade.video_codec: none")
    out = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE if img.ndim == 2 else cv2.IMREAD_COLOR)
    return out


def mp4v_round_trip(frames, fps: float) -> list[np.ndarray]:
    """``frames`` (uint8, one size) written by OpenCV's mp4v writer and read back (its fixed bitrate)."""
    frames = list(frames)
    if not frames:
        return []
    H, W = frames[0].shape[:2]
    colour = frames[0].ndim == 3
    with tempfile.TemporaryDirectory(prefix="fasttrack-mp4v-") as d:
        path = str(Path(d) / "round_trip.avi")
        w = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (W, H), colour)
        if not w.isOpened():
            raise RunError("OpenCV cannot write mp4v video here; set studio.degrade.video_codec: MJPG or none")
        for img in frames:
            w.write(img)
        w.release()
        cap = cv2.VideoCapture(path)
        out = []
        try:
            while True:
                ok, img = cap.read()
                if not ok:
                    break
                out.append(np.ascontiguousarray(img if colour else img[..., 0]))
        finally:
            cap.release()
    if len(out) != len(frames):
        raise RunError(f"mp4v round trip returned {len(out)} of {len(frames)} frames; "
                       f"set studio.degrade.video_codec: MJPG or none")
    return out


# ----------------------------------------------------------------------------------------------
# body-shape mismatch
# ----------------------------------------------------------------------------------------------

def scaled_body(body, pct: float):
    """The BodyShape ``body`` scaled by s = 1 + pct / 100: frame offsets, lengths, radii and stature × s."""
    if pct == 0.0 or body is None:
        return body
    s = 1.0 + pct / 100.0
    return replace(body, offsets=np.ascontiguousarray(body.offsets * s),
                   seg_length=np.ascontiguousarray(body.seg_length * s),
                   radii=np.ascontiguousarray(body.radii * s), height=float(body.height * s))
