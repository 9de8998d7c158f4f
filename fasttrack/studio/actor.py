"""The studio's actor: solids built from the *source* mocap skeleton's own bones.

The tracker's 15 cones are never used here (DESIGN §8): each bone of the source
skeleton — spine pieces, clavicles, neck, upper and lower limbs, hands, fingers,
feet, toes — becomes a tapered capsule, and an ellipsoidal pelvis, abdomen,
chest, head and hair cap are added. Widths come from :data:`WIDTH_TABLE`
(fractions of the subject's stature H, measured on the rest skeleton), keyed by
bone *kind*; a bone's kind comes from :data:`BONE_KINDS` for the skeleton family
(CMU BVH and ASF names) or, for other names, from keywords (:func:`bone_kind`).

The solids (the renderer's input: tapered capsules and ellipsoids) are :mod:`fasttrack.studio.solids`.

World frame: Z up, millimetres. Bone convention: a segment runs from a joint to
each child joint (or to its end site); it is named after the joint at its
proximal end (BVH's rule, and an ASF reader that puts each bone's joint at the
bone's start). Skeletons whose leaves carry no end sites are taken to name each
segment after its distal joint instead.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
# translated is re-exported for fasttrack.bench.render
from .solids import Solids, _check_frames, capsules, concat, ellipsoids, translated  # noqa: F401


#: (r_proximal, r_distal) of each bone kind, fractions of stature H; None: no capsule (an ellipsoid stands in)
WIDTH_TABLE = {
    "pelvis": (0.058, 0.058),
    "hip": (0.045, 0.045),
    "thigh": (0.047, 0.032),
    "shin": (0.032, 0.022),
    "foot": (0.023, 0.019),
    "toes": (0.018, 0.013),
    "lower_spine": (0.050, 0.050),
    "mid_spine": (0.050, 0.052),
    "upper_spine": (0.052, 0.040),
    "neck": (0.030, 0.028),
    "head": None,
    "clavicle": (0.026, 0.031),
    "upper_arm": (0.028, 0.023),
    "forearm": (0.022, 0.017),
    "hand": (0.018, 0.017),
    "fingers": (0.014, 0.010),
    "thumb": (0.010, 0.008),
}

#: the clothing part (a field of ClothingSettings) that colours each kind; "arm_lower" follows the sleeves
PART_OF_KIND = {
    "pelvis": "trousers", "hip": "trousers", "thigh": "trousers", "shin": "trousers",
    "foot": "shoes", "toes": "shoes",
    "lower_spine": "shirt", "mid_spine": "shirt", "upper_spine": "shirt", "clavicle": "shirt",
    "upper_arm": "shirt", "forearm": "arm_lower",
    "neck": "skin", "head": "skin", "hand": "skin", "fingers": "skin", "thumb": "skin",
}

_CMU_BVH = {
    "Hips": "pelvis", "LHipJoint": "hip", "RHipJoint": "hip",
    "LeftUpLeg": "thigh", "RightUpLeg": "thigh", "LeftLeg": "shin", "RightLeg": "shin",
    "LeftFoot": "foot", "RightFoot": "foot", "LeftToeBase": "toes", "RightToeBase": "toes",
    "LowerBack": "lower_spine", "Spine": "mid_spine", "Spine1": "upper_spine",
    "Neck": "neck", "Neck1": "neck", "Head": "head",
    "LeftShoulder": "clavicle", "RightShoulder": "clavicle", "LeftArm": "upper_arm", "RightArm": "upper_arm",
    "LeftForeArm": "forearm", "RightForeArm": "forearm", "LeftHand": "hand", "RightHand": "hand",
    "LeftFingerBase": "hand", "RightFingerBase": "hand", "LeftHandIndex1": "fingers",
    "RightHandIndex1": "fingers", "LThumb": "thumb", "RThumb": "thumb",
}
_CMU_ASF = {
    "root": "pelvis", "lhipjoint": "hip", "rhipjoint": "hip", "lfemur": "thigh", "rfemur": "thigh",
    "ltibia": "shin", "rtibia": "shin", "lfoot": "foot", "rfoot": "foot", "ltoes": "toes", "rtoes": "toes",
    "lowerback": "lower_spine", "upperback": "mid_spine", "thorax": "upper_spine",
    "lowerneck": "neck", "upperneck": "neck", "head": "head",
    "lclavicle": "clavicle", "rclavicle": "clavicle", "lhumerus": "upper_arm", "rhumerus": "upper_arm",
    "lradius": "forearm", "rradius": "forearm", "lwrist": "hand", "rwrist": "hand", "lhand": "hand",
    "rhand": "hand", "lfingers": "fingers", "rfingers": "fingers", "lthumb": "thumb", "rthumb": "thumb",
}
#: bone name -> kind, per skeleton family (other families and unknown names: :func:`bone_kind` keywords)
BONE_KINDS = {"cmu": {**_CMU_BVH, **_CMU_ASF}}

# first keyword found (in this order) in the lower-cased name decides the kind
_KEYWORDS = (
    ("toe", "toes"), ("upleg", "thigh"), ("thigh", "thigh"), ("femur", "thigh"), ("calf", "shin"),
    ("shin", "shin"), ("tibia", "shin"), ("knee", "shin"), ("foot", "foot"), ("ankle", "foot"),
    ("forearm", "forearm"), ("lowerarm", "forearm"), ("radius", "forearm"), ("elbow", "forearm"),
    ("upperarm", "upper_arm"), ("humerus", "upper_arm"), ("thumb", "thumb"), ("finger", "fingers"),
    ("index", "fingers"), ("hand", "hand"), ("wrist", "hand"), ("clavicle", "clavicle"), ("collar", "clavicle"),
    ("shoulder", "clavicle"), ("arm", "upper_arm"), ("leg", "shin"), ("neck", "neck"), ("head", "head"),
    ("hipjoint", "hip"), ("chest", "upper_spine"), ("thorax", "upper_spine"), ("spine", "mid_spine"),
    ("back", "lower_spine"), ("hips", "pelvis"), ("pelvis", "pelvis"), ("root", "pelvis"), ("hip", "hip"),
)

_TRUNK = ("pelvis", "lower_spine", "mid_spine", "upper_spine")
_TRUNK_TO = {"thigh": "hip", "clavicle": "upper_spine", "upper_arm": "upper_spine"}

#: ellipsoid semi-axes (forward, lateral, up) as fractions of H, except where a landmark distance is used
HEAD_SEMI = (0.058, 0.046, 0.068)
HAIR_SEMI = (0.058, 0.049, 0.062)
HAIR_SHIFT = (-0.012, 0.0, 0.013)        # hair-cap centre offset from the head centre (fwd, lat, up), × H
PELVIS_FWD, PELVIS_UP, PELVIS_LAT_PAD = 0.062, 0.068, 0.045
ABDOMEN_FWD, ABDOMEN_LAT = 0.055, 0.92   # lateral: fraction of the mean of pelvis and chest lateral semi-axes
CHEST_FWD, CHEST_LAT = 0.060, 0.42       # lateral: fraction of the shoulder-joint distance
CHEST_AT, CHEST_UP = 0.52, 0.56          # centre and vertical semi-axis along root → neck base, fraction of it
ABDOMEN_AT, ABDOMEN_UP = 0.18, 0.42
HEEL_EXTENSION = 0.18                    # the foot capsule starts this fraction of its length behind the ankle
MIN_BONE_MM = 1.0                        # shorter segments (coincident joints) get no capsule


# ----------------------------------------------------------------------------------------------
# the actor from a mocap skeleton
# ----------------------------------------------------------------------------------------------

def bone_kind(name: str, family: str = "cmu") -> str | None:
    """The kind of the bone named ``name`` (a key of :data:`WIDTH_TABLE`), or None if unknown."""
    table = BONE_KINDS.get(family, {})
    if name in table:
        return table[name]
    low = name.split(":")[-1].lower().replace("_", "").replace(" ", "")
    for key, kind in _KEYWORDS:
        if key in low:
            return kind
    return None


def _side(name: str) -> str:
    low = name.split(":")[-1].lower()
    if "left" in low:
        return "l"
    if "right" in low:
        return "r"
    return low[:1] if low[:1] in ("l", "r") else ""


def _unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


def _frame_axes(lateral, up):
    """Orthonormal (F, 3, 3) axes [forward, lateral, up] as columns: up ⟂ lateral, forward = lateral × up."""
    lat = _unit(lateral)
    up = _unit(up - np.sum(up * lat, -1, keepdims=True) * lat)
    fwd = np.cross(lat, up)
    return np.stack([fwd, lat, up], axis=-1)


@dataclass(frozen=True)
class Segment:
    parent: int        # joint index at the proximal end
    child: int         # joint index at the distal end, or -1 for the end site of ``parent``
    kind: str
    name: str


def skeleton_segments(skeleton) -> list[Segment]:
    """The non-degenerate bones of ``skeleton`` with their kinds (see the module docstring)."""
    names = tuple(skeleton.names)
    parents = np.asarray(skeleton.parents)
    offsets = np.asarray(skeleton.offsets, dtype=np.float64)
    ends = np.asarray(getattr(skeleton, "end_sites", np.zeros_like(offsets)), dtype=np.float64)
    family = getattr(skeleton, "family", "cmu")
    J = len(names)
    children = [[] for _ in range(J)]
    for j in range(1, J):
        children[int(parents[j])].append(j)
    leaves = [j for j in range(J) if not children[j]]
    by_start = sum(np.linalg.norm(ends[j]) > MIN_BONE_MM for j in leaves) * 2 >= len(leaves)
    segs, seen = [], set()
    for j in range(J):
        p = int(parents[j])
        if p < 0 or np.linalg.norm(offsets[j]) < MIN_BONE_MM:
            continue
        key = (p, tuple(np.round(offsets[j], 6)))
        if key in seen:
            continue
        seen.add(key)
        named = names[p] if by_start else names[j]
        kind = bone_kind(named, family) or ""
        if by_start and kind in _TRUNK:          # a trunk joint's bone to a limb root (game skeletons)
            kind = _TRUNK_TO.get(bone_kind(names[j], family), kind)
        segs.append(Segment(p, j, kind, named))
    for j in range(J):
        if np.linalg.norm(ends[j]) < MIN_BONE_MM:
            continue
        if any(np.allclose(offsets[c], ends[j], atol=1e-6) for c in children[j]):
            continue                        # ASF: the end site is the bone the child already spans
        segs.append(Segment(j, -1, bone_kind(names[j], family) or "", names[j]))
    return segs


def _colour(clothing, kind):
    part = PART_OF_KIND.get(kind, "shirt")
    if part == "arm_lower":
        part = "skin" if clothing.sleeves == "short" else "shirt"
    return part, tuple(getattr(clothing, part))


def rest_positions(skeleton) -> tuple[np.ndarray, np.ndarray]:
    """Rest joint positions (J, 3) (all rotations identity) and end-site positions (J, 3), mm."""
    parents = np.asarray(skeleton.parents)
    off = np.asarray(skeleton.offsets, dtype=np.float64)
    P = np.zeros_like(off)
    for j in range(len(parents)):
        P[j] = off[j] + (P[parents[j]] if parents[j] >= 0 else 0.0)
    ends = P + np.asarray(getattr(skeleton, "end_sites", np.zeros_like(off)), dtype=np.float64)
    return P, ends


def stature(skeleton, R=None, t=None) -> float:
    """The subject's height H (mm) that scales the width table.

    With a motion (global rotations R (F, J, 3, 3), positions t (F, J, 3)): the 90th percentile over
    frames of the vertical extent of joints and end sites. Without: the rest skeleton's extent.
    """
    if t is None:
        P, E = rest_positions(skeleton)
        z = np.concatenate([P[:, 2], E[:, 2]])
        H = float(z.max() - z.min())
    else:
        E = t + np.einsum("fjab,jb->fja", R, np.asarray(skeleton.end_sites, dtype=np.float64))
        z = np.concatenate([t[..., 2], E[..., 2]], axis=1)
        H = float(np.percentile(z.max(1) - z.min(1), 90))
    if not H > 0:
        raise InputError("actor: the source skeleton has zero height; check its offsets")
    return H


def build_actor(skeleton, R, t, clothing, with_ellipsoids: bool = True) -> Solids:
    """Solids of the actor for global joint rotations ``R`` (F, J, 3, 3) and positions ``t`` (F, J, 3) mm.

    ``clothing`` is a :class:`~fasttrack.studio.settings.ClothingSettings`.
    """
    R = np.asarray(R, dtype=np.float64)
    t = _check_frames(t, "joint positions", 3)
    F, J = t.shape[:2]
    if R.shape != (F, J, 3, 3):
        raise ValueError(f"rotations must have shape {(F, J, 3, 3)}, got {R.shape}")
    H = stature(skeleton, R, t)
    ends_local = np.asarray(getattr(skeleton, "end_sites", np.zeros((J, 3))), dtype=np.float64)
    segs = skeleton_segments(skeleton)
    if not segs:
        raise InputError("actor: the source skeleton has no bones longer than 1 mm")

    def point(j, child):
        return t[:, j] + np.einsum("fab,b->fa", R[:, j], ends_local[j]) if child < 0 else t[:, child]

    cap_ends, cap_r, cap_col, cap_names, cap_parts = [], [], [], [], []
    marks = {}
    for sg in segs:
        a, b = t[:, sg.parent], point(sg.parent, sg.child)
        marks.setdefault((sg.kind, _side(sg.name)), (a, b, sg.parent))
        widths = WIDTH_TABLE.get(sg.kind, (0.03, 0.025)) if sg.kind else (0.03, 0.025)
        if widths is None:
            continue
        if sg.kind == "foot":
            a = a - HEEL_EXTENSION * (b - a)
        part, col = _colour(clothing, sg.kind)
        cap_ends.append(np.stack([a, b], axis=1))
        cap_r.append((widths[0] * H, widths[1] * H))
        cap_col.append(col)
        cap_names.append(f"{sg.name}:{sg.kind or 'bone'}")
        cap_parts.append(part)
    solids = capsules(np.stack(cap_ends, axis=1), np.array(cap_r), np.array(cap_col), cap_names, cap_parts)
    if not with_ellipsoids:
        return solids
    ell = _torso_and_head(skeleton, R, t, marks, H, clothing)
    return concat(solids, ell) if ell is not None else solids


def _torso_and_head(skeleton, R, t, marks, H, clothing):
    """Pelvis, abdomen, chest, head and hair ellipsoids from landmarks; None if the landmarks are missing."""
    need = [("thigh", "l"), ("thigh", "r"), ("upper_arm", "l"), ("upper_arm", "r")]
    if any(k not in marks for k in need):
        return None
    hip_l, hip_r = marks[("thigh", "l")][0], marks[("thigh", "r")][0]
    sh_l, sh_r = marks[("upper_arm", "l")][0], marks[("upper_arm", "r")][0]
    root = t[:, 0]
    neck = next((v for k, v in marks.items() if k[0] == "neck"), None)
    neck_base = neck[0] if neck is not None else 0.5 * (sh_l + sh_r)
    spine = neck_base - root
    Lt = np.linalg.norm(spine, axis=-1).mean()
    cen, axs, semi, col, names, parts = [], [], [], [], [], []

    def add(name, part, c, A, s):
        cen.append(c)
        axs.append(A)
        semi.append(s)
        col.append(tuple(getattr(clothing, part)))
        names.append(name)
        parts.append(part)

    hip_mid = 0.5 * (hip_l + hip_r)
    A_pel = _frame_axes(hip_l - hip_r, spine)
    lat_pel = 0.5 * np.linalg.norm(hip_l - hip_r, axis=-1).mean() + PELVIS_LAT_PAD * H
    add("pelvis", "trousers", 0.5 * (root + hip_mid), A_pel, (PELVIS_FWD * H, lat_pel, PELVIS_UP * H))
    A_ch = _frame_axes(sh_l - sh_r, spine)
    lat_ch = CHEST_LAT * np.linalg.norm(sh_l - sh_r, axis=-1).mean()
    add("chest", "shirt", root + CHEST_AT * spine, A_ch, (CHEST_FWD * H, lat_ch, CHEST_UP * Lt))
    A_ab = _frame_axes(A_pel[..., 1] + A_ch[..., 1], spine)
    add("abdomen", "shirt", root + ABDOMEN_AT * spine, A_ab,
        (ABDOMEN_FWD * H, ABDOMEN_LAT * 0.5 * (lat_pel + lat_ch), ABDOMEN_UP * Lt))
    head = next((v for k, v in marks.items() if k[0] == "head"), None)
    if head is not None:
        base, top, hj = head
        P_rest, _ = rest_positions(skeleton)
        # forward at rest = lateral (left hip - right hip) x up; it turns with the head joint
        lat_rest = P_rest[marks[("thigh", "l")][2]] - P_rest[marks[("thigh", "r")][2]]
        lat_rest = lat_rest / max(np.linalg.norm(lat_rest), 1e-12)
        fwd = np.einsum("fab,b->fa", R[:, hj], np.cross(lat_rest, (0.0, 0.0, 1.0)))
        up = _unit(top - base)
        A_h = _frame_axes(np.cross(up, fwd), up)
        c_head = top - up * HEAD_SEMI[2] * H
        add("head", "skin", c_head, A_h, tuple(s * H for s in HEAD_SEMI))
        shift = np.einsum("fab,b->fa", A_h, np.asarray(HAIR_SHIFT) * H)
        add("hair", "hair", c_head + shift, A_h, tuple(s * H for s in HAIR_SEMI))
    return ellipsoids(np.stack(cen, 1), np.stack(axs, 1), np.array(semi), np.array(col), names, parts)


def actor_from_clip(clip, clothing) -> Solids:
    """The actor of a :class:`fasttrack.motion.skeleton.Clip` (all its frames)."""
    R, t = clip.global_transforms()
    return build_actor(clip.skeleton, R, t, clothing)


# ----------------------------------------------------------------------------------------------
# a synthetic walker (tests and benchmarks without mocap)
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SimpleSkeleton:
    """The fields of :class:`fasttrack.motion.skeleton.Skeleton` the actor reads."""
    names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    end_sites: np.ndarray
    family: str = "cmu"


# name, parent, offset (mm, Z up, x forward, y left), end site
_DEMO = (
    ("Hips", -1, (0, 0, 0), None),
    ("LHipJoint", 0, (0, 0, 0), None), ("LeftUpLeg", 1, (0, 95, -90), None), ("LeftLeg", 2, (0, 0, -410), None),
    ("LeftFoot", 3, (0, 0, -405), None), ("LeftToeBase", 4, (125, 0, -45), (55, 0, 0)),
    ("RHipJoint", 0, (0, 0, 0), None), ("RightUpLeg", 6, (0, -95, -90), None), ("RightLeg", 7, (0, 0, -410), None),
    ("RightFoot", 8, (0, 0, -405), None), ("RightToeBase", 9, (125, 0, -45), (55, 0, 0)),
    ("LowerBack", 0, (0, 0, 0), None), ("Spine", 11, (0, 0, 190), None), ("Spine1", 12, (0, 0, 200), None),
    ("Neck", 13, (0, 0, 0), None), ("Neck1", 14, (5, 0, 80), None), ("Head", 15, (5, 0, 75), (10, 0, 170)),
    ("LeftShoulder", 13, (0, 0, 0), None), ("LeftArm", 17, (0, 175, 20), None),
    ("LeftForeArm", 18, (0, 0, -290), None), ("LeftHand", 19, (0, 0, -250), None),
    ("LeftFingerBase", 20, (0, 0, 0), None), ("LeftHandIndex1", 21, (0, 0, -80), (0, 0, -60)),
    ("LThumb", 20, (0, 0, 0), (30, 0, -45)),
    ("RightShoulder", 13, (0, 0, 0), None), ("RightArm", 24, (0, -175, 20), None),
    ("RightForeArm", 25, (0, 0, -290), None), ("RightHand", 26, (0, 0, -250), None),
    ("RightFingerBase", 27, (0, 0, 0), None), ("RightHandIndex1", 28, (0, 0, -80), (0, 0, -60)),
    ("RThumb", 27, (0, 0, 0), (30, 0, -45)),
)


def demo_skeleton() -> SimpleSkeleton:
    """A 31-joint CMU-BVH-named skeleton, about 1.72 m tall, standing with the arms down, facing +x."""
    ends = np.array([e if e is not None else (0, 0, 0) for *_, e in _DEMO], dtype=np.float64)
    return SimpleSkeleton(tuple(n for n, *_ in _DEMO), np.array([p for _, p, *_ in _DEMO], dtype=np.int64),
                          np.array([o for _, _, o, _ in _DEMO], dtype=np.float64), ends)


def _rot(axis, a):
    c, s = np.cos(a), np.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.zeros(np.shape(a) + (3, 3))
    R[..., axis, axis] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    R[..., i, j] = -s
    R[..., j, i] = s
    return R


def demo_walk(n_frames: int, fps: float = 60.0, speed: float = 1200.0, heading: float = 0.0,
              start=(-1000.0, 0.0)) -> tuple[SimpleSkeleton, np.ndarray, np.ndarray]:
    """A procedural walk of :func:`demo_skeleton`: (skeleton, global rotations (F, J, 3, 3), positions (F, J, 3)).

    Gait: 1 Hz stride, hips ±25°, knees 5-60°, arms swinging ±20° against the legs; ``speed`` mm/s
    along ``heading`` (radians from +x) from ``start`` (x, y).
    """
    sk = demo_skeleton()
    J = len(sk.names)
    idx = {n: i for i, n in enumerate(sk.names)}
    tt = np.arange(n_frames) / fps
    ph = 2 * np.pi * 1.0 * tt
    local = np.broadcast_to(np.eye(3), (n_frames, J, 3, 3)).copy()
    local[:, 0] = _rot(2, np.full(n_frames, heading)) @ _rot(0, 0.03 * np.sin(ph))
    for side, sgn in (("Left", 1.0), ("Right", -1.0)):
        swing = sgn * np.sin(ph)
        local[:, idx[f"{side}UpLeg"]] = _rot(1, -0.44 * swing)
        local[:, idx[f"{side}Leg"]] = _rot(1, 0.09 + 0.47 * (1 + np.cos(ph + (0 if sgn > 0 else np.pi) - 0.9)))
        local[:, idx[f"{side}Foot"]] = _rot(1, -0.15 * swing)
        local[:, idx[f"{side}Arm"]] = _rot(1, 0.35 * swing) @ _rot(0, sgn * 0.12)
        local[:, idx[f"{side}ForeArm"]] = _rot(1, -0.35 - 0.15 * (1 + swing))
    local[:, idx["Spine"]] = _rot(2, 0.06 * np.sin(ph))
    Rg = np.zeros_like(local)
    tg = np.zeros((n_frames, J, 3))
    tg[:, 0] = np.stack([start[0] + speed * tt * np.cos(heading), start[1] + speed * tt * np.sin(heading),
                         1000.0 + 15.0 * np.cos(2 * ph)], axis=-1)
    for j in range(J):
        p = sk.parents[j]
        if p < 0:
            Rg[:, j] = local[:, j]
        else:
            Rg[:, j] = Rg[:, p] @ local[:, j]
            tg[:, j] = tg[:, p] + np.einsum("fab,b->fa", Rg[:, p], sk.offsets[j])
    return sk, Rg, tg
