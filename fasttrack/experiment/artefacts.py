"""The artefacts of an experiment and every rule that decides whether a cached one is reused.

Each artefact under ``cfg.output`` is made by one ``ensure_*`` function and reused only while
(1) its *stamp* — a short hash of the settings that would make it now — equals the stamp stored
beside it (``<file>.stamp``, or the ``stamp`` attribute of a job file), (2) the content digests of
the files it was made from equal the recorded ones (:mod:`.digests`; recorded on the stamp file's
second line, or the ``inputs`` attribute of a job file), and (3) it opens and reads. Otherwise it is
made again, with a one-line notice saying why when it was there:

    artefact                     made by                stamped on
    models/<stamp>.h5            ensure_model           ModelSettings less PREDICTION_ONLY, data.train, data.fps
    take/ (truth.h5.stamp)       ensure_take            studio, data.test, data.join, data.blend, data.fps
    observations.h5              ensure_observations    observe, the take's stamp (or data.take's path)
    jobs/<key>.h5                runner.run_job         job_stamp: method, prior, tracker_stamp_part, likelihood,
                                                        observe, the take, seeds, cameras

    artefact                     its input files (content digests)
    models/<stamp>.h5            every file of data.train (mocap, skeletons, labels, maps)
    take/                        every file of data.test and data.join
    observations.h5              the take's rig.json, video/, background/, calibration/
    jobs/<key>.h5                observations.h5, the take's files with truth.h5, the method's model files

Artefacts made before content digests were recorded (a stamp file of one line, a job file without
``inputs``) are adopted: their digests are recorded on first reuse, so existing runs stay current.

The rules that keep old artefacts current when settings are added all live here:
:func:`stamped_dict` leaves out, while they hold their default, the fields a settings class lists in
its ``STAMP_OMIT_AT_DEFAULT`` (declared beside the fields, read only here); :data:`PREDICTION_ONLY`
holds the model settings that change how a prior is used, not how it is trained;
:func:`tracker_stamp_part` is the stamped form of ``tracker:``.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import h5py

from ..checks import train_for_run      # resumes or removes an interrupted run's checkpoint
from ..config import dump_config, model_settings
from ..errors import FasttrackError, InputError
from ..io import write_text
from ..models.io import load_model
from ..models.settings import ModelSettings
from ..schema import settings_fields, to_dict
from ..studio.take import load_take_folder, render_take
from ..tracking.pose_files import initial_poses_from_file, read_pose_file
from ..tracking.lost import LOST_RULE
from ..tracking.methods import MethodSpec
from ..vision.observe import write_observations
from .digests import Digests, files_in, take_files
from .plan import Job, job_path, method_by_name, methods_of
from .takes import load_take, take_body, take_dir


def log(msg: str) -> None:
    """Progress on stderr (stdout stays for results)."""
    print(msg, file=sys.stderr, flush=True)


# ----------------------------------------------------------------------------------------------
# stamps
# ----------------------------------------------------------------------------------------------

def stamped_dict(part):
    """The stamped form of a settings object: its plain dict, less the fields its class lists in
    ``STAMP_OMIT_AT_DEFAULT`` while they hold their default (settings added after stamps were
    first written, so that artefacts made before them stay current), at every depth (settings
    nested in lists, e.g. ``data.train`` entries). Other values pass through."""
    if isinstance(part, (list, tuple)):
        return [stamped_dict(v) for v in part]
    if not (dataclasses.is_dataclass(part) and not isinstance(part, type)):
        return to_dict(part)
    d = {f.name: stamped_dict(getattr(part, f.name)) for f in settings_fields(part)}
    defaults = {f.name: f.default for f in settings_fields(part)}
    for name in getattr(type(part), "STAMP_OMIT_AT_DEFAULT", ()):
        if getattr(part, name) == defaults[name]:
            d.pop(name)
    return d


def stamp(*parts) -> str:
    """sha1 (12 hex digits) of the canonical JSON of ``parts`` (settings objects or plain values,
    in the form of :func:`stamped_dict`)."""
    text = json.dumps([stamped_dict(p) for p in parts], sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def read_record(path: Path) -> tuple[str | None, dict | None]:
    """(stamp, recorded input digests or None) stored in ``<path>.stamp``; (None, None) if absent."""
    p = Path(str(path) + ".stamp")
    try:
        lines = p.read_text().splitlines()
    except (OSError, UnicodeDecodeError):
        return None, None
    inputs = None
    if len(lines) > 1:
        try:
            inputs = json.loads(lines[1])
        except ValueError:
            inputs = {"unreadable": "record"}
    return (lines[0].strip() if lines else None), inputs


def read_stamp(path: Path) -> str | None:
    """The stamp stored in ``<path>.stamp``, or None."""
    return read_record(path)[0]


def write_stamp(path: Path, value: str, inputs: dict | None = None) -> None:
    """Store ``value`` (and the input digests) in ``<path>.stamp`` (atomically)."""
    text = value + "\n" + (json.dumps(inputs, sort_keys=True) + "\n" if inputs is not None else "")
    write_text(Path(str(path) + ".stamp"), text)


def is_fresh(path: Path, value: str) -> bool:
    """True iff ``path`` exists and was made by settings with stamp ``value`` (inputs not checked)."""
    return Path(path).exists() and read_stamp(path) == value


def changed_input(recorded: dict, now: dict) -> str | None:
    """The first input file whose digest differs between ``recorded`` and ``now`` (None: the same)."""
    for k in sorted(set(recorded) | set(now)):
        if recorded.get(k) != now.get(k):
            return k
    return None


def is_current(path: Path, value: str, inputs: dict, what: str, progress, check=None) -> bool:
    """True iff the artefact at ``path`` may be reused: stamp ``value``, the recorded input digests
    equal ``inputs``, and ``check(path)`` (a reason it cannot be read, or None) finds nothing.

    When it is there but not reusable for its inputs or its content, ``progress`` gets one line
    saying why. A record without digests (made before they were kept) is adopted: ``inputs`` is
    recorded now.
    """
    path = Path(path)
    if not path.exists():
        return False
    st, recorded = read_record(path)
    if st != value:
        return False
    if recorded is not None and recorded != inputs:
        progress(f"{what}: input {changed_input(recorded, inputs)} changed since it was made; making it again")
        return False
    if check is not None:
        reason = check(path)
        if reason:
            progress(f"{what}: cannot be read ({reason}); making it again")
            return False
    if recorded is None:
        write_stamp(path, value, inputs)
    return True


def _reason(exc: BaseException) -> str:
    """A one-line reason from an exception (its message, first 160 characters)."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text[:160]


