"""Serial Numba workers shared by CD-M training and predictive sampling, and their constants.

Notation (paper §3, §4, Appendix; DESIGN §6). Visible x ∈ R^D (a z-scored invariant pose), binary
hidden z ∈ {0,1}^H, component q = k ∈ {0..K−1}, history h ∈ R^{N·D} (newest frame first). Per
component k, with parameters W_k (D,H), A_k (N·D,D), B_k (N·D,H), C_k (D,), Dh_k (H,)::

    ĉ_k = C_k + h A_k                      dynamical visible bias   (Eq. 7)
    d̂_k = Dh_k + h B_k                     dynamical hidden bias    (Eq. 8)
    a_k = x W_k + d̂_k                      hidden input
    F_k(x|h) = ½‖x − ĉ_k‖² − Σ_j softplus(a_kj)                   (Eq. 15)
    p(q=k | x,h) ∝ exp(−F_k/τ)                                      (Eq. 16)
    p(z_j=1 | x,h,k) = σ(a_kj)                                      (Eq. 3)
    E[x | z,h,k] = ĉ_k + W_k z                                      (Eq. 4, mean field)

Stable forms used here, with e = exp(−|a|) ∈ (0, 1]::

    softplus(a) = max(a, 0) + log(1 + e)        Σ_j log(1 + e_j) = log Π_j (1 + e_j)
    σ(a) = 1/(1 + e) if a ≥ 0 else e/(1 + e)     (absolute error < 4.3e-18 from the clamp below)

The product has factors in (1, 2], so it is taken in blocks of :data:`PROD_BLOCK` terms (no
overflow) and costs one ``log`` per block instead of one per unit. ``exp`` is evaluated by
:func:`exp_neg_abs` — exp(x) = 2^(n/32)·exp(r), a 32-entry-per-octave table and a degree-6 Taylor
polynomial on |r| ≤ ln2/64 (relative error ≤ 2 ulp), the argument clamped at :data:`EXP_FLOOR`,
below which 1 + e rounds to 1 exactly;
it is plain arithmetic and a table look-up, so LLVM vectorises it (Numba here has no SVML, and
``math.exp`` in a loop is about 4× slower).

Random numbers are counter-based, so kernels need no generator state and give the same result
at any thread count: the uniform number ``c`` of item ``p`` (a training case or a particle) is
SplitMix64 (Steele, Lea & Flood 2014) applied to ``key_p + c·γ``, mapped to [0, 1) by its top 53
bits. Keys are drawn from the caller's ``numpy.random.Generator``. One Gibbs step ``s`` of an item
uses counters ``s·(H+1)`` (component draw) and ``s·(H+1) + 1 + j`` (hidden unit j); see
:func:`step_counter`. :func:`uniforms_numpy` computes the same numbers with NumPy (tests, references).

The parallel kernels work on blocks of ≤ :data:`BLOCK` items (:func:`n_blocks`, as many per thread).
Within a block the hidden inputs of all K components are one product with the concatenated weights
W_cat (D, K·H) (:func:`concat_weights`), taken in column tiles of :data:`HI_TILE` whose eight-row
slices every item of the block uses while they sit in L1 (:func:`hidden_inputs_block`). ĉ, d̂ are
formed per block from the GEMMs h A_cat, h B_cat (:func:`history_products`, :func:`history_block`).
Every item's sums are formed in one fixed order, so results depend neither on the block partition
nor on the thread count. The partial sums of :func:`softplus_sum` and :func:`half_sq_dist` run on
LLVM vectors (:func:`_softplus_lanes`, :func:`_sq_lanes`): the scalar loops' operations, lane by lane.
"""
from __future__ import annotations

import math
import threading

import numba
import numpy as np
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic, overload

from .._jit import njit

# ----------------------------------------------------------------------------------------------
# numeric constants (the only place that holds them)
# ----------------------------------------------------------------------------------------------

#: SplitMix64 increment (golden ratio) and finaliser multipliers
SPLITMIX_GAMMA = np.uint64(0x9E3779B97F4A7C15)
SPLITMIX_M1 = np.uint64(0xBF58476D1CE4E5B9)
SPLITMIX_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
#: 2^-53: a 53-bit integer times this is a double in [0, 1)
U53 = 1.0 / 9007199254740992.0
#: exp(x) for x below this is < 2^-57, so 1 + exp(x) == 1 in float64: clamping there is exact for softplus
EXP_FLOOR = -40.0
#: exp(x) = 2^(−m/EXP_TABLE_N) · exp(r): table steps per octave, Cody–Waite split of ln2/EXP_TABLE_N (fdlibm's ln 2)
EXP_TABLE_N = 32
EXP_INV_STEP = EXP_TABLE_N * 1.4426950408889634
EXP_STEP_HI = 6.93147180369123816490e-01 / EXP_TABLE_N
EXP_STEP_LO = 1.90821492927058770002e-10 / EXP_TABLE_N
#: EXP_TABLE[m] = 2^(−m/EXP_TABLE_N), m = 0 .. −EXP_FLOOR·EXP_INV_STEP (+1)
EXP_TABLE = np.exp2(-np.arange(int(np.ceil(-EXP_FLOOR * EXP_INV_STEP)) + 2) / EXP_TABLE_N)
#: Taylor coefficients 1/n!, n = 0..6 (|r| ≤ ln2/64: truncation < 4e-18 relative)
EXP_COEF = np.array([1.0 / math.factorial(n) for n in range(7)], dtype=np.float64)
#: the float32 twin of the exp constants (prediction kernel in single precision): 1 + e rounds to 1
#: below −17 (e^−17 < 2^−24); degree 3 suffices on |r| ≤ ln2/64 (truncation < 6e-10); ln 2 split
#: for float32 Cody–Waite (12-bit high part, so n·hi is exact for |n| < 2^12)
EXP32_FLOOR = np.float32(-17.0)
EXP32_INV_STEP = np.float32(EXP_TABLE_N * 1.4426950408889634)
EXP32_STEP_HI = np.float32(0.693145751953125 / EXP_TABLE_N)
EXP32_STEP_LO = np.float32(1.428606765330187045e-06 / EXP_TABLE_N)
EXP32_TABLE = np.exp2(-np.arange(int(np.ceil(17.0 * EXP_TABLE_N * 1.4426950408889634)) + 2) / EXP_TABLE_N).astype(np.float32)
EXP32_HALF, EXP32_ONE, EXP32_C2, EXP32_C3 = np.float32(0.5), np.float32(1.0), np.float32(0.5), np.float32(1.0 / 6.0)
#: terms per block of the softplus product Π (1 + e_j) (factors ≤ 2, so ≤ 2^512 per block)
PROD_BLOCK = 512


