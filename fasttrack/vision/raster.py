"""Scan-line silhouettes of convex polygons and their overlap with an observed foreground.

Pixel rule (0-based pixels, centre of pixel (x, y) at the integer point (x, y)). For a convex
polygon with vertices ordered counter-clockwise in (u, v) (positive shoelace area; an edge with
v increasing is on the right, decreasing on the left), on each row y

    x_edge(y) = x_a + (y − y_a) · (x_b − x_a) / (y_b − y_a)      (a = the edge's upper end, y_a < y_b)

for every non-horizontal edge whose half-open row range ⌈y_a⌉ ≤ y < ⌈y_b⌉ holds y;
x_l(y) = min over left edges, x_r(y) = max over right edges, and the pixel (x, y) is inside iff
x_l(y) ≤ x < x_r(y), i.e. x ∈ [⌈x_l⌉, ⌈x_r⌉). Rows run over ⌈min v⌉ ≤ y < ⌈max v⌉. This is the
pixel-centre, top-left rule of GPU rasterisers: a pixel whose centre is on a left or top edge is
in, on a right or bottom edge out, so polygons that tile the plane tile its pixels and the pixel
count of a polygon tends to its area. (``cv2.fillConvexPoly`` rounds vertices to rows and adds
its outline's Bresenham pixels, so it differs from this rule on boundary pixels only;
:mod:`fasttrack.vision.naive` has a plain NumPy version of this rule and the cv2 form.)

Counts. A particle's silhouette S is the union of its polygons. Per row, each convex polygon adds
one span [a, b) to a per-row list (per-thread scratch, one entry per polygon); the spans are
merged and, with the row prefix sums of the foreground ``prefix[y, x] = Σ_{x' < x} F[y, x']``
(:func:`foreground_prefix`), each merged span contributes b − a to |S| and
``prefix[y, b] − prefix[y, a]`` to |S∧F| in O(1). Then |S∧¬F| = |S| − |S∧F| and
|F∧¬S| = |F| − |S∧F|. No full frame is allocated per particle.

* :func:`polygon_spans`, :func:`count_spans`, :func:`fill_spans` — serial njit workers.
* :func:`counts_kernel`, :func:`raster_kernel` — parallel drivers (per-particle items).
* :func:`silhouette_counts`, :func:`rasterize`, :func:`foreground_prefix` — public.
"""
from __future__ import annotations

import math

import numpy as np
from numba import prange

from .._jit import njit, pjit
from ..errors import InputError
from .settings import CHUNK


@njit
def polygon_spans(hx, hy, n, W, H, xl, xr, sa, sb, cnt):
    """Append the row spans of the convex polygon (hx, hy)[:n] to the per-row lists (sa, sb, cnt).

    xl, xr (H,) float64 are scratch. Spans are clipped to [0, W) × [0, H) and empty ones skipped.
    Returns the row range (r0, r1) it touched (r0 ≥ r1: none).
    """
    if n < 3:
        return 0, 0
    ymin = hy[0]
    ymax = hy[0]
    for i in range(1, n):
        y = hy[i]
        if y < ymin:
            ymin = y
        if y > ymax:
            ymax = y
    r0 = max(math.ceil(ymin), 0)
    r1 = min(math.ceil(ymax), H)
    if r0 >= r1:
        return 0, 0
    for ry in range(r0, r1):
        xl[ry] = np.inf
        xr[ry] = -np.inf
    for i in range(n):
        j = i + 1 if i + 1 < n else 0
        y0 = hy[i]
        y1 = hy[j]
        if y0 == y1:
            continue
        if y0 < y1:          # v increasing: right side
            xa = hx[i]
            ya = y0
            xb = hx[j]
            yb = y1
        else:                # left side
            xa = hx[j]
            ya = y1
            xb = hx[i]
            yb = y0
        lo = max(math.ceil(ya), r0)
        hi = min(math.ceil(yb), r1)
        if lo >= hi:
            continue
        slope = (xb - xa) / (yb - ya)
        if y0 < y1:
            for ry in range(lo, hi):
                x = xa + (ry - ya) * slope
                if x > xr[ry]:
                    xr[ry] = x
        else:
            for ry in range(lo, hi):
                x = xa + (ry - ya) * slope
                if x < xl[ry]:
                    xl[ry] = x
    fW = float(W)
    for ry in range(r0, r1):
        a = math.ceil(min(max(xl[ry], 0.0), fW))
        b = math.ceil(min(max(xr[ry], 0.0), fW))
        if a < b:
            k = cnt[ry]
            sa[ry, k] = a
            sb[ry, k] = b
            cnt[ry] = k + 1
    return r0, r1


