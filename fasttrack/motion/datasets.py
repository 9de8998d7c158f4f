"""Pose sequences, splits and synthetic joins (DESIGN §4–§5, paper §6 "Learning").

Notation: a :class:`Sequence` holds T global poses ``p_0..p_{T−1}`` (T,40) and the ground-truth
markers (T,15,3) of one take (or of a synthetic join). The models train on the z-scored
invariant frames ``x_t = (v_t − μ)/σ`` (:mod:`fasttrack.motion.representation`); row ``t`` of
``to_invariant(p)`` encodes the step into pose frame ``t + 1`` (:data:`INVARIANT_OFFSET`).

A training case is a window of N+1 consecutive frames of one sequence (paper §6): the target
``x_t`` and its history ``h_t = [x_{t−1}, x_{t−2}, …, x_{t−N}]`` laid out as
``H[:, k·D:(k+1)·D] = x_{t−1−k}`` (k = 0 the most recent frame). Windows never cross a
sequence boundary, so a sequence of L invariant frames gives max(L − N, 0) windows.

Activity labels are per frame, stored run-length encoded in ``Sequence.segments`` as
``(label, start, stop)`` triples covering ``0..T`` in order.

* :func:`load_sequences` — retarget takes (``fasttrack.motion.retarget.load_take``; memoised per
  process on (path, fps, skeleton), optionally cached on disk) and cut them to ``start:stop``.
* the training windows made from the sequences are :mod:`fasttrack.motion.windows`.
* :func:`join` — one take continued by another with a short blend (the walk→jog test of §6.2);
  :func:`join_sequence` — a join built on the clips (phase-matched blends, standing parts) as the
  studio renders it.
* Per-frame labels from a label file (``labels:``, :mod:`fasttrack.motion.labels`) become the
  sequence's segments, so each training window takes the label of its target frame.
* A ``hold`` entry is a synthetic standing clip (:func:`fasttrack.motion.join.standing_clip`),
  flagged ``synthetic``.
* :func:`split_by_name`, :func:`split_random` — train/test splits of whole sequences.
"""
from __future__ import annotations

import dataclasses
import functools
import hashlib
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import numpy as np

from ..body.model import ANGLE_DOF, N_DOF, N_MARKERS, ROOT_XY, ROOT_YAW, BodyShape
from ..errors import InputError
from ..io import atomic_path
from .intake import options_stamp, spec_options
from .join import join_spec_clips, part_clip
from .labels import _run_length, _segments_to_frames, spec_segments
from .limits import invalid_warning
from .representation import ABSOLUTE_DOF, VELOCITY_DOF, from_invariant, to_invariant, wrap_angle
from .retarget import load_take, retarget
from .skeleton import read_mocap, resample

__all__ = ["Sequence", "load_sequences", "train_sequences", "test_sequences", "load_joins", "join", "join_sequence",
           "spec_clip", "split_by_name", "split_random", "INVARIANT_OFFSET"]

#: invariant row t of a sequence describes pose frame t + INVARIANT_OFFSET
INVARIANT_OFFSET = 1
#: bump when the on-disk cache layout changes
_CACHE_VERSION = "1"


