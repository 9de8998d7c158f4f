"""Retargeting a mocap clip onto the 40-DoF body model (DESIGN §4, paper §5.1).

Notation: ``R_f, t_f`` are the world rotation and origin of model frame f (17 frames,
:mod:`fasttrack.body.model`), ``m_k`` a source point (:mod:`fasttrack.motion.families`: the 15
markers and a few helpers), ``G_j`` the world rotation of source joint j (world-aligned at rest, so
``G_j e_x`` is the joint's "forward" axis and ``G_j e_y`` its "left" axis).

Per frame and frame f, in tree order (parent p first), vectorised over time:

1. origin: ``t_f = t_p + R_p o_f`` with the constant offset ``o_f = mean_t R_pᵀ (m_origin(f) − t_p)``
   (exact where the source point is rigid in the parent: hips, shoulders, limbs);
2. a *target* world orientation ``T_f`` built from source points so that the model's rest
   conventions hold (x forward, y left, z up; limbs along −z, feet along +x): the segment axis aims
   from the model's own origin ``t_f`` at the source point of the next marker, and the remaining
   twist comes either from the source joint frame (``G_j e_x``) or, for the thighs, upper arms and
   shins, from the plane of the next bend (the hinge axis ``(d1 × d2)`` signed to agree with
   ``G_j e_y`` and blended with it by :data:`HINGE_BLEND`, so a nearly straight limb falls back on
   the source twist) — then the 2-DoF knee/elbow can point the next segment exactly;
3. the relative rotation ``R_pᵀ T_f`` is projected onto the frame's DoF: exact Euler decomposition
   in the DoF table's order for 3-DoF joints (the branch continuous in time), and for 1- and
   2-DoF joints the weighted least squares ``min_θ Σ_k w_k ‖R(θ) u_k − R_pᵀ T_f u_k‖²`` over the
   local axes ``u_k`` (segment axis weight :data:`AXIS_WEIGHT`, the others 1): closed form for one
   DoF, Levenberg–Marquardt from an Euler initial guess for two. The clavicles (2 DoF) point the
   shoulder exactly: ``Rx(a) Rz(b) v̂ = ŵ(t)`` with v the mean torso-frame shoulder direction;
4. ``R_f = R_p · R(θ_f)`` — the *model's* rotation, so projection errors do not accumulate.

(Step 3 is :mod:`fasttrack.motion.dof_fit`; the unwrapping below is :mod:`fasttrack.motion.unwrap`.)

Angles are unwrapped over time (``np.unwrap``) and each series is shifted by a multiple of 2π
into its joint limits where that helps; then, for each joint whose series still leaves its limits,
:func:`continuous_into_limits` picks per frame among the equivalent angle sets (the other Euler
branch ``(a+π, π−b, c+π)`` and 2π shifts of each angle) the path that leaves the limits least
while every step stays within ±π (a dynamic programme): the same posture gets the same angle
after arm circles, at any frame rate, and series inside their limits are kept bit for bit.
Nothing is clipped unless ``invalid: clamp`` asks for it (:func:`apply_invalid`). Segment lengths and offsets are the
subject's own (mean over the take; left and right cone lengths share one value per kind, as
:class:`~fasttrack.body.model.BodyShape` does); stature is estimated from the vertical chain.
The ground-truth markers are the source points, and ``residual_mm`` is
``mean_{t,m} ‖FK(poses)_m − markers_m‖`` with the project's FK kernel.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from ..body.kinematics import forward_kinematics, markers as fk_markers
from ..body.model import (DOF_AXIS, DOF_LOWER, DOF_UPPER, FRAME_DOF_COUNT, FRAME_DOF_START, FRAME_INDEX,
                          FRAME_PARENT, FRAMES, LENGTH_TABLE, MARKERS, N_DOF, N_FRAMES, BodyShape,
                          body_from_lengths)
from ..errors import InputError
from .dof_fit import _dof_rotation, _euler3_both, _point_clavicle, project_dofs
from .families import POINT_KEYS, resolve_frames, resolve_points
from .intake import TakeOptions, read_take
from .limits import MOSTLY_INVALID, LimitReport, invalid_warning, limit_report  # noqa: F401
from .resample import resample
from .skeleton import Clip
from .unwrap import continuous_into_limits, unwrap_into_limits

#: weight of the segment axis against the other local axes in the 1-/2-DoF least squares
AXIS_WEIGHT = 100.0
#: weight of the source twist axis added to the hinge axis (|d1 × d2| = sin of the bend angle)
HINGE_BLEND = 0.05


@dataclass(frozen=True)
class Retargeted:
    """A retargeted take: 40-D poses, ground-truth markers, the subject's body and the residual."""
    name: str
    fps: float
    poses: np.ndarray          # (F, 40) DOF layout, angles unwrapped
    markers: np.ndarray        # (F, 15, 3) ground truth (source skeleton joints, MARKERS order)
    body: BodyShape
    residual_mm: float         # mean over frames and markers of ‖FK(poses) − markers‖
    per_marker_mm: np.ndarray = field(default_factory=lambda: np.zeros(0))   # (15,) mean per marker
    max_mm: float = float("nan")   # largest single marker error
    source: str = ""
    notes: tuple = ()          # what reading inferred (axes, unit, rest pose) and what was done to invalid frames


