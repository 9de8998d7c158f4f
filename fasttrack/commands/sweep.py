"""``fasttrack sweep CONFIG``: run an experiment's jobs in parallel processes and collect one report.

Examples::

    fasttrack sweep configs/table4.yaml                        # loky, one worker per core
    fasttrack sweep configs/table4.yaml --workers 4 --threads-per-worker 2
    fasttrack sweep configs/table4.yaml --jobs-only 'crbm__*'  # a subset (glob on job keys)
    fasttrack sweep configs/table4.yaml --scheduler tcp://10.0.0.5:8786   # a Dask cluster

Jobs already on disk are skipped, so rerunning an interrupted sweep does only the
missing ones. Progress goes to stderr; the report path is printed on stdout.
"""
from __future__ import annotations

import argparse

from ..errors import InputError, RunError
from ..experiment.sweep import run_sweep
from .common import add_override_arguments, overrides_from

HELP = "run an experiment's jobs (methods x seeds x camera sets) in parallel processes and write one report"


def _positive(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}")
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {n}")
    return n


def add_arguments(p):
    p.add_argument("config", help="YAML config of the experiment")
    p.add_argument("--workers", type=_positive, default=None, metavar="N",
                   help="worker processes (default: local cores / threads per worker); ignored with "
                        "--scheduler, where every worker thread of the cluster takes jobs")
    p.add_argument("--backend", choices=["loky", "dask"], default=None,
                   help="loky: local processes (default); dask: a dask.distributed cluster "
                        "(--scheduler, or a local one)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask scheduler address, e.g. tcp://10.0.0.5:8786 (implies --backend dask; the "
                        "config's paths must be visible to every worker)")
    p.add_argument("--threads-per-worker", type=_positive, default=1, metavar="T",
                   help="Numba threads in each worker; BLAS/OpenMP pools are pinned to 1 (default 1)")
    p.add_argument("--jobs-only", default=None, metavar="PATTERN",
                   help="run only jobs whose key matches this glob (comma-separated globs allowed), "
                        "e.g. 'crbm__*' or '*__s0,*__s1'")
    p.add_argument("--verbose", action="store_true",
                   help="let every job print its per-frame progress too (interleaved across workers)")
    add_override_arguments(p)


def main(args) -> int:
    backend = args.backend or ("dask" if args.scheduler else "loky")
    if args.scheduler and backend != "dask":
        raise InputError(f"--scheduler {args.scheduler}: a scheduler address needs the dask backend; "
                         f"drop --backend {backend} or use --backend dask")
    result = run_sweep(args.config, workers=args.workers, backend=backend, scheduler=args.scheduler,
                       threads_per_worker=args.threads_per_worker, jobs_only=args.jobs_only,
                       overrides=overrides_from(args), verbose=args.verbose)
    if result.report is not None:
        print(result.report)
    if result.failed:
        keys = ", ".join(result.failed)
        raise RunError(f"{args.config}: {len(result.failed)} of {result.total} jobs failed ({keys}); "
                       f"the others are kept, fix the cause and rerun to do only these")
    return 0
