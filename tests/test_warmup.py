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


def test_a_failed_start_is_not_an_error(monkeypatch):
    monkeypatch.delenv("FASTTRACK_WARMUP", raising=False)
    monkeypatch.delenv("NUMBA_DISABLE_JIT", raising=False)
    monkeypatch.setattr(warmup, "kernels_cached", lambda: False)

    def fail(*a, **kw):
        raise OSError("no processes left")

    monkeypatch.setattr(subprocess, "Popen", fail)
    assert warmup.start_background() is None
