"""Benchmark of the body model: forward kinematics and pose validity for a particle-sized batch.

Times, as medians over ``args.repeats`` repeats (after a warm-up call that compiles), for
``args.poses`` (default 1000) random poses × 15 segments:

* FK: :func:`~fasttrack.body.kinematics.forward_kinematics` (Numba, parallel over poses) against
  :func:`~fasttrack.body.kinematics.fk_reference` (plain NumPy, vectorised over poses);
* validity: :func:`~fasttrack.body.kinematics.validity` end to end (FK + cones + kernel) against
  NumPy FK + cones + :func:`validity_numpy` (a vectorised twin: limits, then the clamped
  closest-point distance of the 13 leg/arm pairs), and the kernel alone against
  :func:`validity_numpy`, both on the same precomputed cones.

Throughput is poses/s and segments/s (= 15 × poses/s); the ratio is NumPy time / Numba time.
"""
from __future__ import annotations


import numba
import numpy as np

from . import median_seconds
from .._jit import set_threads
from ..body.kinematics import (COLLISION_PAIRS, collision_min_distance, cones, fk_reference, forward_kinematics,
                               pose_cones, validity, validity_kernel)
from ..body.model import DOF_LOWER, DOF_UPPER, N_DOF, N_SEGMENTS, ROOT_XY, ROOT_Z, body_from_lengths


def _median_s(fn, repeats: int) -> float:
    return median_seconds(fn, repeats)


def bench_poses(rng: np.random.Generator, P: int) -> np.ndarray:
    """P poses: angles uniform over the middle 60% of each joint range, a random root; most are valid."""
    lo = np.where(np.isfinite(DOF_LOWER), DOF_LOWER, -np.pi)
    hi = np.where(np.isfinite(DOF_UPPER), DOF_UPPER, np.pi)
    mid, half = (lo + hi) / 2, 0.3 * (hi - lo)
    x = rng.uniform(mid - half, mid + half, size=(P, N_DOF))
    x[:, list(ROOT_XY)] = rng.uniform(-2000, 2000, size=(P, 2))
    x[:, ROOT_Z] = rng.uniform(850, 1050, size=P)
    return x


def _segment_distance_np(p0, p1, q0, q1):
    """Vectorised clamped closest-point distance of segments [p0,p1], [q0,q1] (…,3), lengths > 0."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a = (d1 * d1).sum(-1)
    e = (d2 * d2).sum(-1)
    f = (d2 * r).sum(-1)
    c = (d1 * r).sum(-1)
    b = (d1 * d2).sum(-1)
    den = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(den > 1e-12, np.clip((b * f - c * e) / den, 0.0, 1.0), 0.0)
    t = (b * s + f) / e
    s = np.where(t < 0.0, np.clip(-c / a, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / a, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    dv = (p0 + d1 * s[..., None]) - (q0 + d2 * t[..., None])
    return np.sqrt((dv * dv).sum(-1))


def validity_numpy(poses: np.ndarray, body, cone_array: np.ndarray) -> np.ndarray:
    """Plain NumPy twin of :func:`~fasttrack.body.kinematics.validity` (given the cones)."""
    ok = np.all((poses >= DOF_LOWER) & (poses <= DOF_UPPER), axis=1)
    A, B = COLLISION_PAIRS[:, 0], COLLISION_PAIRS[:, 1]
    d = _segment_distance_np(cone_array[:, A, 0], cone_array[:, A, 1], cone_array[:, B, 0], cone_array[:, B, 1])
    return ok & np.all(d >= collision_min_distance(body), axis=1)


def run(args) -> None:
    repeats = max(1, int(getattr(args, "repeats", 20) or 20))
    if getattr(args, "quick", False):
        repeats = min(repeats, 3)
    P = int(getattr(args, "poses", 1000) or 1000)
    set_threads(getattr(args, "threads", 0))
    rng = np.random.default_rng(0)
    body = body_from_lengths(1750.0)
    x = bench_poses(rng, P)
    cone_array = pose_cones(x, body)
    ends = np.ascontiguousarray(cone_array[:, :, :2])
    min_dist = collision_min_distance(body)
    out = np.empty(P, dtype=np.bool_)

    R, t = forward_kinematics(x, body)
    Rr, tr = fk_reference(x, body)
    fk_err = max(float(np.abs(R - Rr).max()), float(np.abs(t - tr).max()))
    v_numba = validity(x, body)
    v_numpy = validity_numpy(x, body, cone_array)

    rows = [
        ("FK  forward_kinematics (Numba)", _median_s(lambda: forward_kinematics(x, body), repeats), "fk"),
        ("FK  fk_reference (NumPy)", _median_s(lambda: fk_reference(x, body), repeats), "fk_ref"),
        ("validity() end to end (Numba)", _median_s(lambda: validity(x, body), repeats), "val"),
        ("validity end to end (NumPy)",
         _median_s(lambda: validity_numpy(x, body, cones(*fk_reference(x, body), body)), repeats), "val_np"),
        ("validity_kernel on cones (Numba)",
         _median_s(lambda: validity_kernel(x, ends, DOF_LOWER, DOF_UPPER, COLLISION_PAIRS, min_dist, out), repeats),
         "kern"),
        ("validity_numpy on cones (NumPy)", _median_s(lambda: validity_numpy(x, body, cone_array), repeats),
         "val_ref"),
    ]
    tm = {key: s for _, s, key in rows}
    ratio = {"fk": tm["fk_ref"] / tm["fk"], "fk_ref": 1.0, "kern": tm["val_ref"] / tm["kern"], "val_ref": 1.0,
             "val": tm["val_np"] / tm["val"], "val_np": 1.0}
    print(f"body model: P={P} poses x {N_SEGMENTS} segments, numba threads={numba.get_num_threads()}, "
          f"median of {repeats}")
    print(f"{'':36s}{'ms/call':>10s}{'poses/s':>12s}{'segments/s':>13s}{'NumPy/Numba':>13s}")
    for label, s, key in rows:
        print(f"{label:36s}{1e3 * s:10.3f}{P / s:12.3g}{N_SEGMENTS * P / s:13.3g}{ratio[key]:13.1f}")
    print(f"FK max |Numba - NumPy| = {fk_err:.1e}; validity agrees on {int(np.sum(v_numba == v_numpy))}/{P} poses "
          f"({int(v_numba.sum())} valid)")
