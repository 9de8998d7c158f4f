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
[⌈x_l⌉, ⌈x_r⌉) are OR-ed into a per-thread flat row bitmap (row y is the NW = ⌈W/64⌉ words
y·NW …; bit x mod 64 of word x div 64), so the union needs no span sorting or merging; then per
64-pixel word of the rows touched ``|S| += popcount(s)`` and ``|S∧F| += popcount(s & f)`` against
the packed foreground bits (:func:`foreground_bits`), O(1) per word — the bitwise counterpart of
per-row prefix sums (measured faster here than sorted span lists with integral rows). Whole rows
are counted, a contiguous loop that LLVM vectorises (AVX-512 ``vpopcntq``), rather than the words
of a bounding box. |S∧¬F| = |S| − |S∧F|, |F∧¬S| = |F| − |S∧F|. No full frame is allocated per
particle.

Speed notes (measured, kept): all polygons of an item are filled in one call (:func:`union_bits`)
with a single exit and unsigned indices, so no reference counting and no negative-index
wrap-around is left in its loops (a per-polygon call cost 8 atomic reference-count updates).

* :func:`popcount64` — LLVM ``ctpop`` intrinsic.
* :func:`union_bits`, :func:`count_bits`, :func:`bits_to_mask` — serial njit workers.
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


@njit(error_model="numpy", inline="always")
def _chain_edge(hx, hy, yc, base, n, i, j, ry, forward):
    """Walk a polygon chain from its edge i → j (forward: j = i + 1, else j = i − 1, cyclic) to the
    first edge whose lower end lies below row ry (⌈v_j⌉ > ry); returns (i, j, x_i, y_i, dx/dy)."""
    while yc[np.uint64(j)] <= ry:
        i = j
        if forward:
            j = i + 1 if i + 1 < n else 0
        else:
            j = i - 1 if i > 0 else n - 1
    xa = hx[np.uint64(base + i)]
    ya = hy[np.uint64(base + i)]
    return i, j, xa, ya, (hx[np.uint64(base + j)] - xa) / (hy[np.uint64(base + j)] - ya)


@njit(error_model="numpy")
def union_bits(hx, hy, nv, V, W, H, yc, bits):
    """OR the pixels of the S convex polygons (hx, hy)[s·V : s·V + nv[s]] into the flat row bitmap
    ``bits`` (H·NW,), NW = ⌈W/64⌉ (row y holds words y·NW … y·NW + NW − 1); returns the row range
    [r0, r1) touched (r0 ≥ r1: none).

    Per polygon: walks the right chain (forward from the top vertex) and the left chain (backward)
    row by row; rows are clipped to [0, H), columns to [0, W); ``yc`` (≥ max nv,) int64 is scratch
    for the vertices' ⌈v⌉. One call per item (its polygons in one loop), with unsigned indices
    (no wrap-around arithmetic) and a single exit, so that no reference counting is left in it.
    """
    NW = (W + 63) >> 6
    fW = float(W)
    R0 = H
    R1 = 0
    for s in range(nv.shape[0]):
        n = nv[np.uint64(s)]
        if n < 3:
            continue
        base = s * V
        top = 0
        ymin = hy[np.uint64(base)]
        ymax = ymin
        for i in range(n):
            y = hy[np.uint64(base + i)]
            yc[np.uint64(i)] = math.ceil(y)
            if y < ymin:
                ymin = y
                top = i
            if y > ymax:
                ymax = y
        r0 = max(math.ceil(ymin), 0)
        r1 = min(math.ceil(ymax), H)
        if r0 >= r1:
            continue
        R0 = min(R0, r0)
        R1 = max(R1, r1)
        # current right edge R_i → R_i+1 (forward) and left edge L_i−1 ← L_i (backward)
        ir, jr, xa_r, ya_r, sl_r = _chain_edge(hx, hy, yc, base, n, top, top + 1 if top + 1 < n else 0, r0, True)
        il, jl, xa_l, ya_l, sl_l = _chain_edge(hx, hy, yc, base, n, top, top - 1 if top > 0 else n - 1, r0, False)
        row = r0 * NW
        fy = float(r0)                                   # = ry, counted in floating point (exact)
        for ry in range(r0, r1):
            if ry >= yc[np.uint64(jr)]:
                ir, jr, xa_r, ya_r, sl_r = _chain_edge(hx, hy, yc, base, n, ir, jr, ry, True)
            if ry >= yc[np.uint64(jl)]:
                il, jl, xa_l, ya_l, sl_l = _chain_edge(hx, hy, yc, base, n, il, jl, ry, False)
            xl = xa_l + (fy - ya_l) * sl_l
            xr = xa_r + (fy - ya_r) * sl_r
            fy += 1.0
            a = math.ceil(min(max(xl, 0.0), fW))
            b = math.ceil(min(max(xr, 0.0), fW)) - 1     # last pixel
            if a <= b:                                   # bits a … b of the row
                wa = a >> 6
                wb = b >> 6
                ma = ALL_ONES << np.uint64(a & 63)
                mb = ALL_ONES >> np.uint64(63 - (b & 63))
                if wa == wb:
                    bits[np.uint64(row + wa)] |= ma & mb
                else:
                    bits[np.uint64(row + wa)] |= ma
                    for w in range(wa + 1, wb):
                        bits[np.uint64(row + w)] = ALL_ONES
                    bits[np.uint64(row + wb)] |= mb
            row += NW
    return R0, R1


