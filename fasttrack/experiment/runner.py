"""One job: a method tracked with one seed on one camera set, written to ``jobs/<key>.h5``.

:func:`track` wires the stages — the method's dynamics (:func:`make_dynamics`), the pose
likelihood bound to each frame's observations, the filter — and times dynamics and likelihood
around the filter's calls (:class:`Stopwatch`); :func:`run_job` adds the marker errors and writes
the job file; :func:`run_all` is ``fasttrack run``: prepare → every job → collect.

A track starts from ``tracker.init`` (:func:`initial_poses`): the first two ground-truth poses
(the paper's start), a file of initial poses, or the automatic ``search`` on frame 0
(fasttrack.tracking.initial). A take without ``truth.h5`` is tracked from a file or ``search``;
its job carries estimates and ESS, and says that the errors were skipped.
"""
from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import h5py
import numpy as np

from .. import __version__
from .._jit import set_threads
from ..body.kinematics import pose_markers
from ..body.model import standing_height as body_rest_height
from ..config import dump_config, tracker_settings
from ..errors import InputError
from ..evaluation.metrics import marker_errors
from ..io import atomic_path
from ..models.io import load_model
from ..tracking.dynamics import BaselineDynamics
from ..tracking.filters import make_filter, run_filter, weighted_counts
from ..tracking.initial import decisive_travel, search_frame, search_start, travel_velocity, with_joint_prior
from ..tracking.lost import (LOST_RULE, LostMonitor, TravelWindow, frame_ranges, monitor_settings, ranges_text, restart_rows,
                             run_with_recovery)
from ..tracking.methods import MethodSpec
from ..tracking.pose_files import INIT_FRAMES, initial_poses_from_file
from ..tracking.prior_dynamics import PriorDynamics
from ..tracking.root_height import RootHeightShift, root_offset, training_standing_height
from ..tracking.scoring import PoseLikelihood, pose_likelihood
from ..vision.observe import StoredObservations
from . import artefacts
from .artefacts import (PREDICTION_ONLY, job_inputs, job_is_current, job_stamp, log, method_models,
                        model_settings, observations_path)
from .collect import JOB_FORMAT, LOW_ESS_FRACTION, collect
from .plan import Job, job_path, method_by_name, plan_jobs
from .body import job_body
from .takes import has_truth, load_take, take_dir

#: the second seed word of the generator of ``init: search`` (independent of every job's stream)
SEARCH_STREAM = 0x5EA4C4


# ----------------------------------------------------------------------------------------------
# dynamics and stopwatch
# ----------------------------------------------------------------------------------------------

def make_dynamics(cfg, method: MethodSpec, models: tuple):
    """The method's dynamics: Baseline diffusion, or the learned prior of ``models`` = (path, lower path)."""
    if method.dynamics == "baseline":
        return BaselineDynamics(cfg.tracker.diffusion.std())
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
    t = tracker_settings(cfg, method)          # tracker: with the method's gibbs_steps, tau, fallback
    G, tau, share = t.gibbs_steps, t.tau, t.prior_fallback
    if method.tau_share is not None:
        tau = training_temperature(cfg, method, model)
    return PriorDynamics(model, cfg.tracker.prior_diffusion.std(), G, tau, low,
                         fallback_share=share, fallback_std=cfg.tracker.diffusion.std(),
                         tempered_share=method.tempered, tempered_tau=method.tempered_tau)


def training_temperature(cfg, method: MethodSpec, model) -> float:
    """The method's τ chosen on the training data (``tau_share``, a departure): the training takes of
    ``data.train`` encoded with the prior's own normaliser, the free-energy gap between the two best
    components at each window's chain start, then :func:`fasttrack.models.energy.share_temperature`."""
    # start-up: the mocap stack loads only here
    from ..models.energy import component_gaps, share_temperature
    from ..motion.datasets import train_sequences
    from ..motion.representation import to_invariant
    from ..motion.windows import windows
    if model.components < 2:
        raise InputError(f"{cfg.name}: method {method.name}: tau_share chooses a mixture's temperature; its prior "
                         f"is a single CRBM (model.components: 1); remove tau_share or give components >= 2")
    if not cfg.data.train:
        raise InputError(f"{cfg.name}: method {method.name}: tau_share reads the training takes from data.train "
                         f"(the method reads a model_file); list them in data.train or give tau instead")
    seqs = [s for s in train_sequences(cfg.data) if len(s.poses) > model.order + 1]
    _, H, _, _ = windows([model.normalizer.encode(to_invariant(s.poses)) for s in seqs], model.order)
    return share_temperature(component_gaps(model.params, H), float(method.tau_share))


