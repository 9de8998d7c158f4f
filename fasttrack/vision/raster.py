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

Counts. A particle's silhouette S is the union of its polygons. Each polygon's row spans
[⌈x_l⌉, ⌈x_r⌉) are OR-ed into a per-thread row bitmap (bit x mod 64 of word x div 64, only the
rows and words of the particle's bounding box are touched), so the union needs no span sorting
or merging; then per 64-pixel word ``|S| += popcount(s)`` and ``|S∧F| += popcount(s & f)``
against the packed foreground bits (:func:`foreground_bits`), O(1) per word — the bitwise
counterpart of per-row prefix sums (measured faster here than sorted span lists with integral
rows). |S∧¬F| = |S| − |S∧F|, |F∧¬S| = |F| − |S∧F|. No full frame is allocated per particle.

* :func:`popcount64` — LLVM ``ctpop`` intrinsic.
* :func:`polygon_bits`, :func:`count_bits`, :func:`bits_to_mask` — serial njit workers.
* :func:`counts_kernel`, :func:`raster_kernel` — parallel drivers (per-item).
* :func:`silhouette_counts`, :func:`rasterize`, :func:`foreground_bits` — public.
"""
from __future__ import annotations

import math

import numpy as np
from numba import prange, types
from numba.extending import intrinsic

from .._jit import njit, pjit
from ..errors import InputError
from .settings import COORD_LIMIT

#: all 64 bits set
ALL_ONES = np.uint64(0xFFFFFFFFFFFFFFFF)


@intrinsic
def popcount64(typingctx, x):
    """Number of set bits of an integer (LLVM ctpop), as int64."""
    if not isinstance(x, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        r = builder.ctpop(args[0])
        if r.type.width < 64:
            r = builder.zext(r, context.get_value_type(types.int64))
        return r
    return types.int64(x), codegen


@njit
def _or_span(bits, ry, a, b):
    """Set bits a … b (inclusive, 0 ≤ a ≤ b) of bitmap row ry."""
    wa = a >> 6
    wb = b >> 6
    ma = ALL_ONES << np.uint64(a & 63)
    mb = ALL_ONES >> np.uint64(63 - (b & 63))
    if wa == wb:
        bits[ry, wa] |= ma & mb
    else:
        bits[ry, wa] |= ma
        for w in range(wa + 1, wb):
            bits[ry, w] = ALL_ONES
        bits[ry, wb] |= mb


@njit
def polygon_bits(hx, hy, base, n, W, H, yc, bits):
    """OR the pixels of the convex polygon (hx, hy)[base:base+n] into the row bitmap ``bits`` (H, NW).

    Walks the right chain (forward from the top vertex) and the left chain (backward) row by
    row; ``yc`` (≥ n,) int64 is scratch for the vertices' ⌈v⌉. Rows are clipped to [0, H),
    columns to [0, W). Returns the row range (r0, r1) it touched (r0 ≥ r1: none).
    """
    if n < 3:
        return 0, 0
    top = 0
    ymin = hy[base]
    ymax = hy[base]
    for i in range(n):
        y = hy[base + i]
        yc[i] = math.ceil(y)
        if y < ymin:
            ymin = y
            top = i
        if y > ymax:
            ymax = y
    r0 = max(math.ceil(ymin), 0)
    r1 = min(math.ceil(ymax), H)
    if r0 >= r1:
        return 0, 0
    fW = float(W)
    # current right edge R_i → R_i+1 (forward) and left edge L_i−1 ← L_i (backward)
    ir = top
    jr = ir + 1 if ir + 1 < n else 0
    while yc[jr] <= r0:
        ir = jr
        jr = ir + 1 if ir + 1 < n else 0
    xa_r = hx[base + ir]
    ya_r = hy[base + ir]
    sl_r = (hx[base + jr] - xa_r) / (hy[base + jr] - ya_r)
    il = top
    jl = il - 1 if il > 0 else n - 1
    while yc[jl] <= r0:
        il = jl
        jl = il - 1 if il > 0 else n - 1
    xa_l = hx[base + il]
    ya_l = hy[base + il]
    sl_l = (hx[base + jl] - xa_l) / (hy[base + jl] - ya_l)
    for ry in range(r0, r1):
        if ry >= yc[jr]:
            while yc[jr] <= ry:
                ir = jr
                jr = ir + 1 if ir + 1 < n else 0
            xa_r = hx[base + ir]
            ya_r = hy[base + ir]
            sl_r = (hx[base + jr] - xa_r) / (hy[base + jr] - ya_r)
        if ry >= yc[jl]:
            while yc[jl] <= ry:
                il = jl
                jl = il - 1 if il > 0 else n - 1
            xa_l = hx[base + il]
            ya_l = hy[base + il]
            sl_l = (hx[base + jl] - xa_l) / (hy[base + jl] - ya_l)
        xl = xa_l + (ry - ya_l) * sl_l
        xr = xa_r + (ry - ya_r) * sl_r
        a = math.ceil(min(max(xl, 0.0), fW))
        b = math.ceil(min(max(xr, 0.0), fW)) - 1     # last pixel
        if a <= b:
            _or_span(bits, ry, a, b)
    return r0, r1


@njit
def count_bits(bits, fbits, r0, r1, w0, w1):
    """(|S|, |S∧F|) over rows [r0, r1) and words [w0, w1) of the bitmap S; clears what it reads."""
    S = 0
    SF = 0
    for ry in range(r0, r1):
        for w in range(w0, w1):
            s = bits[ry, w]
            if s != 0:
                S += popcount64(s)
                SF += popcount64(s & fbits[ry, w])
                bits[ry, w] = 0
    return S, SF


@njit
def bits_to_mask(bits, r0, r1, mask):
    """mask[y, x] = 1 where bit x of row y is set (rows [r0, r1)); clears the bitmap rows."""
    for ry in range(r0, r1):
        for w in range(bits.shape[1]):
            s = bits[ry, w]
            if s != 0:
                for q in range(64):
                    if (s >> np.uint64(q)) & np.uint64(1):
                        mask[ry, w * 64 + q] = 1
                bits[ry, w] = 0


@njit
def word_range(x0, x1, W):
    """Words [w0, w1) of a bitmap row that hold the pixel columns of a box with x ∈ [x0, x1]."""
    a = math.ceil(min(max(x0, 0.0), float(W)))
    b = math.ceil(min(max(x1, 0.0), float(W)))
    return a >> 6, (b + 63) >> 6


@njit
def _load_item(hulls, nverts, n, hx, hy, V):
    """Copy item n's hulls (S,V,2) into flat buffers (slot s at s·V); returns its x range."""
    x0 = np.inf
    x1 = -np.inf
    for s in range(hulls.shape[1]):
        for i in range(max(nverts[n, s], 0)):
            hx[s * V + i] = hulls[n, s, i, 0]
            hy[s * V + i] = hulls[n, s, i, 1]
            x0 = min(x0, hulls[n, s, i, 0])
            x1 = max(x1, hulls[n, s, i, 0])
    return x0, x1


@njit
def union_bits(hx, hy, nv, V, W, H, yc, bits):
    """OR the S polygons (vertices at hx/hy[s·V : s·V + nv[s]]) into ``bits``; returns their row range [r0, r1)."""
    r0 = H
    r1 = 0
    for s in range(nv.shape[0]):
        a, b = polygon_bits(hx, hy, s * V, nv[s], W, H, yc, bits)
        if a < b:
            r0 = min(r0, a)
            r1 = max(r1, b)
    return r0, r1


@pjit
def counts_kernel(hulls, nverts, W, H, fbits, f_count, out):
    """Union silhouettes of hulls (N,S,V,2) with nverts (N,S) → out (N,3) = (|S|, |S∧¬F|, |F∧¬S|)."""
    N = hulls.shape[0]
    S = hulls.shape[1]
    V = hulls.shape[2]
    for n in prange(N):
        hx = np.empty(S * V)
        hy = np.empty(S * V)
        yc = np.empty(V, dtype=np.int64)
        bits = np.zeros((H, fbits.shape[1]), dtype=np.uint64)
        x0, x1 = _load_item(hulls, nverts, n, hx, hy, V)
        r0, r1 = union_bits(hx, hy, nverts[n], V, W, H, yc, bits)
        w0, w1 = word_range(x0, x1, W)
        tot, sf = count_bits(bits, fbits, r0, r1, w0, w1)
        out[n, 0] = tot
        out[n, 1] = tot - sf
        out[n, 2] = f_count - sf


@pjit
def raster_kernel(hulls, nverts, masks):
    """Union silhouettes of hulls (N,S,V,2) with nverts (N,S) into masks (N,H,W) uint8 (zeroed)."""
    N = hulls.shape[0]
    S = hulls.shape[1]
    V = hulls.shape[2]
    H = masks.shape[1]
    W = masks.shape[2]
    for n in prange(N):
        hx = np.empty(S * V)
        hy = np.empty(S * V)
        yc = np.empty(V, dtype=np.int64)
        bits = np.zeros((H, (W + 63) // 64), dtype=np.uint64)
        _load_item(hulls, nverts, n, hx, hy, V)
        r0, r1 = union_bits(hx, hy, nverts[n], V, W, H, yc, bits)
        bits_to_mask(bits, r0, r1, masks[n])


def foreground_bits(fg) -> np.ndarray:
    """Packed rows (..., H, ⌈W/64⌉) uint64 of a 0/1 foreground (..., H, W): bit x mod 64 of word x div 64."""
    f = np.asarray(fg) != 0
    W = f.shape[-1]
    NW = (W + 63) // 64
    pad = np.zeros(f.shape[:-1] + (NW * 64,), dtype=np.uint8)
    pad[..., :W] = f
    b = np.packbits(pad, axis=-1, bitorder="little")            # byte k holds pixels 8k … 8k+7
    return np.ascontiguousarray(b.view("<u8").astype(np.uint64))


def _as_hulls(hulls, nverts):
    h = np.asarray(hulls, dtype=np.float64)
    nv = np.asarray(nverts, dtype=np.int64)
    if h.ndim == 3:
        h, nv = h[None], nv[None]
    if h.ndim != 4 or h.shape[-1] != 2 or nv.shape != h.shape[:2]:
        raise InputError(f"hulls: expected (N, S, V, 2) with nverts (N, S), got {h.shape} and {nv.shape}")
    if np.any(nv > h.shape[2]):
        raise InputError("nverts: a vertex count exceeds the hull buffer")
    used = np.arange(h.shape[2])[None, None, :] < nv[:, :, None]
    if not np.isfinite(h[used]).all():
        raise InputError("hulls: polygon vertices must be finite numbers")
    h = np.clip(h, -COORD_LIMIT, COORD_LIMIT)        # far-off vertices: keep the integer row maths in range
    # clockwise polygons are reversed (the kernels expect counter-clockwise, positive shoelace area)
    for n, s in zip(*np.nonzero(nv >= 3)):
        q = h[n, s, :nv[n, s]]
        if np.sum(q[:, 0] * np.roll(q[:, 1], -1) - np.roll(q[:, 0], -1) * q[:, 1]) < 0:
            h[n, s, :nv[n, s]] = q[::-1].copy()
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
    """Masks (N, H, W) uint8 of the union of each item's convex polygons (pixel rule: module docstring).

    hulls (N, S, V, 2) with vertex counts nverts (N, S) (or one item (S, V, 2), (S,)); either
    orientation; vertices are clamped to ±COORD_LIMIT.
    """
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
    out = np.empty((h.shape[0], 3), dtype=np.int64)
    counts_kernel(h, nv, f.shape[1], f.shape[0], foreground_bits(f), int((f != 0).sum()), out)
    return out