def unreadable_model(path: Path) -> str | None:
    """Why model.h5 at ``path`` cannot be read, or None."""
    try:
        load_model(path)
    except (FasttrackError, OSError, KeyError, ValueError, TypeError) as e:
        return _reason(e)
    return None


def unreadable_take(truth: Path) -> str | None:
    """Why the take folder of ``truth`` (its truth.h5) cannot be read, or None."""
    try:
        load_take_folder(Path(truth).parent)
    except (FasttrackError, OSError, KeyError, ValueError, TypeError) as e:
        return _reason(e)
    return None


def unreadable_observations(path: Path) -> str | None:
    """Why observations.h5 cannot be read (its layout, its first and last frames), or None."""
    try:
        with h5py.File(path, "r") as f:
            fg, dt = f["fg"], f["edge_dt"]
            names = [str(n) for n in f.attrs["cameras"]]
            float(f.attrs["scale"])
            if fg.shape != dt.shape or fg.ndim != 4 or fg.shape[0] < 1 or fg.shape[1] != len(names):
                return f"datasets of shapes {fg.shape} and {dt.shape} for {len(names)} cameras"
            for t in (0, fg.shape[0] - 1):
                fg[t]
                dt[t]
    except (OSError, KeyError, ValueError, TypeError) as e:
        return _reason(e)
    return None


