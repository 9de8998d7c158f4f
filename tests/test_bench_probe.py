"""The benchmarks' parallel probes: speed-up figures, with the thread count restored."""
import numba
import pytest

from fasttrack.bench import parallel_speedup, probe_line


@pytest.mark.parametrize("kind", ["latency", "throughput"])
def test_parallel_probe_reports_a_speedup_and_restores_the_thread_count(kind):
    before = numba.get_num_threads()
    s, n = parallel_speedup(repeats=3, kind=kind)
    assert n == before and numba.get_num_threads() == before
    assert 0.2 < s < 2.0 * n          # t(1) / t(n): positive, at most ~n (2x margin for timer noise)


def test_probe_line_names_both_probes():
    n = numba.get_num_threads()
    line = probe_line("before")
    assert line.startswith("parallel probe (before): ") and f"{n} threads" in line
    assert "(latency-bound)" in line and "(throughput-bound)" in line


def test_unknown_probe_kind_is_refused():
    with pytest.raises(KeyError):
        parallel_speedup(repeats=1, kind="memory")