@njit
def _sort_spans(sa, sb, ry, k):
    """Insertion sort of row ry's first k spans by start."""
    for i in range(1, k):
        a = sa[ry, i]
        b = sb[ry, i]
        j = i - 1
        while j >= 0 and sa[ry, j] > a:
            sa[ry, j + 1] = sa[ry, j]
            sb[ry, j + 1] = sb[ry, j]
            j -= 1
        sa[ry, j + 1] = a
        sb[ry, j + 1] = b


@njit
def count_spans(sa, sb, cnt, r0, r1, prefix):
    """Merge the span lists of rows [r0, r1) and count: returns (|S|, |S∧F|); empties the lists.

    ``prefix`` (H, W+1) holds the row prefix sums of F (|S∧F| of a span [a, b) = prefix[y,b] − prefix[y,a]).
    """
    S = 0
    SF = 0
    for ry in range(r0, r1):
        k = cnt[ry]
        if k == 0:
            continue
        cnt[ry] = 0
        if k > 1:
            _sort_spans(sa, sb, ry, k)
        ca = sa[ry, 0]
        cb = sb[ry, 0]
        for i in range(1, k):
            a = sa[ry, i]
            b = sb[ry, i]
            if a <= cb:
                if b > cb:
                    cb = b
            else:
                S += cb - ca
                SF += prefix[ry, cb] - prefix[ry, ca]
                ca = a
                cb = b
        S += cb - ca
        SF += prefix[ry, cb] - prefix[ry, ca]
    return S, SF


@njit
def fill_spans(sa, sb, cnt, r0, r1, mask):
    """Set mask[y, a:b] = 1 for the listed spans of rows [r0, r1); empties the lists."""
    for ry in range(r0, r1):
        for i in range(cnt[ry]):
            for x in range(sa[ry, i], sb[ry, i]):
                mask[ry, x] = 1
        cnt[ry] = 0


@njit
def new_scratch(H, S, V):
    """Per-thread scratch: xl, xr (H,), span lists sa, sb (H, S) and counts cnt (H,) (zeroed)."""
    return (np.empty(H), np.empty(H), np.empty((H, S), dtype=np.int64), np.empty((H, S), dtype=np.int64),
            np.zeros(H, dtype=np.int64))


@pjit
def counts_kernel(hulls, nverts, H, W, prefix, f_count, out):
    """Union silhouettes of hulls (N,S,V,2) with nverts (N,S) → out (N,3) = (|S|, |S∧¬F|, |F∧¬S|).

    Parallel over chunks of CHUNK items; each chunk owns its scratch rows.
    """
    N = hulls.shape[0]
    S = hulls.shape[1]
    n_chunks = (N + CHUNK - 1) // CHUNK
    for ch in prange(n_chunks):
        xl, xr, sa, sb, cnt = new_scratch(H, S, hulls.shape[2])
        for n in range(ch * CHUNK, min(N, (ch + 1) * CHUNK)):
            r0 = H
            r1 = 0
            for s in range(S):
                a, b = polygon_spans(hulls[n, s, :, 0], hulls[n, s, :, 1], nverts[n, s], W, H, xl, xr, sa, sb, cnt)
                if a < b:
                    r0 = min(r0, a)
                    r1 = max(r1, b)
            tot, sf = count_spans(sa, sb, cnt, r0, r1, prefix)
            out[n, 0] = tot
            out[n, 1] = tot - sf
            out[n, 2] = f_count - sf


