"""fasttrack sweep: parallel jobs, resume, failures, killed workers, Dask, progress lines."""
from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import pytest

from fasttrack import cli
from fasttrack.errors import InputError, RunError
from fasttrack.experiment import pools, sweep

TESTS = str(Path(__file__).resolve().parent)
sys.path.insert(0, TESTS)
import sweep_fake_runner  # noqa: E402  (tests/ on the path, as in the workers)
KEYS = sorted(f"{m}__C1-C2__s{s}" for m in ("baseline", "crbm") for s in (0, 1))


@pytest.fixture
def fake(tmp_path, monkeypatch):
    """A two-seed config under tmp_path run by the fake runner (importable in worker processes)."""
    monkeypatch.setenv("PYTHONPATH", TESTS + os.pathsep + os.environ.get("PYTHONPATH", ""))
    monkeypatch.setattr(sweep, "RUNNER", sweep_fake_runner.RUNNER)
    cfg = tmp_path / "mini.yaml"
    cfg.write_text(f"name: mini\noutput: {tmp_path / 'out'}\nevaluation: {{runs: 2}}\n")
    return cfg, tmp_path / "out"


def calls(out: Path) -> list[str]:
    p = out / "calls.log"
    return p.read_text().split() if p.exists() else []


def job_files(out: Path) -> dict[str, Path]:
    return {p.stem: p for p in sorted((out / "jobs").glob("[!.]*.h5"))}


def temporaries(out: Path) -> list[Path]:
    return sorted((out / "jobs").glob(".*"))


def attrs(path: Path) -> dict:
    with h5py.File(path, "r") as h:
        return dict(h.attrs)


def test_sweep_runs_all_jobs_in_workers_then_resumes_only_the_missing_one(fake):
    cfg, out = fake
    err = io.StringIO()
    res = sweep.run_sweep(cfg, workers=2, stream=err)
    assert sorted(res.computed) == KEYS and res.skipped == [] and res.failed == {}
    assert sorted(calls(out)) == KEYS
    files = job_files(out)
    assert sorted(files) == KEYS
    for p in files.values():
        a = attrs(p)
        assert a["pid"] != os.getpid()                      # ran in a worker process
        assert a["numba_threads"] == 1 and a["threads_arg"] == 1
        assert a["openblas"] == "1" and a["omp"] == "1"
        assert a["progress"] == "_silent"                   # the sweep prints the progress lines
    report = res.report.read_text().split("\n")
    assert [ln.split()[0] for ln in report[2:6]] == KEYS    # collect got every path, in plan order
    lines = [ln for ln in err.getvalue().splitlines() if ln.startswith("sweep: [")]
    assert len(lines) == 4 and sorted(ln.split()[1] for ln in lines) == ["[1/4]", "[2/4]", "[3/4]", "[4/4]"]
    assert (out / "prepare.log").read_text().count("prepare") == 1

    victim = files[KEYS[2]]
    mtimes = {k: p.stat().st_mtime_ns for k, p in files.items() if k != KEYS[2]}
    victim.unlink()
    err = io.StringIO()
    res = sweep.run_sweep(cfg, workers=2, stream=err)
    assert res.computed == [KEYS[2]] and sorted(res.skipped) == sorted(mtimes)
    assert calls(out)[4:] == [KEYS[2]] and len(calls(out)) == 5
    assert {k: p.stat().st_mtime_ns for k, p in job_files(out).items() if k != KEYS[2]} == mtimes
    assert "4 jobs, 3 already done, 1 to run" in err.getvalue()
    assert f"sweep: [4/4] {KEYS[2]} ok" in err.getvalue()

    res = sweep.run_sweep(cfg, workers=2, stream=io.StringIO())   # nothing left: still a report
    assert res.computed == [] and len(res.skipped) == 4 and res.report.exists()
    assert len(calls(out)) == 5 and (out / "prepare.log").read_text().count("prepare") == 3


def test_threads_per_worker_sets_numba_and_leaves_blas_at_one(fake):
    cfg, out = fake
    res = sweep.run_sweep(cfg, workers=2, threads_per_worker=2, jobs_only="*__s0", stream=io.StringIO())
    assert sorted(res.computed) == ["baseline__C1-C2__s0", "crbm__C1-C2__s0"]
    for p in job_files(out).values():
        a = attrs(p)
        assert a["numba_threads"] == 2 and a["numba_env"] == "2" and a["threads_arg"] == 2
        assert a["openblas"] == "1" and a["omp"] == "1"


