"""The image likelihood p(y | x) of a pose's cones against one frame's observations (paper §5.2).

Notation. Camera c, particle p: S = the union of the particle's projected cone outlines
(:mod:`fasttrack.vision.outline`, rasterised by the rule of :mod:`fasttrack.vision.raster`), F = the
observed foreground, both at the observation resolution; dt = the observed edge distance transform.

    E_sil  = |S∧¬F| / |S|                               (1 when |S| = 0)
    E_bi   = ½ |S∧¬F| / |S| + ½ |F∧¬S| / |F|             (the F part is 0 when |F| = 0)
    E_edge = (1/K_c) Σ_k min(dt(q_k), d_max)² / d_max²   over the K_c points q_k sampled along the
             long sides of all the particle's outlines (nearest pixel; a point outside the image
             costs 1; no points: 1)

    log p(y | x) = −(1/σ²) Σ_c [ w_sil E_sil + w_bi E_bi + w_edge E_edge ]

An invalid pose (``valid`` False, or non-finite cones) gets −inf. A particle with a cone not in
front of camera c (a sample at z_c ≤ NEAR_PLANE_MM) gets E = 1 for every term in that camera.

One kernel call (:func:`likelihood_kernel`) scores all particles over all cameras, parallel over
chunks of particles, each chunk owning its scratch (:func:`chunk_scratch`: hull buffers, scanline
rows, a row bitmap). Each particle is scored by one inlined worker (:func:`score_particle`, shared
with the tracker's pose kernel :func:`fasttrack.tracking.scoring.pose_likelihood_kernel`, which
makes each pose's cones in the same pass): per camera it builds the 15 outlines
(:func:`~fasttrack.vision.outline.split_hull`, which also gives the two bridges that are the long
sides), scan-fills them into the bitmap and counts |S| and |S∧F| by popcount against the packed
foreground rows (:mod:`fasttrack.vision.raster`), and sums the chamfer cost over the long sides. Results do not depend on the thread count (chunks are
scheduled dynamically, SCHEDULE_CHUNKS at a time, so that a thread slowed by other load does not
hold up the frame). With ``small_cone_px`` > 0 a cone whose pixel radius is below it is outlined
with ``small_cone_samples`` points per ellipse (:func:`~fasttrack.vision.outline.cone_pixel_radius`).

:class:`FrameObservation` caches, per frame, what the kernel reads: packed cameras, packed
foreground rows and |F| per camera, and the chamfer cost table for a given d_max.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numba
import numpy as np
from numba import prange

from .._jit import njit, pjit
from ..errors import InputError
from .camera import Camera
from .outline import (bridge_sides, check_cones, cone_pixel_radius, ellipse_tables, long_sides, project_cone,
                      split_hull)
from .project import DISTORTED, pack_cameras
from .raster import count_bits, foreground_bits, union_bits
from .settings import CHUNK, SCHEDULE_CHUNKS, LikelihoodSettings


class PreparedObservation(NamedTuple):
    """Kernel inputs derived from a FrameObservation (see :meth:`FrameObservation.prepared`)."""
    cams: np.ndarray      # (C, N_CAM) packed cameras
    fbits: np.ndarray     # (C, H, ⌈W/64⌉) uint64 packed rows of F
    f_count: np.ndarray   # (C,) int64 |F|
    cost: np.ndarray      # (C, H, W) float64 min(dt, d_max)² / d_max² (a view of cost_flat)
    cost_flat: np.ndarray  # (C·H·W + 1,) float64 the costs, then 1 (the cost of a sample off the image)


@dataclass(eq=False)
class FrameObservation:
    """One frame, all cameras, at one scale.

    fg (C, Hs, Ws) uint8, 1 = foreground; edge_dt (C, Hs, Ws) float32, distance in pixels (at this
    scale) to the nearest edge, truncated; cameras already scaled to (Ws, Hs). Treat it as
    immutable once made: :meth:`prepared` caches what the kernel reads.
    """
    fg: np.ndarray
    edge_dt: np.ndarray
    cameras: tuple
    _cache: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self):
        fg = np.asarray(self.fg)
        dt = np.asarray(self.edge_dt)
        self.cameras = tuple(self.cameras)
        if fg.ndim == 2:
            fg = fg[None]
        if dt.ndim == 2:
            dt = dt[None]
        if fg.ndim != 3 or dt.shape != fg.shape:
            raise InputError(f"observation: fg {fg.shape} and edge_dt {dt.shape} must both be (C, H, W)")
        if len(self.cameras) != fg.shape[0]:
            raise InputError(f"observation: {fg.shape[0]} image(s) but {len(self.cameras)} camera(s)")
        for cam in self.cameras:
            if not isinstance(cam, Camera):
                raise InputError(f"observation: cameras must be Camera objects, got {type(cam).__name__}")
            if (cam.width, cam.height) != (fg.shape[2], fg.shape[1]):
                raise InputError(f"observation: camera {cam.name} is {cam.width}x{cam.height} but the images "
                                 f"are {fg.shape[2]}x{fg.shape[1]}; pass cameras scaled with Camera.scaled")
        if np.issubdtype(dt.dtype, np.floating) and np.isnan(dt).any():
            raise InputError("observation: edge_dt contains NaN")
        self.fg = np.ascontiguousarray(fg != 0, dtype=np.uint8) if fg.dtype != np.uint8 else np.ascontiguousarray(fg)
        self.edge_dt = np.ascontiguousarray(dt, dtype=np.float32)

    @property
    def shape(self) -> tuple[int, int, int]:
        """(C, H, W)."""
        return self.fg.shape

    def prepared(self, d_max: float) -> PreparedObservation:
        """Kernel inputs for chamfer truncation ``d_max`` (computed once per observation and d_max)."""
        base = self._cache.get("base")
        if base is None:
            F = self.fg != 0
            fbits = foreground_bits(F)
            f_count = F.sum(axis=(1, 2)).astype(np.int64)
            base = (pack_cameras(self.cameras), fbits, f_count)
            self._cache["base"] = base
        key = ("cost", float(d_max))
        cost = self._cache.get(key)
        if cost is None:
            d = np.minimum(self.edge_dt.astype(np.float64), float(d_max))
            flat = np.empty(d.size + 1)
            flat[:-1] = ((d * d) / (float(d_max) * float(d_max))).ravel()
            flat[-1] = 1.0
            cost = (flat[:-1].reshape(d.shape), flat)
            self._cache = {k: v for k, v in self._cache.items() if k == "base"}   # one d_max at a time
            self._cache[key] = cost
        return PreparedObservation(base[0], base[1], base[2], cost[0], cost[1])


@njit(error_model="numpy", inline="always")
def score_particle(cp, radii, inp, scratch, energies, p):
    """Σ_c [w_sil E_sil + w_bi E_bi + w_edge E_edge] of one particle's cones cp (S,4,3) over all
    cameras, its energies written to energies[p] (C,3). Serial worker of the kernels below: ``inp``
    is their :class:`KernelInputs`, ``scratch`` the chunk's (:func:`chunk_scratch`). Inlined, so
    that LLVM sees that the scratch arrays do not alias (as arguments of a called function they
    would block the vectorised loops: 35% slower)."""
    cams, H, W, fbits, f_count, cost, cosp, sinp, cosq, sinq, small_px, K, weights, _, need_sil, need_edge = inp
    px, py, order, hx, hy, hidx, nv, na, ms, sides, eidx, tk, yc, bits = scratch
    S = cp.shape[0]
    C = cams.shape[0]
    outside = C * H * W                             # the last entry of cost: 1, a sample off the image
    NW = (W + 63) >> 6
    uW = np.uint64(W)
    uH = np.uint64(H)
    V = px.shape[0] + 1                             # hull slot stride, 2M + 1 (see chunk_scratch)
    total = 0.0
    for c in range(C):
        cam = cams[c]
        distorted = cam[DISTORTED] != 0.0
        behind = False
        for s in range(S):
            small = small_px > 0.0 and cone_pixel_radius(cp, s, radii, cam) < small_px
            tc = cosq if small else cosp
            ts = sinq if small else sinp
            if project_cone(cp, s, radii, cam, tc, ts, px, py) < 0:
                behind = True
                break
            n, nas = split_hull(px, py, tc.shape[0], order, hx, hy, hidx, s * V, distorted)
            nv[s] = n
            na[s] = nas
            ms[s] = tc.shape[0]
        e_sil = 1.0
        e_bi = 1.0
        e_edge = 1.0
        if not behind:
            fc = f_count[c]
            e_bi = 1.0 if fc > 0 else 0.5
            if need_sil and fc > 0:
                r0, r1 = union_bits(hx, hy, nv, V, W, H, yc, bits)
                tot = 0
                sf = 0
                if r0 < r1:
                    tot, sf = count_bits(bits, fbits, c * H * NW, r0 * NW, r1 * NW)
                e_sil = (tot - sf) / tot if tot > 0 else 1.0
                e_bi = 0.5 * e_sil + 0.5 * (fc - sf) / fc
            if need_edge:
                acc = 0.0
                m = 0
                c0 = c * H * W
                for s in range(S):
                    if na[s] > 0:
                        ns = bridge_sides(hx, hy, s * V, nv[s], na[s], sides)
                    else:
                        ns = long_sides(hx, hy, hidx, s * V, nv[s], ms[s], sides)
                    # the cost-table index of every sample (a branch-free loop LLVM vectorises;
                    # outside the image: the entry `outside`, which holds 1), then their sum
                    # in sample order
                    for q in range(ns):
                        x0 = sides[q, 0]
                        y0 = sides[q, 1]
                        dx = sides[q, 2] - x0
                        dy = sides[q, 3] - y0
                        for k in range(K):
                            t = tk[k]
                            ix = math.floor(x0 + t * dx + 0.5)        # nearest pixel
                            iy = math.floor(y0 + t * dy + 0.5)
                            # as unsigned, a negative coordinate is also ≥ W (≥ H)
                            inside = (np.uint64(ix) < uW) & (np.uint64(iy) < uH)
                            eidx[q * K + k] = c0 + iy * W + ix if inside else outside
                    for i in range(ns * K):
                        acc += cost[np.uint64(eidx[i])]
                    m += ns * K
                if m > 0:
                    e_edge = acc / m
        energies[p, c, 0] = e_sil
        energies[p, c, 1] = e_bi
        energies[p, c, 2] = e_edge
        total += weights[0] * e_sil + weights[1] * e_bi + weights[2] * e_edge
    return total


@njit(inline="always")
def chunk_scratch(S, M, K, H, W):
    """A chunk's scratch for :func:`score_particle`: projected samples (px, py, order: 2M), hulls
    (hx, hy, hidx: slot s at s·V, V = 2M + 1), per-cone counts (nv, na, ms), the two long sides, the
    chamfer sample indices (2K) and positions t_k = (k + ½)/K, the raster's vertex rows (yc) and
    the row bitmap."""
    V = 2 * M + 1
    tk = np.empty(K)
    for k in range(K):
        tk[k] = (k + 0.5) / K
    return (np.empty(2 * M), np.empty(2 * M), np.empty(2 * M, dtype=np.int64), np.empty(S * V), np.empty(S * V),
            np.empty(S * V, dtype=np.int64), np.zeros(S, dtype=np.int64), np.zeros(S, dtype=np.int64),
            np.zeros(S, dtype=np.int64), np.zeros((2, 4)), np.empty(2 * K, dtype=np.int64), tk,
            np.empty(V, dtype=np.int64), np.zeros(H * ((W + 63) >> 6), dtype=np.uint64))


@njit(inline="always")
def finite_cones(cones, p):
    """True if every entry of cones[p] (S,4,3) is finite (a branch-free pass, no early exit)."""
    ok = True
    for s in range(cones.shape[1]):
        for r in range(4):
            for k in range(3):
                ok &= math.isfinite(cones[p, s, r, k])
    return ok


@njit(inline="always")
def invalid_particle(energies, logp, p):
    """An invalid particle: log p = −inf, energies NaN."""
    logp[p] = -np.inf
    for c in range(energies.shape[1]):
        for t in range(3):
            energies[p, c, t] = np.nan


class KernelInputs(NamedTuple):
    """The observation- and settings-side inputs of the likelihood kernels (one argument; add a new
    input here, in :func:`kernel_inputs` and where :func:`score_particle` unpacks it)."""
    cams: np.ndarray      # (C, N_CAM) float64 packed cameras
    H: int                # image rows
    W: int                # image columns
    fbits: np.ndarray     # (C·H·⌈W/64⌉,) uint64 flat packed foreground rows
    f_count: np.ndarray   # (C,) int64 |F|
    cost: np.ndarray      # (C·H·W + 1,) float64 flat chamfer costs, then 1 (a sample off the image)
    cosp: np.ndarray      # (M,) ellipse table (κ cos φ_k)
    sinp: np.ndarray      # (M,) ellipse table (κ sin φ_k)
    cosq: np.ndarray      # (M',) the table of cones thinner than small_px (empty: none)
    sinq: np.ndarray
    small_px: float       # pixel radius below which a cone uses (cosq, sinq); 0: never
    K: int                # chamfer samples per long side
    weights: np.ndarray   # (3,) float64 (w_sil, w_bi, w_edge)
    inv_s2: float         # 1/σ²
    need_sil: bool        # compute E_sil and E_bi (:func:`weighted_terms`)
    need_edge: bool       # compute E_edge


@pjit
def likelihood_kernel(cones, radii, valid, inp, energies, logp):
    """Score cones (P,S,4,3) in all cameras (images H×W) → energies (P,C,3) = (E_sil, E_bi, E_edge),
    logp (P,).

    ``inp`` is a :class:`KernelInputs`. A particle is scored if ``valid[p]`` and its cones are
    finite (:func:`finite_cones`). Parallel over chunks of CHUNK particles (module docstring);
    invalid particles get −inf and NaN.
    """
    P = cones.shape[0]
    S = cones.shape[1]
    M = max(inp.cosp.shape[0], inp.cosq.shape[0])
    for ch in prange((P + CHUNK - 1) // CHUNK):
        scratch = chunk_scratch(S, M, inp.K, inp.H, inp.W)
        for p in range(ch * CHUNK, min(P, (ch + 1) * CHUNK)):
            if not (valid[p] and finite_cones(cones, p)):
                invalid_particle(energies, logp, p)
                continue
            total = score_particle(cones[p], radii, inp, scratch, energies, p)
            logp[p] = -inp.inv_s2 * total


def kernel_inputs(obs: FrameObservation, settings: LikelihoodSettings, need_sil: bool | None = None,
                  need_edge: bool | None = None) -> KernelInputs:
    """Checked kernel inputs of an observation and likelihood settings (one-line errors on bad settings).

    ``need_sil`` / ``need_edge``: which passes run (None: :func:`weighted_terms` of the settings).
    """
    if not isinstance(obs, FrameObservation):
        raise InputError(f"likelihood: expected a FrameObservation, got {type(obs).__name__}")
    prep = obs.prepared(settings.d_max)
    cosp, sinp, cosq, sinq, small_px = ellipse_tables(settings.ellipse_samples, settings.small_cone_px,
                                                      settings.small_cone_samples, keypath="likelihood.")
    sil, edge = weighted_terms(settings)
    H, W = obs.shape[1:]
    return KernelInputs(prep.cams, int(H), int(W), prep.fbits.reshape(-1), prep.f_count, prep.cost_flat, cosp, sinp,
                        cosq, sinq, float(small_px), int(settings.edge_samples),
                        np.array(settings.weights, dtype=np.float64), 1.0 / float(settings.sigma) ** 2,
                        bool(sil if need_sil is None else need_sil), bool(edge if need_edge is None else need_edge))


def weighted_terms(settings: LikelihoodSettings) -> tuple[bool, bool]:
    """(need_sil, need_edge) of the kernels: the silhouette pass is needed if E_sil or E_bi has a
    weight, the chamfer pass if E_edge has one (a term with weight 0 is not computed)."""
    w = settings.weights
    return bool(w[0] > 0 or w[1] > 0), bool(w[2] > 0)


class parallel_chunks:
    """``with parallel_chunks():`` — prange iterations handed out SCHEDULE_CHUNKS at a time (dynamic
    scheduling: a thread delayed by other load does not hold up the frame)."""

    def __enter__(self):
        self.prev = numba.set_parallel_chunksize(SCHEDULE_CHUNKS)
        return self

    def __exit__(self, *exc):
        numba.set_parallel_chunksize(self.prev)
        return False


def _run(cones, radii, valid, obs: FrameObservation, settings: LikelihoodSettings, need_sil: bool | None = None,
         need_edge: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
    inp = kernel_inputs(obs, settings, need_sil, need_edge)
    c, r = check_cones(cones, radii)
    P = c.shape[0]
    if valid is None:
        v = np.ones(P, dtype=np.bool_)
    else:
        v = np.ascontiguousarray(np.asarray(valid, dtype=np.bool_))
        if v.shape != (P,):
            raise InputError(f"valid: expected shape ({P},), got {v.shape}")
    energies = np.empty((P, len(obs.cameras), 3))
    logp = np.empty(P)
    with parallel_chunks():
        likelihood_kernel(c, r, v, inp, energies, logp)
    return logp, energies


def log_likelihood(cones, radii, valid, obs: FrameObservation, settings: LikelihoodSettings) -> np.ndarray:
    """log p(y | x) (P,) float64 of cones (P,15,4,3) with radii (15,4); −inf where ``valid`` is False.

    Terms with weight 0 are not computed.
    """
    logp, _ = _run(cones, radii, valid, obs, settings)
    return logp


def likelihood_energies(cones, radii, valid, obs: FrameObservation,
                        settings: LikelihoodSettings) -> tuple[np.ndarray, np.ndarray]:
    """(log p (P,), energies (P, C, 3) = (E_sil, E_bi, E_edge)); every term computed, NaN where invalid."""
    return _run(cones, radii, valid, obs, settings, need_sil=True, need_edge=True)
