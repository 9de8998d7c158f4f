"""Skeleton maps: which source joint gives each of the body model's points and frames (a YAML file).

A *skeleton map* names, for each anatomical point retargeting needs (:data:`POINT_KEYS`: the 15
markers plus ``spine_mid``, ``l_clavicle``, ``l_hand_end``, ``l_toe``, ``l_toe_end`` and their
right twins) the source joint that gives it, and for each of the 17 model frames
(:data:`FRAME_KEYS`) the source joint whose world rotation supplies its twist reference. The
built-in families (``maps/cmu.yaml``, ``maps/game22.yaml``) are such files; a user writes one for
any other skeleton::

    name: studio22                  # a label for messages
    mirror: [[Left, Right]]         # r_* entries from the l_* ones by swapping these name prefixes
    up: +y                          # optional: the file's axes and unit (default: inferred and checked)
    forward: +z
    units: cm                       # mm, cm, m, inch, cmu (1/0.45 inch) or mm per unit as a number
    rest_pose: auto                 # auto | skeleton | frame N (a frame where the subject stands)
    points:
      pelvis: Hips                  # the joint's origin
      head: Head.end                # its end site
      l_hand_end: [LeftHandIndex1.end, LeftHand.end]          # candidates: the first in the file wins
      l_toe: {joint: LeftFoot, toward: end, at: 0.6}          # 60 % of the way to the end site
      l_toe_end: {joint: LeftFoot, offset: [0, -5, 18]}       # an offset in the joint's frame (file units)
    frames:
      pelvis: Hips
      torso: Spine2
      ...

Names match case-insensitively after dropping a namespace prefix (``mixamorig:LeftArm`` →
``leftarm``). ``toward`` names a child joint (or ``end``, the joint's end site); a point along a
bone or at an offset becomes a virtual leaf joint ``<key>@<joint>`` of the skeleton, rigid in its
joint's frame.

Contents: :class:`SkeletonMap`, :func:`load_map` (a path or a shipped name), :func:`attach_map`
(validate against a file's joints; add the virtual joints).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..schema import read_yaml
from ..errors import InputError
from .skeleton import Clip, Skeleton

#: the points every map gives (ordered as the retargeting tables have always been)
_POINTS_L = ("pelvis", "spine_mid", "thorax", "head", "l_clavicle", "l_shoulder", "l_elbow", "l_wrist",
             "l_hand_end", "l_hip", "l_knee", "l_ankle", "l_toe", "l_toe_end")
POINT_KEYS = tuple(k2 for k in _POINTS_L for k2 in ((k, "r_" + k[2:]) if k.startswith("l_") else (k,)))
#: the model frames every map gives a twist-reference joint for
_FRAMES_L = ("pelvis", "torso", "head", "l_clavicle", "l_upper_arm", "l_lower_arm", "l_hand", "l_thigh",
             "l_shin", "l_foot")
FRAME_KEYS = tuple(k2 for k in _FRAMES_L for k2 in ((k, "r_" + k[2:]) if k.startswith("l_") else (k,)))

MAPS_DIR = Path(__file__).resolve().parent / "maps"
_MAP_KEYS = ("name", "detect", "mirror", "points", "frames", "up", "forward", "units", "rest_pose")


def normalize_name(name: str) -> str:
    """``"mixamorig:LeftArm"`` → ``"leftarm"``."""
    return name.rsplit(":", 1)[-1].strip().lower()


@dataclass(frozen=True)
class PointSpec:
    """One candidate for a point: joint ``joint``'s origin, end site, a fraction ``at`` of the way
    ``toward`` a child (or ``"end"``), or ``offset`` (file units, the joint's frame)."""
    joint: str
    where: str = "origin"                      # "origin" | "end" | "toward" | "offset"
    toward: str = ""
    at: float = 1.0
    offset: tuple = (0.0, 0.0, 0.0)

    def simple(self):
        return (self.joint, self.where) if self.where in ("origin", "end") else None


@dataclass(frozen=True)
class SkeletonMap:
    """A parsed map (see the module docstring); ``points[k]`` and ``frames[k]`` are candidate tuples."""
    name: str
    points: dict                              # key → tuple[PointSpec, ...]
    frames: dict                              # model frame → tuple[str, ...]
    signatures: tuple = ()                    # frozensets of normalised names that identify the family
    up: str | None = None
    forward: str | None = None
    units: str | None = None
    rest_pose: str | None = None
    source: str = ""                          # the YAML file
    resolved: dict = field(default_factory=dict)   # point key → joint index, after attach_map


def shipped_maps() -> dict:
    """Name → path of the maps shipped in ``fasttrack/motion/maps``."""
    return {p.stem: p for p in sorted(MAPS_DIR.glob("*.yaml"))}


def _mirror_name(n: str, pairs) -> str:
    for a, b in pairs:
        if n.startswith(a):
            return b + n[len(a):]
    return n


def _as_list(v):
    return list(v) if isinstance(v, (list, tuple)) else [v]


def _point_spec(v, where: str) -> PointSpec:
    if isinstance(v, str):
        s = v.strip()
        if s.lower().endswith(".end"):
            return PointSpec(s[:-4], "end")
        return PointSpec(s, "origin")
    if isinstance(v, dict):
        bad = set(v) - {"joint", "end", "toward", "at", "offset"}
        if bad or "joint" not in v:
            raise ValueError(f"{where}: expected {{joint: NAME}} with end, toward + at, or offset "
                             f"(got keys {', '.join(map(str, v))})")
        j = str(v["joint"])
        if "offset" in v:
            off = v["offset"]
            if not (isinstance(off, (list, tuple)) and len(off) == 3 and all(isinstance(x, (int, float)) for x in off)):
                raise ValueError(f"{where}.offset: expected three numbers [x, y, z] (file units), got {off!r}")
            return PointSpec(j, "offset", offset=tuple(float(x) for x in off))
        if "toward" in v:
            at = v.get("at", 1.0)
            if not isinstance(at, (int, float)) or isinstance(at, bool):
                raise ValueError(f"{where}.at: expected a number (0 = the joint, 1 = the target), got {at!r}")
            return PointSpec(j, "toward", toward=str(v["toward"]), at=float(at))
        return PointSpec(j, "end" if v.get("end") else "origin")
    raise ValueError(f"{where}: expected a joint name, a list of them or {{joint: ...}}, got {v!r}")


def parse_map(data: dict, source: str = "<map>") -> SkeletonMap:
    """A :class:`SkeletonMap` from a parsed YAML mapping; errors name the file and the key."""
    def fail(key, msg):
        raise InputError(f"{source}: {key}: {msg}")
    if not isinstance(data, dict):
        fail("(top level)", "expected a mapping with points: and frames:")
    for k in data:
        if k not in _MAP_KEYS:
            fail(k, f"unknown key (expected one of {', '.join(_MAP_KEYS)})")
    pairs = data.get("mirror") or []
    if not (isinstance(pairs, list) and all(isinstance(p, (list, tuple)) and len(p) == 2 for p in pairs)):
        fail("mirror", "expected a list of [left prefix, right prefix] pairs, e.g. [[Left, Right]]")
    pairs = [(str(a), str(b)) for a, b in pairs]
    out = {}
    for section, keys in (("points", POINT_KEYS), ("frames", FRAME_KEYS)):
        table = data.get(section)
        if not isinstance(table, dict):
            fail(section, f"missing (a mapping of {', '.join(keys[:4])}, ... to joint names)")
        for k in table:
            if k not in keys:
                fail(f"{section}.{k}", f"unknown entry (expected one of {', '.join(keys)})")
        res = {}
        for k in keys:
            src_key = k
            if k not in table and k.startswith("r_") and "l_" + k[2:] in table:
                src_key = "l_" + k[2:]
            if src_key not in table:
                fail(f"{section}.{k}", "missing: every point and frame of the body model needs a source joint "
                                       "(or give the l_ entry and mirror:)")
            cands = []
            for i, v in enumerate(_as_list(table[src_key])):
                try:
                    if section == "points":
                        c = _point_spec(v, f"{section}.{src_key}")
                        if src_key != k:
                            c = dataclasses.replace(c, joint=_mirror_name(c.joint, pairs),
                                                    toward=_mirror_name(c.toward, pairs) if c.toward != "end"
                                                    else c.toward)
                    else:
                        if not isinstance(v, str):
                            raise ValueError(f"{section}.{src_key}: expected a joint name, got {v!r}")
                        c = _mirror_name(v, pairs) if src_key != k else v
                except ValueError as e:
                    raise InputError(f"{source}: {e}") from None
                cands.append(c)
            if not cands:
                fail(f"{section}.{k}", "empty list (name at least one joint)")
            res[k] = tuple(cands)
        out[section] = res
    sigs = data.get("detect") or []
    if not (isinstance(sigs, list) and all(isinstance(s, list) for s in sigs)):
        fail("detect", "expected a list of lists of joint names")
    for key in ("up", "forward", "units", "rest_pose"):
        v = data.get(key)
        if v is not None and not isinstance(v, (str, int, float)):
            fail(key, f"expected a string, got {v!r}")
    name = str(data.get("name") or Path(source).stem)
    return SkeletonMap(name=name, points=out["points"], frames=out["frames"],
                       signatures=tuple(frozenset(normalize_name(str(n)) for n in s) for s in sigs),
                       up=_str(data.get("up")), forward=_str(data.get("forward")), units=_str(data.get("units")),
                       rest_pose=_str(data.get("rest_pose")), source=source)


def _str(v):
    return None if v is None else str(v)


def load_map(spec) -> SkeletonMap:
    """A map from a YAML path or a shipped name (``"cmu"``, ``"game22"``)."""
    if isinstance(spec, SkeletonMap):
        return spec
    p = Path(spec)
    if not p.is_file():
        shipped = shipped_maps()
        if p.suffix == "" and p.name in shipped:
            p = shipped[p.name]
        else:
            raise InputError(f"{spec}: no such skeleton map (a YAML file, or one of the shipped maps "
                             f"{', '.join(shipped)})")
    try:
        data = read_yaml(p)
    except InputError as e:
        raise InputError(str(e).replace("config file", "skeleton map")) from None
    return parse_map(data, str(spec) if not p.is_relative_to(MAPS_DIR) else f"maps/{p.name}")


# --------------------------------------------------------------------------------------------------
# resolving a map against a skeleton
# --------------------------------------------------------------------------------------------------

def _index(names) -> dict:
    index = {}
    for j, n in enumerate(names):
        index.setdefault(normalize_name(n), j)
    return index


def _joints_hint(names) -> str:
    shown = ", ".join(names[:12])
    return shown + (f", ... ({len(names)} joints)" if len(names) > 12 else "")


def _where(smap: SkeletonMap) -> str:
    return f"skeleton map {smap.source or smap.name}"


def resolve_points(skeleton, smap: SkeletonMap, keys, source: str = "") -> dict:
    """``{key: (joint index, is_end)}``: the first candidate of each point present in the skeleton."""
    index = _index(skeleton.names)
    out = {}
    for k in keys:
        for c in smap.points[k]:
            s = c.simple()
            if s is None:
                continue
            j = index.get(normalize_name(s[0]))
            if j is not None:
                out[k] = (j, s[1] == "end")
                break
        else:
            names = ", ".join(c.joint + (".end" if c.where == "end" else "") for c in smap.points[k])
            raise InputError(f"{source}: {_where(smap)}: points.{k}: none of the joints {names} is in the file "
                             f"(joints: {_joints_hint(skeleton.names)}); name one of them in the map")
    return out


def resolve_frames(skeleton, smap: SkeletonMap, keys, source: str = "") -> dict:
    """``{model frame: source joint index}`` of the twist-reference joints."""
    index = _index(skeleton.names)
    out = {}
    for k in keys:
        for n in smap.frames[k]:
            j = index.get(normalize_name(n))
            if j is not None:
                out[k] = j
                break
        else:
            raise InputError(f"{source}: {_where(smap)}: frames.{k}: none of the joints {', '.join(smap.frames[k])} "
                             f"is in the file (joints: {_joints_hint(skeleton.names)}); name one of them in the map")
    return out


def attach_map(clip, smap: SkeletonMap, source: str = ""):
    """The clip with ``smap`` attached to its skeleton: every point and frame checked against the file's
    joints (the error names the entry and lists the joints), points along a bone or at an offset added
    as virtual leaf joints (identity rotations; ``offset`` is in the clip's current units and axes)."""
    sk = clip.skeleton
    index = _index(sk.names)
    names, parents = list(sk.names), list(sk.parents)
    offsets, ends = list(sk.offsets), list(sk.end_sites)
    points = {}
    for k in POINT_KEYS:
        for c in smap.points[k]:
            j = index.get(normalize_name(c.joint))
            if j is None:
                continue
            if c.where in ("origin", "end"):
                points[k] = (c,)
                break
            if c.where == "offset":
                off = np.asarray(c.offset, dtype=np.float64)
            elif normalize_name(c.toward) == "end":
                if not np.any(sk.end_sites[j]):
                    raise InputError(f"{source}: {_where(smap)}: points.{k}: joint {c.joint} has no end site "
                                     "(use toward: CHILD)")
                off = c.at * sk.end_sites[j]
            else:
                kid = index.get(normalize_name(c.toward))
                if kid is None or sk.parents[kid] != j:
                    raise InputError(f"{source}: {_where(smap)}: points.{k}: toward {c.toward!r} is not a child "
                                     f"of {c.joint} (children: {', '.join(sk.names[i] for i in sk.children(j)) or 'none'})")
                off = c.at * sk.offsets[kid]
            vname = f"{k}@{sk.names[j]}"
            names.append(vname)
            parents.append(j)
            offsets.append(off)
            ends.append(np.zeros(3))
            points[k] = (PointSpec(vname, "origin"),)
            break
        else:
            names_ = ", ".join(c.joint for c in smap.points[k])
            raise InputError(f"{source}: {_where(smap)}: points.{k}: none of the joints {names_} is in the file "
                             f"(joints: {_joints_hint(sk.names)}); name one of them in the map")
    new = dataclasses.replace(smap, points=points)
    n_new = len(names) - sk.n_joints
    sk2 = Skeleton(names=tuple(names), parents=np.array(parents), offsets=np.array(offsets),
                   end_sites=np.array(ends), family=smap.name, mapping=new)
    resolve_frames(sk2, new, FRAME_KEYS, source)        # names the missing frame joint, if any
    if n_new == 0:
        return dataclasses.replace(clip, skeleton=sk2)
    F = clip.n_frames
    R = np.concatenate([clip.rotations, np.broadcast_to(np.eye(3), (F, n_new, 3, 3))], axis=1)
    jo = clip.joint_offsets
    if jo is not None:
        jo = np.concatenate([jo, np.broadcast_to(np.array(offsets[sk.n_joints:]), (F, n_new, 3))], axis=1)
    return Clip(skeleton=sk2, fps=clip.fps, rotations=R, root_translation=clip.root_translation,
                source=clip.source, joint_offsets=jo, info=clip.info)
