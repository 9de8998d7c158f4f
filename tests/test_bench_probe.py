"""The benchmarks' parallel probe: a speed-up figure, with the thread count restored."""
import numba

from fasttrack.bench import parallel_speedup, probe_line


def test_parallel_probe_reports_a_speedup_and_restores_the_thread_count():
    before = numba.get_num_threads()
    s, n = parallel_speedup(repeats=3)
    assert n == before and numba.get_num_threads() == before
    assert 0.2 < s < 2.0 * n          # t(1) / t(n): positive, at most ~n (2x margin for timer noise)
    line = probe_line("before")
    assert line.startswith("parallel probe (before): ") and f"{n} threads" in line