# --------------------------------------------------------------------------------------------------
# sequences
# --------------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Sequence:
    """T global poses (T,40) with ground-truth markers (T,15,3) of one subject ``body``.

    ``segments`` (label, start, stop) give per-frame activity labels; any frames they leave out
    keep ``label``; they are stored normalised (sorted, contiguous, covering 0..T).
    ``synthetic`` marks sequences made by :func:`join` rather than recorded.
    """
    name: str
    label: str
    fps: float
    poses: np.ndarray
    markers: np.ndarray
    body: BodyShape
    synthetic: bool = False
    segments: tuple = ()
    source: str = ""
    residual_mm: float = float("nan")

    def __post_init__(self):
        poses = np.ascontiguousarray(self.poses, dtype=np.float64)
        markers = np.ascontiguousarray(self.markers, dtype=np.float64)
        if poses.ndim != 2 or poses.shape[1] != N_DOF or poses.shape[0] < 1:
            raise ValueError(f"sequence {self.name!r}: poses must have shape (T>=1, {N_DOF}), got {poses.shape}")
        if markers.shape != (poses.shape[0], N_MARKERS, 3):
            raise ValueError(f"sequence {self.name!r}: markers must have shape ({poses.shape[0]}, {N_MARKERS}, 3), "
                             f"got {markers.shape}")
        object.__setattr__(self, "poses", poses)
        object.__setattr__(self, "markers", markers)
        object.__setattr__(self, "segments", _run_length(_segments_to_frames(self.segments, self.label, len(poses))))

    @property
    def n_frames(self) -> int:
        return self.poses.shape[0]

    @property
    def frame_labels(self) -> np.ndarray:
        """(T,) activity label of every pose frame."""
        return np.array(_segments_to_frames(self.segments, self.label, self.n_frames), dtype=object)

    @property
    def labels(self) -> tuple[str, ...]:
        """Distinct activity labels in order of first appearance."""
        return tuple(dict.fromkeys(s[0] for s in self.segments))

    def slice(self, start: int = 0, stop: int | None = None) -> "Sequence":
        """Frames ``start:stop`` (segments shifted and clipped)."""
        T = self.n_frames
        stop = T if stop is None else stop
        if not 0 <= start < stop <= T:
            raise ValueError(f"sequence {self.name!r}: bad frame range {start}:{stop} of {T}")
        segs = tuple((l, s0 - start, s1 - start) for l, s0, s1 in self.segments if s1 > start and s0 < stop)
        return dataclasses.replace(self, poses=self.poses[start:stop].copy(), markers=self.markers[start:stop].copy(),
                                   segments=segs)


# --------------------------------------------------------------------------------------------------
# loading takes
# --------------------------------------------------------------------------------------------------

def _file_stamp(path: str | None) -> str:
    if path is None:
        return "-"
    st = os.stat(path)
    return f"{path}|{st.st_size}|{st.st_mtime_ns}"


def _code_stamp() -> str:
    """Hash of the motion and body sources (readers, retargeting, body model), so that a disk cache
    made by other code is not reused."""
    h = hashlib.sha1(_CACHE_VERSION.encode())
    pkg = Path(__file__).resolve().parent.parent
    for p in sorted((pkg / "motion").glob("*.py")) + sorted((pkg / "body").glob("*.py")):
        if p.name not in ("datasets.py", "representation.py", "settings.py"):
            h.update(p.name.encode())
            h.update(p.read_bytes())
    return h.hexdigest()


_BODY_FIELDS = tuple(f.name for f in dataclasses.fields(BodyShape))


def _retargeted_to_arrays(ret) -> dict:
    d = {"poses": np.asarray(ret.poses, dtype=np.float64), "markers": np.asarray(ret.markers, dtype=np.float64),
         "fps": np.float64(ret.fps), "residual_mm": np.float64(getattr(ret, "residual_mm", np.nan)),
         "name": np.str_(getattr(ret, "name", "") or "")}
    for f in _BODY_FIELDS:
        d["body_" + f] = np.asarray(getattr(ret.body, f), dtype=np.float64)
    return d


def _body_from_arrays(d) -> BodyShape:
    kw = {f: np.array(d["body_" + f]) for f in _BODY_FIELDS}
    kw["height"] = float(kw["height"])
    return BodyShape(**kw)


@functools.lru_cache(maxsize=128)
def _load_take_memo(path: str, fps: float, skeleton: str | None, cache_dir: str | None, options=None,
                    files: str = "") -> dict:
    """Retargeted take as read-only arrays, memoised per process (key: path, fps, skeleton, cache folder,
    reading options: fasttrack.motion.intake.TakeOptions, None = the defaults, and ``files``: the size
    and modification time of the mocap and skeleton files, so a file replaced in place is read again)."""
    cache_file = None
    if cache_dir is not None:
        parts = [_file_stamp(path), repr(float(fps)), _file_stamp(skeleton), _code_stamp()]
        if options is not None:
            parts.append(options_stamp(options))
        key = hashlib.sha1("|".join(parts).encode()).hexdigest()[:20]
        cache_file = Path(cache_dir) / f"{Path(path).stem}-{float(fps):g}fps-{key}.npz"
        if cache_file.is_file():
            try:
                with np.load(cache_file, allow_pickle=False) as z:
                    d = {k: z[k] for k in z.files}
                return _freeze(d)
            except (OSError, ValueError, KeyError):
                pass  # unreadable cache entry: rebuild it below
    ret = load_take(path, fps, skeleton=skeleton, name=Path(path).stem,
                    **({} if options is None else {"options": options}))
    d = _retargeted_to_arrays(ret)
    if cache_file is not None:
        cache_file.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(cache_file) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **d)
    return _freeze(d)


