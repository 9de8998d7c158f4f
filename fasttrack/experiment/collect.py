"""Collecting the job files of an experiment into results.h5, report.md, plots and overlay videos.

A job file (``jobs/<key>.h5``, format :data:`JOB_FORMAT`, written by
:func:`fasttrack.experiment.runner.run_job`) holds per-frame datasets ``frames``, ``estimates``
(T, 40), ``ess``, ``posterior`` (T, K), ``degenerate``, ``init_poses``, ``markers``, the no-truth
signals ``lost``, ``reinit``, ``coverage``, ``overlap``, ``estimate_loglik`` (fasttrack.tracking.lost)
and, with ground truth, ``marker_errors`` (T, 15) and ``errors``; attributes ``method``, ``seed``,
``cameras``, ``key``, ``stamp``, ``seconds_<stage>``, ``init``, ``start_<name>`` (an ``init: search``
start: heading, height, score, …) and the resolved ``config``.
"""
from __future__ import annotations

from pathlib import Path

import cv2
import h5py
import numpy as np

from .. import __version__
from ..config import dump_config
from ..errors import InputError
from ..evaluation.metrics import MethodErrors
from ..evaluation.plots import plot_component_posterior, plot_frame_errors, plot_per_camera
from ..evaluation.report import (HealthRow, LostRow, TrackSummary, health_lines, lost_lines, start_lines,
                                 write_report)
from ..io import atomic_path
from ..models.io import load_model
from ..tracking.lost import LOST_RULE, frame_ranges, ranges_text
from ..vision.overlay import draw_pose, write_overlay_video
from .artefacts import log, method_models, observations_path
from .plan import method_by_name
from .takes import has_truth, load_take, take_body, take_dir

#: the format number of a job file (collect refuses others)
JOB_FORMAT = 1

#: a frame is unhealthy when its ESS falls below this fraction of the particles (report "Health")
LOW_ESS_FRACTION = 0.01


def read_job(path: Path) -> dict:
    """The datasets and attributes of a job file (one-line InputError if it is not one)."""
    with h5py.File(path, "r") as f:
        if f.attrs.get("format") != JOB_FORMAT:
            raise InputError(f"{path}: not a fasttrack job file of format {JOB_FORMAT}; delete it to rerun the job")
        d = {k: f[k][()] for k in f.keys()}
        d.update({k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in f.attrs.items()})
    return d


def _segments_of(take, frames: np.ndarray) -> list[tuple[str, int, int]]:
    """Activity segments of the take, re-indexed to tracked frames (frame index − frames[0])."""
    segs = []
    off = int(frames[0])
    for label, a, b in getattr(take, "segments", ()) or ():
        a2, b2 = max(int(a) - off, 0), min(int(b) - off, len(frames))
        if b2 > a2:
            segs.append((str(label), a2, b2))
    return segs if len(segs) > 1 else []


def _labels_of(cfg, meth: str, K: int) -> list[str] | None:
    """Component labels of a method's prior, when it has K of them."""
    mp = method_models(cfg, method_by_name(cfg, meth))[0]
    if mp is None:
        return None
    lab = tuple(load_model(mp).labels or ())
    return list(lab) if len(lab) == K else None


def _timing_line(meth, cams, runs) -> str:
    n = np.mean([len(j["frames"]) for j in runs])
    s = {k: np.median([j.get(f"seconds_{k}", np.nan) for j in runs]) for k in ("predict", "likelihood",
                                                                               "resample_other", "total")}
    return (f"{meth} @ {'+'.join(cams)}: {n / s['total']:.2f} frames/s "
            f"(per frame: predict {s['predict'] / n * 1e3:.0f} ms, likelihood "
            f"{s['likelihood'] / n * 1e3:.0f} ms, resampling+rest {s['resample_other'] / n * 1e3:.0f} ms)")


def _health_row(name: str, runs: list[dict], particles: int) -> HealthRow:
    """Unhealthy frames of a method's runs (job files before health was kept: from their ESS)."""
    def count(j, key):
        return int(np.sum(j[key])) if key in j else 0
    low = sum(int(np.sum(j["ess"] < LOW_ESS_FRACTION * particles)) for j in runs)
    return HealthRow(name, len(runs), int(max(len(j["frames"]) for j in runs)), low,
                     sum(count(j, "degenerate") for j in runs), sum(count(j, "no_foreground") for j in runs),
                     sum(bool(j.get("stopped", False)) for j in runs))


