"""The experiment runner: prepare once, run jobs (method × seed × cameras), collect a report.

``fasttrack run CONFIG`` = :func:`prepare` → :func:`run_job` for every job of
:func:`plan_jobs` → :func:`collect`; ``fasttrack sweep`` runs the same jobs in
parallel processes. Every stage writes files under ``cfg.output`` and re-reads
them, so a job needs nothing but the config and its :class:`Job`:

    cfg.output/
      models/<stamp>.h5            trained priors (reused while their settings' stamp matches)
      take/                        the studio take (video, plates, calibration, truth.h5)
      observations.h5              foreground masks and edge distance maps per frame and camera
      jobs/<job.key>.h5            one tracked run: estimates, errors, ESS, component posterior, timings
      results.h5, report.md, *.png, overlay_<method>_<camera>.avi

A track starts from ``tracker.init`` (:func:`initial_poses`): the first two ground-truth poses
(the paper's start), a file of initial poses, or the automatic ``search`` on frame 0
(fasttrack.tracking.initial). A take folder without ``truth.h5`` (``data.take``: a user's own
video) is tracked with a file or ``search`` start and a body of ``tracker.body_height``; its jobs
and report carry estimates and ESS, and say that the errors were skipped.
"""
from __future__ import annotations

import dataclasses
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from .. import __version__
from ..config import dump_config, from_dict, to_dict
from ..errors import InputError
from ..io import atomic_path
from .methods import MethodSpec
from .stamps import is_fresh, stamp, write_stamp

JOB_FORMAT = 1


def log(msg: str) -> None:
    """Progress on stderr (stdout stays for results)."""
    print(msg, file=sys.stderr, flush=True)


# ----------------------------------------------------------------------------------------------
# jobs
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Job:
    """One tracked run: a method of the config, a seed, and the cameras it sees."""
    method: str
    seed: int
    cameras: tuple[str, ...]

    @property
    def key(self) -> str:
        return f"{self.method}__{'-'.join(self.cameras)}__s{self.seed}"


def methods_of(cfg) -> list[MethodSpec]:
    """The config's methods, restricted to ``tracker.methods`` when that lists names."""
    by_name = {m.name: m for m in cfg.methods}
    if len(by_name) != len(cfg.methods):
        raise InputError(f"{cfg.name}: methods: two methods share a name; give each a unique name")
    wanted = cfg.tracker.methods or tuple(by_name)
    for n in wanted:
        if n not in by_name:
            raise InputError(f"{cfg.name}: tracker.methods: {n!r} is not a method of the config "
                             f"(methods: {', '.join(by_name)})")
    return [by_name[n] for n in wanted]


def method_by_name(cfg, name: str) -> MethodSpec:
    for m in cfg.methods:
        if m.name == name:
            return m
    raise InputError(f"{cfg.name}: no method named {name!r} (methods: {', '.join(m.name for m in cfg.methods)})")


def camera_sets(cfg, rig_cameras: tuple[str, ...]) -> list[tuple[str, ...]]:
    """The camera sets to track with: ``tracker.cameras`` (default: all), or each alone if monocular."""
    cams = tuple(cfg.tracker.cameras) or tuple(rig_cameras)
    for c in cams:
        if c not in rig_cameras:
            raise InputError(f"{cfg.name}: tracker.cameras: {c!r} is not a camera of the take "
                             f"({', '.join(rig_cameras)})")
    return [(c,) for c in cams] if cfg.tracker.monocular else [cams]


def plan_jobs(cfg, rig_cameras: tuple[str, ...] | None = None) -> list[Job]:
    """methods × runs (seeds seed_base + r) × camera sets, in a fixed order."""
    if rig_cameras is None:
        rig_cameras = rig_camera_names(cfg)
    seeds = [cfg.evaluation.seed_base + r for r in range(cfg.evaluation.runs)]
    return [Job(m.name, s, cams) for cams in camera_sets(cfg, rig_cameras) for m in methods_of(cfg) for s in seeds]