def relative_root_dynamics(cfg, method: MethodSpec, dyn, body):
    """``dyn`` with the root height relative to the standing height (``tracker.root_height: relative``:
    fasttrack.tracking.root_height), the training subjects' from ``data.train``."""
    # start-up: the mocap stack loads only here
    from ..motion.datasets import train_sequences
    if not cfg.data.train:
        raise InputError(f"{cfg.name}: tracker.root_height: relative needs the training subjects' height, from "
                         f"data.train (method {method.name} reads a model_file); list its training takes in "
                         f"data.train or set root_height: absolute")
    return RootHeightShift(dyn, root_offset(body, training_standing_height(train_sequences(cfg.data))))


class Stopwatch:
    """Wall seconds per stage, accumulated around the calls a filter makes into what it is given.

    ``dynamics(dyn)`` times ``propagate`` and ``diffuse`` under "predict"; ``likelihood(loglik)``
    times a frame's likelihood under "likelihood". The filter itself holds no clock, so its step
    reads as the algorithm; the rest of a step (β, resampling, estimates) is total − both.
    """

    def __init__(self, clock=time.perf_counter):
        self.clock = clock
        self.seconds: dict[str, float] = {"predict": 0.0, "likelihood": 0.0}

    def wrap(self, name: str, fn):
        """``fn`` with its wall time added to ``seconds[name]``."""
        def timed(*a, **k):
            t0 = self.clock()
            try:
                return fn(*a, **k)
            finally:
                self.seconds[name] = self.seconds.get(name, 0.0) + self.clock() - t0
        return timed

    def dynamics(self, dyn) -> "TimedDynamics":
        return TimedDynamics(dyn, self)

    def likelihood(self, loglik):
        return self.wrap("likelihood", loglik)


class TimedDynamics:
    """A dynamics whose propagate/diffuse time goes to its stopwatch's "predict"."""

    def __init__(self, dyn, watch: Stopwatch):
        self.dyn = dyn
        self.init = dyn.init
        self.propagate = watch.wrap("predict", dyn.propagate)
        self.diffuse = watch.wrap("predict", dyn.diffuse)
        self.components = getattr(dyn, "components", 1)


# ----------------------------------------------------------------------------------------------
# one track
# ----------------------------------------------------------------------------------------------

def initial_poses(cfg, observations, truth_poses, body) -> tuple[np.ndarray, str, dict]:
    """(poses0 (n0, 40), description, start) of ``tracker.init``; frames 0..n0−1 are given, n0.. are tracked.

    ``truth``: the first two ground-truth poses (paper §6); a file: its first two rows (or one);
    ``search``: the automatic start on the first frames (fasttrack.tracking.initial.search_start),
    seeded by ``cfg.seed`` alone, so that every run of a config starts from the same pose. ``start``
    holds what the search chose (heading, height, score, …; :func:`search_record`), else {}.
    """
    init = cfg.tracker.init
    if init == "truth":
        if truth_poses is None:
            raise InputError(f"{cfg.name}: tracker.init: truth, but the take has no ground-truth poses "
                             f"(no truth.h5); set tracker.init to a file of initial poses or to search")
        return np.ascontiguousarray(truth_poses[:INIT_FRAMES], dtype=np.float64), "ground truth, frames 0-1", {}
    if init == "search":
        res = run_search(cfg, observations, body)
        s = cfg.tracker.search
        F = max(1, min(s.frames, observations.n_frames))
        text = (f"automatic search on frame{'s 0-' + str(F - 1) if F > 1 else ' 0'} ({s.headings} headings, "
                f"{s.layers} annealed layers): {res.describe()}, body height {body.height:.0f} mm")
        return res.poses, text, search_record(res, body)
    x = initial_poses_from_file(init, body)
    return x, (f"file {init}, frames 0-{x.shape[0] - 1}" if x.shape[0] > 1 else f"file {init}, frame 0"), {}


def run_search(cfg, observations, body, start: int = 0, frames: int | None = None):
    """``search_start`` with the config's settings on frames start.. (seeded by ``cfg.seed`` and ``start``)."""
    lik = PoseLikelihood(body, cfg.likelihood)
    rng = np.random.default_rng([int(cfg.seed), SEARCH_STREAM] + ([int(start)] if start else []))
    t = cfg.tracker
    return search_start(observations, body, lik.bind, t.search, t.particles, rng, t.diffusion.std(),
                        t.annealing.survival, t.annealing.shrink, start=start, n_frames=frames)


