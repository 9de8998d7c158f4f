"""The busy-machine switches and bench options: the threading mode, the competing process of
``bench --load``, the per-stage profile of a tracked frame, the start-up area's helpers."""
import os
import subprocess
import sys
import time
import types

import numba
import pytest

from fasttrack import _jit
from fasttrack.bench import CompetingLoad


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def test_competing_load_runs_one_busy_process_and_stops_it():
    with CompetingLoad() as load:
        (pid,) = load.pids
        assert _alive(pid)
        time.sleep(0.3)
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().split()
        assert int(fields[13]) + int(fields[14]) > 0          # it has used CPU time: a busy loop
    assert not _alive(pid) and load.pids == []


def test_threading_mode_default_and_refusal(monkeypatch):
    monkeypatch.delenv("FASTTRACK_THREADING", raising=False)
    assert _jit.threading_mode() == _jit.DEFAULT_THREADING == "omp-passive"
    monkeypatch.setenv("FASTTRACK_THREADING", "workqueue")
    assert _jit.threading_mode() == "workqueue"
    monkeypatch.setenv("FASTTRACK_THREADING", "spin-forever")
    with pytest.raises(ValueError, match="FASTTRACK_THREADING must be one of"):
        _jit.threading_mode()


def test_apply_threading_leaves_what_the_environment_names(monkeypatch):
    monkeypatch.setattr(numba.config, "THREADING_LAYER", "default")
    monkeypatch.setenv("OMP_WAIT_POLICY", "ACTIVE")
    monkeypatch.delenv("NUMBA_THREADING_LAYER", raising=False)
    _jit.apply_threading("omp-passive")
    assert numba.config.THREADING_LAYER == "omp" and os.environ["OMP_WAIT_POLICY"] == "ACTIVE"
    monkeypatch.delenv("OMP_WAIT_POLICY")
    monkeypatch.setenv("NUMBA_THREADING_LAYER", "workqueue")
    monkeypatch.setattr(numba.config, "THREADING_LAYER", "workqueue")
    _jit.apply_threading("omp-passive")
    assert numba.config.THREADING_LAYER == "workqueue" and os.environ["OMP_WAIT_POLICY"] == "PASSIVE"


@pytest.mark.parametrize("mode,layer,wait", [("omp-passive", "omp", "PASSIVE"), ("workqueue", "workqueue", "unset")])
def test_a_fresh_process_runs_its_kernels_on_the_mode_it_names(mode, layer, wait):
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_THREADING_LAYER", "OMP_WAIT_POLICY")}
    env["FASTTRACK_THREADING"] = mode
    code = ("import numpy as np, numba\nfrom fasttrack._jit import pjit, threading_line\n"
            "f = pjit(cache=False)(lambda a: a.sum())\nf(np.ones(8))\nprint(threading_line())\n")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
    assert f"FASTTRACK_THREADING={mode}: numba threading layer {layer}," in out
    assert f"OMP_WAIT_POLICY={wait}," in out


def test_prediction_is_the_same_on_every_threading_mode():
    """Results do not depend on the threading layer or its wait policy."""
    code = ("import numpy as np\nfrom fasttrack.models.params import init_params\n"
            "from fasttrack.models.predict import predict_keys\n"
            "rng = np.random.default_rng(3); p = init_params(3, 6, 10, 2, rng, scale=0.6)\n"
            "h = rng.normal(size=(53, 12)); k = rng.integers(0, 2**64, size=53, dtype=np.uint64)\n"
            "x, c = predict_keys(p, h, 12, 1.0, k, 'float32')\n"
            "print(x.tobytes().hex()[:4000], c.tolist())\n")
    outs = []
    for mode in ("omp-passive", "workqueue"):
        env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_THREADING_LAYER", "OMP_WAIT_POLICY")}
        env["FASTTRACK_THREADING"] = mode
        outs.append(subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                                   check=True).stdout)
    assert outs[0] == outs[1] and len(outs[0]) > 100


def test_cli_builds_only_the_command_it_runs():
    from fasttrack.cli import COMMANDS, build_parser
    one = build_parser("bench")
    sub = next(a for a in one._actions if a.dest == "command")
    assert list(sub.choices) == ["bench"]
    every = build_parser()
    sub = next(a for a in every._actions if a.dest == "command")
    assert set(sub.choices) <= set(COMMANDS) and "track" in sub.choices and "bench" in sub.choices


def test_bench_options_parse():
    from fasttrack.cli import build_parser
    args = build_parser("bench").parse_args(["bench", "track", "--profile", "--load", "--quick"])
    assert args.area == "track" and args.profile and args.load and args.quick


def test_stage_clock_counts_nested_calls_once():
    from fasttrack.bench.profile import _StageClock
    clock = _StageClock()
    inner = clock.wrap("resampling", lambda: sum(range(1000)))
    outer = clock.wrap("resampling", lambda: inner() + inner())
    outer()
    once = clock.seconds["resampling"]
    assert once > 0
    clock2 = _StageClock()
    inner2 = clock2.wrap("resampling", lambda: sum(range(1000)))
    inner2()
    inner2()
    assert clock2.seconds["resampling"] > 0 and clock.depth == 0 and clock2.depth == 0


def test_profile_prints_every_stage(capsys):
    from fasttrack.bench import track as bt
    from fasttrack.bench.profile import PROFILE_STAGES
    args = types.SimpleNamespace(quick=True, repeats=3, profile=True)
    old = numba.get_num_threads()
    bt.run(args)
    out = capsys.readouterr().out
    assert numba.get_num_threads() == old
    for stage in PROFILE_STAGES:
        assert out.count(f"  {stage} ") >= 2, stage
    assert "CRBM (SIR), 1/2 res" in out and "APF-5 1/4 res" in out and "frames/s" in out


def test_startup_copies_the_artefacts_a_track_reads(tmp_path):
    from fasttrack.bench.startup import COPIED, _copy_artefacts
    src = tmp_path / "src"
    (src / "models").mkdir(parents=True)
    (src / "models" / "m.h5").write_bytes(b"x")
    (src / "take" / "video").mkdir(parents=True)
    (src / "observations.h5").write_bytes(b"o")
    (src / "jobs").mkdir()
    (src / "jobs" / "j.h5").write_bytes(b"j")
    dst = tmp_path / "dst"
    assert _copy_artefacts(src, dst)
    assert (dst / "models" / "m.h5").read_bytes() == b"x" and (dst / "observations.h5").is_file()
    assert not (dst / "jobs").exists() and "jobs" not in COPIED
    assert os.stat(dst / "models" / "m.h5").st_mtime == os.stat(src / "models" / "m.h5").st_mtime
    assert not _copy_artefacts(tmp_path / "nothing", tmp_path / "dst2")
    assert not _copy_artefacts(None, tmp_path / "dst3")


def test_busy_machine_tool_refuses_an_unknown_mode(capsys):
    import importlib.util
    from pathlib import Path
    spec = importlib.util.spec_from_file_location(
        "busy_machine", Path(__file__).resolve().parents[1] / "tools" / "busy_machine.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    assert tool.main(["--modes", "spin-forever", "--rounds", "1", "--inner", "1"]) == 1
    assert "spin-forever: failed" in capsys.readouterr().err
