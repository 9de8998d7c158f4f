"""Resampling schemes: the inverse-CDF worker against NumPy, unbiasedness, minimum variance, errors."""
import numpy as np
import pytest

from fasttrack.errors import InputError
from fasttrack.tracking import resampling
from fasttrack.tracking.resampling import SCHEMES, inverse_cdf, scheme

NAMES = tuple(SCHEMES)


def _weights(rng, N, zeros=()):
    W = rng.random(N) + 0.05
    W[list(zeros)] = 0.0
    return W / W.sum()


@pytest.mark.reference
def test_inverse_cdf_matches_searchsorted():
    rng = np.random.default_rng(0)
    for N, M in ((1, 5), (7, 7), (20, 33)):
        W = _weights(rng, N, zeros=(0,) if N > 3 else ())
        su = np.sort(rng.random(M))
        last = int(np.flatnonzero(W > 0)[-1])
        ref = np.searchsorted(np.cumsum(W), su, side="left")
        np.testing.assert_array_equal(inverse_cdf(su, W, last), ref)


@pytest.mark.reference
def test_inverse_cdf_never_picks_a_trailing_zero_weight():
    # Σ W falls short of the largest uniform by rounding: the plain searchsorted would return N-1 (or N)
    W = np.array([0.3, 0.7 - 1e-15, 0.0])
    su = np.array([0.1, 0.5, 1.0 - 1e-16])
    np.testing.assert_array_equal(inverse_cdf(su, W, 1), [0, 1, 1])


@pytest.mark.reference
@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("M", [6, 13])
def test_scheme_is_unbiased(name, M):
    """E[N_n] = M W_n. Tolerance: 5 standard errors of the multinomial, the largest variance of the four."""
    rng = np.random.default_rng(1)
    W = _weights(np.random.default_rng(2), 6, zeros=(3,))
    reps = 8000
    counts = np.zeros(W.size)
    f = scheme(name)
    for _ in range(reps):
        counts += np.bincount(f(W, M, rng), minlength=W.size)
    mean = counts / reps
    tol = 5.0 * np.sqrt(M * W * (1 - W) / reps) + 1e-12
    assert np.all(np.abs(mean - M * W) <= tol), (name, mean, M * W, tol)
    assert mean[3] == 0.0                       # a zero-weight particle is never an ancestor


@pytest.mark.reference
@pytest.mark.parametrize("name", ["systematic", "residual"])
def test_minimum_variance_counts_are_floor_or_ceil(name):
    rng = np.random.default_rng(3)
    f = scheme(name)
    for trial in range(300):
        N = int(rng.integers(1, 12))
        M = int(rng.integers(1, 30))
        W = _weights(rng, N)
        c = np.bincount(f(W, M, rng), minlength=N)
        assert c.sum() == M
        assert np.all((c == np.floor(M * W)) | (c == np.ceil(M * W))), (W, M, c)


def test_multinomial_counts_spread_beyond_floor_ceil():
    """The multinomial scheme really is random per draw (counts outside {floor, ceil} happen)."""
    rng = np.random.default_rng(4)
    W = np.full(4, 0.25)
    c = np.array([np.bincount(scheme("multinomial")(W, 4, rng), minlength=4) for _ in range(200)])
    assert np.any(c != 1)
    assert np.all(c.sum(axis=1) == 4)


@pytest.mark.reference
@pytest.mark.parametrize("name", NAMES)
def test_shape_dtype_range_one_hot_and_reproducible(name):
    f = scheme(name)
    W = np.array([0.0, 0.0, 1.0, 0.0])
    A = f(W, 9, np.random.default_rng(5))
    assert A.dtype == np.int64 and A.shape == (9,)
    np.testing.assert_array_equal(A, 2)
    W = _weights(np.random.default_rng(6), 10)
    A1 = f(W, 25, np.random.default_rng(7))
    A2 = resampling.resample(name, W, 25, np.random.default_rng(7))
    np.testing.assert_array_equal(A1, A2)
    assert A1.min() >= 0 and A1.max() < 10


def test_unknown_scheme_names_the_options():
    with pytest.raises(InputError, match=r"'sytematic'.*systematic, stratified, multinomial, residual"):
        scheme("sytematic")


@pytest.mark.parametrize("W", [[0.5, -0.1, 0.6], [0.2, 0.2], [np.nan, 1.0], []])
def test_bad_weights_are_rejected(W):
    with pytest.raises(ValueError):
        scheme("systematic")(np.asarray(W, dtype=float), 3, np.random.default_rng(0))