# --------------------------------------------------------------------------------------------------
# small vector helpers (vectorised over frames)
# --------------------------------------------------------------------------------------------------

def _unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


def _perp(v, axis):
    """Component of v orthogonal to the unit vector ``axis`` (both (F,3))."""
    return v - np.sum(v * axis, axis=-1, keepdims=True) * axis


def _frame(primary, p_axis: int, p_sign: float, secondary, s_axis: int) -> np.ndarray:
    """Rotations (F,3,3) whose column ``p_axis`` is ``p_sign·primary`` and column ``s_axis`` lies along
    the part of ``secondary`` orthogonal to it (right-handed third column)."""
    a = _unit(p_sign * primary)
    b = _unit(_perp(secondary, a))
    R = np.empty(a.shape[:-1] + (3, 3))
    R[..., :, p_axis] = a
    R[..., :, s_axis] = b
    k = 3 - p_axis - s_axis
    # columns c_k = c_{k+1} × c_{k+2} (cyclic)
    c = {p_axis: a, s_axis: b}
    i1, i2 = (k + 1) % 3, (k + 2) % 3
    R[..., :, k] = np.cross(c[i1], c[i2])
    return R


def _hinge_axis(d1, d2, x_ref):
    """Hinge axis of the bend d1 → d2, signed to agree with the reference left axis and blended with it.

    The reference left axis is ``(−d̂1) × x_ref`` (y of the limb frame whose −z is d1 and whose x
    is the source joint's forward axis; rest T-pose arms have their source y along the bone).
    """
    y_ref = _frame(d1, 2, -1.0, x_ref, 0)[..., :, 1]
    c = np.cross(_unit(d1), _unit(d2))
    s = np.sign(np.sum(c * y_ref, axis=-1, keepdims=True))
    s[s == 0] = 1.0
    return c * s + HINGE_BLEND * _unit(y_ref)


def _mean_offset(Rp, tp, m):
    """``mean_t R_pᵀ (m − t_p)`` (3,)."""
    return np.einsum("fji,fj->fi", Rp, m - tp).mean(axis=0)


# --------------------------------------------------------------------------------------------------
# retargeting
# --------------------------------------------------------------------------------------------------

_FRAME_KEYS = ("pelvis", "torso", "head", "l_clavicle", "l_upper_arm", "l_lower_arm", "l_hand", "l_thigh",
               "l_shin", "l_foot", "r_clavicle", "r_upper_arm", "r_lower_arm", "r_hand", "r_thigh", "r_shin",
               "r_foot")
#: model frame → the source point at its origin
ORIGIN_POINT = {"pelvis": "pelvis", "torso": "spine_mid", "head": "thorax"}
for _s in "lr":
    ORIGIN_POINT.update({f"{_s}_clavicle": f"{_s}_clavicle", f"{_s}_upper_arm": f"{_s}_shoulder",
                         f"{_s}_lower_arm": f"{_s}_elbow", f"{_s}_hand": f"{_s}_wrist", f"{_s}_thigh": f"{_s}_hip",
                         f"{_s}_shin": f"{_s}_knee", f"{_s}_foot": f"{_s}_ankle"})
#: marker m → source point (the MARKERS order)
MARKER_POINT = tuple(MARKERS)