def job_path(cfg, job: Job) -> Path:
    return Path(cfg.output) / "jobs" / f"{job.key}.h5"


def job_stamp(cfg, job: Job) -> str:
    """Stamp of everything a job's result depends on (method, prior, tracker, likelihood, observations, take)."""
    method = method_by_name(cfg, job.method)
    ms = model_settings(cfg, method) if method.dynamics == "model" and method.model_file is None else None
    take = take_stamp(cfg) if not getattr(cfg.data, "take", None) else str(cfg.data.take)
    parts = [method, ms, cfg.data.train if ms is not None else None, tracker_stamp_part(cfg.tracker),
             cfg.likelihood, cfg.observe, take, cfg.seed, job.seed, job.cameras]
    if method.dynamics == "model" and method.model_file is not None:
        mf = model_settings(cfg, method)
        extra = {k: getattr(mf, k) for k in PREDICTION_ONLY if getattr(mf, k) != PREDICTION_ONLY[k]}
        parts.append({"precision": mf.precision, **{k: v for k, v in extra.items() if k != "precision"}})
    return stamp(*parts)


def _file_sha1(path: Path) -> str | None:
    import hashlib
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
    from .stamps import stamped_dict
    d = stamped_dict(tracker)            # init "truth" and body_height at its default are left out
    d["methods"] = []
    if tracker.init not in ("truth", "search"):
        d["init"] = {"file": str(tracker.init), "sha1": _file_sha1(Path(tracker.init))}
    if tracker.init != "search":
        d.pop("search")
    return d


def job_is_current(cfg, job: Job) -> bool:
    """True iff the job's file exists and was made with the settings the config gives now."""
    path = job_path(cfg, job)
    if not path.exists():
        return False
    try:
        with h5py.File(path, "r") as f:
            return f.attrs.get("stamp") == job_stamp(cfg, job)
    except OSError:
        return False


# ----------------------------------------------------------------------------------------------
# prepare: models, take, observations
# ----------------------------------------------------------------------------------------------

def model_settings(cfg, method: MethodSpec):
    """The method's ModelSettings: the config's ``model:`` section with the method's overrides."""
    from ..config import _merge
    from ..models.settings import ModelSettings
    data = _merge(cfg.model.given(), dict(method.model))        # recipe resolved again after the merge
    return from_dict(ModelSettings, data, file=str(cfg.name), keypath=f"methods[{method.name}].model")


#: model settings that change how a trained prior is used (prediction), not how it is trained: a
#: prior's stamp holds them at these values (their former defaults, so priors trained before stay current)
PREDICTION_ONLY = {"precision": "float64", "start_noise": 0.0, "final_mean_field": False}


def training_stamp(cfg, ms) -> str:
    """Stamp of what a trained prior depends on: ModelSettings ``ms`` less PREDICTION_ONLY, the training data, fps."""
    return stamp(dataclasses.replace(ms, **PREDICTION_ONLY), cfg.data.train, cfg.data.fps)


def model_path(cfg, ms) -> Path:
    return Path(cfg.output) / "models" / f"{training_stamp(cfg, ms)}.h5"


def ensure_model(cfg, ms, progress=log) -> Path:
    """Train (or reuse) the prior for ModelSettings ``ms`` on ``cfg.data.train``; returns model.h5's path."""
    path = model_path(cfg, ms)
    st = training_stamp(cfg, ms)
    if is_fresh(path, st):
        progress(f"model {path.name}: reusing (K={ms.components}, order {ms.order})")
        return path
    from ..models.train import train_from_data
    progress(f"model {path.name}: training K={ms.components}, order {ms.order}, H={ms.hidden}, "
             f"{ms.epochs} epochs")
    train_from_data(cfg, ms, path, progress=progress)
    write_stamp(path, st)
    return path


