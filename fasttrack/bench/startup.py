"""``fasttrack bench startup``: time to the first tracked frame of ``fasttrack track``, cold and warm.

Each figure is one fresh process, ``fasttrack track CONFIG --method METHOD --frames 3 --output RUN``
(the two initial frames and the first tracked one), timed from its start to its exit: the imports,
the artefact checks, loading (or compiling) the kernels, the first frame and writing the job file.

* cold: with a fresh, empty Numba cache folder (``NUMBA_CACHE_DIR``), as after an install — every
  kernel the tracker uses is compiled;
* warm: the same command again with that cache filled (the median over the repeats, at most 3).

The config is the README's main job (``configs/quickstart.yaml``; ``FASTTRACK_BENCH_STARTUP``
names another, ``CONFIG[:METHOD]``, METHOD default ``crbm``). The run folder is a temporary copy of
the config's output folder (models, take, observations) when it has them; otherwise a first,
untimed run makes them (training and rendering: minutes). Wall seconds are printed with the child's
CPU seconds (user + system), which other load on the machine inflates much less.
"""
from __future__ import annotations

import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: environment variable naming another CONFIG[:METHOD]
STARTUP_ENV = "FASTTRACK_BENCH_STARTUP"
#: the default config (the README's main job) and method
DEFAULT_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "quickstart.yaml"
DEFAULT_METHOD = "crbm"
#: frames of the timed command: the two initial frames and the first tracked one
FRAMES = 3
#: what of a run folder the copy takes (the artefacts a track reads and their stamps)
COPIED = ("models", "take", "observations.h5", "observations.h5.stamp", ".digests.json", "config.yaml")


def _target() -> tuple[Path, str]:
    spec = os.environ.get(STARTUP_ENV, "").strip()
    if not spec:
        return DEFAULT_CONFIG, DEFAULT_METHOD
    path, _, method = spec.partition(":")
    return Path(path).resolve(), method or DEFAULT_METHOD


def _output_of(config: Path) -> Path | None:
    from ..config import load_config
    try:
        return Path(load_config(str(config)).output)
    except Exception:                                   # noqa: BLE001 — only a hint where to copy from
        return None


def _copy_artefacts(src: Path | None, dst: Path) -> bool:
    dst.mkdir(parents=True, exist_ok=True)
    if src is None or not (src / "models").is_dir() or not (src / "observations.h5").is_file():
        return False
    for name in COPIED:
        s = src / name
        if s.is_dir():
            shutil.copytree(s, dst / name, copy_function=shutil.copy2, dirs_exist_ok=True)
        elif s.is_file():
            shutil.copy2(s, dst / name)
    return True


def timed_track(config: Path, method: str, run: Path, cache: Path | None, frames: int = FRAMES) -> tuple[float, float, int]:
    """(wall s, child CPU s, exit code) of one ``fasttrack track`` process on ``run`` (its job files
    removed first, so the frames are tracked), with ``NUMBA_CACHE_DIR=cache`` (None: the default)."""
    shutil.rmtree(run / "jobs", ignore_errors=True)
    env = dict(os.environ)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    cmd = [sys.executable, "-m", "fasttrack.cli", "track", str(config), "--method", method, "--frames", str(frames),
           "--output", str(run)]
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    if proc.returncode != 0:
        tail = (proc.stderr or "").strip().splitlines()[-1:] or [""]
        print(f"  (fasttrack track exited {proc.returncode}: {tail[0]})")
    return wall, cpu, proc.returncode


def run(args) -> None:
    import numpy as np
    repeats = max(1, min(3, int(getattr(args, "repeats", 3) or 3)))
    config, method = _target()
    tmp = Path(tempfile.mkdtemp(prefix="fasttrack-startup-"))
    try:
        run_dir = tmp / "run"
        copied = _copy_artefacts(_output_of(config), run_dir)
        print(f"fasttrack track {config.name} --method {method} --frames {FRAMES} (2 initial frames + the first "
              f"tracked one), one fresh process per figure; run folder: "
              f"{'a copy of the config output' if copied else 'made by a first, untimed run'}; load average "
              f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
        wall, cpu, rc = timed_track(config, method, run_dir, None)          # artefacts current, default cache
        if rc != 0:
            print("startup: the preparing run failed; no figures")
            return
        if not copied:
            print(f"  preparing run (artefacts made, default kernel cache): {wall:.1f} s")
        cache = tmp / "numba-cache"
        wall_c, cpu_c, _ = timed_track(config, method, run_dir, cache)
        warm = [timed_track(config, method, run_dir, cache)[:2] for _ in range(repeats)]
        print(f"{'time to first frame':28s} {'wall s':>8s} {'CPU s':>8s}")
        print(f"{'cold (fresh Numba cache)':28s} {wall_c:8.2f} {cpu_c:8.2f}")
        print(f"{f'warm (median of {repeats})':28s} {np.median([w for w, _ in warm]):8.2f} "
              f"{np.median([c for _, c in warm]):8.2f}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
