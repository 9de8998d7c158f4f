"""``fasttrack bench AREA``: print speed figures (medians over repeats, ratios to plain references).

Areas are modules of :mod:`fasttrack.bench` with ``run(args)``. Benchmarks never
assert on time; they print what they measured on this machine, with the parallel speed-ups of two
pure-compute probes before and after each area (:func:`fasttrack.bench.parallel_speedup`: a
latency-bound and a throughput-bound loop), so that a spell in which other work held or shared a
core shows beside the figures it slowed.
"""
from __future__ import annotations

import importlib

from .._jit import set_threads
from ..bench import probe_line
from ..errors import InputError

HELP = "print speed benchmarks: body, models, vision, observe, render, track, or all"
AREAS = ("body", "models", "vision", "observe", "render", "track")


def add_arguments(p):
    p.add_argument("area", nargs="?", default="all", help="one of: " + ", ".join(AREAS) + ", all")
    p.add_argument("--repeats", type=int, default=5, help="repeats per figure (median reported)")
    p.add_argument("--quick", action="store_true", help="smaller sizes, for a smoke run")
    p.add_argument("--threads", type=int, default=0, help="Numba threads (0: all cores)")


def main(args) -> int:
    areas = AREAS if args.area == "all" else (args.area,)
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
        print(f"# fasttrack bench {area}", flush=True)
        print(probe_line("before"), flush=True)
        mod.run(args)
        print(probe_line("after"), flush=True)
    return 0
