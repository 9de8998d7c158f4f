"""``fasttrack retarget FILE... [--fps F] [--skeleton ASF] [--map MAP] [--up A] [--forward A] [--units U]
[--rest-pose P] [--invalid ACTION] [--verbose]``: retarget mocap, report the residual and the validity.

Per file: frames (after dropping the leading T-pose and resampling), frame rate, the 15-marker
retargeting residual (mean and max, mm) between the retargeted model and the source skeleton's
joints, and the share of poses that :func:`fasttrack.body.kinematics.validity` accepts; when some
are invalid, a line says which DoF leave their limits, in how many frames and by how much. A file
that cannot be read or retargeted gets one error row (``FILE  error: ...``) and the others still
run; the exit status is then 2. ``--verbose`` adds what reading inferred (axes, unit, rest pose,
stature) and the mean residual of each marker. Options may come before, between or after the files.
A progress line per file goes to stderr.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..errors import FasttrackError, InputError

HELP = "retarget BVH / ASF+AMC mocap onto the 40-DoF body and report the 15-marker residual (mm) and validity"


class _IntermixedParser(argparse.ArgumentParser):
    """A sub-parser that takes its options anywhere among the file names (``parse_known_intermixed_args``)."""
    _inner = False

    def parse_known_args(self, args=None, namespace=None):
        if self._inner:
            return super().parse_known_args(args, namespace)
        self._inner = True
        try:
            return self.parse_known_intermixed_args(args, namespace)
        finally:
            self._inner = False


def add_arguments(p):
    p.__class__ = _IntermixedParser
    p.add_argument("files", nargs="+", metavar="FILE", help=".bvh or .amc files")
    p.add_argument("--fps", type=float, default=None, help="resample to this rate first (default: the file's)")
    p.add_argument("--skeleton", default=None, metavar="ASF",
                   help="ASF skeleton for the AMC files (default: <subject>.asf next to each AMC)")
    p.add_argument("--map", default=None, metavar="MAP",
                   help="skeleton map YAML (or a shipped name: cmu, game22) naming the source joints of the "
                        "model's points and frames (default: detect a shipped family)")
    p.add_argument("--up", default=None, metavar="AXIS", help="the files' up axis, e.g. +y (default: inferred)")
    p.add_argument("--forward", default=None, metavar="AXIS", help="the files' forward axis, e.g. +z (default: inferred)")
    p.add_argument("--units", default=None, metavar="U",
                   help="the files' length unit: mm, cm, m, inch, cmu or mm per unit (default: inferred)")
    p.add_argument("--rest-pose", default=None, metavar="P",
                   help="reference standing pose: auto, skeleton or 'frame N' (default: auto)")
    p.add_argument("--invalid", default="keep", choices=["keep", "clamp", "widen", "drop"],
                   help="what to do with invalid frames (default: keep)")
    p.add_argument("--verbose", "-v", action="store_true",
                   help="also print what reading inferred and the residual of each marker")


def main(args) -> int:
    # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
    from ..body.model import MARKERS
    from ..motion.intake import TakeOptions
    from ..motion.retarget import limit_report, load_take

    if args.fps is not None and not args.fps > 0:
        raise InputError(f"--fps: must be positive, got {args.fps}")
    opts = TakeOptions(skeleton_map=args.map, up=args.up, forward=args.forward, units=args.units,
                       rest_pose=args.rest_pose, invalid=args.invalid)
    n = len(args.files)
    width = max(12, max(len(Path(f).name) for f in args.files))
    print(f"{'file':<{width}} {'frames':>7} {'fps':>7} {'mean_mm':>8} {'max_mm':>8} {'valid':>6}")
    all_err = []
    failed = 0
    for i, f in enumerate(args.files, start=1):
        print(f"retarget [{i}/{n}] {f}", file=sys.stderr, flush=True)
        skel = args.skeleton if Path(f).suffix.lower() == ".amc" else None
        try:
            ret = load_take(f, args.fps, skeleton=skel, options=opts)
        except FasttrackError as e:
            failed += 1
            print(f"{Path(f).name:<{width}} error: {e}", flush=True)
            continue
        rep = limit_report(ret.poses, ret.body)
        all_err.append((ret.residual_mm, ret.poses.shape[0], ret.max_mm))
        print(f"{Path(f).name:<{width}} {ret.poses.shape[0]:>7d} {ret.fps:>7.2f} {ret.residual_mm:>8.2f} "
              f"{ret.max_mm:>8.2f} {rep.share:>6.3f}", flush=True)
        if rep.share < 1.0:
            print(f"    invalid {1 - rep.share:.1%}: {rep.describe() or 'limb collisions'}", flush=True)
        if args.verbose:
            for note in ret.notes:
                print(f"    {note}", flush=True)
            print("    " + "  ".join(f"{m}={e:.2f}" for m, e in zip(MARKERS, ret.per_marker_mm)), flush=True)
        elif any("invalid:" in s for s in ret.notes):
            for note in ret.notes[1:]:
                print(f"    {note}", flush=True)
    if len(all_err) > 1:
        frames = sum(k for _, k, _ in all_err)
        mean = sum(e * k for e, k, _ in all_err) / max(frames, 1)
        print(f"{'all (frame-weighted)':<{width}} {frames:>7d} {'':>7} {mean:>8.2f} "
              f"{max(m for *_, m in all_err):>8.2f}")
    if failed:
        print(f"fasttrack: error: {failed} of {n} files failed (their error rows above)", file=sys.stderr)
        return 2
    return 0
