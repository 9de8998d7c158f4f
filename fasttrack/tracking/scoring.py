"""The tracker's pose likelihood: FK + cones + validity and the image likelihood in one kernel.

Poses x (P, 40) → per particle, inside one parallel pass (:func:`pose_likelihood_kernel`): its cones
(15, 4, 3) and validity by the worker of :func:`fasttrack.body.kinematics.pose_cones_validity`, then
its log p(y | x) by the worker of :func:`fasttrack.vision.likelihood.log_likelihood`
(:func:`~fasttrack.vision.likelihood.score_particle`); −inf where invalid. The same numbers as the two
passes one after the other (``fused=False``), without the (P, 15, 4, 3) cones in memory, with the
kinematics shared by the threads of the likelihood and one parallel launch per call.
"""
from __future__ import annotations

import time

import numpy as np
from numba import prange

from .._jit import pjit
from ..body.kinematics import _as_poses, _pose_cones_valid, kinematic_tables, pose_cones_validity
from ..vision.likelihood import (CHUNK, chunk_scratch, invalid_particle, kernel_inputs, parallel_chunks,
                                 score_particle, weighted_terms)


@pjit
def pose_likelihood_kernel(poses, offsets, parent, dof_start, dof_count, dof_axis, seg_frame, seg_vec, seg_u, seg_v,
                           lower, upper, pairs, min_dist, radii, cams, H, W, fbits, f_count, cost, cosp, sinp, cosq,
                           sinq, small_px, K, weights, inv_s2, need_sil, need_edge, valid, energies, logp):
    """Score poses (P,40) in all cameras → valid (P,), energies (P,C,3), logp (P,).

    The body tables are those of :func:`fasttrack.body.kinematics.kinematic_tables`, the rest the
    inputs of :func:`fasttrack.vision.likelihood.likelihood_kernel`. Parallel over chunks of CHUNK
    poses; each chunk owns its FK scratch, one pose's cones and the likelihood scratch.
    """
    P = poses.shape[0]
    S = seg_frame.shape[0]
    F = parent.shape[0]
    M = max(cosp.shape[0], cosq.shape[0])
    for ch in prange((P + CHUNK - 1) // CHUNK):
        scratch = chunk_scratch(S, M, K, H, W)
        R = np.empty((F, 3, 3))
        t = np.empty((F, 3))
        rel = np.empty((3, 3))
        cp = np.empty((S, 4, 3))
        for p in range(ch * CHUNK, min(P, (ch + 1) * CHUNK)):
            ok = _pose_cones_valid(poses[p], offsets, parent, dof_start, dof_count, dof_axis, seg_frame, seg_vec,
                                   seg_u, seg_v, lower, upper, pairs, min_dist, R, t, rel, cp)
            valid[p] = ok
            if not ok:
                invalid_particle(energies, logp, p)
                continue
            total = score_particle(cp, radii, cams, H, W, fbits, f_count, cost, cosp, sinp, cosq, sinq, small_px, K,
                                   weights, need_sil, need_edge, scratch, energies, p)
            logp[p] = -inv_s2 * total


def pose_likelihood(poses, body, obs, settings, valid_out: np.ndarray | None = None,
                    energies_out: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(log p (P,), valid (P,), energies (P, C, 3)) of poses (P, 40) in one kernel (module docstring).

    Terms with weight 0 are not computed (their energies are then 1, or ½ for E_bi with |F| = 0);
    ``valid_out`` / ``energies_out``: optional buffers of exactly those shapes and dtypes, reused.
    """
    x, _ = _as_poses(poses)
    P = x.shape[0]
    kin = kernel_inputs(obs, settings)
    C = kin.cams.shape[0]
    v = valid_out
    if v is None or v.shape != (P,) or v.dtype != np.bool_:
        v = np.empty(P, dtype=np.bool_)
    e = energies_out
    if e is None or e.shape != (P, C, 3) or e.dtype != np.float64 or not e.flags.c_contiguous:
        e = np.empty((P, C, 3))
    logp = np.empty(P)
    radii = np.ascontiguousarray(body.radii, dtype=np.float64)
    with parallel_chunks():
        pose_likelihood_kernel(x, *kinematic_tables(body), radii, kin.cams, kin.H, kin.W, kin.fbits, kin.f_count,
                               kin.cost, kin.cosp, kin.sinp, kin.cosq, kin.sinq, kin.small_px, kin.K, kin.weights,
                               kin.inv_s2, *weighted_terms(settings), v, e, logp)
    return logp, v, e


class PoseLikelihood:
    """log p(y | x) of poses for one body and likelihood settings, with reused buffers and stage timings.

    ``score(poses, obs)`` = :func:`pose_likelihood` (``fused``, the default) or, as two passes,
    :func:`pose_cones_validity` then ``vision.likelihood.log_likelihood`` (same numbers); ``seconds``
    accumulates wall time under "likelihood" (the fused kernel, or the image kernel) and
    "kinematics" (FK + cones + validity when not fused; 0 when fused). ``parallel_kinematics`` picks
    the FK driver of the two-pass form (None: by P). Not thread-safe (one per job).
    """

    def __init__(self, body, settings, parallel_kinematics: bool | None = None, fused: bool = True):
        self.body = body
        self.settings = settings
        self.parallel = parallel_kinematics
        self.fused = bool(fused)
        self.seconds = {"kinematics": 0.0, "likelihood": 0.0}
        #: the clock of ``seconds`` (time.thread_time gives CPU seconds of this thread)
        self.clock = time.perf_counter
        self.calls = 0
        self._cones = None
        self._valid = None
        self._energies = None

    def score(self, poses, obs) -> np.ndarray:
        clock = self.clock
        t0 = clock()
        if self.fused:
            out, self._valid, self._energies = pose_likelihood(poses, self.body, obs, self.settings, self._valid,
                                                               self._energies)
            t1 = t0
        else:
            from ..vision.likelihood import log_likelihood
            c, v = pose_cones_validity(poses, self.body, self._cones, self._valid, self.parallel)
            self._cones, self._valid = c, v
            t1 = clock()
            out = log_likelihood(c, self.body.radii, v, obs, self.settings)
        t2 = clock()
        self.seconds["kinematics"] += t1 - t0
        self.seconds["likelihood"] += t2 - t1
        self.calls += 1
        return out

    def bind(self, obs):
        """The likelihood callable ``loglik(poses) -> (P,)`` of one frame (what a filter takes)."""
        return lambda poses: self.score(poses, obs)
