"""Reading a take into the model's conventions: skeleton map, axes, unit and rest pose, each checked.

Notation: the reader gives local rotations ``R_j`` and offsets ``o_j`` in the file's axes and unit;
``S`` (rows: the file's forward, left and up axes, :func:`~fasttrack.motion.skeleton.axes_matrix`)
and ``u`` (mm per file unit) map them to the world (Z up, mm): ``R ← S R Sᵀ``, ``o ← u S o``.

Retargeting assumes the *rest pose* (all local rotations the identity) is a standing pose whose
joint frames are aligned with the body (x forward, y left, z up). The reference pose that defines
it (``rest_pose``):

* ``skeleton`` — the zero-rotation pose the OFFSETs describe (CMU, most BVH);
* ``frame N`` — frame N of the file (counting from 0, before any T-pose is dropped), where the
  subject stands; each joint frame is re-expressed (``C_j = G_j(N)ᵀ W``, W the body frame at N:
  ``R_j ← C_pᵀ R_j C_j``, ``o_j ← C_pᵀ o_j``, end sites ``← C_jᵀ e_j``) so that frame N's pose has
  every joint frame equal to W; joint positions do not change;
* ``auto`` (default) — the skeleton's zero pose if it is a standing pose, else the first standing
  T-pose frame in the first half second, else the first standing frame there; otherwise an error
  asking for ``rest_pose: frame N``.

Axes and unit: given (``up``, ``forward``, ``units``) or inferred from the reference pose (up: the
axis closest to ankles → head; forward: left hip line × up; unit: the candidate giving a stature
closest to 1.7 m) and then checked: a standing subject (legs down, spine up, taller than wide) of
1.2–2.2 m. An inferred guess that fails is an error naming the option to set; a given one that fails
is a note. Files of a shipped family whose zero pose stands are read exactly as before (the reader
infers their axes); :func:`read_take` returns notes saying what was inferred.
"""
from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from .families import FAMILIES, resolve_points, skeleton_map
from .mapping import SkeletonMap, attach_map, load_map
from .skeleton import CMU_UNIT_MM, MM_PER_INCH, Clip, axes_matrix, dominant_axis, drop_leading_tpose, read_mocap

#: unit names accepted by ``units`` (mm per file unit)
UNITS = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "inch": MM_PER_INCH, "cmu": CMU_UNIT_MM}
#: the stature range a human subject's reference pose must fall in (mm)
STATURE_RANGE_MM = (1200.0, 2200.0)
#: a standing pose: thighs, shins and the spine within this many degrees of vertical
STANDING_DEG = 50.0
#: a T-pose: both upper arms within this many degrees of horizontal
TPOSE_DEG = 25.0
#: frames searched for a standing reference pose under ``rest_pose: auto`` (seconds)
REST_SEARCH_SECONDS = 0.5
#: what to do with the invalid frames of a take
INVALID_ACTIONS = ("keep", "clamp", "widen", "drop")


@dataclass(frozen=True)
class TakeOptions:
    """How to read one take (a config's mocap entry, or the ``retarget`` command line); None = inferred."""
    skeleton_map: str | None = None     # a map YAML path or a shipped map name
    up: str | None = None               # the file's up axis, e.g. "+y"
    forward: str | None = None          # the file's forward axis, e.g. "+z"
    units: str | None = None            # mm | cm | m | inch | cmu | mm per unit as a number
    rest_pose: str | None = None        # auto | skeleton | frame N
    invalid: str = "keep"               # keep | clamp | widen | drop (see fasttrack.motion.retarget)

    def __post_init__(self):
        if self.invalid not in INVALID_ACTIONS:
            raise InputError(f"invalid: {self.invalid!r}: expected one of {', '.join(INVALID_ACTIONS)}")
        if self.units is not None:
            units_mm(self.units)
        if self.rest_pose is not None:
            parse_rest_pose(self.rest_pose)

    @property
    def is_default(self) -> bool:
        return self == TakeOptions()


def units_mm(units) -> float:
    """``"cm"`` → 10.0; a number (or its string) → itself; else a one-line error."""
    if isinstance(units, (int, float)) and not isinstance(units, bool):
        v = float(units)
    else:
        s = str(units).strip().lower()
        if s in UNITS:
            return UNITS[s]
        try:
            v = float(s)
        except ValueError:
            raise InputError(f"units: {units!r}: expected one of {', '.join(UNITS)} or mm per unit "
                             "as a number") from None
    if not (v > 0 and np.isfinite(v)):
        raise InputError(f"units: {units!r}: mm per unit must be positive")
    return v


