"""Camera calibration files: HumanEva-style ``.cal`` text and OpenCV-style JSON / YAML.

Both forms describe a :class:`~fasttrack.vision.camera.Camera`: world in mm,
``X_c = R·X + T``, Bouguet/OpenCV distortion ``kc = (k1, k2, p1, p2, k3)`` and skew ``alpha_c``.

``.cal`` (HumanEva / Bouguet toolbox)
    22 numbers, whitespace separated, in this order (one group per line when we write them;
    any line breaks are accepted on read, ``#`` and ``%`` start comments)::

        fc(2)  cc(2)  alpha_c  kc(5)  R(9, row-major)  T(3)

    The image size is not in the file (HumanEva: 640×480, the reader's default).

    **Pixel origin.** HumanEva's tools are Matlab code whose pixel (1, 1) is the centre of the
    top-left pixel, so ``cc`` in a ``.cal`` file is taken as 1-based. Internally fasttrack is
    0-based (OpenCV's rule: the top-left pixel centre is (0, 0)). :func:`read_cal` therefore
    returns ``cc_internal = cc_file − 1`` and :func:`write_cal` writes ``cc_internal + 1``; pass
    ``origin=0`` to either for files written by a 0-based tool. Nothing else changes.

JSON / YAML (OpenCV style)
    A mapping with ``camera_matrix`` (3×3, ``[[fx, α·fx, cx], [0, fy, cy], [0, 0, 1]]``),
    ``dist_coeffs`` (4 or 5 numbers: k1 k2 p1 p2 [k3]; more only if zero), ``R`` (3×3) or
    ``rvec`` (3), ``T`` (3, mm), ``width``, ``height`` and an optional ``name``. Matrices may be
    nested lists, flat lists or OpenCV ``!!opencv-matrix`` mappings (rows, cols, dt, data);
    aliases ``K``, ``distortion_coefficients``, ``tvec``, ``image_width``/``image_height`` are
    accepted. Pixel coordinates are 0-based (``pixel_origin: 0``, written explicitly; a file may
    say ``pixel_origin: 1``). YAML is written in OpenCV FileStorage syntax (``%YAML:1.0``), which
    ``cv2.FileStorage`` reads as well.

Every malformed file raises :class:`~fasttrack.errors.InputError` naming the file and the line.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import yaml

from ..errors import InputError
from ..io import atomic_path, require_line_end, to_float
from .camera import Camera

CAL_GROUPS = (("fc", 2), ("cc", 2), ("alpha_c", 1), ("kc", 5), ("R", 9), ("T", 3))
CAL_COUNT = sum(n for _, n in CAL_GROUPS)
CAL_LAYOUT = "fc(2) cc(2) alpha_c kc(5) R(9, row-major) T(3)"
#: tolerance on max|RᵀR − I| + |det R − 1| for a file's R to count as a rotation
ROTATION_TOL = 1e-4
HUMANEVA_SIZE = (640, 480)


# ----------------------------------------------------------------------------------------------
# .cal
# ----------------------------------------------------------------------------------------------

def _tokens(text: str):
    """(value_text, line_number) for every whitespace-separated token outside comments."""
    out = []
    for i, line in enumerate(text.splitlines(), start=1):
        line = re.split(r"[#%]", line, maxsplit=1)[0]
        for tok in line.replace(",", " ").replace(";", " ").split():
            tok = tok.strip("[]")
            if tok:
                out.append((tok, i))
    return out


def read_cal(path, width: int = HUMANEVA_SIZE[0], height: int = HUMANEVA_SIZE[1], name: str | None = None,
             origin: int = 1) -> Camera:
    """Read a HumanEva-style ``.cal`` file (layout and pixel origin: module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such calibration file (check the path)")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"{path}: cannot read calibration file ({e.__class__.__name__}); expected text "
                         f"with {CAL_LAYOUT}")
    toks = _tokens(text)
    require_line_end(path, text)
    values = []
    group_at = []   # group name of each position
    for g, n in CAL_GROUPS:
        group_at += [g] * n
    for k, (tok, line) in enumerate(toks):
        if k >= CAL_COUNT:
            raise InputError(f"{path}: line {line}: unexpected extra number {tok!r} after T; a .cal file "
                             f"holds exactly {CAL_COUNT} numbers: {CAL_LAYOUT}")
        try:
            v = to_float(tok)
        except ValueError:
            raise InputError(f"{path}: line {line}: {tok!r} is not a number (expected {group_at[k]} of "
                             f"{CAL_LAYOUT})") from None
        if not np.isfinite(v):
            raise InputError(f"{path}: line {line}: {group_at[k]} is {tok!r}; calibration values must be finite")
        values.append(v)
    if len(values) < CAL_COUNT:
        last = toks[-1][1] if toks else 1
        missing = group_at[len(values)]
        raise InputError(f"{path}: line {last}: file ends after {len(values)} of {CAL_COUNT} numbers "
                         f"(missing {missing}); expected {CAL_LAYOUT}")
    lines = [ln for _, ln in toks]
    v = np.array(values)
    fc, cc, alpha, kc, R, T = v[0:2], v[2:4], v[4], v[5:10], v[10:19].reshape(3, 3), v[19:22]
    if np.any(fc <= 0):
        raise InputError(f"{path}: line {lines[0]}: focal lengths fc must be positive, got {fc.tolist()}")
    cam = Camera(name=name or path.stem, width=int(width), height=int(height), fc=fc, cc=cc - origin,
                 R=R, T=T, kc=kc, alpha=float(alpha))
    err = cam.rotation_error()
    if err > ROTATION_TOL:
        raise InputError(f"{path}: line {lines[10]}: R is not a rotation (|RᵀR − I| + |det R − 1| = {err:.2g}); "
                         f"give the 9 numbers of R row-major")
    return cam


