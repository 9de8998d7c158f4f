"""The background warm-up of a cold kernel cache (fasttrack.experiment.warmup): when it starts, what it compiles."""
import subprocess

import pytest

from fasttrack.experiment import warmup


def test_warm_calls_the_kernels_a_run_compiles_last():
    """warm() runs the training, prediction and likelihood kernels on tiny inputs without error, and
    afterwards the likelihood kernel (the test of start_background) has a compiled signature."""
    from fasttrack.tracking.scoring import pose_likelihood_kernel
    from fasttrack.models.cd import _cd_fused
    from fasttrack.models.predict import _predict_kernel
    warmup.warm()
    for k in (pose_likelihood_kernel, _cd_fused, _predict_kernel):
        assert k.signatures, k
    assert len({str(s[5].dtype) for s in _predict_kernel.signatures}) == 2        # float32 and float64 weights


@pytest.mark.parametrize("env, cached, starts", [
    ({}, False, True),
    ({}, True, False),
    ({"FASTTRACK_WARMUP": "0"}, False, False),
    ({"NUMBA_DISABLE_JIT": "1"}, False, False),
])
def test_start_background_only_on_a_cold_cache(monkeypatch, env, cached, starts):
    for key in ("FASTTRACK_WARMUP", "NUMBA_DISABLE_JIT"):
        monkeypatch.delenv(key, raising=False)
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    monkeypatch.setattr(warmup, "kernels_cached", lambda: cached)
    monkeypatch.setattr(warmup, "_started", False)
    monkeypatch.setattr(warmup, "_cache_folder", lambda: None)
    launched = []

    class FakePopen:
        def __init__(self, cmd, **kw):
            launched.append((cmd, kw))
            self.pid = 12345

    monkeypatch.setattr(subprocess, "Popen", FakePopen)
    child = warmup.start_background()
    assert (child is not None) == starts
    if starts:
        cmd, kw = launched[0]
        assert cmd[1:] == ["-m", "fasttrack.experiment.warmup"]
        assert kw["stdout"] is subprocess.DEVNULL and kw["start_new_session"]
    else:
        assert not launched


def _cold(monkeypatch, folder):
    monkeypatch.delenv("FASTTRACK_WARMUP", raising=False)
    monkeypatch.delenv("NUMBA_DISABLE_JIT", raising=False)
    monkeypatch.setattr(warmup, "kernels_cached", lambda: False)
    monkeypatch.setattr(warmup, "_started", False)
    monkeypatch.setattr(warmup, "_cache_folder", lambda: str(folder))


class _Popen:
    def __init__(self, launched):
        self.launched = launched

    def __call__(self, cmd, **kw):
        self.launched.append(cmd)
        return type("P", (), {"pid": 4242})()


def test_one_child_at_a_time(monkeypatch, tmp_path):
    """A process starts one child; a live child's lock file stops another process from starting a
    second; a stale lock (no such process) does not."""
    import os
    _cold(monkeypatch, tmp_path)
    launched = []
    monkeypatch.setattr(subprocess, "Popen", _Popen(launched))
    assert warmup.start_background() is not None
    assert warmup.start_background() is None                  # the same process: not twice
    assert len(launched) == 1
    monkeypatch.setattr(warmup, "_started", False)             # another process, the child running
    (tmp_path / warmup.LOCK_NAME).write_text(str(os.getpid()))
    assert warmup.start_background() is None and len(launched) == 1
    (tmp_path / warmup.LOCK_NAME).write_text("999999999")      # a lock left by a child that died
    assert warmup.start_background() is not None and len(launched) == 2


def test_the_child_releases_its_lock(monkeypatch, tmp_path):
    _cold(monkeypatch, tmp_path)
    seen = []
    monkeypatch.setattr(warmup, "warm", lambda: seen.append((tmp_path / warmup.LOCK_NAME).read_text()))
    warmup.main()
    import os
    assert seen == [str(os.getpid())]
    assert not (tmp_path / warmup.LOCK_NAME).exists()


def test_a_failed_start_is_not_an_error(monkeypatch, tmp_path):
    _cold(monkeypatch, tmp_path)

    def fail(*a, **kw):
        raise OSError("no processes left")

    monkeypatch.setattr(subprocess, "Popen", fail)
    assert warmup.start_background() is None