# ----------------------------------------------------------------------------------------------
# priors
# ----------------------------------------------------------------------------------------------

#: model settings that change how a trained prior is used (prediction), not how it is trained: a
#: prior's stamp holds them at these values (their former defaults, so priors trained before stay current)
PREDICTION_ONLY = {"precision": "float64", "start_noise": 0.0, "final_mean_field": False, "component_draw": "step"}


def training_stamp(cfg, ms) -> str:
    """Stamp of what a trained prior depends on: ModelSettings ``ms`` less PREDICTION_ONLY, the training data, fps."""
    return stamp(dataclasses.replace(ms, **PREDICTION_ONLY), cfg.data.train, cfg.data.fps)


def model_path(cfg, ms) -> Path:
    """``cfg.output/models/<training stamp>.h5``."""
    return Path(cfg.output) / "models" / f"{training_stamp(cfg, ms)}.h5"


def ensure_model(cfg, ms, progress=log) -> Path:
    """Train (or reuse) the prior for ModelSettings ``ms`` on ``cfg.data.train``; returns model.h5's path."""
    path = model_path(cfg, ms)
    st = training_stamp(cfg, ms)
    inputs = Digests(cfg.output).of(files_in(cfg.data.train))
    if is_current(path, st, inputs, f"model {path.name}", progress, unreadable_model):
        progress(f"model {path.name}: reusing (K={ms.components}, order {ms.order})")
        return path
    progress(f"model {path.name}: training K={ms.components}, order {ms.order}, H={ms.hidden}, "
             f"{ms.epochs} epochs")
    train_for_run(cfg, ms, path, progress=progress)
    write_stamp(path, st, inputs)
    return path


def lower_settings(cfg, method: MethodSpec, ms: ModelSettings | None = None) -> ModelSettings:
    """The first-order prior that grows the history of an order-N method at start-up."""
    return dataclasses.replace(ms if ms is not None else cfg.model, order=1)


def method_models(cfg, method: MethodSpec) -> tuple[Path | None, Path | None]:
    """(model path, lower-order model path or None) for a model method; (None, None) for the baseline."""
    if method.dynamics == "baseline":
        return None, None
    if method.model_file is not None:
        if not Path(method.model_file).is_file():
            raise InputError(f"{cfg.name}: methods[{method.name}].model_file: {method.model_file} does not exist")
        order = load_model(method.model_file).order
        lower = model_path(cfg, lower_settings(cfg, method)) if order > 1 else None
        return Path(method.model_file), lower
    ms = model_settings(cfg, method)
    lower = model_path(cfg, lower_settings(cfg, method, ms)) if ms.order > 1 else None
    return model_path(cfg, ms), lower


# ----------------------------------------------------------------------------------------------
# take and observations
# ----------------------------------------------------------------------------------------------

def take_stamp(cfg) -> str:
    """Stamp of a studio take: the studio settings and the test motion."""
    return stamp(cfg.studio, cfg.data.test, getattr(cfg.data, "join", None), cfg.data.blend, cfg.data.fps)


def ensure_take(cfg, progress=log) -> Path:
    """Render (or reuse) the studio take; check a ``data.take`` folder. Returns the folder."""
    folder = take_dir(cfg)
    if getattr(cfg.data, "take", None):
        if not (folder / "rig.json").is_file():
            raise InputError(f"{cfg.name}: data.take: {folder} is not a take folder (no rig.json); "
                             f"render one with fasttrack render or lay out video/, background/, calibration/")
        return folder
    st = take_stamp(cfg)
    inputs = Digests(cfg.output).of(files_in(cfg.data.test, getattr(cfg.data, "join", None)))
    if is_current(folder / "truth.h5", st, inputs, f"take {folder}", progress, unreadable_take):
        progress(f"take {folder}: reusing")
        return folder
    progress(f"take {folder}: rendering")
    render_take(cfg.studio, cfg.data, folder, progress=progress, name=cfg.name)
    write_stamp(folder / "truth.h5", st, inputs)
    return folder


