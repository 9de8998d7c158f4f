"""The studio writes take folders (layout and reader: :mod:`fasttrack.take`), plus a contact sheet.

:func:`write_take` renders an actor with a rig into a take folder: ``video/<cam>.avi``,
``background/<cam>.avi`` (``background_frames`` plates, fresh noise each), ``calibration/<cam>.cal``
and ``.json``, ``truth.h5`` (:mod:`fasttrack.take.truth`; with ``studio.save_masks`` also the true
actor masks, for evaluation only), ``rig.json`` (:func:`fasttrack.take.rig_document`, its ``take``
block: frames, source, seed, codec, per-camera visibility) and ``contact_sheet.png`` (all views of
the middle frame, labelled, tiled). Every file is written to a temporary name and renamed into
place (:func:`fasttrack.io.atomic_path`). :func:`render_take` does it for a config's test take.

The tracker reads a take with :func:`fasttrack.take.read_take`; :func:`load_take_folder` and
the names re-exported here (``StudioTake``, ``Truth``, ``read_video``, ...) are kept for callers
that have not switched yet.
"""
from __future__ import annotations

import contextlib
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import atomic_path
from ..take import (RIG_FILE, TRUTH_FILE, Take, Truth, calibration_paths, plate_path, read_take, read_truth,
                    read_video, rig_document, video_path, write_truth)
from ..take.truth import BODY_FIELDS, FORMAT
from ..vision.calibration import camera_mapping, write_camera
from .conditions import (CLEARANCE_MM, calibration_error, check_clear, check_prop_clear, describe, given_cameras,
                         is_clean, prop_path, prop_solids, record, resolve, scaled_body)
from .render import Studio
from .rig import VOLUME_TARGET, Rig, load_rig
from .settings import ClothingSettings
from .solids import Solids, concat, inflated, translated
from .video import STORE_CODEC, _video_out, contact_sheet, write_image

__all__ = ["write_take", "render_take", "load_take_folder", "StudioTake", "Truth", "read_truth", "write_truth",
           "read_video", "RIG_FILE", "TRUTH_FILE", "SHEET_FILE", "FORMAT", "BODY_FIELDS"]

SHEET_FILE = "contact_sheet.png"
#: clothes of a distractor (unlike the default actor's blue shirt and dark trousers)
DISTRACTOR_CLOTHING = ClothingSettings(shirt=(0.62, 0.18, 0.14), trousers=(0.58, 0.55, 0.48), sleeves="long")

#: the take type (kept under its old name)
StudioTake = Take


# ----------------------------------------------------------------------------------------------
# writing
# ----------------------------------------------------------------------------------------------


def visible_frames(studio: Studio, solids: Solids) -> np.ndarray:
    """(C, F) bool: the actor's solids reach camera c's image at frame f (screen-rectangle test)."""
    out = np.zeros((len(studio.views), solids.n_frames), dtype=bool)
    for f in range(solids.n_frames):
        corners = solids.corners(f)
        for i, v in enumerate(studio.views):
            r = v.rects(corners)
            out[i, f] = bool(np.any((r[:, 2] > r[:, 0]) & (r[:, 3] > r[:, 1])))
    return out