def _frame_dofs(f):
    s = FRAME_DOF_START[f]
    idx = [k for k in range(s, s + FRAME_DOF_COUNT[f]) if DOF_AXIS[k] < 3]
    return idx, tuple(int(DOF_AXIS[k]) for k in idx)


def retarget(clip: Clip) -> Retargeted:
    """Retarget ``clip`` onto the 40-DoF model (see the module docstring)."""
    sk = clip.skeleton
    src = clip.source or "<clip>"
    if clip.n_frames < 1:
        raise InputError(f"{src}: no frames to retarget")
    P = resolve_points(sk, POINT_KEYS, src)
    REF = resolve_frames(sk, tuple(k for k in _FRAME_KEYS), src)
    G, p = clip.global_transforms()
    ends = clip.end_positions(G, p)
    m = {k: (ends if is_end else p)[:, j] for k, (j, is_end) in P.items()}
    rest = sk.rest_positions()
    rest_pt = {k: (rest[j] + (sk.end_sites[j] if is_end else 0.0)) for k, (j, is_end) in P.items()}
    x_ref = {k: G[:, j, :, 0] for k, j in REF.items()}
    y_ref = {k: G[:, j, :, 1] for k, j in REF.items()}
    Fn = clip.n_frames
    if not np.all(np.isfinite(p)):
        raise InputError(f"{src}: frame {int(np.flatnonzero(~np.isfinite(p).all(axis=(1, 2)))[0])}: "
                         "joint positions are not finite")

    R = np.zeros((Fn, N_FRAMES, 3, 3))
    t = np.zeros((Fn, N_FRAMES, 3))
    off = np.zeros((N_FRAMES, 3))
    poses = np.zeros((Fn, N_DOF))
    others = {}                      # 3-DoF joint → its other Euler branch (continuous_into_limits)
    F_ = FRAME_INDEX

    # --- pelvis: the source root frame, aligned at rest (z up, y along the hip line)
    hip_line = rest_pt["l_hip"] - rest_pt["r_hip"]
    hip_line[2] = 0.0
    M0 = _frame(np.array([0.0, 0.0, 1.0])[None], 2, 1.0, hip_line[None], 1)[0]
    T0 = G[:, P["pelvis"][0]] @ M0
    idx, axes = _frame_dofs(0)
    poses[:, idx], others[tuple(idx)] = _euler3_both(axes, T0, DOF_LOWER[idx], DOF_UPPER[idx])
    poses[:, 0:3] = m["pelvis"]
    R[:, 0] = _dof_rotation(axes, poses[:, idx])
    t[:, 0] = m["pelvis"]

    def place(f):
        pa = FRAME_PARENT[f]
        off[f] = _mean_offset(R[:, pa], t[:, pa], m[ORIGIN_POINT[FRAMES[f]]])
        t[:, f] = t[:, pa] + R[:, pa] @ off[f]

    def solve(f, T, weights=None):
        """Project the target world orientation T onto frame f's DoF and set R_f."""
        pa = FRAME_PARENT[f]
        rel = np.swapaxes(R[:, pa], 1, 2) @ T
        idx, axes = _frame_dofs(f)
        if len(axes) == 3:
            th, others[tuple(idx)] = _euler3_both(axes, rel, DOF_LOWER[idx], DOF_UPPER[idx])
        else:
            th = project_dofs(axes, rel, weights)
        poses[:, idx] = th
        R[:, f] = R[:, pa] @ _dof_rotation(axes, th)

    seg_w = {"z": (1.0, 1.0, AXIS_WEIGHT), "x": (AXIS_WEIGHT, 1.0, 1.0)}

    # --- torso and head: axis at the next marker, twist from the source thorax / head frame
    f = F_["torso"]
    place(f)
    solve(f, _frame(m["thorax"] - t[:, f], 2, 1.0, x_ref["torso"], 0))
    f = F_["head"]
    place(f)
    solve(f, _frame(m["head"] - t[:, f], 2, 1.0, x_ref["head"], 0))
    head_len = float(np.mean(np.linalg.norm(m["head"] - t[:, f], axis=1)))

    lengths = {}
    for s in "lr":
        # --- clavicle: points the shoulder exactly (2 DoF)
        fc = F_[f"{s}_clavicle"]
        place(fc)
        tor = F_["torso"]
        wv = np.einsum("fji,fj->fi", R[:, tor], m[f"{s}_shoulder"] - t[:, fc])
        v = _unit(wv.mean(axis=0))
        idx, axes = _frame_dofs(fc)
        assert axes == (0, 2), "clavicle DoF are expected to be (x, z)"
        th0 = _point_clavicle(v, _unit(wv))
        poses[:, idx] = th0
        R[:, fc] = R[:, tor] @ _dof_rotation(axes, th0)
        # --- upper arm: axis at the elbow, twist from the elbow's bend plane
        fu = F_[f"{s}_upper_arm"]
        place(fu)
        d1 = m[f"{s}_elbow"] - t[:, fu]
        hinge = _hinge_axis(d1, m[f"{s}_wrist"] - m[f"{s}_elbow"], x_ref[f"{s}_upper_arm"])
        solve(fu, _frame(d1, 2, -1.0, hinge, 1))
        # --- lower arm (2 DoF): axis at the wrist, twist from the source wrist/forearm frame
        fl = F_[f"{s}_lower_arm"]
        place(fl)
        solve(fl, _frame(m[f"{s}_wrist"] - t[:, fl], 2, -1.0, x_ref[f"{s}_lower_arm"], 0), seg_w["z"])
        # --- hand (1 DoF)
        fh = F_[f"{s}_hand"]
        place(fh)
        solve(fh, _frame(m[f"{s}_hand_end"] - t[:, fh], 2, -1.0, x_ref[f"{s}_hand"], 0), seg_w["z"])
        lengths.setdefault("hand", []).append(np.mean(np.linalg.norm(m[f"{s}_hand_end"] - m[f"{s}_wrist"], axis=1)))
        # --- thigh: axis at the knee, twist from the knee's bend plane
        ft = F_[f"{s}_thigh"]
        place(ft)
        d1 = m[f"{s}_knee"] - t[:, ft]
        hinge = _hinge_axis(d1, m[f"{s}_ankle"] - m[f"{s}_knee"], x_ref[f"{s}_thigh"])
        solve(ft, _frame(d1, 2, -1.0, hinge, 1))
        # --- shin (2 DoF): axis at the ankle, twist from the foot's plane (so the 1-DoF ankle can aim the foot)
        fs = F_[f"{s}_shin"]
        place(fs)
        d1 = m[f"{s}_ankle"] - t[:, fs]
        hinge = _hinge_axis(d1, m[f"{s}_toe"] - m[f"{s}_ankle"], x_ref[f"{s}_shin"])
        solve(fs, _frame(d1, 2, -1.0, hinge, 1), seg_w["z"])
        # --- foot (1 DoF): +x at the toe
        ff = F_[f"{s}_foot"]
        place(ff)
        solve(ff, _frame(m[f"{s}_toe"] - t[:, ff], 0, 1.0, y_ref[f"{s}_foot"], 1), seg_w["x"])
        lengths.setdefault("foot", []).append(float(np.linalg.norm(rest_pt[f"{s}_toe_end"] - rest_pt[f"{s}_ankle"])))

    poses = unwrap_into_limits(poses)
    # the other branch, unwrapped alongside (continuous_into_limits brings it next to the series)
    poses = continuous_into_limits(poses, others, clip.fps)
    body = _body(off, head_len, lengths)
    truth = np.stack([m[k] for k in MARKER_POINT], axis=1)
    Rk, tk = forward_kinematics(poses, body)
    est = fk_markers(Rk, tk, body)
    err = np.linalg.norm(est - truth, axis=2)
    return Retargeted(name=clip.name, fps=clip.fps, poses=poses, markers=truth, body=body,
                      residual_mm=float(err.mean()), per_marker_mm=err.mean(axis=0), max_mm=float(err.max()),
                      source=clip.source)


