"""Rigs and rig files: the cameras of a take folder's ``rig.json`` (and of a studio rig file).

A :class:`Rig` is a named tuple of calibrated :class:`~fasttrack.vision.camera.Camera` objects
and a frame rate. World frame: Z up, millimetres (DESIGN §3, §7).

Rig files (YAML or JSON) hold a list of cameras, or a mapping ``{name, fps, cameras: [...]}``
(a take folder's ``rig.json`` is one). Each camera is one of::

    {name: A, calibration: cams/A.cal, width: 640, height: 480, grey: true}   # .cal or .json file
    {name: B, position: [x, y, z], target: [0, 0, 1000], focal: 900, kc: [-0.15, 0.04, 0, 0, 0], roll: 0}
    {name: C, fc: [fx, fy], cc: [cx, cy], R: [9 numbers, row-major], T: [x, y, z], kc: [...], alpha: 0}

Paths in a rig file are relative to the file's folder. The studio's presets are in
:mod:`fasttrack.studio.rig`; reading a rig file needs nothing of the studio.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Optional

import numpy as np
import yaml

from ..schema import bounded, from_dict
from ..errors import InputError
from ..vision.calibration import read_camera
from ..vision.camera import Camera, look_at

#: the studio presets' names (named in the error for a missing rig file)
PRESETS = ("humaneva", "quad")
#: where a rig-file camera given by its position looks when it names no target (mm)
DEFAULT_TARGET = (0.0, 0.0, 1000.0)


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


def rolled(cam: Camera, roll_deg: float) -> Camera:
    """Rotate the camera about its optical axis by ``roll_deg`` (centre kept)."""
    a = np.deg2rad(roll_deg)
    Rz = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    centre = cam.center
    R = Rz @ cam.R
    return replace(cam, R=R, T=-R @ centre)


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
    target: tuple[float, float, float] = DEFAULT_TARGET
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
        return rolled(cam, spec.roll) if spec.roll else cam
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