def write_take(out, rig: Rig, settings, solids: Solids, truth: Truth, progress=None, studio: Studio | None = None,
               distractor: Solids | None = None) -> Take:
    """Render ``solids`` (one frame per truth frame) with ``rig`` and write the take folder ``out``.

    ``settings`` is a StudioSettings; ``progress(f, n_frames, seconds)`` is called after each frame.
    The capture conditions (:mod:`.conditions`, ``settings.conditions`` / ``degrade``) act on the
    video; the calibration files and rig.json hold the cameras the tracker is *given* (with the
    calibration error), truth.h5 the body it is given (scaled), and rig.json's ``take.conditions``
    records the conditions, the drawn errors and offsets, the codec's PSNR and the occluded share.
    ``distractor``: a second actor's solids (same frames), rendered but never in the truth or masks;
    the conditions' moving prop (:func:`.conditions.prop_solids`) is rendered the same way, after it.
    """
    out = Path(out)
    if solids.n_frames != truth.n_frames:
        raise ValueError(f"solids have {solids.n_frames} frames, truth {truth.n_frames}")
    studio = studio or Studio(rig.cameras, settings)
    cond = studio.conditions
    if distractor is not None and distractor.n_frames != solids.n_frames:
        raise ValueError(f"distractor has {distractor.n_frames} frames, the actor {solids.n_frames}")
    check_clear(studio.occluders, solids.bounds)
    prop = prop_solids(cond, settings.fps, solids.n_frames)
    if prop is not None:
        check_prop_clear(prop, solids.bounds)
        if distractor is not None:
            check_prop_clear(prop, distractor.bounds, "distractor")
        for name, lo, hi in studio.occluders:
            check_prop_clear(prop, np.broadcast_to(np.stack([lo, hi]), (prop.n_frames, 1, 2, 3)),
                             f"occluder in front of camera {name}")
    extras = [x for x in (distractor, prop) if x is not None]
    scene_solids = concat(solids, *extras) if extras else solids
    tracked = solids.n_solids if extras else None
    without_prop = solids if distractor is None else concat(solids, distractor)      # the prop's hidden share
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
    hidden = np.zeros((len(rig.cameras), 2))           # (visible, unoccluded) actor pixels per camera
    prop_hidden = np.zeros((len(rig.cameras), 2))      # (visible, visible without the prop) actor pixels
    t0 = time.perf_counter()
    with contextlib.ExitStack() as stack:
        vids = [_video_out(stack, video_path(out, c.name), c, rig.fps, settings.codec, cond, mid)
                for c in rig.cameras]
        for f in range(F):
            images, mks, opened = studio.frame_layers(scene_solids, f, frame_number=f, tracked=tracked)
            if prop is not None:
                free = studio.frame(without_prop, f, frame_number=f, tracked=None if distractor is None else tracked)[1]
                prop_hidden += [(int(m.sum()), int(x.sum())) for m, x in zip(mks, free)]
            for i, (vw, img) in enumerate(zip(vids, images)):
                vw.write(img)
                coverage[i, f] = mks[i].mean()
                if opened is not None:
                    hidden[i] += (int(mks[i].sum()), int(opened[i].sum()))
                if masks is not None:
                    masks[rig.cameras[i].name][f] = mks[i]
            if f == mid:
                sheet_images = images
            if progress is not None:
                progress(f, F, time.perf_counter() - t0)
        plate_psnr = {}
        for i, c in enumerate(rig.cameras):
            pv = _video_out(stack, plate_path(out, c.name), c, rig.fps, settings.codec, cond)
            for img in studio.plate_frames(i, settings.background_frames):
                pv.write(img)
            pv.finish()
            plate_psnr[c.name] = getattr(pv, "psnr", None)
        for vw in vids:
            vw.finish()
        if cond.video_codec != "none" and all(v.decoded is not None for v in vids):
            sheet_images = [v.decoded for v in vids]         # what the tracker reads
    elapsed = time.perf_counter() - t0
    given = given_cameras(rig.cameras, cond, settings.seed)
    for c in given:
        for path in calibration_paths(out, c.name):
            write_camera(path, c)
    written = truth if cond.body_scale_pct == 0.0 else replace(truth, body=scaled_body(truth.body, cond.body_scale_pct))
    write_truth(out / TRUTH_FILE, written, masks)
    info = {"format": FORMAT, "frames": F, "source": str(truth.source), "label": truth.label,
            "frame_start": int(truth.frame_start), "seed": int(settings.seed),
            "codec": settings.codec if cond.video_codec == "none" else STORE_CODEC,
            "synthetic": bool(truth.synthetic),
            "segments": [[str(l), int(a), int(b)] for l, a, b in (truth.segments or ((truth.label, 0, F),))],
            "background_frames": int(settings.background_frames), "render_seconds": round(elapsed, 3),
            "actor_pixels_mean_fraction": {c.name: float(coverage[i].mean()) for i, c in enumerate(rig.cameras)},
            "frames_with_actor": {c.name: int((coverage[i] > 0).sum()) for i, c in enumerate(rig.cameras)}}
    extra = ()
    if not is_clean(cond, settings):
        rec = conditions_record(cond, settings, rig, given, truth, studio, hidden, vids, plate_psnr,
                                None if prop is None else (visible_frames(studio, prop), prop_hidden))
        info["conditions"] = rec
        extra = describe_lines(cond, settings, rec)
    with atomic_path(out / RIG_FILE) as tmp:
        Path(tmp).write_text(json.dumps(rig_document(rig.name, rig.fps, given, info), indent=2) + "\n")
    lines = (f"take {truth.name}", f"rig {rig.name}, {len(rig.cameras)} cameras", f"{F} frames at {rig.fps:g} Hz",
             "source " + " + ".join(Path(x).name for x in str(truth.source).split(" + ")), f"seed {settings.seed}")
    write_image(out / SHEET_FILE, contact_sheet(sheet_images, [c.name for c in rig.cameras], mid, lines + extra))
    return read_take(out, need_truth=True)


