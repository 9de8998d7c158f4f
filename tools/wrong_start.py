"""Deliberately wrong starts (issue 19, lost and found): a pose file made from the truth with a stated error,
and the recovery of the tracks started from it, against the truth.

    python tools/wrong_start.py poses TRUTH_RUN OUT.npy [--shift MM] [--turn DEG] [--frames N]
                                 [--swap legs|arms|limbs] [--joints DEG [--seed S]]
    python tools/wrong_start.py score TRUTH_RUN OUTPUT [--below MM] [--hold N]
    python tools/wrong_start.py table TRUTH_RUN OUTPUT... [--below MM] [--hold N]

``poses`` writes the first N (default 2, the rows a pose-file start reads) true poses of
``TRUTH_RUN/take`` with the root moved ``--shift`` mm to the walker's left (perpendicular to the
root's travel over the first 20 true frames) and the heading (``root_yaw``, the outermost rotation of
the pelvis: the whole body turns about the vertical through the root) turned by ``--turn`` degrees.
``--swap`` and ``--joints`` make a start wrong in the joint angles only (the root's six DoF kept):
``--swap legs`` gives each leg the other leg's angles, mirrored through the body's sagittal plane
(the y-axis flexions kept, the x- and z-axis angles negated), so the leg that was forward is now
behind — the left/right ambiguity of a walker's silhouette, which a search on silhouettes can
settle the wrong way; ``arms`` does the same to the arms (clavicle to wrist), ``limbs`` to both.
``--joints DEG`` adds DEG degrees, with a sign drawn per DoF from ``--seed`` (the same offset on every
row, so the step between the rows is kept), to every non-root angle, clipped to the DoF limits.
Track from it with ``tracker.init: OUT.npy`` on the take copy without ``truth.h5`` (the tracker sees
no truth; the file is its only wrong input).

``score`` reads the job files of OUTPUT (a ``fasttrack run`` of such a config) and prints per job and
per (method, reinit) over the runs: the mean 15-marker error of the tracked frames, the error of the
first tracked frame, the frames the loss rule (``tracker.lost``) called lost, the re-starts, and the
recovery: the first tracked frame t_r from which the error stays below ``--below`` mm (default 80)
to the last tracked frame, over at least ``--hold`` frames (default 10; none otherwise), and the mean
error over t_r .. last; where the track was re-started, the mean error from the last re-start frame
to the last. ``table`` prints the per-method summaries of several OUTPUTs as rows of a
Markdown table (start = the stem of the config's ``tracker.init`` file, ``lost.reinit`` from its
``config.yaml``).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import h5py
import numpy as np

from fasttrack.body.model import DOF, DOF_INDEX
from fasttrack.experiment.takes import load_take
from fasttrack.tracking.lost import frame_ranges, ranges_text

ROOT_YAW = DOF_INDEX["root_yaw"]
#: true frames whose root travel gives the walker's forward direction
TRAVEL_FRAMES = 20


def wrong_poses(poses, shift: float, turn_deg: float, frames: int = 2) -> np.ndarray:
    """The first ``frames`` rows of poses (T, 40), root moved ``shift`` mm to the left of the travel, yaw + turn."""
    x = np.array(poses[:frames], dtype=np.float64)
    n = min(TRAVEL_FRAMES, len(poses)) - 1
    v = np.asarray(poses[n, :2] - poses[0, :2], dtype=np.float64)
    if np.linalg.norm(v) < 1e-6:                         # standing still: the left of the heading
        psi = float(poses[0, ROOT_YAW])
        v = np.array([np.cos(psi), np.sin(psi)])
    v = v / np.linalg.norm(v)
    left = np.array([-v[1], v[0]])
    x[:, :2] += float(shift) * left
    x[:, ROOT_YAW] += np.radians(float(turn_deg))
    return x


#: the first non-root DoF (the root's six come first in the pose vector)
N_ROOT = 6
#: DoF names of the left leg and the left arm; the right side's are the same with ``r_``
LIMB_DOFS = {
    "legs": ("hip_y", "hip_x", "hip_z", "knee_y", "knee_z", "ankle_y"),
    "arms": ("clavicle_x", "clavicle_z", "shoulder_y", "shoulder_x", "shoulder_z", "elbow_y", "elbow_z", "wrist_y"),
}
LIMB_DOFS["limbs"] = LIMB_DOFS["legs"] + LIMB_DOFS["arms"]


def swap_limbs(poses, which: str) -> np.ndarray:
    """Poses (..., 40) with the left and right ``which`` ("legs", "arms" or "limbs") exchanged, mirrored
    through the body's sagittal (x-z) plane: a rotation about the body's y axis (a flexion) keeps its
    sign, one about x or z changes it. The root and the trunk are unchanged."""
    x = np.array(poses, dtype=np.float64)
    for name in LIMB_DOFS[which]:
        i, j = DOF_INDEX["l_" + name], DOF_INDEX["r_" + name]
        sign = 1.0 if DOF[i].axis == 1 else -1.0
        x[..., i], x[..., j] = sign * poses[..., j], sign * poses[..., i]
    return x


def offset_joints(poses, deg: float, seed: int = 0) -> np.ndarray:
    """Poses (..., 40) with ``deg`` degrees added to every non-root angle, the sign drawn per DoF from
    ``seed`` (one offset for every row), clipped to the DoF limits."""
    x = np.array(poses, dtype=np.float64)
    sign = np.random.default_rng(seed).choice([-1.0, 1.0], size=x.shape[-1] - N_ROOT)
    lo = np.array([d.lower for d in DOF[N_ROOT:]])
    hi = np.array([d.upper for d in DOF[N_ROOT:]])
    x[..., N_ROOT:] = np.clip(x[..., N_ROOT:] + np.radians(float(deg)) * sign, lo, hi)
    return x


def recovery(err, below: float, hold: int = 1) -> int | None:
    """Index of the first frame from which err stays below ``below`` to the end, over at least ``hold``
    frames; None if there is no such stretch."""
    e = np.asarray(err, dtype=np.float64)
    above = np.flatnonzero(~(e < below))
    r = int(above[-1]) + 1 if above.size else 0
    return r if len(e) - r >= max(1, int(hold)) else None


def score_job(path, markers, below: float, hold: int = 10) -> dict:
    """Per-job figures (module docstring) of one job file against the truth markers (T, 15, 3)."""
    with h5py.File(path, "r") as f:
        fr, mk = f["frames"][()], f["markers"][()]
        lost = f["lost"][()] if "lost" in f else np.zeros(len(fr), bool)
        reinit = f["reinit"][()] if "reinit" in f else np.zeros(len(fr), bool)
        meth = str(f.attrs["method"])
    e = np.linalg.norm(mk - markers[fr], axis=-1).mean(axis=1)
    r = recovery(e, below, hold)
    return dict(method=meth, mean=float(e.mean()), first=float(e[0]), first_frame=int(fr[0]),
                lost=ranges_text(frame_ranges(lost, int(fr[0]))), lost_frames=int(lost.sum()),
                first_lost=int(fr[np.flatnonzero(lost)[0]]) if lost.any() else None,
                reinit=[int(t) for t in fr[np.flatnonzero(reinit)]],
                recovered=None if r is None else int(fr[r]), after=None if r is None else float(e[r:].mean()),
                after_restart=float(e[np.flatnonzero(reinit)[-1]:].mean()) if reinit.any() else None)


def _ms(v) -> str:
    v = np.asarray(v, dtype=np.float64)
    return f"{v.mean():.1f} ± {v.std(ddof=1) if len(v) > 1 else 0.0:.1f}"


def score(truth_run, output, below: float = 80.0, hold: int = 10) -> dict:
    """{method: [per-job dicts]} of OUTPUT's jobs, printed with a summary per method."""
    markers = load_take(Path(truth_run) / "take").markers
    rows: dict = {}
    for p in sorted((Path(output) / "jobs").glob("*.h5")):
        s = score_job(p, markers, below, hold)
        rows.setdefault(s["method"], []).append(s)
        print(f"{p.stem}: mean {s['mean']:.1f} mm, frame {s['first_frame']}: {s['first']:.1f}, "
              f"lost {s['lost'] or 'never'} ({s['lost_frames']} frames), re-started at {s['reinit'] or 'none'}, "
              f"recovered (< {below:.0f} mm to the end, ≥ {hold} frames) at {s['recovered'] if s['recovered'] is not None else 'never'}"
              + (f", error after {s['after']:.1f} mm" if s['after'] is not None else ""))
    for meth, v in rows.items():
        rec = [s for s in v if s["recovered"] is not None]
        lost = [s["first_lost"] for s in v if s["first_lost"] is not None]
        print(f"{meth}: {_ms([s['mean'] for s in v])} mm over {len(v)} runs; lost detected in {len(lost)}/{len(v)}"
              + (f" (first at {', '.join(map(str, lost))})" if lost else "")
              + (f"; re-started at {'; '.join(','.join(map(str, s['reinit'])) or '-' for s in v)}"
                 if any(s["reinit"] for s in v) else "")
              + f"; recovered in {len(rec)}/{len(v)}"
              + (f" at {', '.join(str(s['recovered']) for s in rec)}, error after {_ms([s['after'] for s in rec])} mm"
                 if rec else ""))
    return rows