def _body(off: np.ndarray, head_len: float, lengths: dict) -> BodyShape:
    """BodyShape from the fitted offsets (all given as vectors) and segment lengths."""
    F_ = FRAME_INDEX
    L = {}

    def side_mean(frame_suffix):
        return float(np.mean([np.linalg.norm(off[F_[f"{s}_{frame_suffix}"]]) for s in "lr"]))
    L["pelvis"] = max(float(off[F_["torso"], 2]), 1.0)
    L["torso"] = float(np.linalg.norm(off[F_["head"]]))
    L["head"] = head_len
    L["clavicle"] = side_mean("upper_arm")
    L["upper_arm"] = side_mean("lower_arm")
    L["lower_arm"] = side_mean("hand")
    L["hand"] = float(np.mean(lengths["hand"]))
    L["thigh"] = side_mean("shin")
    L["shin"] = side_mean("foot")
    L["foot"] = float(np.mean(lengths["foot"]))
    hip_drop = -float(np.mean([off[F_[f"{s}_thigh"], 2] for s in "lr"]))
    # stature: vertical chain ankle → head top, plus the table's ankle height (a fraction of H)
    chain = L["shin"] + L["thigh"] + hip_drop + L["pelvis"] + L["torso"] + L["head"]
    height = chain / (1.0 - LENGTH_TABLE["ankle_height"])
    L["hip_width"] = float(np.mean([abs(off[F_[f"{s}_thigh"], 1]) for s in "lr"]))
    L["hip_drop"] = hip_drop
    kw = {f"{FRAMES[f]}_offset": off[f].copy() for f in range(1, N_FRAMES)}
    return body_from_lengths(height, **L, **kw)