@pjit
def raster_kernel(hulls, nverts, masks):
    """Union silhouettes of hulls (N,S,V,2) with nverts (N,S) into masks (N,H,W) uint8 (zeroed)."""
    N = hulls.shape[0]
    S = hulls.shape[1]
    H = masks.shape[1]
    W = masks.shape[2]
    for n in prange(N):
        xl, xr, sa, sb, cnt = new_scratch(H, S, hulls.shape[2])
        for s in range(S):
            a, b = polygon_spans(hulls[n, s, :, 0], hulls[n, s, :, 1], nverts[n, s], W, H, xl, xr, sa, sb, cnt)
            fill_spans(sa, sb, cnt, a, b, masks[n])


def foreground_prefix(fg) -> np.ndarray:
    """Row prefix sums (..., H, W+1) int32 of a 0/1 foreground (..., H, W): p[..., y, x] = Σ_{x'<x} F[y, x']."""
    f = np.asarray(fg)
    out = np.zeros(f.shape[:-1] + (f.shape[-1] + 1,), dtype=np.int32)
    np.cumsum(f != 0, axis=-1, dtype=np.int32, out=out[..., 1:])
    return out


def _as_hulls(hulls, nverts):
    h = np.asarray(hulls, dtype=np.float64)
    nv = np.asarray(nverts, dtype=np.int64)
    if h.ndim == 3:
        h, nv = h[None], nv[None]
    if h.ndim != 4 or h.shape[-1] != 2 or nv.shape != h.shape[:2]:
        raise InputError(f"hulls: expected (N, S, V, 2) with nverts (N, S), got {h.shape} and {nv.shape}")
    if np.any(nv > h.shape[2]):
        raise InputError("nverts: a vertex count exceeds the hull buffer")
    return np.ascontiguousarray(h), np.ascontiguousarray(nv)


def polygons_to_hulls(polygons) -> tuple[np.ndarray, np.ndarray]:
    """A list of (n_i, 2) counter-clockwise convex polygons → hulls (1, S, V, 2), nverts (1, S)."""
    V = max([len(p) for p in polygons] + [3])
    h = np.full((1, len(polygons), V, 2), np.nan)
    nv = np.zeros((1, len(polygons)), dtype=np.int64)
    for s, p in enumerate(polygons):
        p = np.asarray(p, dtype=np.float64).reshape(-1, 2)
        h[0, s, :len(p)] = p
        nv[0, s] = len(p)
    return h, nv


def rasterize(hulls, nverts, width: int, height: int) -> np.ndarray:
    """Masks (N, H, W) uint8 of the union of each item's convex polygons (pixel rule: module docstring)."""
    h, nv = _as_hulls(hulls, nverts)
    masks = np.zeros((h.shape[0], int(height), int(width)), dtype=np.uint8)
    raster_kernel(h, nv, masks)
    return masks


def silhouette_counts(hulls, nverts, fg) -> np.ndarray:
    """(N, 3) int64 counts (|S|, |S∧¬F|, |F∧¬S|) of each item's polygon union against foreground fg (H, W)."""
    h, nv = _as_hulls(hulls, nverts)
    f = np.asarray(fg)
    if f.ndim != 2:
        raise InputError(f"fg: expected a (H, W) foreground mask, got shape {f.shape}")
    prefix = foreground_prefix(f)
    out = np.empty((h.shape[0], 3), dtype=np.int64)
    counts_kernel(h, nv, f.shape[0], f.shape[1], prefix, int(prefix[:, -1].sum()), out)
    return out
