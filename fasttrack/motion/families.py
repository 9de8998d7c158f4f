"""Skeleton families: the shipped skeleton maps (``fasttrack/motion/maps/*.yaml``) and the look-ups on them.

A *family* is a naming scheme shared by many files, written as a skeleton map
(:mod:`fasttrack.motion.mapping`, the same format a user writes for any other skeleton). Each maps

* **points** — the anatomical points retargeting needs (the 15 HumanEva markers plus a few helpers:
  ``spine_mid`` where the model's abdomen joint sits, ``l_clavicle`` where the clavicle starts,
  ``l_hand_end``, ``l_toe``, ``l_toe_end``) to candidates: a joint's origin or its end site (the
  bone end for ASF);
* **frames** — for each model frame, the source joint whose world rotation supplies the twist
  reference (``G_j · e_x`` is the frame's forward axis, since rest joint frames are world-aligned).

The first candidate present in the file wins, so one map serves both spellings of a family.
Names are matched case-insensitively after dropping a namespace prefix (``mixamorig:Hips`` → ``hips``).

Families shipped: ``"cmu"`` (``maps/cmu.yaml``: the CMU database as cgspeed BVH and as Acclaim
ASF) and ``"game22"`` (``maps/game22.yaml``: a 22-joint, Mixamo-like game skeleton).
:func:`detect_family` picks the family whose signature names are all present (CMU first). A
skeleton that carries its own map (``Skeleton.mapping``, a user's map) is looked up in that map.
"""
from __future__ import annotations

from ..errors import InputError
from . import mapping as _m
from .mapping import FRAME_KEYS, POINT_KEYS, SkeletonMap, load_map, normalize_name  # noqa: F401

#: the shipped families, in detection order
FAMILIES: dict[str, SkeletonMap] = {n: load_map(n) for n in ("cmu", "game22")}
CMU = FAMILIES["cmu"]
GAME22 = FAMILIES["game22"]


def detect_family(names) -> str:
    """The family whose signature names all occur in ``names`` (``""`` when none does)."""
    have = {normalize_name(n) for n in names}
    for fam in FAMILIES.values():
        if any(sig <= have for sig in fam.signatures):
            return fam.name
    return ""


def skeleton_map(skeleton, source: str = "") -> SkeletonMap:
    """The map of a skeleton: its own (a user's) or its family's; a one-line error when it has neither."""
    own = getattr(skeleton, "mapping", None)
    if own is not None:
        return own
    if not skeleton.family or skeleton.family not in FAMILIES:
        raise InputError(f"{source}: unknown skeleton family (joint names {', '.join(skeleton.names[:6])}, ...); "
                         f"retargeting knows {', '.join(FAMILIES)}: write a skeleton map for these joints "
                         f"(README 'Your own mocap'; --map FILE or skeleton_map: in the config)")
    return FAMILIES[skeleton.family]


def resolve_points(skeleton, keys, source: str = "") -> dict:
    """``{key: (joint index, is_end)}`` for the point ``keys`` of the skeleton's map."""
    return _m.resolve_points(skeleton, skeleton_map(skeleton, source), keys, source)


def resolve_frames(skeleton, keys, source: str = "") -> dict:
    """``{model frame: source joint index}`` of the twist-reference joints."""
    return _m.resolve_frames(skeleton, skeleton_map(skeleton, source), keys, source)
