"""The 15-segment, 40-DoF body model (DESIGN §3): DoF table, frames, shapes.

Conventions
-----------
* World: Z up, millimetres, radians.
* Body frame at rest (all angles zero): x forward (anterior), y to the body's
  left, z up; the person stands upright with the arms hanging down and faces
  world +x when yaw = 0.
* The kinematic tree has 17 *frames*: the 15 segments plus two clavicle
  frames (the clavicle is a link without a cone, from the neck base to the
  shoulder). Frame ``f`` has a parent ``FRAME_PARENT[f] < f``, a rest offset
  ``offsets[f]`` (its origin in the parent's frame) and a relative rotation
  ``R_rel(f) = Π_k R_axis_k(θ_k)`` over its DoF in table order, so that::

      R_f = R_parent · R_rel(f),     t_f = t_parent + R_parent · offsets[f]

  The root (pelvis) has ``t_0 = (x, y, z)`` and
  ``R_0 = Rz(yaw) · Ry(pitch) · Rx(roll)``.
* Elementary rotations are right-handed: ``Rx(θ)`` turns +y towards +z,
  ``Ry(θ)`` turns +z towards +x, ``Rz(θ)`` turns +x towards +y.
* Each segment is a truncated cone of elliptical cross-section attached to
  its frame: its axis starts at the frame origin and runs along the unit
  vector ``seg_axis`` (local) for ``seg_length`` mm; the cross-section has
  semi-axes ``radii[s] = (a0, b0, a1, b1)`` along the local unit vectors
  ``seg_u``, ``seg_v`` at the proximal (0) and distal (1) ends.

The pose vector (40,) is laid out by :data:`DOF` (name, frame, axis, lower
and upper limit); ``pose[DOF_INDEX["l_knee_y"]]`` is the left knee flexion.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

D2R = np.pi / 180.0

FRAMES = (
    "pelvis", "torso", "head",
    "l_clavicle", "l_upper_arm", "l_lower_arm", "l_hand",
    "r_clavicle", "r_upper_arm", "r_lower_arm", "r_hand",
    "l_thigh", "l_shin", "l_foot",
    "r_thigh", "r_shin", "r_foot",
)
FRAME_INDEX = {n: i for i, n in enumerate(FRAMES)}
FRAME_PARENT = np.array([-1, 0, 1, 1, 3, 4, 5, 1, 7, 8, 9, 0, 11, 12, 0, 14, 15], dtype=np.int64)
N_FRAMES = len(FRAMES)

#: the 15 segments (cones), in order, and the frame each one is attached to
SEGMENTS = (
    "pelvis", "torso", "head",
    "l_upper_arm", "l_lower_arm", "l_hand",
    "r_upper_arm", "r_lower_arm", "r_hand",
    "l_thigh", "l_shin", "l_foot",
    "r_thigh", "r_shin", "r_foot",
)
SEGMENT_INDEX = {n: i for i, n in enumerate(SEGMENTS)}
SEGMENT_FRAME = np.array([FRAME_INDEX[s] for s in SEGMENTS], dtype=np.int64)
N_SEGMENTS = len(SEGMENTS)

#: the 15 virtual markers of the HumanEva error measure and the frame whose origin (or segment end) they are
MARKERS = (
    "pelvis", "thorax", "head",
    "l_shoulder", "l_elbow", "l_wrist",
    "r_shoulder", "r_elbow", "r_wrist",
    "l_hip", "l_knee", "l_ankle",
    "r_hip", "r_knee", "r_ankle",
)
MARKER_INDEX = {n: i for i, n in enumerate(MARKERS)}
N_MARKERS = len(MARKERS)
# marker = origin of frame MARKER_FRAME[m]  + (distal end of that frame's segment if MARKER_DISTAL[m])
MARKER_FRAME = np.array([0, 2, 2, 4, 5, 6, 8, 9, 10, 11, 12, 13, 14, 15, 16], dtype=np.int64)
MARKER_DISTAL = np.array([0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0], dtype=np.int64)

_INF = np.inf
# name, frame, axis (0=x, 1=y, 2=z rotation; 3,4,5 = x,y,z translation), lower, upper (degrees or mm)
_DOF_TABLE = (
    ("root_x", "pelvis", 3, -_INF, _INF),
    ("root_y", "pelvis", 4, -_INF, _INF),
    ("root_z", "pelvis", 5, -_INF, _INF),
    ("root_yaw", "pelvis", 2, -_INF, _INF),
    ("root_pitch", "pelvis", 1, -90, 90),
    ("root_roll", "pelvis", 0, -90, 90),
    ("abdomen_y", "torso", 1, -45, 90),
    ("abdomen_x", "torso", 0, -50, 50),
    ("abdomen_z", "torso", 2, -70, 70),
    ("neck_y", "head", 1, -70, 90),
    ("neck_x", "head", 0, -60, 60),
    ("neck_z", "head", 2, -90, 90),
    ("l_clavicle_x", "l_clavicle", 0, -40, 40),
    ("l_clavicle_z", "l_clavicle", 2, -40, 40),
    ("l_shoulder_y", "l_upper_arm", 1, -200, 90),
    ("l_shoulder_x", "l_upper_arm", 0, -70, 200),
    ("l_shoulder_z", "l_upper_arm", 2, -150, 150),
    ("l_elbow_y", "l_lower_arm", 1, -170, 15),
    ("l_elbow_z", "l_lower_arm", 2, -150, 150),
    ("l_wrist_y", "l_hand", 1, -100, 100),
    ("r_clavicle_x", "r_clavicle", 0, -40, 40),
    ("r_clavicle_z", "r_clavicle", 2, -40, 40),
    ("r_shoulder_y", "r_upper_arm", 1, -200, 90),
    ("r_shoulder_x", "r_upper_arm", 0, -200, 70),
    ("r_shoulder_z", "r_upper_arm", 2, -150, 150),
    ("r_elbow_y", "r_lower_arm", 1, -170, 15),
    ("r_elbow_z", "r_lower_arm", 2, -150, 150),
    ("r_wrist_y", "r_hand", 1, -100, 100),
    ("l_hip_y", "l_thigh", 1, -150, 60),
    ("l_hip_x", "l_thigh", 0, -50, 90),
    ("l_hip_z", "l_thigh", 2, -80, 80),
    ("l_knee_y", "l_shin", 1, -15, 170),
    ("l_knee_z", "l_shin", 2, -60, 60),
    ("l_ankle_y", "l_foot", 1, -80, 90),
    ("r_hip_y", "r_thigh", 1, -150, 60),
    ("r_hip_x", "r_thigh", 0, -90, 50),
    ("r_hip_z", "r_thigh", 2, -80, 80),
    ("r_knee_y", "r_shin", 1, -15, 170),
    ("r_knee_z", "r_shin", 2, -60, 60),
    ("r_ankle_y", "r_foot", 1, -80, 90),
)


@dataclass(frozen=True)
class Dof:
    name: str
    frame: int
    axis: int      # 0,1,2 rotation about x,y,z; 3,4,5 translation along x,y,z
    lower: float   # radians (rotations) or mm (translations)
    upper: float


DOF = tuple(Dof(n, FRAME_INDEX[f], a, lo * (D2R if a < 3 else 1.0), hi * (D2R if a < 3 else 1.0))
            for n, f, a, lo, hi in _DOF_TABLE)
DOF_INDEX = {d.name: i for i, d in enumerate(DOF)}
N_DOF = len(DOF)
assert N_DOF == 40

DOF_FRAME = np.array([d.frame for d in DOF], dtype=np.int64)
DOF_AXIS = np.array([d.axis for d in DOF], dtype=np.int64)
DOF_LOWER = np.array([d.lower for d in DOF], dtype=np.float64)
DOF_UPPER = np.array([d.upper for d in DOF], dtype=np.float64)
#: DoF of frame f are the contiguous range FRAME_DOF_START[f] : FRAME_DOF_START[f] + FRAME_DOF_COUNT[f]
FRAME_DOF_COUNT = np.bincount(DOF_FRAME, minlength=N_FRAMES).astype(np.int64)
FRAME_DOF_START = np.array([int(np.argmax(DOF_FRAME == f)) if FRAME_DOF_COUNT[f] else 0
                            for f in range(N_FRAMES)], dtype=np.int64)
assert all(np.all(np.diff(np.flatnonzero(DOF_FRAME == f)) == 1) for f in range(N_FRAMES))
#: rotational DoF (angles, unwrapped over time) and the root ones handled by the invariant representation
ANGLE_DOF = np.flatnonzero(DOF_AXIS < 3)
ROOT_XY, ROOT_Z, ROOT_YAW = (0, 1), 2, 3

# --------------------------------------------------------------------------------------------------
# anthropometry
# --------------------------------------------------------------------------------------------------

#: Segment semi-axes as fractions of stature H: (a0, b0, a1, b1) along (seg_u, seg_v) at the
#: proximal and distal ends. Values follow the usual segment-breadth proportions of Winter,
#: "Biomechanics and Motor Control of Human Movement" (fig. 4.1 segment lengths; breadths from
#: the same drawing) and Drillis & Contini, rounded; cones are a crude envelope, not a mesh.
WIDTH_TABLE = {
    "pelvis": (0.068, 0.098, 0.062, 0.090),
    "torso": (0.060, 0.088, 0.066, 0.098),
    "head": (0.036, 0.036, 0.052, 0.046),
    "upper_arm": (0.027, 0.027, 0.022, 0.022),
    "lower_arm": (0.022, 0.022, 0.016, 0.016),
    "hand": (0.010, 0.022, 0.008, 0.018),
    "thigh": (0.050, 0.050, 0.032, 0.032),
    "shin": (0.032, 0.032, 0.022, 0.022),
    "foot": (0.026, 0.022, 0.022, 0.010),
}

#: Segment lengths and joint offsets as fractions of stature (Winter's proportions), used when a
#: subject's skeleton does not give them (retargeting overrides lengths from the mocap skeleton).
LENGTH_TABLE = {
    "pelvis": 0.100, "torso": 0.200, "head": 0.170,
    "clavicle": 0.110, "clavicle_drop": 0.020,
    "upper_arm": 0.186, "lower_arm": 0.146, "hand": 0.080,
    "hip_width": 0.055, "hip_drop": 0.045,
    "thigh": 0.245, "shin": 0.246, "foot": 0.110, "ankle_height": 0.039,
}

_DOWN = (0.0, 0.0, -1.0)
_UP = (0.0, 0.0, 1.0)
_FWD = (1.0, 0.0, 0.0)


def _seg_kind(name: str) -> str:
    return name[2:] if name[:2] in ("l_", "r_") else name


@dataclass(frozen=True)
class BodyShape:
    """A subject's body: frame offsets (17,3), segment axes/lengths/cross-sections (15,...).

    Use :func:`body_from_lengths` to build one; arrays are float64 C-contiguous.
    """
    offsets: np.ndarray      # (17, 3)  origin of frame f in its parent's frame, mm
    seg_axis: np.ndarray     # (15, 3)  unit cone axis in the segment's frame
    seg_u: np.ndarray        # (15, 3)  unit cross-section axis 1 (local)
    seg_v: np.ndarray        # (15, 3)  unit cross-section axis 2 (local)
    seg_length: np.ndarray   # (15,)    mm
    radii: np.ndarray        # (15, 4)  (a0, b0, a1, b1) mm
    height: float            # stature, mm

    @property
    def marker_offsets(self) -> np.ndarray:
        """(15, 3) marker position in the local frame MARKER_FRAME[m]."""
        out = np.zeros((N_MARKERS, 3))
        for m in range(N_MARKERS):
            if MARKER_DISTAL[m]:
                s = int(np.flatnonzero(SEGMENT_FRAME == MARKER_FRAME[m])[0])
                out[m] = self.seg_axis[s] * self.seg_length[s]
        return out


def body_from_lengths(height: float = 1750.0, **lengths: float) -> BodyShape:
    """Build a :class:`BodyShape` for stature ``height`` (mm).

    Keyword overrides (mm) for any key of :data:`LENGTH_TABLE` (``thigh=430``...);
    clavicle and hip offsets may also be given as full 3-vectors ``l_clavicle_offset``,
    ``l_hip_offset`` etc. (in the parent frame) when a mocap skeleton provides them.
    Widths always come from :data:`WIDTH_TABLE` scaled by ``height``.
    """
    H = float(height)
    vec_keys = {k for k in lengths if k.endswith("_offset")}
    L = {k: v * H for k, v in LENGTH_TABLE.items()}
    for k, v in lengths.items():
        if k in vec_keys:
            continue
        if k not in L:
            raise ValueError(f"unknown body length {k!r}; allowed: {', '.join(LENGTH_TABLE)}")
        L[k] = float(v)
    off = np.zeros((N_FRAMES, 3))
    F = FRAME_INDEX
    off[F["torso"]] = (0, 0, L["pelvis"])
    off[F["head"]] = (0, 0, L["torso"])
    for side, sgn in (("l", 1.0), ("r", -1.0)):
        off[F[f"{side}_clavicle"]] = (0, 0, L["torso"])
        off[F[f"{side}_upper_arm"]] = (0, sgn * L["clavicle"], -L["clavicle_drop"])
        off[F[f"{side}_lower_arm"]] = (0, 0, -L["upper_arm"])
        off[F[f"{side}_hand"]] = (0, 0, -L["lower_arm"])
        off[F[f"{side}_thigh"]] = (0, sgn * L["hip_width"], -L["hip_drop"])
        off[F[f"{side}_shin"]] = (0, 0, -L["thigh"])
        off[F[f"{side}_foot"]] = (0, 0, -L["shin"])
    for k in vec_keys:
        name = k[: -len("_offset")]
        fname = {"l_hip": "l_thigh", "r_hip": "r_thigh", "l_shoulder": "l_upper_arm",
                 "r_shoulder": "r_upper_arm"}.get(name, name)
        if fname not in F:
            raise ValueError(f"unknown offset {k!r}")
        off[F[fname]] = np.asarray(lengths[k], dtype=np.float64)
    axis = np.zeros((N_SEGMENTS, 3))
    u = np.zeros((N_SEGMENTS, 3))
    v = np.zeros((N_SEGMENTS, 3))
    length = np.zeros(N_SEGMENTS)
    radii = np.zeros((N_SEGMENTS, 4))
    for s, name in enumerate(SEGMENTS):
        kind = _seg_kind(name)
        if kind in ("pelvis", "torso", "head"):
            axis[s], u[s], v[s] = _UP, (1, 0, 0), (0, 1, 0)
        elif kind == "foot":
            axis[s], u[s], v[s] = _FWD, (0, 1, 0), (0, 0, 1)
        else:
            axis[s], u[s], v[s] = _DOWN, (1, 0, 0), (0, 1, 0)
        length[s] = L[kind]
        radii[s] = np.asarray(WIDTH_TABLE[kind]) * H
    return BodyShape(offsets=np.ascontiguousarray(off), seg_axis=axis, seg_u=u, seg_v=v,
                     seg_length=length, radii=radii, height=H)


#: the length groups of :data:`LENGTH_TABLE` that each proportion of :func:`proportioned_body` scales
#: (the stature scales every length and every width)
PROPORTION_GROUPS = {
    "leg": ("hip_drop", "thigh", "shin"),
    "trunk": ("pelvis", "torso"),
    "arm": ("upper_arm", "lower_arm", "hand"),
}


def proportioned_body(height: float = 1750.0, leg: float = 1.0, trunk: float = 1.0, arm: float = 1.0,
                      **lengths: float) -> BodyShape:
    """:func:`body_from_lengths` with the table lengths of each group of :data:`PROPORTION_GROUPS`
    multiplied by its factor (``leg=1.1``: hip drop, thigh and shin 10 % longer than the table's for
    stature ``height``); lengths given explicitly (mm) are kept as given."""
    factors = {"leg": float(leg), "trunk": float(trunk), "arm": float(arm)}
    scaled = {}
    for group, keys in PROPORTION_GROUPS.items():
        for k in keys:
            scaled[k] = LENGTH_TABLE[k] * float(height) * factors[group]
    scaled.update(lengths)
    return body_from_lengths(height, **scaled)


def body_lengths(body: "BodyShape") -> dict:
    """The :data:`LENGTH_TABLE` lengths (mm) of a body built by :func:`body_from_lengths` (the left side;
    ``clavicle`` and ``hip_width`` are the lateral offsets), so that
    ``body_from_lengths(body.height, **body_lengths(body))`` rebuilds it."""
    F = FRAME_INDEX
    o = body.offsets
    seg = {n: float(body.seg_length[i]) for i, n in enumerate(SEGMENTS)}
    return {"pelvis": float(o[F["torso"], 2]), "torso": float(o[F["head"], 2]), "head": seg["head"],
            "clavicle": float(o[F["l_upper_arm"], 1]), "clavicle_drop": float(-o[F["l_upper_arm"], 2]),
            "upper_arm": float(-o[F["l_lower_arm"], 2]), "lower_arm": float(-o[F["l_hand"], 2]),
            "hand": seg["l_hand"], "hip_width": float(o[F["l_thigh"], 1]), "hip_drop": float(-o[F["l_thigh"], 2]),
            "thigh": float(-o[F["l_shin"], 2]), "shin": float(-o[F["l_foot"], 2]), "foot": seg["l_foot"],
            "ankle_height": LENGTH_TABLE["ankle_height"] * float(body.height)}


def stature(body: "BodyShape") -> float:
    """Top of the head (mm) of the rest pose standing on the floor (:func:`standing_height` + trunk + head)."""
    F = FRAME_INDEX
    head = float(body.seg_length[SEGMENTS.index("head")])
    return standing_height(body) + float(body.offsets[F["torso"], 2] + body.offsets[F["head"], 2]) + head


def standing_height(body: "BodyShape") -> float:
    """Pelvis height (mm) at which the rest pose's ankles stand ``ankle_height`` above the floor."""
    F = FRAME_INDEX
    drop = -(body.offsets[F["l_thigh"], 2] + body.offsets[F["l_shin"], 2] + body.offsets[F["l_foot"], 2])
    return float(drop + LENGTH_TABLE["ankle_height"] * body.height)


def rest_pose(height_mm: "float | BodyShape | None" = None) -> np.ndarray:
    """The 40-D zero pose, pelvis at ``height_mm`` (or standing on the floor for a BodyShape / the default body)."""
    if height_mm is None:
        height_mm = body_from_lengths()
    if isinstance(height_mm, BodyShape):
        height_mm = standing_height(height_mm)
    x = np.zeros(N_DOF)
    x[ROOT_Z] = float(height_mm)
    return x