@njit(error_model="numpy")
def count_bits(bits, fbits, f0, lo, hi):
    """(|S|, |S∧F|) over the words [lo, hi) of the flat bitmap S against the flat foreground words
    fbits[f0 + lo : f0 + hi]; clears what it reads."""
    S = 0
    SF = 0
    for i in range(lo, hi):
        s = bits[np.uint64(i)]
        S += popcount64(s)
        SF += popcount64(s & fbits[np.uint64(f0 + i)])
        bits[np.uint64(i)] = 0
    return S, SF


@njit
def bits_to_mask(bits, r0, r1, mask):
    """mask[y, x] = 1 where bit x of row y of the flat bitmap is set (rows [r0, r1)); clears them."""
    W = mask.shape[1]
    NW = (W + 63) >> 6
    for ry in range(r0, r1):
        for w in range(NW):
            s = bits[ry * NW + w]
            if s != 0:
                for q in range(64):
                    if (s >> np.uint64(q)) & np.uint64(1):
                        mask[ry, w * 64 + q] = 1
                bits[ry * NW + w] = 0


@njit
def _load_item(hulls, nverts, n, hx, hy, V):
    """Copy item n's hulls (S,V,2) into flat buffers (slot s at s·V)."""
    for s in range(hulls.shape[1]):
        for i in range(max(nverts[n, s], 0)):
            hx[s * V + i] = hulls[n, s, i, 0]
            hy[s * V + i] = hulls[n, s, i, 1]


@pjit
def counts_kernel(hulls, nverts, W, H, fbits, f_count, out):
    """Union silhouettes of hulls (N,S,V,2) with nverts (N,S) against the flat foreground words
    fbits (H·NW,) → out (N,3) = (|S|, |S∧¬F|, |F∧¬S|)."""
    N = hulls.shape[0]
    S = hulls.shape[1]
    V = hulls.shape[2]
    NW = (W + 63) >> 6
    for n in prange(N):
        hx = np.empty(S * V)
        hy = np.empty(S * V)
        yc = np.empty(V, dtype=np.int64)
        bits = np.zeros(H * NW, dtype=np.uint64)
        _load_item(hulls, nverts, n, hx, hy, V)
        r0, r1 = union_bits(hx, hy, nverts[n], V, W, H, yc, bits)
        tot = 0
        sf = 0
        if r0 < r1:
            tot, sf = count_bits(bits, fbits, 0, r0 * NW, r1 * NW)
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
        bits = np.zeros(H * ((W + 63) // 64), dtype=np.uint64)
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
    counts_kernel(h, nv, f.shape[1], f.shape[0], foreground_bits(f).ravel(), int((f != 0).sum()), out)
    return out
