"""Numba kernels of the background model's per-pixel classification (fasttrack.vision.background,
whose docstring gives the formulas: the Mahalanobis test, the brightness ratio and the windowed
shadow test).

``_classify_pixel_driver`` / ``_window_pass_driver`` / ``_classify_window_driver`` /
``_products_driver`` are the parallel drivers over image rows, each calling a serial ``*_row``
worker; every row is written by one iteration only, so results do not depend on the thread count.
Kernels take the uint8 frame as it comes from the video and float32 model planes.
"""
from __future__ import annotations

from numba import prange

from .._jit import njit, pjit


@njit
def _classify_pixel_row(img, mean, istd, tau2, lo, hi, dist2, shadow, out):
    """One row, per-pixel shadow test: img (W,K) u8, mean/istd (W,K) f32 → out (W,) u8 labels."""
    n_x, n_k = img.shape
    for x in range(n_x):
        d2 = 0.0
        s_ii = 0.0
        s_ib = 0.0
        s_bb = 0.0
        for k in range(n_k):
            i_k = float(img[x, k])
            m_k = float(mean[x, k])
            w_k = float(istd[x, k])
            a = (i_k - m_k) * w_k
            d2 += a * a
            ii = i_k * w_k
            bb = m_k * w_k
            s_ii += ii * ii
            s_ib += ii * bb
            s_bb += bb * bb
        if d2 <= tau2:
            out[x] = 0
            continue
        out[x] = 1
        if shadow and s_bb > 0.0:
            alpha = s_ib / s_bb
            if lo <= alpha <= hi:
                # D² = Σ (I − αμ)²/σ² at the least-squares α
                dd = s_ii - s_ib * alpha
                if dd <= dist2:
                    out[x] = 2


@pjit
def _classify_pixel_driver(img, mean, istd, tau2, lo, hi, dist2, shadow, out):
    for y in prange(img.shape[0]):
        _classify_pixel_row(img[y], mean[y], istd[y], tau2, lo, hi, dist2, shadow, out[y])


@njit
def _window_pass_row(m_ii, m_ib, m_bb, lo, hi, dist2, ok):
    """One row of window centres: ok = lo ≤ α_W ≤ hi and D²_W ≤ dist2 (m_* are window means)."""
    for x in range(m_ii.shape[0]):
        ok[x] = 0
        bb = float(m_bb[x])
        if bb > 0.0:
            ib = float(m_ib[x])
            alpha = ib / bb
            if lo <= alpha <= hi and float(m_ii[x]) - ib * alpha <= dist2:   # (1/n) Σ (I − αμ)²/σ²
                ok[x] = 1


@pjit
def _window_pass_driver(m_ii, m_ib, m_bb, lo, hi, dist2, ok):
    for y in prange(m_ii.shape[0]):
        _window_pass_row(m_ii[y], m_ib[y], m_bb[y], lo, hi, dist2, ok[y])


@njit
def _classify_window_row(img, mean, istd, p_ib, p_bb, near_ok, tau2, lo, hi, out):
    """One row: candidate by d², shadow if its own ratio p_ib/p_bb is in range and near_ok."""
    n_x, n_k = img.shape
    for x in range(n_x):
        d2 = 0.0
        for k in range(n_k):
            a = (float(img[x, k]) - float(mean[x, k])) * float(istd[x, k])
            d2 += a * a
        if d2 <= tau2:
            out[x] = 0
            continue
        out[x] = 1
        bb = float(p_bb[x])
        if near_ok[x] != 0 and bb > 0.0:
            alpha = float(p_ib[x]) / bb
            if lo <= alpha <= hi:
                out[x] = 2


@pjit
def _classify_window_driver(img, mean, istd, p_ib, p_bb, near_ok, tau2, lo, hi, out):
    for y in prange(img.shape[0]):
        _classify_window_row(img[y], mean[y], istd[y], p_ib[y], p_bb[y], near_ok[y], tau2, lo, hi, out[y])


@njit
def _products_row(img, mean, istd, p_ii, p_ib):
    n_x, n_k = img.shape
    for x in range(n_x):
        s_ii = 0.0
        s_ib = 0.0
        for k in range(n_k):
            w_k = float(istd[x, k])
            ii = float(img[x, k]) * w_k
            s_ii += ii * ii
            s_ib += ii * float(mean[x, k]) * w_k
        p_ii[x] = s_ii
        p_ib[x] = s_ib


@pjit
def _products_driver(img, mean, istd, p_ii, p_ib):
    """Per-pixel Σ_k I²/σ² and Σ_k Iμ/σ² (float32 planes, box-filtered afterwards)."""
    for y in prange(img.shape[0]):
        _products_row(img[y], mean[y], istd[y], p_ii[y], p_ib[y])