def _runs_text(values, fmt=str) -> str:
    return ", ".join(fmt(v) if v is not None else "–" for v in values)


def _lost_text(v) -> str:
    """"first (frames)" per run: the first lost frame and how many were lost; "–" where none."""
    return ", ".join(f"{s['first_lost']} ({s['lost_frames']})" if s["first_lost"] is not None else "–" for s in v)


def table(truth_run, outputs, below: float = 80.0, hold: int = 10) -> list[str]:
    """Markdown rows (start, method, reinit, error, lost from, re-started at, recovered at, error after it, error
    from the re-start) per method of each OUTPUT."""
    import yaml
    lines = ["| start | method | `lost.reinit` | error (mm) | lost from (frames), per run | re-started at | "
             f"recovered (< {below:.0f} mm to the end) at | error after recovery (mm) | error from the re-start (mm) |",
             "|---|---|---|---:|---|---|---|---:|---:|"]
    for out in outputs:
        cfg = yaml.safe_load((Path(out) / "config.yaml").read_text())
        start = Path(str(cfg["tracker"]["init"])).stem
        reinit = "on" if cfg["tracker"].get("lost", {}).get("reinit") else "off"
        for meth, v in score(truth_run, out, below, hold).items():
            rec = [s["after"] for s in v if s["after"] is not None]
            rs = [s["after_restart"] for s in v if s["after_restart"] is not None]
            lines.append(f"| {start} | {meth} | {reinit} | {_ms([s['mean'] for s in v])} | "
                         f"{_lost_text(v)} | "
                         f"{'; '.join(','.join(map(str, s['reinit'])) or '–' for s in v)} | "
                         f"{len(rec)}/{len(v)}: {_runs_text([s['recovered'] for s in v])} | "
                         f"{_ms(rec) if rec else '–'} | {_ms(rs) if rs else '–'} |")
    print("\n".join(lines))
    return lines


