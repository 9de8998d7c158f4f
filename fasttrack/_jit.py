"""The project's single switch for Numba compilation options.

Every kernel in fasttrack is declared through :func:`njit` or :func:`pjit` so
that on-disk caching and the (absent) fastmath policy are decided here once.

* ``FASTTRACK_NUMBA_CACHE=0`` turns off ``cache=True`` (default on). Numba keys a cached
  kernel on its own file only: after editing a helper in another module, delete the
  ``__pycache__/*.nbi``/``*.nbc`` files or develop with the cache off (a fresh install is always clean).
* No kernel uses ``fastmath``: log-weights may be ``-inf`` and NaN checks must
  keep their meaning.
* ``FASTTRACK_THREADING`` picks the threading layer and its wait policy (:data:`THREADING_MODES`),
  applied when this module is first imported, before any parallel kernel runs:

  - ``omp-passive`` (default): Numba's OpenMP layer with ``OMP_WAIT_POLICY=PASSIVE``: a worker
    with no work sleeps at once instead of spinning. With spinning workers a parallel region waits
    for the worker that lost its CPU to another process, so on a busy machine every region starts
    late (``fasttrack bench --load`` measures it: docs/SPEED.md);
  - ``omp-spin``: the OpenMP layer with its own wait policy (GNU OpenMP spins a while first);
  - ``workqueue``: Numba's own thread pool (no OpenMP);
  - ``numba``: leave both to Numba and the environment.

  A ``NUMBA_THREADING_LAYER`` or ``OMP_WAIT_POLICY`` already in the environment is left as it is.
  Results do not depend on the mode: every kernel gives the same numbers at any thread count and
  schedule.
"""
from __future__ import annotations

import os

import numba

CACHE = os.environ.get("FASTTRACK_NUMBA_CACHE", "1") != "0"

#: FASTTRACK_THREADING values: (Numba threading layer or None, OMP_WAIT_POLICY or None)
THREADING_MODES = {
    "omp-passive": ("omp", "PASSIVE"),
    "omp-spin": ("omp", None),
    "workqueue": ("workqueue", None),
    "numba": (None, None),
}
#: the default mode, chosen by measurement on a busy machine (docs/SPEED.md)
DEFAULT_THREADING = "omp-passive"


def threading_mode() -> str:
    """The FASTTRACK_THREADING mode in force (the default when unset; unknown values are refused)."""
    mode = os.environ.get("FASTTRACK_THREADING", "").strip() or DEFAULT_THREADING
    if mode not in THREADING_MODES:
        raise ValueError(f"FASTTRACK_THREADING must be one of {', '.join(THREADING_MODES)}, got {mode!r}")
    return mode


def apply_threading(mode: str | None = None) -> None:
    """Set the threading layer and OpenMP wait policy of ``mode`` (default :func:`threading_mode`)
    unless the environment already names them; takes effect only before the first parallel kernel
    runs (the OpenMP runtime reads its policy when it is loaded)."""
    layer, wait = THREADING_MODES[mode or threading_mode()]
    if layer and "NUMBA_THREADING_LAYER" not in os.environ:
        numba.config.THREADING_LAYER = layer
    if wait and "OMP_WAIT_POLICY" not in os.environ:
        os.environ["OMP_WAIT_POLICY"] = wait


def threading_line() -> str:
    """One line: the mode, the threading layer in use (or configured) and the OpenMP wait policy."""
    try:
        layer = numba.threading_layer()
    except ValueError:
        layer = f"{numba.config.THREADING_LAYER} (not started)"
    return (f"FASTTRACK_THREADING={threading_mode()}: numba threading layer {layer}, "
            f"OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY', 'unset')}, threads {numba.get_num_threads()}")


apply_threading()


def njit(*args, **kwargs):
    """``numba.njit`` with the project's cache policy (serial kernel)."""
    kwargs.setdefault("cache", CACHE)
    kwargs.setdefault("nogil", True)
    if args and callable(args[0]):
        return numba.njit(**kwargs)(args[0])
    return numba.njit(*args, **kwargs)


def pjit(*args, **kwargs):
    """``numba.njit(parallel=True)`` with the project's cache policy."""
    kwargs["parallel"] = True
    return njit(*args, **kwargs)


class schedule:
    """``with schedule(n):`` — the prange loops of the kernels called inside hand out their iterations
    n at a time to whichever thread is free (dynamic scheduling) instead of one contiguous share per
    thread, so that a thread slowed by another process on its core does not hold up the call. Kernels
    whose iterations write disjoint outputs give the same results either way."""

    def __init__(self, n: int):
        self.n = int(n)

    def __enter__(self):
        self.prev = numba.set_parallel_chunksize(self.n)
        return self

    def __exit__(self, *exc):
        numba.set_parallel_chunksize(self.prev)
        return False


def set_threads(n: int | None) -> None:
    """Set the Numba thread count (None or 0 leaves the default)."""
    if n:
        numba.set_num_threads(int(n))