def _lost_row(name: str, runs: list[dict]) -> LostRow:
    """Lost frames and re-starts of a method's runs (job files before tracker.lost: none). A run made by
    an earlier lost rule (``lost_rule`` ≠ :data:`~fasttrack.tracking.lost.LOST_RULE`) is not counted,
    and says so: its frames follow that rule, not today's."""
    current = [int(j.get("lost_rule", 1)) == LOST_RULE for j in runs]
    lost = [np.asarray(j.get("lost", np.zeros(0, bool)), dtype=bool) if ok else np.zeros(0, bool)
            for j, ok in zip(runs, current)]
    again = [int(np.sum(j.get("reinit", 0))) for j in runs]
    where = "; ".join(f"seed {j['seed']}: {ranges_text(frame_ranges(f, int(j['frames'][0])))}"
                      for j, f in sorted(zip(runs, lost), key=lambda r: r[0]["seed"]) if f.any())
    stale = sorted(int(j["seed"]) for j, ok in zip(runs, current) if not ok and "lost" in j)
    if stale:
        where = "; ".join(x for x in (where, f"seeds {', '.join(map(str, stale))}: made by an earlier lost rule, "
                                             f"not counted (delete their job files to rerun)") if x)
    return LostRow(name, len(runs), sum(bool(f.any()) for f in lost), sum(int(f.sum()) for f in lost), sum(again),
                   where)


def _start_of(job: dict) -> dict:
    """The ``start_<name>`` attributes of a job file (an ``init: search`` start), as {name: value}."""
    return {k[len("start_"):]: v for k, v in job.items() if k.startswith("start_")}


def write_start_picture(path: Path, take, pose: np.ndarray, body, columns: int = 2) -> Path:
    """A PNG of the start pose's outlines over frame 0 of every camera, tiled ``columns`` wide."""
    tiles = []
    for cam in take.cameras:
        cap = cv2.VideoCapture(str(take.videos[cam.name]))
        ok, frame = cap.read()
        cap.release()
        if not ok:
            raise InputError(f"{take.videos[cam.name]}: frame 0 cannot be read; re-encode the video")
        img = draw_pose(frame, pose, body, cam, thickness=2)
        cv2.putText(img, cam.name, (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 2, cv2.LINE_AA)
        tiles.append(img)
    h = max(t.shape[0] for t in tiles)
    w = max(t.shape[1] for t in tiles)
    rows = -(-len(tiles) // columns)
    sheet = np.zeros((rows * h, columns * w, 3), dtype=np.uint8)
    for i, t in enumerate(tiles):
        r, c = divmod(i, columns)
        sheet[r * h:r * h + t.shape[0], c * w:c * w + t.shape[1]] = t
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), sheet):
            raise InputError(f"{path}: cannot write the start picture; check the output folder")
    return path


