"""Speed alone and beside one competing CPU-bound process, per threading mode (FASTTRACK_THREADING).

    python tools/busy_machine.py [--modes omp-passive,workqueue,omp-spin] [--rounds 2] [--threads N]

For each round and each mode (in turn, so that a slow spell of the machine falls on every mode
alike) a fresh process with FASTTRACK_THREADING=MODE times the round-two figures in interleaved
rounds, alone and with :class:`fasttrack.bench.CompetingLoad` running: predictive sampling (P=1000,
G=100, K=1, float32), the quarter-resolution likelihood (1000 particles, 4 cameras), one frame of the
CRBM tracker (SIR, half resolution) and of the annealed filter (5 layers, quarter resolution), and
one pass of CD-10 training over 1000 cases (K=1, N=1). Printed: the median ms of each figure alone
and loaded over all rounds, and loaded / alone (the issue's bound: 2.5).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: the figures, in print order
FIGURES = ("predict K=1 f32", "likelihood 1/4", "CRBM SIR 1/2 frame", "APF-5 1/4 frame", "train 1000 cases")


def _figures():
    """name -> a callable of one figure's work (built and warmed)."""
    from fasttrack.bench import track as bt
    from fasttrack.bench.models import _model
    from fasttrack.models import train as tr
    from fasttrack.models.predict import predict_keys
    from fasttrack.models.settings import ModelSettings
    from fasttrack.tracking.dynamics import BaselineDynamics
    from fasttrack.tracking.filters import SIR, AnnealedPF
    from fasttrack.tracking.prior_dynamics import PriorDynamics
    from fasttrack.tracking.scoring import PoseLikelihood
    from fasttrack.tracking.settings import DiffusionSettings
    from fasttrack.vision.likelihood import log_likelihood
    from fasttrack.vision.settings import LikelihoodSettings
    from fasttrack.body import pose_cones
    from fasttrack.bench.vision import particle_cloud, scene
    from fasttrack.vision.naive import make_synthetic_observation
    rng = np.random.default_rng(0)
    P = 1000
    pm = _model(1, 1, rng, scale=0.1)
    hist = rng.standard_normal((P, 40))
    keys = rng.integers(0, 2 ** 64, size=P, dtype=np.uint64)
    body_v, pose_v, cams_v = scene()
    cones = pose_cones(particle_cloud(rng, pose_v, P), body_v)
    obs_v = make_synthetic_observation(pose_v, body_v, cams_v, 0.25)
    st = LikelihoodSettings()
    body, x, obs_half = bt._setup(P, 4, 0.5)
    _, _, obs_q = bt._setup(P, 4, 0.25)
    std = DiffusionSettings().std()
    pstd = DiffusionSettings(position=2.0, angle=0.01).std()
    model = bt._random_model(1, 1, rng)
    sir = SIR(bt._Timed(PriorDynamics(model, pstd, 100, 1.0)))
    apf = AnnealedPF(bt._Timed(BaselineDynamics(std)), layers=5)
    r_sir = bt._Row("sir", sir, PoseLikelihood(body, st), sir.dynamics, obs_half, x, P, seed=1)
    r_apf = bt._Row("apf", apf, PoseLikelihood(body, st), apf.dynamics, obs_q, x, P, seed=2)
    pt = _model(1, 1, rng)
    v = pt.zeros_like()
    X = rng.standard_normal((1000, 40))
    Hh = rng.standard_normal((1000, 40))
    lab = np.full(1000, -1, dtype=np.int64)
    s = ModelSettings(components=1, order=1)

    def train():
        for b in range(0, 1000, s.batch):
            tr.train_step(pt, v, X[b:b + s.batch], Hh[b:b + s.batch], lab[b:b + s.batch], rng, s, s.momentum)
    figs = dict(zip(FIGURES, (lambda: predict_keys(pm, hist, 100, 1.0, keys, "float32"),
                              lambda: log_likelihood(cones, body_v.radii, None, obs_v, st),
                              r_sir.step, r_apf.step, train)))
    for f in figs.values():
        f()
    return figs


def child(rounds: int, threads: int) -> dict:
    import numba

    from fasttrack._jit import threading_line
    from fasttrack.bench import CompetingLoad
    if threads:
        numba.set_num_threads(threads)
    figs = _figures()
    out = {n: {"alone": [], "loaded": []} for n in figs}
    for _ in range(rounds):
        for cond in ("alone", "loaded"):
            load = CompetingLoad() if cond == "loaded" else None
            if load:
                load.__enter__()
            try:
                for n, f in figs.items():
                    for _ in range(3):
                        t0 = time.perf_counter()
                        f()
                        out[n][cond].append(time.perf_counter() - t0)
            finally:
                if load:
                    load.__exit__(None, None, None)
    return {"line": threading_line(), "times": out}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modes", default="omp-passive,workqueue,omp-spin")
    ap.add_argument("--rounds", type=int, default=2, help="rounds of every mode (each a fresh process)")
    ap.add_argument("--inner", type=int, default=3, help="alone/loaded rounds inside each process")
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        print(json.dumps(child(a.inner, a.threads)))
        return 0
    modes = [m.strip() for m in a.modes.split(",") if m.strip()]
    times = {m: {n: {"alone": [], "loaded": []} for n in FIGURES} for m in modes}
    lines = {}
    for r in range(a.rounds):
        for m in modes:
            env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_THREADING_LAYER", "OMP_WAIT_POLICY")}
            env["FASTTRACK_THREADING"] = m
            res = subprocess.run([sys.executable, __file__, "--child", "--inner", str(a.inner), "--threads",
                                  str(a.threads)], env=env, capture_output=True, text=True)
            if res.returncode != 0:
                print(f"{m}: failed: {res.stderr.strip().splitlines()[-1:]}", file=sys.stderr)
                return 1
            data = json.loads(res.stdout.strip().splitlines()[-1])
            lines[m] = data["line"]
            for n in FIGURES:
                for cond in ("alone", "loaded"):
                    times[m][n][cond] += data["times"][n][cond]
            print(f"round {r + 1}, {m}: done (load average {os.getloadavg()[0]:.1f})", flush=True)
    print(f"\nmedians over {a.rounds} rounds x {a.inner} interleaved alone/loaded rounds x 3 calls; "
          f"{os.cpu_count()} CPUs")
    for m in modes:
        print(f"\n{lines[m]}")
        print(f"  {'figure':20s} {'alone ms':>10s} {'loaded ms':>10s} {'loaded/alone':>13s}")
        for n in FIGURES:
            al, lo = (1e3 * float(np.median(times[m][n][c])) for c in ("alone", "loaded"))
            print(f"  {n:20s} {al:10.1f} {lo:10.1f} {lo / al:13.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
