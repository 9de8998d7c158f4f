"""Writes tests/data/game22_walk.bvh: a 22-joint game-style skeleton (cm, Y up, facing +Z) doing a
synthetic walk, with ZXY (root, arms) and XYZ (spine, legs) channel orders.

Frame 0 is a T-pose (all rotations zero, arms horizontal); frames 1..60 walk at 30 fps. Knees and
elbows are pure hinges (one non-zero channel each: LeftLeg Xrotation = knee flexion, LeftForeArm
Yrotation = -flexion for the left arm, +flexion for the right), so their retargeted angles are known
exactly. Written from plain formulas, independently of fasttrack's BVH writer.
Run: python tests/data/make_game22_bvh.py
"""
from pathlib import Path

import numpy as np

FPS = 30.0
N = 60
GAIT_S = 1.1

# name, parent, offset (cm), channel order ('' = 3 rotations in this order), end site
JOINTS = [
    ("Hips", None, (0, 0, 0), "ZXY", None),
    ("Spine", "Hips", (0, 10, -1), "XYZ", None),
    ("Spine1", "Spine", (0, 12, 0), "XYZ", None),
    ("Spine2", "Spine1", (0, 12, 1), "XYZ", None),
    ("Neck", "Spine2", (0, 15, 0), "XYZ", None),
    ("Head", "Neck", (0, 9, 1), "XYZ", (0, 18, 1)),
]
for side, sx in (("Left", 1), ("Right", -1)):
    JOINTS += [
        (f"{side}Shoulder", "Spine2", (sx * 4, 12, 0), "ZXY", None),
        (f"{side}Arm", f"{side}Shoulder", (sx * 13, 0, 0), "ZXY", None),
        (f"{side}ForeArm", f"{side}Arm", (sx * 28, 0, 0), "ZXY", None),
        (f"{side}Hand", f"{side}ForeArm", (sx * 25, 0, 0), "ZXY", (sx * 18, 0, 0)),
    ]
for side, sx in (("Left", 1), ("Right", -1)):
    JOINTS += [
        (f"{side}UpLeg", "Hips", (sx * 9, -6, 0), "XYZ", None),
        (f"{side}Leg", f"{side}UpLeg", (0, -43, 0), "XYZ", None),
        (f"{side}Foot", f"{side}Leg", (0, -42, 0), "XYZ", None),
        (f"{side}ToeBase", f"{side}Foot", (0, -7, 13), "XYZ", (0, 0, 7)),
    ]
assert len(JOINTS) == 22


def angles(t):
    """Channel angles (degrees) per joint at time t (s): dict name -> {axis: value}."""
    ph = 2 * np.pi * t / GAIT_S
    a = {"Hips": {"Z": 2 * np.sin(ph), "X": 3.0, "Y": 5 * np.sin(ph)},
         "Spine": {"X": 4 + 2 * np.sin(2 * ph), "Y": -4 * np.sin(ph), "Z": 1.5 * np.sin(ph)},
         "Spine1": {"X": 2 + np.sin(2 * ph), "Y": -2 * np.sin(ph), "Z": np.sin(ph)},
         "Spine2": {"X": 1.0, "Y": -np.sin(ph), "Z": 0.5 * np.sin(ph)},
         "Neck": {"X": -3.0, "Y": 0.0, "Z": 0.0},
         "Head": {"X": 2 * np.sin(2 * ph), "Y": 3 * np.sin(ph), "Z": 1.0}}
    for side, sx, off in (("Left", 1, 0.0), ("Right", -1, np.pi)):
        p = ph + off
        a[f"{side}Shoulder"] = {"Z": -sx * 5.0, "X": 0.0, "Y": sx * 2 * np.sin(p)}
        a[f"{side}Arm"] = {"Z": -sx * 75.0, "X": sx * 10 * np.sin(p), "Y": sx * 20 * np.sin(p)}
        a[f"{side}ForeArm"] = {"Z": 0.0, "X": 0.0, "Y": -sx * (30 + 8 * (1 + np.sin(p)))}
        a[f"{side}Hand"] = {"Z": 10 * np.sin(p), "X": 5.0, "Y": sx * 5.0}
    for side, sx, off in (("Left", 1, 0.0), ("Right", -1, np.pi)):
        p = ph + off
        a[f"{side}UpLeg"] = {"X": -25 * np.sin(p), "Y": sx * 3 * np.sin(p), "Z": sx * 2.0}
        a[f"{side}Leg"] = {"X": 8 + 30 * max(0.0, np.sin(p - 1.0)), "Y": 0.0, "Z": 0.0}
        a[f"{side}Foot"] = {"X": 10 * np.sin(p), "Y": 0.0, "Z": sx * 3 * np.sin(p)}
        a[f"{side}ToeBase"] = {"X": 10 * max(0.0, np.sin(p + 0.5)), "Y": 0.0, "Z": 0.0}
    return a


def main(path=Path(__file__).with_name("game22_walk.bvh")):
    kids = {}
    for n, par, *_ in JOINTS:
        kids.setdefault(par, []).append(n)
    info = {n: (off, order, end) for n, _, off, order, end in JOINTS}
    out = ["HIERARCHY"]

    def emit(n, d):
        off, order, end = info[n]
        ind = "\t" * d
        out.append(f"{ind}{'ROOT' if d == 0 else 'JOINT'} {n}")
        out.append(ind + "{")
        out.append(f"{ind}\tOFFSET {off[0]:.4f} {off[1]:.4f} {off[2]:.4f}")
        rot = " ".join(f"{c}rotation" for c in order)
        out.append(f"{ind}\tCHANNELS {'6 Xposition Yposition Zposition ' if d == 0 else '3 '}{rot}")
        for c in kids.get(n, []):
            emit(c, d + 1)
        if end is not None:
            out.extend([f"{ind}\tEnd Site", f"{ind}\t{{", f"{ind}\t\tOFFSET {end[0]:.4f} {end[1]:.4f} {end[2]:.4f}",
                    f"{ind}\t}}"])
        out.append(ind + "}")
    emit("Hips", 0)
    order_names = []

    def walk(n):
        order_names.append(n)
        for c in kids.get(n, []):
            walk(c)
    walk("Hips")
    out += ["MOTION", f"Frames: {N + 1}", f"Frame Time: {1 / FPS:.8f}"]
    for k in range(N + 1):
        t = (k - 1) / FPS
        if k == 0:
            vals = [0.0, 95.0, 0.0] + [0.0] * (3 * len(order_names))
        else:
            ph = 2 * np.pi * t / GAIT_S
            a = angles(t)
            vals = [2 * np.sin(ph), 93 + 1.5 * np.cos(2 * ph), 130.0 * t]
            for n in order_names:
                vals += [a[n][c] for c in info[n][1]]
        out.append(" ".join(f"{v:.6f}" for v in vals))
    path.write_text("\n".join(out) + "\n")


if __name__ == "__main__":
    main()
