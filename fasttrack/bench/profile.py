"""``fasttrack bench track --profile``: the per-stage breakdown of a tracked frame.

The stages (:data:`PROFILE_STAGES`): prediction, FK + cones + validity as a pass of its own, the image
kernel split into outlines, raster and chamfer by extra calls on the frame's cones (raster = the
outlines-and-raster call − the outlines-only call, chamfer likewise; what the kernel took beyond their
sum is "likelihood, other"), β, resampling and the rest; medians over the frames at all threads and
at one (the rows of :mod:`fasttrack.bench.track`, timed the same way).
"""
from __future__ import annotations

import time

import numba
import numpy as np

from .track import TwoPassLikelihood, _Row


def _image_split(scorer, obs) -> dict:
    """Seconds of the image kernel's outlines, raster and chamfer on the scorer's last cones (see the
    module docstring), each the minimum of two calls."""
    from ..vision.likelihood import _run

    def t(sil, edge):
        best = np.inf
        for _ in range(2):
            t0 = time.perf_counter()
            _run(scorer._cones, scorer.body.radii, scorer._valid, obs, scorer.settings, need_sil=sil, need_edge=edge)
            best = min(best, time.perf_counter() - t0)
        return best
    outl = t(False, False)
    return {"outlines": outl, "raster": max(t(True, False) - outl, 0.0), "chamfer": max(t(False, True) - outl, 0.0)}


#: the stages of a profiled frame, in print order
PROFILE_STAGES = ("prediction", "FK + cones", "outlines", "raster", "chamfer", "likelihood, other", "beta",
                  "resampling", "rest")


class _StageClock:
    """Wall seconds spent in wrapped callables, counted once when they nest (resample calls the scheme)."""

    def __init__(self):
        self.seconds = {}
        self.depth = 0

    def wrap(self, name, fn):
        self.seconds.setdefault(name, 0.0)

        def timed(*a, **k):
            outer = self.depth == 0
            self.depth += 1
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                self.depth -= 1
                if outer:
                    self.seconds[name] += time.perf_counter() - t0
        return timed


class _ProfileRow(_Row):
    """A row whose every timed step also times the filter's β and resampling and splits its image
    kernel (:func:`_image_split`, scaled by the likelihood calls of the frame: one per annealing layer)."""

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self.clock = _StageClock()
        f = self.filt
        f.resample = self.clock.wrap("resampling", f.resample)
        f._resample = self.clock.wrap("resampling", f._resample)
        if hasattr(f, "_beta"):
            f._beta = self.clock.wrap("beta", f._beta)
        self.clock.seconds.setdefault("beta", 0.0)

    def profiled_step(self):
        before = dict(self.clock.seconds)
        calls = self.scorer.calls
        self.timed_step()
        r = self.rows[-1]
        own = {k: self.clock.seconds[k] - before.get(k, 0.0) for k in self.clock.seconds}
        n = self.scorer.calls - calls
        split = {k: n * v for k, v in _image_split(self.scorer, self.obs).items()}
        known = r["dynamics"] + r["kinem"] + r["lik"] + own["beta"] + own["resampling"]
        return {"prediction": r["dynamics"], "FK + cones": r["kinem"], **split,
                "likelihood, other": r["lik"] - sum(split.values()), "beta": own["beta"],
                "resampling": own["resampling"], "rest": r["total"] - known, "total": r["total"]}


def profile(args, rows_spec, body, x, P) -> None:
    """Print the per-stage breakdown of a tracked frame for each of ``rows_spec`` (name, make, obs,
    settings): ms per frame (medians over the frames) and share of the frame, at all threads and at one."""
    frames = max(3, int(getattr(args, "repeats", 5) or 5))
    made = []
    for i, (name, make, obs, settings) in enumerate(rows_spec):
        filt, timed = make()
        made.append(_ProfileRow(name, filt, TwoPassLikelihood(body, settings), timed, obs, x, P, seed=i))
    for r in made:
        r.step()                                             # warm-up / compile
        _image_split(r.scorer, r.obs)
    threads = numba.get_num_threads()
    results = {n: {r.name: [] for r in made} for n in (threads, 1)}
    for n in (threads, 1):
        numba.set_num_threads(n)
        try:
            for _ in range(frames):                          # interleaved: one frame of each row in turn
                for r in made:
                    results[n][r.name].append(r.profiled_step())
        finally:
            numba.set_num_threads(threads)
    print(f"per-stage breakdown of a tracked frame: ms per frame (share), medians over {frames} frames, "
          f"at {threads} threads and at 1; FK + cones as a pass of its own (the tracker does it inside the "
          f"likelihood kernel); the image kernel split by extra calls on the frame's cones")
    for r in made:
        print(f"\n{r.name}")
        print(f"  {'stage':20s} {f'{threads} threads':>16s} {'1 thread':>16s}")
        med = {n: {k: 1e3 * float(np.median([f[k] for f in results[n][r.name]])) for k in (*PROFILE_STAGES, "total")}
               for n in (threads, 1)}
        for k in (*PROFILE_STAGES, "total"):
            cells = []
            for n in (threads, 1):
                v, tot = med[n][k], med[n]["total"]
                cells.append(f"{v:8.1f} ({100 * v / tot:3.0f}%)" if k != "total" else f"{v:8.1f} {'':6s}")
            print(f"  {k:20s} {cells[0]:>16s} {cells[1]:>16s}")
        print(f"  {'frames/s':20s} {1e3 / med[threads]['total']:8.2f} {'':6s} {1e3 / med[1]['total']:8.2f}")
