"""Where the automatic start's error goes (issue 19): per marker, root position, heading and joint angles.

    python tools/start_decomp.py TRUTH_RUN CONFIG [--search KEY=VALUE ...] [--seed N]

TRUTH_RUN is a studio run's output folder (its ``take/truth.h5`` is the truth); CONFIG tracks a copy
of that take from ``tracker.init: search`` (as tools/nogt_study.py). The body is the config's as
configured (``--search`` overrides do not re-fit an estimated body: the kept estimate of the config
without them is used). The search is run stage by stage as fasttrack.tracking.initial.search_start
does (the same generator as fasttrack.experiment.runner.run_search), and printed:

* the 15-marker error of frame 0's refined pose (step 4-5), of the backward and forward passes over
  the window (step 6), and of the start rows (smoothed);
* the start's error with parts of the pose replaced by the truth's (the root's x, y; z; yaw;
  pitch, roll; all six; the joint angles by limb), at frames 0-1 and over the window's backward
  estimates: what each part costs;
* the root's offset from the truth's in the truth's heading frame (along, lateral; mm) and the
  yaw error, per stage;
* the per-marker error of the start;
* log p(y | x) of the start and of the truth on the body (when the truth's pose scores better, the
  search did not find the likelihood's optimum; when worse, the likelihood itself prefers the error).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import yaml

from fasttrack.body.kinematics import pose_markers
from fasttrack.body.model import MARKERS, ROOT_YAW
from fasttrack.config import load_config
from fasttrack.experiment import artefacts
from fasttrack.experiment.body import job_body
from fasttrack.experiment.runner import SEARCH_STREAM
from fasttrack.experiment.takes import load_take, take_dir
from fasttrack.tracking import initial
from fasttrack.tracking.scoring import PoseLikelihood
from fasttrack.vision.observe import StoredObservations

GROUPS = {
    "root x,y": [0, 1],
    "root z": [2],
    "root yaw": [ROOT_YAW],
    "root pitch,roll": [4, 5],
    "root (all 6)": list(range(6)),
    "torso+neck": list(range(6, 12)),
    "left arm": list(range(12, 20)),
    "right arm": list(range(20, 28)),
    "legs": list(range(28, 40)),
    "joints (all 34)": list(range(6, 40)),
}


def err(poses, body, markers):
    """Mean 15-marker error per row (mm)."""
    return np.linalg.norm(pose_markers(poses, body) - markers, axis=-1).mean(axis=1)


def wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def root_offset(poses, truth):
    """(along, lateral) mm of the root's (x, y) from the truth's, in the truth's heading frame; yaw error deg."""
    d = poses[:, :2] - truth[:, :2]
    c, s = np.cos(truth[:, ROOT_YAW]), np.sin(truth[:, ROOT_YAW])
    along = d[:, 0] * c + d[:, 1] * s
    lat = -d[:, 0] * s + d[:, 1] * c
    return along, lat, np.degrees(wrap(poses[:, ROOT_YAW] - truth[:, ROOT_YAW]))


