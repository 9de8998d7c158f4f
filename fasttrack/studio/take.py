"""The studio's take folder: what a calibrated rig records, plus the ground truth.

Layout (docs: contracts.md, "Studio take folder")::

    <out>/rig.json                 rig name, fps, image size, cameras (size, grey flag, calibration paths),
                                   and a "take" block (frames, source, seed, codec, per-camera visibility)
    <out>/calibration/<cam>.cal    HumanEva-style text (fasttrack.vision.calibration) and <cam>.json (OpenCV)
    <out>/video/<cam>.avi          one video per camera (MJPG by default; grey cameras single-channel)
    <out>/background/<cam>.avi     background plates: frames of the empty studio, fresh noise each
    <out>/truth.h5                 ground truth (see :class:`Truth`)
    <out>/contact_sheet.png        all views of the middle frame, labelled, tiled

Every file is written to a temporary name and renamed into place
(:func:`fasttrack.io.atomic_path`). ``truth.h5`` holds, in the studio's world frame
(the source motion moved by ``world_offset``): ``markers`` (F, 15, 3) mm from the
source skeleton's joints, ``poses`` (F, 40) retargeted, ``fps``, the ``body`` group
(BodyShape arrays), ``joint_positions`` (F, J, 3) with ``joint_names``, and attributes
``source``, ``seed``, ``frame_start`` (first rendered frame of the resampled take),
``residual_mm``, ``synthetic`` (a join of several takes, :mod:`fasttrack.motion.join`) with
``segment_labels`` (S,) and ``segment_bounds`` (S, 2) take frames [start, stop) for a join;
optionally ``masks/<cam>`` (F, H, W) uint8 true actor masks
(``studio.save_masks``; evaluation only — a tracker never reads them).
"""
from __future__ import annotations

import contextlib
import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import h5py
import numpy as np

from ..body.model import MARKERS, BodyShape
from ..errors import InputError, RunError
from ..io import atomic_path
from ..vision.calibration import write_camera
from ..vision.camera import Camera
from .actor import Solids
from .render import Studio
from .rig import Rig, read_rig_file

RIG_FILE = "rig.json"
TRUTH_FILE = "truth.h5"
SHEET_FILE = "contact_sheet.png"
FORMAT = "fasttrack-studio-take/1"
SHEET_SCALE = 0.5          # contact-sheet tiles are the images at this scale
SHEET_COLUMNS = 4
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


@dataclass(frozen=True)
class StudioTake:
    """A take folder read back: cameras, video and plate paths, ground truth."""
    path: Path
    name: str
    fps: float
    cameras: tuple[Camera, ...]
    videos: dict[str, Path]           # camera name → video/<cam>.avi (camera order)
    plates: dict[str, Path]           # camera name → background/<cam>.avi
    truth: Truth
    info: dict = field(default_factory=dict)     # rig.json's "take" block

    @property
    def n_frames(self) -> int:
        return self.truth.n_frames

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.cameras)

    @property
    def markers(self) -> np.ndarray:
        return self.truth.markers

    @property
    def poses(self) -> np.ndarray | None:
        return self.truth.poses

    @property
    def body(self) -> BodyShape | None:
        return self.truth.body

    @property
    def segments(self) -> tuple[tuple[str, int, int], ...]:
        """Activity segments ((label, start, stop), ...) in take frames; a plain take is one segment."""
        if self.truth.segments:
            return tuple((str(l), int(a), int(b)) for l, a, b in self.truth.segments)
        return ((self.truth.label, 0, self.n_frames),)

    @property
    def synthetic(self) -> bool:
        """True for a joined (synthetic transition) sequence."""
        return bool(self.truth.synthetic)

    def _index(self, cam: str | int) -> int:
        if isinstance(cam, (int, np.integer)):
            return int(cam)
        if cam not in self.names:
            raise InputError(f"{self.path}: no camera {cam!r} in this take (cameras: {', '.join(self.names)})")
        return self.names.index(cam)

    def camera(self, cam: str | int) -> Camera:
        return self.cameras[self._index(cam)]

    def read_video(self, cam: str | int, grey: bool | None = None) -> np.ndarray:
        """All frames of camera ``cam``: (F, H, W) uint8 for grey cameras, else (F, H, W, 3) BGR."""
        c = self.camera(cam)
        return read_video(self.videos[c.name], c.grey if grey is None else grey)

    def read_plates(self, cam: str | int, grey: bool | None = None) -> np.ndarray:
        """The background plate frames of camera ``cam`` (as :meth:`read_video`)."""
        c = self.camera(cam)
        return read_video(self.plates[c.name], c.grey if grey is None else grey)

    def read_masks(self, cam: str | int) -> np.ndarray:
        """True actor masks (F, H, W) uint8, if the take was rendered with ``save_masks``."""
        name = self.camera(cam).name
        with h5py.File(self.path / TRUTH_FILE, "r") as h:
            if f"masks/{name}" not in h:
                raise InputError(f"{self.path / TRUTH_FILE}: no masks/{name}; render with studio.save_masks: true")
            return h[f"masks/{name}"][...]