def collect(cfg, paths, progress=log, overlay: bool = True) -> Path:
    """Gather job files into results.h5, report.md, PNG plots and overlay videos; returns report.md."""
    out = Path(cfg.output)
    jobs = [read_job(Path(p)) for p in paths]
    if not jobs:
        raise InputError(f"{cfg.name}: no finished jobs under {out / 'jobs'}; run the jobs first")
    take = load_take(take_dir(cfg))
    groups: dict[tuple, list[dict]] = {}
    for j in jobs:
        groups.setdefault((tuple(j["cameras"]), j["method"]), []).append(j)
    order = [m.name for m in cfg.methods]
    keys = sorted(groups, key=lambda k: (k[0], order.index(k[1]) if k[1] in order else 99))
    camsets = sorted({k[0] for k in keys})
    mono = len(camsets) > 1
    frames = jobs[0]["frames"]
    T = min(len(j["frames"]) for j in jobs)
    truth = has_truth(take) and all("marker_errors" in j for j in jobs)
    errors, per_cam, tracks = [], {}, []
    for cams, meth in keys:
        runs = sorted(groups[(cams, meth)], key=lambda j: j["seed"])
        name = f"{meth} @ {'+'.join(cams)}" if mono else meth
        if truth:
            me = MethodErrors(name, np.stack([j["marker_errors"][:T] for j in runs]))
            errors.append(me)
            per_cam.setdefault("+".join(cams), []).append(MethodErrors(meth, me.marker))
        ess = np.stack([j["ess"][:T] for j in runs])
        tracks.append(TrackSummary(name, len(runs), T, float(ess.mean()), float(ess.mean(axis=1).std()),
                                   float(ess.min()), int(cfg.tracker.particles)))
    segments = _segments_of(take, frames[:T])
    figures = []
    if truth:
        fig = plot_frame_errors(out / "errors.png", errors if not mono else errors[:0] or errors, segments,
                                title=f"{cfg.name}: 15-marker error per frame", frame_offset=int(frames[0]))
        figures.append(("Error per frame (mean ± 1 std over runs)", fig.name))
        if mono:
            fig = plot_per_camera(out / "errors_per_camera.png", per_cam, title=f"{cfg.name}: monocular",
                                  frame_offset=int(frames[0]))
            figures.append(("Monocular: error per frame per camera", fig.name))
    for cams, meth in keys:
        runs = groups[(cams, meth)]
        post = np.mean([j["posterior"][:T] for j in runs], axis=0)
        if post.shape[1] > 1:
            fig = plot_component_posterior(out / f"posterior_{meth}_{'-'.join(cams)}.png", post,
                                           _labels_of(cfg, meth, post.shape[1]),
                                           title=f"{meth}: component posterior ({len(runs)} runs)",
                                           frame_offset=int(frames[0]), kind="area" if post.shape[1] <= 3 else "heat")
            figures.append((f"{meth}: component posterior over frames", fig.name))
    timing = [_timing_line(meth, cams, groups[(cams, meth)]) for cams, meth in keys]
    health = health_lines([_health_row(f"{meth} @ {'+'.join(cams)}" if mono else meth, groups[(cams, meth)],
                                       int(cfg.tracker.particles)) for cams, meth in keys], LOW_ESS_FRACTION)
    rule = cfg.tracker.lost
    health += lost_lines([_lost_row(f"{meth} @ {'+'.join(cams)}" if mono else meth, groups[(cams, meth)])
                          for cams, meth in keys], rule.frames, rule.coverage, rule.overlap)
    start = _start_of(jobs[0])
    picture = None
    if start and overlay:
        picture = write_start_picture(out / "start.png", take, np.asarray(jobs[0]["init_poses"])[0],
                                      take_body(cfg, take)).name
    n_take = len(take.poses) if truth and take.poses is not None else _observed_frames(cfg)
    notes = [f"Take: {take_dir(cfg)} ({n_take} frames at {take.fps:g} fps; tracked frames "
             f"{int(frames[0])}..{int(frames[T - 1])}); {cfg.tracker.particles} particles; "
             f"filter {cfg.tracker.filter}.", "Speed (median over runs): " + "; ".join(timing)]
    shares = {m.name: m.tau_share for m in cfg.methods if m.tau_share is not None}
    chosen = sorted({(j["method"], round(float(j["prior_tau"]), 1)) for j in jobs
                     if j["method"] in shares and "prior_tau" in j})
    if chosen:
        notes.append("Test temperature chosen on the training data (tau_share): " + "; ".join(
            f"{m} τ {t:g} (share {shares[m]:g})" for m, t in chosen) + ".")
    inits = sorted({str(j["init"]) for j in jobs if "init" in j})
    if cfg.tracker.init != "truth" and inits:
        notes.insert(1, "Initial poses: " + "; ".join(inits) + ".")
    if getattr(take, "synthetic", False):
        notes.insert(0, "The test sequence is a synthetic join of two takes with a short blend (flagged as joined).")
    report = write_report(out / "report.md", errors, title=f"{cfg.name}", segments=segments,
                          lost_mm=cfg.evaluation.lost_mm, lost_frames=cfg.evaluation.lost_frames,
                          notes=notes, figures=figures, config_text=dump_config(cfg),
                          frame_offset=int(frames[0]), tracks=() if truth else tracks, health=health,
                          start=start_lines(start, picture))
    write_results(out / "results.h5", cfg, take if truth else None, jobs, frames[:T])
    if overlay:
        write_overlays(cfg, take, groups, keys, frames[:T], progress)
    progress(f"report: {report}")
    return report


def write_results(path: Path, cfg, take, jobs: list[dict], frames: np.ndarray) -> Path:
    """results.h5: the true markers (``take`` with truth, else None), then one group per job."""
    T = len(frames)
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        f.attrs["config"] = dump_config(cfg)
        f.attrs["version"] = __version__
        f.attrs["has_truth"] = take is not None
        if take is not None:
            f["truth_markers"] = take.markers[frames]
        f["frames"] = frames
        for j in jobs:
            g = f.create_group(j["key"])
            for k in ("estimates", "markers", "errors", "marker_errors", "ess", "posterior"):
                if k in j:
                    g[k] = j[k][:T]
            for k in ("method", "seed", "cameras"):
                g.attrs[k] = j[k]
            g.attrs["seconds_total"] = j.get("seconds_total", np.nan)
    return path


def _observed_frames(cfg) -> int:
    """Frames of the take, from observations.h5 (a take without ground truth); 0 if unknown."""
    try:
        with h5py.File(observations_path(cfg), "r") as f:
            return int(f["fg"].shape[0])
    except (OSError, KeyError):
        return 0


def write_overlays(cfg, take, groups, keys, frames, progress=log):
    """Overlay video of the first run of each method on the first camera of its set (true markers as dots)."""
    by_name = {c.name: c for c in take.cameras}
    body = take_body(cfg, take)
    for cams, meth in keys:
        j = sorted(groups[(cams, meth)], key=lambda j: j["seed"])[0]
        cam = by_name[cams[0]]
        path = Path(cfg.output) / f"overlay_{meth}_{cam.name}.avi"
        write_overlay_video(path, take.videos[cam.name], j["estimates"][:len(frames)], body, cam, take.fps,
                            truth=take.markers[frames] if has_truth(take) else None, start=int(frames[0]))
        progress(f"overlay: {path}")
