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
and renames), draws no number the parent uses, and is not waited for; its output goes nowhere.
``FASTTRACK_WARMUP=0`` (or ``FASTTRACK_NUMBA_CACHE=0``, or ``NUMBA_DISABLE_JIT=1``) turns it off.
"""
from __future__ import annotations

import os
import subprocess
import sys

#: environment switch of :func:`start_background` ("0": never start the child)
ENV = "FASTTRACK_WARMUP"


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
    from .._jit import CACHE
    if (os.environ.get(ENV, "1") == "0" or not CACHE or os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0")
            or kernels_cached()):
        return None
    try:
        return subprocess.Popen([sys.executable, "-m", __name__], stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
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


if __name__ == "__main__":
    warm()