def _fmt(a) -> str:
    return " ".join(repr(float(x)) for x in np.ravel(a))


def cal_text(camera: Camera, origin: int = 1) -> str:
    """The ``.cal`` text of ``camera`` (one group per line, full float precision)."""
    rows = [camera.fc, camera.cc + origin, [camera.alpha], camera.kc, camera.R[0], camera.R[1], camera.R[2],
            camera.T]
    return "\n".join(_fmt(r) for r in rows) + "\n"


def write_cal(path, camera: Camera, origin: int = 1) -> None:
    """Write ``camera`` as a HumanEva-style ``.cal`` file (atomically)."""
    with atomic_path(path) as tmp:
        Path(tmp).write_text(cal_text(camera, origin))


# ----------------------------------------------------------------------------------------------
# OpenCV-style JSON / YAML
# ----------------------------------------------------------------------------------------------

class _OpenCVLoader(yaml.SafeLoader):
    """SafeLoader that reads OpenCV FileStorage tags (``!!opencv-matrix`` → a plain mapping)."""


def _construct_mapping(loader, node):
    return loader.construct_mapping(node, deep=True)


for _tag in ("tag:yaml.org,2002:opencv-matrix", "tag:yaml.org,2002:opencv-nd-matrix"):
    _OpenCVLoader.add_constructor(_tag, _construct_mapping)

_ALIASES = {
    "camera_matrix": ("camera_matrix", "K", "intrinsic_matrix", "cameraMatrix"),
    "dist_coeffs": ("dist_coeffs", "distortion_coefficients", "dist", "D", "distCoeffs"),
    "R": ("R", "rotation_matrix"),
    "rvec": ("rvec",),
    "T": ("T", "tvec", "t"),
    "width": ("width", "image_width"),
    "height": ("height", "image_height"),
}


def _key_line(text: str, key: str) -> int:
    """1-based line of the first occurrence of ``key`` as a mapping key (1 if not found)."""
    pat = re.compile(r'(^|[\s{,"\'])' + re.escape(key) + r'["\']?\s*:')
    for i, line in enumerate(text.splitlines(), start=1):
        if pat.search(line):
            return i
    return 1


