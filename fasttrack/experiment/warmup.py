"""Compiling the training, prediction and likelihood kernels in the background when the kernel cache is cold.

A fresh install compiles every kernel on its first use: about a minute of one core for
``fasttrack run configs/quickstart.yaml``, most of it the fused likelihood kernel, the CD-M kernel and
the prediction kernel (``python tools/compile_times.py``). The first stages of a run (rendering,
observations) use other kernels, and compiling uses one core. So :func:`start_background`, called by
``fasttrack run``, ``sweep`` and ``track`` before they prepare anything, starts this module as a child
process when the likelihood kernel has no cache entry yet: the child (:func:`warm`) calls those
kernels once on tiny inputs of the dtypes a run uses — CD-M training, prediction in both precisions,
the pose likelihood of a synthetic frame, the SIR step's diffusion — so that Numba writes their
cache entries while the parent renders; the parent then loads them instead of compiling them (or
compiles one itself when it gets there first: either way the same machine code).

The child reads and writes nothing but Numba's cache (whose entries Numba writes to a temporary file
and renames) and its lock file, draws no number the parent uses, and is not waited for; its output
goes nowhere. At most one child runs at a time: a process starts at most one, and the child holds
:data:`LOCK_NAME` in the cache folder (its pid) while it compiles, so that a second process that
finds the cache still cold while the first child compiles (a test suite's many runs, parallel
sweeps) does not start another (several children compiling the same kernels slowed a test suite
by 90 s). ``FASTTRACK_WARMUP=0`` (or ``FASTTRACK_NUMBA_CACHE=0``, or ``NUMBA_DISABLE_JIT=1``) turns
it off.
"""
from __future__ import annotations

import os
import subprocess
import sys

#: environment switch of :func:`start_background` ("0": never start the child)
ENV = "FASTTRACK_WARMUP"
#: the lock file a running child holds in the likelihood kernel's cache folder (its pid)
LOCK_NAME = "fasttrack-warmup.lock"

_started = False                       # this process has started a child


def _cache_folder() -> str | None:
    """The likelihood kernel's cache folder (None without a cache)."""
    from ..tracking.scoring import pose_likelihood_kernel
    try:
        return pose_likelihood_kernel._cache._cache_path
    except AttributeError:
        return None


def _lock_held(path: str) -> bool:
    """Whether ``path`` names a live process (a running child)."""
    try:
        pid = int(open(path).read().strip() or 0)
    except (OSError, ValueError):
        return False
    from ..checks import pid_alive
    return pid > 0 and pid_alive(pid)


def kernels_cached() -> bool:
    """Whether the fused likelihood kernel (the longest compile) has a cache index on disk."""
    from ..tracking.scoring import pose_likelihood_kernel
    try:
        path = pose_likelihood_kernel._cache._cache_file._index_path
    except AttributeError:               # no cache (FASTTRACK_NUMBA_CACHE=0) or a Numba without these names
        return True
    return os.path.exists(path)


def start_background() -> subprocess.Popen | None:
    """Start :func:`warm` in a child process when the kernel cache is cold; returns it (None if not started)."""
    global _started
    from .._jit import CACHE
    if (_started or os.environ.get(ENV, "1") == "0" or not CACHE
            or os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0") or kernels_cached()):
        return None
    folder = _cache_folder()
    if folder is not None and _lock_held(os.path.join(folder, LOCK_NAME)):
        return None
    try:
        child = subprocess.Popen([sys.executable, "-m", __name__], stdin=subprocess.DEVNULL,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    except OSError:
        return None
    _started = True
    return child


def _hold_lock():
    """Write this process's pid into the lock file (best effort); returns its path or None."""
    folder = _cache_folder()
    if folder is None:
        return None
    try:
        os.makedirs(folder, exist_ok=True)
        path = os.path.join(folder, LOCK_NAME)
        with open(path, "w") as f:
            f.write(str(os.getpid()))
        return path
    except OSError:
        return None


def warm() -> None:
    """Call the kernels a run compiles last, in the order a run needs them, on tiny inputs."""
    import numpy as np

    from ..body.model import body_from_lengths, rest_pose
    from ..models.model import MotionModel
    from ..models.settings import ModelSettings
    from ..models.train import train
    from ..tracking.dynamics import BaselineDynamics
    from ..tracking.scoring import PoseLikelihood
    from ..tracking.settings import DiffusionSettings
    from ..vision.camera import look_at
    from ..vision.naive import make_synthetic_observation
    from ..vision.settings import LikelihoodSettings

    rng = np.random.default_rng(0)
    D = 40
    X = rng.normal(size=(64, D))
    Hh = rng.normal(size=(64, D))
    model = train(ModelSettings(epochs=1, batch=32, hidden=8, checkpoint_every=0), X, Hh, rng=rng)
    for precision in ("float32", "float64"):
        MotionModel(model.params, settings=ModelSettings(hidden=8, gibbs_steps=2, precision=precision)).predict(
            Hh[:8], rng=rng)
    body = body_from_lengths(1700.0)
    x = rest_pose(body)
    cams = [look_at("A", (3000, 500, 1800), (0, 0, 950)), look_at("B", (-500, 3500, 1500), (0, 0, 950))]
    obs = make_synthetic_observation(x, body, cams, scale=0.25)
    poses = np.repeat(x[None], 8, axis=0)
    PoseLikelihood(body, LikelihoodSettings()).score(poses, obs)
    dyn = BaselineDynamics(DiffusionSettings().std())
    dyn.propagate(dyn.init(np.stack([x, x]), 8, rng), rng)


def main() -> None:
    """The child: hold the lock while warming the kernels, then release it."""
    lock = _hold_lock()
    try:
        warm()
    finally:
        if lock is not None:
            try:
                os.remove(lock)
            except OSError:
                pass


if __name__ == "__main__":
    main()
