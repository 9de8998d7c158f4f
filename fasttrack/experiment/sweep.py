"""Run the jobs of an experiment in parallel processes and collect one report.

An experiment (one config) plans jobs ``methods × seeds × camera sets`` with
:func:`fasttrack.experiment.plan.plan_jobs`. A sweep is::

    prepare(cfg)                       # once, in this process: models, take, observation cache
    run_job(cfg, job, threads)         # each missing job, in a pool of worker processes
    collect(cfg, paths)                # results.h5 + report.md + plots

These come as a :class:`Runner` (default :data:`RUNNER`, the experiment layer's own functions);
tests pass another one (module-level functions, so it pickles by reference into the workers).

Workers receive only small picklable things — the config path, the resolved
output folder and the job's fields — and re-read what ``prepare`` wrote, so no
model or video crosses a process boundary.

Pools (joblib.Parallel, one task per job, finished jobs reported as they come; built in
:mod:`fasttrack.experiment.pools`):

* ``loky`` (default): ``workers`` local processes. Each is spawned with
  ``NUMBA_NUM_THREADS = threads_per_worker`` and every BLAS/OpenMP pool
  (``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS``, ...) at 1,
  so ``workers × threads_per_worker`` threads do the work (no oversubscription).
* ``dask``: joblib's dask backend on a ``dask.distributed`` cluster given by its
  scheduler address, where every worker thread of the cluster takes jobs (or a
  local cluster of ``workers`` processes when no address is given). The paths in the
  config must be visible to every worker (a shared file system). Dask's nanny already
  starts workers with the BLAS pools at 1; each task also sets the BLAS variables and calls
  ``numba.set_num_threads(threads_per_worker)``. Start workers with one thread
  each (``dask worker ADDRESS --nthreads 1``); ``threads_per_worker`` is Numba's.

Resume: a job whose file ``<output>/jobs/<key>.h5`` is current (``job_is_current``) is
skipped and counted as done. ``run_job`` writes atomically, so an interrupted sweep (Ctrl-C, a killed
worker) leaves only whole job files and a rerun computes just the missing ones.

A job that raises is reported (key and one-line error; the traceback goes to
``<output>/jobs/<key>.error.txt``) and the others go on; :func:`run_sweep` returns
the failures and the command exits non-zero naming them.
"""
from __future__ import annotations

import dataclasses
import fnmatch
import glob
import os
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional, TextIO

import numba
from joblib import Parallel, delayed, parallel_config

from ..config import load_config
from ..errors import InputError, RunError
from ..io import write_text
from .artefacts import job_is_current, prepare
from .collect import collect
from .plan import Job, job_path, plan_jobs
from .pools import dask_client, default_workers, limit_threads, one_line, pinned_loky_backend
from .runner import run_job


@dataclass(frozen=True)
class Runner:
    """What a sweep calls: ``plan_jobs(cfg)``, ``prepare(cfg, progress)``, ``run_job(cfg, job, threads,
    progress)``, ``collect(cfg, paths)``, ``job_path(cfg, job)``, ``job_is_current(cfg, job)`` and the
    ``Job`` type (rebuilt in the worker from its fields)."""
    plan_jobs: Callable
    prepare: Callable
    run_job: Callable
    collect: Callable
    job_path: Callable
    job_is_current: Callable
    Job: type


#: the experiment layer's runner
RUNNER = Runner(plan_jobs, prepare, run_job, collect, job_path, job_is_current, Job)

BACKENDS = ("loky", "dask")



# ----------------------------------------------------------------------------------------------
# results
# ----------------------------------------------------------------------------------------------

@dataclass
class SweepResult:
    """What a sweep did. ``paths``: every finished job file (skipped and computed), in plan order."""
    total: int
    skipped: list[str] = field(default_factory=list)     # keys whose file already existed
    computed: list[str] = field(default_factory=list)    # keys computed by this sweep
    failed: dict[str, str] = field(default_factory=dict)  # key → one-line error
    paths: list[Path] = field(default_factory=list)
    report: Optional[Path] = None


# ----------------------------------------------------------------------------------------------
# worker side
# ----------------------------------------------------------------------------------------------

def _silent(*args, **kwargs) -> None:
    """A progress callback that prints nothing."""


def _run_one(runner: Runner, config: str, overrides: dict, job_fields: dict, key: str, threads: int,
             in_process: bool = False, verbose: bool = False) -> dict:
    """Worker task: load the config, rebuild the Job, run it. Never raises for a job's error.

    ``in_process``: the task runs in the sweep's own process (one worker), whose environment
    and Numba thread count are left as they were. Unless ``verbose``, ``run_job`` gets a silent
    ``progress`` (the sweep prints one line per finished job).
    """
    t0 = time.perf_counter()
    out = dict(key=key, path=None, error=None, seconds=0.0, pid=os.getpid(), threads=0)
    numba_before = None
    try:
        if in_process:
            numba_before = numba.get_num_threads()
        out["threads"] = limit_threads(threads, set_env=not in_process)
        cfg = load_config(config, overrides)
        kwargs = {} if verbose else {"progress": _silent}
        path = runner.run_job(cfg, runner.Job(**job_fields), threads, **kwargs)
        out["path"] = str(path)
        (Path(overrides["output"]) / "jobs" / f"{key}.error.txt").unlink(missing_ok=True)
    except Exception as e:  # a job's failure is data; the pool goes on
        out["error"] = one_line(e)
        try:
            write_text(Path(overrides["output"]) / "jobs" / f"{key}.error.txt", traceback.format_exc())
        except Exception:
            pass
    finally:
        if numba_before is not None:
            numba.set_num_threads(numba_before)
    out["seconds"] = time.perf_counter() - t0
    return out


