"""Bring your own mocap: BVH files in other studios' conventions retargeted through a user skeleton map.

Each file is written here by hand (:func:`_write_bvh`, not the project's writer) from the synthetic walk
of ``tests/data/make_game22_bvh.py`` (file axes Y up, facing +Z, cm), re-expressed per convention:
a static root with the translation on ``Hips`` and position channels on every joint; a zero pose whose
chains all lie along +X (the joint frames re-expressed by constant rotations ``Q_j``:
``R'_j = Q_pᵀ R_j Q_j``, ``o'_j = Q_pᵀ o_j``); a 15-joint snake_case humanoid; a ``mixamorig:``
skeleton in metres. The ground truth is an independent forward kinematics written here
(``G_j = G_p R_j``, ``p_j = p_p + G_p o_j`` in file axes, then world = 10·S p with S the Y-up/+Z map).
"""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from fasttrack.body.model import MARKERS
from fasttrack.cli import main as cli_main
from fasttrack.errors import InputError
from fasttrack.motion.intake import TakeOptions
from fasttrack.motion.limits import limit_report
from fasttrack.motion.mapping import load_map
from fasttrack.motion.retarget import load_take

ROOT = Path(__file__).resolve().parents[1]
# file (x, y, z) → world: x_w = z_f, y_w = x_f, z_w = y_f (Y up, facing +Z, left +X)
S_FILE = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _gen():
    spec = importlib.util.spec_from_file_location("make_game22_bvh", ROOT / "tests" / "data" / "make_game22_bvh.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


GEN = _gen()


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


_ELEM = {"X": _rx, "Y": _ry, "Z": _rz}


def _euler(order, deg):
    R = np.eye(3)
    for ax in order:
        R = R @ _ELEM[ax](np.radians(deg[ax]))
    return R


class Take:
    """A synthetic take in file axes: joints (name, parent index, offset, end site), local rotations R (F,J,3,3),
    the root's (or translating joint's) positions, and the channel orders."""

    def __init__(self, names, parents, offsets, ends, orders, R, trans, fps):
        self.names, self.parents = list(names), list(parents)
        self.offsets, self.ends = np.array(offsets, float), np.array(ends, float)
        self.orders, self.R, self.trans, self.fps = list(orders), np.array(R), np.array(trans), fps

    def fk(self, trans_joint=0):
        """Independent FK (file axes): positions (F,J,3) and end sites (F,J,3)."""
        F, J = self.R.shape[:2]
        G = np.zeros((F, J, 3, 3))
        p = np.zeros((F, J, 3))
        for j in range(J):
            pa = self.parents[j]
            if pa < 0:
                G[:, j] = self.R[:, j]
                p[:, j] = self.offsets[j] + (self.trans if trans_joint == j else 0.0)
            else:
                G[:, j] = G[:, pa] @ self.R[:, j]
                off = self.trans if trans_joint == j else self.offsets[j]
                p[:, j] = p[:, pa] + np.einsum("fab,...b->fa", G[:, pa], off)
        e = p + np.einsum("fjab,jb->fja", G, self.ends)
        return p, e


def game_take(n=60, fps=30.0, tpose=True) -> Take:
    """The generator's 22-joint walk (frame 0 a T-pose when ``tpose``): rotations from its channel formulas."""
    names = [j[0] for j in GEN.JOINTS]
    parents = [names.index(j[1]) if j[1] else -1 for j in GEN.JOINTS]
    offsets = [j[2] for j in GEN.JOINTS]
    ends = [j[4] if j[4] is not None else (0, 0, 0) for j in GEN.JOINTS]
    orders = [j[3] for j in GEN.JOINTS]
    R, T = [], []
    for k in range(n + (1 if tpose else 0)):
        if tpose and k == 0:
            R.append(np.broadcast_to(np.eye(3), (len(names), 3, 3)))
            T.append((0.0, 95.0, 0.0))
            continue
        t = (k - (1 if tpose else 0)) / fps
        a = GEN.angles(t)
        R.append(np.stack([_euler(orders[j], a[nm]) for j, nm in enumerate(names)]))
        ph = 2 * np.pi * t / GEN.GAIT_S
        T.append((2 * np.sin(ph), 93 + 1.5 * np.cos(2 * ph), 130.0 * t))
    return Take(names, parents, offsets, ends, orders, np.stack(R), np.array(T), fps)


def _write_bvh(path, tk: Take, scale=1.0, pos_joints=(0,), trans_joint=0, static_root=None):
    """A BVH by hand: ``pos_joints`` get 6 channels (position first), the others 3; ``trans_joint``'s
    position channels carry the take's translation, the others' their OFFSET. Lengths × ``scale``.
    ``static_root``: a name for an extra static ROOT above joint 0 (6 constant channels)."""
    kids = {}
    for j, pa in enumerate(tk.parents):
        kids.setdefault(pa, []).append(j)
    out = ["HIERARCHY"]
    order = []
    depth0 = 0
    if static_root:
        out += [f"ROOT {static_root}", "{", "\tOFFSET 0 0 0", "\tCHANNELS 6 Xposition Yposition Zposition "
                "Zrotation Xrotation Yrotation"]
        depth0 = 1

    def emit(j, d):
        order.append(j)
        ind = "\t" * d
        o = tk.offsets[j] * scale
        out.append(f"{ind}{'ROOT' if d == 0 else 'JOINT'} {tk.names[j]}")
        out.append(ind + "{")
        out.append(f"{ind}\tOFFSET {o[0]:.6f} {o[1]:.6f} {o[2]:.6f}")
        rot = " ".join(f"{c}rotation" for c in tk.orders[j])
        pos = "Xposition Yposition Zposition " if j in pos_joints else ""
        out.append(f"{ind}\tCHANNELS {6 if pos else 3} {pos}{rot}")
        for c in kids.get(j, []):
            emit(c, d + 1)
        if np.any(tk.ends[j]) or not kids.get(j):
            e = tk.ends[j] * scale
            out.extend([f"{ind}\tEnd Site", f"{ind}\t{{", f"{ind}\t\tOFFSET {e[0]:.6f} {e[1]:.6f} {e[2]:.6f}", f"{ind}\t}}"])
        out.append(ind + "}")
    emit(0, depth0)
    if static_root:
        out.append("}")
    F = tk.R.shape[0]
    out += ["MOTION", f"Frames: {F}", f"Frame Time: {1 / tk.fps:.10f}"]
    for k in range(F):
        vals = [0.0] * 6 if static_root else []
        for j in order:
            if j in pos_joints:
                vals += list((tk.trans[k] if j == trans_joint else tk.offsets[j]) * scale)
            eul = Rotation.from_matrix(tk.R[k, j]).as_euler(tk.orders[j], degrees=True)
            vals += list(eul)
        out.append(" ".join(f"{v:.8f}" for v in vals))
    Path(path).write_text("\n".join(out) + "\n")


def _world(v_file_units, scale_mm):
    return (v_file_units @ S_FILE.T) * scale_mm


GAME_MAP = """\
name: studio22
mirror: [[Left, Right]]
points:
  pelvis: Hips
  spine_mid: Spine1
  thorax: Neck
  head: Head.end
  l_clavicle: LeftShoulder
  l_shoulder: LeftArm
  l_elbow: LeftForeArm
  l_wrist: LeftHand
  l_hand_end: LeftHand.end
  l_hip: LeftUpLeg
  l_knee: LeftLeg
  l_ankle: LeftFoot
  l_toe: LeftToeBase
  l_toe_end: LeftToeBase.end
frames:
  pelvis: Hips
  torso: Spine2
  head: Head
  l_clavicle: LeftShoulder
  l_upper_arm: LeftArm
  l_lower_arm: LeftForeArm
  l_hand: LeftHand
  l_thigh: LeftUpLeg
  l_shin: LeftLeg
  l_foot: LeftFoot
"""

#: marker → (joint name, end site?) in the 22-joint take
GAME_MARKERS = {"pelvis": ("Hips", False), "thorax": ("Neck", False), "head": ("Head", True)}
for _s, _n in (("l", "Left"), ("r", "Right")):
    GAME_MARKERS.update({f"{_s}_shoulder": (f"{_n}Arm", False), f"{_s}_elbow": (f"{_n}ForeArm", False),
                         f"{_s}_wrist": (f"{_n}Hand", False), f"{_s}_hip": (f"{_n}UpLeg", False),
                         f"{_s}_knee": (f"{_n}Leg", False), f"{_s}_ankle": (f"{_n}Foot", False)})


def _truth(tk: Take, table: dict, scale_mm: float, trans_joint=0, prefix=""):
    p, e = tk.fk(trans_joint)
    idx = {n: j for j, n in enumerate(tk.names)}
    return np.stack([_world((e if end else p)[:, idx[prefix + n]], scale_mm) for n, end in
                     (table[m] for m in MARKERS)], axis=1)


def _check(ret, truth, n_dropped):
    assert ret.residual_mm <= 20.0, ret.residual_mm
    rep = limit_report(ret.poses, ret.body)
    assert rep.share >= 0.99, rep.describe()
    assert ret.markers.shape == truth[n_dropped:].shape
    np.testing.assert_allclose(ret.markers, truth[n_dropped:], atol=1e-3)


def _map(tmp_path, text, name="map.yaml"):
    f = tmp_path / name
    f.write_text(text)
    return f


# --------------------------------------------------------------------------------------------------
# conventions
# --------------------------------------------------------------------------------------------------

def test_yup_cm_static_root_with_translating_hips(tmp_path):
    """A static ``joint_Root`` whose child ``Hips`` moves; position channels on every joint; Y up, cm, 30 fps."""
    tk = game_take()
    f = tmp_path / "studio.bvh"
    _write_bvh(f, tk, pos_joints=tuple(range(len(tk.names))), trans_joint=0, static_root="joint_Root")
    ret = load_take(f, None, options=TakeOptions(skeleton_map=str(_map(tmp_path, GAME_MAP))))
    assert "+y up, +z forward (inferred), cm (10 mm per unit) (inferred)" in ret.notes[0]
    _check(ret, _truth(tk, GAME_MARKERS, 10.0), n_dropped=1)          # the T-pose frame is dropped


def _along_x(tk: Take, seed=3) -> Take:
    """Every chain along +X at zero rotation: Q_j turns e_x onto joint j's main bone, with an arbitrary twist."""
    rng = np.random.default_rng(seed)
    J = len(tk.names)
    main = {}
    for j, pa in enumerate(tk.parents):
        if pa >= 0 and pa not in main:
            main[pa] = tk.offsets[j]
    Q = np.zeros((J, 3, 3))
    for j in range(J):
        d = main.get(j, tk.ends[j] if np.any(tk.ends[j]) else np.array([0.0, 1.0, 0.0]))
        x = d / np.linalg.norm(d)
        h = rng.normal(size=3)
        y = h - (h @ x) * x
        y /= np.linalg.norm(y)
        Q[j] = np.stack([x, y, np.cross(x, y)], axis=1)
    Qp = np.stack([Q[pa] if pa >= 0 else np.eye(3) for pa in tk.parents])
    R = np.swapaxes(Qp, 1, 2)[None] @ tk.R @ Q[None]
    off = np.einsum("jba,jb->ja", Qp, tk.offsets)
    off[0] = tk.offsets[0]
    ends = np.einsum("jba,jb->ja", Q, tk.ends)
    out = Take(tk.names, tk.parents, off, ends, tk.orders, R, tk.trans, tk.fps)
    for j, pa in enumerate(tk.parents):        # the construction: main bones along +X
        if pa >= 0 and np.allclose(tk.offsets[j], main[pa]):
            assert np.allclose(off[j][1:], 0.0, atol=1e-9) and off[j][0] > 0
    return out


def test_zero_pose_along_x_with_a_tpose_frame(tmp_path):
    """Zero rotations lay every chain along +X: the rest pose comes from the file's T-pose frame 0."""
    tk = game_take()
    tx = _along_x(tk)
    f = tmp_path / "alongx.bvh"
    _write_bvh(f, tx)
    np.testing.assert_allclose(tx.fk()[0], tk.fk()[0], atol=1e-9)      # same motion, other joint frames
    ret = load_take(f, None, options=TakeOptions(skeleton_map=str(_map(tmp_path, GAME_MAP))))
    assert "rest pose frame 0" in ret.notes[0] and "+y up, +z forward" in ret.notes[0]
    _check(ret, _truth(tk, GAME_MARKERS, 10.0), n_dropped=1)


def test_zero_pose_along_x_with_rest_pose_frame_n(tmp_path):
    """No T-pose frame: ``rest_pose: frame 7`` (a walking frame) in the map gives the reference pose."""
    tk = game_take(tpose=False)
    tx = _along_x(tk, seed=5)
    f = tmp_path / "alongx_walk.bvh"
    _write_bvh(f, tx)
    m = _map(tmp_path, GAME_MAP + "rest_pose: frame 7\n")
    ret = load_take(f, None, options=TakeOptions(skeleton_map=str(m)))
    assert "rest pose frame 7" in ret.notes[0]
    _check(ret, _truth(tk, GAME_MARKERS, 10.0), n_dropped=0)
    # without a standing reference and with the inference left to the zero pose, it would lie down:
    # auto finds the first standing frame instead (same result within the tolerance)
    ret2 = load_take(f, None, options=TakeOptions(skeleton_map=str(_map(tmp_path, GAME_MAP, "m2.yaml"))))
    assert "rest pose frame 0" in ret2.notes[0]
    _check(ret2, _truth(tk, GAME_MARKERS, 10.0), n_dropped=0)


HUMANOID = [  # name, parent, offset (cm, file axes: Y up, +Z forward, left +X), order, end site
    ("root", None, (0, 0, 0), "ZXY", None),
    ("chest", "root", (0, 22, -1), "XYZ", None),
    ("neck", "chest", (0, 30, 0), "XYZ", (0, 27, 1)),
    ("right_shoulder", "chest", (-17, 27, 0), "ZXY", None),
    ("right_elbow", "right_shoulder", (-28, 0, 0), "ZXY", None),
    ("right_wrist", "right_elbow", (-25, 0, 0), "ZXY", (-18, 0, 0)),
    ("left_shoulder", "chest", (17, 27, 0), "ZXY", None),
    ("left_elbow", "left_shoulder", (28, 0, 0), "ZXY", None),
    ("left_wrist", "left_elbow", (25, 0, 0), "ZXY", (18, 0, 0)),
    ("right_hip", "root", (-9, -6, 0), "XYZ", None),
    ("right_knee", "right_hip", (0, -43, 0), "XYZ", None),
    ("right_ankle", "right_knee", (0, -42, 0), "XYZ", (0, -7, 20)),
    ("left_hip", "root", (9, -6, 0), "XYZ", None),
    ("left_knee", "left_hip", (0, -43, 0), "XYZ", None),
    ("left_ankle", "left_knee", (0, -42, 0), "XYZ", (0, -7, 20)),
]
#: humanoid joint → the generator joint whose angles it plays
HUMANOID_ANGLES = {"root": "Hips", "chest": "Spine", "neck": "Neck"}
for _s, _n in (("left", "Left"), ("right", "Right")):
    HUMANOID_ANGLES.update({f"{_s}_shoulder": f"{_n}Arm", f"{_s}_elbow": f"{_n}ForeArm", f"{_s}_wrist": f"{_n}Hand",
                            f"{_s}_hip": f"{_n}UpLeg", f"{_s}_knee": f"{_n}Leg", f"{_s}_ankle": f"{_n}Foot"})

HUMANOID_MAP = """\
name: humanoid15
mirror: [[left_, right_]]
points:
  pelvis: root
  spine_mid: chest
  thorax: neck
  head: neck.end
  l_clavicle: neck
  l_shoulder: left_shoulder
  l_elbow: left_elbow
  l_wrist: left_wrist
  l_hand_end: left_wrist.end
  l_hip: left_hip
  l_knee: left_knee
  l_ankle: left_ankle
  l_toe: {joint: left_ankle, toward: end, at: 0.6}
  l_toe_end: left_ankle.end
frames:
  pelvis: root
  torso: chest
  head: neck
  l_clavicle: chest
  l_upper_arm: left_shoulder
  l_lower_arm: left_elbow
  l_hand: left_wrist
  l_thigh: left_hip
  l_shin: left_knee
  l_foot: left_ankle
"""


def test_snake_case_15_joint_humanoid(tmp_path):
    """A 15-joint physics humanoid (no clavicles, toes or head joint), cm, 120 fps; the toe point is 60 %
    of the way to the ankle's end site (a virtual point)."""
    names = [h[0] for h in HUMANOID]
    fps, n = 120.0, 240
    R, T = [], []
    for k in range(n):
        t = k / fps
        a = GEN.angles(t)
        R.append(np.stack([_euler(h[3], a[HUMANOID_ANGLES[h[0]]]) for h in HUMANOID]))
        ph = 2 * np.pi * t / GEN.GAIT_S
        T.append((2 * np.sin(ph), 93 + 1.5 * np.cos(2 * ph), 130.0 * t))
    tk = Take(names, [names.index(h[1]) if h[1] else -1 for h in HUMANOID], [h[2] for h in HUMANOID],
              [h[4] or (0, 0, 0) for h in HUMANOID], [h[3] for h in HUMANOID], np.stack(R), np.array(T), fps)
    f = tmp_path / "humanoid.bvh"
    _write_bvh(f, tk)
    # without a map: one line naming the fix
    with pytest.raises(InputError, match=r"humanoid.bvh: unknown skeleton family .*write a skeleton map"):
        load_take(f, None)
    ret = load_take(f, None, options=TakeOptions(skeleton_map=str(_map(tmp_path, HUMANOID_MAP))))
    assert ret.fps == 120.0
    table = {"pelvis": ("root", False), "thorax": ("neck", False), "head": ("neck", True)}
    for s in ("l", "r"):
        side = "left" if s == "l" else "right"
        table.update({f"{s}_{m}": (f"{side}_{j}", False) for m, j in
                      (("shoulder", "shoulder"), ("elbow", "elbow"), ("wrist", "wrist"), ("hip", "hip"),
                       ("knee", "knee"), ("ankle", "ankle"))})
    _check(ret, _truth(tk, table, 10.0), n_dropped=0)
    # the virtual toe point, by the independent FK: p_ankle + G_ankle · 0.6 · end
    from fasttrack.motion.intake import read_take
    clip, _ = read_take(f, options=TakeOptions(skeleton_map=str(tmp_path / "map.yaml")))
    j = clip.skeleton.names.index("l_toe@left_ankle")
    p, e = tk.fk()
    a = names.index("left_ankle")
    toe = p[:, a] + 0.6 * (e[:, a] - p[:, a])
    np.testing.assert_allclose(clip.joint_positions()[:, j], _world(toe, 10.0), atol=1e-3)


MIXAMO_MAP = GAME_MAP.replace("name: studio22", "name: mixamo").replace("head: Head.end", "head: HeadTop_End") \
    .replace("l_toe_end: LeftToeBase.end", "l_toe_end: LeftToe_End")


def test_mixamo_prefixed_skeleton_in_metres(tmp_path):
    """``mixamorig:`` names (the prefix is dropped when matching), end joints HeadTop_End / LeftToe_End, metres."""
    tk = game_take()
    names = ["mixamorig:" + n for n in tk.names]
    extra = {"Head": "HeadTop_End", "LeftToeBase": "LeftToe_End", "RightToeBase": "RightToe_End"}
    parents, offsets, ends, orders = list(tk.parents), list(tk.offsets), list(tk.ends), list(tk.orders)
    for base, nm in extra.items():
        j = tk.names.index(base)
        names.append("mixamorig:" + nm)
        parents.append(j)
        offsets.append(tk.ends[j])
        ends.append(np.array([0.0, 2.0, 0.0]) if nm == "HeadTop_End" else np.array([0.0, 0.0, 2.0]))
        orders.append("ZXY")
        ends[j] = np.zeros(3)
    F = tk.R.shape[0]
    R = np.concatenate([tk.R, np.broadcast_to(np.eye(3), (F, len(extra), 3, 3))], axis=1)
    mx = Take(names, parents, offsets, ends, orders, R, tk.trans, tk.fps)
    f = tmp_path / "mixamo.bvh"
    _write_bvh(f, mx, scale=0.01)
    ret = load_take(f, None, options=TakeOptions(skeleton_map=str(_map(tmp_path, MIXAMO_MAP))))
    assert "m (1000 mm per unit) (inferred)" in ret.notes[0]
    table = dict(GAME_MARKERS, head=("HeadTop_End", False))
    _check(ret, _truth(mx, table, 10.0, prefix="mixamorig:"), n_dropped=1)


# --------------------------------------------------------------------------------------------------
# maps, overrides and checks
# --------------------------------------------------------------------------------------------------

def test_shipped_maps_are_the_families():
    from fasttrack.motion.families import FAMILIES
    assert set(FAMILIES) == {"cmu", "game22"}
    m = load_map("cmu")
    assert m.points["r_wrist"][0].joint == "RightHand" and m.points["r_wrist"][1].joint == "rwrist"
    assert m.points["head"][0].where == "end"


def test_map_errors_name_the_entry(tmp_path):
    tk = game_take(n=10)
    f = tmp_path / "g.bvh"
    _write_bvh(f, tk)
    missing = _map(tmp_path, GAME_MAP.replace("  l_knee: LeftLeg\n", ""), "missing.yaml")
    with pytest.raises(InputError, match=r"missing.yaml: points.l_knee: missing"):
        load_map(missing)
    wrong = _map(tmp_path, GAME_MAP.replace("l_elbow: LeftForeArm", "l_elbow: LeftForArm"), "wrong.yaml")
    with pytest.raises(InputError, match=r"g.bvh: skeleton map .*wrong.yaml: points.l_elbow: none of the joints "
                                         r"LeftForArm is in the file \(joints: Hips, Spine"):
        load_take(f, None, options=TakeOptions(skeleton_map=str(wrong)))
    with pytest.raises(InputError, match=r"no such skeleton map"):
        load_map(tmp_path / "nope.yaml")


def test_axes_and_units_overrides_are_checked(tmp_path):
    tk = game_take(n=10)
    f = tmp_path / "g.bvh"
    _write_bvh(f, tk)
    m = str(_map(tmp_path, GAME_MAP))
    # forcing a wrong unit: the note says the subject is 17 m tall; inference alone would refuse a 6 m body
    ret = load_take(f, None, options=TakeOptions(skeleton_map=m, units="100"))
    assert any("17." in n and "a person is 1.2-2.2 m" in n for n in ret.notes)
    # the wrong up axis lays the subject down: the unit inferred from that pose is refused ...
    lying = dict(skeleton_map=m, up="+z", forward="+y", rest_pose="skeleton")
    with pytest.raises(InputError, match=r"g.bvh: .* makes the subject 1.1\d m tall .*: set units"):
        load_take(f, None, options=TakeOptions(**lying))
    # ... and with the unit given too, a note says the pose does not stand
    notes = load_take(f, None, options=TakeOptions(**lying, units="cm")).notes
    assert any(n.startswith("g.bvh: rest pose skeleton: ") for n in notes), notes
    # inference from a zero pose that does not stand: refused, naming the options
    tx = _along_x(game_take(n=10, tpose=False))
    fx = tmp_path / "x.bvh"
    _write_bvh(fx, tx)
    with pytest.raises(InputError, match=r"x.bvh: rest pose skeleton: .*: give up: and forward:, or rest_pose: frame N"):
        load_take(fx, None, options=TakeOptions(skeleton_map=m, rest_pose="skeleton"))
    ok = load_take(f, None, options=TakeOptions(skeleton_map=m, up="+y", forward="+z", units="cm"))
    assert "(given)" in ok.notes[0]


def test_retarget_command_with_a_map(tmp_path, capsys):
    tk = game_take()
    f = tmp_path / "humanish.bvh"
    _write_bvh(f, tk, pos_joints=tuple(range(len(tk.names))), static_root="joint_Root")
    m = _map(tmp_path, GAME_MAP)
    assert cli_main(["retarget", str(f), "--map", str(m), "-v", "--units", "cm"]) == 0
    out = capsys.readouterr().out.splitlines()
    row = out[1].split()
    assert row[0] == "humanish.bvh" and float(row[3]) <= 20.0 and row[5] == "1.000"
    assert "map studio22: +y up, +z forward (inferred), cm (10 mm per unit) (given)" in out[2]