def relocate_poses(cfg, observations, body, t: int, accept=None) -> np.ndarray | None:
    """Re-start poses (2, 40) for frame t (rows t−1, t) from frame t and the ``search.frames`` frames up to
    it (none after it is read): the one-frame search on frame t, its front/back by the travel of the
    foreground over those frames, then their joint angles and root line by
    :func:`fasttrack.tracking.lost.restart_rows` (``accept(row of frame t) -> bool``: else the one-frame
    search's pose twice); None when frame t has no foreground to search."""
    s = cfg.tracker.search
    z = float(body_rest_height(body))
    window = range(max(0, t - s.frames + 1), t + 1)
    v = travel_velocity(observations, window, z)
    lik = PoseLikelihood(body, cfg.likelihood)
    obs = observations[t]
    rng = np.random.default_rng([int(cfg.seed), SEARCH_STREAM, int(t)])
    an = cfg.tracker.annealing
    try:
        res = search_frame(obs, body, lik.bind(obs), s, cfg.tracker.particles, rng, an.survival, an.shrink,
                           travel=v, frames=len(window), where=f"frame {t}")
    except InputError:                           # nothing to find on this frame: keep tracking
        return None
    sigma = s.joint_prior
    return restart_rows(res.poses[-1], observations, lambda o: with_joint_prior(lik.bind(o), sigma), t, s.frames,
                        cfg.tracker.diffusion.std(), s.layers, cfg.tracker.particles, rng, an.survival, an.shrink,
                        velocity=v if decisive_travel(v, len(window), s.travel) else None, accept=accept)


def search_record(res, body) -> dict:
    """The job-file attributes of a search's start (``start_<name>``)."""
    return {"heading": float(res.heading), "height": float(body.height), "score": float(res.score),
            "opposite": float(res.opposite), "decided_by": res.decided_by,
            "travel": float(np.linalg.norm(res.travel)), "frame": int(res.start)}


