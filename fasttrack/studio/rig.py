"""The studio's camera rigs: presets, and :func:`load_rig` (a preset or a rig file).

The :class:`~fasttrack.take.rig.Rig` type and the rig-file reader live in
:mod:`fasttrack.take.rig` (a take folder's ``rig.json`` is a rig file, read by the tracker
without the studio); they are re-exported here. World frame: Z up, millimetres, the capture
volume's floor centre at the origin (DESIGN §3, §7).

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
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..take.rig import DEFAULT_TARGET, PRESETS, CameraSpec, Rig, RigFile, read_rig_file, resize_camera, rolled
from ..vision.camera import look_at

__all__ = ["PRESETS", "VOLUME_TARGET", "VOLUME_HALF", "Rig", "CameraSpec", "RigFile", "read_rig_file",
           "resize_camera", "humaneva_rig", "preset", "load_rig"]

#: capture-volume centre (mm) every preset camera aims at, and the volume's half extents (x, y)
VOLUME_TARGET = DEFAULT_TARGET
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


def humaneva_rig(width: int = 640, height: int = 480, fps: float = 60.0) -> Rig:
    """The HumanEva-I-like preset (see the module docstring)."""
    cams = []
    for name, az, radius, h, f, aspect, dcc, kc, roll, grey in _HUMANEVA:
        a = np.deg2rad(az)
        pos = (radius * np.cos(a), radius * np.sin(a), h)
        c = look_at(name, pos, VOLUME_TARGET, width=640, height=480, focal=f, grey=grey)
        c = replace(c, fc=np.array([f, f * aspect]), cc=c.cc + np.asarray(dcc), kc=np.asarray(kc, dtype=np.float64))
        cams.append(resize_camera(rolled(c, roll), width, height))
    return Rig("humaneva", tuple(cams), fps)


def preset(name: str, fps: float = 60.0) -> Rig:
    """A preset rig by name (``humaneva`` or ``quad``)."""
    if name == "humaneva":
        return humaneva_rig(fps=fps)
    if name == "quad":
        r = humaneva_rig(fps=fps)
        return Rig("quad", r.cameras[:4], fps)
    raise InputError(f"rig {name!r}: unknown preset; use one of {', '.join(PRESETS)} or a rig .yaml/.json file")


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