def main(argv):
    ap = argparse.ArgumentParser()
    ap.add_argument("truth_run")
    ap.add_argument("config")
    ap.add_argument("--search", action="append", default=[], help="tracker.search KEY=VALUE override")
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--save", default=None, help="write the stages' poses and the truth's to this .npz")
    a = ap.parse_args(argv)
    truth = load_take(Path(a.truth_run) / "take")
    cfg0 = load_config(a.config)
    over = {"tracker": {"search": {k: yaml.safe_load(v) for k, v in (s.split("=", 1) for s in a.search)}}}
    if a.seed is not None:
        over["seed"] = a.seed
    cfg = load_config(a.config, over)
    artefacts.prepare(cfg0)
    take = load_take(take_dir(cfg0))
    body, fitted = job_body(cfg0, take)
    obs = StoredObservations(artefacts.observations_path(cfg0), take.cameras, take.names)
    t = cfg.tracker
    s = t.search
    F = max(1, min(int(s.frames), obs.n_frames))
    lik = PoseLikelihood(body, cfg.likelihood)
    rng = np.random.default_rng([int(cfg.seed), SEARCH_STREAM])
    TP = np.asarray(truth.poses, dtype=np.float64)
    M = np.asarray(truth.markers, dtype=np.float64)
    floor = err(TP[:F], body, M[:F])
    print(f"body: {'estimated' if fitted else 'given'}, height {body.height:.0f} mm; true poses on it: "
          f"frames 0-1 {floor[:2].mean():.1f} mm, window {floor.mean():.1f} mm")
    if a.search:
        print("search overrides:", ", ".join(a.search))

    # the stages of search_start (the same generator as the runner's run_search)
    res = initial.search_start(obs, body, lik.bind, s, t.particles, rng, t.diffusion.std(), t.annealing.survival,
                               t.annealing.shrink)
    frame0, est, fwd, start = res.first, res.estimates, res.forward, res.poses
    print(f"start: {res.describe()}")
    if a.save:
        np.savez(a.save, first=frame0, backward=est, forward=fwd, start=start, truth=TP[:F], markers=M[:F],
                 travel=res.travel)
    print("\n== stage errors (15 markers, mm)")
    print(f"frame-0 refined pose (steps 4-5): {err(frame0[None], body, M[:1])[0]:.1f}")
    eb = err(est, body, M[:F])
    print(f"backward pass: frames 0/1 {eb[0]:.1f} / {eb[1]:.1f}, window mean {eb.mean():.1f}, "
          f"last {eb[-1]:.1f}")
    ef = err(fwd[1:], body, M[1:F])
    print(f"forward pass: frame 1 {ef[0]:.1f}, window mean {ef.mean():.1f}, last {ef[-1]:.1f}")
    es = err(start, body, M[:2])
    print(f"start rows: {es[0]:.1f} / {es[1]:.1f} (mean {es.mean():.1f})")
    vel = res.travel if initial.decisive_travel(res.travel, F, s.travel) else None
    for name, kw in (("line through the mean", {}), ("anchored at row 0", {"anchor": True})):
        e2 = err(initial.smooth_start(est, velocity=vel, **kw), body, M[:2])
        print(f"  rows smoothed, {name}: {e2[0]:.1f} / {e2[1]:.1f} (mean {e2.mean():.1f})")

    print("\n== root offset from the truth's, in its heading frame: along / lateral mm, yaw deg (mean over rows)")
    for name, P, T in (("frame-0 pose", frame0[None], TP[:1]), ("backward window", est, TP[:F]),
                       ("forward window", fwd[1:], TP[1:F]), ("start rows", start, TP[:2])):
        al, la, yw = root_offset(P, T)
        dz = P[:, 2] - T[:, 2]
        print(f"{name:16s} along {al.mean():+6.1f} lateral {la.mean():+6.1f} z {dz.mean():+6.1f} "
              f"yaw {yw.mean():+5.1f}  (per-frame along std {al.std():.1f})")
    al, la, _ = root_offset(est, TP[:F])
    alf, laf, _ = root_offset(fwd[1:], TP[1:F])
    print("backward along per frame:", " ".join(f"{x:+.0f}" for x in al))
    print("forward  along per frame:", " ".join(f"{x:+.0f}" for x in alf))

    print("\n== the start with parts replaced by the truth's (mm; frames 0-1 mean | backward window mean)")
    base_s, base_w = es.mean(), eb.mean()
    print(f"{'none':18s} {base_s:6.1f} | {base_w:6.1f}")
    for name, idx in GROUPS.items():
        S = start.copy()
        S[:, idx] = TP[:2, idx]
        W = est.copy()
        W[:, idx] = TP[:F, idx]
        e1, e2 = err(S, body, M[:2]).mean(), err(W, body, M[:F]).mean()
        print(f"{name:18s} {e1:6.1f} | {e2:6.1f}   (gain {base_s - e1:+5.1f} | {base_w - e2:+5.1f})")
    print("\n== cumulative, in the kinematic order (frames 0-1 | window)")
    S, W = start.copy(), est.copy()
    for name in ("root (all 6)", "torso+neck", "left arm", "right arm", "legs"):
        idx = GROUPS[name]
        S[:, idx] = TP[:2, idx]
        W[:, idx] = TP[:F, idx]
        print(f"+ {name:16s} {err(S, body, M[:2]).mean():6.1f} | {err(W, body, M[:F]).mean():6.1f}")
    print("\n== aligned to the truth's markers (frames 0-1 | window): translation only; rigid (rotation too)")
    for name, P, MM in (("start rows", start, M[:2]), ("backward window", est, M[:F])):
        A = pose_markers(P, body)
        et, er = [], []
        for a, m in zip(A, MM):
            d = a - a.mean(0) + m.mean(0)
            et.append(np.linalg.norm(d - m, axis=-1).mean())
            U, _, Vt = np.linalg.svd((a - a.mean(0)).T @ (m - m.mean(0)))
            D = np.diag([1, 1, np.sign(np.linalg.det(U @ Vt))])
            R = U @ D @ Vt
            er.append(np.linalg.norm((a - a.mean(0)) @ R + m.mean(0) - m, axis=-1).mean())
        print(f"{name:16s} none {err(P, body, MM).mean():6.1f}, translation {np.mean(et):6.1f}, rigid {np.mean(er):6.1f}")
    print("\n== the legs exchanged (left <-> right angles): error and log-likelihood, frames 0-1")
    Sw = start.copy()
    L, R_ = list(range(28, 34)), list(range(34, 40))
    Sw[:, L], Sw[:, R_] = start[:, R_], start[:, L]
    # the hip x/z and knee z mirror in sign between the sides
    for a, b in ((29, 35), (30, 36), (32, 38)):
        Sw[:, a], Sw[:, b] = -start[:, b], -start[:, a]
    print(f"exchanged: {err(Sw, body, M[:2]).mean():.1f} mm, log-likelihood "
          f"{np.mean([float(lik.score(Sw[r:r + 1], obs[r])[0]) for r in range(2)]):.2f} vs the start "
          f"{np.mean([float(lik.score(start[r:r + 1], obs[r])[0]) for r in range(2)]):.2f}")
    print("\n== angles of frame 0 (deg): start, truth, difference; window mean |difference| of the backward pass")
    from fasttrack.body.model import DOF
    for k in range(3, 40):
        d = np.degrees(wrap(est[:, k] - TP[:F, k]))
        print(f"{DOF[k].name:14s} {np.degrees(start[0, k]):7.1f} {np.degrees(TP[0, k]):7.1f} "
              f"{np.degrees(wrap(start[0, k] - TP[0, k])):+7.1f}   {np.abs(d).mean():5.1f}")
    print("\n== per marker (start rows mean; with the truth's root; backward window mean)")
    Sroot = start.copy()
    Sroot[:, :6] = TP[:2, :6]
    pm = np.linalg.norm(pose_markers(start, body) - M[:2], axis=-1).mean(axis=0)
    pr = np.linalg.norm(pose_markers(Sroot, body) - M[:2], axis=-1).mean(axis=0)
    pw = np.linalg.norm(pose_markers(est, body) - M[:F], axis=-1).mean(axis=0)
    pf = np.linalg.norm(pose_markers(TP[:F], body) - M[:F], axis=-1).mean(axis=0)
    for k, n in enumerate(MARKERS):
        print(f"{n:12s} {pm[k]:6.1f}  {pr[k]:6.1f}  {pw[k]:6.1f}   (true pose on body {pf[k]:5.1f})")

    print("\n== log-likelihood on the body: start vs truth (frames 0, 1) and the window's mean")
    for r in range(2):
        ls = float(lik.score(start[r:r + 1], obs[r])[0])
        lt = float(lik.score(TP[r:r + 1], obs[r])[0])
        S = start[r:r + 1].copy()
        S[:, :6] = TP[r:r + 1, :6]
        lr = float(lik.score(S, obs[r])[0])
        J = start[r:r + 1].copy()
        J[:, 6:] = TP[r:r + 1, 6:]
        lj = float(lik.score(J, obs[r])[0])
        print(f"frame {r}: start {ls:.2f}, truth {lt:.2f}, start with the truth's root {lr:.2f}, "
              f"start with the truth's joints {lj:.2f}")
    lw = np.array([float(lik.score(est[k:k + 1], obs[k])[0]) for k in range(F)])
    lt = np.array([float(lik.score(TP[k:k + 1], obs[k])[0]) for k in range(F)])
    print(f"window: backward estimates {lw.mean():.2f}, truth {lt.mean():.2f} "
          f"(truth better on {int((lt > lw).sum())} of {F} frames)")
    obs.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
