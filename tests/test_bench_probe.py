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


def test_machine_series_writes_its_samples(tmp_path, capsys):
    import importlib.util
    from pathlib import Path
    spec = importlib.util.spec_from_file_location(
        "machine_series", Path(__file__).resolve().parents[1] / "tools" / "machine_series.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    out = tmp_path / "s.csv"
    assert tool.main(["--seconds", "0.01", "--repeats", "1", "--out", str(out)]) == 0
    lines = out.read_text().splitlines()
    assert lines[0] == "unix_time,latency_x,throughput_x,quarter_ms,half_ms" and len(lines) >= 2
    values = [float(v) for v in lines[1].split(",")]
    assert all(v > 0 for v in values)
    assert "quarter resolution under 8 ms in" in capsys.readouterr().out
    assert tool.main(["--seconds", "0"]) == 2
    assert tool.main(["--out", str(tmp_path / "missing" / "s.csv")]) == 2
    assert "its folder does not exist" in capsys.readouterr().err