def conditions_record(cond, settings, rig: Rig, given, truth: Truth, studio: Studio, hidden, vids, plate_psnr,
                      prop_seen=None) -> dict:
    """rig.json's ``take.conditions``: the settings that are on and what they did, per camera.

    ``calibration_px``: the mean image distance (pixels) between the truth markers of the middle
    frame projected by the true and by the given camera; ``time_offsets_frames``: the drawn δ_k;
    ``video_psnr_db`` / ``plate_psnr_db``: PSNR of the middle frame / first plate after the codec;
    ``occluded_share``: the share of the actor's unoccluded pixels the occluders hide (all frames);
    ``prop_frames_in_view``: the frames in which the moving prop reaches each camera's image (the
    screen-rectangle test), ``prop_hidden_share``: the share of the actor's pixels (rendered without
    the prop) it hides, per camera and over all (``prop_seen``: (C, F) in view, (C, 2) those pixel
    counts with and without it); ``prop_end_mm``: its ground centre at the last frame.
    """
    rec = record(cond, settings)
    names = [c.name for c in rig.cameras]
    if any(a is not b for a, b in zip(rig.cameras, given)):
        X = truth.markers[truth.n_frames // 2]
        errs = {}
        for c, g in zip(rig.cameras, given):
            rvec, dC, s = calibration_error(c, cond, settings.seed)
            errs[c.name] = {"rotation_deg": float(np.rad2deg(np.linalg.norm(rvec))), "centre_mm": float(np.linalg.norm(dC)),
                            "focal_pct": float((s - 1.0) * 100.0),
                            "px": float(np.linalg.norm(c.project(X) - g.project(X), axis=-1).mean())}
        rec["calibration_error"] = errs
        rec["true_cameras"] = {c.name: camera_mapping(c) for c in rig.cameras}
    if np.any(studio.offsets != 0.0):
        rec["time_offsets_frames"] = {n: float(d) for n, d in zip(names, studio.offsets)}
    if cond.video_codec != "none":
        rec["video_psnr_db"] = {n: float(v.psnr) for n, v in zip(names, vids)}
        rec["plate_psnr_db"] = {n: float(plate_psnr[n]) for n in names}
    if studio.open_plates is not None:
        share = {n: float(1.0 - h[0] / h[1]) if h[1] > 0 else 0.0 for n, h in zip(names, hidden)}
        rec["occluded_share"] = share
        tot = hidden.sum(0)
        rec["occluded_share_all"] = float(1.0 - tot[0] / tot[1]) if tot[1] > 0 else 0.0
        rec["occluders"] = [{"camera": n, "min_mm": lo.tolist(), "max_mm": hi.tolist()} for n, lo, hi in studio.occluders]
    if prop_seen is not None:
        seen, px = prop_seen
        rec["prop_end_mm"] = [float(x) for x in prop_path(cond, settings.fps, truth.n_frames)[-1]]
        rec["prop_frames_in_view"] = {n: int(s.sum()) for n, s in zip(names, seen)}
        rec["prop_hidden_share"] = {n: float(1.0 - h[0] / h[1]) if h[1] > 0 else 0.0 for n, h in zip(names, px)}
        tot = px.sum(0)
        rec["prop_hidden_share_all"] = float(1.0 - tot[0] / tot[1]) if tot[1] > 0 else 0.0
    return rec


def describe_lines(cond, settings, rec: dict) -> tuple[str, ...]:
    """The contact sheet's lines of the conditions, with the measured figures (PSNR, occluded share)."""
    lines = list(describe(cond, settings))
    if "video_psnr_db" in rec:
        v = [x for x in rec["video_psnr_db"].values() if np.isfinite(x)]
        if v:
            lines.append(f"video PSNR {min(v):.1f}-{max(v):.1f} dB")
    if "calibration_error" in rec:
        px = [e["px"] for e in rec["calibration_error"].values()]
        lines.append(f"calibration error {np.mean(px):.1f} px mean")
    if "occluded_share_all" in rec:
        lines.append(f"actor hidden {100 * rec['occluded_share_all']:.0f} %")
    if "prop_frames_in_view" in rec:
        v = list(rec["prop_frames_in_view"].values())
        lines.append(f"prop in view {min(v)}-{max(v)} frames, hides {100 * rec['prop_hidden_share_all']:.0f} %")
    return tuple(lines)


# ----------------------------------------------------------------------------------------------
# reading
# ----------------------------------------------------------------------------------------------

def load_take_folder(path) -> Take:
    """The take folder ``path`` with its ground truth: ``fasttrack.take.read_take(path, need_truth=True)``."""
    return read_take(path, need_truth=True)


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
    spec = str(settings.rig_file) if settings.rig_file is not None else settings.rig
    rig = load_rig(spec, base=base, fps=settings.fps)
    unknown = [n for n in settings.cameras if n not in rig.names]
    if unknown:
        raise InputError(f"studio.cameras: {', '.join(map(repr, unknown))} not in rig {rig.name} "
                         f"(cameras: {', '.join(rig.names)})")
    rig = rig.select(settings.cameras)
    if settings.image_size is not None:
        rig = rig.resized(*settings.image_size)
    if resolve(settings).grey:                 # the conditions' grey sensors
        rig = replace(rig, cameras=tuple(replace(c, grey=True) for c in rig.cameras))
    return rig


def distractor_solids(cond, fps: float, n_frames: int) -> Solids | None:
    """The distractor of the conditions (None when there is none): its mocap take at ``fps`` from
    ``distractor_start``, ``n_frames`` long (its last frame held when it is shorter), its ground path
    centred on ``distractor_offset_mm``, in clothes other than the actor's."""
    if cond.distractor is None:
        return None
    # start-up: the mocap stack and the actor load when a take is rendered, not when one is tracked
    from ..motion.skeleton import read_mocap, resample
    from .actor import actor_from_clip
    clip = resample(read_mocap(cond.distractor), fps)
    start = int(cond.distractor_start)
    if start >= clip.n_frames:
        raise InputError(f"studio.degrade.distractor_start: {start} is beyond the {clip.n_frames} frames of "
                         f"{cond.distractor} at {fps:g} fps; lower it")
    sub = clip.frames(start, min(clip.n_frames, start + n_frames))
    solids = actor_from_clip(sub, DISTRACTOR_CLOTHING)
    if solids.n_frames < n_frames:
        idx = np.minimum(np.arange(n_frames), solids.n_frames - 1)
        solids = solids.frames(idx)
    _, P = sub.global_transforms()
    return translated(solids, centre_offset(P[:, 0, :2], cond.distractor_offset_mm))


def _part_clip(name: str, seq, where: str, fps: float, cap: int | None):
    """One take of config ``name`` read (T-pose dropped), resampled to ``fps`` and cut to start:stop (and ``cap``)."""
    # start-up: the mocap stack loads when a take is rendered
    from ..motion.skeleton import read_mocap, resample
    clip = resample(read_mocap(seq.file, seq.skeleton), fps)
    start = int(seq.start)
    stop = clip.n_frames if seq.stop is None else min(int(seq.stop), clip.n_frames)
    if start >= stop:
        raise InputError(f"{name}: {where}.start: {start} is beyond the take's {clip.n_frames} frames at "
                         f"{fps:g} fps ({seq.file}); lower start")
    if cap is not None:
        stop = min(stop, start + int(cap))
    return clip.frames(start, stop), start, stop


def render_take(studio, data, out, progress=None, frames: int | None = None, name: str = "run") -> Take:
    """Render the first test sequence of ``data.test`` (or the first ``data.join``) into ``out``.

    ``studio`` and ``data`` are the config's ``studio:`` and ``data:`` sections, ``name`` the config's
    name (for its errors); ``frames`` (or ``studio.frames``) caps the
    frame count (of each part, for a join); ``progress(line)`` receives one line per frame. The
    source take is read, its leading T-pose dropped, resampled to ``studio.fps``, cut to
    ``start:stop``, retargeted (the truth) and turned into the actor; with ``studio.center``
    everything moves so that the root's ground bounding box is centred in the capture volume.

    When ``data.join`` is non-empty its first entry is rendered instead: every part is prepared
    as above and the parts are joined (:func:`fasttrack.motion.join.join_spec_clips`: ``method: splice``
    with ``blend`` frames, ``data.blend`` when the join gives none, or ``method: phase``); the truth carries the parts' segments and
    ``synthetic = True``.
    """
    # start-up: the mocap stack and the actor load when a take is rendered, not when one is tracked
    from ..motion.join import join_spec_clips
    from ..motion.retarget import retarget
    from .actor import actor_from_clip
    st = studio
    joins = tuple(getattr(data, "join", ()) or ())
    if not data.test and not joins:
        raise InputError(f"{name}: data.test: no test sequence to render; add one "
                         f"({{file: ..., label: ..., start: 0, stop: 120}})")
    out = Path(out)
    rig = studio_rig(st)
    cap = frames if frames is not None else st.frames
    if joins:
        jn = joins[0]
        blend = int(data.blend if jn.blend is None else jn.blend)
        parts = [_part_clip(name, p, f"data.join[0].parts[{i}]", st.fps, cap) for i, p in enumerate(jn.parts)]
        sub, segments = join_spec_clips([c for c, _, _ in parts], jn, blend)
        start, stop = 0, sub.n_frames
        take_name, source, label, synthetic = jn.name, " + ".join(str(p.file) for p in jn.parts), \
            "+".join(p.label for p in jn.parts), True
        what = " + ".join(f"{Path(p.file).name} {a}:{b}" for p, (_, a, b) in zip(jn.parts, parts)) + \
            f" joined (blend {blend})"
    else:
        seq = data.test[0]
        sub, start, stop = _part_clip(name, seq, "data.test[0]", st.fps, cap)
        take_name, source, label, synthetic = seq.name or Path(seq.file).stem, str(seq.file), seq.label, False
        segments = ((seq.label, 0, sub.n_frames),)
        if getattr(seq, "labels", None) is not None:     # per-frame labels from a file
            # start-up: the mocap stack loads when a take is rendered
            from ..motion.labels import spec_segments, take_frames
            segments = spec_segments(seq, st.fps, start, stop, take_frames(seq, st.fps), "data.test[0]")
        what = f"{Path(seq.file).name} frames {start}:{stop}"
    ret = retarget(sub)
    if progress is not None:
        progress(f"render: {what} at {st.fps:g} fps, retargeting residual "
                 f"{ret.residual_mm:.1f} mm, rig {rig.name} ({', '.join(rig.names)})")
    G, P = sub.global_transforms()
    truth = Truth(name=take_name, fps=float(st.fps), markers=ret.markers, poses=ret.poses,
                  body=ret.body, joint_names=tuple(sub.skeleton.names), joint_positions=P, source=source,
                  seed=int(st.seed), frame_start=start, residual_mm=float(ret.residual_mm), label=label,
                  segments=tuple(segments), synthetic=synthetic)
    cond = resolve(st)
    solids = inflated(actor_from_clip(sub, st.clothing), cond.clothing_margin_mm)
    if st.center:
        off = centre_offset(P[:, 0, :2], VOLUME_TARGET[:2])
        truth = shifted_truth(truth, off)
        solids = translated(solids, off)
    distractor = distractor_solids(cond, st.fps, solids.n_frames)
    if distractor is not None:
        gap = np.linalg.norm(truth.joint_positions[:, 0, :2] - distractor_pelvis(distractor), axis=-1).min()
        if gap < 2 * CLEARANCE_MM + 400.0:
            raise InputError(f"studio.degrade.distractor_offset_mm: the distractor comes within {gap:.0f} mm of "
                             f"the actor; move it further away")

    def per_frame(f, n, seconds):
        if progress is not None:
            rate = (f + 1) * len(rig.cameras) / max(seconds, 1e-9)
            progress(f"render: frame {f + 1}/{n}  {rate:.1f} camera-frames/s")

    return write_take(out, rig, st, solids, truth, progress=per_frame, distractor=distractor)


def distractor_pelvis(solids: Solids) -> np.ndarray:
    """(F, 2) ground position of a distractor: the centre of its solids' bounding boxes."""
    lo, hi = solids.bounds[..., 0, :2].min(1), solids.bounds[..., 1, :2].max(1)
    return 0.5 * (lo + hi)
