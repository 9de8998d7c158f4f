"""Exporting a tracked motion: the 40-DoF estimate as BVH, the 15 markers and joint angles as CSV, NPZ.

Notation: poses x (T, 40) in the DOF layout of :mod:`fasttrack.body.model` (root position in mm,
angles in radians), world Z up, mm; a :class:`~fasttrack.body.model.BodyShape` gives the 17 frame
offsets. Forward kinematics is ``R_f = R_parent · R_rel(f)``, ``t_f = t_parent + R_parent · o_f``
(the body model's), which is BVH's own rule, so the body model *is* a BVH skeleton:

* one BVH joint per body frame (:data:`BVH_NAMES`, Mixamo-like names that importers map onto a
  humanoid: Hips, Spine, Head, LeftShoulder, LeftArm, LeftForeArm, LeftHand, LeftUpLeg, LeftLeg,
  LeftFoot and the Right... ones), ``OFFSET`` = the frame's rest offset ``o_f`` (the body's bone
  lengths), end sites at the distal ends of the head, hand and foot cones;
* local rotation of joint f: ``R_rel(f) = R_parentᵀ R_f`` (the root: ``R_0``), written as
  ``Zrotation Xrotation Yrotation`` (the common layout; the root also ``Xposition Yposition
  Zposition``) by :func:`fasttrack.motion.bvh.write_bvh`: Y up, facing +Z, centimetres, the
  take's frame rate;
* the rest pose (all channels 0) is the body model's: standing, arms down, facing +Z.

Reading the file back with :func:`fasttrack.motion.bvh.read_bvh` gives world joint positions from
which :func:`bvh_markers` takes the 15 HumanEva markers (the thorax is the Head joint, the head
top its end site); they equal :func:`fasttrack.body.kinematics.pose_markers` of the poses to
within the file's 10 significant digits.

CSV (:func:`write_motion_csv`): one row per frame — ``frame`` (take frame), ``time_s``, the 15
markers ``<marker>_x_mm, _y_mm, _z_mm`` and the 40 DoF (``root_x_mm`` …, angles ``<dof>_deg``).
NPZ (:func:`write_motion_npz`): ``poses``, ``markers``, ``frames``, ``fps``, ``dof_names``,
``marker_names``, the body arrays, and ``truth_markers`` where the take has ground truth.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..body.kinematics import forward_kinematics, markers as fk_markers
from ..body.model import (DOF, DOF_AXIS, FRAME_PARENT, FRAMES, MARKERS, SEGMENT_FRAME, BodyShape)
from ..io import atomic_path
from ..motion.bvh import write_bvh
from ..motion.skeleton import Clip, Skeleton

#: the BVH joint name of each body frame (FRAMES order)
BVH_NAMES = ("Hips", "Spine", "Head",
             "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand",
             "RightShoulder", "RightArm", "RightForeArm", "RightHand",
             "LeftUpLeg", "LeftLeg", "LeftFoot",
             "RightUpLeg", "RightLeg", "RightFoot")
#: rotation channel order of every joint (BVH semantics: R = Rz · Rx · Ry)
BVH_ORDER = "ZXY"
#: the file's length unit, mm (centimetres, as most BVH files)
BVH_UNITS_MM = 10.0
#: the marker → (BVH joint, at its end site) table of :func:`bvh_markers` (MARKERS order)
BVH_MARKERS = (("Hips", False), ("Head", False), ("Head", True),
               ("LeftArm", False), ("LeftForeArm", False), ("LeftHand", False),
               ("RightArm", False), ("RightForeArm", False), ("RightHand", False),
               ("LeftUpLeg", False), ("LeftLeg", False), ("LeftFoot", False),
               ("RightUpLeg", False), ("RightLeg", False), ("RightFoot", False))
#: frames whose cone's distal end is an end site
_END_SITE_FRAMES = ("head", "l_hand", "r_hand", "l_foot", "r_foot")


def body_skeleton(body: BodyShape) -> Skeleton:
    """The body model as a :class:`~fasttrack.motion.skeleton.Skeleton` (Z-up world, mm; :data:`BVH_NAMES`)."""
    ends = np.zeros((len(FRAMES), 3))
    for name in _END_SITE_FRAMES:
        f = FRAMES.index(name)
        s = int(np.flatnonzero(SEGMENT_FRAME == f)[0])
        ends[f] = body.seg_axis[s] * body.seg_length[s]
    return Skeleton(names=BVH_NAMES, parents=FRAME_PARENT.copy(), offsets=body.offsets.copy(), end_sites=ends,
                    family="")


def motion_clip(poses, body: BodyShape, fps: float, source: str = "fasttrack") -> Clip:
    """The poses (T, 40) as a :class:`Clip` of :func:`body_skeleton`: ``R_rel(f) = R_parentᵀ R_f``."""
    R, t = forward_kinematics(poses, body)
    rel = np.empty_like(R)
    for f in range(len(FRAMES)):
        p = FRAME_PARENT[f]
        rel[:, f] = R[:, f] if p < 0 else np.swapaxes(R[:, p], -1, -2) @ R[:, f]
    return Clip(skeleton=body_skeleton(body), fps=float(fps), rotations=rel,
                root_translation=t[:, 0] - body.offsets[0], source=source)


def write_motion_bvh(path, poses, body: BodyShape, fps: float) -> None:
    """Write the poses (T, 40) as a BVH of the body model (module docstring), atomically."""
    write_bvh(path, motion_clip(poses, body, fps, str(path)), orders=BVH_ORDER, units_mm=BVH_UNITS_MM)


def bvh_markers(clip: Clip) -> np.ndarray:
    """The 15 markers (T, 15, 3) mm of a clip with :data:`BVH_NAMES` joints (e.g. an exported BVH read back)."""
    G, p = clip.global_transforms()
    ends = clip.end_positions(G, p)
    names = [n.lower() for n in clip.skeleton.names]
    out = np.empty((clip.n_frames, len(MARKERS), 3))
    for m, (joint, end) in enumerate(BVH_MARKERS):
        j = names.index(joint.lower())
        out[:, m] = ends[:, j] if end else p[:, j]
    return out


def pose_marker_positions(poses, body: BodyShape) -> np.ndarray:
    """The 15 markers (T, 15, 3) of poses (T, 40)."""
    R, t = forward_kinematics(poses, body)
    return fk_markers(R, t, body)


def dof_columns() -> list[str]:
    """CSV column names of the 40 DoF: ``root_x_mm`` … and ``<dof>_deg`` for angles."""
    return [f"{d.name}_mm" if d.axis >= 3 else f"{d.name}_deg" for d in DOF]


def marker_columns() -> list[str]:
    """CSV column names of the 15 markers: ``<marker>_x_mm``, ``_y_mm``, ``_z_mm``."""
    return [f"{m}_{a}_mm" for m in MARKERS for a in "xyz"]


def motion_table(poses, body: BodyShape, frames, fps: float) -> tuple[list[str], np.ndarray]:
    """(header, rows (T, 2 + 45 + 40)): frame, time, markers (mm), DoF (mm / degrees)."""
    x = np.asarray(poses, dtype=np.float64)
    mk = pose_marker_positions(x, body).reshape(len(x), -1)
    ang = x.copy()
    rot = DOF_AXIS < 3
    ang[:, rot] = np.degrees(ang[:, rot])
    fr = np.asarray(frames, dtype=np.float64)
    rows = np.column_stack([fr, fr / float(fps), mk, ang])
    return ["frame", "time_s"] + marker_columns() + dof_columns(), rows


def write_motion_csv(path, poses, body: BodyShape, frames, fps: float) -> None:
    """Write the markers and joint angles of the poses as CSV (module docstring), atomically."""
    header, rows = motion_table(poses, body, frames, fps)
    lines = [",".join(header)]
    for r in rows:
        lines.append(",".join([str(int(r[0])), f"{r[1]:.6f}"] + [f"{v:.6f}" for v in r[2:]]))
    with atomic_path(path) as tmp:
        Path(tmp).write_text("\n".join(lines) + "\n")


def write_motion_npz(path, poses, body: BodyShape, frames, fps: float, truth_markers=None, **extra) -> None:
    """Write poses, markers, frames, fps, names, the body and (where known) the true markers as NPZ, atomically."""
    x = np.asarray(poses, dtype=np.float64)
    data = dict(poses=x, markers=pose_marker_positions(x, body), frames=np.asarray(frames, dtype=np.int64),
                fps=np.float64(fps), dof_names=np.array([d.name for d in DOF]), marker_names=np.array(MARKERS),
                body_offsets=body.offsets, body_seg_axis=body.seg_axis, body_seg_length=body.seg_length,
                body_radii=body.radii, body_height=np.float64(body.height), **extra)
    if truth_markers is not None:
        data["truth_markers"] = np.asarray(truth_markers, dtype=np.float64)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **data)
