"""Summaries for docs/RESULTS.md from a run folder's results.h5 (and its take's segments).

Usage: python docs/results/summarize.py runs/<name> [...]
Prints, per method (and camera set): mean ± std over runs of the 15-marker error over all frames
and over each activity segment of the take, mean ESS/P, and runs whose error ever exceeds 200 mm for 10
consecutive frames (lost).
"""
import sys
from pathlib import Path

import h5py
import numpy as np

from fasttrack.studio.take import load_take_folder


def lost_frame(err, mm=200.0, n=10):
    bad = err > mm
    run = 0
    for t, b in enumerate(bad):
        run = run + 1 if b else 0
        if run >= n:
            return t - n + 1
    return None


def main(folders):
    for folder in map(Path, folders):
        take = load_take_folder(folder / "take")
        with h5py.File(folder / "results.h5", "r") as f:
            frames = f["frames"][...]
            T = len(frames)
            groups = {}
            for k in f.keys():
                if isinstance(f[k], h5py.Group):
                    g = f[k]
                    groups.setdefault((g.attrs["method"], "+".join(map(str, g.attrs["cameras"]))), []).append(
                        (g["errors"][...], g["ess"][...], g["marker_errors"][...]))
        segs = [(l, max(a - frames[0], 0), min(b - frames[0], T)) for l, a, b in take.segments]
        print(f"## {folder.name}  ({T} frames, segments {segs}, synthetic={take.synthetic})")
        for (m, cams), runs in groups.items():
            E = np.stack([r[0] for r in runs])
            ess = np.mean([np.mean(r[1]) for r in runs])
            parts = [f"all {E.mean(1).mean():.1f} ± {E.mean(1).std(ddof=1):.1f}"]
            if len(segs) > 1:
                for l, a, b in segs:
                    parts.append(f"{l} {E[:, a:b].mean(1).mean():.1f} ± {E[:, a:b].mean(1).std(ddof=1):.1f}")
            lost = [lost_frame(e) for e in E]
            nl = sum(x is not None for x in lost)
            print(f"{m:10s} {cams:18s} runs {len(runs)}  " + "  ".join(parts) +
                  f"  ESS {ess:.1f}  lost {nl}/{len(runs)} {[x for x in lost if x is not None]}")


if __name__ == "__main__":
    main(sys.argv[1:])