# ----------------------------------------------------------------------------------------------
# progress
# ----------------------------------------------------------------------------------------------

def format_duration(seconds: float) -> str:
    """``h:mm:ss`` (or ``m:ss`` under an hour) of a non-negative duration."""
    s = int(round(max(0.0, seconds)))
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class Progress:
    """One line per finished job: ``[done/total] key ok 3.2 s | elapsed 0:12 | ETA 0:40``.

    ``done`` counts skipped (already on disk), computed and failed jobs. The ETA is the
    remaining job count over the throughput of this sweep so far (jobs finished / elapsed).
    """

    def __init__(self, total: int, skipped: int, stream: TextIO | None = None, clock=time.monotonic):
        self.total, self.done, self.finished_here = total, skipped, 0
        self.stream = stream if stream is not None else sys.stderr
        self.clock = clock
        self.t0 = clock()

    def eta(self) -> float | None:
        if self.finished_here == 0:
            return None
        return (self.total - self.done) * (self.clock() - self.t0) / self.finished_here

    def job_finished(self, key: str, seconds: float, error: str | None = None) -> str:
        self.done += 1
        self.finished_here += 1
        eta = self.eta()
        status = f"FAILED ({error})" if error else "ok"
        width = len(str(self.total))
        line = (f"sweep: [{self.done:>{width}}/{self.total}] {key} {status} {seconds:.1f} s"
                f" | elapsed {format_duration(self.clock() - self.t0)}"
                f" | ETA {format_duration(eta) if eta is not None else '?'}")
        self.say(line)
        return line

    def say(self, text: str) -> None:
        print(text, file=self.stream, flush=True)


# ----------------------------------------------------------------------------------------------
# parent side
# ----------------------------------------------------------------------------------------------

def select_jobs(jobs: list, pattern: str | None, config: str = "") -> list:
    """Jobs whose key matches one of the comma-separated glob ``pattern`` s (all if None)."""
    if not pattern:
        return list(jobs)
    pats = [p.strip() for p in pattern.split(",") if p.strip()]
    chosen = [j for j in jobs if any(fnmatch.fnmatchcase(j.key, p) for p in pats)]
    if not chosen:
        keys = ", ".join(j.key for j in jobs[:6]) + (", ..." if len(jobs) > 6 else "")
        raise InputError(f"{config}: --jobs-only {pattern!r} matches none of the {len(jobs)} planned jobs "
                         f"({keys}); use a glob on these keys, e.g. 'crbm__*'")
    return chosen


def remove_temporaries(paths) -> int:
    """Delete the temporaries that :func:`fasttrack.io.atomic_path` left beside ``paths``; return the count.

    A worker killed while writing (a stopped pool kills every worker) leaves
    ``.<stem>.<random>.tmp<suffix>``; only those of jobs about to be rerun are removed, so a
    second sweep writing other jobs into the same folder is not disturbed.
    """
    n = 0
    for p in paths:
        p = Path(p)
        for tmp in p.parent.glob(f".{glob.escape(p.stem)}.*.tmp{glob.escape(p.suffix)}"):
            tmp.unlink(missing_ok=True)
            n += 1
    return n