def track(cfg, method: MethodSpec, models: tuple, observations: StoredObservations, truth_poses: np.ndarray | None,
          body, seed: int, frames: int | None = None, progress=None, init_poses: np.ndarray | None = None,
          fps: float | None = None):
    """Track frames n0 … T−1 from the initial poses of frames 0 … n0−1.

    ``init_poses`` (n0, 40), or those of ``tracker.init`` (:func:`initial_poses`; by default the
    first two true poses, paper §6 "Initialization"). ``truth_poses`` may be None (a take without
    ground truth). Returns a dict of per-frame arrays (estimates (T',40), ess, posterior (T',K),
    frame index, the initial poses) and the stage timings.
    """
    watch = Stopwatch()
    dyn = make_dynamics(cfg, method, models)
    prior_tau = float(getattr(dyn, "tau", float("nan")))          # NaN: the Baseline
    if method.dynamics == "model" and cfg.tracker.root_height == "relative":
        dyn = relative_root_dynamics(cfg, method, dyn, body)
    K = int(getattr(dyn, "components", 1))
    tracker = tracker_settings(cfg, method)    # tracker: with the method's filter
    filt = make_filter(tracker, watch.dynamics(dyn))
    T = observations.n_frames if truth_poses is None else min(observations.n_frames, truth_poses.shape[0])
    if frames is not None:
        T = min(T, int(frames))
    init_text, start = "given", {}
    if init_poses is None:
        init_poses, init_text, start = initial_poses(cfg, observations, truth_poses, body)
    init_poses = np.atleast_2d(np.asarray(init_poses, dtype=np.float64))
    n0 = init_poses.shape[0]
    if T < n0 + 1:
        raise InputError(f"{cfg.name}: the take has {T} frames; tracking from {n0} initial frame(s) needs at "
                         f"least {n0 + 1}")
    lik = PoseLikelihood(body, cfg.likelihood)

    frames_idx = np.arange(n0, T)
    posterior = np.zeros((len(frames_idx), K))
    no_fg = np.zeros(len(frames_idx), dtype=bool)
    lost = [0]                                   # consecutive frames with every weight zero
    stop = int(cfg.tracker.stop_lost)
    rule = cfg.tracker.lost
    lk = cfg.likelihood
    mon_settings = monitor_settings(lk)
    monitor = LostMonitor(len(frames_idx), lambda x, o: pose_likelihood(x, body, o, mon_settings), rule,
                          (lk.silhouette, lk.bidirectional, lk.edge), lk.sigma)
    # the facing test counts from walking speed (lost.facing_speed, m/s) in mm per frame of the take
    min_speed = rule.facing_speed * 1000.0 / fps if fps else 0.0
    travel = TravelWindow(observations, cfg.tracker.search.frames, float(body_rest_height(body)),
                          cfg.tracker.search.travel, min_speed)
    current = [None]
    t_start = time.perf_counter()

    def frames_to_track():
        for i, t in enumerate(frames_idx):
            if stop and lost[0] >= stop:
                return
            obs = observations[t]
            current[0] = obs
            no_fg[i] = not obs.fg.any()
            yield watch.likelihood(lik.bind(obs))

    def on_frame(i, s):
        lost[0] = lost[0] + 1 if s.degenerate else 0
        if "component" in s.weighted.state:
            posterior[i] = weighted_counts(s.weighted.state["component"], s.weighted.weights.W, K)
        else:
            posterior[i, 0] = 1.0
        fired = monitor.update(i, s.estimate, current[0], s.degenerate, travel.velocity(int(frames_idx[i])))
        if progress is not None and (i % 10 == 0 or i == len(frames_idx) - 1):
            el = time.perf_counter() - t_start
            progress(i + 1, len(frames_idx), el)
        return fired

    rng = np.random.default_rng([int(cfg.seed), int(seed)])
    if not rule.reinit:
        res = run_filter(filt, init_poses, cfg.tracker.particles, frames_to_track(), rng, on_frame=on_frame)
        restarted = np.zeros(len(res.ess), dtype=bool)
    else:
        def relocate(i, s):
            if int(restarts[0]) >= rule.max_reinit:
                return None
            restarts[0] += 1
            monitor.reset()
            lost[0] = 0
            obs = current[0]
            return relocate_poses(cfg, observations, body, int(frames_idx[i]),
                                  accept=lambda x: monitor.on_person(x, obs))
        restarts = [0]
        res, restarted = run_with_recovery(filt, init_poses, cfg.tracker.particles, frames_to_track(), rng,
                                           on_frame, relocate)
    n = len(res.ess)                             # fewer than planned when stopped (tracker.stop_lost)
    seconds = dict(watch.seconds, total=time.perf_counter() - t_start)
    seconds["resample_other"] = seconds["total"] - seconds["predict"] - seconds["likelihood"]
    return dict(frames=frames_idx[:n], estimates=res.estimates, ess=res.ess, posterior=posterior[:n],
                degenerate=res.degenerate, no_foreground=no_fg[:n], lost=monitor.lost[:n], reinit=restarted[:n],
                coverage=monitor.coverage[:n], overlap=monitor.overlap[:n], estimate_loglik=monitor.loglik[:n],
                facing=monitor.facing[:n], coverage_mean=monitor.coverage_mean[:n],
                low_ess=res.ess < LOW_ESS_FRACTION * cfg.tracker.particles, init_poses=init_poses,
                init=init_text, start=start, stopped=n < len(frames_idx), prior_tau=prior_tau), seconds


# ----------------------------------------------------------------------------------------------
# one job, all jobs
# ----------------------------------------------------------------------------------------------