def _freeze(d: dict) -> dict:
    for v in d.values():
        if isinstance(v, np.ndarray):
            v.setflags(write=False)
    return d


def load_sequences(specs, fps: float, cache_dir=None, where: str = "data") -> list[Sequence]:
    """Retarget each :class:`~fasttrack.motion.settings.SequenceSpec` at ``fps`` and cut it to start:stop.

    Takes are memoised per process on (path, fps, skeleton); with ``cache_dir`` they are also kept
    on disk (keyed by file stamps and the retargeting code). ``where`` names the config key in errors.
    """
    out = []
    for i, spec in enumerate(specs):
        place = f"{where}[{i}]"
        path = Path(spec.file)
        if not path.is_file():
            raise InputError(f"{path}: {place}.file: no such mocap file (check the path)")
        skel = None if spec.skeleton is None else Path(spec.skeleton)
        if skel is not None and not skel.is_file():
            raise InputError(f"{skel}: {place}.skeleton: no such skeleton file (check the path)")
        opts = spec_options(spec, place)
        skel_s = None if skel is None else str(skel.resolve())
        d = _load_take_memo(str(path.resolve()), float(fps), skel_s,
                            None if cache_dir is None else str(Path(cache_dir).resolve()), opts,
                            _file_stamp(str(path.resolve())) + "/" + _file_stamp(skel_s))
        if opts is None or opts.invalid == "keep":     # a mostly invalid take: one line saying what to do
            msg = invalid_warning(d["poses"], _body_from_arrays(d), f"{path} ({place})")
            if msg:
                print(msg, file=sys.stderr, flush=True)
        T = d["poses"].shape[0]
        stop = T if spec.stop is None else int(spec.stop)
        if spec.start >= T or stop > T:
            raise InputError(f"{path}: {place}: frames {spec.start}:{stop} lie past the end of the take "
                             f"({T} frames at {fps:g} fps); set start < {T} and stop <= {T} (or null)")
        poses = np.array(d["poses"][spec.start:stop])
        markers = np.array(d["markers"][spec.start:stop])
        bad = np.flatnonzero(~(np.isfinite(poses).all(axis=1) & np.isfinite(markers).reshape(len(markers), -1).all(axis=1)))
        if bad.size:
            raise InputError(f"{path}: {place}: frame {spec.start + int(bad[0])}: retargeted pose or marker is NaN "
                             f"(check the take's channels, or cut it with start/stop)")
        if getattr(spec, "hold", None) is not None:
            out.append(_standing_sequence(spec, fps, place))
            continue
        if getattr(spec, "labels", None) is not None:
            segs = list(spec_segments(spec, fps, spec.start, stop, T, place))
        else:
            segs = [(s.label, s.start - spec.start, (stop if s.stop is None else s.stop) - spec.start)
                    for s in spec.segments]
        out.append(Sequence(name=spec.name or path.stem, label=spec.label, fps=float(d["fps"]), poses=poses,
                            markers=markers, body=_body_from_arrays(d), synthetic=False, segments=tuple(segs),
                            source=str(path), residual_mm=float(d["residual_mm"])))
    return out


def spec_clip(spec, fps: float, where: str = "data"):
    """The Clip of a SequenceSpec as the studio reads it: T-pose dropped, resampled to ``fps``, cut to
    start:stop, and (``hold``) made a standing clip (:func:`fasttrack.motion.join.part_clip`)."""
    clip = resample(read_mocap(spec.file, spec.skeleton), fps)
    stop = clip.n_frames if spec.stop is None else int(spec.stop)
    if spec.start >= clip.n_frames or stop > clip.n_frames:
        raise InputError(f"{spec.file}: {where}: frames {spec.start}:{stop} lie past the end of the take "
                         f"({clip.n_frames} frames at {fps:g} fps); set start < {clip.n_frames} and "
                         f"stop <= {clip.n_frames} (or null)")
    return part_clip(clip.frames(spec.start, stop), spec)


def _clip_sequence(clip, name: str, label: str, segments, synthetic: bool) -> Sequence:
    """A Clip retargeted onto the body model as a Sequence."""
    ret = retarget(clip)
    return Sequence(name=name, label=label, fps=float(clip.fps), poses=ret.poses, markers=ret.markers,
                    body=ret.body, synthetic=synthetic, segments=tuple(segments), source=clip.source,
                    residual_mm=float(ret.residual_mm))


