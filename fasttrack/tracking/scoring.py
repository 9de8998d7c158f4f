"""The tracker's pose likelihood: FK + cones + validity and the image likelihood in one kernel.

Poses x (P, 40) → per particle, inside one parallel pass (:func:`pose_likelihood_kernel`): its cones
(15, 4, 3) and validity by the worker of :func:`fasttrack.body.kinematics.pose_cones_validity`, then
its log p(y | x) by the worker of :func:`fasttrack.vision.likelihood.log_likelihood`
(:func:`~fasttrack.vision.likelihood.score_particle`); −inf where invalid. The same numbers as the two
passes one after the other (the benchmark's reference, :class:`fasttrack.bench.track.TwoPassLikelihood`),
without the (P, 15, 4, 3) cones in memory, with the kinematics shared by the threads of the
likelihood and one parallel launch per call. The kernel's inputs are two NamedTuples: the body's
:class:`BodyTables` and the observation's :class:`~fasttrack.vision.likelihood.KernelInputs`.
"""
from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np
from numba import prange

from .._jit import pjit
from ..body.kinematics import _as_poses, _pose_cones_valid, kinematic_tables
from ..vision.likelihood import CHUNK, chunk_scratch, invalid_particle, kernel_inputs, parallel_chunks, score_particle


class BodyTables(NamedTuple):
    """The body-side inputs of :func:`pose_likelihood_kernel`: the tables of
    :func:`fasttrack.body.kinematics.kinematic_tables` (in that order) and the cone radii."""
    offsets: np.ndarray
    parent: np.ndarray
    dof_start: np.ndarray
    dof_count: np.ndarray
    dof_axis: np.ndarray
    seg_frame: np.ndarray
    seg_vec: np.ndarray
    seg_u: np.ndarray
    seg_v: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    pairs: np.ndarray
    min_dist: np.ndarray
    radii: np.ndarray     # (15, 4) float64 cone radii


def body_tables(body) -> BodyTables:
    """The :class:`BodyTables` of a BodyShape (C-contiguous)."""
    return BodyTables(*kinematic_tables(body), np.ascontiguousarray(body.radii, dtype=np.float64))


@pjit
def pose_likelihood_kernel(poses, body, inp, valid, energies, logp):
    """Score poses (P,40) in all cameras → valid (P,), energies (P,C,3), logp (P,).

    ``body`` is a :class:`BodyTables`, ``inp`` the :class:`~fasttrack.vision.likelihood.KernelInputs`
    of :func:`fasttrack.vision.likelihood.likelihood_kernel`. Parallel over chunks of CHUNK poses;
    each chunk owns its FK scratch, one pose's cones and the likelihood scratch.
    """
    P = poses.shape[0]
    S = body.seg_frame.shape[0]
    F = body.parent.shape[0]
    M = max(inp.cosp.shape[0], inp.cosq.shape[0])
    for ch in prange((P + CHUNK - 1) // CHUNK):
        scratch = chunk_scratch(S, M, inp.K, inp.H, inp.W)
        R = np.empty((F, 3, 3))
        t = np.empty((F, 3))
        rel = np.empty((3, 3))
        cp = np.empty((S, 4, 3))
        for p in range(ch * CHUNK, min(P, (ch + 1) * CHUNK)):
            ok = _pose_cones_valid(poses[p], body.offsets, body.parent, body.dof_start, body.dof_count,
                                   body.dof_axis, body.seg_frame, body.seg_vec, body.seg_u, body.seg_v, body.lower,
                                   body.upper, body.pairs, body.min_dist, R, t, rel, cp)
            valid[p] = ok
            if not ok:
                invalid_particle(energies, logp, p)
                continue
            total = score_particle(cp, body.radii, inp, scratch, energies, p)
            logp[p] = -inp.inv_s2 * total


def pose_likelihood(poses, body, obs, settings, valid_out: np.ndarray | None = None,
                    energies_out: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(log p (P,), valid (P,), energies (P, C, 3)) of poses (P, 40) in one kernel (module docstring).

    Terms with weight 0 are not computed (their energies are then 1, or ½ for E_bi with |F| = 0);
    ``valid_out`` / ``energies_out``: optional buffers of exactly those shapes and dtypes, reused.
    """
    x, _ = _as_poses(poses)
    P = x.shape[0]
    inp = kernel_inputs(obs, settings)
    C = inp.cams.shape[0]
    v = valid_out
    if v is None or v.shape != (P,) or v.dtype != np.bool_:
        v = np.empty(P, dtype=np.bool_)
    e = energies_out
    if e is None or e.shape != (P, C, 3) or e.dtype != np.float64 or not e.flags.c_contiguous:
        e = np.empty((P, C, 3))
    logp = np.empty(P)
    with parallel_chunks():
        pose_likelihood_kernel(x, body_tables(body), inp, v, e, logp)
    return logp, v, e


class PoseLikelihood:
    """log p(y | x) of poses for one body and likelihood settings, with reused buffers and stage timings.

    ``score(poses, obs)`` = :func:`pose_likelihood`; ``seconds`` accumulates its wall time under
    "likelihood" ("kinematics" stays 0: FK, cones and validity run inside the same kernel). The
    two-pass form (FK pass, then the image kernel; the same numbers) is a benchmark reference:
    :class:`fasttrack.bench.track.TwoPassLikelihood`. Not thread-safe (one per job).
    """

    def __init__(self, body, settings):
        self.body = body
        self.settings = settings
        self.seconds = {"kinematics": 0.0, "likelihood": 0.0}
        #: the clock of ``seconds`` (time.thread_time gives CPU seconds of this thread)
        self.clock = time.perf_counter
        self.calls = 0
        self._valid = None
        self._energies = None

    def score(self, poses, obs) -> np.ndarray:
        t0 = self.clock()
        out, self._valid, self._energies = pose_likelihood(poses, self.body, obs, self.settings, self._valid,
                                                           self._energies)
        self.seconds["likelihood"] += self.clock() - t0
        self.calls += 1
        return out

    def bind(self, obs):
        """The likelihood callable ``loglik(poses) -> (P,)`` of one frame (what a filter takes)."""
        return lambda poses: self.score(poses, obs)
