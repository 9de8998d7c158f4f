"""Per-frame activity labels read from a label file (the mocap6 ``truelabels/*.txt`` layout).

A label file holds whitespace-separated integer codes, one per ``1/rate`` seconds of the *source
file's* time: code i covers source time ``[i/rate, (i+1)/rate)``, i.e. at the CMU 120 fps and
rate 10 the AMC frames ``12i .. 12i+11``. It must cover every source frame and no more:
``len = ⌈n_src · rate / fps_src⌉``.

A take frame f — after the leading T-pose (n₀ source frames) is dropped and the take is resampled to
``fps`` (:mod:`fasttrack.motion.resample`: output frame f sits at ``f/fps`` after the first kept
frame) — gets code ``i(f) = ⌊(n₀/fps_src + f/fps) · rate + ε⌋``; at 30 fps from 120 fps with no
T-pose, ``i(f) = ⌊4f/12⌋``. Codes become names through ``label_names`` (default
:data:`MOCAP6_CODES`).
"""
from __future__ import annotations

import functools
import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from .resample import sample_positions
from .skeleton import leading_tpose_frames, read_mocap

#: the mocap6 code table (Fox, Hughes, Sudderth & Jordan 2014)
MOCAP6_CODES = {1: "jumpjack", 2: "jog", 3: "squat", 4: "kneeraise", 5: "armcircle", 6: "twist",
                7: "sidereach", 8: "box", 9: "updown", 10: "toetouch1", 11: "sidebend", 12: "toetouch2"}

_EPS = 1e-9


def _run_length(labels) -> tuple[tuple[str, int, int], ...]:
    out = []
    start = 0
    for t in range(1, len(labels) + 1):
        if t == len(labels) or labels[t] != labels[start]:
            out.append((str(labels[start]), start, t))
            start = t
    return tuple(out)


def _segments_to_frames(segments, label: str, T: int) -> list[str]:
    """Per-frame labels: ``label`` everywhere, then each (label, start, stop) painted over in order (clipped)."""
    lab = [label] * T
    for seg_label, s0, s1 in segments:
        s0, s1 = max(int(s0), 0), min(int(s1), T)
        for t in range(s0, s1):
            lab[t] = str(seg_label)
    return lab


def read_label_file(path, where: str = "labels") -> np.ndarray:
    """The integer codes (n,) of a label file; a one-line InputError naming the file and item otherwise."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: {where}: no such label file (check the path)")
    codes = []
    for ln, line in enumerate(path.read_text().splitlines(), 1):
        for k, tok in enumerate(line.split(), 1):
            try:
                codes.append(int(tok))
            except ValueError:
                raise InputError(f"{path}: line {ln}, item {k}: {tok!r} is not an integer label code; "
                                 f"a label file holds whitespace-separated integers") from None
    if not codes:
        raise InputError(f"{path}: {where}: the label file holds no label codes")
    return np.array(codes, dtype=np.int64)


def source_timing(path: str, skeleton: str | None) -> tuple[float, int, int]:
    """(source fps, leading T-pose frames n₀, source frames) of a mocap file (memoised per process
    while the file's size and modification time stay the same)."""
    st = os.stat(path)
    return _source_timing(path, skeleton, (st.st_size, st.st_mtime_ns))


@functools.lru_cache(maxsize=32)
def _source_timing(path: str, skeleton: str | None, _stamp) -> tuple[float, int, int]:
    clip = read_mocap(path, skeleton, drop_tpose=False)
    return clip.fps, int(leading_tpose_frames(clip)), clip.n_frames


def frame_codes(codes, n_frames: int, fps: float, fps_src: float, n_src: int, tpose: int = 0,
                rate: float = 10.0, path="labels", where: str = "labels") -> np.ndarray:
    """Code (n_frames,) of each take frame: ``codes[⌊(n₀/fps_src + f/fps)·rate + ε⌋]`` (module docstring)."""
    codes = np.asarray(codes)
    expect = int(np.ceil(n_src * rate / fps_src - _EPS))
    if codes.size != expect:
        raise InputError(f"{path}: {where}: {codes.size} labels, but the {n_src}-frame take at {fps_src:g} fps "
                         f"needs {expect} (one per {1.0 / rate:g} s); use the label file of this take or set "
                         f"label_rate")
    f = np.arange(int(n_frames), dtype=np.float64)
    i = np.floor((tpose / fps_src + f / fps) * rate + _EPS).astype(np.int64)
    return codes[np.minimum(i, codes.size - 1)]


def code_names(codes, label_names=None, path="labels") -> list[str]:
    """Names of codes by ``label_names`` (default :data:`MOCAP6_CODES`); an unknown code is an error."""
    table = MOCAP6_CODES if label_names is None else {int(k): str(v) for k, v in label_names.items()}
    unknown = sorted(set(int(c) for c in np.unique(codes)) - set(table))
    if unknown:
        raise InputError(f"{path}: label codes {unknown} have no name; add them to label_names "
                         f"(known: {sorted(table)})")
    return [table[int(c)] for c in codes]


def spec_frame_labels(spec, fps: float, n_frames: int, where: str = "data") -> list[str] | None:
    """Per take-frame names (n_frames,) from ``spec.labels`` (a SequenceSpec), None when it has none."""
    if getattr(spec, "labels", None) is None:
        return None
    codes = read_label_file(spec.labels, f"{where}.labels")
    skel = None if spec.skeleton is None else str(Path(spec.skeleton).resolve())
    fps_src, n0, n_src = source_timing(str(Path(spec.file).resolve()), skel)
    fc = frame_codes(codes, n_frames, fps, fps_src, n_src, n0, spec.label_rate, spec.labels, f"{where}.labels")
    return code_names(fc, spec.label_names, spec.labels)


def spec_segments(spec, fps: float, start: int, stop: int, n_take: int, where: str = "data") -> tuple:
    """Segments ``(label, s, e)`` of take frames start:stop (counted from ``start``) of a SequenceSpec:
    the label file's labels (if any), then ``spec.segments`` painted over them; frames that neither
    covers keep ``spec.label``."""
    names = spec_frame_labels(spec, fps, n_take, where)
    base = [spec.label] * (stop - start) if names is None else list(names[start:stop])
    segs = [(s.label, s.start - start, (stop if s.stop is None else s.stop) - start) for s in spec.segments]
    lab = base
    if segs:
        painted = _segments_to_frames(segs, "\0", stop - start)
        lab = [p if p != "\0" else b for p, b in zip(painted, base)]
    return _run_length(lab)


def take_frames(spec, fps: float) -> int:
    """Frames of a SequenceSpec's take after the T-pose drop and resampling to ``fps`` (before start:stop)."""
    skel = None if spec.skeleton is None else str(Path(spec.skeleton).resolve())
    fps_src, n0, n_src = source_timing(str(Path(spec.file).resolve()), skel)
    return int(sample_positions(n_src - n0, fps_src, fps)[0].size)