def parse_rest_pose(s) -> tuple[str, int]:
    """``"auto"`` → ("auto", -1); ``"frame 12"`` → ("frame", 12); ``"skeleton"`` → ("skeleton", -1)."""
    t = str(s).strip().lower().split()
    if len(t) == 1 and t[0] in ("auto", "skeleton"):
        return t[0], -1
    if len(t) == 2 and t[0] == "frame" and t[1].isdigit():
        return "frame", int(t[1])
    raise InputError(f"rest_pose: {s!r}: expected auto, skeleton or 'frame N' (a frame where the subject stands)")


# --------------------------------------------------------------------------------------------------
# poses and checks
# --------------------------------------------------------------------------------------------------

_CHECK_POINTS = ("pelvis", "thorax", "head", "l_shoulder", "l_elbow", "r_shoulder", "r_elbow", "l_hip", "r_hip",
                 "l_knee", "r_knee", "l_ankle", "r_ankle")


def _pose_points(sk, G, p, keys=_CHECK_POINTS) -> dict:
    """Point positions (3,) of one pose (G (J,3,3), p (J,3)) through the skeleton's map."""
    P = resolve_points(sk, keys, "")
    return {k: (p[j] + G[j] @ sk.end_sites[j]) if end else p[j] for k, (j, end) in P.items()}


def _unit(v):
    return v / max(float(np.linalg.norm(v)), 1e-12)


def standing(pts: dict, up: np.ndarray) -> str:
    """``""`` when the points form a standing pose along ``up`` (unit), else why not."""
    cos_max = np.cos(np.radians(STANDING_DEG))
    if (pts["head"] - 0.5 * (pts["l_ankle"] + pts["r_ankle"])) @ up <= 0:
        return "the head is not above the ankles"
    for s in "lr":
        for a, b, what in (("hip", "knee", "thigh"), ("knee", "ankle", "shin")):
            if _unit(pts[f"{s}_{b}"] - pts[f"{s}_{a}"]) @ up > -cos_max:
                return f"the {'left' if s == 'l' else 'right'} {what} does not point down"
    if _unit(pts["thorax"] - pts["pelvis"]) @ up < cos_max:
        return "the spine does not point up"
    body = np.stack([pts[k] for k in ("head", "thorax", "pelvis", "l_hip", "r_hip", "l_knee", "r_knee",
                                      "l_ankle", "r_ankle")])
    ext = np.ptp(body, axis=0)
    tall = float(np.abs(up) @ ext)
    if tall <= np.max(ext[np.abs(up) < 0.5]):
        return "the subject is wider than tall"
    return ""


def tpose_like(pts: dict, up: np.ndarray) -> bool:
    """Both upper arms within :data:`TPOSE_DEG` of horizontal."""
    s = np.sin(np.radians(TPOSE_DEG))
    return all(abs(_unit(pts[f"{k}_elbow"] - pts[f"{k}_shoulder"]) @ up) < s for k in "lr")


def infer_axes(pts: dict) -> tuple[str, str]:
    """(forward, up) signed file axes: up closest to ankles → head, forward closest to left × up."""
    up = dominant_axis(pts["head"] - 0.5 * (pts["l_ankle"] + pts["r_ankle"]))
    uv = axes_matrix("+x" if up[1] != "x" else "+y", up)[2]
    left = pts["l_hip"] - pts["r_hip"]
    left = left - (left @ uv) * uv
    return dominant_axis(np.cross(left, uv)), up


def _stature(sk, G, p, up: np.ndarray) -> float:
    pts = np.concatenate([p, p + np.einsum("jab,jb->ja", G, sk.end_sites)])
    h = pts @ up
    return float(h.max() - h.min())


def _body_frame(pts: dict) -> np.ndarray:
    """W (3,3): columns forward, left, up of a Z-up world pose (left from the hip line)."""
    z = np.array([0.0, 0.0, 1.0])
    left = pts["l_hip"] - pts["r_hip"]
    left[2] = 0.0
    y = _unit(left)
    return np.stack([np.cross(y, z), y, z], axis=1)


# --------------------------------------------------------------------------------------------------
# transforms of a clip
# --------------------------------------------------------------------------------------------------

def conform(clip: Clip, S: np.ndarray, u: float) -> Clip:
    """The clip in world axes and mm: ``R ← S R Sᵀ``, offsets, end sites and translations ``← u S ·``."""
    sk = clip.skeleton
    jo = clip.joint_offsets
    sk2 = dataclasses.replace(sk, offsets=(sk.offsets @ S.T) * u, end_sites=(sk.end_sites @ S.T) * u)
    return dataclasses.replace(clip, skeleton=sk2, rotations=S @ clip.rotations @ S.T,
                               root_translation=(clip.root_translation @ S.T) * u,
                               joint_offsets=None if jo is None else (jo @ S.T) * u)


