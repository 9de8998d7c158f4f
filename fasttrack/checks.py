"""Checks a command makes before it does any work, each failing with a one-line InputError.

A config that loads (fasttrack.config: schema, types, bounds) can still name an output that
is a file, an output folder holding a user's own files, more particles than the machine can
hold, or videos shorter than their take says. These checks catch that before anything is
written or allocated:

* :func:`check_output` — ``output`` and ``data.cache`` are folders (or absent), and the output
  folder holds no user file that the run would overwrite (the run's ``config.yaml`` would
  replace a user's config of that name, e.g. with ``output: .``);
* :func:`clean_stale_temporaries` — the temporaries of :func:`fasttrack.io.atomic_path` left by
  a killed process (SIGKILL runs no clean-up) are removed on the next run of the folder;
* :func:`check_resources` — the memory a track needs (particles × cameras × image size and the
  kernel work arrays, :func:`track_memory_bytes`) against the memory available;
* :func:`check_take_videos` — every video and background plate of a take has the frames its
  ``rig.json`` says;
* :func:`check_job_files` — every job file on disk opens (``evaluate`` refuses a damaged one
  instead of leaving it out);
* :func:`checkpoint_changes` — what differs between a training checkpoint and the config
  (``train --resume`` refuses to mix two trainings);
* :func:`validate_config` — every check that needs no training (``config check``).
"""
from __future__ import annotations

import dataclasses
import json
import os
import re
import time
from pathlib import Path

import h5py
import numpy as np
import yaml

from .config import config_class, model_config_text, model_settings
from .errors import InputError
from .io import host_tag
from .schema import to_dict

#: the first bytes of every HDF5 file
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
#: files and folders an experiment writes at the top of its output folder (globs)
RUN_OUTPUTS = ("config.yaml", "report.md", "results.h5", "observations.h5", "errors.png", "errors_per_camera.png",
               "posterior_*.png", "overlay_*.avi", "take", "jobs", "models")
#: a temporary of an unknown or another host's process is removed once it is this old (seconds)
STALE_TEMPORARY_S = 24 * 3600.0
#: share of the available memory a track may plan to use
MEMORY_SHARE = 0.8


# ----------------------------------------------------------------------------------------------
# output folder
# ----------------------------------------------------------------------------------------------

def _is_config_dump(path: Path) -> bool:
    """True iff ``path`` is a resolved config as fasttrack writes it (every top-level key present)."""
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return False
    names = {f.name for f in dataclasses.fields(config_class())}
    return isinstance(data, dict) and names <= set(data)


def _is_hdf5(path: Path) -> bool:
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
    except OSError:
        return False
    return head == HDF5_SIGNATURE or head == b""


def check_output(cfg, config_path=None) -> None:
    """Refuse an ``output`` or ``data.cache`` that is a file, and an output folder with a user's file the run
    would overwrite (a folder is a run folder when its ``config.yaml`` is one fasttrack wrote)."""
    where = str(config_path) if config_path else str(cfg.name)
    out = Path(cfg.output)
    if out.exists() and not out.is_dir():
        raise InputError(f"{where}: output: {out} is a file, not a folder; choose a folder for the run's results")
    cache = getattr(cfg.data, "cache", None)
    if cache is not None and Path(cache).exists() and not Path(cache).is_dir():
        raise InputError(f"{where}: data.cache: {cache} is a file, not a folder; choose a folder (or null)")
    if not out.is_dir():
        return
    conf = out / "config.yaml"
    if conf.exists() and not _is_config_dump(conf):
        same = config_path is not None and conf.resolve() == Path(config_path).resolve()
        what = "this config itself" if same else "a config.yaml that fasttrack did not write"
        raise InputError(f"{where}: output: {out} holds {what}, which the run would overwrite with its resolved "
                         f"config; choose another output folder (e.g. runs/{cfg.name})")
    run_folder = conf.is_file()
    for pattern in RUN_OUTPUTS:
        folder_kind = "." not in pattern             # take, jobs, models: folders fasttrack makes
        for p in sorted(out.glob(pattern)):
            if p.name == "config.yaml":
                continue
            if folder_kind:
                if p.is_dir():
                    continue
            elif p.is_file() and (p.suffix == ".h5" and _is_hdf5(p) or p.suffix != ".h5" and run_folder):
                continue
            raise InputError(f"{where}: output: {p} is not from an earlier run of fasttrack and the run would "
                             f"overwrite it; choose another output folder or move the file")


