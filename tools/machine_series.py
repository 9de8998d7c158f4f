#!/usr/bin/env python
"""Sample, over a stretch of time, how fast this machine runs the likelihood kernel on its threads.

On a shared or virtual machine the 2-thread figures of ``fasttrack bench`` move with what the host
does, and one benchmark run shows one moment. This tool repeats, for ``--seconds``, one sample of

* the two parallel probes of :func:`fasttrack.bench.parallel_speedup` (latency-bound and
  throughput-bound: t(1 thread) / t(all threads));
* the median wall time of ``log_likelihood`` for the ``fasttrack bench vision`` scene (1000
  particles × 4 cameras, bidirectional silhouette + edge, default settings) at quarter and at half
  resolution, on all threads (``--repeats`` calls each),

printing one line per sample as it goes, then the quantiles of each column and the share of samples
under the likelihood targets (8 ms at quarter, 20 ms at half resolution). ``--out FILE.csv`` also
writes the samples (atomically).

Usage: ``python tools/machine_series.py [--seconds 300] [--repeats 5] [--out series.csv]``.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import numpy as np

TARGETS_MS = {"quarter": 8.0, "half": 20.0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=300.0, help="how long to sample (s)")
    ap.add_argument("--repeats", type=int, default=5, help="calls per likelihood figure (median)")
    ap.add_argument("--out", default=None, help="CSV file for the samples")
    a = ap.parse_args(argv)
    if not a.seconds > 0 or a.repeats < 1:
        print("machine_series: --seconds must be > 0 and --repeats >= 1", file=sys.stderr)
        return 2
    if a.out and not os.path.isdir(os.path.dirname(os.path.abspath(a.out))):
        print(f"machine_series: --out {a.out}: its folder does not exist; create it or choose another path",
              file=sys.stderr)
        return 2

    from fasttrack.bench import median_seconds, parallel_speedup
    from fasttrack.bench.vision import particle_cloud, scene
    from fasttrack.body import pose_cones
    from fasttrack.vision.likelihood import log_likelihood
    from fasttrack.vision.naive import make_synthetic_observation
    from fasttrack.vision.settings import LikelihoodSettings

    body, pose, cams = scene()
    cones = pose_cones(particle_cloud(np.random.default_rng(0), pose, 1000), body)
    st = LikelihoodSettings()
    calls = {name: (lambda o=make_synthetic_observation(pose, body, cams, scale):
                    log_likelihood(cones, body.radii, None, o, st))
             for name, scale in (("quarter", 0.25), ("half", 0.5))}
    cols = ["latency_x", "throughput_x", "quarter_ms", "half_ms"]
    print("time     " + " ".join(f"{c:>12s}" for c in cols), flush=True)
    rows = []
    t_end = time.time() + a.seconds
    while time.time() < t_end:
        lat = parallel_speedup(5, "latency")[0]
        thr = parallel_speedup(5, "throughput")[0]
        q = 1e3 * median_seconds(calls["quarter"], a.repeats)
        h = 1e3 * median_seconds(calls["half"], a.repeats)
        rows.append((time.time(), lat, thr, q, h))
        print(time.strftime("%H:%M:%S") + " " + " ".join(f"{v:12.2f}" for v in rows[-1][1:]), flush=True)
    data = np.array(rows)
    print(f"\n{len(rows)} samples; quantiles (min, 10 %, median, 90 %, max):")
    for i, c in enumerate(cols, start=1):
        qs = np.quantile(data[:, i], [0.0, 0.1, 0.5, 0.9, 1.0])
        print(f"  {c:>12s}: " + " ".join(f"{v:7.2f}" for v in qs))
    for i, name in ((3, "quarter"), (4, "half")):
        share = float(np.mean(data[:, i] < TARGETS_MS[name]))
        print(f"  {name} resolution under {TARGETS_MS[name]:g} ms in {100 * share:.0f} % of the samples")
    if a.out:
        d = os.path.dirname(os.path.abspath(a.out))
        fd, tmp = tempfile.mkstemp(dir=d, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            f.write("unix_time," + ",".join(cols) + "\n")
            for r in rows:
                f.write(",".join(f"{v:.4f}" for v in r) + "\n")
        os.replace(tmp, a.out)
        print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