def test_failed_job_is_reported_others_finish_and_rerun_retries_it(fake, capsys):
    cfg, out = fake
    bad = "crbm__C1-C2__s0"
    out.mkdir()
    (out / f"fail-{bad}").touch()
    rc = cli.main(["sweep", str(cfg), "--workers", "2"])
    captured = capsys.readouterr()
    assert rc == 1
    assert f"1 of 4 jobs failed ({bad})" in captured.err
    assert f"{bad} FAILED (ValueError: job {bad} was told to fail second line)" in captured.err
    assert sorted(job_files(out)) == sorted(set(KEYS) - {bad})
    assert "Traceback" in (out / "jobs" / f"{bad}.error.txt").read_text()
    assert captured.out.strip() == str(out / "report.md")     # a report of the jobs that finished
    assert bad not in (out / "report.md").read_text()

    (out / f"fail-{bad}").unlink()
    assert cli.main(["sweep", str(cfg), "--workers", "2"]) == 0
    assert calls(out)[3:] == [bad]
    assert not (out / "jobs" / f"{bad}.error.txt").exists()
    assert bad in (out / "report.md").read_text()


def test_killed_worker_keeps_finished_files_and_rerun_completes(fake):
    cfg, out = fake
    victim = "baseline__C1-C2__s1"
    out.mkdir()
    (out / f"crash-{victim}").touch()
    with pytest.raises(RunError, match="worker pool failed .* rerun the sweep"):
        sweep.run_sweep(cfg, workers=2, stream=io.StringIO())
    done = job_files(out)
    assert victim not in done
    for p in done.values():                                   # whole files only
        assert "value" in h5py.File(p, "r")
    # the pool kills a worker that may be writing: its temporary is removed before that job reruns
    (out / "jobs").mkdir(exist_ok=True)     # absent when the crash broke the pool before any job ended
    (out / "jobs" / f".{victim}.x1y2.tmp.h5").touch()
    (out / f"crash-{victim}").unlink()
    res = sweep.run_sweep(cfg, workers=2, stream=io.StringIO())
    assert victim in res.computed and sorted(res.skipped) == sorted(done)
    assert sorted(job_files(out)) == KEYS
    assert temporaries(out) == []


def test_command_passes_overrides_and_verbose_to_the_workers(fake, tmp_path, capsys):
    cfg, out = fake
    other = tmp_path / "elsewhere"
    assert cli.main(["sweep", str(cfg), "--workers", "2", "--output", str(other), "--runs", "1", "--verbose"]) == 0
    assert capsys.readouterr().out.strip() == str(other / "report.md")
    assert sorted(job_files(other)) == ["baseline__C1-C2__s0", "crbm__C1-C2__s0"] and not out.exists()
    assert {attrs(p)["progress"] for p in job_files(other).values()} == {"none"}   # the runner's own


def test_jobs_only_selects_by_glob_and_names_a_pattern_that_matches_nothing(fake):
    import numba
    cfg, out = fake
    before = numba.get_num_threads(), os.environ.get("OMP_NUM_THREADS")
    res = sweep.run_sweep(cfg, workers=1, jobs_only="crbm__*", stream=io.StringIO())
    assert sorted(res.computed) == ["crbm__C1-C2__s0", "crbm__C1-C2__s1"]
    assert {attrs(p)["pid"] for p in job_files(out).values()} == {os.getpid()}   # one worker: in process
    assert (numba.get_num_threads(), os.environ.get("OMP_NUM_THREADS")) == before  # and left as it was
    assert [ln.split()[0] for ln in res.report.read_text().split("\n")[2:] if ln] == res.computed
    with pytest.raises(InputError, match=r"--jobs-only 'imcrbm\*' matches none of the 4 planned jobs"):
        sweep.run_sweep(cfg, jobs_only="imcrbm*", stream=io.StringIO())