def step_counter(step: int, H: int) -> int:
    """First counter of Gibbs step ``step``: u[s·(H+1)] draws the component, u[s·(H+1)+1+j] hidden unit j."""
    return step * (H + 1)


# ----------------------------------------------------------------------------------------------
# counter-based uniforms
# ----------------------------------------------------------------------------------------------

@njit
def uniform(key, counter):
    """u = SplitMix64(key + counter·γ) · 2^-53 ∈ [0, 1) (key uint64, counter ≥ 0)."""
    z = key + np.uint64(counter) * SPLITMIX_GAMMA
    z = (z ^ (z >> _S30)) * SPLITMIX_M1
    z = (z ^ (z >> _S27)) * SPLITMIX_M2
    z = z ^ (z >> _S31)
    return np.float64(z >> _S11) * U53


def uniforms_numpy(keys, counters) -> np.ndarray:
    """NumPy twin of :func:`uniform`, broadcasting ``keys`` (uint64) against ``counters`` (int)."""
    keys = np.asarray(keys, dtype=np.uint64)
    c = np.asarray(counters, dtype=np.int64).astype(np.uint64)
    z = keys + c * SPLITMIX_GAMMA
    z = (z ^ (z >> _S30)) * SPLITMIX_M1
    z = (z ^ (z >> _S27)) * SPLITMIX_M2
    z = z ^ (z >> _S31)
    return (z >> _S11).astype(np.float64) * U53


def step_uniforms(keys, steps: int, H: int) -> tuple[np.ndarray, np.ndarray]:
    """The numbers a kernel draws for ``steps`` Gibbs steps: Uq (n, steps) and Uh (n, steps, H)."""
    keys = np.asarray(keys, dtype=np.uint64)
    s = np.arange(steps, dtype=np.int64)
    base = s * (H + 1)
    uq = uniforms_numpy(keys[:, None], base[None, :])
    uh = uniforms_numpy(keys[:, None, None], (base[:, None] + 1 + np.arange(H))[None, :, :])
    return uq, uh


@njit
def fill_step_uniforms(keys, steps, H, uq, uh):
    """Kernel twin of :func:`step_uniforms`: fills uq (n, steps) and uh (n, steps, H) in place."""
    for p in range(keys.shape[0]):
        key = keys[p]
        for s in range(steps):
            c = s * (H + 1)
            uq[p, s] = uniform(key, c)
            for j in range(H):
                uh[p, s, j] = uniform(key, c + 1 + j)


# ----------------------------------------------------------------------------------------------
# elementary maths
# ----------------------------------------------------------------------------------------------

@njit
def exp_neg_abs(a, lo, hi, e):
    """e[i] = exp(−|a[i]|) for i in [lo, hi), the argument clamped at EXP_FLOOR (vectorisable, ≤ 2 ulp)."""
    c2, c3, c4, c5, c6 = EXP_COEF[2], EXP_COEF[3], EXP_COEF[4], EXP_COEF[5], EXP_COEF[6]
    av = a[lo:hi]                                          # views indexed from 0: no wrap-around checks
    ev = e[lo:hi]
    for i in range(hi - lo):
        x = -abs(av[i])
        if x < EXP_FLOOR:
            x = EXP_FLOOR
        n = np.floor(x * EXP_INV_STEP + 0.5)              # n ≤ 0: exp(x) = 2^(n/32) · exp(r)
        r = (x - n * EXP_STEP_HI) - n * EXP_STEP_LO        # |r| ≤ ln2/64
        p = 1.0 + r * (1.0 + r * (c2 + r * (c3 + r * (c4 + r * (c5 + r * c6)))))
        ev[i] = EXP_TABLE[np.uint64(-n)] * p