def method_models(cfg, method: MethodSpec) -> tuple[Path | None, Path | None]:
    """(model path, lower-order model path or None) for a model method; (None, None) for the baseline."""
    if method.dynamics == "baseline":
        return None, None
    if method.model_file is not None:
        if not Path(method.model_file).is_file():
            raise InputError(f"{cfg.name}: methods[{method.name}].model_file: {method.model_file} does not exist")
        from ..models.io import load_model
        order = load_model(method.model_file).order
        lower = None
        if order > 1:
            lower = model_path(cfg, dataclasses.replace(model_settings(cfg, MethodSpec(method.name)), order=1))
        return Path(method.model_file), lower
    ms = model_settings(cfg, method)
    lower = model_path(cfg, dataclasses.replace(ms, order=1)) if ms.order > 1 else None
    return model_path(cfg, ms), lower


def take_dir(cfg) -> Path:
    """The take folder: ``data.take`` (user video) or the studio render under ``cfg.output/take``."""
    if getattr(cfg.data, "take", None):
        return Path(cfg.data.take)
    return Path(cfg.output) / "take"


def take_stamp(cfg) -> str:
    return stamp(cfg.studio, cfg.data.test, getattr(cfg.data, "join", None), cfg.data.blend, cfg.data.fps)


def ensure_take(cfg, progress=log) -> Path:
    folder = take_dir(cfg)
    if getattr(cfg.data, "take", None):
        if not (folder / "rig.json").is_file():
            raise InputError(f"{cfg.name}: data.take: {folder} is not a take folder (no rig.json); "
                             f"render one with fasttrack render or lay out video/, background/, calibration/")
        return folder
    st = take_stamp(cfg)
    if is_fresh(folder / "truth.h5", st):
        progress(f"take {folder}: reusing")
        return folder
    from ..studio.take import render_take
    progress(f"take {folder}: rendering")
    render_take(cfg, folder, progress=progress)
    write_stamp(folder / "truth.h5", st)
    return folder


@dataclass
class TakeWithoutTruth:
    """A take folder with cameras, video and plates but no ``truth.h5`` (a user's own video).

    The fields the runner reads of a StudioTake; ``poses``, ``markers`` and ``body`` are None.
    """
    path: Path
    name: str
    fps: float
    cameras: tuple
    videos: dict
    plates: dict
    poses: None = None
    markers: None = None
    body: None = None
    segments: tuple = ()
    synthetic: bool = False

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.cameras)


def load_take(folder):
    """The take folder: a studio.take.StudioTake when it has ``truth.h5``, else a :class:`TakeWithoutTruth`."""
    from ..studio.take import RIG_FILE, TRUTH_FILE, load_take_folder
    folder = Path(folder)
    if (folder / TRUTH_FILE).is_file() or not (folder / RIG_FILE).is_file():
        return load_take_folder(folder)
    from ..studio.rig import read_rig_file
    rig = read_rig_file(folder / RIG_FILE)
    videos = {c.name: folder / "video" / f"{c.name}.avi" for c in rig.cameras}
    plates = {c.name: folder / "background" / f"{c.name}.avi" for c in rig.cameras}
    for p in list(videos.values()) + list(plates.values()):
        if not p.is_file():
            raise InputError(f"{p}: missing video of the take; every camera of {folder / RIG_FILE} needs "
                             f"video/<camera>.avi and background/<camera>.avi")
    return TakeWithoutTruth(path=folder, name=folder.name, fps=float(rig.fps), cameras=tuple(rig.cameras),
                            videos=videos, plates=plates)


def has_truth(take) -> bool:
    """True iff the take has ground-truth markers (errors can be computed)."""
    return getattr(take, "markers", None) is not None


def take_body(cfg, take):
    """The tracked body: the take's own (studio takes), else one of ``tracker.body_height`` mm."""
    if getattr(take, "body", None) is not None:
        return take.body
    from ..body.model import body_from_lengths
    return body_from_lengths(float(cfg.tracker.body_height))


