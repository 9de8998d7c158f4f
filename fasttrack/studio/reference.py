"""Plain NumPy reference of the studio's actor z-buffer (tests, benchmarks): the same ray / solid
intersections as :mod:`fasttrack.studio.rays`, vectorised over the rays of a whole image.
"""
from __future__ import annotations

import numpy as np

from .rays import CameraView
from .solids import KIND_CAPSULE, Solids


def _np_capsule(p, o, d):
    """Vectorised NumPy version of :func:`_hit_capsule` over rays d (N, 3): depths (N,), inf on a miss."""
    a, b, ra, rb = p[0:3], p[3:6], p[6], p[7]
    ba, oa, ob = b - a, o - a, o - b
    rr = ra - rb
    m0, m1, m5, m7 = ba @ ba, ba @ oa, oa @ oa, ob @ ob
    m2, m3, m6 = d @ ba, d @ oa, d @ ob
    out = np.full(len(d), np.inf)
    body = np.zeros(len(d), dtype=bool)
    d2 = m0 - rr * rr
    if d2 > 0:
        k2 = d2 - m2 * m2
        k1 = d2 * m3 - m1 * m2 + m2 * rr * ra
        k0 = d2 * m5 - m1 * m1 + m1 * rr * ra * 2.0 - m0 * ra * ra
        h = k1 * k1 - k0 * k2
        with np.errstate(invalid="ignore", divide="ignore"):
            s = (-np.sqrt(h) - k1) / k2
            y = m1 - ra * rr + s * m2
            body = (h >= 0) & (k2 != 0) & (y > 0) & (y < d2) & (s > 0)
            out[body] = s[body]
            miss = h < 0
    else:
        miss = np.zeros(len(d), dtype=bool)
    with np.errstate(invalid="ignore"):
        s1 = -m3 - np.sqrt(m3 * m3 - m5 + ra * ra)
        s2 = -m6 - np.sqrt(m6 * m6 - m7 + rb * rb)
    for s in (s1, s2):
        ok = ~body & ~miss & np.isfinite(s) & (s > 0) & (s < out)
        out[ok] = s[ok]
    return out


def _np_ellipsoid(p, o, d):
    M = p[3:12].reshape(3, 3)
    q0 = M @ (o - p[0:3])
    qd = d @ M.T
    a = np.sum(qd * qd, 1)
    b = qd @ q0
    c = q0 @ q0 - 1.0
    h = b * b - a * c
    with np.errstate(invalid="ignore"):
        s = (-b - np.sqrt(h)) / a
    return np.where((h >= 0) & (s > 0), s, np.inf)


def reference_mask(view: CameraView, solids: Solids, f: int, bg_depth=None) -> tuple[np.ndarray, np.ndarray]:
    """Plain NumPy z-buffer over the whole image: (index of the nearest solid or -1 (H, W), depth (H, W))."""
    H, W = view.camera.height, view.camera.width
    d = view.rays.reshape(-1, 3)
    z = np.full(H * W, np.inf) if bg_depth is None else bg_depth.reshape(-1).copy()
    idx = np.full(H * W, -1, dtype=np.int64)
    for s in range(solids.n_solids):
        p = solids.params[f, s]
        t = _np_capsule(p, view.origin, d) if solids.kind[s] == KIND_CAPSULE else _np_ellipsoid(p, view.origin, d)
        near = t < z
        z[near] = t[near]
        idx[near] = s
    return idx.reshape(H, W), z.reshape(H, W)
