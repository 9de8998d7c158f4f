"""The project's single switch for Numba compilation options.

Every kernel in fasttrack is declared through :func:`njit` or :func:`pjit` so
that on-disk caching and the (absent) fastmath policy are decided here once.

* ``FASTTRACK_NUMBA_CACHE=0`` turns off ``cache=True`` (default on). Numba keys a cached
  kernel on its own file only: after editing a helper in another module, delete the
  ``__pycache__/*.nbi``/``*.nbc`` files or develop with the cache off (a fresh install is always clean).
* No kernel uses ``fastmath``: log-weights may be ``-inf`` and NaN checks must
  keep their meaning.
"""
from __future__ import annotations

import os

import numba

CACHE = os.environ.get("FASTTRACK_NUMBA_CACHE", "1") != "0"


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


def set_threads(n: int | None) -> None:
    """Set the Numba thread count (None or 0 leaves the default)."""
    if n:
        numba.set_num_threads(int(n))