def rig_camera_names(cfg) -> tuple[str, ...]:
    return tuple(c.name for c in load_take(take_dir(cfg)).cameras)


def observations_path(cfg) -> Path:
    return Path(cfg.output) / "observations.h5"


def ensure_observations(cfg, progress=log) -> Path:
    """Background models from the plates, then per-frame FrameObservation arrays of every camera."""
    from ..vision.observe import ObservationSequence, background_models
    path = observations_path(cfg)
    folder = take_dir(cfg)
    st = stamp(cfg.observe, take_stamp(cfg) if not getattr(cfg.data, "take", None) else str(folder))
    if is_fresh(path, st):
        progress(f"observations {path.name}: reusing")
        return path
    take = load_take(folder)
    cams = list(take.cameras)
    models = background_models([take.plates[c.name] for c in cams], cams, cfg.observe)
    seq = ObservationSequence([take.videos[c.name] for c in cams], models, cams, cfg.observe)
    n = len(seq)
    t0 = time.time()
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        fg = dt = None
        for t, obs in enumerate(seq):
            if fg is None:
                C, Hs, Ws = obs.fg.shape
                kw = dict(chunks=(1, C, Hs, Ws), compression="gzip", compression_opts=1, shuffle=True)
                fg = f.create_dataset("fg", (n, C, Hs, Ws), dtype=np.uint8, **kw)
                dt = f.create_dataset("edge_dt", (n, C, Hs, Ws), dtype=np.float32, **kw)
                f.attrs["cameras"] = [c.name for c in cams]
                f.attrs["scale"] = float(cfg.observe.scale)
            fg[t] = obs.fg
            dt[t] = obs.edge_dt
            if t % 20 == 0 or t == n - 1:
                progress(f"observations: frame {t + 1}/{n} ({(time.time() - t0) / (t + 1) * 1e3:.0f} ms/frame)")
    write_stamp(path, st)
    return path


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
    from .initial import initial_poses_from_file
    initial_poses_from_file(init, take_body(cfg, take))


@dataclass
class Prepared:
    take: Path
    observations: Path
    models: dict          # method name → (model path | None, lower path | None)


def prepare(cfg, progress=log) -> Prepared:
    """Everything jobs need, written under ``cfg.output``; idempotent (stamps decide reuse)."""
    Path(cfg.output).mkdir(parents=True, exist_ok=True)
    from ..io import write_text
    write_text(Path(cfg.output) / "config.yaml", dump_config(cfg))
    if cfg.tracker.init not in ("truth", "search"):          # a missing or malformed file fails before any work
        from .initial import read_pose_file
        read_pose_file(cfg.tracker.init)
    folder = ensure_take(cfg, progress)
    check_init(cfg)
    obs = ensure_observations(cfg, progress)
    models = {}
    for m in methods_of(cfg):
        path, lower = method_models(cfg, m)
        if m.dynamics == "model" and m.model_file is None:
            ms = model_settings(cfg, m)
            ensure_model(cfg, ms, progress)
            if lower is not None:
                ensure_model(cfg, dataclasses.replace(ms, order=1), progress)
        elif lower is not None:
            ensure_model(cfg, dataclasses.replace(model_settings(cfg, MethodSpec(m.name)), order=1), progress)
        models[m.name] = (path, lower)
    return Prepared(folder, obs, models)


# ----------------------------------------------------------------------------------------------
# one job
# ----------------------------------------------------------------------------------------------

