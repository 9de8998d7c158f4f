"""The process pools a sweep runs its jobs on: joblib's loky processes, pinned, or a Dask cluster.

* :func:`pinned_loky_backend`: loky workers spawned with ``NUMBA_NUM_THREADS = threads_per_worker``
  and every BLAS/OpenMP pool at 1 (:data:`SINGLE_THREAD_VARS`), with SIGINT ignored so that a
  terminal's Ctrl-C reaches only the sweep, which stops the pool (:func:`sigint_ignored`);
* :class:`dask_client`: a ``dask.distributed`` client on a scheduler address, or on a local cluster;
* :func:`limit_threads`: what a worker does first (its pools pinned, Numba's count in effect).
"""
from __future__ import annotations

import os
import re
import signal
import threading
from typing import Callable

import joblib
import numba
from joblib._parallel_backends import LokyBackend

from ..errors import FasttrackError, InputError


def one_line(exc: BaseException) -> str:
    """``exc`` as one line: its type (unless it is one of ours) and its text, long pool messages cut."""
    text = " ".join(str(exc).split())
    if len(text) > 200:  # loky's and dask's long explanations: first sentence and any exit codes
        codes = re.search(r"exit codes of the workers are (\{.*?\})", text)
        text = text.split(". ")[0] + (f" (worker exit codes {codes.group(1)})" if codes else "")
    if isinstance(exc, FasttrackError):
        return text or type(exc).__name__
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


#: seconds to wait for a Dask scheduler to answer
DASK_CONNECT_TIMEOUT = 30.0

#: thread pools pinned to one thread in every worker (Numba gets ``threads_per_worker``)
SINGLE_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
                      "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")


def limit_threads(threads: int, set_env: bool = True) -> int:
    """Pin this process: BLAS/OpenMP pools at 1 and Numba at ``threads``; return Numba's count.

    The variables only act on libraries loaded after the call; ``numba.set_num_threads`` acts at
    once but cannot exceed the pool size Numba started with (``NUMBA_NUM_THREADS`` of the worker's
    spawn environment), so the count in effect is returned.
    """
    if set_env:
        for var in SINGLE_THREAD_VARS:
            os.environ[var] = "1"
    n = max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS))
    numba.set_num_threads(n)
    return n


def pinned_loky_backend():
    """joblib's loky backend whose workers start with Numba at ``inner_max_num_threads`` and BLAS at 1.

    joblib's own loky backend sets every pool variable, BLAS included, to
    ``inner_max_num_threads``; numpy has loaded its BLAS before a task runs, so the
    BLAS count must be right in the spawn environment.
    """
    class PinnedLokyBackend(LokyBackend):
        def _prepare_worker_env(self, n_jobs):
            env = super()._prepare_worker_env(n_jobs)
            for var in SINGLE_THREAD_VARS:
                env[var] = "1"
            env["NUMBA_NUM_THREADS"] = str(self.inner_max_num_threads or 1)
            return env

        def configure(self, *args, **kwargs):
            n_jobs = sigint_ignored(super().configure)(*args, **kwargs)  # the executor may spawn here
            executor = getattr(self, "_workers", None)
            spawn = getattr(executor, "_adjust_process_count", None)
            if spawn is not None and not getattr(spawn, "ignores_sigint", False):
                executor._adjust_process_count = sigint_ignored(spawn)
            self.executor = executor
            return n_jobs

        def shutdown(self):
            """Stop the workers now, not at interpreter exit (where a Ctrl-C prints a traceback)."""
            executor = getattr(self, "executor", None)
            if executor is not None:
                executor.shutdown(wait=True)

    return PinnedLokyBackend()


def sigint_ignored(spawn: Callable) -> Callable:
    """``spawn`` run with SIGINT ignored, so the worker processes it starts inherit the ignore.

    A terminal's Ctrl-C goes to the whole process group, and a worker interrupted while its
    interpreter starts prints a traceback. An ignored signal stays ignored across fork and exec
    (and Python then installs no handler), so the workers never see SIGINT: this process gets it,
    stops the pool and says what is on disk. (A signal *mask* would not do: the multiprocessing
    resource tracker unblocks SIGINT while a worker is launched.) Python sets handlers in the main
    thread only; a worker the pool respawns from another thread starts unprotected. A Ctrl-C in
    the milliseconds of a spawn is dropped; the next one stops the sweep.
    """
    def ignoring(*args, **kwargs):
        if threading.current_thread() is not threading.main_thread():
            return spawn(*args, **kwargs)
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            return spawn(*args, **kwargs)
        finally:
            signal.signal(signal.SIGINT, old)

    ignoring.ignores_sigint = True
    return ignoring


def default_workers(threads_per_worker: int = 1) -> int:
    """Local cores (joblib.cpu_count, which honours affinity and cgroup quotas) over threads per worker."""
    return max(1, joblib.cpu_count() // max(1, threads_per_worker))


class dask_client:
    """Context: a dask.distributed Client on ``scheduler``, or on a local cluster of ``n_workers``."""

    def __init__(self, scheduler, n_workers):
        self.scheduler, self.n_workers = scheduler, n_workers
        self.cluster = self.client = None

    def __enter__(self):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError as e:
            raise InputError(f"the dask backend needs dask.distributed ({e}); "
                             f"install it with: pip install 'dask[distributed]'") from e
        if self.scheduler:
            try:
                self.client = Client(self.scheduler, timeout=DASK_CONNECT_TIMEOUT, set_as_default=False)
            except (OSError, TimeoutError, ValueError) as e:
                raise InputError(f"--scheduler {self.scheduler}: cannot connect to the Dask scheduler "
                                 f"({one_line(e)}); check the address or start one with `dask scheduler`")
        else:
            self.cluster = LocalCluster(n_workers=self.n_workers or default_workers(), threads_per_worker=1,
                                        processes=True, host="127.0.0.1", dashboard_address=None)
            self.client = Client(self.cluster, set_as_default=False)
        return self.client

    def __exit__(self, *exc):
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        return False
