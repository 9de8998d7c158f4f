"""Camera rigs for the synthetic studio: presets and user rig files.

A :class:`Rig` is a named tuple of calibrated :class:`~fasttrack.vision.camera.Camera`
objects and a frame rate. World frame: Z up, millimetres, the capture volume's
floor centre at the origin (DESIGN §3, §7).

Presets
-------
``humaneva``  HumanEva-I-like: 4 grey cameras BW1..BW4 near the corners and 3
              colour cameras C1..C3 between them, 640 x 480 at 60 Hz, 5.4-5.7 m from
              the centre of a 3 x 4 m capture volume (4 m along world x), 2.1-2.45 m
              high, aimed at its centre 1 m above the floor. Focal lengths of 880-910 px
              make a 1.65 m person about 260 px tall at the centre (about 400 px at the
              volume's near edge). Each lens has mild barrel distortion
              (k1 = -0.19..-0.13, small k2 > 0), small tangential terms, a principal
              point a few pixels off centre, fy/fx within 0.3 % of 1 and a roll under 1°.
``quad``      the 4 grey cameras of ``humaneva``.

Rig files (YAML or JSON) hold a list of cameras, or a mapping ``{name, fps,
cameras: [...]}`` (a take folder's ``rig.json`` is one). Each camera is one of::

    {name: A, calibration: cams/A.cal, width: 640, height: 480, grey: true}   # .cal or .json file
    {name: B, position: [x, y, z], target: [0, 0, 1000], focal: 900, kc: [-0.15, 0.04, 0, 0, 0], roll: 0}
    {name: C, fc: [fx, fy], cc: [cx, cy], R: [9 numbers, row-major], T: [x, y, z], kc: [...], alpha: 0}

Paths in a rig file are relative to the file's folder.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Optional

import numpy as np
import yaml

from ..config import bounded, from_dict
from ..errors import InputError
from ..vision.calibration import read_camera
from ..vision.camera import Camera, look_at

PRESETS = ("humaneva", "quad")

#: capture-volume centre (mm) every preset camera aims at, and the volume's half extents (x, y)
VOLUME_TARGET = (0.0, 0.0, 1000.0)
VOLUME_HALF = (2000.0, 1500.0)

# name, azimuth (deg from +x), ground radius, height (mm), focal fx (px), fy/fx, principal point offset (px),
# (k1, k2, p1, p2, k3), roll (deg), grey
_HUMANEVA = (
    ("BW1", 45.0, 5500.0, 2350.0, 900.0, 1.0021, (4.1, -3.2), (-0.17, 0.060, 0.0008, -0.0006, 0.0), 0.6, True),
    ("BW2", 135.0, 5450.0, 2250.0, 890.0, 0.9983, (-2.7, 2.4), (-0.15, 0.040, -0.0005, 0.0009, 0.0), -0.8, True),
    ("BW3", 225.0, 5600.0, 2450.0, 910.0, 1.0012, (3.3, 1.9), (-0.19, 0.080, 0.0006, 0.0004, 0.0), 0.4, True),
    ("BW4", 315.0, 5500.0, 2300.0, 895.0, 0.9991, (-3.8, -2.1), (-0.16, 0.050, -0.0007, -0.0005, 0.0), -0.5, True),
    ("C1", 0.0, 5700.0, 2100.0, 880.0, 1.0008, (2.2, -4.0), (-0.13, 0.030, 0.0004, 0.0007, 0.0), 0.3, False),
    ("C2", 112.0, 5600.0, 2200.0, 885.0, 0.9995, (-3.1, 3.5), (-0.14, 0.035, -0.0006, 0.0003, 0.0), -0.4, False),
    ("C3", 248.0, 5650.0, 2150.0, 890.0, 1.0004, (1.6, 2.8), (-0.145, 0.040, 0.0005, -0.0008, 0.0), 0.7, False),
)


@dataclass(frozen=True)
class Rig:
    """A camera rig: ``cameras`` in recording order, frame rate ``fps`` (Hz)."""
    name: str
    cameras: tuple[Camera, ...]
    fps: float = 60.0

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.cameras)

    def camera(self, name: str) -> Camera:
        for c in self.cameras:
            if c.name == name:
                return c
        raise InputError(f"rig {self.name}: no camera {name!r} (cameras: {', '.join(self.names)})")

    def select(self, names) -> "Rig":
        """The sub-rig of ``names`` in that order (empty: all)."""
        if not names:
            return self
        return replace(self, cameras=tuple(self.camera(n) for n in names))

    def resized(self, width: int, height: int) -> "Rig":
        """Every camera resized to ``width`` x ``height`` (intrinsics scaled per axis)."""
        return replace(self, cameras=tuple(resize_camera(c, width, height) for c in self.cameras))


def resize_camera(cam: Camera, width: int, height: int) -> Camera:
    """``cam`` for images resampled to ``width`` x ``height``: fc·s, (cc + ½)·s − ½ per axis."""
    if (width, height) == (cam.width, cam.height):
        return cam
    s = np.array([width / cam.width, height / cam.height])
    alpha = cam.alpha * s[1] / s[0]           # keeps u = fx (x + alpha y) + cx consistent
    return replace(cam, width=int(width), height=int(height), fc=cam.fc * s, cc=(cam.cc + 0.5) * s - 0.5,
                   alpha=alpha)


def _rolled(cam: Camera, roll_deg: float) -> Camera:
    """Rotate the camera about its optical axis by ``roll_deg`` (centre kept)."""
    a = np.deg2rad(roll_deg)
    Rz = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    centre = cam.center
    R = Rz @ cam.R
    return replace(cam, R=R, T=-R @ centre)


def humaneva_rig(width: int = 640, height: int = 480, fps: float = 60.0) -> Rig:
    """The HumanEva-I-like preset (see the module docstring)."""
    cams = []
    for name, az, radius, h, f, aspect, dcc, kc, roll, grey in _HUMANEVA:
        a = np.deg2rad(az)
        pos = (radius * np.cos(a), radius * np.sin(a), h)
        c = look_at(name, pos, VOLUME_TARGET, width=640, height=480, focal=f, grey=grey)
        c = replace(c, fc=np.array([f, f * aspect]), cc=c.cc + np.asarray(dcc), kc=np.asarray(kc, dtype=np.float64))
        cams.append(resize_camera(_rolled(c, roll), width, height))
    return Rig("humaneva", tuple(cams), fps)


def preset(name: str, fps: float = 60.0) -> Rig:
    """A preset rig by name (``humaneva`` or ``quad``)."""
    if name == "humaneva":
        return humaneva_rig(fps=fps)
    if name == "quad":
        r = humaneva_rig(fps=fps)
        return Rig("quad", r.cameras[:4], fps)
    raise InputError(f"rig {name!r}: unknown preset; use one of {', '.join(PRESETS)} or a rig .yaml/.json file")


# ----------------------------------------------------------------------------------------------
# rig files
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class CameraSpec:
    """One camera of a rig file (see the module docstring for the three forms)."""
    name: Optional[str] = None
    width: int = bounded(640, ge=1)
    height: int = bounded(480, ge=1)
    grey: bool = False
    calibration: Optional[Path] = None
    position: Optional[tuple[float, float, float]] = None
    target: tuple[float, float, float] = VOLUME_TARGET
    focal: float = bounded(900.0, gt=0)
    roll: float = 0.0
    fc: Optional[tuple[float, float]] = None
    cc: Optional[tuple[float, float]] = None
    R: Optional[tuple[float, ...]] = None
    T: Optional[tuple[float, float, float]] = None
    kc: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    alpha: float = 0.0
    json: Optional[Path] = None          # the OpenCV-style twin a take folder writes (ignored when reading)


@dataclass(frozen=True)
class RigFile:
    name: Optional[str] = None
    fps: float = bounded(60.0, gt=0)
    width: Optional[int] = None          # informational (each camera has its own size)
    height: Optional[int] = None
    cameras: tuple[CameraSpec, ...] = ()
    take: Optional[dict[str, Any]] = None   # a take folder's metadata (ignored by the rig loader)


def _flatten_R(entry):
    if isinstance(entry, dict) and isinstance(entry.get("R"), list) and entry["R"] and isinstance(entry["R"][0], list):
        entry = dict(entry, R=[v for row in entry["R"] for v in row])
    return entry


def _camera_from_spec(spec: CameraSpec, file: str, key: str, index: int) -> Camera:
    kc = tuple(spec.kc) + (0.0,) * (5 - len(spec.kc))
    if len(kc) != 5:
        raise InputError(f"{file}: {key}.kc: expected up to 5 numbers (k1 k2 p1 p2 k3), got {len(spec.kc)}")
    if spec.calibration is not None:
        cam = read_camera(spec.calibration, width=spec.width, height=spec.height, name=spec.name)
        return replace(cam, grey=bool(spec.grey or cam.grey))
    name = spec.name or f"cam{index + 1}"
    if spec.position is not None:
        if np.linalg.norm(np.subtract(spec.target, spec.position)) < 1e-6:
            raise InputError(f"{file}: {key}: position and target coincide; move the target")
        cam = look_at(name, spec.position, spec.target, width=spec.width, height=spec.height, focal=spec.focal,
                      grey=spec.grey, kc=np.asarray(kc))
        return _rolled(cam, spec.roll) if spec.roll else cam
    missing = [k for k in ("fc", "cc", "R", "T") if getattr(spec, k) is None]
    if missing:
        raise InputError(f"{file}: {key}: give a calibration file, a position (and target), "
                         f"or all of fc, cc, R, T (missing: {', '.join(missing)})")
    if len(spec.R) != 9:
        raise InputError(f"{file}: {key}.R: expected 9 numbers (row-major 3x3), got {len(spec.R)}")
    R = np.asarray(spec.R, dtype=np.float64).reshape(3, 3)
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise InputError(f"{file}: {key}.R: not a rotation matrix (R Rᵀ ≠ I or det < 0); check the numbers")
    return Camera(name=name, width=spec.width, height=spec.height, fc=np.asarray(spec.fc), cc=np.asarray(spec.cc),
                  R=R, T=np.asarray(spec.T), kc=np.asarray(kc), alpha=spec.alpha, grey=spec.grey)


def read_rig_file(path) -> Rig:
    """Read a rig YAML/JSON file (a list of cameras, or ``{name, fps, cameras}``)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such rig file (use a preset: {', '.join(PRESETS)}, or fix the path)")
    text = path.read_text()
    try:
        data = json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (ValueError, yaml.YAMLError) as e:
        raise InputError(f"{path}: not valid {'JSON' if path.suffix.lower() == '.json' else 'YAML'} "
                         f"({str(e).splitlines()[0]})")
    if isinstance(data, list):
        data = {"cameras": data}
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a list of cameras or a mapping with 'cameras'")
    if isinstance(data.get("cameras"), list):
        data = dict(data, cameras=[_flatten_R(c) for c in data["cameras"]])
    spec = from_dict(RigFile, data, file=str(path), base=path.resolve().parent)
    if not spec.cameras:
        raise InputError(f"{path}: cameras: the rig has no cameras; list at least one")
    cams = tuple(_camera_from_spec(c, str(path), f"cameras[{i}]", i) for i, c in enumerate(spec.cameras))
    names = [c.name for c in cams]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"{path}: cameras: duplicate camera name(s) {', '.join(dup)}; give each a unique name")
    return Rig(spec.name or path.stem, cams, spec.fps)


def load_rig(spec: str, base=None, fps: float | None = None) -> Rig:
    """A preset by name, or a rig file (``spec`` relative to ``base`` when not absolute).

    ``fps`` (when given) overrides the rig's own rate.
    """
    if spec in PRESETS:
        rig = preset(spec)
    else:
        p = Path(spec).expanduser()
        if not p.is_absolute() and base is not None:
            p = Path(base) / p
        if not p.suffix:
            raise InputError(f"studio.rig: {spec!r} is neither a preset ({', '.join(PRESETS)}) "
                             f"nor a .yaml/.json rig file")
        rig = read_rig_file(p)
    return replace(rig, fps=float(fps)) if fps else rig
