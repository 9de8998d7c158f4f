"""Where a track starts (``tracker.init``): initial poses from a file, or an automatic search on frame 0.

Notation: 40-D poses x (the DOF layout of fasttrack.body.model), world Z up, mm, radians; a file
holds initial poses X (T0, 40), rows = video frames 0, 1, …, T0−1 (at least frame 0). The tracker
starts from the first min(T0, INIT_FRAMES) rows — two rows give a learned prior one velocity, as
the paper's start from two ground-truth frames (§6 "Initialization") — and tracks the frames after.

Files (:func:`read_pose_file`): HDF5 (``.h5``/``.hdf5``, dataset ``poses``), ``.npy``, or ``.csv``
(comma- or whitespace-separated, 40 numbers a row, an optional header line, ``#`` comments).
:func:`check_initial_poses` rejects a wrong shape, non-finite values, a DoF outside its joint
limits and interpenetrating legs or arms, each with a one-line InputError naming the file, the
row and the fix.

Automatic start (``init: search``, :func:`search_initial_pose`), on the observations of frame 0:

1. the foreground centroid (u_c, v_c) of each camera c → a ray o_c + s·d_c
   (:func:`fasttrack.vision.camera.pixel_rays`: the distortion inverted to a checked residual);
   the point p minimising Σ_c |(I − d_c d_cᵀ)(p − o_c)|² (two or more cameras; one camera: the ray
   meets the plane z = pelvis height of the rest pose);
2. the rest pose with its root at (p_x, p_y) (height: the rest pose's), yaw ψ_k = 2πk/K,
   k = 0..K−1 (K = ``search.headings``), scored by log p(y_0 | x);
3. silhouettes hardly tell front from back, so the best heading ψ* and ψ* + π are refined apart
   (SEARCH_SEEDS best headings, each with its opposite):
   ``search.rounds`` annealed steps on frame 0 (``search.layers`` layers, P particles, Baseline
   diffusion σ = ``search.position`` mm / ``search.angle`` rad, yaw σ ≥ π/K), each ending in the
   weighted mean of its last layer (its best particle if the mean is not valid); the start is the
   one of the two with the larger likelihood.

Measured on synthetic frames (640×480 cameras at half resolution, random walking-like poses, P =
300): with 4 cameras the root lands within ~50 mm and the heading axis within ~0.4 rad, the front
being right in about 4 of 5 takes; with 2 cameras front/back and the heading are often wrong; one
camera gives no depth. A file of initial poses is the reliable start.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..body.model import DOF, DOF_LOWER, DOF_UPPER, N_DOF, ROOT_YAW, SEGMENTS, rest_pose
from ..errors import InputError
from ..io import is_number, require_line_end, to_float
from ..vision.camera import pixel_rays

#: initial rows used from a file of poses (the first ones)
INIT_FRAMES = 2
#: file suffixes read by :func:`read_pose_file`
POSE_FORMATS = (".h5", ".hdf5", ".npy", ".csv")
#: how many of the best headings are refined (each with its opposite)
SEARCH_SEEDS = 1
#: rays whose normal matrix Σ (I − d dᵀ) has a larger condition number (near-parallel) fix no depth
MAX_CONDITION = 1e8


# ----------------------------------------------------------------------------------------------
# files of poses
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
# ----------------------------------------------------------------------------------------------

def foreground_point(obs, z_plane: float, where: str = "frame 0") -> np.ndarray:
    """The world point (3,) nearest the rays through each camera's foreground centroid.

    Cameras without foreground are skipped; with one usable camera (or parallel rays) the ray
    meets the plane z = ``z_plane``. No foreground anywhere: InputError.
    """
    origins, dirs = [], []
    for c, cam in enumerate(obs.cameras):
        rows, cols = np.nonzero(obs.fg[c])
        if rows.size == 0:
            continue
        o, d = pixel_rays(cam, float(cols.mean()), float(rows.mean()))
        origins.append(o)
        dirs.append(d)
    if not origins:
        raise InputError(f"{where}: no foreground in any camera, so the automatic start cannot place the body; "
                         f"give tracker.init a file of initial poses")
    if len(origins) >= 2:
        A = np.zeros((3, 3))
        b = np.zeros(3)
        for o, d in zip(origins, dirs):
            M = np.eye(3) - np.outer(d, d)
            A += M
            b += M @ o
        # A is singular only when every ray is parallel (its null space is their common direction)
        if np.linalg.cond(A) < MAX_CONDITION:
            return np.linalg.solve(A, b)
    o, d = origins[0], dirs[0]
    if abs(d[2]) < 1e-9:
        raise InputError(f"{where}: the only camera ray with foreground is horizontal; cannot place the body "
                         f"on the ground; give tracker.init a file of initial poses")
    return o + ((z_plane - o[2]) / d[2]) * d


def heading_poses(body, point, headings: int) -> np.ndarray:
    """Rest poses (K, 40) standing at (point_x, point_y) with yaw 2πk/K, k = 0..K−1."""
    x = rest_pose(body)
    x[0] = float(point[0])
    x[1] = float(point[1])
    poses = np.tile(x, (int(headings), 1))
    poses[:, ROOT_YAW] = 2.0 * np.pi * np.arange(int(headings)) / int(headings)
    return poses


def search_initial_pose(obs, body, loglik, search, particles: int, rng, survival: float = 0.5,
                        shrink: float = 0.5) -> np.ndarray:
    """The automatic start (40,) on one frame's observations (module docstring, steps 1–3).

    ``loglik(poses (P, 40)) -> (P,)`` is log p(y_0 | x); ``search`` a SearchSettings.
    """
    from ..body.kinematics import validity
    from .dynamics import BaselineDynamics
    from .filters import AnnealedPF, Particles
    from .settings import DiffusionSettings
    from .weights import Weights
    x0 = rest_pose(body)
    p = foreground_point(obs, float(x0[2]))
    cand = heading_poses(body, p, search.headings)
    ll = np.asarray(loglik(cand), dtype=np.float64)
    if not np.any(np.isfinite(ll)):
        raise InputError("frame 0: no heading of the rest pose at the foreground gets a finite likelihood; "
                         "give tracker.init a file of initial poses")
    order = np.argsort(-np.where(np.isfinite(ll), ll, -np.inf), kind="stable")[:SEARCH_SEEDS]
    best = cand[order]
    back = best.copy()                                   # silhouettes hardly tell front from back:
    back[:, ROOT_YAW] += np.pi                           # the refinement weighs the opposite headings too
    seeds = np.concatenate([best, back])
    P = int(particles)
    std = DiffusionSettings(position=search.position, angle=search.angle).std()
    std[ROOT_YAW] = max(std[ROOT_YAW], math.pi / search.headings)
    filt = AnnealedPF(BaselineDynamics(std), layers=search.layers, survival=survival, shrink=shrink)
    found, scores = [], []
    for seed in seeds:
        particles_ = Particles({"poses": np.tile(seed, (P, 1))}, Weights.uniform(P))
        for _ in range(search.rounds):
            particles_, s = filt.step(particles_, loglik, rng)
        est = s.estimate
        if s.degenerate or not validity(est[None], body)[0]:
            est = np.array(s.weighted.poses[int(np.argmax(s.weighted.weights.W))])
        found.append(est)
        scores.append(float(np.asarray(loglik(est[None]), dtype=np.float64)[0]))
    scores = np.where(np.isfinite(scores), scores, -np.inf)
    return found[int(np.argmax(scores))]
