"""The active-unit lists of the hidden draws: the compiled compaction (vector compress where the CPU
has AVX-512) against the plain loop and against numpy, at any length, in place."""
import numpy as np
import pytest

from fasttrack._jit import njit
from fasttrack.models import kernels as kn


@njit(cache=False)
def _compact(idx, H):
    return kn.compact_active(idx, H)


@njit(cache=False)
def _compact_strided(idx2, H):
    n = 0
    for q in range(idx2.shape[0]):
        n += kn.compact_active(idx2[q], H)
    return n


@pytest.mark.parametrize("H", [0, 1, 5, 15, 16, 17, 31, 32, 33, 100, 150, 257])
@pytest.mark.parametrize("p", [0.0, 0.3, 0.5, 1.0])
def test_compact_active_lists_the_ones_in_order(H, p):
    rng = np.random.default_rng(H * 10 + int(10 * p))
    for _ in range(10):
        flags = (rng.random(H + 3) < p).astype(np.int32)
        a, b = flags.copy(), flags.copy()
        n1 = _compact(a, H)
        n2 = kn.compact_active.py_func(b, H)
        want = np.flatnonzero(flags[:H])
        assert n1 == n2 == want.size
        assert np.array_equal(a[:n1], want) and np.array_equal(b[:n2], want)
        assert np.array_equal(a[H:], flags[H:])              # nothing past H is touched


def test_compact_active_on_rows_of_a_matrix():
    """Rows of a 2-D array (as the training kernels pass them) give the same lists."""
    rng = np.random.default_rng(5)
    flags = (rng.random((7, 100)) < 0.4).astype(np.int32)
    got = flags.copy()
    total = _compact_strided(got, 100)
    assert total == int(flags.sum())
    for q in range(7):
        want = np.flatnonzero(flags[q])
        assert np.array_equal(got[q, :want.size], want)


def test_sample_hidden_lists_the_units_the_uniforms_switch_on():
    """The kernel's hidden draw z_j = [u_j (1 + e_j) < num_j] and its active list, against numpy on the
    same counter-based uniforms."""
    rng = np.random.default_rng(2)
    H = 100
    a = rng.normal(scale=3.0, size=H)
    e = np.exp(-np.abs(a))
    key = np.uint64(0x1234_5678_9ABC_DEF0)
    idx = np.empty(H, np.int32)

    @njit(cache=False)
    def run(a, e, key, idx):
        return kn.sample_hidden_from(a, e, 0, a.shape[0], key, 7, idx)
    n = run(a, e, key, idx)
    u = kn.uniforms_numpy(key, 7 + np.arange(H))
    num = np.where(a >= 0, 1.0, e)
    want = np.flatnonzero(u * (1.0 + e) < num)
    assert n == want.size and np.array_equal(idx[:n], want)
