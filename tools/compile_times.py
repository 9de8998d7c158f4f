"""Where a cold start's compile time goes: any fasttrack command, with Numba's compile events timed.

    NUMBA_CACHE_DIR=/tmp/fresh-cache python tools/compile_times.py run configs/quickstart.yaml

Runs ``fasttrack ARGS...`` in this process and prints, after it, the wall time of the command and the
functions whose compilation took longest (wall seconds of each outermost and nested compile; a nested
function's time is counted again in its caller's). With an empty cache folder (``NUMBA_CACHE_DIR``)
this is what a fresh install pays; with ``FASTTRACK_WARMUP=0`` the background warm-up of
fasttrack.experiment.warmup is left out.
"""
from __future__ import annotations

import collections
import sys
import time

from numba.core import event


class CompileTimes(event.Listener):
    """Wall seconds and counts of ``numba:compile`` events per Python function."""

    def __init__(self):
        self.start = {}
        self.seconds = collections.Counter()
        self.count = collections.Counter()

    def on_start(self, ev):
        self.start[id(ev.data.get("dispatcher"))] = time.perf_counter()

    def on_end(self, ev):
        d = ev.data.get("dispatcher")
        t0 = self.start.pop(id(d), None)
        if t0 is None:
            return
        f = getattr(d, "py_func", None)
        name = f"{f.__module__}.{f.__qualname__}" if f is not None else str(d)
        self.seconds[name] += time.perf_counter() - t0
        self.count[name] += 1


def main(argv) -> int:
    from fasttrack.cli import main as cli_main
    times = CompileTimes()
    event.register("numba:compile", times)
    t0 = time.perf_counter()
    try:
        rc = cli_main(argv)
    finally:
        total = time.perf_counter() - t0
        print(f"\nfasttrack {' '.join(argv)}: {total:.1f} s wall; compiles, longest first (s, count, function):")
        for name, s in times.seconds.most_common(20):
            print(f"  {s:7.2f}  x{times.count[name]:<3d} {name}")
    return rc


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