#: float32 values per group of :func:`exp32_groups` (one 64-byte vector)
EXP32_LANES = 16
#: EXP32_TABLE[m] = EXP32_OCTAVE[m mod 32] · 2^−⌊m/32⌋ exactly (powers of two scale float32 exactly in its
#: normal range; checked for every entry when this module loads)
EXP32_OCTAVE = EXP32_TABLE[:EXP_TABLE_N].copy()
assert np.array_equal(
    EXP32_OCTAVE[np.arange(EXP32_TABLE.size) % EXP_TABLE_N]
    * np.ldexp(np.float32(1), -(np.arange(EXP32_TABLE.size) // EXP_TABLE_N)).astype(np.float32), EXP32_TABLE)


@njit(inline="always")
def exp32_neg_abs_one(a):
    """exp(−|a|) in float32 by the formula of :func:`exp_neg_abs32` (clamped at EXP32_FLOOR): one value."""
    x = -abs(a)
    if x < EXP32_FLOOR:
        x = EXP32_FLOOR
    n = np.floor(x * EXP32_INV_STEP + EXP32_HALF)
    r = (x - n * EXP32_STEP_HI) - n * EXP32_STEP_LO
    p = EXP32_ONE + r * (EXP32_ONE + r * (EXP32_C2 + r * EXP32_C3))
    return EXP32_TABLE[np.uint32(-n)] * p


def exp32_groups(a, e, lo, n16):
    """e[lo + i] = exp(−|a[lo + i]|) for i < EXP32_LANES·n16, the formula of :func:`exp_neg_abs32` (a, e
    float32). This Python body runs without JIT or AVX-512; compiled for an AVX-512 CPU, the overload
    below takes 16 values at a time and reads the table as EXP32_OCTAVE[m mod 32] · 2^−⌊m/32⌋ from two
    registers (``vpermi2ps``) instead of a gather: the same operations on the same values, the same bits."""
    av = a[lo:lo + EXP32_LANES * n16]
    ev = e[lo:lo + EXP32_LANES * n16]
    for i in range(EXP32_LANES * n16):
        ev[i] = exp32_neg_abs_one(av[i])


@intrinsic
def _exp32_lanes(typingctx, a, e, lo, n16):
    """:func:`exp32_groups` in LLVM IR on <16 x float> (see there); a, e 1-D C float32 arrays."""
    ok = (isinstance(a, types.Array) and isinstance(e, types.Array) and a.ndim == e.ndim == 1
          and a.layout == e.layout == "C" and a.dtype == e.dtype == types.float32
          and isinstance(lo, types.Integer) and isinstance(n16, types.Integer))
    if not ok:
        return None
    sig = types.void(a, e, lo, n16)

    def codegen(context, builder, sig, args):
        f32, i32, i64 = ir.FloatType(), ir.IntType(32), ir.IntType(64)
        L = EXP32_LANES
        vf = ir.VectorType(f32, L)
        vi = ir.VectorType(i32, L)
        start = context.cast(builder, args[2], sig.args[2], types.int64)
        count = context.cast(builder, args[3], sig.args[3], types.int64)
        pa = builder.gep(context.make_array(sig.args[0])(context, builder, args[0]).data, [start])
        pe = builder.gep(context.make_array(sig.args[1])(context, builder, args[1]).data, [start])
        mod = builder.module
        fabs = cgutils.get_or_insert_function(mod, ir.FunctionType(vf, [vf]), f"llvm.fabs.v{L}f32")
        floor = cgutils.get_or_insert_function(mod, ir.FunctionType(vf, [vf]), f"llvm.floor.v{L}f32")
        perm = cgutils.get_or_insert_function(mod, ir.FunctionType(vf, [vf, vi, vf]), "llvm.x86.avx512.vpermi2var.ps.512")

        def splat(v):
            return ir.Constant(vf, [float(v)] * L)
        lo_tab = ir.Constant(vf, [float(v) for v in EXP32_OCTAVE[:L]])
        hi_tab = ir.Constant(vf, [float(v) for v in EXP32_OCTAVE[L:2 * L]])
        floor_c, inv, half = splat(EXP32_FLOOR), splat(EXP32_INV_STEP), splat(EXP32_HALF)
        step_hi, step_lo, one = splat(EXP32_STEP_HI), splat(EXP32_STEP_LO), splat(EXP32_ONE)
        c2, c3 = splat(EXP32_C2), splat(EXP32_C3)

        def body(t, accs):
            off = builder.mul(t, ir.Constant(i64, L))
            av = builder.load(builder.bitcast(builder.gep(pa, [off]), vf.as_pointer()), align=4)
            x = builder.fneg(builder.call(fabs, [av]))
            x = builder.select(builder.fcmp_ordered("<", x, floor_c), floor_c, x)
            n = builder.call(floor, [builder.fadd(builder.fmul(x, inv), half)])
            r = builder.fsub(builder.fsub(x, builder.fmul(n, step_hi)), builder.fmul(n, step_lo))
            p = builder.fadd(one, builder.fmul(r, builder.fadd(one, builder.fmul(r, builder.fadd(c2, builder.fmul(r, c3))))))
            m = builder.fptosi(builder.fneg(n), vi)                      # 0 .. 786 (−n of a clamped x)
            octave = builder.lshr(m, ir.Constant(vi, [5] * L))
            idx = builder.and_(m, ir.Constant(vi, [EXP_TABLE_N - 1] * L))
            tab = builder.call(perm, [lo_tab, idx, hi_tab])
            scale = builder.bitcast(builder.shl(builder.sub(ir.Constant(vi, [127] * L), octave),
                                                ir.Constant(vi, [23] * L)), vf)
            ev = builder.fmul(builder.fmul(tab, scale), p)
            builder.store(ev, builder.bitcast(builder.gep(pe, [off]), vf.as_pointer()), align=4)
            return []
        _lane_loop(builder, count, [], body)
        return context.get_dummy_value()
    return sig, codegen


@overload(exp32_groups, jit_options={"cache": True})
def _exp32_groups_jit(a, e, lo, n16):
    ok = (isinstance(a, types.Array) and isinstance(e, types.Array) and a.ndim == e.ndim == 1
          and a.layout == e.layout == "C" and a.dtype == e.dtype == types.float32)
    if not ok or not _vector_path("exp32"):
        return exp32_groups                                 # the plain loop, compiled

    def impl(a, e, lo, n16):
        _exp32_lanes(a, e, lo, n16)
    return impl


@njit
def exp_neg_abs32(a, lo, hi, e):
    """float32 twin of :func:`exp_neg_abs` (relative error ≤ 2 float32 ulp, clamped at EXP32_FLOOR): the
    whole groups of EXP32_LANES by :func:`exp32_groups`, the rest here (the same formula)."""
    n16 = (hi - lo) // EXP32_LANES
    exp32_groups(a, e, lo, n16)
    lo = lo + EXP32_LANES * n16
    av = a[lo:hi]
    ev = e[lo:hi]
    for i in range(hi - lo):
        ev[i] = exp32_neg_abs_one(av[i])


@njit
def exp_neg_abs_auto(a, lo, hi, e):
    """:func:`exp_neg_abs32` for float32 arrays, :func:`exp_neg_abs` otherwise."""
    if e.itemsize == 4:
        exp_neg_abs32(a, lo, hi, e)
    else:
        exp_neg_abs(a, lo, hi, e)


# ----------------------------------------------------------------------------------------------
# partial sums in LLVM vectors
# ----------------------------------------------------------------------------------------------
# softplus_sum and half_sq_dist keep 8 (4) partial sums, lane r taking the terms r, r + 8, ... in
# order. LLVM will not vectorise such lanes from scalar code without fastmath (it does not seed its
# SLP vectoriser at loop-carried values), so the loops over whole groups are written here as LLVM
# IR on <4 x double> vectors: the same IEEE operations in the same order, lane by lane, hence the
# same bits as the scalar loops (float32 inputs are widened exactly, as Numba's scalar code does).

def _is_c1d(t) -> bool:
    return (isinstance(t, types.Array) and t.ndim == 1 and t.layout == "C"
            and t.dtype in (types.float32, types.float64))


def _vec4_loader(context, builder, aty, arr, lo):
    """load(off, dtype_out): <4 x ·> from arr[lo + off .. lo + off + 4) (1-D C array, no bounds check)."""
    ary = context.make_array(aty)(context, builder, arr)
    base = cgutils.get_item_pointer(context, builder, aty, ary, [lo], wraparound=False)
    elem = context.get_value_type(aty.dtype)
    vptr = ir.VectorType(elem, 4).as_pointer()
    align = context.get_abi_sizeof(elem)

    def load(off, widen):
        v = builder.load(builder.bitcast(builder.gep(base, [off]), vptr), align=align)
        return builder.fpext(v, ir.VectorType(ir.DoubleType(), 4)) if widen and aty.dtype == types.float32 else v
    return load


def _lane_loop(builder, n, init, body):
    """for t in range(n): accs = body(t, accs), on LLVM values (phis); returns the final accs."""
    i64 = ir.IntType(64)
    pre = builder.basic_block
    loop = builder.append_basic_block("lanes.loop")
    done = builder.append_basic_block("lanes.done")
    builder.cbranch(builder.icmp_signed(">", n, ir.Constant(i64, 0)), loop, done)
    builder.position_at_end(loop)
    t = builder.phi(i64)
    accs = [builder.phi(v.type) for v in init]
    new = body(t, accs)
    t1 = builder.add(t, ir.Constant(i64, 1))
    end = builder.basic_block
    builder.cbranch(builder.icmp_signed("<", t1, n), loop, done)
    t.add_incoming(ir.Constant(i64, 0), pre)
    t.add_incoming(t1, end)
    out = []
    for acc, v0, v1 in zip(accs, init, new):
        acc.add_incoming(v0, pre)
        acc.add_incoming(v1, end)
    builder.position_at_end(done)
    for v0, v1 in zip(init, new):
        ph = builder.phi(v0.type)
        ph.add_incoming(v0, pre)
        ph.add_incoming(v1, end)
        out.append(ph)
    return out


def _vec4(builder, vals):
    v = ir.Constant(ir.VectorType(ir.DoubleType(), 4), ir.Undefined)
    for r, x in enumerate(vals):
        v = builder.insert_element(v, x, ir.Constant(ir.IntType(32), r))
    return v


def _lanes(builder, vecs):
    return [builder.extract_element(v, ir.Constant(ir.IntType(32), r)) for v in vecs for r in range(4)]


@intrinsic
def _softplus_lanes(typingctx, a, e, lo, n8, s):
    """Lanes r = 0..7 over the n8 groups of eight from a[lo], e[lo] (1-D C arrays), t = 0..n8−1 in order:
    s_r ← s_r + max(a[lo+8t+r], 0) from the given s, p_r ← p_r · (1 + e[lo+8t+r]) from 1 (float64).
    Returns (s_0..s_7, p_0..p_7)."""
    if not (_is_c1d(a) and _is_c1d(e) and isinstance(lo, types.Integer) and isinstance(n8, types.Integer)
            and isinstance(s, types.UniTuple) and s.count == 8 and s.dtype == types.float64):
        return None
    sig = types.UniTuple(types.float64, 16)(a, e, lo, n8, s)

    def codegen(context, builder, sig, args):
        i64 = ir.IntType(64)
        v4 = ir.VectorType(ir.DoubleType(), 4)
        zero = ir.Constant(v4, [0.0] * 4)
        one = ir.Constant(v4, [1.0] * 4)
        la = _vec4_loader(context, builder, sig.args[0], args[0], args[2])
        le = _vec4_loader(context, builder, sig.args[1], args[1], args[2])
        n = context.cast(builder, args[3], sig.args[3], types.int64)
        s_in = [builder.extract_value(args[4], r) for r in range(8)]

        def body(t, accs):
            off = builder.mul(t, ir.Constant(i64, 8))
            out = []
            for h in range(2):
                x = la(builder.add(off, ir.Constant(i64, 4 * h)), True)
                out.append(builder.fadd(accs[h], builder.select(builder.fcmp_ordered(">", x, zero), x, zero)))
            for h in range(2):
                f = builder.fadd(one, le(builder.add(off, ir.Constant(i64, 4 * h)), True))
                out.append(builder.fmul(accs[2 + h], f))
            return out
        res = _lane_loop(builder, n, [_vec4(builder, s_in[:4]), _vec4(builder, s_in[4:]), one, one], body)
        return context.make_tuple(builder, sig.return_type, _lanes(builder, res))
    return sig, codegen


@intrinsic
def _sq_lanes(typingctx, x, c, n4):
    """Lanes r = 0..3 over the n4 groups of four of x − c (1-D C arrays of one dtype), in order:
    s_r ← s_r + d·d with d = x[4t+r] − c[4t+r] in the arrays' dtype, s from 0 (float64)."""
    if not (_is_c1d(x) and _is_c1d(c) and x.dtype == c.dtype and isinstance(n4, types.Integer)):
        return None
    sig = types.UniTuple(types.float64, 4)(x, c, n4)

    def codegen(context, builder, sig, args):
        i64 = ir.IntType(64)
        v4 = ir.VectorType(ir.DoubleType(), 4)
        izero = context.get_constant(types.intp, 0)
        lx = _vec4_loader(context, builder, sig.args[0], args[0], izero)
        lc = _vec4_loader(context, builder, sig.args[1], args[1], izero)
        n = context.cast(builder, args[2], sig.args[2], types.int64)
        widen = sig.args[0].dtype == types.float32

        def body(t, accs):
            off = builder.mul(t, ir.Constant(i64, 4))
            d = builder.fsub(lx(off, False), lc(off, False))
            sq = builder.fmul(d, d)
            return [builder.fadd(accs[0], builder.fpext(sq, v4) if widen else sq)]
        res = _lane_loop(builder, n, [ir.Constant(v4, [0.0] * 4)], body)
        return context.make_tuple(builder, sig.return_type, _lanes(builder, res))
    return sig, codegen


#: the widest chunk of :func:`_rows_sum`, in vectors of 32 bytes (its accumulators stay in registers)
ROWS_CHUNK = 8


@intrinsic
def _rows_sum(typingctx, x, c, Wt, idx, n):
    """x[i] = c[i] + Σ over the rows Wt[idx[q]], q < n, four rows per pass ((w0 + w1) + (w2 + w3), passes
    in order, the n mod 4 last rows one by one), for the columns i < D − D mod L taken in vectors of L
    = 32 bytes: chunks of ROWS_CHUNK, then one of ROWS_CHUNK/2, ..., 1 vectors as D needs, each chunk
    summed in registers over all the rows. x, c 1-D and Wt (H, D) 2-D C arrays of one dtype, idx int32.
    Returns the columns done (the last D mod L are the caller's)."""
    if not (_is_c1d(x) and _is_c1d(c) and x.dtype == c.dtype and isinstance(Wt, types.Array) and Wt.ndim == 2
            and Wt.layout == "C" and Wt.dtype == x.dtype and isinstance(idx, types.Array) and idx.ndim == 1
            and idx.layout == "C" and idx.dtype == types.int32 and isinstance(n, types.Integer)):
        return None
    sig = types.intp(x, c, Wt, idx, n)

    def codegen(context, builder, sig, args):
        i64 = ir.IntType(64)
        elem = context.get_value_type(sig.args[0].dtype)
        size = context.get_abi_sizeof(elem)
        L = 32 // size
        vptr = ir.VectorType(elem, L).as_pointer()
        xa, ca, wa, ia = (context.make_array(t)(context, builder, v) for t, v in zip(sig.args[:4], args[:4]))
        D = builder.extract_value(wa.shape, 1)
        n = context.cast(builder, args[4], sig.args[4], types.int64)
        n4 = builder.sdiv(n, ir.Constant(i64, 4))

        def k(v):
            return ir.Constant(i64, v)

        def vload(ptr, off):
            return builder.load(builder.bitcast(builder.gep(ptr, [off]), vptr), align=size)

        def row(q):                                 # &Wt[idx[q], 0]
            j = builder.sext(builder.load(builder.gep(ia.data, [q])), i64)
            return builder.gep(wa.data, [builder.mul(j, D)])

        def chunks(col0, count, nv):
            """``count`` chunks of nv vectors from column col0 on."""
            def chunk(t, _):
                col = builder.add(col0, builder.mul(t, k(nv * L)))
                offs = [builder.add(col, k(v * L)) for v in range(nv)]

                def four(u, accs):
                    r = [row(builder.add(builder.mul(u, k(4)), k(m))) for m in range(4)]
                    return [builder.fadd(a_, builder.fadd(builder.fadd(vload(r[0], o), vload(r[1], o)),
                                                         builder.fadd(vload(r[2], o), vload(r[3], o))))
                            for a_, o in zip(accs, offs)]

                def one(u, accs):
                    r = row(builder.add(builder.mul(n4, k(4)), u))
                    return [builder.fadd(a_, vload(r, o)) for a_, o in zip(accs, offs)]
                acc = _lane_loop(builder, n4, [vload(ca.data, o) for o in offs], four)
                acc = _lane_loop(builder, builder.sub(n, builder.mul(n4, k(4))), acc, one)
                for a_, o in zip(acc, offs):
                    builder.store(a_, builder.bitcast(builder.gep(xa.data, [o]), vptr), align=size)
                return []
            _lane_loop(builder, count, [], chunk)
            return builder.add(col0, builder.mul(count, k(nv * L)))

        nvec = builder.sdiv(D, k(L))
        col = chunks(k(0), builder.sdiv(nvec, k(ROWS_CHUNK)), ROWS_CHUNK)
        nv = ROWS_CHUNK // 2
        while nv >= 1:                              # the rest of nvec in binary: one chunk of each needed size
            has = builder.zext(builder.icmp_signed("!=", builder.and_(nvec, k(nv)), k(0)), i64)
            col = chunks(col, has, nv)
            nv //= 2
        return col
    return sig, codegen


@njit
def softplus_sum(a, e, lo, hi):
    """Σ_{i∈[lo,hi)} softplus(a_i) = Σ max(a_i, 0) + log Π (1 + e_i), e = exp(−|a|) (a, e 1-D C arrays):
    8 partial sums and products (lane r the terms lo + r, lo + r + 8, ...; :func:`_softplus_lanes`),
    the products restarted every PROD_BLOCK terms, the remainder of a block in lane 0."""
    s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = 0.0
    logp = 0.0
    for b0 in range(lo, hi, PROD_BLOCK):
        b1 = min(b0 + PROD_BLOCK, hi)
        n8 = (b1 - b0) // 8
        # for t < n8, r < 8: s_r += max(a[b0+8t+r], 0); p_r *= 1 + e[b0+8t+r] (p_r from 1)
        s0, s1, s2, s3, s4, s5, s6, s7, p0, p1, p2, p3, p4, p5, p6, p7 = _softplus_lanes(
            a, e, b0, n8, (s0, s1, s2, s3, s4, s5, s6, s7))
        av = a[b0:b1]
        ev = e[b0:b1]
        for i in range(8 * n8, b1 - b0):
            x0 = av[i]
            s0 += x0 if x0 > 0.0 else 0.0
            p0 *= 1.0 + ev[i]
        logp += math.log(((p0 * p1) * (p2 * p3)) * ((p4 * p5) * (p6 * p7)))
    return (((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7))) + logp


@njit
def half_sq_dist(x, c):
    """½‖x − c‖² (x, c 1-D C arrays of one dtype): 4 partial sums (lane r the terms r, r + 4, ...;
    :func:`_sq_lanes`), the remainder in lane 0."""
    n = x.shape[0]
    n4 = n // 4
    s0, s1, s2, s3 = _sq_lanes(x, c, n4)          # for t < n4, r < 4: s_r += (x[4t+r] − c[4t+r])²
    for i in range(4 * n4, n):
        d = x[i] - c[i]
        s0 += d * d
    return 0.5 * (((s0 + s1) + (s2 + s3)))


#: draws per group of :func:`compress_flags` (one vector of 16 int32)
COMPRESS_LANES = 16


def compress_flags(idx, n16):
    """For the first n16 groups of COMPRESS_LANES 0/1 flags in idx (int32, 1-D C), in order: the
    indices of the 1s written to idx[n:] (n counting the 1s so far; in place, as a write never passes
    the group being read); returns n. Entries of idx from n to 16·n16 are left undefined. This Python
    body is what runs without JIT or without AVX-512; compiled for an AVX-512 CPU, the overload below
    does each group with one register compress (``vpcompressd``) and one vector store, the same list."""
    n = 0
    for j in range(COMPRESS_LANES * n16):
        f = idx[j]
        idx[n] = j
        n += f
    return n


#: the AVX-512 paths of the compiled kernels (None: taken where the host CPU has AVX-512; False: the
#: plain loops, compiled). Read when a kernel is first compiled; either way the results are the same bits.
VECTOR_PATHS = {"compress": None, "exp32": None}


def _vector_path(name: str) -> bool:
    v = VECTOR_PATHS[name]
    return _host_has_avx512() if v is None else bool(v)


def _host_has_avx512() -> bool:
    try:
        import llvmlite.binding as llvm
        feats = llvm.get_host_cpu_features()
        return bool(feats.get("avx512f", False))
    except Exception:                                   # noqa: BLE001 — no feature list: take the scalar path
        return False


@intrinsic
def _compress_groups(typingctx, idx, n16):
    """:func:`compress_flags` in LLVM IR for AVX-512: per group t, mask = flags ≠ 0, the indices
    16t .. 16t + 15 compressed under the mask into the low lanes of a register (the register form;
    the memory form is microcoded and slow on some CPUs), stored whole at idx + n (its lanes past
    the count land inside the group just read), n += popcount(mask)."""
    if not (isinstance(idx, types.Array) and idx.ndim == 1 and idx.layout == "C" and idx.dtype == types.int32
            and isinstance(n16, types.Integer)):
        return None
    sig = types.intp(idx, n16)

    def codegen(context, builder, sig, args):
        i1, i16, i32, i64 = ir.IntType(1), ir.IntType(16), ir.IntType(32), ir.IntType(64)
        L = COMPRESS_LANES
        v = ir.VectorType(i32, L)
        data = context.make_array(sig.args[0])(context, builder, args[0]).data
        count = context.cast(builder, args[1], sig.args[1], types.int64)
        compress = cgutils.get_or_insert_function(builder.module, ir.FunctionType(
            v, [v, v, ir.VectorType(i1, L)]), f"llvm.x86.avx512.mask.compress.v{L}i32")
        ctpop = builder.module.declare_intrinsic("llvm.ctpop", [i16])
        iota = ir.Constant(v, list(range(L)))
        zero = ir.Constant(v, [0] * L)
        splat0 = ir.Constant(v, [0] * L)

        def body(t, accs):
            n = accs[0]
            base = builder.mul(t, ir.Constant(i64, L))
            flags = builder.load(builder.bitcast(builder.gep(data, [base]), v.as_pointer()), align=4)
            mask = builder.icmp_unsigned("!=", flags, zero)
            b = builder.insert_element(ir.Constant(v, ir.Undefined), builder.trunc(base, i32), ir.Constant(i32, 0))
            vals = builder.add(iota, builder.shuffle_vector(b, ir.Constant(v, ir.Undefined), splat0))
            packed = builder.call(compress, [vals, zero, mask])
            builder.store(packed, builder.bitcast(builder.gep(data, [n]), v.as_pointer()), align=4)
            got = builder.zext(builder.call(ctpop, [builder.bitcast(mask, i16)]), i64)
            return [builder.add(n, got)]
        (n,) = _lane_loop(builder, count, [ir.Constant(i64, 0)], body)
        return n
    return sig, codegen


@overload(compress_flags, jit_options={"cache": True})
def _compress_flags_jit(idx, n16):
    if not (isinstance(idx, types.Array) and idx.ndim == 1 and idx.layout == "C" and idx.dtype == types.int32) \
            or not _vector_path("compress"):
        return compress_flags                           # the plain loop, compiled

    def impl(idx, n16):
        return _compress_groups(idx, n16)
    return impl


# ----------------------------------------------------------------------------------------------
# the model's conditionals for one item
# ----------------------------------------------------------------------------------------------

@njit
def hidden_input(x, dhat_k, W_k, a, off):
    """a[off:off+H] = x W_k + d̂_k: axpys over the rows of W_k, eight rows per pass (vectorised along H)."""
    D, H = W_k.shape
    av = a[off:off + H]                    # 0-based view: no negative-index checks in the loops
    for j in range(H):
        av[j] = dhat_k[j]
    i = 0
    while i + 8 <= D:
        x0, x1, x2, x3, x4, x5, x6, x7 = x[i], x[i + 1], x[i + 2], x[i + 3], x[i + 4], x[i + 5], x[i + 6], x[i + 7]
        w0, w1, w2, w3, w4, w5, w6, w7 = W_k[i], W_k[i + 1], W_k[i + 2], W_k[i + 3], W_k[i + 4], W_k[i + 5], \
            W_k[i + 6], W_k[i + 7]
        for j in range(H):
            av[j] += (((x0 * w0[j] + x1 * w1[j]) + (x2 * w2[j] + x3 * w3[j]))
                      + ((x4 * w4[j] + x5 * w5[j]) + (x6 * w6[j] + x7 * w7[j])))
        i += 8
    while i < D:
        xi = x[i]
        w = W_k[i]
        for j in range(H):
            av[j] += xi * w[j]
        i += 1


@njit
def component_energies(x, chat, dhat, W, a, e, F):
    """For every k: a_k (into a[k·H:(k+1)·H]), e = exp(−|a_k|) and F[k] = F_k(x|h) (Eq. 15)."""
    K, D, H = W.shape
    for k in range(K):
        hidden_input(x, dhat[k], W[k], a, k * H)
    exp_neg_abs(a, 0, K * H, e)
    for k in range(K):
        F[k] = half_sq_dist(x, chat[k]) - softplus_sum(a, e, k * H, (k + 1) * H)


@njit
def draw_component(F, tau, u):
    """k with probability ∝ w_k = exp(−(F_k − min F)/τ): the first k with u·Σw < Σ_{l≤k} w_l.

    F (K,) is overwritten by the weights w.
    """
    K = F.shape[0]
    fmin = F[0]
    for k in range(1, K):
        if F[k] < fmin:
            fmin = F[k]
    total = 0.0
    for k in range(K):
        w = math.exp(-(F[k] - fmin) / tau)
        F[k] = w
        total += w
    t = u * total
    c = 0.0
    last = 0
    for k in range(K):
        w = F[k]
        c += w
        if w > 0.0:
            last = k
        if t < c:
            return k
    return last


@njit
def hidden_probs(a, e, off, H, prob):
    """prob[j] = σ(a[off+j]) from e = exp(−|a|)."""
    av = a[off:off + H]
    ev = e[off:off + H]
    for j in range(H):
        num = 1.0 if av[j] >= 0.0 else ev[j]
        prob[j] = num / (1.0 + ev[j])


@njit
def compact_active(idx, H):
    """idx[:H] holds 0/1 draws; rewrite idx[:n] as the indices of the 1s (in order) and return n.

    The whole groups of COMPRESS_LANES draws go through :func:`compress_flags` (one vector
    compress-store per group where the CPU has one), the rest one by one; either way idx[:n] is the
    same list."""
    n16 = H // COMPRESS_LANES
    n = compress_flags(idx, n16)
    for j in range(COMPRESS_LANES * n16, H):
        f = idx[j]
        idx[n] = j
        n += f
    return n


@njit
def sample_hidden(prob, key, c0, idx):
    """Draw z_j = [u[c0 + j] < prob[j]] and list the active units: idx[:n] = {j : z_j = 1}; returns n.

    The draws go to idx first (a vectorisable pass), then idx is compacted in place.
    """
    H = prob.shape[0]
    for j in range(H):
        idx[j] = 1 if uniform(key, c0 + j) < prob[j] else 0
    return compact_active(idx, H)


@njit
def probs_and_sample(a, e, off, H, prob, key, c0, idx):
    """:func:`hidden_probs` into prob and :func:`sample_hidden` from it, in one pass; returns n."""
    av = a[off:off + H]
    ev = e[off:off + H]
    for j in range(H):
        num = 1.0 if av[j] >= 0.0 else ev[j]
        pj = num / (1.0 + ev[j])
        prob[j] = pj
        idx[j] = 1 if uniform(key, c0 + j) < pj else 0
    return compact_active(idx, H)


@njit
def sample_hidden_from(a, e, off, H, key, c0, idx):
    """:func:`sample_hidden` with σ(a[off+j]) = num/(1 + e) from e = exp(−|a|), compared as
    u·(1 + e) < num (no division); the draws go to idx first (a vectorisable pass), then idx is
    compacted in place to the active units. Returns their number."""
    av = a[off:off + H]
    ev = e[off:off + H]
    for j in range(H):
        num = 1.0 if av[j] >= 0.0 else ev[j]
        idx[j] = 1 if uniform(key, c0 + j) * (1.0 + ev[j]) < num else 0
    return compact_active(idx, H)


@njit
def visible_mean(chat_k, Wt_k, idx, n, x):
    """x = ĉ_k + W_k z = ĉ_k + Σ_{j active} (W_kᵀ)[j] over the n active units idx[:n], four rows per pass
    (added in idx order, pairwise within a pass): the columns in vectors by :func:`_rows_sum`, the
    last D mod L here in the same order."""
    D = Wt_k.shape[1]
    i0 = _rows_sum(x, chat_k, Wt_k, idx, n)       # columns < i0: the loops below, in vector registers
    for i in range(i0, D):
        x[i] = chat_k[i]
    if i0 == D:
        return
    q = 0
    while q + 4 <= n:
        w0, w1, w2, w3 = Wt_k[idx[q]], Wt_k[idx[q + 1]], Wt_k[idx[q + 2]], Wt_k[idx[q + 3]]
        for i in range(i0, D):
            x[i] += (w0[i] + w1[i]) + (w2[i] + w3[i])
        q += 4
    while q < n:
        w = Wt_k[idx[q]]
        for i in range(i0, D):
            x[i] += w[i]
        q += 1


# ----------------------------------------------------------------------------------------------
# blocks of items: the all-component hidden inputs and the component draw
# ----------------------------------------------------------------------------------------------

#: items per block of the parallel kernels at most (they share each pass over W; any value gives the same result)
BLOCK = 16
#: columns of the concatenated weights per tile of :func:`hidden_inputs_block` (8 rows of the tile and the
#: tile of every item's inputs stay in L1; any value gives the same result)
HI_TILE = 256


def concat_weights(W) -> np.ndarray:
    """W_cat (D, K·H), C-contiguous, with W_cat[i, k·H + j] = W[k, i, j] (for K = 1 a view of W[0])."""
    K, D, H = W.shape
    return np.ascontiguousarray(W.transpose(1, 0, 2).reshape(D, K * H))


_WORK = threading.local()


def workspace(name: str, shape, dtype=np.float64) -> np.ndarray:
    """A C-contiguous scratch array of ``shape``, reused by later calls in this thread with the same
    name (its contents are then overwritten). Fresh large arrays cost page faults on every call
    (glibc returns freed heap tops to the system), which for K = 10 took a tenth of a training step."""
    n = int(np.prod(shape))
    cache = _WORK.__dict__
    buf = cache.get(name)
    if buf is None or buf.size < n or buf.dtype != dtype:
        buf = cache[name] = np.empty(max(n, 1), dtype)
    return buf[:n].reshape(shape)


def history_products(params, h, reuse: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """hA (P, K·D) = h A_cat and hB (P, K·H) = h B_cat for histories h (P, N·D) C-contiguous float64:
    the GEMMs of :meth:`~fasttrack.models.params.Params.history_terms` (same operands, same bits), so
    ĉ = hA + C and d̂ = hB + Dh there equal :func:`history_block` here. ``reuse``: into
    :func:`workspace` arrays (valid until the next call of this thread)."""
    K, D, H = params.W.shape
    ND = params.A.shape[1]
    P = h.shape[0]
    if not reuse:
        return h @ params.A.transpose(1, 0, 2).reshape(ND, K * D), h @ params.B.transpose(1, 0, 2).reshape(ND, K * H)
    A2 = workspace("A_cat", (ND, K * D))
    B2 = workspace("B_cat", (ND, K * H))
    np.copyto(A2.reshape(ND, K, D), params.A.transpose(1, 0, 2))
    np.copyto(B2.reshape(ND, K, H), params.B.transpose(1, 0, 2))
    hA = workspace("hA", (P, K * D))
    hB = workspace("hB", (P, K * H))
    np.matmul(h, A2, out=hA)
    np.matmul(h, B2, out=hB)
    return hA, hB


@njit
def history_block(hA, hB, C, Dh, p0, nb, ch, dh):
    """ĉ and d̂ of items p0 .. p0+nb−1 in the block's dtype: ch[q, k] = hA[p0+q, k·D:(k+1)·D] + C_k
    (nb, K, D) and dh[q] = hB[p0+q] + Dh (K·H,) flattened (see :func:`history_products`)."""
    K, D = C.shape
    KH = dh.shape[1]
    for q in range(nb):
        hq = hA[p0 + q]
        for k in range(K):
            for i in range(D):
                ch[q, k, i] = hq[k * D + i] + C[k, i]
        bq = hB[p0 + q]
        dq = dh[q]
        for j in range(KH):
            dq[j] = bq[j] + Dh[j]


def n_blocks(n: int) -> int:
    """Blocks for n items in a parallel kernel: a multiple of the Numba thread count (each thread gets
    as many), each of ≤ BLOCK items (see :func:`block_start`)."""
    T = numba.get_num_threads()
    return max(min(n, T * ((n + T * BLOCK - 1) // (T * BLOCK))), 1)


@njit
def block_start(b, n, nblk):
    """First item of block b when n items are split into nblk blocks of ⌊n/nblk⌋ or ⌈n/nblk⌉ items."""
    return (b * n) // nblk


@njit
def hidden_inputs_block(xs, nb, dhat, Wc, a):
    """a[q] = xs[q] W_cat + d̂[q] for items q < nb: every component's hidden input at once, with W_cat
    (D, K·H) from :func:`concat_weights` and d̂ (≥ nb, K·H) the rows of (P, K, H) flattened.

    Columns go in tiles of HI_TILE; within a tile the items share each pass over eight rows of W_cat
    (held in L1 with the tile of every item's inputs), so W is read from L2 once per block instead of
    once per item. Each item's sums are formed in the same order as :func:`hidden_input`, so the
    result depends neither on the block nor on the tile size.
    """
    D, KH = Wc.shape
    for j0 in range(0, KH, HI_TILE):
        j1 = min(j0 + HI_TILE, KH)
        T = j1 - j0
        for q in range(nb):
            aq = a[q, j0:j1]               # 0-based views: no negative-index checks in the loops
            dq = dhat[q, j0:j1]
            for j in range(T):
                aq[j] = dq[j]
        i = 0
        while i + 8 <= D:
            w0, w1, w2, w3 = Wc[i, j0:j1], Wc[i + 1, j0:j1], Wc[i + 2, j0:j1], Wc[i + 3, j0:j1]
            w4, w5, w6, w7 = Wc[i + 4, j0:j1], Wc[i + 5, j0:j1], Wc[i + 6, j0:j1], Wc[i + 7, j0:j1]
            for q in range(nb):
                xq = xs[q]
                x0, x1, x2, x3 = xq[i], xq[i + 1], xq[i + 2], xq[i + 3]
                x4, x5, x6, x7 = xq[i + 4], xq[i + 5], xq[i + 6], xq[i + 7]
                aq = a[q, j0:j1]
                for j in range(T):
                    aq[j] += (((x0 * w0[j] + x1 * w1[j]) + (x2 * w2[j] + x3 * w3[j]))
                              + ((x4 * w4[j] + x5 * w5[j]) + (x6 * w6[j] + x7 * w7[j])))
            i += 8
        while i < D:
            w = Wc[i, j0:j1]
            for q in range(nb):
                xi = xs[q, i]
                aq = a[q, j0:j1]
                for j in range(T):
                    aq[j] += xi * w[j]
            i += 1


@njit
def block_components(xs, nb, chat, dhat, W, Wc, a, e, F, tau, keys, c, fixed, ks):
    """One component draw for items q < nb of a block at visibles xs (Appendix steps 1 and 5).

    Fills a (all k, or only the fixed ones when every item of the block has one), e = exp(−|a|)
    (for the k used) and ks[q]: 0 if K = 1, ``fixed[q]`` if ≥ 0 (a labelled positive phase), else
    a draw from p(q | x, h) at τ with uniform counter ``c``. d̂ is (≥ nb, K·H) (see
    :func:`hidden_inputs_block`); F (≥ nb, K) is scratch (left holding the draw's weights).
    """
    K, D, H = W.shape
    all_fixed = K > 1
    for q in range(nb):
        if fixed[q] < 0:
            all_fixed = False
    if all_fixed:                  # a labelled positive phase: only each item's own component is needed
        for q in range(nb):
            k = fixed[q]
            hidden_input(xs[q], dhat[q, k * H:(k + 1) * H], W[k], a[q], k * H)
    else:
        hidden_inputs_block(xs, nb, dhat, Wc, a)
    for q in range(nb):
        if K == 1:
            exp_neg_abs_auto(a[q], 0, H, e[q])
            ks[q] = 0
        elif fixed[q] >= 0:
            k = fixed[q]
            exp_neg_abs_auto(a[q], k * H, (k + 1) * H, e[q])
            ks[q] = k
        else:
            aq = a[q]
            eq = e[q]
            Fq = F[q]
            exp_neg_abs_auto(aq, 0, K * H, eq)
            for k in range(K):
                Fq[k] = half_sq_dist(xs[q], chat[q, k]) - softplus_sum(aq, eq, k * H, (k + 1) * H)
            ks[q] = draw_component(Fq, tau, uniform(keys[q], c))