def read_video(path, grey: bool = False) -> np.ndarray:
    """Every frame of a video file: (F, H, W) uint8 if ``grey`` else (F, H, W, 3) BGR."""
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise InputError(f"{path}: cannot open video (missing file or unsupported codec)")
    frames = []
    try:
        while True:
            ok, img = cap.read()
            if not ok:
                break
            frames.append(img[..., 0] if grey and img.ndim == 3 else img)
    finally:
        cap.release()
    if not frames:
        raise InputError(f"{path}: the video holds no frames; render the take again")
    return np.stack(frames)


# ----------------------------------------------------------------------------------------------
# writing
# ----------------------------------------------------------------------------------------------

class _VideoOut:
    """An atomic video writer: frames go to a temporary .avi renamed on success."""

    def __init__(self, stack: contextlib.ExitStack, path: Path, camera: Camera, fps: float, codec: str):
        tmp = stack.enter_context(atomic_path(path))
        self.writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*codec), float(fps),
                                      (camera.width, camera.height), not camera.grey)
        if not self.writer.isOpened():
            raise RunError(f"{path}: OpenCV cannot write {codec} video here; choose another studio.codec")
        stack.callback(self.writer.release)
        self.count = 0

    def write(self, img: np.ndarray) -> None:
        self.writer.write(img)
        self.count += 1


def _label(img: np.ndarray, text: str, org, scale=0.5) -> None:
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)


def contact_sheet(images, names, frame: int, info: tuple[str, ...] = (), scale: float = SHEET_SCALE,
                  columns: int = SHEET_COLUMNS) -> np.ndarray:
    """All views of one frame tiled ``columns`` wide at ``scale``, each labelled; a last tile lists ``info``."""
    tiles = []
    for img, name in zip(images, names):
        im = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR) if img.ndim == 2 else img
        im = cv2.resize(im, (int(round(im.shape[1] * scale)), int(round(im.shape[0] * scale))),
                        interpolation=cv2.INTER_AREA)
        _label(im, f"{name}  frame {frame}", (6, 18))
        tiles.append(im)
    th = max(t.shape[0] for t in tiles)
    tw = max(t.shape[1] for t in tiles)
    if info:
        card = np.full((th, tw, 3), 40, dtype=np.uint8)
        for k, line in enumerate(info):
            _label(card, line, (8, 22 + 20 * k), 0.45)
        tiles.append(card)
    cols = min(columns, len(tiles))
    rows = -(-len(tiles) // cols)
    sheet = np.zeros((rows * th, cols * tw, 3), dtype=np.uint8)
    for k, t in enumerate(tiles):
        r, c = divmod(k, cols)
        sheet[r * th:r * th + t.shape[0], c * tw:c * tw + t.shape[1]] = t
    return sheet


def write_image(path, img: np.ndarray) -> None:
    """Write a PNG atomically."""
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), img, [cv2.IMWRITE_PNG_COMPRESSION, 9]):
            raise RunError(f"{path}: cannot write the image")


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
        raise InputError(f"{path}: not a studio truth file ({e}); render the take again")


