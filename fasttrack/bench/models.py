"""Speed of the motion-model kernels: CD-M training (cases/s) and predictive sampling (ms/frame).

Training: one CD-10 mini-batch step (:func:`~fasttrack.models.train.train_step`: statistics,
gradients, update) at D = 40, H = 100, batch 100, orders N = 1 and 6, K = 1, 2, 10 — the fused Numba
kernel and the NumPy/BLAS path, and the plain per-window NumPy reference (:mod:`fasttrack.models.naive`,
timed on one batch). Prediction: one frame of P = 1000 particles, G = 100 Gibbs alternations, K = 1
and 10 — the kernel in float64 (the default) and float32, and the reference (timed on a few particles
and scaled to P); then how far float32 samples are from float64 ones drawn with the same random
numbers: the share of particles whose every decision agreed (``same``: final samples within 1e-4),
the largest |Δx| among those, and over all particles.

Speeds are medians of wall-clock time over ``--repeats`` with all Numba threads; the ``1T cpu``
columns are the process CPU time on one Numba thread (minimum over the repeats), which other load on
the machine affects much less. Ratios are to the reference measured in the same process.
"""
from __future__ import annotations

import os

import numba
import numpy as np

from . import cpu_one_thread, median_seconds
from .._jit import threading_line
from ..models import kernels as kn, naive, train as tr
from ..models.params import init_params
from ..models.predict import predict_keys
from ..models.settings import ModelSettings

D, H = 40, 100
#: float32 and float64 samples of one particle "agree" (every decision the same) within this
SAME_TOL = 1e-4


def _model(K, N, rng, scale=0.05):
    p = init_params(K, D, H, N, rng, scale)
    p.Dh[:] = 0.1 * rng.standard_normal(p.Dh.shape)
    return p


