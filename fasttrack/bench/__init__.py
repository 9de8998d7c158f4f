"""Benchmarks: each module defines run(args) and prints a table of medians and ratios."""
from __future__ import annotations

import time

import numpy as np


def timings(fn, repeats: int, clock=time.perf_counter) -> list[float]:
    """Seconds of ``repeats`` (at least 1) calls of ``fn()`` by ``clock``, after one warm-up call
    (compilation, caches)."""
    fn()
    ts = []
    for _ in range(max(repeats, 1)):
        t0 = clock()
        fn()
        ts.append(clock() - t0)
    return ts


def cpu_one_thread(fn, repeats: int) -> float:
    """Minimum process CPU seconds of ``fn()`` on one Numba thread, after a warm-up call (robust to
    other load on the machine)."""
    import numba
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        return float(np.min(timings(fn, repeats, time.process_time)))
    finally:
        numba.set_num_threads(before)


def median_seconds(fn, repeats: int) -> float:
    """Median wall time (s) of ``fn()`` over ``repeats`` calls, after one warm-up call (compilation, caches)."""
    return float(np.median(timings(fn, repeats)))


#: inner iterations of the probes' work items (about 3 ms per call of each on one core here)
PROBE_WORK = {"latency": 30000, "throughput": 15000}


def _probe_kernels():
    from numba import prange

    from .._jit import pjit

    @pjit(cache=False)
    def latency(n, out):
        """Four dependent multiply-add chains per item: bound by the latency of the floating-point
        units, so two threads on one core's two hardware threads also run it about twice as fast."""
        for i in prange(out.shape[0]):
            a0 = 1.0 + i
            a1 = 2.0
            a2 = 3.0
            a3 = 4.0
            for _ in range(n):
                a0 = a0 * 0.9999 + 0.5
                a1 = a1 * 0.9999 + 0.5
                a2 = a2 * 0.9999 + 0.5
                a3 = a3 * 0.9999 + 0.5
            out[i] = a0 + a1 + a2 + a3

    @pjit(cache=False)
    def throughput(n, out):
        """64 independent multiply-add chains per item (vectorised): bound by the core's execution
        ports, like the likelihood kernels, so it runs faster on two threads only as far as each
        thread has a core of its own."""
        for i in prange(out.shape[0]):
            a = np.empty(64)
            for j in range(64):
                a[j] = 1.0 + i + j
            for _ in range(n):
                for j in range(64):
                    a[j] = a[j] * 0.9999 + 0.5
            out[i] = a.sum()
    return {"latency": latency, "throughput": throughput}


_PROBES = None


def parallel_speedup(repeats: int = 15, kind: str = "latency") -> tuple[float, int]:
    """(t(1 thread) / t(all threads), threads) of a pure-compute parallel loop (``kind``: "latency"
    or "throughput", see :func:`_probe_kernels`): medians over ``repeats`` calls of ~3 ms each. It
    reads the number of threads at work (2.0 on two idle cores); on a shared or virtual machine it
    drops when other work holds a core, and every parallel figure printed beside it is then slower
    by about the same factor."""
    import numba
    global _PROBES
    if _PROBES is None:
        _PROBES = _probe_kernels()
    probe = _PROBES[kind]
    work = PROBE_WORK[kind]
    out = np.empty(64)
    threads = numba.get_num_threads()
    t_all = median_seconds(lambda: probe(work, out), repeats)
    numba.set_num_threads(1)
    try:
        t_one = median_seconds(lambda: probe(work, out), repeats)
    finally:
        numba.set_num_threads(threads)
    return t_one / t_all, threads


def probe_line(when: str) -> str:
    """One line for a benchmark's output: the parallel speed-ups of both probes of
    :func:`parallel_speedup` now."""
    lat, n = parallel_speedup(kind="latency")
    thr, _ = parallel_speedup(kind="throughput")
    return (f"parallel probe ({when}): {n} threads run pure-compute loops {lat:.2f}x (latency-bound) and "
            f"{thr:.2f}x (throughput-bound) faster than one (about {n}x on idle cores; less: other work holds "
            f"a core, or shares it — the throughput figure — and the parallel figures are slower)")


#: the competing process of ``fasttrack bench --load``: one CPU-bound Python loop
LOAD_CODE = "while True:\n    pass\n"


class CompetingLoad:
    """``with CompetingLoad():`` — one CPU-bound process (a Python busy loop) runs beside the block,
    as another user's job on the same cores would; it is stopped when the block ends."""

    def __init__(self, processes: int = 1):
        self.processes = int(processes)
        self.procs: list = []

    def __enter__(self):
        import subprocess
        import sys
        self.procs = [subprocess.Popen([sys.executable, "-c", LOAD_CODE]) for _ in range(self.processes)]
        time.sleep(0.2)                                   # let it start and take its share
        return self

    def __exit__(self, *exc):
        for p in self.procs:
            p.kill()
        for p in self.procs:
            p.wait()
        self.procs = []
        return False

    @property
    def pids(self) -> list[int]:
        return [p.pid for p in self.procs]