def visible_frames(studio: Studio, solids: Solids) -> np.ndarray:
    """(C, F) bool: the actor's solids reach camera c's image at frame f (screen-rectangle test)."""
    out = np.zeros((len(studio.views), solids.n_frames), dtype=bool)
    for f in range(solids.n_frames):
        corners = solids.corners(f)
        for i, v in enumerate(studio.views):
            r = v.rects(corners)
            out[i, f] = bool(np.any((r[:, 2] > r[:, 0]) & (r[:, 3] > r[:, 1])))
    return out


def write_take(out, rig: Rig, settings, solids: Solids, truth: Truth, progress=None, studio: Studio | None = None
               ) -> StudioTake:
    """Render ``solids`` (one frame per truth frame) with ``rig`` and write the take folder ``out``.

    ``settings`` is a StudioSettings; ``progress(f, n_frames, seconds)`` is called after each frame.
    """
    out = Path(out)
    if solids.n_frames != truth.n_frames:
        raise ValueError(f"solids have {solids.n_frames} frames, truth {truth.n_frames}")
    studio = studio or Studio(rig.cameras, settings)
    seen = visible_frames(studio, solids)
    blind = [c.name for c, s in zip(rig.cameras, seen) if not s.any()]
    if blind:
        raise InputError(f"studio.rig {rig.name}: camera(s) {', '.join(blind)} see no part of the actor in any "
                         f"frame; aim them at the capture volume or drop them with studio.cameras")
    F = solids.n_frames
    mid = F // 2
    sheet_images = None
    masks = {c.name: np.zeros((F, c.height, c.width), dtype=np.uint8) for c in rig.cameras} \
        if settings.save_masks else None
    coverage = np.zeros((len(rig.cameras), F))
    t0 = time.perf_counter()
    with contextlib.ExitStack() as stack:
        vids = [_VideoOut(stack, out / "video" / f"{c.name}.avi", c, rig.fps, settings.codec)
                for c in rig.cameras]
        for f in range(F):
            images, mks = studio.frame(solids, f, frame_number=f)
            for i, (vw, img) in enumerate(zip(vids, images)):
                vw.write(img)
                coverage[i, f] = mks[i].mean()
                if masks is not None:
                    masks[rig.cameras[i].name][f] = mks[i]
            if f == mid:
                sheet_images = images
            if progress is not None:
                progress(f, F, time.perf_counter() - t0)
        for i, c in enumerate(rig.cameras):
            pv = _VideoOut(stack, out / "background" / f"{c.name}.avi", c, rig.fps, settings.codec)
            for img in studio.plate_frames(i, settings.background_frames):
                pv.write(img)
    elapsed = time.perf_counter() - t0
    for c in rig.cameras:
        write_camera(out / "calibration" / f"{c.name}.cal", c)
        write_camera(out / "calibration" / f"{c.name}.json", c)
    write_truth(out / TRUTH_FILE, truth, masks)
    info = {"format": FORMAT, "frames": F, "source": str(truth.source), "label": truth.label,
            "frame_start": int(truth.frame_start), "seed": int(settings.seed), "codec": settings.codec,
            "synthetic": bool(truth.synthetic),
            "segments": [[str(l), int(a), int(b)] for l, a, b in (truth.segments or ((truth.label, 0, F),))],
            "background_frames": int(settings.background_frames), "render_seconds": round(elapsed, 3),
            "actor_pixels_mean_fraction": {c.name: float(coverage[i].mean()) for i, c in enumerate(rig.cameras)},
            "frames_with_actor": {c.name: int((coverage[i] > 0).sum()) for i, c in enumerate(rig.cameras)}}
    rig_doc = {"name": rig.name, "fps": float(rig.fps),
               "width": int(rig.cameras[0].width), "height": int(rig.cameras[0].height),
               "cameras": [{"name": c.name, "width": int(c.width), "height": int(c.height), "grey": bool(c.grey),
                            "calibration": f"calibration/{c.name}.cal", "json": f"calibration/{c.name}.json"}
                           for c in rig.cameras],
               "take": info}
    with atomic_path(out / RIG_FILE) as tmp:
        Path(tmp).write_text(json.dumps(rig_doc, indent=2) + "\n")
    lines = (f"take {truth.name}", f"rig {rig.name}, {len(rig.cameras)} cameras", f"{F} frames at {rig.fps:g} Hz",
             "source " + " + ".join(Path(x).name for x in str(truth.source).split(" + ")), f"seed {settings.seed}")
    write_image(out / SHEET_FILE, contact_sheet(sheet_images, [c.name for c in rig.cameras], mid, lines))
    return load_take_folder(out)