def observations_path(cfg) -> Path:
    """``cfg.output/observations.h5``."""
    return Path(cfg.output) / "observations.h5"


def observations_stamp(cfg) -> str:
    """Stamp of observations.h5: the observe settings and the take (its stamp, or data.take's path)."""
    return stamp(cfg.observe, take_stamp(cfg) if not getattr(cfg.data, "take", None) else str(take_dir(cfg)))


def ensure_observations(cfg, progress=log) -> Path:
    """Compute (or reuse) observations.h5 from the take's video and plates."""
    path = observations_path(cfg)
    st = observations_stamp(cfg)
    inputs = observations_inputs(cfg)
    if is_current(path, st, inputs, f"observations {path.name}", progress, unreadable_observations):
        progress(f"observations {path.name}: reusing")
        return path
    take = load_take(take_dir(cfg))
    write_observations(path, take.cameras, [take.videos[c.name] for c in take.cameras],
                       [take.plates[c.name] for c in take.cameras], cfg.observe, progress)
    write_stamp(path, st, inputs)
    return path


def observations_inputs(cfg) -> dict:
    """Digests of the take files observations.h5 is made from (rig, video, plates, calibration)."""
    return Digests(cfg.output).of(p for p in take_files(take_dir(cfg)) if p.name != "truth.h5")


def check_init(cfg) -> None:
    """Fail early (one-line InputError) when ``tracker.init`` cannot start a track on this take."""
    init = cfg.tracker.init
    if init == "search":
        return
    take = load_take(take_dir(cfg))
    if init == "truth":
        if take.poses is None:
            raise InputError(f"{cfg.name}: tracker.init: truth, but the take {take_dir(cfg)} has no ground-truth "
                             f"poses (no truth.h5); set tracker.init to a file of initial poses or to search")
        return
    initial_poses_from_file(init, take_body(cfg, take))


@dataclass
class Prepared:
    """What :func:`prepare` made: the take folder, observations.h5, and each method's prior files."""
    take: Path
    observations: Path
    models: dict          # method name → (model path | None, lower path | None)


def prepare(cfg, progress=log) -> Prepared:
    """Everything jobs need, written under ``cfg.output``; idempotent (stamps decide reuse)."""
    Path(cfg.output).mkdir(parents=True, exist_ok=True)
    write_text(Path(cfg.output) / "config.yaml", dump_config(cfg))
    if cfg.tracker.init not in ("truth", "search"):          # a missing or malformed file fails before any work
        read_pose_file(cfg.tracker.init)
    from .warmup import start_background
    child = start_background()         # a cold kernel cache: compile the tracking kernels beside the rendering
    if child is not None:
        progress(f"kernel cache empty: compiling the training, prediction and likelihood kernels in the "
                 f"background (pid {child.pid})")
    folder = ensure_take(cfg, progress)
    check_init(cfg)
    obs = ensure_observations(cfg, progress)
    from .body import ensure_body     # cycle: experiment.body imports artefacts
    ensure_body(cfg, progress)        # an estimated body, once before the jobs (sweep workers read it)
    models = {}
    for m in methods_of(cfg):
        path, lower = method_models(cfg, m)
        if m.dynamics == "model" and m.model_file is None:
            ms = model_settings(cfg, m)
            ensure_model(cfg, ms, progress)
            if lower is not None:
                ensure_model(cfg, lower_settings(cfg, m, ms), progress)
        elif lower is not None:
            ensure_model(cfg, lower_settings(cfg, m), progress)
        models[m.name] = (path, lower)
    return Prepared(folder, obs, models)


# ----------------------------------------------------------------------------------------------
# jobs
# ----------------------------------------------------------------------------------------------

def _file_sha1(path: Path) -> str | None:
    try:
        return hashlib.sha1(Path(path).read_bytes()).hexdigest()[:12]
    except OSError:
        return None


