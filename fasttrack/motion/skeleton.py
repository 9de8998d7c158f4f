"""Mocap skeletons and clips in one convention, whatever file they came from (DESIGN §4).

Notation and conventions
------------------------
* World: Z up, millimetres, right-handed. Readers map a file's axes with a proper signed
  permutation ``S`` (rows: the file's forward, left and up axes), so a Y-up file facing +Z
  (BVH/ASF custom) becomes ``(x, y, z)_file → (z, x, y)_world`` and faces world +X.
* A skeleton is a tree of J joints, ``parents[j] < j``. Its *rest pose* has every local rotation
  equal to the identity, so every joint frame is aligned with the world axes at rest (BVH
  semantics; ASF bones are converted to it, see :mod:`fasttrack.motion.asf_amc`).
* Per frame, the local rotation ``R_j`` of joint j is relative to its parent; forward kinematics::

      G_0 = R_0,            p_0 = root_translation + offsets[0]
      G_j = G_p · R_j,      p_j = p_p + G_p · offsets[j]          (p = parents[j])
      end site of j:        p_j + G_j · end_sites[j]

* Euler angles: an axis string ``"ZYX"`` means ``R = Rz(a1) · Ry(a2) · Rx(a3)`` with the
  angles in the string's order (BVH channel semantics); ``Rx(θ)`` turns +y towards +z etc.
* Quaternions are ``(w, x, y, z)``.

Contents: rotation helpers (elementary rotations, Euler ↔ matrix, quaternions, slerp),
:class:`Skeleton`, :class:`Clip`, :func:`read_mocap` (dispatch on the suffix), leading T-pose
detection (:func:`leading_tpose_frames`) and :func:`resample` (re-exported from
:mod:`fasttrack.motion.resample`).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError

#: millimetres per inch; the CMU/Acclaim length unit is 1/0.45 inch
MM_PER_INCH = 25.4
CMU_UNIT_MM = MM_PER_INCH / 0.45

# --------------------------------------------------------------------------------------------------
# rotation helpers
# --------------------------------------------------------------------------------------------------

_AXIS = {"x": 0, "y": 1, "z": 2}


def rot_axis(axis: int, theta) -> np.ndarray:
    """Elementary right-handed rotations (..., 3, 3) about x (0), y (1) or z (2) by ``theta`` (...)."""
    theta = np.asarray(theta, dtype=np.float64)
    c, s = np.cos(theta), np.sin(theta)
    out = np.zeros(theta.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out[..., axis, axis] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., i, j] = -s
    out[..., j, i] = s
    return out


def axes_indices(axes: str) -> tuple[int, ...]:
    """``"ZYX"`` → (2, 1, 0)."""
    return tuple(_AXIS[a] for a in axes.lower())


def euler_to_matrix(angles, axes: str) -> np.ndarray:
    """``R = R_{a1}(θ1) · R_{a2}(θ2) · …`` for ``angles`` (..., n) radians and an axis string of length n."""
    angles = np.asarray(angles, dtype=np.float64)
    idx = axes_indices(axes)
    R = np.broadcast_to(np.eye(3), angles.shape[:-1] + (3, 3)).copy()
    for k, a in enumerate(idx):
        R = R @ rot_axis(a, angles[..., k])
    return R


def matrix_to_euler(R, axes: str) -> tuple[np.ndarray, np.ndarray]:
    """Both Tait–Bryan decompositions of ``R = R_i(a) R_j(b) R_k(c)`` (distinct axes i, j, k).

    Returns (principal (..., 3) with ``|b| ≤ π/2``, alternative ``(a+π, π−b, c+π)`` wrapped to (−π, π]).
    With ``ε`` the parity of (i, j, k): ``sin b = ε R[i,k]``, ``a = atan2(−ε R[j,k], R[k,k])``,
    ``c = atan2(−ε R[i,j], R[i,i])``. At gimbal lock (cos b = 0) c is set to 0.
    """
    R = np.asarray(R, dtype=np.float64)
    i, j, k = axes_indices(axes)
    if len({i, j, k}) != 3:
        raise ValueError(f"matrix_to_euler: axes {axes!r} must be three distinct axes")
    eps = 1.0 if (i, j, k) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0
    sb = np.clip(eps * R[..., i, k], -1.0, 1.0)
    b = np.arcsin(sb)
    cb = np.sqrt(np.maximum(0.0, 1.0 - sb * sb))
    lock = cb < 1e-9
    a = np.arctan2(-eps * R[..., j, k], R[..., k, k])
    c = np.arctan2(-eps * R[..., i, j], R[..., i, i])
    if np.any(lock):
        # c := 0, then R · R_j(b)ᵀ = R_i(a): read a off that elementary rotation
        M = R[lock] @ np.swapaxes(rot_axis(j, b[lock]), -1, -2)
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        a = a.copy()
        c = c.copy()
        a[lock] = np.arctan2(M[..., i2, i1], M[..., i1, i1])
        c[lock] = 0.0
    prin = np.stack([a, b, c], axis=-1)
    alt = np.stack([wrap(a + np.pi), wrap(np.pi - b), wrap(c + np.pi)], axis=-1)
    return prin, alt


def wrap(x):
    """Angle(s) wrapped to (−π, π]."""
    return np.pi - np.mod(np.pi - np.asarray(x, dtype=np.float64), 2.0 * np.pi)


def matrix_to_quat(R) -> np.ndarray:
    """Unit quaternions (..., 4) ``(w, x, y, z)`` of rotation matrices (..., 3, 3) (Shepperd's method)."""
    R = np.asarray(R, dtype=np.float64)
    m = R.reshape(-1, 3, 3)
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    cand = np.stack([tr, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    best = np.argmax(cand, axis=1)
    q = np.empty((m.shape[0], 4))
    for case in range(4):
        sel = best == case
        if not np.any(sel):
            continue
        s = m[sel]
        if case == 0:
            r = np.sqrt(1.0 + tr[sel]) * 2.0
            q[sel] = np.stack([0.25 * r, (s[:, 2, 1] - s[:, 1, 2]) / r, (s[:, 0, 2] - s[:, 2, 0]) / r,
                               (s[:, 1, 0] - s[:, 0, 1]) / r], axis=1)
        else:
            i = case - 1
            j, k = (i + 1) % 3, (i + 2) % 3
            r = np.sqrt(np.maximum(1.0 + s[:, i, i] - s[:, j, j] - s[:, k, k], 1e-300)) * 2.0
            qq = np.empty((s.shape[0], 4))
            qq[:, 0] = (s[:, k, j] - s[:, j, k]) / r
            qq[:, 1 + i] = 0.25 * r
            qq[:, 1 + j] = (s[:, j, i] + s[:, i, j]) / r
            qq[:, 1 + k] = (s[:, k, i] + s[:, i, k]) / r
            q[sel] = qq
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q.reshape(R.shape[:-2] + (4,))


def quat_to_matrix(q) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of quaternions (..., 4) ``(w, x, y, z)`` (normalised first)."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - w * z)
    out[..., 0, 2] = 2 * (x * z + w * y)
    out[..., 1, 0] = 2 * (x * y + w * z)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - w * x)
    out[..., 2, 0] = 2 * (x * z - w * y)
    out[..., 2, 1] = 2 * (y * z + w * x)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def slerp(q0, q1, u) -> np.ndarray:
    """Spherical linear interpolation ``q0 (q0⁻¹ q1)^u`` of unit quaternions (..., 4), u (...) in [0, 1].

    Takes the short way (q1 is negated where q0·q1 < 0); falls back to normalised lerp when the
    two are closer than 1e-8 rad.
    """
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)[..., None]
    d = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(d < 0, -q1, q1)
    d = np.abs(d)
    om = np.arccos(np.clip(d, -1.0, 1.0))
    so = np.sin(om)
    small = so < 1e-8
    safe = np.where(small, 1.0, so)
    w0 = np.where(small, 1.0 - u, np.sin((1.0 - u) * om) / safe)
    w1 = np.where(small, u, np.sin(u * om) / safe)
    q = w0 * q0 + w1 * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def rotation_angle(R) -> np.ndarray:
    """Angle (radians) of rotation matrices (..., 3, 3): ``acos((tr R − 1)/2)``."""
    R = np.asarray(R)
    return np.arccos(np.clip((np.trace(R, axis1=-2, axis2=-1) - 1.0) * 0.5, -1.0, 1.0))


def axes_matrix(forward: str, up: str) -> np.ndarray:
    """The proper signed permutation S (rows forward, left = up × forward, up) for axes like ``"+z"``, ``"y"``."""
    def vec(s):
        s = s.strip().lower()
        sign = -1.0 if s.startswith("-") else 1.0
        a = s.lstrip("+-")
        if a not in _AXIS:
            raise InputError(f"axis {s!r}: expected one of x, y, z with an optional sign (e.g. '-z')")
        v = np.zeros(3)
        v[_AXIS[a]] = sign
        return v
    f, u = vec(forward), vec(up)
    if abs(f @ u) > 0.5:
        raise InputError(f"axes: forward {forward!r} and up {up!r} must be different axes")
    left = np.cross(u, f)
    return np.stack([f, left, u])


def dominant_axis(v) -> str:
    """The signed coordinate axis (``"+y"``, ``"-z"``...) closest to vector ``v``."""
    v = np.asarray(v, dtype=np.float64)
    a = int(np.argmax(np.abs(v)))
    return ("+" if v[a] >= 0 else "-") + "xyz"[a]


# --------------------------------------------------------------------------------------------------
# skeleton and clip
# --------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Skeleton:
    """A joint tree at rest: names, parents (parent < child), offsets and end sites (mm, Z-up world axes)."""
    names: tuple[str, ...]
    parents: np.ndarray      # (J,) int64, -1 for the root
    offsets: np.ndarray      # (J, 3) mm, rest offset of each joint in its parent's frame
    end_sites: np.ndarray    # (J, 3) mm offset of the joint's end site (zeros if none)
    family: str              # "cmu", "game22", a user map's name or "" (unknown names: retargeting refuses it)
    mapping: object = None   # a user's SkeletonMap (fasttrack.motion.mapping); None: the family's shipped map

    def __post_init__(self):
        J = len(self.names)
        par = np.asarray(self.parents, dtype=np.int64)
        if par.shape != (J,) or par[0] != -1 or np.any(par[1:] < 0) or np.any(par[1:] >= np.arange(1, J)):
            raise ValueError("Skeleton: parents must be (J,), -1 for joint 0 and parent < child for the others")
        object.__setattr__(self, "parents", par)
        object.__setattr__(self, "offsets", np.ascontiguousarray(self.offsets, dtype=np.float64).reshape(J, 3))
        object.__setattr__(self, "end_sites", np.ascontiguousarray(self.end_sites, dtype=np.float64).reshape(J, 3))

    @property
    def n_joints(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Index of joint ``name`` (exact name as in the file)."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(name) from None

    def children(self, j: int) -> list[int]:
        return [int(c) for c in np.flatnonzero(self.parents == j)]

    def rest_positions(self) -> np.ndarray:
        """Joint positions (J, 3) at rest with the root at ``offsets[0]``."""
        p = np.zeros((self.n_joints, 3))
        for j in range(self.n_joints):
            pa = self.parents[j]
            p[j] = self.offsets[j] + (p[pa] if pa >= 0 else 0.0)
        return p


@dataclass(frozen=True)
class Clip:
    """A mocap take: per-frame local joint rotations and the root translation (see the module notation)."""
    skeleton: Skeleton
    fps: float
    rotations: np.ndarray         # (F, J, 3, 3)
    root_translation: np.ndarray  # (F, 3) mm
    source: str
    #: (F, J, 3) mm per-frame offsets replacing ``skeleton.offsets`` (joints that translate: a moving
    #: child of a static root); None when only the root moves. Row 0 (the root) is not used.
    joint_offsets: np.ndarray | None = None
    info: str = ""                # what the reader inferred (axes, unit), for messages

    def __post_init__(self):
        R = np.ascontiguousarray(self.rotations, dtype=np.float64)
        t = np.ascontiguousarray(self.root_translation, dtype=np.float64)
        J = self.skeleton.n_joints
        if R.ndim != 4 or R.shape[1:] != (J, 3, 3) or t.shape != (R.shape[0], 3):
            raise ValueError(f"Clip: rotations must be (F,{J},3,3) and root_translation (F,3); "
                             f"got {R.shape} and {t.shape}")
        object.__setattr__(self, "rotations", R)
        object.__setattr__(self, "root_translation", t)
        object.__setattr__(self, "fps", float(self.fps))
        if self.joint_offsets is not None:
            o = np.ascontiguousarray(self.joint_offsets, dtype=np.float64)
            if o.shape != (R.shape[0], J, 3):
                raise ValueError(f"Clip: joint_offsets must be (F,{J},3); got {o.shape}")
            object.__setattr__(self, "joint_offsets", o)

    @property
    def n_frames(self) -> int:
        return self.rotations.shape[0]

    @property
    def name(self) -> str:
        return Path(self.source).stem

    def global_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """World rotations G (F,J,3,3) and joint positions p (F,J,3): ``G_j = G_p R_j``, ``p_j = p_p + G_p o_j``
        (``o_j`` per frame where :attr:`joint_offsets` is given)."""
        sk = self.skeleton
        F, J = self.rotations.shape[:2]
        G = np.empty((F, J, 3, 3))
        p = np.empty((F, J, 3))
        jo = self.joint_offsets
        for j in range(J):
            pa = sk.parents[j]
            if pa < 0:
                G[:, j] = self.rotations[:, j]
                p[:, j] = self.root_translation + sk.offsets[j]
            else:
                G[:, j] = G[:, pa] @ self.rotations[:, j]
                if jo is None:
                    p[:, j] = p[:, pa] + G[:, pa] @ sk.offsets[j]
                else:
                    p[:, j] = p[:, pa] + np.einsum("fab,fb->fa", G[:, pa], jo[:, j])
        return G, p

    def joint_positions(self) -> np.ndarray:
        """Joint positions (F, J, 3), mm, Z up."""
        return self.global_transforms()[1]

    def end_positions(self, G=None, p=None) -> np.ndarray:
        """End-site positions (F, J, 3): ``p_j + G_j · end_sites[j]`` (equals p_j where there is none)."""
        if G is None or p is None:
            G, p = self.global_transforms()
        return p + np.einsum("fjab,jb->fja", G, self.skeleton.end_sites)

    def frames(self, start: int = 0, stop: int | None = None, step: int = 1) -> "Clip":
        """The clip restricted to frames ``start:stop:step`` (fps divided by ``step``)."""
        sl = slice(start, stop, step)
        jo = None if self.joint_offsets is None else self.joint_offsets[sl]
        return dataclasses.replace(self, rotations=self.rotations[sl], root_translation=self.root_translation[sl],
                                   fps=self.fps / step, joint_offsets=jo)


# --------------------------------------------------------------------------------------------------
# reading
# --------------------------------------------------------------------------------------------------

def read_mocap(path, skeleton=None, drop_tpose: bool = True, **options) -> Clip:
    """Read a ``.bvh`` or an ``.amc`` (with its ``.asf`` ``skeleton``) into a Z-up, millimetre :class:`Clip`.

    ``skeleton`` is the ASF for AMC files; when None, ``<subject>.asf`` (the part of the AMC name
    before ``_``) or a single ``*.asf`` is looked up in the AMC's folder and its parents (two levels).
    ``drop_tpose`` drops the leading T-pose frames (:func:`leading_tpose_frames`).
    ``options`` go to the reader (``units_mm``, ``up``, ``forward``; ``fps`` for AMC, which does
    not store its rate).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such mocap file (check the path)")
    suffix = path.suffix.lower()
    if suffix == ".bvh":
        if skeleton is not None:
            raise InputError(f"{path}: a BVH file carries its own skeleton; drop the skeleton argument")
        # cycle: the readers import this module's types
        from .bvh import read_bvh
        clip = read_bvh(path, **options)
    elif suffix == ".amc":
        # cycle: the readers import this module's types
        from .asf_amc import find_asf, read_amc, read_asf
        asf = Path(skeleton) if skeleton is not None else find_asf(path)
        clip = read_amc(path, read_asf(asf, **{k: v for k, v in options.items() if k in ("units_mm", "up", "forward")}),
                        **{k: v for k, v in options.items() if k == "fps"})
    else:
        raise InputError(f"{path}: unknown mocap format {path.suffix!r} (expected .bvh or .amc)")
    if clip.n_frames == 0:
        raise InputError(f"{path}: no motion frames (the file holds a skeleton only)")
    if drop_tpose:
        clip = drop_leading_tpose(clip)
    return clip


def resample(clip: Clip, fps: float) -> Clip:
    """See :func:`fasttrack.motion.resample.resample`."""
    # cycle: resample imports this module's types
    from .resample import resample as _resample
    return _resample(clip, fps)


# --------------------------------------------------------------------------------------------------
# leading T-pose
# --------------------------------------------------------------------------------------------------

#: a frame counts as T-pose-like when both upper arms are within this many degrees of horizontal
TPOSE_ARM_DEG = 25.0
#: ... or (skeletons without a known family) when the mean local rotation from rest is below this (degrees)
TPOSE_REST_DEG = 10.0
#: at most this many seconds of leading frames are considered
TPOSE_MAX_SECONDS = 0.5
#: the jump from the last T-pose frame to the next must exceed this many times the median
#: per-frame joint displacement of the motion that follows, and this many mm
TPOSE_JUMP_RATIO = 6.0
TPOSE_JUMP_MM = 20.0


def _tpose_like(clip: Clip, p: np.ndarray) -> np.ndarray:
    # cycle: families -> mapping imports this module
    from .families import resolve_points
    sk = clip.skeleton
    if sk.family:
        pts = resolve_points(sk, ("l_shoulder", "l_elbow", "r_shoulder", "r_elbow"), clip.source)
        ok = np.ones(p.shape[0], dtype=bool)
        for side in ("l", "r"):
            v = p[:, pts[f"{side}_elbow"][0]] - p[:, pts[f"{side}_shoulder"][0]]
            elev = np.degrees(np.arcsin(np.clip(v[:, 2] / np.maximum(np.linalg.norm(v, axis=1), 1e-9), -1, 1)))
            ok &= np.abs(elev) < TPOSE_ARM_DEG
        return ok
    ang = rotation_angle(clip.rotations[:, 1:]) if sk.n_joints > 1 else np.zeros((p.shape[0], 1))
    return np.degrees(ang.mean(axis=1)) < TPOSE_REST_DEG


def leading_tpose_frames(clip: Clip) -> int:
    """Number of leading T-pose frames: a run of T-pose-like frames from frame 0 followed by a jump.

    T-pose-like: both upper arms within :data:`TPOSE_ARM_DEG` of horizontal (skeletons of a known
    family), else the pose within :data:`TPOSE_REST_DEG` of the rest pose. The run counts only when
    the pelvis-relative joint displacement from its last frame to the next exceeds
    :data:`TPOSE_JUMP_RATIO` × the median per-frame displacement of the following motion (and
    :data:`TPOSE_JUMP_MM`): a take that starts with arms raised and moves on smoothly keeps its frames.
    """
    F = clip.n_frames
    kmax = min(F - 2, int(np.ceil(TPOSE_MAX_SECONDS * clip.fps)))
    if kmax < 1:
        return 0
    _, p = clip.global_transforms()
    like = _tpose_like(clip, p[: kmax + 1])
    n = 0
    while n < kmax and like[n]:
        n += 1
    if n == 0:
        return 0
    base = 0
    if clip.skeleton.family:            # the pelvis, not a static root above it
        # cycle: families -> mapping imports this module
        from .families import resolve_points
        base = resolve_points(clip.skeleton, ("pelvis",), clip.source)["pelvis"][0]
    q = p - p[:, base:base + 1]         # pelvis-relative joint positions
    disp = np.linalg.norm(q[1:] - q[:-1], axis=2).mean(axis=1)   # (F-1,) mean joint displacement
    after = disp[n: n + max(int(clip.fps), 10)]
    if after.size == 0:
        return 0
    jump = disp[n - 1]
    if jump > TPOSE_JUMP_MM and jump > TPOSE_JUMP_RATIO * max(float(np.median(after)), 1e-6):
        return n
    return 0


def drop_leading_tpose(clip: Clip) -> Clip:
    """The clip without its leading T-pose frames (:func:`leading_tpose_frames`)."""
    n = leading_tpose_frames(clip)
    return clip.frames(n) if n else clip