_TMP_RE = re.compile(r"^\.(?P<stem>.*)\.(?P<host>[A-Za-z0-9-]+)\.(?P<pid>\d+)\.[^.]+\.tmp")


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` of this host exists (one of another user counts as alive)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_stale_temporaries(folder, now: float | None = None) -> list[Path]:
    """Remove the atomic_path temporaries under ``folder`` whose writer is gone; returns them.

    A temporary names its host and process (:func:`fasttrack.io.temporary_prefix`): one of this host whose
    process is dead is removed; one of another host, or of the older unnamed form, once it is
    :data:`STALE_TEMPORARY_S` old (a live writer elsewhere is never disturbed).
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    now = time.time() if now is None else now
    host = host_tag()
    removed = []
    for p in folder.rglob(".*.tmp*"):
        if not p.is_file():
            continue
        m = _TMP_RE.match(p.name)
        try:
            if m and m["host"] == host:
                stale = not pid_alive(int(m["pid"]))
            else:
                stale = now - p.stat().st_mtime > STALE_TEMPORARY_S
            if stale:
                p.unlink()
                removed.append(p)
        except OSError:
            continue
    return removed


# ----------------------------------------------------------------------------------------------
# memory
# ----------------------------------------------------------------------------------------------

def available_memory_bytes() -> int | None:
    """MemAvailable of /proc/meminfo (else the free physical pages); None when unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return None


def track_memory_bytes(particles: int, cameras: int, width: int, height: int, scale: float,
                       order: int = 1, hidden: int = 100, components: int = 1, threads: int = 1) -> int:
    """Bytes a track holds at once (an estimate that errs high, float64 unless noted):

    * per particle: poses and their copies (current, proposal, resampled, N history frames:
      40 × (N + 4)), the 15 segments' transforms and cones (15 × 24), the likelihood terms
      (cameras × 3), weights, ancestors and uniforms (8), the prior's hidden work (2 K H);
    * per camera: the video frame (W H × 3 bytes), the observation at ``scale`` (fg byte + float32
      distance map) and, per thread, the raster work arrays (a bit mask of the image and the
      outline buffers, W H / 8 bytes + 16 kB).
    """
    P, C = int(particles), int(cameras)
    per_particle = 8 * (40 * (order + 4) + 15 * 24 + 3 * C + 8 + 2 * components * hidden)
    ws, hs = max(1, round(width * scale)), max(1, round(height * scale))
    per_camera = width * height * 3 + ws * hs * 5 + max(1, threads) * (ws * hs // 8 + 16384)
    return P * per_particle + C * per_camera


def _rig_size(cfg) -> tuple[int, int, int]:
    """(cameras, width, height) the config tracks with (the largest camera's size)."""
    take = getattr(cfg.data, "take", None)
    if take:
        # start-up: a check loads the stage it checks (the CLI's checks run before every command)
        from .studio.rig import read_rig_file
        rig_file = Path(take) / "rig.json"
        if not rig_file.is_file():
            raise InputError(f"{cfg.name}: data.take: {take} is not a take folder (no rig.json); render one with "
                             f"fasttrack render or lay out video/, background/, calibration/")
        cams = read_rig_file(rig_file).cameras
    else:
        # start-up: a check loads the stage it checks (the CLI's checks run before every command)
        from .studio.take import studio_rig
        cams = studio_rig(cfg.studio).cameras
    chosen = [c for c in cams if not cfg.tracker.cameras or c.name in cfg.tracker.cameras]
    n = 1 if cfg.tracker.monocular else len(chosen or cams)
    return n, max(c.width for c in cams), max(c.height for c in cams)


def check_resources(cfg, config_path=None) -> None:
    """Refuse a tracker whose particles × cameras × image size will not fit in the available memory."""
    avail = available_memory_bytes()
    if avail is None:
        return
    C, W, H = _rig_size(cfg)
    order = max([cfg.model.order] + [int(m.model.get("order", 0)) for m in cfg.methods
                                     if isinstance(getattr(m, "model", None), dict)])
    comps = max([cfg.model.components] + [int(m.model.get("components", 0)) for m in cfg.methods
                                           if isinstance(getattr(m, "model", None), dict)])
    P = int(cfg.tracker.particles)
    args = dict(cameras=C, width=W, height=H, scale=float(cfg.observe.scale), order=order,
                hidden=int(cfg.model.hidden), components=comps, threads=max(1, os.cpu_count() or 1))
    need = track_memory_bytes(P, **args)
    if need <= MEMORY_SHARE * avail:
        return
    per = track_memory_bytes(1, **args) - track_memory_bytes(0, **args)
    fit = max(0, int((MEMORY_SHARE * avail - track_memory_bytes(0, **args)) // max(per, 1)))
    where = str(config_path) if config_path else str(cfg.name)
    raise InputError(f"{where}: tracker.particles: {P} particles x {C} camera(s) of {W}x{H} need about "
                     f"{_size(need)} (particle states, likelihood terms and kernel work arrays) but "
                     f"{_size(avail)} is available; lower tracker.particles (at most about {fit} here)")


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024.0
    return f"{n:.1f} PiB"


# ----------------------------------------------------------------------------------------------
# videos, job files, checkpoints
# ----------------------------------------------------------------------------------------------

def readable_frames(path, at_least: int | None = None) -> int:
    """Frames of a video that decode: ``at_least`` at once if frame ``at_least − 1`` reads, else a count."""
    # start-up: a check loads the stage it checks (the CLI's checks run before every command)
    import cv2
    cap = cv2.VideoCapture(str(path))
    try:
        if not Path(path).is_file() or not cap.isOpened():
            raise InputError(f"{path}: cannot open the video (missing file or unsupported codec)")
        if at_least:
            cap.set(cv2.CAP_PROP_POS_FRAMES, at_least - 1)
            if cap.grab():
                return int(at_least)
            cap.release()
            cap = cv2.VideoCapture(str(path))
        n = 0
        while cap.grab():
            n += 1
        return n
    finally:
        cap.release()


def take_frame_counts(folder) -> tuple[int | None, int | None]:
    """(video frames, plate frames) that a take folder's ``rig.json`` says (None where it does not)."""
    rig_file = Path(folder) / "rig.json"
    try:
        info = json.loads(rig_file.read_text()).get("take") or {}
    except (OSError, ValueError, AttributeError):
        return None, None
    def num(k):
        v = info.get(k) if isinstance(info, dict) else None
        return int(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and v >= 1 else None
    return num("frames"), num("background_frames")


def check_take_videos(folder) -> None:
    """Refuse a take whose videos or background plates hold fewer frames than its ``rig.json`` says."""
    folder = Path(folder)
    frames, plates = take_frame_counts(folder)
    for sub, want, what in (("video", frames, "video"), ("background", plates, "background plate")):
        if want is None or not (folder / sub).is_dir():
            continue
        for p in sorted((folder / sub).glob("*.avi")):
            n = readable_frames(p, want)
            if n < want:
                raise InputError(f"{p}: the {what} has {n} readable frames but {folder / 'rig.json'} says {want} "
                                 f"(file truncated?); render or copy the take again")


def check_job_files(paths) -> None:
    """Refuse a job file on disk that does not open as a fasttrack job (truncated or damaged)."""
    for p in paths:
        p = Path(p)
        if not p.exists():
            continue
        try:
            with h5py.File(p, "r") as f:
                ok = "format" in f.attrs and "stamp" in f.attrs
        except OSError:
            ok = False
        if not ok:
            raise InputError(f"{p}: not a readable job file (truncated or damaged); delete it and rerun the job "
                             f"(fasttrack run, sweep or track)")


#: model settings that may change between a checkpoint and ``train --resume``: how long, how often
#: to checkpoint, and how a trained prior is used (not how it learns)
RESUMABLE_CHANGES = ("epochs", "checkpoint_every", "precision", "start_noise", "final_mean_field",
                     "component_draw")


def checkpoint_changes(ck_model, settings, cfg) -> list[str]:
    """What differs between a checkpoint's training and the config's: learning settings and training data.

    ``ck_model`` is the checkpoint's MotionModel (settings and config_text are stored with it).
    """
    out = []
    a, b = to_dict(ck_model.settings), to_dict(settings)
    for k in sorted(set(a) | set(b)):
        if k in RESUMABLE_CHANGES or k.startswith("_"):
            continue
        if a.get(k) != b.get(k):
            out.append(f"model.{k} {a.get(k)!r} -> {b.get(k)!r}")
    try:
        old = yaml.safe_load(ck_model.config_text or "") or {}
    except yaml.YAMLError:
        old = {}
    old_data = old.get("data") if isinstance(old, dict) else None
    if isinstance(old_data, dict):
        new_data = to_dict(cfg.data)
        for k in ("train", "fps"):
            if old_data.get(k) != new_data.get(k):
                out.append(f"data.{k}")
    return out


# ----------------------------------------------------------------------------------------------
# the whole config, as far as it goes without training
# ----------------------------------------------------------------------------------------------

def validate_config(cfg, config_path=None) -> list[str]:
    """Every check ``run`` makes before training, without writing anything; returns notes (one line each).

    Mocap files and skeletons exist and read, the rig and its cameras, the methods and their
    model settings, model files, the init file, a ``data.take`` folder and its videos, the
    observe settings, the output folder and the memory of the tracker.
    """
    notes = []
    check_output(cfg, config_path)
    # start-up: a check loads the stage it checks (the CLI's checks run before every command)
    from .motion import datasets
    n = 0
    if cfg.data.train:
        n += len(datasets.train_sequences(cfg.data))
    if cfg.data.test or getattr(cfg.data, "join", None):
        n += len(datasets.test_sequences(cfg.data))
    notes.append(f"{n} mocap take(s) read and retargeted")
    # start-up: a check loads the stage it checks (the CLI's checks run before every command)
    from .vision.background import check_settings
    check_settings(cfg.observe)
    take = getattr(cfg.data, "take", None)
    if take:
        check_take_videos(take)
    check_resources(cfg, config_path)
    # cycle: artefacts imports checks (and the tracker's stack loads only for this check)
    from .experiment.plan import methods_of
    from .tracking.pose_files import read_pose_file
    for m in methods_of(cfg):
        if m.dynamics == "model":
            if m.model_file is not None:
                # start-up: a check loads the stage it checks (the CLI's checks run before every command)
                from .models.io import load_model
                load_model(m.model_file)
            else:
                model_settings(cfg, m)
    if cfg.tracker.init not in ("truth", "search"):
        read_pose_file(cfg.tracker.init)
    if not take:
        # start-up: a check loads the stage it checks (the CLI's checks run before every command)
        from .studio.take import studio_rig
        names = studio_rig(cfg.studio).names
        unknown = [c for c in cfg.tracker.cameras if c not in names]
        if unknown:
            raise InputError(f"{config_path or cfg.name}: tracker.cameras: {', '.join(map(repr, unknown))} not a "
                             f"camera of the rig ({', '.join(names)})")
    return notes


def resume_problems(cfg, settings, ck) -> list[str]:
    """What keeps checkpoint ``ck`` from continuing the training the config asks for (empty: it can).

    Learning settings (:func:`checkpoint_changes`), the training takes and rate, and the training
    data's content (its normaliser: the per-dimension mean and std of the training windows).
    """
    # start-up: a check loads the stage it checks (the CLI's checks run before every command)
    from .models.io import load_checkpoint
    from .models.train import training_data
    model, _ = load_checkpoint(ck)
    out = checkpoint_changes(model, settings, cfg)
    if not out and model.normalizer is not None:
        norm = training_data(cfg.data, settings)[4]
        a, b = model.normalizer, norm
        if a.mean.shape != b.mean.shape or not (np.array_equal(a.mean, b.mean) and np.array_equal(a.std, b.std)):
            out.append("the training data's content")
    return out


def train_for_run(cfg, settings, path, progress=None):
    """Train a prior for ``run`` / ``sweep``: continue a checkpoint an interrupted run left when it is of
    this very training, else remove it and start afresh; remove it once the model is written."""
    # start-up: a check loads the stage it checks (the CLI's checks run before every command)
    from .models.train import DivergenceError, checkpoint_path, train_from_data
    ck = checkpoint_path(path)
    resume = False
    if ck.is_file():
        try:
            resume = not resume_problems(cfg, settings, ck)
        except InputError:
            resume = False
        if progress is not None:
            progress(f"model {Path(path).name}: " + ("continuing the interrupted training from its checkpoint"
                                                     if resume else "its checkpoint is of other settings; "
                                                     "training afresh"))
        if not resume:
            ck.unlink(missing_ok=True)
    try:
        model = train_from_data(settings, cfg.data, path, seed=cfg.seed,
                                config_text=model_config_text(cfg, settings), progress=progress, resume=resume)
    except DivergenceError as e:
        text = str(e).split(": " + str(ck), 1)[0]
        raise DivergenceError(f"{text}; then rerun", e.epoch, e.last_good) from None
    ck.unlink(missing_ok=True)
    return model