class StoredObservations:
    """FrameObservation per frame for a subset of cameras, read from observations.h5."""

    def __init__(self, path: Path, cameras, camera_names: tuple[str, ...]):
        from ..vision.likelihood import FrameObservation
        self._cls = FrameObservation
        self.f = h5py.File(path, "r")
        names = [str(n) for n in self.f.attrs["cameras"]]
        missing = [c for c in camera_names if c not in names]
        if missing:
            raise InputError(f"{path}: no observations for cameras {missing}; delete the file to recompute")
        self.index = [names.index(c) for c in camera_names]
        scale = float(self.f.attrs["scale"])
        by_name = {c.name: c for c in cameras}
        self.cameras = tuple(by_name[c].scaled(scale) if scale != 1.0 else by_name[c] for c in camera_names)
        self.n_frames = self.f["fg"].shape[0]

    def __getitem__(self, t: int):
        idx = self.index
        fg = np.ascontiguousarray(self.f["fg"][t][idx])
        dt = np.ascontiguousarray(self.f["edge_dt"][t][idx])
        return self._cls(fg=fg, edge_dt=dt, cameras=self.cameras)

    def close(self):
        self.f.close()


def make_dynamics(cfg, method: MethodSpec, models: tuple):
    from .dynamics import BaselineDynamics
    if method.dynamics == "baseline":
        return BaselineDynamics(cfg.tracker.diffusion.std())
    from ..models.io import load_model
    from .prior_dynamics import PriorDynamics
    path, lower = models
    # how to predict (PREDICTION_ONLY: precision, start noise, final pass) is the config's, whatever
    # the stored prior was trained with
    ms = model_settings(cfg, method)
    how = {k: getattr(ms, k) for k in PREDICTION_ONLY}
    model = load_model(path)
    model.settings = dataclasses.replace(model.settings, **how)
    low = load_model(lower) if lower is not None else None
    if low is not None:
        low.settings = dataclasses.replace(low.settings, **how)
    G = method.gibbs_steps if method.gibbs_steps is not None else cfg.tracker.gibbs_steps
    tau = method.tau if method.tau is not None else cfg.tracker.tau
    share = method.fallback if method.fallback is not None else cfg.tracker.prior_fallback
    return PriorDynamics(model, cfg.tracker.prior_diffusion.std(), G, tau, low,
                         fallback_share=share, fallback_std=cfg.tracker.diffusion.std())


