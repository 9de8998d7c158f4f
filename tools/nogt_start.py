"""The automatic start and the lost calls of finished runs, against the truth (issue 19).

    python tools/nogt_start.py TRUTH_RUN RUN [RUN ...]

TRUTH_RUN is the output folder of a studio run (its ``take/truth.h5`` is the truth); each RUN is
the output folder of a run of that take (or of a copy of it without ``truth.h5``). Reads the job
files only (nothing is tracked again) and prints per job: the heading error of the start rows
(frames 0, 1: ``root_yaw`` of ``init_poses`` less the truth's, wrapped to ±180°), the root's
ground-plane offset there, what decided the search's front/back (``start_decided_by``) and the
foreground travel it saw; the frames the lost rule (``tracker.lost``) called lost and its
re-starts; and whether the track is lost against the truth (``evaluation.lost_mm`` for
``evaluation.lost_frames`` consecutive frames, 200 mm / 10 frames by default). Also the truth's
own root travel over the first 20 frames and its heading against that travel.
"""
from __future__ import annotations

import sys
from pathlib import Path

import h5py
import numpy as np

from fasttrack.body.model import DOF_INDEX
from fasttrack.experiment.takes import load_take

YAW = DOF_INDEX["root_yaw"]


def wrap_deg(a):
    return (np.degrees(a) + 180.0) % 360.0 - 180.0


def lost_by_truth(err, mm=200.0, frames=10):
    run = 0
    for t, e in enumerate(err):
        run = run + 1 if e > mm else 0
        if run >= frames:
            return t - frames + 1
    return None


def main(argv):
    truth = load_take(Path(argv[0]) / "take")
    P, M = truth.poses, truth.markers
    v = P[min(19, len(P) - 1), :2] - P[0, :2]
    travel_yaw = np.arctan2(v[1], v[0])
    print(f"truth: root travel over frames 0-19 {np.linalg.norm(v):.0f} mm, heading at frame 0 "
          f"{wrap_deg(P[0, YAW]):.0f} deg, heading less the travel's direction {wrap_deg(P[0, YAW] - travel_yaw):.0f} deg")
    for run in argv[1:]:
        print(run)
        for p in sorted((Path(run) / "jobs").glob("*.h5")):
            with h5py.File(p, "r") as f:
                fr, mk, x0 = f["frames"][()], f["markers"][()], f["init_poses"][()]
                lost = f["lost"][()] if "lost" in f else np.zeros(len(fr), bool)
                reinit = f["reinit"][()] if "reinit" in f else np.zeros(len(fr), bool)
                decided = f.attrs.get("start_decided_by", "-")
                seen = f.attrs.get("start_travel", np.nan)
            err = np.linalg.norm(mk - M[fr], axis=-1).mean(axis=1)
            n0 = len(x0)
            dyaw = wrap_deg(x0[:, YAW] - P[:n0, YAW])
            dxy = np.linalg.norm(x0[:, :2] - P[:n0, :2], axis=1)
            t_lost = lost_by_truth(err)
            first = int(fr[np.argmax(lost)]) if lost.any() else None
            print(f"  {p.stem}: start heading error " + " / ".join(f"{d:+.0f}" for d in dyaw) + " deg, root "
                  + " / ".join(f"{d:.0f}" for d in dxy) + f" mm off; decided by {decided}, travel seen {seen:.0f} mm; "
                  f"lost rule: {int(lost.sum())} frames" + (f" from frame {first}" if first is not None else "")
                  + f", re-started {int(reinit.sum())}x; lost by truth: "
                  + (f"from frame {int(fr[t_lost])}" if t_lost is not None else "no")
                  + f"; mean {err.mean():.1f} mm, last {err[-1]:.1f} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