def run_job(cfg, job: Job, threads: int = 0, progress=log) -> Path:
    """Track one job and write ``jobs/<key>.h5`` atomically (skipped if it is current)."""
    out = job_path(cfg, job)
    if job_is_current(cfg, job, progress):
        return out
    inputs = job_inputs(cfg, job)
    set_threads(threads or cfg.tracker.threads or cfg.threads)
    method = method_by_name(cfg, job.method)
    take = load_take(take_dir(cfg))
    body, fitted = job_body(cfg, take, progress)
    models = method_models(cfg, method)
    obs = StoredObservations(observations_path(cfg), take.cameras, job.cameras)
    try:
        def prog(done, total, el):
            progress(f"  {job.key}: frame {done}/{total}  {el / done * 1e3:.0f} ms/frame  "
                     f"eta {el / done * (total - done):.0f} s")
        result, seconds = track(cfg, method, models, obs, take.poses, body, job.seed, cfg.tracker.frames, prog,
                                fps=take.fps)
    finally:
        obs.close()
    est_markers = pose_markers(result["estimates"], body)
    merr = None
    if has_truth(take):
        merr = marker_errors(est_markers, take.markers[result["frames"]])
    init_text = result.pop("init")
    start = result.pop("start")
    start.update({f"body_{k}": v for k, v in fitted.items()})
    stopped = bool(result.pop("stopped"))
    prior_tau = result.pop("prior_tau")
    warning = health_warning(result, cfg.tracker.particles, stopped)
    with atomic_path(out) as tmp, h5py.File(tmp, "w") as f:
        for k, v in result.items():
            f[k] = v
        f["markers"] = est_markers
        if merr is not None:
            f["marker_errors"] = merr
            f["errors"] = merr.mean(axis=1)
        for k, v in seconds.items():
            f.attrs[f"seconds_{k}"] = v
        for k, v in start.items():
            f.attrs[f"start_{k}"] = v
        f.attrs.update(method=job.method, seed=job.seed, cameras=list(job.cameras), key=job.key,
                       format=JOB_FORMAT, version=__version__, particles=cfg.tracker.particles,
                       stamp=job_stamp(cfg, job), has_truth=merr is not None, init=init_text,
                       config=dump_config(cfg), inputs=json.dumps(inputs, sort_keys=True), stopped=stopped,
                       prior_tau=prior_tau, lost_rule=LOST_RULE)
    if merr is not None:
        progress(f"  {job.key}: mean error {merr.mean():.1f} mm, {seconds['total']:.1f} s")
    else:
        progress(f"  {job.key}: no ground truth (errors skipped), mean ESS {np.mean(result['ess']):.0f}, "
                 f"{seconds['total']:.1f} s")
    if warning:
        progress(f"  warning: {job.key}: {warning}")
    lost = lost_line(result, cfg.tracker.lost)
    if lost:
        progress(f"  lost: {job.key}: {lost}")
    return out


def lost_line(result: dict, rule) -> str:
    """One line on the frames a track was lost (tracker.lost, no ground truth used) and re-started; "" if none."""
    fr = result["frames"]
    if not len(fr) or not result["lost"].any():
        return ""
    off = int(fr[0])
    text = (f"lost at frames {ranges_text(frame_ranges(result['lost'], off))} (the estimate covered less than "
            f"{rule.coverage:.0%} of the foreground or lay less than {rule.overlap:.0%} on it, or faced against "
            f"the foreground's travel, or its coverage over {rule.coverage_window} frames fell below "
            f"{rule.coverage_ratio:.0%} of its best, for {rule.frames} frames)")
    again = np.flatnonzero(result["reinit"])
    if again.size:
        text += "; re-initialised by search at frame" + ("s " if again.size > 1 else " ") + ", ".join(
            str(off + int(i)) for i in again)
    elif not rule.reinit:
        text += "; tracker.lost.reinit: true re-starts it by search"
    return text


def health_warning(result: dict, particles: int, stopped: bool = False) -> str:
    """One line on a track's unhealthy frames (low ESS, every weight zero, no foreground); "" if none."""
    n = len(result["ess"])
    parts = []
    if result["low_ess"].any():
        parts.append(f"{int(result['low_ess'].sum())} of {n} frames with ESS below "
                     f"{LOW_ESS_FRACTION:.0%} of {particles} particles")
    if result["degenerate"].any():
        parts.append(f"{int(result['degenerate'].sum())} with every weight zero (the predicted particles "
                     f"were kept with uniform weights)")
    if result["no_foreground"].any():
        parts.append(f"{int(result['no_foreground'].sum())} with no foreground in any camera")
    if stopped:
        parts.append(f"stopped after {n} frames (tracker.stop_lost)")
    return "; ".join(parts) + ("; the track is likely lost" if parts else "")


def run_all(cfg, progress=log) -> Path:
    """prepare → every job in turn → collect (the ``fasttrack run`` job). Ctrl-C keeps finished jobs."""
    artefacts.prepare(cfg, progress)
    jobs = plan_jobs(cfg)
    t0 = time.time()
    for i, job in enumerate(jobs):
        progress(f"job {i + 1}/{len(jobs)}: {job.key}")
        run_job(cfg, job, progress=progress)
        el = time.time() - t0
        progress(f"job {i + 1}/{len(jobs)} done; elapsed {el:.0f} s, eta {el / (i + 1) * (len(jobs) - i - 1):.0f} s")
    return collect(cfg, artefacts.finished_jobs(cfg, jobs), progress)