class Timer:
    """Accumulated seconds per stage name."""

    def __init__(self):
        self.seconds: dict[str, float] = {}

    def wrap(self, name, fn):
        def timed(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t0
        return timed


class TimedDynamics:
    """A dynamics whose propagate/diffuse time is accumulated under 'predict'."""

    def __init__(self, dyn, timer: Timer):
        self.dyn = dyn
        self.init = dyn.init
        self.propagate = timer.wrap("predict", dyn.propagate)
        self.diffuse = timer.wrap("predict", dyn.diffuse)
        self.components = getattr(dyn, "components", 1)


def initial_poses(cfg, observations, truth_poses, body) -> tuple[np.ndarray, str]:
    """(poses0 (n0, 40), description) of ``tracker.init``; frames 0..n0−1 are given, n0.. are tracked.

    ``truth``: the first two ground-truth poses (paper §6); a file: its first two rows (or one);
    ``search``: the automatic start on frame 0 (fasttrack.tracking.initial), seeded by ``cfg.seed``
    alone, so that every run of a config starts from the same pose.
    """
    from .initial import INIT_FRAMES, initial_poses_from_file, search_initial_pose
    init = cfg.tracker.init
    if init == "truth":
        if truth_poses is None:
            raise InputError(f"{cfg.name}: tracker.init: truth, but the take has no ground-truth poses "
                             f"(no truth.h5); set tracker.init to a file of initial poses or to search")
        return np.ascontiguousarray(truth_poses[:INIT_FRAMES], dtype=np.float64), "ground truth, frames 0-1"
    if init == "search":
        from .scoring import PoseLikelihood
        obs0 = observations[0]
        lik = PoseLikelihood(body, cfg.likelihood)
        rng = np.random.default_rng([int(cfg.seed), SEARCH_STREAM])
        s = cfg.tracker.search
        x = search_initial_pose(obs0, body, lik.bind(obs0), s, cfg.tracker.particles, rng,
                                cfg.tracker.annealing.survival, cfg.tracker.annealing.shrink)
        return x[None], f"automatic search on frame 0 ({s.headings} headings, {s.layers} annealed layers)"
    x = initial_poses_from_file(init, body)
    return x, f"file {init}, frames 0-{x.shape[0] - 1}" if x.shape[0] > 1 else f"file {init}, frame 0"


#: the second seed word of the generator of ``init: search`` (independent of every job's stream)
SEARCH_STREAM = 0x5EA4C4


def track(cfg, method: MethodSpec, models: tuple, observations: StoredObservations, truth_poses: np.ndarray | None,
          body, seed: int, frames: int | None = None, progress=None, init_poses: np.ndarray | None = None):
    """Track frames n0 … T−1 from the initial poses of frames 0 … n0−1.

    ``init_poses`` (n0, 40), or those of ``tracker.init`` (:func:`initial_poses`; by default the
    first two true poses, paper §6 "Initialization"). ``truth_poses`` may be None (a take without
    ground truth). Returns a dict of per-frame arrays (estimates (T',40), ess, posterior (T',K),
    frame index, the initial poses) and the stage timings.
    """
    from .filters import make_filter, run_filter, weighted_counts
    from .scoring import PoseLikelihood
    timer = Timer()
    dyn = make_dynamics(cfg, method, models)
    K = int(getattr(dyn, "components", 1))
    tdyn = TimedDynamics(dyn, timer)
    tracker = cfg.tracker if method.filter is None else dataclasses.replace(cfg.tracker, filter=method.filter)
    filt = make_filter(tracker, tdyn)
    T = observations.n_frames if truth_poses is None else min(observations.n_frames, truth_poses.shape[0])
    if frames is not None:
        T = min(T, int(frames))
    init_text = "given"
    if init_poses is None:
        init_poses, init_text = initial_poses(cfg, observations, truth_poses, body)
    init_poses = np.atleast_2d(np.asarray(init_poses, dtype=np.float64))
    n0 = init_poses.shape[0]
    if T < n0 + 1:
        raise InputError(f"{cfg.name}: the take has {T} frames; tracking from {n0} initial frame(s) needs at "
                         f"least {n0 + 1}")
    lik = PoseLikelihood(body, cfg.likelihood)

    def loglik_at(t):
        return lik.bind(observations[t])

    frames_idx = np.arange(n0, T)
    posterior = np.zeros((len(frames_idx), K))
    t_start = time.perf_counter()

    def on_frame(i, s):
        if "component" in s.weighted.state:
            posterior[i] = weighted_counts(s.weighted.state["component"], s.weighted.weights.W, K)
        else:
            posterior[i, 0] = 1.0
        if progress is not None and (i % 10 == 0 or i == len(frames_idx) - 1):
            el = time.perf_counter() - t_start
            progress(i + 1, len(frames_idx), el)

    rng = np.random.default_rng([int(cfg.seed), int(seed)])
    res = run_filter(filt, init_poses, cfg.tracker.particles, (loglik_at(t) for t in frames_idx), rng,
                     on_frame=on_frame)
    total = time.perf_counter() - t_start
    timer.seconds["total"] = total
    timer.seconds["kinematics"] = lik.seconds["kinematics"]
    timer.seconds["likelihood"] = lik.seconds["kinematics"] + lik.seconds["likelihood"]
    timer.seconds["resample_other"] = total - timer.seconds.get("predict", 0) - timer.seconds["likelihood"]
    return dict(frames=frames_idx, estimates=res.estimates, ess=res.ess, posterior=posterior,
                degenerate=res.degenerate, init_poses=init_poses, init=init_text), timer.seconds


def load_truth(folder: Path):
    """The take folder (:func:`load_take`; kept under this name for callers)."""
    return load_take(folder)


def run_job(cfg, job: Job, threads: int = 0, progress=log) -> Path:
    """Track one job and write ``jobs/<key>.h5`` atomically (skipped if it exists)."""
    from .._jit import set_threads
    from ..body.kinematics import pose_markers
    from ..evaluation.metrics import marker_errors
    out = job_path(cfg, job)
    if job_is_current(cfg, job):
        return out
    set_threads(threads or cfg.tracker.threads or cfg.threads)
    method = method_by_name(cfg, job.method)
    take = load_take(take_dir(cfg))
    body = take_body(cfg, take)
    models = method_models(cfg, method)
    obs = StoredObservations(observations_path(cfg), take.cameras, job.cameras)
    try:
        def prog(done, total, el):
            progress(f"  {job.key}: frame {done}/{total}  {el / done * 1e3:.0f} ms/frame  "
                     f"eta {el / done * (total - done):.0f} s")
        result, seconds = track(cfg, method, models, obs, take.poses, body, job.seed, cfg.tracker.frames, prog)
    finally:
        obs.close()
    est_markers = pose_markers(result["estimates"], body)
    merr = None
    if has_truth(take):
        merr = marker_errors(est_markers, take.markers[result["frames"]])
    init_text = result.pop("init")
    with atomic_path(out) as tmp, h5py.File(tmp, "w") as f:
        for k, v in result.items():
            f[k] = v
        f["markers"] = est_markers
        if merr is not None:
            f["marker_errors"] = merr
            f["errors"] = merr.mean(axis=1)
        for k, v in seconds.items():
            f.attrs[f"seconds_{k}"] = v
        f.attrs.update(method=job.method, seed=job.seed, cameras=list(job.cameras), key=job.key,
                       format=JOB_FORMAT, version=__version__, particles=cfg.tracker.particles,
                       stamp=job_stamp(cfg, job), has_truth=merr is not None, init=init_text,
                       config=dump_config(cfg))
    if merr is not None:
        progress(f"  {job.key}: mean error {merr.mean():.1f} mm, {seconds['total']:.1f} s")
    else:
        progress(f"  {job.key}: no ground truth (errors skipped), mean ESS {np.mean(result['ess']):.0f}, "
                 f"{seconds['total']:.1f} s")
    return out


# ----------------------------------------------------------------------------------------------
# collect
# ----------------------------------------------------------------------------------------------

def read_job(path: Path) -> dict:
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


def collect(cfg, paths, progress=log, overlay: bool = True) -> Path:
    """Gather job files into results.h5, report.md, PNG plots and overlay videos; returns report.md."""
    from ..evaluation.metrics import MethodErrors
    from ..evaluation.plots import plot_component_posterior, plot_frame_errors, plot_per_camera
    from ..evaluation.report import TrackSummary, write_report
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
            labels = None
            mp = method_models(cfg, method_by_name(cfg, meth))[0]
            if mp is not None:
                from ..models.io import load_model
                lab = tuple(load_model(mp).labels or ())
                labels = list(lab) if len(lab) == post.shape[1] else None
            fig = plot_component_posterior(out / f"posterior_{meth}_{'-'.join(cams)}.png", post, labels,
                                           title=f"{meth}: component posterior ({len(runs)} runs)",
                                           frame_offset=int(frames[0]), kind="area" if post.shape[1] <= 3 else "heat")
            figures.append((f"{meth}: component posterior over frames", fig.name))
    timing = []
    for cams, meth in keys:
        runs = groups[(cams, meth)]
        n = np.mean([len(j["frames"]) for j in runs])
        s = {k: np.median([j.get(f"seconds_{k}", np.nan) for j in runs]) for k in ("predict", "likelihood",
                                                                                   "resample_other", "total")}
        timing.append(f"- {meth} @ {'+'.join(cams)}: {n / s['total']:.2f} frames/s "
                      f"(per frame: predict {s['predict'] / n * 1e3:.0f} ms, likelihood "
                      f"{s['likelihood'] / n * 1e3:.0f} ms, resampling+rest {s['resample_other'] / n * 1e3:.0f} ms)")
    n_take = len(take.poses) if truth and take.poses is not None else _observed_frames(cfg, take)
    notes = [f"Take: {take_dir(cfg)} ({n_take} frames at {take.fps:g} fps; tracked frames "
             f"{int(frames[0])}..{int(frames[T - 1])}); {cfg.tracker.particles} particles; "
             f"filter {cfg.tracker.filter}.", "Speed (median over runs): " + "; ".join(t[2:] for t in timing)]
    inits = sorted({str(j["init"]) for j in jobs if "init" in j})
    if cfg.tracker.init != "truth" and inits:
        notes.insert(1, "Initial poses: " + "; ".join(inits) + ".")
    if getattr(take, "synthetic", False):
        notes.insert(0, "The test sequence is a synthetic join of two takes with a short blend (flagged as joined).")
    report = write_report(out / "report.md", errors, title=f"{cfg.name}", segments=segments,
                          lost_mm=cfg.evaluation.lost_mm, lost_frames=cfg.evaluation.lost_frames,
                          notes=notes, figures=figures, config_text=dump_config(cfg),
                          frame_offset=int(frames[0]), tracks=() if truth else tracks)
    with atomic_path(out / "results.h5") as tmp, h5py.File(tmp, "w") as f:
        f.attrs["config"] = dump_config(cfg)
        f.attrs["version"] = __version__
        f.attrs["has_truth"] = truth
        if truth:
            f["truth_markers"] = take.markers[frames[:T]]
        f["frames"] = frames[:T]
        for j in jobs:
            g = f.create_group(j["key"])
            for k in ("estimates", "markers", "errors", "marker_errors", "ess", "posterior"):
                if k in j:
                    g[k] = j[k][:T]
            for k in ("method", "seed", "cameras"):
                g.attrs[k] = j[k]
            g.attrs["seconds_total"] = j.get("seconds_total", np.nan)
    if overlay:
        write_overlays(cfg, take, groups, keys, frames[:T], progress)
    progress(f"report: {report}")
    return report


def _observed_frames(cfg, take) -> int:
    """Frames of the take, from observations.h5 (a take without ground truth); 0 if unknown."""
    try:
        with h5py.File(observations_path(cfg), "r") as f:
            return int(f["fg"].shape[0])
    except (OSError, KeyError):
        return 0


def write_overlays(cfg, take, groups, keys, frames, progress=log):
    """Overlay video of the first run of each method on the first camera of its set (true markers as dots)."""
    from ..vision.overlay import write_overlay_video
    by_name = {c.name: c for c in take.cameras}
    body = take_body(cfg, take)
    for cams, meth in keys:
        j = sorted(groups[(cams, meth)], key=lambda j: j["seed"])[0]
        cam = by_name[cams[0]]
        path = Path(cfg.output) / f"overlay_{meth}_{cam.name}.avi"
        write_overlay_video(path, take.videos[cam.name], j["estimates"][:len(frames)], body, cam, take.fps,
                            truth=take.markers[frames] if has_truth(take) else None, start=int(frames[0]))
        progress(f"overlay: {path}")


def finished_jobs(cfg, jobs) -> list[Path]:
    """Job files made with the current settings (stale ones are left out, and rerun by run/sweep)."""
    return [job_path(cfg, j) for j in jobs if job_is_current(cfg, j)]


def run_all(cfg, progress=log) -> Path:
    """prepare → every job in turn → collect (the ``fasttrack run`` job). Ctrl-C keeps finished jobs."""
    prepare(cfg, progress)
    jobs = plan_jobs(cfg)
    t0 = time.time()
    for i, job in enumerate(jobs):
        progress(f"job {i + 1}/{len(jobs)}: {job.key}")
        run_job(cfg, job, progress=progress)
        el = time.time() - t0
        progress(f"job {i + 1}/{len(jobs)} done; elapsed {el:.0f} s, eta {el / (i + 1) * (len(jobs) - i - 1):.0f} s")
    return collect(cfg, finished_jobs(cfg, jobs), progress)
