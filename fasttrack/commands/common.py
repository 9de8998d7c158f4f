"""Command-line options shared by the commands that take a config."""
from __future__ import annotations

from pathlib import Path


def add_override_arguments(p):
    p.add_argument("--output", help="run folder (overrides the config's output)")
    p.add_argument("--frames", type=int, help="track at most this many frames (tracker.frames)")
    p.add_argument("--runs", type=int, help="runs per method (evaluation.runs)")
    p.add_argument("--particles", type=int, help="particles (tracker.particles)")
    p.add_argument("--init", help="where the track starts (tracker.init): truth, search, or a file of initial poses "
                                  "(.h5 dataset 'poses', .npy, .csv; relative to the current folder)")


def overrides_from(args) -> dict:
    """A partial config mapping from the override options that were given."""
    o: dict = {}
    if getattr(args, "output", None):
        o["output"] = str(Path(args.output).resolve())
    if getattr(args, "frames", None) is not None:
        o.setdefault("tracker", {})["frames"] = args.frames
    if getattr(args, "particles", None) is not None:
        o.setdefault("tracker", {})["particles"] = args.particles
    if getattr(args, "init", None):
        v = args.init
        o.setdefault("tracker", {})["init"] = v if v in ("truth", "search") else str(Path(v).resolve())
    if getattr(args, "runs", None) is not None:
        o.setdefault("evaluation", {})["runs"] = args.runs
    return o
