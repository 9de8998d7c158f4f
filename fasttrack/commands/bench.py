"""``fasttrack bench AREA``: print speed figures (medians over repeats, ratios to plain references).

Areas are modules of :mod:`fasttrack.bench` with ``run(args)``. Benchmarks never
assert on time; they print what they measured on this machine, with the parallel speed-ups of two
pure-compute probes before and after each area (:func:`fasttrack.bench.parallel_speedup`: a
latency-bound and a throughput-bound loop), so that a spell in which other work held or shared a
core shows beside the figures it slowed.

``--load``: each area runs twice, alone and then beside one competing CPU-bound process that the
bench starts and stops itself (:class:`fasttrack.bench.CompetingLoad`), so every figure is printed
alone and loaded. ``--profile`` (area ``track``): the per-stage breakdown of a tracked frame.
"""
from __future__ import annotations

import importlib

from .._jit import set_threads, threading_line
from ..bench import CompetingLoad, probe_line
from ..errors import InputError

HELP = "print speed benchmarks: body, models, vision, observe, render, track, startup, or all"
AREAS = ("body", "models", "vision", "observe", "render", "track", "startup")
#: the areas of ``all`` (startup runs the tracker in fresh processes: name it to run it)
ALL_AREAS = ("body", "models", "vision", "observe", "render", "track")


def add_arguments(p):
    p.add_argument("area", nargs="?", default="all", help="one of: " + ", ".join(AREAS) + ", all")
    p.add_argument("--repeats", type=int, default=5, help="repeats per figure (median reported)")
    p.add_argument("--quick", action="store_true", help="smaller sizes, for a smoke run")
    p.add_argument("--threads", type=int, default=0, help="Numba threads (0: all cores)")
    p.add_argument("--load", action="store_true",
                   help="run each area alone and then beside one competing CPU-bound process (started and "
                        "stopped by the bench), printing both")
    p.add_argument("--profile", action="store_true",
                   help="track: the per-stage breakdown of a tracked frame (prediction, FK + cones, outlines, "
                        "raster, chamfer, resampling, rest) instead of the rows")


def _run_area(mod, area, args, label: str) -> None:
    print(f"# fasttrack bench {area}{label}", flush=True)
    print("# " + threading_line(), flush=True)
    print(probe_line("before"), flush=True)
    mod.run(args)
    print(probe_line("after"), flush=True)


def main(args) -> int:
    areas = ALL_AREAS if args.area == "all" else (args.area,)
    set_threads(args.threads)
    for area in areas:
        if area not in AREAS:
            raise InputError(f"bench: unknown area {area!r}; choose one of {', '.join(AREAS)} or all")
        try:
            mod = importlib.import_module(f"fasttrack.bench.{area}")
        except ModuleNotFoundError as e:
            if e.name == f"fasttrack.bench.{area}":
                print(f"# {area}: not available")
                continue
            raise
        if not getattr(args, "load", False):
            _run_area(mod, area, args, "")
            continue
        _run_area(mod, area, args, " — alone")
        with CompetingLoad() as load:
            _run_area(mod, area, args, f" — loaded: one competing CPU-bound process (pid {load.pids[0]}) "
                                       f"on the same cores")
    return 0