# ----------------------------------------------------------------------------------------------
# reading
# ----------------------------------------------------------------------------------------------

def load_take_folder(path) -> StudioTake:
    """Read a take folder written by :func:`write_take` (or laid out the same way)."""
    path = Path(path)
    rig_file = path / RIG_FILE
    if not rig_file.is_file():
        raise InputError(f"{path}: not a studio take folder (no {RIG_FILE}); render one with fasttrack render")
    rig = read_rig_file(rig_file)
    doc = json.loads(rig_file.read_text())
    videos = {c.name: path / "video" / f"{c.name}.avi" for c in rig.cameras}
    plates = {c.name: path / "background" / f"{c.name}.avi" for c in rig.cameras}
    for p in list(videos.values()) + list(plates.values()):
        if not p.is_file():
            raise InputError(f"{p}: missing video of the take; render the take again")
    truth = read_truth(path / TRUTH_FILE)
    return StudioTake(path=path, name=truth.name, fps=float(rig.fps), cameras=rig.cameras, videos=videos,
                      plates=plates, truth=truth, info=doc.get("take") or {})


def centre_offset(root_xy: np.ndarray, target=(0.0, 0.0)) -> np.ndarray:
    """(3,) offset moving the centre of the root's ground bounding box to ``target`` (z unchanged)."""
    lo, hi = root_xy.min(0), root_xy.max(0)
    c = 0.5 * (lo + hi)
    return np.array([target[0] - c[0], target[1] - c[1], 0.0])


def shifted_truth(truth: Truth, offset) -> Truth:
    """``truth`` moved by ``offset`` (3,) mm: markers, joint positions and the root position DoF."""
    off = np.asarray(offset, dtype=np.float64)
    poses = None
    if truth.poses is not None:
        poses = truth.poses.copy()
        poses[:, 0:3] += off                    # root_x, root_y, root_z
    return replace(truth, markers=truth.markers + off, poses=poses,
                   joint_positions=None if truth.joint_positions is None else truth.joint_positions + off,
                   world_offset=truth.world_offset + off)


# ----------------------------------------------------------------------------------------------
# a take from a config
# ----------------------------------------------------------------------------------------------

def studio_rig(settings, base=None) -> Rig:
    """The rig of a ``studio:`` section: preset or file, camera subset, image size, fps."""
    from .rig import load_rig
    spec = str(settings.rig_file) if settings.rig_file is not None else settings.rig
    rig = load_rig(spec, base=base, fps=settings.fps)
    unknown = [n for n in settings.cameras if n not in rig.names]
    if unknown:
        raise InputError(f"studio.cameras: {', '.join(map(repr, unknown))} not in rig {rig.name} "
                         f"(cameras: {', '.join(rig.names)})")
    rig = rig.select(settings.cameras)
    if settings.image_size is not None:
        rig = rig.resized(*settings.image_size)
    return rig


def _part_clip(cfg, seq, where: str, fps: float, cap: int | None):
    """One take of the config read (T-pose dropped), resampled to ``fps`` and cut to start:stop (and ``cap``)."""
    from ..motion.skeleton import read_mocap, resample
    clip = resample(read_mocap(seq.file, seq.skeleton), fps)
    start = int(seq.start)
    stop = clip.n_frames if seq.stop is None else min(int(seq.stop), clip.n_frames)
    if start >= stop:
        raise InputError(f"{cfg.name}: {where}.start: {start} is beyond the take's {clip.n_frames} frames at "
                         f"{fps:g} fps ({seq.file}); lower start")
    if cap is not None:
        stop = min(stop, start + int(cap))
    return clip.frames(start, stop), start, stop