def _train_rates(K, N, repeats, n_cases, rng):
    p = _model(K, N, rng)
    v = p.zeros_like()
    X = rng.standard_normal((n_cases, D))
    Hh = rng.standard_normal((n_cases, N * D))
    lab = np.full(n_cases, -1, dtype=np.int64)
    out = {}
    for kernel in ("fused", "blas"):
        s = ModelSettings(components=K, order=N, kernel=kernel)

        def epoch():
            for b in range(0, n_cases, s.batch):
                tr.train_step(p, v, X[b:b + s.batch], Hh[b:b + s.batch], lab[b:b + s.batch], rng, s, s.momentum)
        out[kernel] = n_cases / median_seconds(epoch, max(repeats, 1))
        out[kernel + "_cpu1"] = n_cases / cpu_one_thread(epoch, repeats)
    s = ModelSettings(components=K, order=N)
    B = 100 if K == 1 else 20

    def reference():
        keys = tr.draw_keys(rng, B)
        uq, uh = kn.step_uniforms(keys, s.cd_steps + 1, H)
        st = naive.cd_statistics(p, X[:B], Hh[:B], lab[:B], uq, uh, s.cd_steps, s.tau)
        g = naive.gradients(p, X[:B], Hh[:B], *st)
        naive.momentum_update(p, v, g, B, s.lr, s.lr_A, s.momentum, s.weight_decay)
    out["naive"] = B / median_seconds(reference, max(1, repeats // 2))
    return out


def _predict_inputs(K, P, rng):
    """(model, histories (P, D), keys (P,)) of the prediction rows."""
    return (_model(K, 1, rng, scale=0.1), rng.standard_normal((P, D)),
            rng.integers(0, 2 ** 64, size=P, dtype=np.uint64))


def _predict_times(K, repeats, P, G, rng):
    p, hist, keys = _predict_inputs(K, P, rng)
    out = {}
    for prec in ("float64", "float32"):
        out[prec] = median_seconds(lambda: predict_keys(p, hist, G, 1.0, keys, prec), max(repeats, 1))
        out[prec + "_cpu1"] = cpu_one_thread(lambda: predict_keys(p, hist, G, 1.0, keys, prec), repeats)
    Pn = 4 if K == 10 else 10
    uq, uh = kn.step_uniforms(keys[:Pn], G, H)
    out["naive"] = median_seconds(lambda: naive.predict(p, hist[:Pn], G, 1.0, uq, uh), 1) * P / Pn
    (x64, k64), (x32, k32) = (predict_keys(p, hist, G, 1.0, keys, prec) for prec in ("float64", "float32"))
    dx = np.max(np.abs(x64 - x32), axis=1)
    same = (k64 == k32) & (dx < SAME_TOL)
    out["same"] = float(np.mean(same))
    out["dx_same"] = float(dx[same].max()) if same.any() else float("nan")
    out["dx_all"] = float(dx.max())
    return out


def _held_times(K, repeats, P, G, rng):
    """float32 prediction with the component drawn at every step and once (held), interleaved."""
    p, hist, keys = _predict_inputs(K, P, rng)
    out = {}
    for draw in ("step", "once"):
        def call(draw=draw):
            return predict_keys(p, hist, G, 1.0, keys, "float32", 0.0, False, draw)
        out[draw] = median_seconds(call, max(repeats, 1))
        out[draw + "_cpu1"] = cpu_one_thread(call, repeats)
    return out


def run(args) -> None:
    repeats = int(getattr(args, "repeats", 5) or 5)
    quick = bool(getattr(args, "quick", False))
    rng = np.random.default_rng(0)
    print(f"# threads {numba.get_num_threads()}, D={D}, H={H}; medians of {repeats} repeats (wall clock); "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    print("\n## CD-10 training, batch 100: cases/s (ratio to the per-window NumPy reference); "
          "1T cpu: cases per CPU second on one thread")
    print(f"{'K':>3} {'N':>2} {'fused':>10} {'blas':>10} {'naive':>8} {'fused/naive':>12} {'blas/naive':>11}"
          f" {'fused/blas':>11} {'fused 1T cpu':>13} {'blas 1T cpu':>12}")
    n_cases = 500 if quick else 2000
    for N in ((1,) if quick else (1, 6)):
        for K in (1, 2, 10):
            r = _train_rates(K, N, repeats, n_cases, rng)
            print(f"{K:>3} {N:>2} {r['fused']:>10,.0f} {r['blas']:>10,.0f} {r['naive']:>8,.0f} "
                  f"{r['fused'] / r['naive']:>12.0f} {r['blas'] / r['naive']:>11.0f} {r['fused'] / r['blas']:>11.2f}"
                  f" {r['fused_cpu1']:>13,.0f} {r['blas_cpu1']:>12,.0f}", flush=True)
    P, G = (200, 20) if quick else (1000, 100)
    print(f"\n## predictive sampling, P={P}, G={G}, N=1: ms/frame (ratio to the NumPy reference); 1T cpu: CPU ms "
          f"on one thread; float32 against float64 on the same random numbers: same = share of particles with "
          f"every decision equal, |dx| = max |x32 - x64| over those / over all")
    print(f"{'K':>3} {'float64':>9} {'float32':>9} {'f64 1T cpu':>11} {'f32 1T cpu':>11} {'naive':>8} "
          f"{'f64/naive':>10} {'f32/naive':>10} {'f64/f32':>8} {'same':>6} {'|dx| same':>10} {'|dx| all':>9}")
    for K in (1, 10):
        t = _predict_times(K, repeats, P, G, rng)
        print(f"{K:>3} {t['float64'] * 1e3:>9.1f} {t['float32'] * 1e3:>9.1f} {t['float64_cpu1'] * 1e3:>11.1f} "
              f"{t['float32_cpu1'] * 1e3:>11.1f} {t['naive'] * 1e3:>8.0f} {t['naive'] / t['float64']:>10.0f} "
              f"{t['naive'] / t['float32']:>10.0f} {t['float64'] / t['float32']:>8.2f} {t['same']:>6.3f} "
              f"{t['dx_same']:>10.1e} {t['dx_all']:>9.2g}", flush=True)
    print(f"\n## the same, K=10, float32, the component drawn at every step (the default) / once and held "
          f"(model.component_draw: once, an option): ms/frame, 1T cpu, and the ratio")
    print(f"{'K':>3} {'step':>9} {'once':>9} {'step 1T cpu':>12} {'once 1T cpu':>12} {'step/once':>10}")
    t = _held_times(10, repeats, P, G, rng)
    print(f"{10:>3} {t['step'] * 1e3:>9.1f} {t['once'] * 1e3:>9.1f} {t['step_cpu1'] * 1e3:>12.1f} "
          f"{t['once_cpu1'] * 1e3:>12.1f} {t['step'] / t['once']:>10.2f}", flush=True)
    print(f"\n# load average {os.getloadavg()[0]:.1f}; {threading_line()}")
