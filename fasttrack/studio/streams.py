"""The studio's random streams: everything random in a take derives from ``studio.seed`` through one
Generator per key (scene, a camera's frames or plates, a condition's draws), a camera keyed by its
name, so that a camera's noise does not depend on the rig subset it is rendered with.
"""
from __future__ import annotations

import zlib

import numpy as np

#: the streams of the renderer (the conditions use 11-14, the calibration boards 4)
STREAM_SCENE, STREAM_FRAME, STREAM_PLATE = 1, 2, 3


def stream(seed: int, *key: int) -> np.random.Generator:
    """The Generator of one random stream (scene, or a camera's frame / plate) derived from ``seed``."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=tuple(int(k) for k in key)))


def camera_key(name: str) -> int:
    """A stable integer for a camera name (CRC-32), so that a camera's noise does not depend on the rig subset."""
    return zlib.crc32(name.encode())