def render_take(cfg, out=None, progress=None, frames: int | None = None) -> StudioTake:
    """Render the first test sequence of ``cfg.data.test`` (or the first ``cfg.data.join``) into ``out``.

    ``out`` defaults to ``cfg.output / "take"``; ``frames`` (or ``cfg.studio.frames``) caps the
    frame count (of each part, for a join); ``progress(line)`` receives one line per frame. The
    source take is read, its leading T-pose dropped, resampled to ``studio.fps``, cut to
    ``start:stop``, retargeted (the truth) and turned into the actor; with ``studio.center``
    everything moves so that the root's ground bounding box is centred in the capture volume.

    When ``data.join`` is non-empty its first entry is rendered instead: every part is prepared
    as above and the parts are joined (:func:`fasttrack.motion.join.join_clips`, ``blend`` frames,
    ``data.blend`` when the join gives none); the truth carries the parts' segments and
    ``synthetic = True``.
    """
    from ..motion.join import join_clips
    from ..motion.retarget import retarget
    from .actor import actor_from_clip, translated
    from .rig import VOLUME_TARGET
    st = cfg.studio
    joins = tuple(getattr(cfg.data, "join", ()) or ())
    if not cfg.data.test and not joins:
        raise InputError(f"{cfg.name}: data.test: no test sequence to render; add one "
                         f"({{file: ..., label: ..., start: 0, stop: 120}})")
    out = Path(out) if out is not None else Path(cfg.output) / "take"
    rig = studio_rig(st)
    cap = frames if frames is not None else st.frames
    if joins:
        jn = joins[0]
        blend = int(cfg.data.blend if jn.blend is None else jn.blend)
        parts = [_part_clip(cfg, p, f"data.join[0].parts[{i}]", st.fps, cap) for i, p in enumerate(jn.parts)]
        sub, segments = join_clips([c for c, _, _ in parts], blend, [p.label for p in jn.parts])
        start, stop = 0, sub.n_frames
        name, source, label, synthetic = jn.name, " + ".join(str(p.file) for p in jn.parts), \
            "+".join(p.label for p in jn.parts), True
        what = " + ".join(f"{Path(p.file).name} {a}:{b}" for p, (_, a, b) in zip(jn.parts, parts)) + \
            f" joined (blend {blend})"
    else:
        seq = cfg.data.test[0]
        sub, start, stop = _part_clip(cfg, seq, "data.test[0]", st.fps, cap)
        name, source, label, synthetic = seq.name or Path(seq.file).stem, str(seq.file), seq.label, False
        segments = ((seq.label, 0, sub.n_frames),)
        what = f"{Path(seq.file).name} frames {start}:{stop}"
    ret = retarget(sub)
    if progress is not None:
        progress(f"render: {what} at {st.fps:g} fps, retargeting residual "
                 f"{ret.residual_mm:.1f} mm, rig {rig.name} ({', '.join(rig.names)})")
    G, P = sub.global_transforms()
    truth = Truth(name=name, fps=float(st.fps), markers=ret.markers, poses=ret.poses,
                  body=ret.body, joint_names=tuple(sub.skeleton.names), joint_positions=P, source=source,
                  seed=int(st.seed), frame_start=start, residual_mm=float(ret.residual_mm), label=label,
                  segments=tuple(segments), synthetic=synthetic)
    solids = actor_from_clip(sub, st.clothing)
    if st.center:
        off = centre_offset(P[:, 0, :2], VOLUME_TARGET[:2])
        truth = shifted_truth(truth, off)
        solids = translated(solids, off)

    def per_frame(f, n, seconds):
        if progress is not None:
            rate = (f + 1) * len(rig.cameras) / max(seconds, 1e-9)
            progress(f"render: frame {f + 1}/{n}  {rate:.1f} camera-frames/s")

    return write_take(out, rig, st, solids, truth, progress=per_frame)