def main(argv) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("poses")
    a.add_argument("truth_run")
    a.add_argument("out")
    a.add_argument("--shift", type=float, default=0.0, help="mm to the walker's left (negative: right)")
    a.add_argument("--turn", type=float, default=0.0, help="degrees added to the heading")
    a.add_argument("--frames", type=int, default=2)
    a.add_argument("--swap", choices=sorted(LIMB_DOFS), help="exchange the left and right legs, arms or both "
                   "(mirrored; the root kept)")
    a.add_argument("--joints", type=float, default=0.0, help="degrees added to every non-root angle, the sign "
                   "drawn per DoF from --seed (the root kept)")
    a.add_argument("--seed", type=int, default=0, help="the seed of --joints' signs")
    b = sub.add_parser("score")
    b.add_argument("truth_run")
    b.add_argument("output")
    b.add_argument("--below", type=float, default=80.0)
    b.add_argument("--hold", type=int, default=10)
    c = sub.add_parser("table")
    c.add_argument("truth_run")
    c.add_argument("outputs", nargs="+")
    c.add_argument("--below", type=float, default=80.0)
    c.add_argument("--hold", type=int, default=10)
    args = ap.parse_args(argv)
    if args.cmd == "table":
        table(args.truth_run, args.outputs, args.below, args.hold)
        return 0
    if args.cmd == "poses":
        truth = load_take(Path(args.truth_run) / "take")
        x = wrong_poses(truth.poses, args.shift, args.turn, args.frames)
        if args.swap:
            x = swap_limbs(x, args.swap)
        if args.joints:
            x = offset_joints(x, args.joints, args.seed)
        np.save(args.out, x)
        from fasttrack.body.kinematics import pose_markers
        err = np.linalg.norm(pose_markers(x, truth.body) - truth.markers[:len(x)], axis=-1).mean(axis=1)
        print(f"{args.out}: {len(x)} rows, root moved {args.shift:.0f} mm left of the travel, heading "
              f"{args.turn:+.0f} deg" + (f", {args.swap} swapped" if args.swap else "")
              + (f", joints {args.joints:+.0f} deg (seed {args.seed})" if args.joints else "")
              + "; 15-marker error on the take's body: " + " / ".join(f"{e:.1f}" for e in err) + " mm")
        return 0
    score(args.truth_run, args.output, args.below, args.hold)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