def _parse_mapping(path: Path, text: str) -> dict:
    suffix = path.suffix.lower()
    if suffix == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise InputError(f"{path}: line {e.lineno}: invalid JSON ({e.msg})") from None
    else:
        lines = text.splitlines()
        for i, ln in enumerate(lines):       # OpenCV writes "%YAML:1.0", which PyYAML rejects
            if ln.strip():
                if ln.lstrip().startswith("%YAML"):
                    lines[i] = ""            # blank it, keeping line numbers
                break
        body = "\n".join(lines)
        try:
            data = yaml.load(body, Loader=_OpenCVLoader)
        except yaml.YAMLError as e:
            mark = getattr(e, "problem_mark", None)
            where = f"line {mark.line + 1}" if mark else "line 1"
            problem = getattr(e, "problem", None) or str(e).splitlines()[0]
            raise InputError(f"{path}: {where}: invalid YAML ({problem})") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: line 1: expected a mapping with camera_matrix, dist_coeffs, R or rvec, T, "
                         f"width, height")
    return data


def _get(data: dict, key: str):
    for k in _ALIASES.get(key, (key,)):
        if k in data:
            return k, data[k]
    return None, None


def _matrix(path, text, data, key, shape, required=True):
    k, val = _get(data, key)
    if k is None:
        if required:
            raise InputError(f"{path}: line 1: missing key {key!r} (expected shape {shape}, e.g. a nested list)")
        return None
    line = _key_line(text, k)
    if isinstance(val, dict):                  # OpenCV matrix: rows, cols, dt, data
        if "data" not in val:
            raise InputError(f"{path}: line {line}: {k}: an OpenCV matrix needs rows, cols and data")
        val = val["data"]
    try:
        a = np.asarray(val, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{path}: line {line}: {k}: expected numbers of shape {shape}, got {val!r}") from None
    if a.size != int(np.prod(shape)):
        raise InputError(f"{path}: line {line}: {k}: expected {int(np.prod(shape))} numbers (shape {shape}), "
                         f"got {a.size}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{path}: line {line}: {k}: values must be finite")
    return a.reshape(shape)


def _int(path, text, data, key, default):
    k, val = _get(data, key)
    if k is None:
        if default is None:
            raise InputError(f"{path}: line 1: missing key {key!r} (image {key} in pixels)")
        return int(default)
    if isinstance(val, bool) or not isinstance(val, (int, float)) or val != int(val) or val <= 0:
        raise InputError(f"{path}: line {_key_line(text, k)}: {k}: expected a positive integer, got {val!r}")
    return int(val)


def read_camera_mapping(path, width: int | None = None, height: int | None = None,
                        name: str | None = None) -> Camera:
    """Read an OpenCV-style JSON (``.json``) or YAML (``.yaml``/``.yml``) camera (module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such calibration file (check the path)")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"{path}: cannot read calibration file ({e.__class__.__name__})")
    data = _parse_mapping(path, text)
    K = _matrix(path, text, data, "camera_matrix", (3, 3))
    kd, dist_val = _get(data, "dist_coeffs")
    if kd is None:
        dist = np.zeros(5)
    else:
        line = _key_line(text, kd)
        if isinstance(dist_val, dict):
            dist_val = dist_val.get("data")
        try:
            dist = np.ravel(np.asarray(dist_val, dtype=np.float64))
        except (TypeError, ValueError):
            raise InputError(f"{path}: line {line}: {kd}: expected 4 or 5 numbers, got {dist_val!r}") from None
        if dist.size not in (4, 5) and not (dist.size > 5 and np.all(dist[5:] == 0.0)):
            raise InputError(f"{path}: line {line}: {kd}: expected 4 or 5 numbers (k1 k2 p1 p2 [k3]), "
                             f"got {dist.size}")
        if not np.all(np.isfinite(dist)):
            raise InputError(f"{path}: line {line}: {kd}: values must be finite")
    R = _matrix(path, text, data, "R", (3, 3), required=False)
    if R is None:
        rvec = _matrix(path, text, data, "rvec", (3,), required=False)
        if rvec is None:
            raise InputError(f"{path}: line 1: missing key 'R' (3×3 rotation, world → camera) or 'rvec'")
        R = rvec
    T = _matrix(path, text, data, "T", (3,))
    W = _int(path, text, data, "width", width)
    H = _int(path, text, data, "height", height)
    origin = data.get("pixel_origin", 0)
    if origin not in (0, 1):
        raise InputError(f"{path}: line {_key_line(text, 'pixel_origin')}: pixel_origin must be 0 or 1, got {origin!r}")
    K = K.copy()
    K[0, 2] -= origin
    K[1, 2] -= origin
    nm = name or (data.get("name") if isinstance(data.get("name"), str) else None) or path.stem
    kK = _get(data, "camera_matrix")[0]
    try:
        cam = Camera.from_opencv(nm, W, H, K, dist, R, T, grey=bool(data.get("grey", False)))
    except ValueError as e:
        raise InputError(f"{path}: line {_key_line(text, kK)}: {e}") from None
    if cam.fc[0] <= 0 or cam.fc[1] <= 0:
        raise InputError(f"{path}: line {_key_line(text, kK)}: focal lengths must be positive")
    err = cam.rotation_error()
    if err > ROTATION_TOL:
        kR = _get(data, "R")[0] or "rvec"
        raise InputError(f"{path}: line {_key_line(text, kR)}: R is not a rotation "
                         f"(|RᵀR − I| + |det R − 1| = {err:.2g})")
    return cam


def camera_mapping(camera: Camera) -> dict:
    """The JSON-able mapping of ``camera`` (0-based pixels, mm)."""
    return {"name": camera.name, "width": int(camera.width), "height": int(camera.height),
            "camera_matrix": camera.K.tolist(), "dist_coeffs": camera.kc.tolist(),
            "R": camera.R.tolist(), "rvec": camera.rvec.tolist(), "T": camera.T.tolist(),
            "units": "mm", "pixel_origin": 0, "grey": bool(camera.grey)}


def _cv_matrix(name, a) -> str:
    a = np.atleast_2d(np.asarray(a, dtype=np.float64))
    data = ", ".join(repr(float(x)) for x in a.ravel())
    return (f"{name}: !!opencv-matrix\n   rows: {a.shape[0]}\n   cols: {a.shape[1]}\n   dt: d\n"
            f"   data: [ {data} ]\n")


def camera_yaml_text(camera: Camera) -> str:
    """OpenCV FileStorage YAML text of ``camera`` (readable by cv2.FileStorage and :func:`read_camera`)."""
    return ("%YAML:1.0\n---\n"
            f"name: \"{camera.name}\"\nwidth: {int(camera.width)}\nheight: {int(camera.height)}\n"
            + _cv_matrix("camera_matrix", camera.K) + _cv_matrix("dist_coeffs", camera.kc[None])
            + _cv_matrix("R", camera.R) + _cv_matrix("T", camera.T[:, None])
            + "pixel_origin: 0\n")


def write_camera_json(path, camera: Camera) -> None:
    """Write ``camera`` as OpenCV-style JSON (atomically)."""
    with atomic_path(path) as tmp:
        Path(tmp).write_text(json.dumps(camera_mapping(camera), indent=2) + "\n")


def write_camera_yaml(path, camera: Camera) -> None:
    """Write ``camera`` as OpenCV FileStorage YAML (atomically)."""
    with atomic_path(path) as tmp:
        Path(tmp).write_text(camera_yaml_text(camera))


def read_camera(path, width: int | None = None, height: int | None = None, name: str | None = None) -> Camera:
    """Read a camera from ``.cal``, ``.json``, ``.yaml`` or ``.yml`` (by suffix).

    For ``.cal`` files ``width``/``height`` default to HumanEva's 640×480; for JSON/YAML they are
    used only when the file has no size.
    """
    path = Path(path)
    s = path.suffix.lower()
    if s == ".cal":
        return read_cal(path, width or HUMANEVA_SIZE[0], height or HUMANEVA_SIZE[1], name=name)
    if s in (".json", ".yaml", ".yml"):
        return read_camera_mapping(path, width, height, name=name)
    raise InputError(f"{path}: unknown calibration format {s!r}; use .cal, .json, .yaml or .yml")


def write_camera(path, camera: Camera) -> None:
    """Write ``camera`` in the format given by the suffix of ``path`` (.cal, .json, .yaml, .yml)."""
    s = Path(path).suffix.lower()
    if s == ".cal":
        write_cal(path, camera)
    elif s == ".json":
        write_camera_json(path, camera)
    elif s in (".yaml", ".yml"):
        write_camera_yaml(path, camera)
    else:
        raise InputError(f"{path}: unknown calibration format {s!r}; use .cal, .json, .yaml or .yml")
