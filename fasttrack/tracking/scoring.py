"""The tracker's pose likelihood: one fused FK + cones + validity pass, then the image likelihood.

Poses x (P, 40) → cones (P, 15, 4, 3) and ``valid`` (P,) by
:func:`fasttrack.body.kinematics.pose_cones_validity` (one pass, reused buffers) → log p(y | x) (P,)
by :func:`fasttrack.vision.likelihood.log_likelihood` (−inf where invalid), with the wall time of
each stage recorded.
"""
from __future__ import annotations

import time

from ..body.kinematics import pose_cones_validity


class PoseLikelihood:
    """log p(y | x) of poses for one body and likelihood settings, with reused buffers and stage timings.

    ``score(poses, obs)`` = :func:`pose_cones_validity` then ``vision.likelihood.log_likelihood``;
    ``seconds`` accumulates wall time under "kinematics" (FK + cones + validity) and
    "likelihood" (the image kernel). ``parallel_kinematics`` picks the FK driver (None: by P).
    Not thread-safe (one per job).
    """

    def __init__(self, body, settings, parallel_kinematics: bool | None = None):
        self.body = body
        self.settings = settings
        self.parallel = parallel_kinematics
        self.seconds = {"kinematics": 0.0, "likelihood": 0.0}
        #: the clock of ``seconds`` (time.thread_time gives CPU seconds of this thread)
        self.clock = time.perf_counter
        self.calls = 0
        self._cones = None
        self._valid = None

    def score(self, poses, obs) -> np.ndarray:
        from ..vision.likelihood import log_likelihood
        clock = self.clock
        t0 = clock()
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
