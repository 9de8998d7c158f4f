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


@njit(cache=False)
def _exp32(a, lo, hi, e):
    kn.exp_neg_abs32(a, lo, hi, e)


@pytest.mark.parametrize("scale", [0.01, 1.0, 5.0, 20.0])
def test_exp32_compiled_is_the_table_formula_bit_for_bit(scale):
    """The compiled float32 exp (16 at a time, the table read from two registers where the CPU has
    AVX-512) against the same formula in Python with the table, including zeros, the clamp and inf."""
    rng = np.random.default_rng(int(scale * 100))
    special = np.array([0.0, -0.0, 1e-30, -1e-30, 16.99, 17.0, 17.01, -17.0, 40.0, 1e30, -1e30, np.inf, -np.inf],
                       np.float32)
    a = np.concatenate([rng.normal(scale=scale, size=4099).astype(np.float32), special])
    for lo, hi in ((0, a.size), (3, a.size - 5), (7, 7), (5, 20), (0, 16)):
        e1 = np.full_like(a, -1.0)
        e2 = np.full_like(a, -1.0)
        _exp32(a, lo, hi, e1)
        kn.exp_neg_abs32.py_func(a, lo, hi, e2)
        assert np.array_equal(e1, e2)
        assert np.all(e1[:lo] == -1.0) and np.all(e1[hi:] == -1.0)
    e = np.empty_like(a)
    _exp32(a, 0, a.size, e)
    np.testing.assert_allclose(e[:4099], np.exp(-np.minimum(np.abs(a[:4099].astype(np.float64)), 17.0)), rtol=2e-6)


def test_octave_table_rebuilds_the_exp_table():
    m = np.arange(kn.EXP32_TABLE.size)
    rebuilt = kn.EXP32_OCTAVE[m % 32] * np.ldexp(np.float32(1), -(m // 32)).astype(np.float32)
    assert rebuilt.dtype == np.float32 and np.array_equal(rebuilt, kn.EXP32_TABLE)


def test_plain_and_vector_paths_predict_the_same_samples():
    """A process with the AVX-512 paths off (the plain loops, compiled) draws the same samples."""
    import os
    import subprocess
    import sys
    code = ("import sys, numpy as np\nfrom fasttrack.models import kernels as kn\n"
            "if sys.argv[1] == 'plain':\n    kn.VECTOR_PATHS.update(compress=False, exp32=False)\n"
            "from fasttrack.models.params import init_params\nfrom fasttrack.models.predict import predict_keys\n"
            "rng = np.random.default_rng(4); p = init_params(3, 7, 37, 2, rng, scale=0.5)\n"
            "h = rng.normal(size=(61, 14)); k = rng.integers(0, 2**64, size=61, dtype=np.uint64)\n"
            "out = []\nfor prec in ('float32', 'float64'):\n"
            "    x, c = predict_keys(p, h, 9, 1.0, k, prec)\n    out.append(x.tobytes().hex() + str(c.tolist()))\n"
            "print(hash(tuple(out)), len(out[0]))\n")
    env = dict(os.environ, FASTTRACK_NUMBA_CACHE="0", PYTHONHASHSEED="0")
    outs = [subprocess.run([sys.executable, "-c", code, mode], env=env, capture_output=True, text=True,
                           check=True).stdout for mode in ("plain", "vector")]
    assert outs[0] == outs[1] and len(outs[0]) > 5
