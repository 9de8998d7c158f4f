"""A stand-in for the experiment runner (a :class:`fasttrack.experiment.sweep.Runner`), for tests of fasttrack sweep.

It plans ``methods × seeds × one camera set`` from a real config, and its jobs do a
little seeded NumPy work and record, per job, the worker's pid, Numba's thread count
and the BLAS variables. Flag files under the output folder steer it:
``fail-<key>`` makes that job raise, ``crash-<key>`` kills its worker process,
``slow`` (holding seconds) makes every job sleep first.
Every computation appends its key to ``<output>/calls.log``. :data:`RUNNER` is what the tests
hand to the sweep; its functions pickle by reference into the worker processes.
"""
from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import h5py
import numba
import numpy as np

from fasttrack.config import dump_config
from fasttrack.io import atomic_path, write_text

from fasttrack.experiment.plan import Job  # the real job key: the sweep must see the same
from fasttrack.experiment.sweep import Runner

METHODS = ("baseline", "crbm")
CAMERAS = ("C1", "C2")


def plan_jobs(cfg) -> list[Job]:
    methods = cfg.tracker.methods or METHODS
    seeds = range(cfg.evaluation.seed_base, cfg.evaluation.seed_base + cfg.evaluation.runs)
    return [Job(m, s, CAMERAS) for m in methods for s in seeds]


def prepare(cfg, progress=None):
    out = Path(cfg.output)
    if progress:
        progress("writing the shared table")
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "config.yaml", dump_config(cfg))          # a run folder, as the real prepare makes
    with open(out / "prepare.log", "a") as f:
        f.write("prepare\n")
    table = out / "prepared.json"
    if not table.exists():
        write_text(table, json.dumps({"scale": 2.0}))
    return table


def job_path(cfg, job: Job) -> Path:
    return Path(cfg.output) / "jobs" / f"{job.key}.h5"


def job_is_current(cfg, job: Job) -> bool:
    return job_path(cfg, job).exists()


def run_job(cfg, job: Job, threads: int = 0, progress=None) -> Path:
    out = Path(cfg.output)
    path = job_path(cfg, job)
    if path.exists():
        return path
    scale = json.loads((out / "prepared.json").read_text())["scale"]    # re-read what prepare wrote
    if (out / "slow").exists():
        time.sleep(float((out / "slow").read_text() or 1))
    if (out / f"crash-{job.key}").exists():
        os._exit(3)
    if (out / f"fail-{job.key}").exists():
        raise ValueError(f"job {job.key} was told to fail\nsecond line")
    with open(out / "calls.log", "a") as f:
        f.write(job.key + "\n")
    rng = np.random.default_rng(job.seed)
    value = scale * rng.standard_normal(8).sum() + (1000.0 if job.method == "crbm" else 0.0)
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as h:
        h["value"] = value
        h.attrs["pid"] = os.getpid()
        h.attrs["numba_threads"] = numba.get_num_threads()
        h.attrs["threads_arg"] = threads
        h.attrs["openblas"] = os.environ.get("OPENBLAS_NUM_THREADS", "")
        h.attrs["omp"] = os.environ.get("OMP_NUM_THREADS", "")
        h.attrs["numba_env"] = os.environ.get("NUMBA_NUM_THREADS", "")
        h.attrs["sigint_ignored"] = signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        h.attrs["progress"] = "none" if progress is None else getattr(progress, "__name__", "?")
    return path


def collect(cfg, paths: list[Path]) -> Path:
    out = Path(cfg.output)
    lines = ["# report", ""]
    for p in paths:
        with h5py.File(p, "r") as h:
            lines.append(f"{Path(p).stem} {float(h['value'][()]):.6f}")
    report = out / "report.md"
    write_text(report, "\n".join(lines) + "\n")
    return report


RUNNER = Runner(plan_jobs, prepare, run_job, collect, job_path, job_is_current, Job)
