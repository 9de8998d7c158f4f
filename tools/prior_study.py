"""The imCRBM study's per-row figures from a finished experiment (docs/RESULTS.md, the imCRBM study).

Usage: python tools/prior_study.py CONFIG [--methods a,b,...] [--samples 50] [--every 2] [--per-segment] [--out FILE.md]

For every method of CONFIG whose jobs are in its run folder (``fasttrack sweep CONFIG`` first) it prints
one Markdown row:

* the 15-marker error (mm, mean ± std over runs) over all tracked frames and over each activity
  segment of the take, the runs lost (error > evaluation.lost_mm for lost_frames frames) and the
  mean ESS;
* for a mixture prior, the posterior switch: the first frame of each later segment at which the mean
  (over runs) component posterior of that segment's label exceeds 0.5, as a lag in seconds from the
  segment's start (labelled priors only; "never" if it does not);
* for a labelled mixture, the **free-energy margin** at the truth: over each segment whose label is a
  component, the mean of min_{j≠k} F_j(x_t | h_t) − F_k(x_t | h_t) (k the segment's component; > 0: the
  right component has the lower free energy), at the true x_t and at x_{t−1} (where the Gibbs chain
  of a prediction starts), in nats;
* the **one-step prediction error from the true history**: for every ``--every``-th frame t of the
  take, ``--samples`` draws x_{t+1} ~ p(x | true x_t, …, x_{t−N+1}) with the method's own G, τ and
  prediction options (exactly the tracker's prior, without the Baseline fallback), decoded to the
  pose and scored by the 15-marker error against the truth at t+1; printed as the mean error and
  the predictive spread (mean distance of a sample's markers from the samples' mean), mm;
* with ``--per-segment``, the same one-step figures over each activity segment, beside the error of
  *holding* the last true pose (x_{t+1} := x_t, the zero-motion prediction), mm: where the hold is
  far below the prior's error (a person standing still), the prior predicts motion that is not there.

Writes nothing unless ``--out`` is given (then the table, atomically).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import h5py
import numpy as np

from fasttrack.body.kinematics import pose_markers
from fasttrack.config import load_config
from fasttrack.errors import InputError
from fasttrack.evaluation.metrics import lost_frame
from fasttrack.experiment.artefacts import method_models
from fasttrack.experiment.plan import methods_of
from fasttrack.experiment.runner import make_dynamics
from fasttrack.experiment.takes import load_take, take_dir
from fasttrack.io import write_text
from fasttrack.motion.representation import step_from_invariant, step_to_invariant


def read_results(path: Path) -> dict:
    """{method: [(errors (T,), ess (T,), posterior (T, K) or None), ...]} of results.h5 (all camera sets)."""
    out = {}
    with h5py.File(path, "r") as f:
        frames = f["frames"][...]
        for k in f.keys():
            g = f[k]
            if isinstance(g, h5py.Group) and "errors" in g:
                post = g["posterior"][...] if "posterior" in g else None
                out.setdefault(str(g.attrs["method"]), []).append((g["errors"][...], g["ess"][...], post))
    return frames, out


def one_step(dyn, poses, body, samples: int, every: int, seed: int = 0, span=None):
    """(mean 15-marker error, spread) mm of one-step samples from the true history (module docstring),
    over the frames t of ``span`` = (first, end) (default: the whole take) with t+1 in the take."""
    model = dyn.model
    N = int(model.order)
    a, b = span if span is not None else (0, len(poses))
    rows = np.arange(max(a, N), min(b, len(poses) - 1), every)
    if rows.size == 0:
        return float("nan"), float("nan")
    past = np.stack([poses[rows - k - 1] for k in range(N)], axis=1)          # (R, N, 40), newest first
    h = dyn.history(model, poses[rows], past)
    hS = np.repeat(h, samples, axis=0)
    z, _ = model.predict(hS, dyn.G, dyn.tau, np.random.default_rng(seed))
    pred = step_from_invariant(model.normalizer.decode(z), np.repeat(poses[rows], samples, axis=0))
    mk = pose_markers(pred, body).reshape(len(rows), samples, -1, 3)
    truth = pose_markers(poses[rows + 1], body)
    err = np.linalg.norm(mk - truth[:, None], axis=-1).mean()
    spread = np.linalg.norm(mk - mk.mean(axis=1, keepdims=True), axis=-1).mean()
    return float(err), float(spread)


def hold_error(poses, body, every: int, span) -> float:
    """Mean 15-marker error (mm) of predicting x_{t+1} := x_t over the frames t of ``span``."""
    rows = np.arange(max(span[0], 1), min(span[1], len(poses) - 1), every)
    if rows.size == 0:
        return float("nan")
    d = pose_markers(poses[rows + 1], body) - pose_markers(poses[rows], body)
    return float(np.linalg.norm(d, axis=-1).mean())


def free_energy_margins(dyn, poses, labels, segments):
    """'label +m_true / +m_start' per segment with a component label (module docstring), nats."""
    model = dyn.model
    N = int(model.order)
    out = []
    for label, a, b in segments:
        if label not in labels:
            continue
        k = labels.index(label)
        t = np.arange(max(a, N), min(b, len(poses) - 1))
        if t.size == 0:
            continue
        past = np.stack([poses[t - j - 1] for j in range(N)], axis=1)
        h = dyn.history(model, poses[t], past)                       # history ending at x_t
        x_next = model.normalizer.encode(step_to_invariant(poses[t + 1], poses[t]))   # z of x_t → x_{t+1}
        x_start = h[:, :model.dim]                                   # z of x_t: the chain's start
        m = []
        for x in (x_next, x_start):
            F = model.free_energy(x, h)                              # (n, K)
            other = np.delete(F, k, axis=1).min(axis=1)
            m.append(float(np.mean(other - F[:, k])))
        out.append(f"{label} {m[0]:+.0f}/{m[1]:+.0f}")
    return ", ".join(out) or "–"


def switch_lags(posterior_runs, labels, segments, fps: float):
    """'label +0.27 s' for every segment after the first whose label is a component of the prior."""
    post = np.mean(np.stack(posterior_runs), axis=0)                          # (T, K)
    out = []
    for label, a, b in segments[1:]:
        if label not in labels:
            continue
        k = labels.index(label)
        hit = np.flatnonzero(post[a:b, k] > 0.5)
        out.append(f"{label} {'never' if hit.size == 0 else f'{hit[0] / fps:+.2f} s'}")
    return ", ".join(out) or "–"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config")
    ap.add_argument("--methods", default="", help="comma-separated names (default: every method with results)")
    ap.add_argument("--samples", type=int, default=50)
    ap.add_argument("--every", type=int, default=2)
    ap.add_argument("--per-segment", action="store_true",
                    help="also the one-step error per segment, beside holding the last pose")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    try:
        cfg = load_config(a.config)
        res_path = Path(cfg.output) / "results.h5"
        if not res_path.is_file():
            raise InputError(f"{res_path}: no results; run `fasttrack sweep {a.config}` first")
        frames, results = read_results(res_path)
        take = load_take(take_dir(cfg))
        poses = np.asarray(take.truth.poses)
        body = take.truth.body
        f0 = int(frames[0])
        segs = [(str(l), max(int(s) - f0, 0), min(int(e) - f0, len(frames))) for l, s, e in take.segments]
        wanted = [m for m in a.methods.split(",") if m] or None
        ev = cfg.evaluation
        head = ("| method | " + " | ".join(l for l, _, _ in segs) +
                " | all | lost | ESS | switch | F margin true/start | one-step err / spread |")
        lines = [head, "|" + "---|" * (head.count("|") - 1)]
        for method in methods_of(cfg):
            if method.name not in results or (wanted and method.name not in wanted):
                continue
            runs = results[method.name]
            E = np.stack([r[0] for r in runs])
            fmt = lambda x: f"{x.mean():.1f} ± {x.std(ddof=1):.1f}" if len(x) > 1 else f"{x.mean():.1f}"
            parts = [fmt(E[:, s:e].mean(1)) for _, s, e in segs] + [fmt(E.mean(1))]
            lost = [lost_frame(e, ev.lost_mm, ev.lost_frames) for e in E]
            nl = sum(x is not None for x in lost)
            ess = np.mean([r[1].mean() for r in runs])
            switch, margin, step = "–", "–", "–"
            if method.dynamics == "model":
                dyn = make_dynamics(cfg, method, method_models(cfg, method))
                if dyn.model.components > 1 and runs[0][2] is not None:
                    switch = switch_lags([r[2] for r in runs], list(dyn.model.labels), segs, take.fps)
                if dyn.model.components > 1 and dyn.model.settings.labelled:
                    margin = free_energy_margins(dyn, poses, list(dyn.model.labels), segs)
                e1, sp = one_step(dyn, poses, body, a.samples, a.every)
                step = f"{e1:.1f} / {sp:.1f}"
                if a.per_segment:
                    per = []
                    for l, s0, e0 in take.segments:                  # take frames, as poses
                        s0, e0 = int(s0), int(e0)
                        es, ss = one_step(dyn, poses, body, a.samples, a.every, span=(s0, e0))
                        per.append(f"{l} {es:.1f} / {ss:.1f} (hold {hold_error(poses, body, a.every, (s0, e0)):.1f})")
                    step += "; " + ", ".join(per)
            lost_s = f"{nl}/{len(runs)}" + (f" ({min(x for x in lost if x is not None)})" if nl else "")
            name = method.name + (f" (τ {dyn.tau:.1f})" if method.tau_share is not None else "")
            lines.append(f"| {name} | " + " | ".join(parts) + f" | {lost_s} | {ess:.1f} | {switch} | {margin} | {step} |")
            print(lines[-1], flush=True)
        text = "\n".join(lines) + "\n"
        if a.out:
            write_text(Path(a.out), text)
        else:
            print("\n" + text)
        return 0
    except InputError as e:
        print(f"prior_study: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