def load_take(path, fps: float | None, skeleton=None, name=None, options=None) -> Retargeted:
    """Read a take (:func:`fasttrack.motion.intake.read_take`: map, axes, unit, rest pose, leading T-pose
    dropped), resample to ``fps`` (None: keep the file's rate), retarget, apply ``options.invalid``."""
    opts = options if options is not None else TakeOptions()
    clip, notes = read_take(path, skeleton=skeleton, options=opts)
    if fps is not None:
        clip = resample(clip, fps)
    ret = retarget(clip)
    ret = dataclasses.replace(ret, notes=tuple(notes))
    ret = apply_invalid(ret, opts.invalid)
    if name is not None:
        ret = dataclasses.replace(ret, name=str(name))
    return ret


# --------------------------------------------------------------------------------------------------
# validity that tells
# --------------------------------------------------------------------------------------------------

def _residuals(poses, markers, body):
    Rk, tk = forward_kinematics(poses, body)
    err = np.linalg.norm(fk_markers(Rk, tk, body) - markers, axis=2)
    return float(err.mean()), err.mean(axis=0), float(err.max())


def apply_invalid(ret: Retargeted, action: str) -> Retargeted:
    """What to do with a take's invalid frames: ``keep`` (as retargeted), ``clamp`` (each DoF clipped into
    its limits; the residual is recomputed), ``widen`` (kept; the note says which limits to widen in
    the DoF table, :mod:`fasttrack.body.model`, and by how much), ``drop`` (only the longest run of
    valid frames is kept)."""
    if action == "keep":
        return ret
    rep = limit_report(ret.poses, ret.body)
    n_bad = int(np.sum(~rep.valid))
    if n_bad == 0:
        return ret
    src = Path(ret.source).name if ret.source else ret.name
    if action == "clamp":
        poses = np.clip(ret.poses, DOF_LOWER, DOF_UPPER)
        mean, per, mx = _residuals(poses, ret.markers, ret.body)
        note = f"{src}: invalid: clamp: {int(np.sum(np.any(rep._out_mask, axis=1)))} frames clipped into the limits"
        return dataclasses.replace(ret, poses=poses, residual_mm=mean, per_marker_mm=per, max_mm=mx,
                                   notes=ret.notes + (note,))
    if action == "widen":
        note = f"{src}: invalid: widen: {n_bad} invalid frames kept ({rep.describe(top=N_DOF) or 'collisions only'})"
        return dataclasses.replace(ret, notes=ret.notes + (note,))
    if action == "drop":
        v = rep.valid.astype(np.int8)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], v, [0]])))
        runs = edges.reshape(-1, 2)
        if runs.size == 0:
            raise InputError(f"{src}: invalid: drop: no valid frame left ({rep.describe()}); use clamp or widen")
        a, b = runs[np.argmax(runs[:, 1] - runs[:, 0])]
        poses, markers = ret.poses[a:b], ret.markers[a:b]
        mean, per, mx = _residuals(poses, markers, ret.body)
        note = f"{src}: invalid: drop: kept frames {a}:{b} (the longest valid run) of {ret.poses.shape[0]}"
        return dataclasses.replace(ret, poses=poses, markers=markers, residual_mm=mean, per_marker_mm=per, max_mm=mx,
                                   notes=ret.notes + (note,))
    raise InputError(f"invalid: {action!r}: expected keep, clamp, widen or drop")