def _standing_sequence(spec, fps: float, where: str) -> Sequence:
    """A ``hold`` entry: the synthetic standing clip of the take, retargeted (flagged synthetic)."""
    clip = spec_clip(spec, fps, where)
    return _clip_sequence(clip, spec.name or f"{Path(spec.file).stem}_stand", spec.label,
                          ((spec.label, 0, clip.n_frames),), True)


def train_sequences(data, cache_dir=None) -> list[Sequence]:
    """The ``data.train`` takes of a :class:`~fasttrack.motion.settings.DataSettings`."""
    return load_sequences(data.train, data.fps, cache_dir if cache_dir is not None else data.cache, "data.train")


def load_joins(join_specs, fps: float, blend: int, cache_dir=None) -> list[Sequence]:
    """Synthetic sequences of ``data.join``: each spec's parts joined in order (``spec.blend`` or ``blend``
    frames) at the Clip level, exactly as the studio renders them (:func:`join_sequence`; the
    sequence-level :func:`join` refuses parts whose retargeted bodies differ, which two takes of one
    subject can, so it is not used here)."""
    return [join_sequence(js, fps, blend, f"data.join[{i}]") for i, js in enumerate(join_specs)]


def join_sequence(js, fps: float, blend: int, where: str = "data.join") -> Sequence:
    """A join spec built at the Clip level, as the studio renders it (:func:`fasttrack.motion.join.join_spec_clips`:
    a phase-matched join or parts with ``hold``), retargeted; flagged synthetic."""
    clips = [spec_clip(p, fps, f"{where}.parts[{k}]") for k, p in enumerate(js.parts)]
    b = blend if js.blend is None else js.blend
    clip, segments = join_spec_clips(clips, js, b)
    return _clip_sequence(clip, js.name, "+".join(p.label for p in js.parts), segments, True)


def test_sequences(data, cache_dir=None) -> list[Sequence]:
    """The ``data.test`` takes followed by the synthetic ``data.join`` sequences."""
    cache_dir = cache_dir if cache_dir is not None else data.cache
    return (load_sequences(data.test, data.fps, cache_dir, "data.test")
            + load_joins(data.join, data.fps, data.blend, cache_dir))


# --------------------------------------------------------------------------------------------------
# synthetic joins
# --------------------------------------------------------------------------------------------------

def _same_body(a: BodyShape, b: BodyShape) -> bool:
    return all(np.allclose(getattr(a, f), getattr(b, f), atol=1e-6, rtol=0) for f in _BODY_FIELDS)


