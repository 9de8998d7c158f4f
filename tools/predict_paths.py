"""Predictive sampling with the kernels' AVX-512 paths off and on, in interleaved process pairs.

    python tools/predict_paths.py [--rounds 3] [--repeats 15]

Each round runs two fresh processes (FASTTRACK_NUMBA_CACHE=0, one Numba thread): one with
``fasttrack.models.kernels.VECTOR_PATHS`` all off (the plain loops, compiled) and one with the
defaults, each printing the smallest CPU time of ``predict_keys`` at P=1000, G=100, D=40, H=100,
float32, K=1 and K=10 (the samples are the same bits either way; tests/test_predict_compact.py).
Printed: every pair, the medians and the median ratio off / on.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

CHILD = """
import sys, time, numpy as np, numba
sys.path.insert(0, {root!r})
from fasttrack.models import kernels as kn
if sys.argv[1] == 'off':
    kn.VECTOR_PATHS.update({{k: False for k in kn.VECTOR_PATHS}})
from fasttrack.models.predict import predict_keys
from fasttrack.bench.models import _model
numba.set_num_threads(1)
rng = np.random.default_rng(0)
out = []
for K in (1, 10):
    p = _model(K, 1, rng, scale=0.1)
    hist = rng.standard_normal((1000, 40))
    keys = rng.integers(0, 2 ** 64, size=1000, dtype=np.uint64)
    f = lambda: predict_keys(p, hist, 100, 1.0, keys, 'float32')
    f()
    best = 1e9
    for _ in range(int(sys.argv[2]) if K == 1 else max(3, int(sys.argv[2]) // 3)):
        t0 = time.process_time(); f(); best = min(best, time.process_time() - t0)
    out.append(1e3 * best)
print(*out)
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=15, help="calls per process at K=1 (a third at K=10)")
    a = ap.parse_args(argv)
    env = dict(os.environ, FASTTRACK_NUMBA_CACHE="0")
    code = CHILD.format(root=str(ROOT))
    res = {"off": [], "on": []}
    for r in range(a.rounds):
        for mode in ("off", "on"):
            out = subprocess.run([sys.executable, "-c", code, mode, str(a.repeats)], env=env, capture_output=True,
                                 text=True, check=True).stdout.split()
            res[mode].append([float(v) for v in out])
        (o1, o10), (n1, n10) = res["off"][-1], res["on"][-1]
        print(f"round {r + 1}: K=1 {o1:.1f} -> {n1:.1f} ms, K=10 {o10:.1f} -> {n10:.1f} ms (1-thread CPU, off -> on)",
              flush=True)
    off, on = np.array(res["off"]), np.array(res["on"])
    for i, K in enumerate((1, 10)):
        print(f"K={K}: median {np.median(off[:, i]):.1f} -> {np.median(on[:, i]):.1f} ms, "
              f"median ratio {np.median(off[:, i] / on[:, i]):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
