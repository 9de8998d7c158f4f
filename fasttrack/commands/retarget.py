"""``fasttrack retarget FILE... [--fps F] [--skeleton ASF] [--verbose]``: retarget mocap, report the residual.

Per file: frames (after dropping the leading T-pose and resampling), frame rate, the 15-marker
retargeting residual (mean and max, mm) between the retargeted model and the source skeleton's
joints, and the fraction of poses that :func:`fasttrack.body.kinematics.validity` accepts.
``--verbose`` adds the mean residual of each marker. A progress line per file goes to stderr.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HELP = "retarget BVH / ASF+AMC mocap onto the 40-DoF body and report the 15-marker residual (mm)"


def add_arguments(p):
    p.add_argument("files", nargs="+", metavar="FILE", help=".bvh or .amc files")
    p.add_argument("--fps", type=float, default=None, help="resample to this rate first (default: the file's)")
    p.add_argument("--skeleton", default=None, metavar="ASF",
                   help="ASF skeleton for the AMC files (default: <subject>.asf next to each AMC)")
    p.add_argument("--verbose", "-v", action="store_true", help="also print the residual of each marker")


def main(args) -> int:
    from ..body.kinematics import validity
    from ..body.model import MARKERS
    from ..errors import InputError
    from ..motion.retarget import load_take

    if args.fps is not None and not args.fps > 0:
        raise InputError(f"--fps: must be positive, got {args.fps}")
    n = len(args.files)
    width = max(12, max(len(Path(f).name) for f in args.files))
    print(f"{'file':<{width}} {'frames':>7} {'fps':>7} {'mean_mm':>8} {'max_mm':>8} {'valid':>6}")
    all_err = []
    for i, f in enumerate(args.files, start=1):
        print(f"retarget [{i}/{n}] {f}", file=sys.stderr, flush=True)
        skel = args.skeleton if Path(f).suffix.lower() == ".amc" else None
        ret = load_take(f, args.fps, skeleton=skel)
        valid = float(np.mean(validity(ret.poses, ret.body)))
        all_err.append((ret.residual_mm, ret.poses.shape[0], ret.max_mm))
        print(f"{Path(f).name:<{width}} {ret.poses.shape[0]:>7d} {ret.fps:>7.2f} {ret.residual_mm:>8.2f} "
              f"{ret.max_mm:>8.2f} {valid:>6.3f}", flush=True)
        if args.verbose:
            print("    " + "  ".join(f"{m}={e:.2f}" for m, e in zip(MARKERS, ret.per_marker_mm)), flush=True)
    if n > 1:
        frames = sum(k for _, k, _ in all_err)
        mean = sum(e * k for e, k, _ in all_err) / max(frames, 1)
        print(f"{'all (frame-weighted)':<{width}} {frames:>7d} {'':>7} {mean:>8.2f} "
              f"{max(m for *_, m in all_err):>8.2f}")
    return 0