def run_sweep(config, *, workers: int | None = None, backend: str | None = None, scheduler: str | None = None,
              threads_per_worker: int = 1, jobs_only: str | None = None, overrides: dict | None = None,
              runner: Runner | None = None, verbose: bool = False, stream: TextIO | None = None) -> SweepResult:
    """prepare → run every missing job in parallel → collect; see the module docstring.

    ``config``: path of the YAML config (workers re-load it); ``overrides``: mapping merged
    into it (as in :func:`fasttrack.config.load_config`); ``runner``: the :class:`Runner`
    (default :data:`RUNNER`); ``verbose``: let each job print its own progress
    (per-frame lines, interleaved across workers). ``scheduler`` (a Dask scheduler address)
    implies ``backend="dask"``; the default backend is ``"loky"``. Returns a :class:`SweepResult`;
    a failed job does not raise (see ``SweepResult.failed``), a pool that breaks raises
    RunError, Ctrl-C re-raises KeyboardInterrupt after a line saying what is on disk.
    """
    runner = runner or RUNNER
    config = str(Path(config).resolve())
    if scheduler:
        if backend not in ("dask", None):
            raise InputError(f"--scheduler {scheduler}: a scheduler address needs the dask backend, "
                             f"not {backend!r}; drop --backend or use --backend dask")
        backend = "dask"
    backend = backend or "loky"
    if backend not in BACKENDS:
        raise InputError(f"backend {backend!r} is unknown; use one of {', '.join(BACKENDS)}")
    if workers is not None and workers < 1:
        raise InputError(f"--workers {workers}: must be at least 1")
    if threads_per_worker < 1:
        raise InputError(f"--threads-per-worker {threads_per_worker}: must be at least 1")

    cfg = load_config(config, overrides)
    # workers may run in another folder: pin the output folder this process resolved
    overrides = dict(overrides or {}, output=str(Path(cfg.output).resolve()))
    cfg = load_config(config, overrides)
    stream = stream if stream is not None else sys.stderr

    def say(text):
        print(text, file=stream, flush=True)

    # prepare first: the plan needs the take's camera names, and prepare reuses what is fresh
    say(f"sweep: preparing {cfg.name} ...")
    runner.prepare(cfg, progress=lambda *a, **k: say("prepare: " + " ".join(str(x) for x in a)))
    jobs = select_jobs(list(runner.plan_jobs(cfg)), jobs_only, config)
    paths = {j.key: Path(runner.job_path(cfg, j)) for j in jobs}
    if len(paths) != len(jobs):
        raise RunError(f"{config}: the runner planned two jobs with the same key; job keys must be unique")
    done = {j.key: bool(runner.job_is_current(cfg, j)) for j in jobs}
    todo = [j for j in jobs if not done[j.key]]
    result = SweepResult(total=len(jobs), skipped=[j.key for j in jobs if done[j.key]])

    if todo:
        if backend == "loky":
            workers = min(workers or default_workers(threads_per_worker), len(todo))
        elif not scheduler:
            workers = workers or default_workers(threads_per_worker)
        where = (f"{workers} loky worker(s)" if backend == "loky"
                 else f"dask cluster {scheduler or 'on this machine'}")
        say(f"sweep: {len(jobs)} jobs, {len(result.skipped)} already done, {len(todo)} to run on "
            f"{where} x {threads_per_worker} Numba thread(s)")
        removed = remove_temporaries([paths[j.key] for j in todo])
        if removed:
            say(f"sweep: removed {removed} half-written file(s) of jobs that were stopped before")
        progress = Progress(len(jobs), len(result.skipped), stream)
        _execute(todo, config, overrides, runner, threads_per_worker, backend, scheduler, workers,
                 progress, result, paths, verbose)
    else:
        say(f"sweep: all {len(jobs)} jobs already done")

    result.paths = [paths[j.key] for j in jobs if j.key not in result.failed and paths[j.key].exists()]
    if result.paths:
        result.report = Path(runner.collect(cfg, result.paths))
    return result


def _execute(todo, config, overrides, runner, threads, backend, scheduler, n_workers, progress, result,
             paths, verbose):
    def count_done():
        return sum(p.exists() for p in paths.values())

    def tasks(in_process):
        for j in todo:
            fields = {f.name: getattr(j, f.name) for f in dataclasses.fields(j)}
            yield delayed(_run_one)(runner, config, overrides, fields, j.key, threads, in_process, verbose)

    def consume(outputs):
        for out in outputs:
            expected = paths[out["key"]]
            if not out["error"] and Path(out["path"]).resolve() != expected.resolve():
                out["error"] = (f"run_job wrote {out['path']}, not {expected} where the sweep looks for "
                                f"finished jobs; fix the runner's job path")
            if out["error"]:
                result.failed[out["key"]] = out["error"]
            else:
                result.computed.append(out["key"])
            progress.job_finished(out["key"], out["seconds"], out["error"])

    def broken(e):
        return RunError(f"{config}: the worker pool failed ({one_line(e)}) with {count_done()} of "
                        f"{progress.total} job files on disk; they are kept, rerun the sweep to do the rest")

    try:
        if backend == "loky":
            n = min(n_workers, len(todo))
            # n == 1 runs in this process (joblib's sequential backend): leave its environment alone
            pool = pinned_loky_backend()
            with parallel_config(backend=pool, inner_max_num_threads=threads):
                consume(Parallel(n_jobs=n, batch_size=1, return_as="generator_unordered")(tasks(n == 1)))
            pool.shutdown()
        else:
            with dask_client(scheduler, n_workers) as client:
                if sum(client.ncores().values()) > 1:
                    with parallel_config(backend="dask", client=client):
                        consume(Parallel(n_jobs=-1, batch_size=1,
                                         return_as="generator_unordered")(tasks(False)))
                else:  # joblib runs a one-thread cluster's work in this process; submit it instead
                    from dask.distributed import as_completed
                    futures = [client.submit(t[0], *t[1], pure=False, **t[2]) for t in tasks(False)]
                    consume(f.result() for f in as_completed(futures, loop=client.loop))
    except KeyboardInterrupt:
        progress.say(f"sweep: interrupted with {count_done()} of {progress.total} job files on disk; "
                     f"finished job files are kept, rerun the sweep to do the rest")
        raise
    except (RunError, InputError):
        raise
    except Exception as e:  # a killed worker, a lost scheduler
        raise broken(e) from e
