"""Tracking without ground truth (issue 19): the automatic start and the tracks after it, against the truth.

    python tools/nogt_study.py TRUTH_RUN CONFIG [--start-only]

TRUTH_RUN is the output folder of a studio run (its ``take/truth.h5`` is the truth); CONFIG tracks a
copy of that take without ``truth.h5`` (``data.take``), from ``tracker.init: search``. Prints the
15-marker error of the start (frames 0, 1) and, unless ``--start-only``, runs the config and prints
per job the mean error of the tracked frames, the error at the first and last frame and the lost
frames the job reports (``lost``), all against the truth of TRUTH_RUN. The body is the jobs' own
(fasttrack.experiment.body: estimated from the video where the take has no truth and no height is
given); with an estimated body it also prints the estimate against the truth's body: its stature
and the error of the true poses on it (the floor of the start's error).
"""
from __future__ import annotations

import sys
from pathlib import Path

import h5py
import numpy as np

from fasttrack.body.kinematics import pose_markers
from fasttrack.config import load_config
from fasttrack.experiment import artefacts
from fasttrack.experiment.runner import initial_poses, run_all
from fasttrack.body.model import stature
from fasttrack.experiment.body import job_body
from fasttrack.experiment.takes import load_take, take_dir
from fasttrack.vision.observe import StoredObservations


def main(argv):
    truth_run, config = Path(argv[0]), Path(argv[1])
    truth = load_take(truth_run / "take")
    markers = truth.markers
    cfg = load_config(config)
    artefacts.prepare(cfg)
    take = load_take(take_dir(cfg))
    body, fitted = job_body(cfg, take)
    floor = np.linalg.norm(pose_markers(truth.poses[:2], body) - markers[:2], axis=-1).mean()
    print(f"body: stature {stature(body):.0f} mm (truth {stature(truth.body):.0f} mm), "
          f"{'estimated' if fitted else 'given'}; the true poses of frames 0-1 on it: {floor:.1f} mm")
    obs = StoredObservations(artefacts.observations_path(cfg), take.cameras, take.names)
    poses, text, start = initial_poses(cfg, obs, None, body)
    obs.close()
    err = np.linalg.norm(pose_markers(poses, body) - markers[:len(poses)], axis=-1).mean(axis=1)
    print(f"start: {text}")
    print(f"start error (15 markers, mm): " + ", ".join(f"frame {t}: {e:.1f}" for t, e in enumerate(err)))
    if "--start-only" in argv:
        return 0
    run_all(cfg)
    rows = {}
    for p in sorted((Path(cfg.output) / "jobs").glob("*.h5")):
        with h5py.File(p, "r") as f:
            fr, mk = f["frames"][()], f["markers"][()]
            lost = f["lost"][()] if "lost" in f else np.zeros(len(fr), bool)
            reinit = f["reinit"][()] if "reinit" in f else np.zeros(len(fr), bool)
            meth = f.attrs["method"]
        e = np.linalg.norm(mk - markers[fr], axis=-1).mean(axis=1)
        rows.setdefault(meth, []).append(e.mean())
        print(f"{p.stem}: mean {e.mean():.1f} mm, frame {fr[0]}: {e[0]:.1f}, frame {fr[-1]}: {e[-1]:.1f}, "
              f"lost frames {int(lost.sum())}, re-initialised {int(reinit.sum())}x")
    for meth, v in rows.items():
        print(f"{meth}: {np.mean(v):.1f} ± {np.std(v, ddof=1) if len(v) > 1 else 0.0:.1f} mm over {len(v)} runs (std ddof 1)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
