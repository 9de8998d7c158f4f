"""Joining mocap clips into one synthetic sequence (a walk then a jog, ...), at the Clip level.

No shipped take holds an activity transition, so a transition test sequence is built from two
held-out takes played one after the other (DESIGN §4; the result is flagged ``synthetic``).

Notation (per clip, frames t; see :mod:`fasttrack.motion.skeleton` for the conventions):
``R_j(t)`` local rotation of joint j, ``r(t)`` root translation (mm, Z up), heading
``ψ(t) = atan2(f_y, f_x)`` with ``f = R_0(t) e_x`` (the root's forward axis; a rest skeleton faces +X).

For the next clip b after the joined clip a (``n_a`` frames, last frame ``a_e``):

* heading: b is turned about Z by ``Δψ = ψ_a(a_e) − ψ_b(0)``: ``R_0 ← Rz(Δψ) R_0`` and its ground
  velocities ``v_b(t) = r_b(t+1) − r_b(t)`` (xy) are turned by the same ``Rz(Δψ)``;
* root ground position: integrated from ``r_a(a_e)``, step ``s_k = (1−u_k) v_a + u_k Rz(Δψ) v_b(k−1)``
  (``v_a`` = a's last step; ``v_b(−1) := v_b(0)``), so the position is continuous and the speed blends;
* blend: for the first ``L = blend`` frames of b (k = 0..L−1), ``u_k = (k+1)/(L+1)``,
  ``q_j(n_a+k) = slerp(q_j^a(a_e), q_j^b(k), u_k)`` for every joint (root after the heading turn), and
  the root height ``z = (1−u_k) z_a(a_e) + u_k z_b(k)``; frames after the blend are b's own (u = 1).

The joined clip has ``n_a + n_b`` frames; ``segments = ((label_a, 0, n_a), (label_b, n_a, n_a + n_b))``.
Clips must share fps and joint names; the first clip's skeleton (offsets) is used for the result
(only local rotations and root motion are taken from the others).

Phase-matched joins (:func:`phase_join_clips`, ``method: phase``) join the way motion graphs do,
with the gait of :mod:`fasttrack.motion.gait` (phase φ in cycles, period T frames, rate r = 1/T
cycles/frame; a static clip has r = 0 and stride 0):

* blend weight over the L blend frames k = 0..L−1: ``w_k = ½ − ½ cos(π (k+1)/(L+1))`` (smooth, 0 → 1);
  L = round(blend_seconds · fps), raised until the blend covers at least one cycle of the blended
  gait, Σ r(k) ≥ 1 (with a static side: at least one period of the moving one, L ≥ T);
* time warp: the blend's phase advances at ``r(k) = (1−w_k) r_a + w_k r_b``, ``Φ(k) = Σ_{i<k} r(i)``;
  a is sampled at ``t_a(k) = φ_a⁻¹(φ_a(s) + Φ(k))`` and b at ``t_b(k) = φ_b⁻¹(φ_b(c) + Φ(k))`` (slerp
  between frames). The cut c in b is the earliest time with ``φ_b(c) ≡ φ_a(s) (mod 1)`` (same foot,
  same point of its cycle); the blend start s in a is, of the frames of a's last cycle with
  ``t_a(L−1) ≤ n_a − 1``, the one that gives the earliest c (the latest on a tie), so little of b is lost. A static side is played at its own rate from s = n_a − L (a) or c = 0 (b); with a static
  a, c is b's frame of its first cycle nearest a's last pose (summed joint rotation angles);
* joint rotations (root after b's heading turn) ``slerp(q_a(t_a), q_b(t_b), w_k)``; root height
  ``(1−w) z_a(t_a) + w z_b(t_b)``;
* heading: b is turned by ``Δψ`` = circular mean heading of a over its blend window − that of b
  over its window, so b continues a's direction (its own path shape after the blend);
* root ground speed (mm/frame) ``v(k) = r(k) · S(k)``, ``S(k) = (1−w_k) S_a + w_k S_b`` with the
  stride ``S = v̄ / r`` (v̄ the mean ground speed over the clip's blend window; S = 0 when static),
  i.e. the speed that keeps the blended stride on the ground; it moves monotonically from v̄_a to
  v̄_b whenever cadence and stride change the same way (walk → jog, stand → walk); otherwise
  ``v(k) = (1−w_k) v̄_a + w_k v̄_b``. Position ``xy(k) = xy(k−1) + v(k) d(k)``, ``d(k)`` the unit
  of ``(1−w_k) d_a + w_k Rz(Δψ) d_b`` (directions of travel over the windows; the heading when
  a side hardly moves). The root's within-stride ground sway (a few cm) is not kept over the blend;
* after the blend b continues at ``t_b(L−1) + m`` (m = 1, 2, ...) with its own turned steps.

The output is ``a[0:s]``, the L blend frames, then the rest of b. Segments: the blend frames with
``w_k < ½`` count to a's label, the others to b's (so each part's segment ends where the blend is
half way); :func:`phase_join_clips` also returns the blend's frame ranges.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .gait import analyse, foot_points
from .skeleton import Clip, matrix_to_quat, quat_to_matrix, rot_axis, slerp


def heading(R_root: np.ndarray) -> np.ndarray:
    """Yaw ψ (...) of root rotations (..., 3, 3): the angle of ``R e_x`` projected on the ground plane."""
    R = np.asarray(R_root, dtype=np.float64)
    return np.arctan2(R[..., 1, 0], R[..., 0, 0])


def blend_weights(blend: int) -> np.ndarray:
    """``u_k = (k+1)/(L+1)``, k = 0..L−1, the weight of the next clip over the ``L = blend`` seam frames."""
    return (np.arange(int(blend)) + 1.0) / (int(blend) + 1.0)


def _append(a: Clip, b: Clip, blend: int) -> Clip:
    """Clip ``b`` moved to continue ``a`` and blended over ``blend`` frames (module docstring)."""
    _check_pair(a, b, 2, "a joined part")
    nb = b.n_frames
    L = min(int(blend), nb)
    dpsi = heading(a.rotations[-1, 0]) - heading(b.rotations[0, 0])
    Rz = rot_axis(2, dpsi)
    rot_b = b.rotations.copy()
    rot_b[:, 0] = Rz @ rot_b[:, 0]
    # ground velocities of b turned by Δψ; v_b(-1) := v_b(0)
    vb = np.diff(b.root_translation[:, :2], axis=0) @ Rz[:2, :2].T
    vb = np.vstack([vb[:1], vb])                           # (nb, 2): the step into frame k
    va = a.root_translation[-1, :2] - a.root_translation[-2, :2]
    u = np.ones(nb)
    u[:L] = blend_weights(L)
    steps = (1.0 - u)[:, None] * va + u[:, None] * vb
    xy = a.root_translation[-1, :2] + np.cumsum(steps, axis=0)
    z = b.root_translation[:, 2].copy()
    z[:L] = (1.0 - u[:L]) * a.root_translation[-1, 2] + u[:L] * z[:L]
    if L:
        qa = matrix_to_quat(a.rotations[-1])               # (J, 4)
        qb = matrix_to_quat(rot_b[:L])                     # (L, J, 4)
        rot_b[:L] = quat_to_matrix(slerp(np.broadcast_to(qa, qb.shape), qb,
                                         np.broadcast_to(u[:L, None], qb.shape[:2])))
    return dataclasses.replace(a, rotations=np.concatenate([a.rotations, rot_b]),
                               root_translation=np.concatenate([a.root_translation, np.column_stack([xy, z])]),
                               source=f"{a.source}+{b.source}")


def join_clips(clips, blend: int, labels) -> tuple[Clip, tuple[tuple[str, int, int], ...]]:
    """Play ``clips`` one after the other, each moved to continue the previous one (module docstring).

    Returns the joined Clip (the first clip's skeleton and fps) and its segments
    ``((label_0, 0, n_0), (label_1, n_0, n_0 + n_1), ...)`` in frames of the joined clip.
    """
    clips = list(clips)
    labels = [str(s) for s in labels]
    if len(clips) < 2:
        raise InputError(f"join: needs at least 2 clips, got {len(clips)}")
    if len(labels) != len(clips):
        raise InputError(f"join: {len(clips)} clips but {len(labels)} labels; give one label per part")
    if int(blend) < 0:
        raise InputError(f"join: blend {blend} must be >= 0 frames")
    out = clips[0]
    segments = [(labels[0], 0, clips[0].n_frames)]
    for clip, label in zip(clips[1:], labels[1:]):
        n0 = out.n_frames
        out = _append(out, clip, blend)
        segments.append((label, n0, out.n_frames))
    return out, tuple(segments)


# --------------------------------------------------------------------------------------------------
# phase-matched joins (module docstring)
# --------------------------------------------------------------------------------------------------

#: a side whose mean ground speed is below this (mm/frame) travels along its heading in the blend
_STILL_MM_PER_FRAME = 0.5


def smooth_weights(L: int) -> np.ndarray:
    """``w_k = ½ − ½ cos(π (k+1)/(L+1))``, k = 0..L−1: a smooth 0 → 1 ramp over the ``L`` blend frames."""
    return 0.5 - 0.5 * np.cos(np.pi * (np.arange(int(L)) + 1.0) / (int(L) + 1.0))


def sample_clip(clip: Clip, t) -> tuple[np.ndarray, np.ndarray]:
    """Quaternions (K, J, 4) and root translation (K, 3) at fractional frame times ``t`` (K,): slerp/lerp
    between frames ``⌊t⌋`` and ``⌊t⌋ + 1`` (t clipped to 0..F−1)."""
    t = np.clip(np.asarray(t, dtype=np.float64), 0.0, clip.n_frames - 1)
    i = np.minimum(np.floor(t).astype(np.int64), clip.n_frames - 1)
    j = np.minimum(i + 1, clip.n_frames - 1)
    s = t - i
    q = matrix_to_quat(clip.rotations)
    qk = slerp(q[i], q[j], np.broadcast_to(s[:, None], (s.size, q.shape[1])))
    root = (1.0 - s)[:, None] * clip.root_translation[i] + s[:, None] * clip.root_translation[j]
    return qk, root


def circular_mean(angles) -> float:
    """``atan2(Σ sin ψ, Σ cos ψ)``."""
    a = np.asarray(angles, dtype=np.float64)
    return float(np.arctan2(np.sin(a).sum(), np.cos(a).sum()))


def _window_motion(clip: Clip, t0: float, t1: float):
    """(mean ground speed mm/frame, unit travel direction (2,), circular-mean heading) over times t0..t1."""
    tt = np.linspace(t0, t1, max(int(np.ceil(t1 - t0)) + 1, 2))
    q, root = sample_clip(clip, tt)
    psi = circular_mean(heading(quat_to_matrix(q[:, 0])))
    d = root[-1, :2] - root[0, :2]
    speed = float(np.linalg.norm(d) / max(t1 - t0, 1e-9))
    direction = d / np.linalg.norm(d) if speed >= _STILL_MM_PER_FRAME else np.array([np.cos(psi), np.sin(psi)])
    return speed, direction, psi


def _pose_distance(qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
    """Σ_j of the rotation angle between poses qa (J,4) and qb (K,J,4), non-root joints: ``2 acos |⟨qa, qb⟩|``."""
    d = np.abs(np.sum(qa[None, 1:] * qb[:, 1:], axis=-1)).clip(0.0, 1.0)
    return (2.0 * np.arccos(d)).sum(axis=1)


@dataclass(frozen=True)
class PhaseJoinInfo:
    """Where a phase-matched join blended: output frames ``start:stop``, the cut ``s`` in a and ``c`` in b,
    the blend's root speeds (mm/frame) and the phase error at the cut (cycles)."""
    start: int
    stop: int
    cut_a: int
    cut_b: float
    speeds: np.ndarray
    phase_error: float


def _check_pair(a: Clip, b: Clip, min_frames: int = 3, what: str = "a phase-joined part"):
    """Two clips that can be joined: the same joints, the same rate, ``min_frames`` frames each."""
    if b.skeleton.names != a.skeleton.names:
        raise InputError(f"{b.source}: cannot join to {a.source}: the skeletons have different joints; "
                         f"join takes of the same skeleton family (e.g. two CMU BVH or two AMC of one ASF)")
    if abs(a.fps - b.fps) > 1e-9:
        raise InputError(f"{b.source}: cannot join at {b.fps:g} fps to {a.source} at {a.fps:g} fps; resample first")
    if a.n_frames < min_frames or b.n_frames < min_frames:
        short = a.source if a.n_frames < min_frames else b.source
        raise InputError(f"{short}: {what} needs at least {min_frames} frames")


def phase_append(a: Clip, b: Clip, blend_seconds: float, feet=None, gait_a=None, min_start: int = 1):
    """``b`` joined to continue ``a`` with a phase-matched, time-warped blend (module docstring).

    Returns (joined Clip, :class:`PhaseJoinInfo`). ``feet`` names the foot joints for the gait
    analysis (default: the skeleton family's ankle and toe points); ``gait_a`` a precomputed
    :class:`~fasttrack.motion.gait.Gait` of ``a``; the blend starts at or after a's frame ``min_start``
    (the end of an earlier blend).
    """
    _check_pair(a, b)
    ga = gait_a if gait_a is not None else analyse(a, feet)
    gb = analyse(b, feet)
    ra = 0.0 if ga.static else 1.0 / ga.period
    rb = 0.0 if gb.static else 1.0 / gb.period
    L = max(int(round(float(blend_seconds) * a.fps)), 2)
    if ra > 0 and rb > 0:
        while np.sum((1 - smooth_weights(L)) * ra + smooth_weights(L) * rb) < 1.0:
            L += 1
    elif ra > 0 or rb > 0:
        L = max(L, int(np.ceil(1.0 / max(ra, rb))))
    w = smooth_weights(L)
    r = (1.0 - w) * ra + w * rb
    Phi = np.concatenate([[0.0], np.cumsum(r)[:-1]])          # Φ(k) = Σ_{i<k} r(i)
    na, nb = a.n_frames, b.n_frames
    # blend start s in a and a's times
    if ga.static:
        s = na - L
        ta = s + np.arange(L, dtype=np.float64)
    else:
        s = int(np.floor(ga.time_at(ga.phase(na - 1) - Phi[-1]) + 1e-9))
        ta = ga.time_at(ga.phase(s) + Phi)
    if s < max(int(min_start), 1):
        raise InputError(f"{a.source}: too short for a {L}-frame phase-matched blend ({na} frames, the blend "
                         f"would start at frame {s}, before {max(int(min_start), 1)}); give this part more "
                         f"frames or lower blend_seconds")
    qa_last = matrix_to_quat(a.rotations[s - 1])
    # cut c in b and b's times
    if gb.static:
        c = 0.0
        tb = c + np.arange(L, dtype=np.float64)
        phase_error = 0.0
    elif ga.static:
        first = int(min(np.ceil(gb.period), nb - 1))
        qb_all = matrix_to_quat(b.rotations[:first + 1])
        c = float(np.argmin(_pose_distance(qa_last, qb_all)))
        tb = gb.time_at(gb.phase(c) + Phi)
        phase_error = 0.0
    else:
        # among the blend starts of a's last cycle that fit, the one whose phase b reaches first
        p0 = gb.phase(0.0)
        cands = np.arange(max(s - int(np.ceil(ga.period)), int(min_start), 1), s + 1)
        lead = (ga.phase(cands) % 1.0 - p0) % 1.0          # phase b needs to advance to match
        s = int(cands[np.argmin(lead - 1e-9 * cands)])
        ta = ga.time_at(ga.phase(s) + Phi)
        phi_c = p0 + float(np.min(lead))
        c = float(gb.time_at(phi_c))
        tb = gb.time_at(phi_c + Phi)
        phase_error = float(abs(((gb.phase(c) - ga.phase(s)) + 0.5) % 1.0 - 0.5))
    if tb[-1] > nb - 1 + 1e-9:
        raise InputError(f"{b.source}: too short for a {L}-frame phase-matched blend from its frame {c:.1f} "
                         f"({nb} frames, the blend needs up to frame {tb[-1]:.1f}); give this part more "
                         f"frames or lower blend_seconds")
    # heading and ground motion over each blend window
    va, da, psia = _window_motion(a, float(s), float(ta[-1]))
    vb, db, psib = _window_motion(b, float(tb[0]), float(tb[-1]))
    dpsi = psia - psib
    Rz = rot_axis(2, dpsi)
    db = Rz[:2, :2] @ db
    # root speed: stride-consistent v = r S, else the plain lerp
    Sa = va / ra if ra > 0 else 0.0
    Sb = vb / rb if rb > 0 else 0.0
    speeds = r * ((1.0 - w) * Sa + w * Sb)
    if ra == 0 and rb == 0:
        speeds = (1.0 - w) * va + w * vb
    steps_v = np.diff(speeds)
    if not (np.all(steps_v >= -1e-9) or np.all(steps_v <= 1e-9)):
        speeds = (1.0 - w) * va + w * vb
    d = (1.0 - w)[:, None] * da + w[:, None] * db
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    xy_blend = a.root_translation[s - 1, :2] + np.cumsum(speeds[:, None] * d, axis=0)
    # poses over the blend
    qA, rootA = sample_clip(a, ta)
    qB, rootB = sample_clip(b, tb)
    qB[:, 0] = matrix_to_quat(Rz @ quat_to_matrix(qB[:, 0]))
    q_blend = slerp(qA, qB, np.broadcast_to(w[:, None], qA.shape[:2]))
    z_blend = (1.0 - w) * rootA[:, 2] + w * rootB[:, 2]
    # the rest of b at t_b(L−1) + m
    m = np.arange(1, int(np.floor(nb - 1 - tb[-1] + 1e-9)) + 1, dtype=np.float64)
    t_rest = np.concatenate([[tb[-1]], tb[-1] + m])
    q_rest, root_rest = sample_clip(b, t_rest)
    q_rest[:, 0] = matrix_to_quat(Rz @ quat_to_matrix(q_rest[:, 0]))
    steps = np.diff(root_rest[:, :2], axis=0) @ Rz[:2, :2].T
    xy_rest = xy_blend[-1] + np.cumsum(steps, axis=0)
    rot = np.concatenate([a.rotations[:s], quat_to_matrix(q_blend), quat_to_matrix(q_rest[1:])])
    root = np.concatenate([a.root_translation[:s], np.column_stack([xy_blend, z_blend]),
                           np.column_stack([xy_rest, root_rest[1:, 2]])])
    out = dataclasses.replace(a, rotations=rot, root_translation=root, source=f"{a.source}+{b.source}")
    info = PhaseJoinInfo(start=s, stop=s + L, cut_a=s, cut_b=c, speeds=speeds, phase_error=phase_error)
    return out, info


def phase_join_clips(clips, blend_seconds: float, labels, feet=None):
    """Play ``clips`` one after the other with phase-matched blends (module docstring).

    Returns (joined Clip, segments ``((label_0, 0, e_0), (label_1, e_0, e_1), ...)``, one
    :class:`PhaseJoinInfo` per join); segment bounds split each blend where ``w_k`` reaches ½.
    """
    clips = list(clips)
    labels = [str(x) for x in labels]
    if len(clips) < 2:
        raise InputError(f"join: needs at least 2 clips, got {len(clips)}")
    if len(labels) != len(clips):
        raise InputError(f"join: {len(clips)} clips but {len(labels)} labels; give one label per part")
    if not float(blend_seconds) > 0:
        raise InputError(f"join: blend_seconds {blend_seconds} must be > 0")
    out = clips[0]
    bounds = [0]
    infos = []
    for clip in clips[1:]:
        out, info = phase_append(out, clip, blend_seconds, feet, min_start=infos[-1].stop if infos else 1)
        half = int(np.searchsorted(smooth_weights(info.stop - info.start), 0.5))
        if info.start + half <= bounds[-1]:
            raise InputError(f"{clip.source}: the blend into this part reaches back before the previous one's "
                             f"middle; give the previous part more frames or lower blend_seconds")
        bounds.append(info.start + half)
        infos.append(info)
    bounds.append(out.n_frames)
    segments = tuple((lab, bounds[i], bounds[i + 1]) for i, lab in enumerate(labels))
    return out, segments, tuple(infos)


# --------------------------------------------------------------------------------------------------
# standing clips and joins as a config gives them
# --------------------------------------------------------------------------------------------------

#: the postural sway: a sum of this many sinusoids per ground axis, frequencies drawn in SWAY_HZ
SWAY_TERMS = 3
SWAY_HZ = (0.1, 0.5)


def double_support_frame(clip: Clip, feet=None) -> int:
    """The frame of ``clip`` with both feet in contact (gait module) and the smallest ground distance
    between the two feet: the most neutral standing pose a walk offers."""
    g = analyse(clip, feet)
    both = np.flatnonzero(g.contacts.all(axis=1))
    if both.size == 0:
        raise InputError(f"{clip.source}: no frame with both feet on the ground (a run has none); "
                         f"make the standing clip from a walk")
    fp = foot_points(clip, feet)
    sep = np.linalg.norm(fp[both, 0, :2] - fp[both, 1, :2], axis=1)
    return int(both[np.argmin(sep)])


def standing_clip(clip: Clip, seconds: float, sway_mm: float, rng: np.random.Generator, feet=None,
                  frame: int | None = None) -> Clip:
    """A synthetic standing clip: ``clip``'s double-support pose (or ``frame``) held for ``seconds``,
    the root moved on the ground by a seeded postural sway.

    ``Δxy(t) = sway_mm · g(t) / max|g|``, per axis ``g(t) = Σ_{i<3} sin(2π f_i t + φ_i)``,
    ``f_i ~ U(0.1, 0.5) Hz``, ``φ_i ~ U(0, 2π)`` from ``rng``; joint rotations are held, so the feet
    move with the sway (at most ``sway_mm``).
    """
    f = double_support_frame(clip, feet) if frame is None else int(frame)
    n = max(int(round(float(seconds) * clip.fps)), 3)
    t = np.arange(n) / clip.fps
    off = np.zeros((n, 3))
    for axis in range(2):
        freq = rng.uniform(*SWAY_HZ, size=SWAY_TERMS)
        ph = rng.uniform(0.0, 2.0 * np.pi, size=SWAY_TERMS)
        g = np.sin(2.0 * np.pi * freq[None, :] * t[:, None] + ph[None, :]).sum(axis=1)
        off[:, axis] = float(sway_mm) * g / max(np.abs(g).max(), 1e-12)
    rot = np.broadcast_to(clip.rotations[f], (n,) + clip.rotations.shape[1:]).copy()
    root = clip.root_translation[f][None, :] + off
    return dataclasses.replace(clip, rotations=rot, root_translation=root, source=f"{clip.source}@stand{f}")


def part_clip(clip: Clip, spec) -> Clip:
    """The clip of one config part (a :class:`~fasttrack.motion.settings.SequenceSpec`, already cut to
    its start:stop): itself, or with ``hold`` set a :func:`standing_clip` made from it
    (``sway`` mm, ``rng = default_rng(seed)``)."""
    if getattr(spec, "hold", None) is None:
        return clip
    return standing_clip(clip, spec.hold, spec.sway, np.random.default_rng(int(spec.seed)))


def join_spec_clips(clips, spec, blend: int):
    """Join the part clips of a :class:`~fasttrack.motion.settings.JoinSpec` as it asks:
    ``method: splice`` → :func:`join_clips` with ``blend`` frames (unchanged), ``method: phase`` →
    :func:`phase_join_clips` with ``blend_seconds``. Parts with ``hold`` become standing clips.
    Returns (Clip, segments)."""
    clips = [part_clip(c, p) for c, p in zip(clips, spec.parts)]
    labels = [p.label for p in spec.parts]
    method = getattr(spec, "method", "splice")
    if method == "splice":
        return join_clips(clips, blend, labels)
    if method == "phase":
        out, segments, _ = phase_join_clips(clips, spec.blend_seconds, labels)
        return out, segments
    raise InputError(f"join {spec.name!r}: method {method!r}; choose splice or phase")
