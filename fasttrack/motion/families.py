"""Name-mapping tables per skeleton family: which source joints give the model's points and frames.

A *family* is a naming scheme shared by many files. Each table maps

* **points** — the anatomical points retargeting needs (the 15 HumanEva markers plus a few helpers:
  ``spine_mid`` where the model's abdomen joint sits, ``l_clavicle`` where the clavicle starts,
  ``l_hand_end``, ``l_toe``, ``l_toe_end``) to candidates ``(joint, where)``; ``where`` is
  ``"origin"`` (the joint's position) or ``"end"`` (its end site, or the bone end for ASF);
* **frames** — for each model frame, the source joint whose world rotation supplies the twist
  reference (``G_j · e_x`` is the frame's forward axis, since rest joint frames are world-aligned).

The first candidate present in the file wins, so one table serves both spellings of a family.
Names are matched case-insensitively after dropping a namespace prefix (``mixamorig:Hips`` → ``hips``).

Families shipped:

* ``"cmu"`` — the CMU database, as cgspeed BVH (``Hips, LHipJoint, LeftUpLeg, LeftLeg, LeftFoot,
  LeftToeBase, LowerBack, Spine, Spine1, Neck, Neck1, Head, LeftShoulder, LeftArm, LeftForeArm,
  LeftHand, LeftFingerBase, LeftHandIndex1, LThumb…``) and as Acclaim ASF (``root, lhipjoint, lfemur,
  ltibia, lfoot, ltoes, lowerback, upperback, thorax, lowerneck, upperneck, head, lclavicle, lhumerus,
  lradius, lwrist, lhand, lfingers, lthumb…``). CMU's anatomical wrist is the *origin* of ``lwrist``
  (the end of ``lradius``); its thorax marker (neck base) is the origin of ``lowerneck``.
* ``"game22"`` — a 22-joint game-style skeleton (``Hips, Spine, Spine1, Spine2, Neck, Head,
  LeftShoulder, LeftArm, LeftForeArm, LeftHand, RightShoulder…, LeftUpLeg, LeftLeg, LeftFoot,
  LeftToeBase, Right…``), Mixamo-like with the prefix dropped.

:func:`detect_family` picks the family whose signature names are all present (CMU first).
"""
from __future__ import annotations

from dataclasses import dataclass

from ..errors import InputError


def normalize_name(name: str) -> str:
    """``"mixamorig:LeftArm"`` → ``"leftarm"``."""
    return name.rsplit(":", 1)[-1].strip().lower()


@dataclass(frozen=True)
class Family:
    name: str
    signatures: tuple[frozenset, ...]                  # one of these sets of names must all be present
    points: dict                                       # key → ((joint, "origin"|"end"), ...)
    frames: dict                                       # model frame → (joint, ...)


def _o(*names):
    return tuple((n, "origin") for n in names)


def _e(*names):
    return tuple((n, "end") for n in names)


def _sided(table_l: dict, lr: tuple[tuple[str, str], ...]) -> dict:
    """Mirror a left-side table onto the right: replace each (left, right) name prefix pair."""
    out = {}
    for k, cands in table_l.items():
        out[k] = cands
        if k.startswith("l_"):
            rc = []
            for n, w in cands:
                for a, b in lr:
                    if n.startswith(a):
                        n = b + n[len(a):]
                        break
                rc.append((n, w))
            out["r_" + k[2:]] = tuple(rc)
    return out


def _sided_frames(table_l: dict, lr) -> dict:
    out = {}
    for k, cands in table_l.items():
        out[k] = cands
        if k.startswith("l_"):
            rc = []
            for n in cands:
                for a, b in lr:
                    if n.startswith(a):
                        n = b + n[len(a):]
                        break
                rc.append(n)
            out["r_" + k[2:]] = tuple(rc)
    return out


_CMU_LR = (("Left", "Right"), ("LThumb", "RThumb"), ("LHip", "RHip"), ("l", "r"))

