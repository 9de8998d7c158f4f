"""Initial poses from a file (``tracker.init: FILE``): reading and checking them.

A file holds initial poses X (T0, 40), rows = video frames 0, 1, …, T0−1 (at least frame 0), in the DOF
layout of fasttrack.body.model; the tracker starts from the first min(T0, INIT_FRAMES) rows (two rows give
a learned prior one velocity, as the paper's start from two ground-truth frames, §6 "Initialization").

Files (:func:`read_pose_file`): HDF5 (``.h5``/``.hdf5``, dataset ``poses``), ``.npy``, or ``.csv``
(comma- or whitespace-separated, 40 numbers a row, an optional header line, ``#`` comments).
:func:`check_initial_poses` rejects a wrong shape, non-finite values, a DoF outside its joint
limits and interpenetrating legs or arms, each with a one-line InputError naming the file, the
row and the fix.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..body.model import DOF, DOF_LOWER, DOF_UPPER, N_DOF, SEGMENTS
from ..errors import InputError
from ..io import is_number, require_line_end, to_float

#: initial rows used from a file of poses (the first ones)
INIT_FRAMES = 2
#: file suffixes read by :func:`read_pose_file`
POSE_FORMATS = (".h5", ".hdf5", ".npy", ".csv")


# ----------------------------------------------------------------------------------------------

def _read_csv(path: Path) -> np.ndarray:
    rows = []
    text_all = path.read_text(errors="replace")
    require_line_end(path, text_all)
    for n, line in enumerate(text_all.splitlines(), start=1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        items = [t for t in (text.split(",") if "," in text else text.split())]
        try:
            vals = [to_float(t) for t in items]
        except ValueError:
            if not rows and all(not is_number(t) for t in items):
                continue                                # a header line
            bad = next(t for t in items if not is_number(t))
            raise InputError(f"{path}: line {n}: {bad.strip()!r} is not a number; write {N_DOF} numbers per row")
        if len(vals) != N_DOF:
            raise InputError(f"{path}: line {n}: {len(vals)} values; each row needs the {N_DOF} DoF of one pose "
                             f"(the DOF order of fasttrack.body.model)")
        rows.append(vals)
    if not rows:
        raise InputError(f"{path}: no pose rows; write at least the pose of frame 0 ({N_DOF} numbers)")
    return np.array(rows, dtype=np.float64)


def read_pose_file(path) -> np.ndarray:
    """The poses (T0, 40) float64 of a ``.h5``/``.hdf5`` (dataset ``poses``), ``.npy`` or ``.csv`` file.

    Shape only is checked here (a single pose (40,) is one row); see :func:`check_initial_poses`.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in POSE_FORMATS:
        raise InputError(f"{path}: unknown pose file format {suffix or '(no suffix)'!r}; "
                         f"use {', '.join(POSE_FORMATS)} (HDF5 with a dataset 'poses')")
    if not path.is_file():
        raise InputError(f"{path}: no such file of initial poses; fix tracker.init (paths are relative to the config)")
    if suffix in (".h5", ".hdf5"):
        import h5py
        try:
            with h5py.File(path, "r") as f:
                if "poses" not in f or not isinstance(f["poses"], h5py.Dataset):
                    names = ", ".join(sorted(f.keys())) or "none"
                    raise InputError(f"{path}: no dataset 'poses' (it has: {names}); write the (frames, {N_DOF}) "
                                     f"initial poses to a dataset named poses")
                data = f["poses"][()]
        except OSError as e:
            raise InputError(f"{path}: not a readable HDF5 file ({str(e).splitlines()[0]}); "
                             f"write the poses with h5py or use .npy / .csv") from None
    elif suffix == ".npy":
        try:
            data = np.load(path, allow_pickle=False)
        except (ValueError, OSError) as e:
            raise InputError(f"{path}: not a NumPy .npy array ({str(e).splitlines()[0]}); "
                             f"save the poses with numpy.save") from None
    else:
        data = _read_csv(path)
    x = np.asarray(data)
    if not np.issubdtype(x.dtype, np.number) or np.issubdtype(x.dtype, np.complexfloating):
        raise InputError(f"{path}: poses must be real numbers, got dtype {x.dtype}")
    x = x.astype(np.float64)
    if x.ndim == 1 and x.shape[0] == N_DOF:
        x = x[None]
    if x.ndim != 2 or x.shape[1] != N_DOF or x.shape[0] < 1:
        raise InputError(f"{path}: poses have shape {x.shape}; expected (frames, {N_DOF}): one row of "
                         f"{N_DOF} DoF per frame, at least frame 0")
    return np.ascontiguousarray(x)


def check_initial_poses(poses, body, where) -> None:
    """Raise a one-line InputError unless every row of poses (n, 40) is finite and valid.

    Valid = inside the joint limits of DOF and no leg/arm interpenetration
    (:func:`fasttrack.body.kinematics.validity`). ``where`` names the source in the message.
    """
    from ..body.kinematics import COLLISION_PAIRS, _axis_distance, collision_min_distance, pose_cones
    x = np.asarray(poses, dtype=np.float64)
    for r in range(x.shape[0]):
        bad = np.flatnonzero(~np.isfinite(x[r]))
        if bad.size:
            k = int(bad[0])
            raise InputError(f"{where}: row {r}, {DOF[k].name}: {x[r, k]} is not a finite number; "
                             f"give a finite value for every DoF")
        out = np.flatnonzero(~((x[r] >= DOF_LOWER) & (x[r] <= DOF_UPPER)))
        if out.size:
            k = int(out[0])
            unit = "rad" if DOF[k].axis < 3 else "mm"
            raise InputError(f"{where}: row {r}, {DOF[k].name} = {x[r, k]:.4g} {unit} is outside its joint limits "
                             f"[{DOF_LOWER[k]:.4g}, {DOF_UPPER[k]:.4g}] {unit}; fix the pose "
                             f"(angles are radians, positions mm)")
    cones = pose_cones(x, body)
    min_dist = collision_min_distance(body)
    for r in range(x.shape[0]):
        for q, (a, b) in enumerate(COLLISION_PAIRS):
            d = _axis_distance(cones[r], a, b)
            if d < min_dist[q]:
                raise InputError(f"{where}: row {r}: segments {SEGMENTS[a]} and {SEGMENTS[b]} interpenetrate "
                                 f"(axes {d:.0f} mm apart, need {min_dist[q]:.0f}); fix the pose")


def initial_poses_from_file(path, body) -> np.ndarray:
    """The first min(T0, INIT_FRAMES) rows of the pose file, checked (see the module docstring)."""
    x = read_pose_file(path)[:INIT_FRAMES]
    check_initial_poses(x, body, f"{path} (tracker.init)")
    return x


# ----------------------------------------------------------------------------------------------
# automatic start on frame 0
