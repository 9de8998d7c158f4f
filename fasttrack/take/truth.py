"""``truth.h5``: the ground truth of a take (optional in a take folder; the studio writes it).

Layout, in the take's world frame (Z up, mm; the source motion moved by ``world_offset``):
``markers`` (F, 15, 3) mm from the source skeleton's joints (MARKERS order), ``marker_names``,
``poses`` (F, 40) retargeted (DOF layout), ``fps``, ``world_offset`` (3,), the ``body`` group
(BodyShape arrays, attribute ``height``), ``joint_positions`` (F, J, 3) with ``joint_names``, and
attributes ``format``, ``name``, ``fps``, ``source``, ``seed``, ``frame_start`` (first rendered
frame of the resampled source), ``residual_mm``, ``label``, ``synthetic`` (a join of several
takes, :mod:`fasttrack.motion.join`) with ``segment_labels`` (S,) and ``segment_bounds`` (S, 2)
take frames [start, stop) for a join; optionally ``masks/<cam>`` (F, H, W) uint8 true actor masks
(evaluation only — a tracker never reads them).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from ..body.model import MARKERS, BodyShape
from ..errors import InputError
from ..io import atomic_path

TRUTH_FILE = "truth.h5"
FORMAT = "fasttrack-studio-take/1"
BODY_FIELDS = ("offsets", "seg_axis", "seg_u", "seg_v", "seg_length", "radii")


@dataclass(frozen=True)
class Truth:
    """Ground truth of a take, in the studio's world frame (Z up, mm)."""
    name: str
    fps: float
    markers: np.ndarray                        # (F, 15, 3), MARKERS order
    poses: np.ndarray | None = None            # (F, 40) retargeted, DOF layout
    body: BodyShape | None = None
    joint_names: tuple[str, ...] = ()
    joint_positions: np.ndarray | None = None  # (F, J, 3) source skeleton joints
    source: str = ""
    seed: int = 0
    frame_start: int = 0
    world_offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    residual_mm: float = float("nan")
    label: str = ""
    segments: tuple = ()                       # ((label, start, stop), ...) take frames; () = one segment
    synthetic: bool = False                    # a join of several takes (fasttrack.motion.join)

    @property
    def n_frames(self) -> int:
        return int(self.markers.shape[0])


def write_truth(path, truth: Truth, masks: dict | None = None) -> None:
    """Write ``truth.h5`` (layout: module docstring), atomically."""
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as h:
            h.attrs["format"] = FORMAT
            h.attrs["name"] = truth.name
            h.attrs["fps"] = float(truth.fps)
            h.attrs["source"] = str(truth.source)
            h.attrs["seed"] = int(truth.seed)
            h.attrs["frame_start"] = int(truth.frame_start)
            h.attrs["residual_mm"] = float(truth.residual_mm)
            h.attrs["label"] = truth.label
            h.attrs["synthetic"] = bool(truth.synthetic)
            if truth.segments:
                h["segment_labels"] = np.array([str(l) for l, _, _ in truth.segments], dtype=h5py.string_dtype())
                h["segment_bounds"] = np.array([(int(a), int(b)) for _, a, b in truth.segments], dtype=np.int64)
            h["fps"] = float(truth.fps)
            h["markers"] = np.asarray(truth.markers, dtype=np.float64)
            h["marker_names"] = np.array(MARKERS, dtype=h5py.string_dtype())
            h["world_offset"] = np.asarray(truth.world_offset, dtype=np.float64)
            if truth.poses is not None:
                h["poses"] = np.asarray(truth.poses, dtype=np.float64)
            if truth.joint_positions is not None:
                h["joint_positions"] = np.asarray(truth.joint_positions, dtype=np.float64)
                h["joint_names"] = np.array(truth.joint_names, dtype=h5py.string_dtype())
            if truth.body is not None:
                g = h.create_group("body")
                for k in BODY_FIELDS:
                    g[k] = np.asarray(getattr(truth.body, k), dtype=np.float64)
                g.attrs["height"] = float(truth.body.height)
            for name, m in (masks or {}).items():
                h.create_dataset(f"masks/{name}", data=m, compression="gzip", compression_opts=4, shuffle=True)


def read_truth(path) -> Truth:
    """Read ``truth.h5``."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no ground-truth file; render the take again (fasttrack render)")
    try:
        with h5py.File(path, "r") as h:
            a = h.attrs
            body = None
            if "body" in h:
                g = h["body"]
                body = BodyShape(**{k: g[k][...] for k in BODY_FIELDS}, height=float(g.attrs["height"]))
            names = tuple(s.decode() if isinstance(s, bytes) else str(s) for s in h["joint_names"][...]) \
                if "joint_names" in h else ()
            segments = ()
            if "segment_labels" in h:
                labs = [s.decode() if isinstance(s, bytes) else str(s) for s in h["segment_labels"][...]]
                segments = tuple((l, int(a), int(b)) for l, (a, b) in zip(labs, h["segment_bounds"][...]))
            return Truth(name=str(a["name"]), fps=float(a["fps"]), markers=h["markers"][...],
                         poses=h["poses"][...] if "poses" in h else None, body=body, joint_names=names,
                         joint_positions=h["joint_positions"][...] if "joint_positions" in h else None,
                         source=str(a.get("source", "")), seed=int(a.get("seed", 0)),
                         frame_start=int(a.get("frame_start", 0)), world_offset=h["world_offset"][...],
                         residual_mm=float(a.get("residual_mm", np.nan)), label=str(a.get("label", "")),
                         segments=segments, synthetic=bool(a.get("synthetic", False)))
    except (OSError, KeyError) as e:
        raise InputError(f"{path}: not a ground-truth file of a take ({e}); render the take again")
