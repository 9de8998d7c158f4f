"""Acclaim ASF (skeleton) and AMC (motion) reader.

ASF: ``:units`` (``length L`` — lengths are in inches / L, the CMU convention, so 1 unit =
25.4/L mm; ``angle deg|rad``), ``:root`` (``order TX TY TZ RX RY RZ`` in any order, ``axis XYZ``,
``position``, ``orientation``), ``:bonedata`` (``begin … end`` blocks with ``name``, ``direction``,
``length``, ``axis a1 a2 a3 ORDER``, ``dof rx ry rz`` in any order, ``limits``), ``:hierarchy``.
AMC: ``:FULLY-SPECIFIED``, ``:DEGREES`` / ``:RADIANS``, then per frame its number and one line
``bone v1 v2 …`` per bone with dof values in the bone's dof order.

Completeness (an AMC states no frame count, so these are what tells a whole file from a cut one):
every frame gives every bone of the ASF that has dof (bones without dof may be left out), each with
as many values as it has dof; frame numbers count up by one; the file ends with a line end (a file
cut mid-line does not); values are finite and within the physical range of
:data:`fasttrack.motion.bvh.MAX_ABS_ANGLE_DEG` (rotations) and
:data:`fasttrack.motion.bvh.MAX_ABS_POSITION_MM` (root translation, bone lengths). A file cut
exactly at a frame boundary cannot be told from a shorter take; it reads as that take.

Acclaim semantics → the BVH-style clip of :mod:`fasttrack.motion.skeleton`
-------------------------------------------------------------------------
Rotation orders list the order of *application*, the numbers going with the letters:
``axis a1 a2 a3 XYZ`` means ``C = Rz(a3) · Ry(a2) · Rx(a1)`` (``axis a1 a2 a3 ZYX`` would be
``Rx(a3) · Ry(a2) · Rz(a1)``; CMU files use XYZ only), and ``dof rx ry rz`` with values (u, v, w) means
``M = Rz(w) · Ry(v) · Rx(u)`` (CMU's viewer and the cgspeed BVH conversion agree). The world
frame of bone b is ``F_b = F_parent · C_parent⁻¹ · C_b · M_b`` (``F_root = C_root · M_root``); bone b
starts at its parent's end and ends at ``start + F_b · C_b⁻¹ · direction_b · length_b``. With the
world-aligned frame ``G_b = F_b · C_b⁻¹`` this is exactly the BVH model with local rotation
``R_b = C_b · M_b · C_b⁻¹``, joint offset = the parent bone's vector ``direction · length`` and the
bone's own vector as its end site. The root translation is ``position + (TX, TY, TZ)``.

AMC stores no frame rate: it is taken from a header comment (``# 30 frames per second``, ``fps``)
when there is one, else 120 (the CMU capture rate), unless ``fps`` is given. The axes are mapped
like BVH (Y up, facing +Z unless the rest pose says otherwise, :mod:`fasttrack.motion.bvh`).
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import to_float
from .bvh import MAX_ABS_ANGLE_DEG, MAX_ABS_POSITION_MM, _infer_axes
from .families import detect_family
from .skeleton import MM_PER_INCH, Clip, Skeleton, axes_matrix, euler_to_matrix

#: frame rate assumed for an AMC file whose header does not state one (the CMU capture rate)
DEFAULT_AMC_FPS = 120.0

#: the header keywords of an AMC file
AMC_KEYWORDS = (":FULLY-SPECIFIED", ":DEGREES", ":RADIANS")

_FPS_RE = re.compile(r"(\d+(?:\.\d+)?)\s*(?:frames\s+per\s+second|fps|hz)\b", re.IGNORECASE)


@dataclass
class _Bone:
    name: str
    line: int
    direction: np.ndarray = field(default_factory=lambda: np.zeros(3))
    length: float = 0.0
    axis: np.ndarray = field(default_factory=lambda: np.zeros(3))
    axis_order: str = "XYZ"
    dof: tuple[str, ...] = ()


@dataclass(frozen=True)
class AsfSkeleton:
    """An ASF skeleton converted to a :class:`Skeleton`, plus what AMC parsing needs."""
    skeleton: Skeleton
    path: str
    dof: dict                  # bone name → dof tuple ('rx', 'ty', ...), root included
    conj: np.ndarray           # (J, 3, 3) C_b in world (Z-up) axes, so R_b = C_b M_b C_bᵀ
    angle_scale: float         # radians per file angle unit (from :units angle)
    units_mm: float
    S: np.ndarray              # file → world axis map


def _err(name, line, msg):
    raise InputError(f"{name}: line {line}: {msg}")


def _floats(name, line, toks, n, what):
    if len(toks) < n:
        _err(name, line, f"expected {n} numbers for {what}, got {len(toks)}")
    try:
        v = np.array([to_float(t) for t in toks[:n]])
    except ValueError:
        _err(name, line, f"expected {n} numbers for {what}, got {' '.join(toks[:n])!r}")
    if not np.all(np.isfinite(v)):
        _err(name, line, f"{what} is not finite")
    return v


def _order(name, line, s, what):
    s = s.upper()
    if sorted(s) != ["X", "Y", "Z"]:
        _err(name, line, f"{what}: expected a rotation order such as XYZ, got {s!r}")
    return s


def read_asf(path, units_mm: float | None = None, up: str | None = None, forward: str | None = None) -> AsfSkeleton:
    """Parse an ASF skeleton (see the module docstring for the conventions)."""
    path = Path(path)
    name = path.name
    if not path.is_file():
        raise InputError(f"{path}: no such ASF skeleton file (pass --skeleton FILE.asf)")
    lines = path.read_text(errors="replace").splitlines()
    length_unit, angle_deg = 1.0, True
    root_order, root_axis = ("TX", "TY", "TZ", "RX", "RY", "RZ"), "XYZ"
    root_pos, root_ori = np.zeros(3), np.zeros(3)
    bones: list[_Bone] = []
    hierarchy: list[tuple[int, list[str]]] = []
    section = None
    cur: _Bone | None = None
    in_limits = False
    hierarchy_end = False
    seen = set()
    for ln, raw in enumerate(lines, start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        toks = line.split()
        key = toks[0].lower()
        if key.startswith(":"):
            section = key
            seen.add(section)
            in_limits = False
            if section in (":version", ":name"):
                section = None
            continue
        if section == ":units":
            if key == "length":
                length_unit = _floats(name, ln, toks[1:], 1, "the length unit")[0]
                if length_unit <= 0:
                    _err(name, ln, "length unit must be positive")
            elif key == "angle":
                if len(toks) < 2 or toks[1].lower() not in ("deg", "rad"):
                    _err(name, ln, f"angle unit must be 'deg' or 'rad', got {' '.join(toks[1:])!r}")
                angle_deg = toks[1].lower() == "deg"
        elif section == ":root":
            if key == "order":
                root_order = tuple(t.upper() for t in toks[1:])
                bad = [t for t in root_order if t not in ("TX", "TY", "TZ", "RX", "RY", "RZ")]
                if bad or len(set(root_order)) != len(root_order):
                    _err(name, ln, f"root order: expected a permutation of TX TY TZ RX RY RZ, got {line[5:].strip()!r}")
            elif key == "axis":
                root_axis = _order(name, ln, toks[1] if len(toks) > 1 else "", "root axis")
            elif key == "position":
                root_pos = _floats(name, ln, toks[1:], 3, "the root position")
            elif key == "orientation":
                root_ori = _floats(name, ln, toks[1:], 3, "the root orientation")
        elif section == ":bonedata":
            if key == "begin":
                if cur is not None:
                    _err(name, ln, "'begin' inside a bone block (missing 'end' before it)")
                cur = _Bone(name="", line=ln)
                in_limits = False
            elif key == "end":
                if cur is None:
                    _err(name, ln, "'end' without 'begin'")
                if not cur.name:
                    _err(name, ln, f"bone block from line {cur.line} has no 'name'")
                bones.append(cur)
                cur = None
            elif cur is None:
                _err(name, ln, f"expected 'begin', got {toks[0]!r}")
            elif key == "id":
                pass
            elif key == "name":
                if len(toks) < 2:
                    _err(name, ln, "bone 'name' needs a value")
                cur.name = toks[1]
            elif key == "direction":
                cur.direction = _floats(name, ln, toks[1:], 3, "the bone direction")
            elif key == "length":
                cur.length = _floats(name, ln, toks[1:], 1, "the bone length")[0]
            elif key == "axis":
                cur.axis = _floats(name, ln, toks[1:], 3, "the bone axis")
                if len(toks) < 5:
                    _err(name, ln, "bone axis needs three angles and an order (e.g. 'axis 0 0 20 XYZ')")
                cur.axis_order = _order(name, ln, toks[4], "bone axis")
            elif key == "dof":
                d = tuple(t.lower() for t in toks[1:])
                bad = [t for t in d if t not in ("rx", "ry", "rz", "tx", "ty", "tz", "l")]
                if bad:
                    _err(name, ln, f"unknown dof {bad[0]!r} (expected rx ry rz tx ty tz l)")
                if any(t in ("tx", "ty", "tz", "l") for t in d):
                    _err(name, ln, f"bone {cur.name!r}: translation/length dofs are not supported "
                                   "(only the root may translate)")
                cur.dof = d
                in_limits = False
            elif key == "limits":
                in_limits = True
            elif key in ("bodymass", "cofmass"):
                pass
            elif in_limits and toks[0].startswith("("):
                pass
            else:
                _err(name, ln, f"unknown bone field {toks[0]!r}")
        elif section == ":hierarchy":
            if key == "begin":
                continue
            if key == "end":
                hierarchy_end = True
                continue
            if hierarchy_end:
                _err(name, ln, f"hierarchy line {toks[0]!r} after the hierarchy's 'end'")
            hierarchy.append((ln, toks))
        elif section == ":documentation" or section is None:
            continue
        else:
            _err(name, ln, f"unknown section {section!r}")
    if cur is not None:
        _err(name, len(lines), f"bone block from line {cur.line} has no 'end' (file truncated?)")
    for sec in (":bonedata", ":hierarchy"):
        if sec not in seen:
            raise InputError(f"{name}: no {sec} section (not an ASF skeleton?)")
    if not hierarchy_end:
        _err(name, len(lines), "the :hierarchy has no 'end' (file truncated?); end it with a line 'end'")
    by_name = {}
    for b in bones:
        if b.name in by_name or b.name == "root":
            _err(name, b.line, f"bone name {b.name!r} is used twice")
        nd = np.linalg.norm(b.direction)
        if nd < 1e-9:
            if b.length > 0:
                _err(name, b.line, f"bone {b.name!r} has a zero direction (give a unit 'direction')")
        else:
            b.direction = b.direction / nd          # the file's directions are unit up to ~1e-6
        by_name[b.name] = b
    children: dict[str, list[str]] = {}
    parent_of: dict[str, str] = {}
    for ln, toks in hierarchy:
        par = toks[0]
        if par != "root" and par not in by_name:
            _err(name, ln, f"hierarchy: unknown bone {par!r}")
        for c in toks[1:]:
            if c not in by_name:
                _err(name, ln, f"hierarchy: unknown bone {c!r}")
            if c in parent_of:
                _err(name, ln, f"hierarchy: bone {c!r} has two parents")
            parent_of[c] = par
            children.setdefault(par, []).append(c)
    # depth-first order from the root (parent < child)
    order = ["root"]
    stack = list(reversed(children.get("root", [])))
    while stack:
        b = stack.pop()
        order.append(b)
        stack.extend(reversed(children.get(b, [])))
    missing = [b.name for b in bones if b.name not in parent_of]
    if missing:
        raise InputError(f"{name}: bone {missing[0]!r} is not in the :hierarchy (add it under its parent)")
    index = {n: i for i, n in enumerate(order)}
    J = len(order)
    scale = np.pi / 180.0 if angle_deg else 1.0
    parents = np.array([-1] + [index[parent_of[n]] for n in order[1:]], dtype=np.int64)
    vec = np.zeros((J, 3))
    C = np.zeros((J, 3, 3))
    C[0] = euler_to_matrix((root_ori * scale)[::-1], root_axis[::-1])   # applied in listed order
    dof = {"root": tuple(t.lower() for t in root_order)}
    for n in order[1:]:
        b = by_name[n]
        j = index[n]
        vec[j] = b.direction * b.length
        C[j] = euler_to_matrix((b.axis * scale)[::-1], b.axis_order[::-1])
        dof[n] = b.dof
    offsets = np.zeros((J, 3))
    offsets[0] = root_pos
    for j in range(1, J):
        offsets[j] = vec[parents[j]]
    names = tuple(order)
    family = detect_family(names)
    f_ax, u_ax = _infer_axes(list(names), list(parents), offsets, vec, family)
    S = axes_matrix(forward or f_ax, up or u_ax)
    mm = MM_PER_INCH / length_unit if units_mm is None else float(units_mm)
    for b in bones:
        if abs(b.length) * mm > MAX_ABS_POSITION_MM:
            _err(name, b.line, f"bone {b.name!r}: length {b.length:g} ({abs(b.length) * mm:.3g} mm) is beyond "
                               f"the physical range of {MAX_ABS_POSITION_MM:g} mm; fix the length or the :units")
    if np.abs(root_pos).max() * mm > MAX_ABS_POSITION_MM:
        raise InputError(f"{name}: :root position {' '.join(f'{v:g}' for v in root_pos)} is beyond the physical "
                         f"range of {MAX_ABS_POSITION_MM:g} mm; fix the position or the :units")
    skel = Skeleton(names=names, parents=parents, offsets=(offsets @ S.T) * mm, end_sites=(vec @ S.T) * mm,
                    family=family)
    return AsfSkeleton(skeleton=skel, path=str(path), dof=dof, conj=S @ C @ S.T, angle_scale=scale,
                       units_mm=mm, S=S)


def find_asf(amc_path) -> Path:
    """The ASF for an AMC: ``<subject>.asf`` (AMC name before '_') or a single ``*.asf``, here or up two folders."""
    amc_path = Path(amc_path)
    subject = amc_path.stem.split("_")[0]
    for folder in (amc_path.parent, amc_path.parent.parent, amc_path.parent.parent.parent):
        cand = folder / f"{subject}.asf"
        if cand.is_file():
            return cand
        found = sorted(folder.glob("*.asf"))
        if len(found) == 1:
            return found[0]
    raise InputError(f"{amc_path}: no ASF skeleton found next to it (pass --skeleton FILE.asf)")


def _check_amc_complete(name, lines, raw_text, frames, starts, asf: AsfSkeleton) -> None:
    """Refuse an AMC without frames, one cut mid-line, or a frame that lacks a bone with dof."""
    if not frames:
        raise InputError(f"{name}: line {len(lines)}: no frames (file truncated or not an AMC?)")
    tail = raw_text.rstrip(" \t")
    if tail and tail[-1] not in "\r\n":
        _err(name, len(lines), "the last line has no line end (file cut mid-line?); if the file is whole, "
                               "end it with a newline")
    needed = [b for b in asf.skeleton.names if asf.dof.get(b, ())]
    for (num, ln), fr in zip(starts, frames):
        missing = [b for b in needed if b not in fr]
        if missing:
            more = f" and {len(missing) - 3} more" if len(missing) > 3 else ""
            _err(name, ln, f"frame {num} has no line for bone(s) {', '.join(map(repr, missing[:3]))}{more} "
                           f"(every frame must give every bone of {Path(asf.path).name} that has dof; file "
                           f"truncated or a line deleted?)")


def _check_amc_range(name, bone, d, vals, line_of, asf: AsfSkeleton, degrees: bool) -> None:
    """Refuse rotations beyond ±MAX_ABS_ANGLE_DEG and root translations beyond ±MAX_ABS_POSITION_MM.

    ``vals`` (F, len(d)) are the bone's values in file units; ``line_of[f][bone]`` its line in frame f.
    """
    max_angle = MAX_ABS_ANGLE_DEG if degrees else float(np.radians(MAX_ABS_ANGLE_DEG))
    for i, t in enumerate(d):
        lim = max_angle if t.startswith("r") else MAX_ABS_POSITION_MM / asf.units_mm
        bad = np.flatnonzero(np.abs(vals[:, i]) > lim)
        if bad.size:
            f = int(bad[0])
            v = vals[f, i]
            what = (f"{v:g} {'degrees' if degrees else 'radians'} is beyond the physical range of "
                    f"±{max_angle:g}" if t.startswith("r") else
                    f"{v:g} ({abs(v) * asf.units_mm:.3g} mm) is beyond the physical range of "
                    f"±{MAX_ABS_POSITION_MM:g} mm")
            _err(name, line_of[f][bone], f"bone {bone!r}: {t} = {what}; fix the value")


def read_amc(path, asf: AsfSkeleton, fps: float | None = None) -> Clip:
    """Parse an AMC motion file against ``asf`` into a Z-up, millimetre clip (T-pose kept)."""
    path = Path(path)
    name = path.name
    if not path.is_file():
        raise InputError(f"{path}: no such AMC file (check the path)")
    raw_text = path.read_text(errors="replace")
    lines = raw_text.splitlines()
    sk = asf.skeleton
    index = {n: i for i, n in enumerate(sk.names)}
    degrees = True
    header_fps = None
    frames: list[dict] = []
    starts: list[tuple[int, int]] = []          # (frame number, its line) of every frame
    line_of: list[dict] = []                    # per frame: bone → its line
    cur = cur_lines = None
    expected = 1
    for ln, raw in enumerate(lines, start=1):
        s = raw.strip()
        if not s:
            continue
        if s.startswith("#"):
            if not frames:
                m = _FPS_RE.search(s)
                if m and header_fps is None:
                    header_fps = float(m.group(1))
            continue
        if s.startswith(":"):
            k = s.split()[0].upper()
            if frames:
                _err(name, ln, f"header keyword {k!r} after the first frame; move it before frame "
                               f"{starts[0][0]}")
            if k not in AMC_KEYWORDS:
                _err(name, ln, f"unknown AMC keyword {k!r} (expected {', '.join(AMC_KEYWORDS)})")
            if k == ":RADIANS":
                degrees = False
            elif k == ":DEGREES":
                degrees = True
            continue
        toks = s.split()
        if len(toks) == 1 and toks[0].isascii() and toks[0].isdigit():
            num = int(toks[0])
            if frames and num != expected:
                _err(name, ln, f"frame number {num} out of sequence (expected {expected}; frame "
                               f"{expected - 1} at line {starts[-1][1]}); number the frames consecutively")
            expected = num + 1
            cur = {}
            cur_lines = {}
            frames.append(cur)
            line_of.append(cur_lines)
            starts.append((num, ln))
            continue
        if cur is None:
            _err(name, ln, f"expected a frame number before {toks[0]!r}")
        bone = toks[0]
        if bone not in index:
            _err(name, ln, f"unknown bone {bone!r} (not in {Path(asf.path).name}; wrong skeleton?)")
        d = asf.dof.get(bone, ())
        if len(toks) - 1 != len(d):
            _err(name, ln, f"bone {bone!r}: expected {len(d)} values ({' '.join(d) or 'no dof'}), got {len(toks) - 1}")
        try:
            vals = np.array([to_float(t) for t in toks[1:]])
        except ValueError:
            _err(name, ln, f"bone {bone!r}: expected numbers, got {' '.join(toks[1:])!r}")
        if not np.all(np.isfinite(vals)):
            _err(name, ln, f"bone {bone!r}: NaN or infinite value")
        if bone in cur:
            _err(name, ln, f"bone {bone!r} given twice in frame {expected - 1}")
        cur[bone] = vals
        cur_lines[bone] = ln
    F = len(frames)
    _check_amc_complete(name, lines, raw_text, frames, starts, asf)
    J = sk.n_joints
    ascale = np.pi / 180.0 if degrees else 1.0
    R = np.empty((F, J, 3, 3))
    root_t = np.zeros((F, 3))
    for j, bone in enumerate(sk.names):
        d = asf.dof.get(bone, ())
        vals = np.array([fr.get(bone, np.zeros(len(d))) for fr in frames]).reshape(F, len(d))
        _check_amc_range(name, bone, d, vals, line_of, asf, degrees)
        rot = [(i, t[1]) for i, t in enumerate(d) if t.startswith("r")]
        if rot:
            # dof listed in application order: M = R_last · … · R_first
            axes = "".join(a for _, a in rot)[::-1]
            ang = vals[:, [i for i, _ in rot][::-1]] * ascale
            M = euler_to_matrix(ang, axes)
        else:
            M = np.broadcast_to(np.eye(3), (F, 3, 3))
        if bone == "root":
            for i, t in enumerate(d):
                if t.startswith("t"):
                    root_t[:, "xyz".index(t[1])] = vals[:, i]
        Mw = asf.S @ M @ asf.S.T
        C = asf.conj[j]
        R[:, j] = C @ Mw @ C.T
    root_t = (root_t @ asf.S.T) * asf.units_mm
    rate = float(fps) if fps is not None else (header_fps or DEFAULT_AMC_FPS)
    return Clip(skeleton=sk, fps=rate, rotations=R, root_translation=root_t, source=str(path))
