#!/usr/bin/env python
"""Evaluate CRBM and labelled imCRBM-2 motion models on CMU subject 35 walking / jogging.

Training takes (30 fps AMC, skeleton 35.asf): walks 35_01..35_16 and jogs 35_17, 35_19..35_26;
held out: walk 35_29 and jog 35_18. Both models are first order, H = 100, trained by CD-10 with
the paper's rates (``--epochs``, default the paper's 5000).

Reported on every held-out frame t (history = the true previous frames):

* one-step prediction error — the mean 15-marker distance (mm, the subject's own body, FK of the
  retargeted 40-DoF model) between the true pose p_t and a prediction decoded from p_{t−1}:
  ``sample``: each of S predictive samples (G Gibbs steps, τ = 1), averaged — the error of one
  tracker particle; ``mean``: the decoded mean of the S samples in invariant space;
  ``constant pose``: p̂_t = p_{t−1}; ``constant velocity``: the invariant frame repeated (v̂_t = v_{t−1}).
* component label accuracy of the imCRBM-2L — argmax_k p(q=k | x_t, h_t) at τ = 1 against the
  take's label, per frame, and the share of predictive samples drawn with the right component.

Usage: ``python tools/eval_models.py [--epochs 5000] [--out runs/eval_models] [--reuse]``.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fasttrack.body.kinematics import pose_markers  # noqa: E402
from fasttrack.schema import from_dict  # noqa: E402
from fasttrack.models.io import load_model, save_model  # noqa: E402
from fasttrack.models.predict import predict  # noqa: E402
from fasttrack.models.settings import ModelSettings  # noqa: E402
from fasttrack.models.train import train  # noqa: E402
from fasttrack.motion import datasets, windows  # noqa: E402
from fasttrack.motion.representation import step_from_invariant, to_invariant  # noqa: E402
from fasttrack.motion.settings import DataSettings  # noqa: E402

AMC = ROOT / "data/mocap/cmu/amc/35"
WALKS = [f"35_{i:02d}" for i in range(1, 17)]
JOGS = ["35_17"] + [f"35_{i:02d}" for i in range(19, 27)]
TEST = [("35_29", "walk"), ("35_18", "jog")]


def spec(name, label):
    return {"file": str(AMC / "30fps" / f"{name}.amc"), "skeleton": str(AMC / "35.asf"), "label": label}


def data_settings() -> DataSettings:
    return from_dict(DataSettings, {"fps": 30,
                                    "train": [spec(n, "walk") for n in WALKS] + [spec(n, "jog") for n in JOGS],
                                    "test": [spec(n, lab) for n, lab in TEST]})


def marker_error(poses_a, poses_b, body) -> np.ndarray:
    """Mean 15-marker distance (mm) per row."""
    return np.linalg.norm(pose_markers(poses_a, body) - pose_markers(poses_b, body), axis=-1).mean(axis=-1)


def evaluate(model, seqs, label_names, S: int, G: int, rng, precision: str = "float64") -> dict:
    N = model.order
    out = {}
    for seq in seqs:
        inv = to_invariant(seq.poses)                       # row r: step into pose r+1
        z = model.normalizer.encode(inv)
        X, H, _, ti = windows.windows([z], N)              # target row t, history rows t-1..t-N
        prev = seq.poses[ti]                                # p_{t} of the invariant row t is poses[t+1]
        truth = seq.poses[ti + 1]
        n = X.shape[0]
        hist = np.repeat(H, S, axis=0)
        t0 = time.perf_counter()
        xz, comp = predict(model, hist, G, 1.0, rng, precision)
        dt = time.perf_counter() - t0
        samples = step_from_invariant(model.normalizer.decode(xz), np.repeat(prev, S, axis=0))
        err_s = marker_error(samples, np.repeat(truth, S, axis=0), seq.body).reshape(n, S).mean(axis=1)
        mean_pose = step_from_invariant(model.normalizer.decode(xz.reshape(n, S, -1).mean(axis=1)), prev)
        err_m = marker_error(mean_pose, truth, seq.body)
        err_c = marker_error(prev, truth, seq.body)
        vel = step_from_invariant(inv[ti - 1], prev)        # repeat the last invariant frame
        err_v = marker_error(vel, truth, seq.body)
        r = {"frames": int(n), "sample_mm": float(err_s.mean()), "mean_mm": float(err_m.mean()),
             "constant_pose_mm": float(err_c.mean()), "constant_velocity_mm": float(err_v.mean()),
             "predict_ms_per_1000": float(dt / (n * S) * 1000 * 1e3)}
        if model.components > 1:
            k_true = label_names.index(seq.label)
            post = model.component_posterior(X, H, tau=1.0)
            r["posterior_accuracy"] = float(np.mean(np.argmax(post, axis=1) == k_true))
            r["sample_component_accuracy"] = float(np.mean(comp == k_true))
        out[seq.name] = r
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--epochs", type=int, default=5000)
    ap.add_argument("--samples", type=int, default=20, help="predictive samples per held-out frame")
    ap.add_argument("--gibbs", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(ROOT / "runs" / "eval_models"))
    ap.add_argument("--reuse", action="store_true", help="reuse models already in --out")
    ap.add_argument("--precision", default="float64", choices=("float64", "float32"), help="prediction kernel")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    data = data_settings()
    X, H, labels, names, norm = windows.training_set(data, 1)
    test = datasets.test_sequences(data)
    print(f"training windows: {X.shape[0]} ({dict(zip(names, np.bincount(labels)))}), "
          f"held out: {', '.join(f'{s.name} ({s.label}, {s.n_frames} frames)' for s in test)}", flush=True)
    results = {}
    for name, ms in (("crbm", ModelSettings(components=1, epochs=args.epochs)),
                     ("imcrbm2L", ModelSettings(components=2, labelled=True, epochs=args.epochs))):
        path = out / f"{name}.h5"
        if args.reuse and path.is_file():
            model = load_model(path)
        else:
            t0 = time.perf_counter()
            last = [0.0]

            def progress(info, name=name):
                if time.perf_counter() - last[0] > 10 or info.epoch == info.epochs:
                    last[0] = time.perf_counter()
                    print(f"  {name}: {info}", file=sys.stderr, flush=True)
            model = train(ms, X, H, labels, np.random.default_rng(args.seed), progress, label_names=names,
                          normalizer=norm)
            save_model(model, path)
            print(f"{name}: trained {args.epochs} epochs in {time.perf_counter() - t0:.0f} s, final recon "
                  f"{model.recon[-1]:.4g}", flush=True)
        results[name] = evaluate(model, test, list(model.labels), args.samples, args.gibbs,
                                 np.random.default_rng(args.seed + 1), args.precision)
    print(f"\none-step prediction error on held-out frames (mean 15-marker error, mm; S={args.samples}, "
          f"G={args.gibbs}, tau=1)")
    print(f"{'model':<10} {'take':<6} {'frames':>6} {'sample':>8} {'mean':>8} {'const pose':>11} {'const vel':>10}"
          f" {'post acc':>9} {'draw acc':>9}")
    for name, res in results.items():
        for take, r in res.items():
            acc = f"{r['posterior_accuracy']:>9.1%} {r['sample_component_accuracy']:>9.1%}" \
                if "posterior_accuracy" in r else f"{'':>9} {'':>9}"
            print(f"{name:<10} {take:<6} {r['frames']:>6} {r['sample_mm']:>8.1f} {r['mean_mm']:>8.1f} "
                  f"{r['constant_pose_mm']:>11.1f} {r['constant_velocity_mm']:>10.1f} {acc}")
    (out / "results.json").write_text(json.dumps({"epochs": args.epochs, "results": results}, indent=2))
    print(f"\n{out / 'results.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