def tracker_stamp_part(tracker) -> dict:
    """The ``tracker:`` settings as stamped: ``init``, ``search`` and ``body_height`` are left out at
    their defaults (so jobs made before those keys existed stay current); an init file is stamped
    by its path and content; ``methods`` only selects which jobs run and changes no job's result,
    so it is stamped as empty (restricting a config to some methods must not make the jobs of the
    full config stale)."""
    d = stamped_dict(tracker)            # init "truth" and body_height at its default are left out
    d["methods"] = []
    if tracker.init not in ("truth", "search"):
        d["init"] = {"file": str(tracker.init), "sha1": _file_sha1(Path(tracker.init))}
    if tracker.init != "search":
        d.pop("search")
    return d


def job_stamp(cfg, job: Job) -> str:
    """Stamp of everything a job's result depends on (method, prior, tracker, likelihood, observations, take)."""
    method = method_by_name(cfg, job.method)
    ms = model_settings(cfg, method) if method.dynamics == "model" and method.model_file is None else None
    take = take_stamp(cfg) if not getattr(cfg.data, "take", None) else str(cfg.data.take)
    parts = [method, ms, cfg.data.train if ms is not None else None, tracker_stamp_part(cfg.tracker),
             cfg.likelihood, cfg.observe, take, cfg.seed, job.seed, job.cameras]
    # cycle: experiment.body imports artefacts
    from .body import body_stamp_part
    body = body_stamp_part(cfg)          # an estimated body not spelled out in tracker.body; else None
    if body is not None:
        parts.append(body)
    if method.dynamics == "model" and method.model_file is not None:
        mf = model_settings(cfg, method)      # precision always; the other prediction options when set
        parts.append({k: getattr(mf, k) for k in PREDICTION_ONLY
                      if k == "precision" or getattr(mf, k) != PREDICTION_ONLY[k]})
    if cfg.tracker.lost.reinit:
        parts.append({"lost_rule": LOST_RULE})    # the re-starts change the estimates
    return stamp(*parts)


def job_inputs(cfg, job: Job) -> dict:
    """Digests of the files a job reads: observations.h5, the take's files, the method's model files."""
    models = [p for p in method_models(cfg, method_by_name(cfg, job.method)) if p is not None]
    return Digests(cfg.output).of([observations_path(cfg), *take_files(take_dir(cfg)), *models])


def job_is_current(cfg, job: Job, progress=None) -> bool:
    """True iff the job's file exists, reads, and was made with the settings and inputs of now.

    ``progress`` (if given) gets a line for a job file that is there but unreadable or made from
    other input files. A job file without recorded inputs (made before they were kept) is adopted.
    """
    path = job_path(cfg, job)
    if not path.exists():
        return False
    say = progress or (lambda text: None)
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("stamp") != job_stamp(cfg, job):
                return False
            if not f.attrs.get("has_truth", True) and int(f.attrs.get("lost_rule", 1)) != LOST_RULE:
                # without truth the lost rule is the only word on the track: never report an old one
                say(f"job {job.key}: its lost frames follow an earlier rule; running it again")
                return False
            recorded = f.attrs.get("inputs")
    except (OSError, KeyError, ValueError) as e:
        say(f"job {job.key}: cannot be read ({_reason(e)}); running it again")
        return False
    now = job_inputs(cfg, job)
    if recorded is None:
        try:
            with h5py.File(path, "r+") as f:
                f.attrs["inputs"] = json.dumps(now, sort_keys=True)
        except OSError:
            pass
        return True
    try:
        recorded = json.loads(recorded)
    except ValueError:
        recorded = {}
    if recorded != now:
        say(f"job {job.key}: input {changed_input(recorded, now)} changed since it ran; running it again")
        return False
    return True


def finished_jobs(cfg, jobs) -> list[Path]:
    """Job files made with the current settings (stale ones are left out, and rerun by run/sweep)."""
    return [job_path(cfg, j) for j in jobs if job_is_current(cfg, j)]