def _ground_move(points: np.ndarray, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Move points (n,M,3) rigidly in the ground plane from root ground frames src to dst (n,40)."""
    d = dst[:, ROOT_YAW] - src[:, ROOT_YAW]
    c, s = np.cos(d)[:, None], np.sin(d)[:, None]
    x = points[..., 0] - src[:, None, ROOT_XY[0]]
    y = points[..., 1] - src[:, None, ROOT_XY[1]]
    out = points.copy()
    out[..., 0] = c * x - s * y + dst[:, None, ROOT_XY[0]]
    out[..., 1] = s * x + c * y + dst[:, None, ROOT_XY[1]]
    return out


def join(a: Sequence, b: Sequence, blend: int, name: str | None = None) -> Sequence:
    """``a`` followed by ``b`` moved on the ground to continue it, with a ``blend``-frame transition.

    In invariant terms (representation module): the poses of ``a`` are kept; ``b``'s frames j
    follow ``a``'s last pose by ``b``'s own steps (its step into frame 0 is taken as its first
    step), so ``b``'s trajectory is moved rigidly (ground translation and heading) to continue
    ``a``. For j < blend, with ``w_j = (j+1)/(blend+1)``, the step (forward, lateral, yaw rate)
    is ``(1−w_j)·step_a,last + w_j·step_b,j`` and every absolute dim (height, pitch, roll, joint
    angles) is ``b_j + (1−w_j)·(a_last − b_j)``, the difference taken along the shorter arc for
    angles. Markers of ``b`` move with their root; during the blend they are
    ``(1−w_j)·a_last + w_j·b_j``, each marker set first moved onto the new root.
    """
    name = name or f"{a.name}+{b.name}"
    blend = int(blend)
    if blend < 0:
        raise InputError(f"join {name}: blend must be >= 0 frames, got {blend}")
    for s in (a, b):
        if s.n_frames < 2:
            raise InputError(f"join {name}: sequence {s.name!r} has {s.n_frames} frame; joining needs at least 2")
    if not np.isclose(a.fps, b.fps):
        raise InputError(f"join {name}: {a.name!r} is at {a.fps:g} fps and {b.name!r} at {b.fps:g} fps; "
                         f"load both at the same data.fps")
    if not _same_body(a.body, b.body):
        raise InputError(f"join {name}: {a.name!r} and {b.name!r} have different bodies (subjects); "
                         f"join takes of one subject")
    Ta, Tb = a.n_frames, b.n_frames
    va = to_invariant(a.poses)
    vb = to_invariant(b.poses)
    vb_in = np.concatenate([vb[:1], vb])           # vb_in[j]: step into b_j; absolute dims = b_j
    vb_in[0, ABSOLUTE_DOF] = b.poses[0, ABSOLUTE_DOF]
    w = np.ones(Tb)
    n = min(blend, Tb)
    w[:n] = (np.arange(n) + 1.0) / (blend + 1.0)
    a_last = a.poses[-1]
    mix = vb_in.copy()
    mix[:, VELOCITY_DOF] = (1.0 - w[:, None]) * va[-1, VELOCITY_DOF] + w[:, None] * vb_in[:, VELOCITY_DOF]
    diff = a_last[None, :] - vb_in                 # towards a, per absolute dim
    is_angle = np.isin(np.arange(N_DOF), ANGLE_DOF)
    diff[:, is_angle] = wrap_angle(diff[:, is_angle])
    mix[:, ABSOLUTE_DOF] = vb_in[:, ABSOLUTE_DOF] + (1.0 - w[:, None]) * diff[:, ABSOLUTE_DOF]
    b_new = from_invariant(mix, a_last)[1:]
    poses = np.concatenate([a.poses, b_new])
    mb = _ground_move(b.markers, b.poses, b_new)
    ma = _ground_move(np.broadcast_to(a.markers[-1], (Tb, N_MARKERS, 3)).copy(),
                      np.broadcast_to(a_last, (Tb, N_DOF)), b_new)
    markers = np.concatenate([a.markers, (1.0 - w[:, None, None]) * ma + w[:, None, None] * mb])
    segments = tuple(a.segments) + tuple((l, s0 + Ta, s1 + Ta) for l, s0, s1 in b.segments)
    residual = (Ta * a.residual_mm + Tb * b.residual_mm) / (Ta + Tb)
    return Sequence(name=name, label=f"{a.label}+{b.label}", fps=a.fps, poses=poses, markers=markers, body=a.body,
                    synthetic=True, segments=segments, source=f"{a.source}+{b.source}", residual_mm=residual)


# --------------------------------------------------------------------------------------------------
# splits
# --------------------------------------------------------------------------------------------------

def split_by_name(seqs: list[Sequence], held_out: Iterable[str]) -> tuple[list[Sequence], list[Sequence]]:
    """(kept, held out) by sequence name, order preserved; an unknown name is an error."""
    held_out = list(held_out)
    names = [s.name for s in seqs]
    unknown = [h for h in held_out if h not in names]
    if unknown:
        raise InputError(f"held-out sequences {unknown} are not loaded; known names: {names}")
    hs = set(held_out)
    return [s for s in seqs if s.name not in hs], [s for s in seqs if s.name in hs]


def split_random(seqs: list[Sequence], test_fraction: float,
                 rng: np.random.Generator) -> tuple[list[Sequence], list[Sequence]]:
    """(train, test) holding out round(fraction·n) whole sequences drawn with ``rng`` (≥1 each side when n ≥ 2)."""
    if not 0.0 <= test_fraction <= 1.0:
        raise ValueError(f"test_fraction must lie in [0, 1], got {test_fraction}")
    n = len(seqs)
    k = int(round(test_fraction * n))
    if n >= 2 and 0.0 < test_fraction < 1.0:
        k = min(max(k, 1), n - 1)
    test = set(rng.permutation(n)[:k].tolist())
    return [s for i, s in enumerate(seqs) if i not in test], [s for i, s in enumerate(seqs) if i in test]