def test_bad_options_are_one_line_errors(fake, capsys):
    cfg, _ = fake
    with pytest.raises(InputError, match="needs the dask backend"):
        sweep.run_sweep(cfg, backend="loky", scheduler="tcp://127.0.0.1:1", stream=io.StringIO())
    assert cli.main(["sweep", str(cfg), "--backend", "loky", "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert "needs the dask backend" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["sweep", str(cfg), "--workers", "0"])
    assert "--workers: must be at least 1" in capsys.readouterr().err


def test_sweep_on_a_local_dask_cluster(fake, capsys):
    distributed = pytest.importorskip("dask.distributed")
    cfg, out = fake
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            worker_pids = set(client.run(os.getpid).values())
            rc = cli.main(["sweep", str(cfg), "--scheduler", cluster.scheduler_address, "--jobs-only", "*__s1"])
            assert rc == 0
            (out / "jobs" / "crbm__C1-C2__s1.h5").unlink()
            assert cli.main(["sweep", str(cfg), "--scheduler", cluster.scheduler_address]) == 0
    captured = capsys.readouterr()
    assert sorted(job_files(out)) == KEYS
    assert sorted(calls(out)) == sorted(KEYS + ["crbm__C1-C2__s1"])     # only the deleted one twice
    for p in job_files(out).values():
        a = attrs(p)
        assert a["pid"] in worker_pids and a["numba_threads"] == 1 and a["openblas"] == "1"
    assert "4 jobs, 1 already done, 3 to run on dask cluster tcp://127.0.0.1" in captured.err
    assert captured.out.strip().splitlines()[-1] == str(out / "report.md")


def test_dask_backend_without_a_scheduler_starts_a_local_cluster(fake):
    pytest.importorskip("dask.distributed")
    cfg, out = fake
    err = io.StringIO()
    res = sweep.run_sweep(cfg, backend="dask", workers=1, jobs_only="baseline__*", stream=err)
    assert sorted(res.computed) == ["baseline__C1-C2__s0", "baseline__C1-C2__s1"]
    assert "to run on dask cluster on this machine" in err.getvalue()
    assert len({attrs(p)["pid"] for p in job_files(out).values()} - {os.getpid()}) == 1


def test_unreachable_scheduler_is_a_one_line_error(fake, monkeypatch):
    pytest.importorskip("dask.distributed")
    cfg, _ = fake
    monkeypatch.setattr(pools, "DASK_CONNECT_TIMEOUT", 1.0)
    with pytest.raises(InputError, match=r"--scheduler tcp://127.0.0.1:9: cannot connect to the Dask scheduler"):
        sweep.run_sweep(cfg, scheduler="tcp://127.0.0.1:9", stream=io.StringIO())


def test_progress_lines_count_skipped_jobs_and_estimate_time_left():
    t = [100.0]
    buf = io.StringIO()
    p = sweep.Progress(total=5, skipped=1, stream=buf, clock=lambda: t[0])
    assert p.eta() is None
    t[0] = 130.0
    line = p.job_finished("a__C1__s0", 29.6)
    assert line == "sweep: [2/5] a__C1__s0 ok 29.6 s | elapsed 0:30 | ETA 1:30"   # 3 left at 30 s each
    t[0] = 140.0
    line = p.job_finished("b__C1__s0", 3.0, error="ValueError: x")
    assert line == "sweep: [3/5] b__C1__s0 FAILED (ValueError: x) 3.0 s | elapsed 0:40 | ETA 0:40"
    assert buf.getvalue().splitlines() == [
        "sweep: [2/5] a__C1__s0 ok 29.6 s | elapsed 0:30 | ETA 1:30",
        "sweep: [3/5] b__C1__s0 FAILED (ValueError: x) 3.0 s | elapsed 0:40 | ETA 0:40"]
    assert [sweep.format_duration(s) for s in (0, 59.4, 61, 3599, 3600, 7384)] == \
        ["0:00", "0:59", "1:01", "59:59", "1:00:00", "2:03:04"]


def test_limit_threads_caps_at_numbas_pool():
    import numba
    before = numba.get_num_threads()
    try:
        assert sweep.limit_threads(1, set_env=False) == 1 and numba.get_num_threads() == 1
        big = numba.config.NUMBA_NUM_THREADS + 5
        assert sweep.limit_threads(big, set_env=False) == numba.config.NUMBA_NUM_THREADS
    finally:
        numba.set_num_threads(before)


def test_ctrl_c_stops_the_workers_keeps_whole_files_and_rerun_does_the_rest(fake):
    cfg, out = fake
    out.mkdir()
    (out / "slow").write_text("1.0")
    code = ("import sys; import sweep_fake_runner; from fasttrack.experiment import sweep\n"
            "sweep.RUNNER = sweep_fake_runner.RUNNER\n"
            f"from fasttrack import cli; sys.exit(cli.main(['sweep', {str(cfg)!r}, '--workers', '2']))")
    proc = subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 600          # generous: worker start-up is slow on a loaded machine
        while not (out / "jobs").is_dir() or not any((out / "jobs").glob("*.h5")):
            assert proc.poll() is None, "the sweep ended before any job"
            assert time.monotonic() < deadline, "no job finished within 10 minutes"
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        err = proc.communicate(timeout=60)[1]
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "sweep: interrupted with" in err and "rerun the sweep to do the rest" in err
    first = job_files(out)
    assert 1 <= len(first) < 4
    (out / "slow").unlink()
    res = sweep.run_sweep(cfg, workers=2, stream=io.StringIO())
    assert sorted(res.skipped) == sorted(first) and sorted(res.computed) == sorted(set(KEYS) - set(first))
    assert sorted(job_files(out)) == KEYS
    assert temporaries(out) == []


def _real_pipeline_config() -> Path:
    """configs/tiny.yaml, when it and every stage the real runner calls are there."""
    tiny = Path(__file__).resolve().parents[1] / "configs" / "tiny.yaml"
    if not tiny.is_file():
        pytest.skip("configs/tiny.yaml is not there yet")
    for mod in ("fasttrack.experiment.runner", "fasttrack.studio.take", "fasttrack.models.io"):
        pytest.importorskip(mod)
    if not hasattr(pytest.importorskip("fasttrack.models.train"), "train_from_data"):
        pytest.skip("fasttrack.models.train.train_from_data is not there yet")
    return tiny


def test_workers_ignore_sigint_so_ctrl_c_while_they_start_prints_no_traceback(fake):
    """A terminal's Ctrl-C reaches the whole process group: the workers start with SIGINT ignored."""
    cfg, out = fake
    before = signal.getsignal(signal.SIGINT)     # Python's handler; SIG_IGN when started in the background
    sweep.run_sweep(cfg, workers=2, jobs_only="*__s0", stream=io.StringIO())
    assert [bool(attrs(p)["sigint_ignored"]) for p in job_files(out).values()] == [True, True]
    assert signal.getsignal(signal.SIGINT) is before                          # this process: unchanged
    for p in job_files(out).values():
        p.unlink()
    code = ("import sys; import sweep_fake_runner; from fasttrack.experiment import sweep\n"
            "sweep.RUNNER = sweep_fake_runner.RUNNER\n"
            f"from fasttrack import cli; sys.exit(cli.main(['sweep', {str(cfg)!r}, '--workers', '2']))")
    proc = subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.PIPE, text=True,
                            start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        lines = []
        for line in proc.stderr:                  # the line printed just before the workers spawn
            lines.append(line)
            if " to run on " in line:
                break
        time.sleep(0.2)                           # the workers' interpreters are starting
        os.killpg(proc.pid, signal.SIGINT)        # as a terminal does: every process of the group
        err = "".join(lines) + proc.communicate(timeout=120)[1]
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130 and "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert "sweep: interrupted with" in err


def test_miniature_real_sweep_resumes_only_the_deleted_job(tmp_path):
    """The real runner on configs/tiny.yaml: two methods × two seeds, a few frames, 2 workers."""
    from fasttrack.config import load_config
    tiny = _real_pipeline_config()
    methods = [m.name for m in load_config(tiny).methods][:2]
    overrides = {"output": str(tmp_path / "out"), "evaluation": {"runs": 2},
                 "tracker": {"frames": 5, "methods": methods}}
    err = io.StringIO()
    res = sweep.run_sweep(tiny, workers=2, overrides=overrides, stream=err)
    assert res.failed == {} and len(res.computed) == 4 and res.report.is_file(), err.getvalue()
    files = job_files(tmp_path / "out")
    assert len(files) == 4 and {k.split("__")[0] for k in files} == set(methods)
    with h5py.File(tmp_path / "out" / "results.h5", "r") as f:
        assert sorted(k for k in f.keys() if isinstance(f[k], h5py.Group)) == sorted(files)
    victim = sorted(files)[-1]
    with h5py.File(files[victim], "r") as f:
        errors_before = f["errors"][()]
    mtimes = {k: p.stat().st_mtime_ns for k, p in files.items() if k != victim}
    files[victim].unlink()
    res = sweep.run_sweep(tiny, workers=2, overrides=overrides, stream=io.StringIO())
    assert res.computed == [victim] and sorted(res.skipped) == sorted(mtimes)
    assert {k: p.stat().st_mtime_ns for k, p in job_files(tmp_path / "out").items() if k != victim} == mtimes
    with h5py.File(files[victim], "r") as f:                  # same seed, same numbers
        assert (f["errors"][()] == errors_before).all()
