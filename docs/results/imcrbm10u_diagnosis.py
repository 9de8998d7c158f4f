"""Figure for docs/RESULTS.md §5: why the 200-epoch imCRBM-10U is lost at frame 1 (transition_60 priors).

Usage: python docs/results/imcrbm10u_diagnosis.py TAKE_FOLDER OUT.png NAME=MODEL.h5 [NAME=MODEL.h5 ...]
Left: reconstruction error per epoch. Right: one-step predictive samples from the TRUE history on the
take (every 4th frame, 100 samples, G = 100, tau = 1 and 100): mean 15-marker error of the samples and
their spread (mean distance of a sample's markers to the samples' mean), mm.
"""
import sys

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from fasttrack.body.kinematics import pose_markers
from fasttrack.models.io import load_model
from fasttrack.models.predict import predict
from fasttrack.motion.representation import step_from_invariant, to_invariant
from fasttrack.studio.take import load_take_folder


def one_step(model, poses, body, tau, S=100, seed=0):
    inv = to_invariant(poses)
    z = model.normalizer.encode(inv)
    rows = np.arange(0, len(inv) - 1, 4)
    xz, _ = predict(model, np.repeat(z[rows], S, 0), 100, tau, np.random.default_rng(seed))
    pred = step_from_invariant(model.normalizer.decode(xz), np.repeat(poses[rows + 1], S, 0))
    mk = pose_markers(pred, body).reshape(len(rows), S, 15, 3)
    tm = pose_markers(poses[rows + 2], body)
    err = np.linalg.norm(mk - tm[:, None], axis=-1).mean(-1).mean()
    spread = np.linalg.norm(mk - mk.mean(1, keepdims=True), axis=-1).mean()
    return err, spread


def main(take_dir, out, specs):
    take = load_take_folder(take_dir)
    poses, body = take.truth.poses, take.truth.body
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    labels, errs, spreads = [], [], []
    for spec in specs:
        name, path = spec.split("=", 1)
        m = load_model(path)
        a.plot(np.arange(1, len(m.recon) + 1), m.recon, label=name)
        for tau in (1.0, 100.0):
            e, s = one_step(m, poses, body, tau)
            labels.append(f"{name}\nτ={tau:g}")
            errs.append(e)
            spreads.append(s)
            print(f"{name:28s} tau={tau:5g}  sample error {e:6.1f} mm  spread {s:5.1f} mm")
    a.set_xlabel("epoch")
    a.set_ylabel("reconstruction error Σ‖x⁺−x⁻‖² per window")
    a.set_yscale("log")
    a.legend(fontsize=8)
    x = np.arange(len(labels))
    b.bar(x - 0.2, errs, 0.4, label="one-step sample error")
    b.bar(x + 0.2, spreads, 0.4, label="predictive spread")
    b.set_xticks(x)
    b.set_xticklabels(labels, fontsize=6)
    b.set_ylabel("mm (15 markers)")
    b.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], sys.argv[3:])
