"""``fasttrack render CONFIG [--out DIR] [--frames N]``: render the studio take of a config.

Reads the config's ``studio:`` section and the first sequence of ``data.test`` (file, label,
start, stop), renders every camera of the rig with a progress line per frame, and writes the
take folder (video, background plates, calibration, truth.h5, contact sheet) to
``<output>/take`` or ``--out``.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

from ..errors import InputError
from .common import add_map_argument, overrides_from

HELP = "render the synthetic studio take (multi-view video, plates, calibration, ground truth) of a config"


def add_arguments(p):
    p.add_argument("config", help="YAML config (its studio: section and first data.test sequence)")
    p.add_argument("--out", default=None, metavar="DIR", help="take folder (default: <output>/take)")
    add_map_argument(p)
    p.add_argument("--frames", type=int, default=None, metavar="N", help="render at most N frames")


def main(args) -> int:
    # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
    from .._jit import set_threads
    from ..config import load_config
    from ..studio.take import render_take

    if args.frames is not None and args.frames < 1:
        raise InputError(f"--frames: must be at least 1, got {args.frames}")
    cfg = load_config(args.config, overrides_from(args))
    set_threads(cfg.threads)
    t0 = time.perf_counter()

    def progress(line):
        print(line, file=sys.stderr, flush=True)

    out = args.out if args.out is not None else Path(cfg.output) / "take"
    take = render_take(cfg.studio, cfg.data, out, progress=progress, frames=args.frames, name=cfg.name)
    el = time.perf_counter() - t0
    n = take.n_frames * len(take.cameras)
    print(f"{take.path}: {take.n_frames} frames x {len(take.cameras)} cameras "
          f"({', '.join(take.names)}) in {el:.1f} s ({n / el:.1f} camera-frames/s including setup)")
    return 0
