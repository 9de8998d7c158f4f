"""The likelihood's speed on the observations of real takes: clean studio frames against degraded ones.

Usage: python tools/bench_conditions.py runs/<clean> runs/<degraded> [...] [--frames 0 50 100] [--repeats 5]

``fasttrack bench vision`` times the likelihood on synthetic observations; this times the same kernel
(:func:`fasttrack.vision.likelihood.log_likelihood`, the config's default settings) on each run folder's
``observations.h5`` (all cameras, the observation scale it was made at), for P = 1000 particles around
the true pose of each frame (root σ 40 mm, joints σ 0.1 rad: a tracker's cloud), and prints per run the
median and min wall time per frame (after a compiling warm-up; the runs interleaved, one call each in turn) and the observed foreground's area
against the true actor's (pixels in the observation), since the kernel's cost follows the boxes of the
particles' silhouettes and not the image content.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fasttrack.bench.vision import particle_cloud  # noqa: E402
from fasttrack.body import pose_cones  # noqa: E402
from fasttrack.studio.take import load_take_folder  # noqa: E402
from fasttrack.vision.likelihood import log_likelihood  # noqa: E402
from fasttrack.vision.observe import StoredObservations  # noqa: E402
from fasttrack.vision.settings import LikelihoodSettings  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--frames", nargs="+", type=int, default=[10, 50, 90])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--particles", type=int, default=1000)
    a = ap.parse_args(argv)
    st = LikelihoodSettings()
    print(f"load average {', '.join(f'{x:.1f}' for x in os.getloadavg())} on {os.cpu_count()} cores; "
          f"P = {a.particles}, repeats {a.repeats}")
    print(f"{'run':<34} {'median ms':>9} {'min ms':>8} {'fg px':>8} {'log p (true)':>12}")
    runs = []
    for run in map(Path, a.runs):
        take = load_take_folder(run / "take")
        runs.append((run, take, StoredObservations(run / "observations.h5", take.cameras, take.names)))
    times = {r.name: [] for r, _, _ in runs}
    area = {r.name: [] for r, _, _ in runs}
    lp = {r.name: [] for r, _, _ in runs}
    for f in a.frames:
        calls = []
        for run, take, obs in runs:
            o, body = obs[f], take.body
            poses = particle_cloud(np.random.default_rng(f), take.poses[f], a.particles)
            cones = pose_cones(poses, body)
            log_likelihood(cones, body.radii, None, o, st)                  # warm-up (compiles once)
            calls.append((run.name, lambda c=cones, b=body, o=o: log_likelihood(c, b.radii, None, o, st)))
            area[run.name].append(float(o.fg.sum()) / o.fg.shape[0])
            lp[run.name].append(float(log_likelihood(pose_cones(take.poses[f:f + 1], body), body.radii, None, o,
                                                     st)[0]))
        for _ in range(a.repeats):                  # interleaved: one call of each run in turn
            for name, fn in calls:
                t0 = time.perf_counter()
                fn()
                times[name].append(time.perf_counter() - t0)
    for run, _, obs in runs:
        obs.close()
        t = np.array(times[run.name])
        print(f"{run.name:<34} {1e3 * np.median(t):9.2f} {1e3 * t.min():8.2f} {np.mean(area[run.name]):8.0f} "
              f"{np.mean(lp[run.name]):12.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
