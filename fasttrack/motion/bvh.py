"""BVH (Biovision hierarchy) reader and writer.

Grammar read: ``HIERARCHY``, ``ROOT name { OFFSET x y z  CHANNELS n c1..cn  (JOINT ... | End Site
{ OFFSET x y z })* }``, ``MOTION``, ``Frames: F``, ``Frame Time: dt``, then F rows of the channel
values (degrees, lengths in the file's unit). Any channel order per joint: the rotation channels
of a joint, in the order listed, give ``R = R_c1 · R_c2 · R_c3`` (BVH semantics). The root's
position is ``OFFSET + (Xposition, Yposition, Zposition)``. Position channels on other joints
replace the joint's OFFSET: constant ones in the skeleton, moving ones frame by frame
(``Clip.joint_offsets``; e.g. a static root whose child ``Hips`` carries the body's translation).

Axes and units (see :mod:`fasttrack.motion.skeleton`): BVH states neither. When the joint names
belong to a known family (:mod:`fasttrack.motion.families`) the up axis is the signed coordinate
axis closest to ankle-midpoint → head-top in the rest pose and the forward axis the one closest
to ankle → toe; otherwise Y up and +Z forward (the usual BVH custom). The unit is inferred from
the rest stature: of mm, cm, m, inch and the CMU unit (1/0.45 inch, the cgspeed CMU
conversion), the one giving a stature closest to 1.7 m (log scale); ``units_mm`` overrides it.
The rate ``1 / Frame Time`` is snapped to the nearest integer when within 1e-4 of it.

Completeness and range: the row count must equal ``Frames:``, every row must hold one value per
channel, and every value must be a plain finite number within the physical range: rotations within
±:data:`MAX_ABS_ANGLE_DEG` degrees, positions and offsets within ±:data:`MAX_ABS_POSITION_MM` mm
(after the unit is known), so a damaged value such as 1e308 is refused, not tracked.

Errors name the file and line: ``02_01.bvh: line 57: expected 'OFFSET', got 'OFSET'``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import atomic_path, is_number, to_float
from .families import detect_family, resolve_points
from .skeleton import (CMU_UNIT_MM, MM_PER_INCH, Clip, Skeleton, axes_indices, axes_matrix, dominant_axis,
                       euler_to_matrix, matrix_to_euler)

#: candidate units (mm per file unit) for inference from the stature
UNIT_CANDIDATES = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "inch": MM_PER_INCH, "cmu": CMU_UNIT_MM}
#: the stature the unit inference aims at (mm)
TYPICAL_STATURE_MM = 1700.0

#: the physical range of a mocap rotation value: 100 turns (CMU files stay within ±330 degrees)
MAX_ABS_ANGLE_DEG = 36000.0
#: the physical range of a mocap position or length: 1 km (a capture volume is a few metres)
MAX_ABS_POSITION_MM = 1.0e6

#: relative tolerance for snapping 1 / Frame Time onto an integer rate (BVH stores ~7 digits)
FPS_SNAP = 1e-4

_ROT = {"xrotation": "x", "yrotation": "y", "zrotation": "z"}
_POS = {"xposition": 0, "yposition": 1, "zposition": 2}


class _Tokens:
    """Whitespace tokens of the hierarchy part, each with its line number."""

    def __init__(self, name: str, lines: list[str]):
        self.name = name
        self.items = []
        for ln, line in enumerate(lines, start=1):
            for tok in line.split():
                self.items.append((tok, ln))
        self.pos = 0

    def error(self, msg: str, line: int | None = None):
        if line is None:
            line = self.items[min(self.pos, len(self.items) - 1)][1] if self.items else 1
        raise InputError(f"{self.name}: line {line}: {msg}")

    def peek(self):
        return self.items[self.pos][0] if self.pos < len(self.items) else None

    def next(self, what: str = "a token"):
        if self.pos >= len(self.items):
            last = self.items[-1][1] if self.items else 1
            raise InputError(f"{self.name}: line {last}: unexpected end of file, expected {what} (file truncated?)")
        tok, ln = self.items[self.pos]
        self.pos += 1
        return tok, ln

    def expect(self, word: str):
        tok, ln = self.next(repr(word))
        if tok.upper() != word.upper():
            self.error(f"expected {word!r}, got {tok!r}", ln)
        return ln

    def number(self, what: str) -> float:
        tok, ln = self.next(what)
        try:
            v = to_float(tok)
        except ValueError:
            self.error(f"expected a number ({what}), got {tok!r}", ln)
        if not np.isfinite(v):
            self.error(f"{what} is {tok} (expected a finite number)", ln)
        return v

    def integer(self, what: str) -> int:
        tok, ln = self.next(what)
        try:
            return int(tok)
        except ValueError:
            self.error(f"expected an integer ({what}), got {tok!r}", ln)


def _parse_hierarchy(tk: _Tokens):
    names, parents, offsets, ends, channels, chan_lines = [], [], [], [], [], []

    def joint(parent: int):
        name_tok, _ = tk.next("a joint name")
        if name_tok == "{":
            tk.error("missing joint name before '{'")
        j = len(names)
        names.append(name_tok)
        parents.append(parent)
        ends.append(np.zeros(3))
        tk.expect("{")
        tk.expect("OFFSET")
        offsets.append(np.array([tk.number("OFFSET x"), tk.number("OFFSET y"), tk.number("OFFSET z")]))
        ln = tk.expect("CHANNELS")
        n = tk.integer("the channel count")
        if n < 0 or n > 9:
            tk.error(f"CHANNELS {n}: expected between 0 and 9 channels", ln)
        ch = []
        for _ in range(n):
            tok, cl = tk.next("a channel name")
            t = tok.lower()
            if t not in _ROT and t not in _POS:
                tk.error(f"unknown channel {tok!r} (expected Xposition..Zposition, Xrotation..Zrotation)", cl)
            ch.append(t)
        if len(set(ch)) != len(ch):
            tk.error(f"joint {name_tok!r}: repeated channel in {' '.join(ch)}", ln)
        channels.append(ch)
        chan_lines.append(ln)
        while True:
            tok, ln = tk.next("'JOINT', 'End Site' or '}'")
            u = tok.upper()
            if u == "JOINT":
                joint(j)
            elif u == "END":
                tk.expect("Site")
                tk.expect("{")
                tk.expect("OFFSET")
                ends[j] = np.array([tk.number("OFFSET x"), tk.number("OFFSET y"), tk.number("OFFSET z")])
                tk.expect("}")
            elif u == "}":
                return
            else:
                tk.error(f"expected 'JOINT', 'End Site' or '}}', got {tok!r}", ln)

    tk.expect("HIERARCHY")
    tok, ln = tk.next("'ROOT'")
    if tok.upper() != "ROOT":
        tk.error(f"expected 'ROOT', got {tok!r}", ln)
    joint(-1)
    if tk.peek() is not None and tk.peek().upper() == "ROOT":
        tk.error("a second ROOT: only one skeleton per file is supported")
    return names, parents, offsets, ends, channels, chan_lines


def _infer_axes(names, parents, offsets, ends, family):
    """(forward, up) signed axes of the file from the rest pose (see the module docstring)."""
    if not family:
        return "+z", "+y"
    J = len(names)
    p = np.zeros((J, 3))
    for j in range(J):
        p[j] = offsets[j] + (p[parents[j]] if parents[j] >= 0 else 0.0)
    sk = Skeleton(names=tuple(names), parents=np.array(parents), offsets=np.array(offsets),
                  end_sites=np.array(ends), family=family)
    pts = resolve_points(sk, ("head", "l_ankle", "r_ankle", "l_toe", "r_toe"), "")

    def at(k):
        j, end = pts[k]
        return p[j] + (sk.end_sites[j] if end else 0.0)
    ankle = 0.5 * (at("l_ankle") + at("r_ankle"))
    up = dominant_axis(at("head") - ankle)
    ua = axes_indices(up[1])[0]
    fv = 0.5 * (at("l_toe") + at("r_toe")) - ankle
    fv[ua] = 0.0
    return dominant_axis(fv), up


def infer_units_mm(stature_units: float) -> float:
    """The candidate unit (mm per file unit) whose stature is closest to 1.7 m on a log scale."""
    if not stature_units > 0:
        return 1.0
    best = min(UNIT_CANDIDATES.values(), key=lambda u: abs(np.log(stature_units * u / TYPICAL_STATURE_MM)))
    return float(best)


def _stature(names, parents, offsets, ends, up_axis: np.ndarray) -> float:
    J = len(names)
    p = np.zeros((J, 3))
    for j in range(J):
        p[j] = offsets[j] + (p[parents[j]] if parents[j] >= 0 else 0.0)
    pts = np.concatenate([p, p + np.asarray(ends)])
    h = pts @ up_axis
    return float(h.max() - h.min())


def read_bvh(path, units_mm: float | None = None, up: str | None = None, forward: str | None = None) -> Clip:
    """Read a BVH file into a Z-up, millimetre :class:`~fasttrack.motion.skeleton.Clip` (T-pose kept)."""
    path = Path(path)
    name = path.name
    try:
        text = path.read_text(errors="replace")
    except OSError as e:
        raise InputError(f"{path}: cannot read ({e.strerror})") from None
    lines = text.splitlines()
    motion_line = None
    for i, line in enumerate(lines):
        if line.strip().upper() == "MOTION":
            motion_line = i
            break
    if motion_line is None:
        raise InputError(f"{name}: line {len(lines)}: no 'MOTION' section (file truncated or not a BVH)")
    tk = _Tokens(name, lines[:motion_line])
    names, parents, offsets, ends, channels, chan_lines = _parse_hierarchy(tk)
    if tk.peek() is not None:
        tok, ln = tk.next()
        tk.error(f"expected 'MOTION' after the hierarchy, got {tok!r}", ln)

    # --- MOTION header
    ln = motion_line + 1

    def header(k, key):
        if k >= len(lines):
            raise InputError(f"{name}: line {k}: unexpected end of file, expected '{key}' (file truncated?)")
        s = lines[k].strip()
        if not s.lower().replace(" ", "").startswith(key.lower().replace(" ", "")):
            raise InputError(f"{name}: line {k + 1}: expected '{key} ...', got {s[:40]!r}")
        return s.split(":", 1)[1].strip() if ":" in s else ""
    k = ln
    while k < len(lines) and not lines[k].strip():
        k += 1
    frames_line = k + 1
    v = header(k, "Frames:")
    try:
        n_frames = int(v)
    except ValueError:
        raise InputError(f"{name}: line {k + 1}: expected an integer frame count, got {v!r}") from None
    if n_frames < 0:
        raise InputError(f"{name}: line {k + 1}: negative frame count {n_frames}")
    k += 1
    v = header(k, "Frame Time:")
    try:
        dt = float(v)
    except ValueError:
        raise InputError(f"{name}: line {k + 1}: expected the frame time in seconds, got {v!r}") from None
    if not (dt > 0 and np.isfinite(dt)):
        raise InputError(f"{name}: line {k + 1}: frame time must be positive, got {v!r}")
    first_data = k + 1

    # --- MOTION rows
    n_ch = sum(len(c) for c in channels)
    rows = [(i, lines[i]) for i in range(first_data, len(lines)) if lines[i].strip()]
    data = None
    if len(rows) == n_frames:
        try:
            joined = " ".join(r for _, r in rows)
            # '_' and non-ASCII digits are damage that float() would still read (see fasttrack.io.to_float)
            data = None if ("_" in joined or not joined.isascii()) else np.array(joined.split(), dtype=np.float64)
        except ValueError:
            data = None
        if data is not None and data.size != n_frames * n_ch:
            data = None
    if data is None:   # locate the first bad row
        if len(rows) < n_frames:
            raise InputError(f"{name}: line {len(lines)}: expected {n_frames} frames (Frames: line {frames_line}), "
                             f"found {len(rows)} (file truncated? fix the Frames: count)")
        for i, r in rows:
            toks = r.split()
            if len(toks) != n_ch:
                raise InputError(f"{name}: line {i + 1}: expected {n_ch} channel values, got {len(toks)}")
            try:
                [to_float(t) for t in toks]
            except ValueError:
                bad = next(t for t in toks if not is_number(t))
                raise InputError(f"{name}: line {i + 1}: expected a number, got {bad!r}") from None
        raise InputError(f"{name}: line {rows[n_frames][0] + 1}: more frame rows than Frames: {n_frames} "
                         f"(fix the Frames: count)")
    data = data.reshape(n_frames, n_ch)
    if not np.all(np.isfinite(data)):
        f = int(np.flatnonzero(~np.all(np.isfinite(data), axis=1))[0])
        raise InputError(f"{name}: line {rows[f][0] + 1}: frame {f} holds a NaN or infinite value")
    _check_rotation_range(name, data, channels, rows)

    # --- channels → local rotations and root translation (file axes and units)
    J = len(names)
    offsets = np.array(offsets, dtype=np.float64)
    ends = np.array(ends, dtype=np.float64)
    R = np.empty((n_frames, J, 3, 3))
    root_t = np.zeros((n_frames, 3))
    joint_t = None                       # (F, J, 3) per-frame offsets when a non-root joint translates
    col = 0
    for j in range(J):
        ch = channels[j]
        rot_cols = [col + i for i, c in enumerate(ch) if c in _ROT]
        axes = "".join(_ROT[c] for c in ch if c in _ROT)
        if axes:
            R[:, j] = euler_to_matrix(np.radians(data[:, rot_cols]), axes)
        else:
            R[:, j] = np.eye(3)
        for i, c in enumerate(ch):
            if c in _POS:
                vals = data[:, col + i]
                if parents[j] < 0:
                    root_t[:, _POS[c]] = vals
                else:
                    if n_frames and np.ptp(vals) > 1e-6 * max(1.0, np.abs(vals).max()):
                        # a translating joint (e.g. a static root with the body's motion on its child):
                        # its position channels replace its OFFSET frame by frame (Clip.joint_offsets)
                        if joint_t is None:
                            joint_t = np.broadcast_to(offsets, (n_frames, J, 3)).copy()
                        joint_t[:, j, _POS[c]] = vals
                    elif n_frames:
                        offsets[j, _POS[c]] = vals[0]
                        if joint_t is not None:
                            joint_t[:, j, _POS[c]] = vals[0]
        col += len(ch)

    # --- axes and units
    family = detect_family(names)
    f_ax, u_ax = _infer_axes(names, parents, offsets, ends, family)
    S = axes_matrix(forward or f_ax, up or u_ax)
    if units_mm is None:
        units_mm = infer_units_mm(_stature(names, parents, offsets, ends, S[2]))
    units_mm = float(units_mm)
    _check_position_range(name, data, channels, rows, offsets, ends, units_mm, chan_lines, names)
    R = S @ R @ S.T
    skel = Skeleton(names=tuple(names), parents=np.array(parents, dtype=np.int64),
                    offsets=(offsets @ S.T) * units_mm, end_sites=(ends @ S.T) * units_mm, family=family)
    return Clip(skeleton=skel, fps=snap_fps(1.0 / dt), rotations=R, root_translation=(root_t @ S.T) * units_mm,
                source=str(path), joint_offsets=None if joint_t is None else (joint_t @ S.T) * units_mm,
                info=f"{up or u_ax} up, {forward or f_ax} forward, {units_mm:g} mm per unit"
                     + ("" if up or forward or family else " (BVH custom: no known family to infer from)"))


def _check_rotation_range(name, data, channels, rows) -> None:
    """Refuse a rotation value beyond ±MAX_ABS_ANGLE_DEG degrees (names its row and channel)."""
    flat = [c for ch in channels for c in ch]
    rot = np.array([c in _ROT for c in flat], dtype=bool)
    if not rot.any() or data.size == 0:
        return
    bad = np.abs(data[:, rot]) > MAX_ABS_ANGLE_DEG
    if bad.any():
        f, i = (int(v[0]) for v in np.nonzero(bad))
        raise InputError(f"{name}: line {rows[f][0] + 1}: frame {f}: rotation value {data[f, rot][i]:g} is beyond "
                         f"the physical range of ±{MAX_ABS_ANGLE_DEG:g} degrees; fix the value")


def _check_position_range(name, data, channels, rows, offsets, ends, units_mm, chan_lines, names) -> None:
    """Refuse offsets and position values beyond ±MAX_ABS_POSITION_MM once the unit is known."""
    lim = MAX_ABS_POSITION_MM / units_mm
    for j in range(len(offsets)):
        if np.abs(offsets[j]).max() > lim or np.abs(ends[j]).max() > lim:
            raise InputError(f"{name}: line {chan_lines[j]}: an OFFSET of joint {names[j]!r} is beyond the physical range of "
                             f"±{MAX_ABS_POSITION_MM:g} mm; fix the value")
    flat = [c for ch in channels for c in ch]
    pos = np.array([c in _POS for c in flat], dtype=bool)
    if not pos.any() or data.size == 0:
        return
    bad = np.abs(data[:, pos]) > lim
    if bad.any():
        f, i = (int(v[0]) for v in np.nonzero(bad))
        raise InputError(f"{name}: line {rows[f][0] + 1}: frame {f}: position value {data[f, pos][i]:g} "
                         f"({abs(data[f, pos][i]) * units_mm:.3g} mm) is beyond the physical range of "
                         f"±{MAX_ABS_POSITION_MM:g} mm; fix the value")


def snap_fps(fps: float) -> float:
    """A rate within :data:`FPS_SNAP` (relative) of an integer is that integer (``Frame Time: .0083333`` → 120)."""
    r = round(fps)
    return float(r) if r > 0 and abs(fps - r) <= FPS_SNAP * r else float(fps)


def write_bvh(path, clip: Clip, orders="ZYX", units_mm: float = 10.0, decimals: int = 10) -> None:
    """Write ``clip`` as a Y-up BVH (the inverse of :func:`read_bvh`'s axis map), atomically.

    ``orders`` is one Euler axis string for every joint or a sequence of J strings (the joint's
    rotation channel order, e.g. ``"ZXY"``); lengths are written in units of ``units_mm`` mm.
    Every joint gets 3 rotation channels; the root also gets Xposition Yposition Zposition.
    """
    sk = clip.skeleton
    J = sk.n_joints
    order_list = [orders] * J if isinstance(orders, str) else list(orders)
    if len(order_list) != J:
        raise ValueError(f"write_bvh: {len(order_list)} orders for {J} joints")
    S = axes_matrix("+z", "+y")          # file → world; the file gets Y up, facing +Z
    off = (sk.offsets / units_mm) @ S    # world → file: v_file = Sᵀ v_world, rows: v @ S
    end = (sk.end_sites / units_mm) @ S
    Rf = np.swapaxes(S, 0, 1) @ clip.rotations @ S
    fmt = f"{{:.{decimals}g}}"
    kids = [sk.children(j) for j in range(J)]
    out = ["HIERARCHY"]
    dfs = []                             # the file's joint (and channel) order

    def emit(j, depth):
        dfs.append(j)
        ind = "\t" * depth
        kw = "ROOT" if sk.parents[j] < 0 else "JOINT"
        out.append(f"{ind}{kw} {sk.names[j]}")
        out.append(ind + "{")
        out.append(f"{ind}\tOFFSET " + " ".join(fmt.format(v) for v in off[j]))
        rot = " ".join(f"{a.upper()}rotation" for a in order_list[j])
        if sk.parents[j] < 0:
            out.append(f"{ind}\tCHANNELS 6 Xposition Yposition Zposition {rot}")
        else:
            out.append(f"{ind}\tCHANNELS 3 {rot}")
        for c in kids[j]:
            emit(c, depth + 1)
        if not kids[j] or np.any(sk.end_sites[j] != 0):
            out.append(f"{ind}\tEnd Site")
            out.append(f"{ind}\t" + "{")
            out.append(f"{ind}\t\tOFFSET " + " ".join(fmt.format(v) for v in end[j]))
            out.append(f"{ind}\t" + "}")
        out.append(ind + "}")
    emit(0, 0)
    out.append("MOTION")
    out.append(f"Frames: {clip.n_frames}")
    out.append(f"Frame Time: {1.0 / clip.fps:.12g}")
    cols = []
    for j in dfs:
        if sk.parents[j] < 0:
            cols.append(((clip.root_translation / units_mm) @ S))
        prin, _ = matrix_to_euler(Rf[:, j], order_list[j])
        cols.append(np.degrees(prin))
    table = np.concatenate(cols, axis=1)
    for row in table:
        out.append(" ".join(fmt.format(v) for v in row))
    with atomic_path(path) as tmp:
        Path(tmp).write_text("\n".join(out) + "\n")