def rerest(clip: Clip, C: np.ndarray) -> Clip:
    """The same motion with joint frames ``G_j C_j`` (C (J,3,3)): ``R_j ← C_pᵀ R_j C_j``, ``o_j ← C_pᵀ o_j``,
    end sites ``← C_jᵀ e_j`` (the root's offset stays); joint positions are unchanged."""
    sk = clip.skeleton
    par = sk.parents
    Cp = np.stack([C[p] if p >= 0 else np.eye(3) for p in par])
    CpT = np.swapaxes(Cp, -1, -2)
    R = CpT[None] @ clip.rotations @ C[None]
    off = np.einsum("jba,jb->ja", Cp, sk.offsets)
    off[0] = sk.offsets[0]
    ends = np.einsum("jba,jb->ja", C, sk.end_sites)
    jo = clip.joint_offsets
    if jo is not None:
        jo = np.einsum("jba,fjb->fja", Cp, jo)
        jo[:, 0] = clip.joint_offsets[:, 0]
    sk2 = dataclasses.replace(sk, offsets=off, end_sites=ends)
    return dataclasses.replace(clip, skeleton=sk2, rotations=R, joint_offsets=jo)


# --------------------------------------------------------------------------------------------------
# reading
# --------------------------------------------------------------------------------------------------

def _reader_kw(up, forward, units) -> dict:
    kw = {}
    if up is not None:
        kw["up"] = up
    if forward is not None:
        kw["forward"] = forward
    if units is not None:
        kw["units_mm"] = units_mm(units)
    return kw


def _fmt_units(u: float) -> str:
    for n, v in UNITS.items():
        if abs(u - v) < 1e-9 * v:
            return f"{n} ({u:g} mm per unit)"
    return f"{u:g} mm per unit"