CMU = Family(
    name="cmu",
    signatures=(frozenset({"hips", "lhipjoint", "leftupleg", "lowerback", "neck1", "leftforearm"}),
                frozenset({"root", "lfemur", "ltibia", "lowerneck", "lhumerus", "lradius"})),
    points=_sided({
        "pelvis": _o("Hips", "root"),
        "spine_mid": _o("Spine", "upperback"),
        "thorax": _o("Neck", "lowerneck"),
        "head": _e("Head", "head"),
        "l_clavicle": _o("LeftShoulder", "lclavicle"),
        "l_shoulder": _o("LeftArm", "lhumerus"),
        "l_elbow": _o("LeftForeArm", "lradius"),
        "l_wrist": _o("LeftHand", "lwrist"),
        "l_hand_end": _e("LeftHandIndex1", "lfingers") + _o("LeftFingerBase", "lhand"),
        "l_hip": _o("LeftUpLeg", "lfemur"),
        "l_knee": _o("LeftLeg", "ltibia"),
        "l_ankle": _o("LeftFoot", "lfoot"),
        "l_toe": _o("LeftToeBase", "ltoes"),
        "l_toe_end": _e("LeftToeBase", "ltoes"),
    }, _CMU_LR),
    frames=_sided_frames({
        "pelvis": ("Hips", "root"),
        "torso": ("Spine1", "thorax"),
        "head": ("Head", "head"),
        "l_clavicle": ("LeftShoulder", "lclavicle"),
        "l_upper_arm": ("LeftArm", "lhumerus"),
        "l_lower_arm": ("LeftHand", "lwrist"),      # the forearm twist lives in CMU's wrist bone
        "l_hand": ("LeftFingerBase", "lhand", "LeftHand"),
        "l_thigh": ("LeftUpLeg", "lfemur"),
        "l_shin": ("LeftLeg", "ltibia"),
        "l_foot": ("LeftFoot", "lfoot"),
    }, _CMU_LR),
)

_G_LR = (("Left", "Right"),)

GAME22 = Family(
    name="game22",
    signatures=(frozenset({"hips", "spine", "spine1", "spine2", "neck", "head", "leftshoulder", "leftarm",
                           "leftforearm", "lefthand", "leftupleg", "leftleg", "leftfoot", "lefttoebase"}),),
    points=_sided({
        "pelvis": _o("Hips"),
        "spine_mid": _o("Spine1"),
        "thorax": _o("Neck"),
        "head": _e("Head"),
        "l_clavicle": _o("LeftShoulder"),
        "l_shoulder": _o("LeftArm"),
        "l_elbow": _o("LeftForeArm"),
        "l_wrist": _o("LeftHand"),
        "l_hand_end": _e("LeftHand"),
        "l_hip": _o("LeftUpLeg"),
        "l_knee": _o("LeftLeg"),
        "l_ankle": _o("LeftFoot"),
        "l_toe": _o("LeftToeBase"),
        "l_toe_end": _e("LeftToeBase"),
    }, _G_LR),
    frames=_sided_frames({
        "pelvis": ("Hips",),
        "torso": ("Spine2",),
        "head": ("Head",),
        "l_clavicle": ("LeftShoulder",),
        "l_upper_arm": ("LeftArm",),
        "l_lower_arm": ("LeftForeArm",),
        "l_hand": ("LeftHand",),
        "l_thigh": ("LeftUpLeg",),
        "l_shin": ("LeftLeg",),
        "l_foot": ("LeftFoot",),
    }, _G_LR),
)

FAMILIES = {f.name: f for f in (CMU, GAME22)}


def detect_family(names) -> str:
    """The family whose signature names all occur in ``names`` (``""`` when none does)."""
    have = {normalize_name(n) for n in names}
    for fam in FAMILIES.values():
        if any(sig <= have for sig in fam.signatures):
            return fam.name
    return ""


def _lookup(skeleton, source: str):
    if not skeleton.family:
        raise InputError(f"{source}: unknown skeleton family (joint names {', '.join(skeleton.names[:6])}, ...); "
                         f"retargeting knows {', '.join(FAMILIES)}: rename the joints or add a table to "
                         f"fasttrack/motion/families.py")
    fam = FAMILIES[skeleton.family]
    index = {}
    for j, n in enumerate(skeleton.names):
        index.setdefault(normalize_name(n), j)
    return fam, index


def resolve_points(skeleton, keys, source: str = "") -> dict:
    """``{key: (joint index, is_end)}`` for the point ``keys`` of the skeleton's family."""
    fam, index = _lookup(skeleton, source)
    out = {}
    for k in keys:
        for n, where in fam.points[k]:
            j = index.get(normalize_name(n))
            if j is not None:
                out[k] = (j, where == "end")
                break
        else:
            raise InputError(f"{source}: {fam.name} skeleton has none of the joints "
                             f"{', '.join(n for n, _ in fam.points[k])} for point {k!r} (fix the joint names)")
    return out


def resolve_frames(skeleton, keys, source: str = "") -> dict:
    """``{model frame: source joint index}`` of the twist-reference joints."""
    fam, index = _lookup(skeleton, source)
    out = {}
    for k in keys:
        for n in fam.frames[k]:
            j = index.get(normalize_name(n))
            if j is not None:
                out[k] = j
                break
        else:
            raise InputError(f"{source}: {fam.name} skeleton has none of the joints {', '.join(fam.frames[k])} "
                             f"for model frame {k!r} (fix the joint names)")
    return out


POINT_KEYS = tuple(CMU.points)