def read_take(path, skeleton=None, options: TakeOptions | None = None) -> tuple[Clip, tuple[str, ...]]:
    """Read ``path`` into a world (Z-up, mm) clip with its map attached and its leading T-pose dropped.

    Returns (clip, notes): the notes say what was inferred (axes, unit, rest pose, stature) and
    what failed a check where the value was given (see the module docstring).
    """
    opts = options or TakeOptions()
    src = Path(path).name
    smap = load_map(opts.skeleton_map) if opts.skeleton_map else None
    up = opts.up or (smap.up if smap else None)
    forward = opts.forward or (smap.forward if smap else None)
    units = opts.units or (smap.units if smap else None)
    rest, rest_n = parse_rest_pose(opts.rest_pose or (smap.rest_pose if smap else None) or "auto")

    if smap is None and rest != "frame":
        clip = read_mocap(path, skeleton=skeleton, drop_tpose=False, **_reader_kw(up, forward, units))
        fam = skeleton_map(clip.skeleton, str(path))       # the one-line error for an unknown skeleton
        sk = clip.skeleton
        G0 = np.broadcast_to(np.eye(3), (sk.n_joints, 3, 3))
        pts = _pose_points(sk, G0, sk.rest_positions())
        zup = np.array([0.0, 0.0, 1.0])
        why = standing(pts, zup)
        if not why or rest == "skeleton":
            notes = [f"{src}: family {sk.family}: {clip.info or 'axes and unit from the ASF'}; rest pose: the "
                     f"skeleton's" + (f" (not standing: {why})" if why else "")]
            h = _stature(sk, G0, sk.rest_positions(), zup)
            lo, hi = STATURE_RANGE_MM
            if not lo <= h <= hi:
                msg = (f"{src}: the rest pose is {h / 1000:.2f} m tall (a person is 1.2-2.2 m): "
                       f"set units (mm, cm, m, inch, cmu or mm per unit)")
                if units is None:
                    raise InputError(msg)
                notes.append(msg)
            notes[0] += f"; stature {h / 1000:.2f} m"
            return drop_leading_tpose(clip), tuple(notes)
        smap = FAMILIES[fam.name]          # a family file whose zero pose does not stand: the general path

    # --- the general path: raw file axes and unit, the map attached, then a checked reference pose
    raw = read_mocap(path, skeleton=skeleton, drop_tpose=False, units_mm=1.0, up="+z", forward="+x")
    if smap is None:
        smap = skeleton_map(raw.skeleton, str(path))
    raw = attach_map(raw, smap, str(path))
    sk = raw.skeleton
    F = raw.n_frames
    G, p = raw.global_transforms()
    cands = []
    if rest == "frame":
        if not 0 <= rest_n < F:
            raise InputError(f"{src}: rest_pose: frame {rest_n}: the file has frames 0..{F - 1}")
        cands = [("frame", rest_n)]
    elif rest == "skeleton":
        cands = [("skeleton", -1)]
    else:
        n = min(F, max(1, int(np.ceil(REST_SEARCH_SECONDS * raw.fps))))
        cands = [("skeleton", -1)] + [("frame", i) for i in range(n)]

    def pose(c):
        if c[0] == "skeleton":
            return np.broadcast_to(np.eye(3), (sk.n_joints, 3, 3)), sk.rest_positions()
        return G[c[1]], p[c[1]]

    given_axes = up is not None and forward is not None
    chosen, first_standing, last_why = None, None, ""
    for c in cands:
        Gc, pc = pose(c)
        pts = _pose_points(sk, Gc, pc)
        f_ax, u_ax = (forward, up) if given_axes else infer_axes(pts)
        if up is not None and not given_axes:
            u_ax = up
            f_ax = forward or infer_axes(pts)[0]
        elif forward is not None and not given_axes:
            f_ax = forward
        try:
            S = axes_matrix(f_ax, u_ax)
        except InputError:
            last_why = f"forward {f_ax} and up {u_ax} are the same axis"
            continue
        why = standing(pts, S[2])
        if why:
            last_why = f"{'the zero-rotation pose' if c[0] == 'skeleton' else f'frame {c[1]}'}: {why}"
            if len(cands) == 1:
                chosen = (c, f_ax, u_ax, S, why)
            continue
        if c[0] == "skeleton" or tpose_like(pts, S[2]):
            chosen = (c, f_ax, u_ax, S, "")
            break
        if first_standing is None:
            first_standing = (c, f_ax, u_ax, S, "")
    if chosen is None:
        chosen = first_standing
    if chosen is None:
        raise InputError(f"{src}: no standing reference pose ({last_why}): give rest_pose: frame N (a frame where "
                         f"the subject stands, ideally with arms out), or up: and forward:")
    c, f_ax, u_ax, S, why = chosen
    notes = []
    if why:
        msg = f"{src}: rest pose {c[0]}{'' if c[1] < 0 else ' ' + str(c[1])}: {why}"
        if up is None or forward is None:
            raise InputError(msg + ": give up: and forward:, or rest_pose: frame N where the subject stands")
        notes.append(msg)
    Gc, pc = pose(c)
    h_units = _stature(sk, Gc, pc, S[2])
    u = units_mm(units) if units is not None else _infer_units(h_units)
    lo, hi = STATURE_RANGE_MM
    if not lo <= h_units * u <= hi:
        msg = (f"{src}: {_fmt_units(u)} makes the subject {h_units * u / 1000:.2f} m tall (a person is 1.2-2.2 m): "
               f"set units (mm, cm, m, inch, cmu or mm per unit)")
        if units is None:
            raise InputError(msg)
        notes.append(msg)
    how = "given" if given_axes else "inferred"
    ref = "the skeleton's zero-rotation pose" if c[0] == "skeleton" else f"frame {c[1]}"
    notes.insert(0, f"{src}: map {smap.name}: {u_ax} up, {f_ax} forward ({how}), {_fmt_units(u)} "
                    f"({'given' if units is not None else 'inferred'}), rest pose {ref}; stature {h_units * u / 1000:.2f} m")
    clip = conform(raw, S, u)
    if c[0] == "frame":
        Gw, pw = clip.global_transforms()
        W = _body_frame(_pose_points(clip.skeleton, Gw[c[1]], pw[c[1]]))
        C = np.swapaxes(Gw[c[1]], -1, -2) @ W
        clip = rerest(clip, C)
    return drop_leading_tpose(clip), tuple(notes)


def _infer_units(stature_units: float) -> float:
    if not stature_units > 0:
        return 1.0
    return float(min(UNITS.values(), key=lambda v: abs(np.log(stature_units * v / 1700.0))))


def spec_options(spec, place: str = "") -> TakeOptions | None:
    """The :class:`TakeOptions` of a config's mocap entry (``SequenceSpec``); None when all are defaults."""
    kw = {k: getattr(spec, k, None) for k in ("skeleton_map", "up", "forward", "units", "rest_pose")}
    kw = {k: (None if v is None else str(v)) for k, v in kw.items()}
    kw["invalid"] = getattr(spec, "invalid", "keep") or "keep"
    try:
        opts = TakeOptions(**kw)
    except InputError as e:
        raise InputError(f"{spec.file}: {place}.{e}") from None
    return None if opts.is_default else opts


def options_stamp(options: TakeOptions) -> str:
    """The options and the map file's content, for cache keys."""
    h = repr(options)
    if options.skeleton_map:
        p = Path(options.skeleton_map)
        if p.is_file():
            h += hashlib.sha1(p.read_bytes()).hexdigest()
    return h
