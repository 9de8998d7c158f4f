"""The body a config's jobs track with: given (``tracker.body``), the take's own, or estimated from the video.

Which one: :func:`fasttrack.body.settings.body_choice`. An estimated body
(fasttrack.tracking.body_fit, on the config's cameras, seeded by ``cfg.seed`` alone so that every
job of a config tracks with the same body) is kept in ``<output>/body/<key>.json`` (its parameters,
the lengths given, its score), where the key is the stamp of what it depends on (the search, the
fit, the particles, the likelihood, the seed, the cameras and the content of observations.h5), and
re-read while it matches: every job, report.md and ``fasttrack export`` use the same body.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..body.model import body_lengths, stature
from ..body.settings import BodySettings, body_choice, body_settings, estimates_body
from ..errors import InputError
from ..io import atomic_path
from ..tracking.body_fit import estimate_body, fit_shape_body, start_body
from ..tracking.scoring import PoseLikelihood
from ..vision.observe import StoredObservations
from .artefacts import log, observations_path, stamp, stamped_dict
from .digests import Digests

#: the second seed word of the body fit's generator (independent of the search's and every job's)
BODY_STREAM = 0xB0D7
#: bumped when the fit's body family (FIT_SHAPE, FIT_START, FIT_BOUNDS) or procedure changes
FIT_VERSION = 1


def _own_body_expected(cfg) -> bool:
    """True when the config's take carries its own body (a studio render, or a folder with truth.h5)."""
    take = getattr(cfg.data, "take", None)
    return not take or (Path(take) / "truth.h5").exists()


def body_stamp_part(cfg):
    """The job-stamp part of an estimated body the config does not spell out (``tracker.body`` at its
    defaults: the tracker part of the stamp leaves it out then),
    else None (then nothing is added and stamps stay as they were)."""
    if cfg.tracker.body != BodySettings() or not estimates_body(cfg.tracker, _own_body_expected(cfg)):
        return None
    return {"body_fit": stamped_dict(body_settings(cfg.tracker).fit), "fit_version": FIT_VERSION}


def _fit_cameras(cfg, take) -> tuple[str, ...]:
    return tuple(cfg.tracker.cameras) or tuple(take.names)


def fit_key(cfg, take) -> str:
    """The stamp an estimated body is kept under (module docstring)."""
    t = cfg.tracker
    obs = Digests(cfg.output).of([observations_path(cfg)])
    return stamp({"search": t.search, "particles": t.particles, "annealing": t.annealing, "diffusion": t.diffusion,
                  "body": body_settings(t), "cameras": list(_fit_cameras(cfg, take)), "fit_version": FIT_VERSION},
                 cfg.likelihood, int(cfg.seed), sorted(obs.values()))


def fit_path(cfg, take) -> Path:
    return Path(cfg.output) / "body" / f"{fit_key(cfg, take)}.json"


def _fixed(cfg) -> tuple[dict, dict]:
    b = body_settings(cfg.tracker)
    return ({"stature": float(b.height)} if b.height is not None else {}), b.lengths()


def _record(fit_theta: dict, body, score: float, first: float, frames) -> dict:
    rec = {"estimated": True, "stature": float(stature(body)), "score": float(score), "first_score": float(first),
           "frames": [int(t) for t in frames]}
    rec.update({f"param_{k}": float(v) for k, v in fit_theta.items()})
    rec.update({f"length_{k}": float(v) for k, v in body_lengths(body).items()})
    return rec


def cached_fit(cfg, take):
    """(body, record) of the kept estimate, or None when there is none for the current key."""
    path = fit_path(cfg, take)
    try:
        data = json.loads(path.read_text())
        theta = {k: float(v) for k, v in data["theta"].items()}
        lengths = {k: float(v) for k, v in data["lengths"].items()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    body = fit_shape_body(theta, lengths)
    return body, _record(theta, body, data.get("score", np.nan), data.get("first_score", np.nan), data.get("frames", []))


def estimated_body(cfg, take, progress=log):
    """(body, record): the kept estimate, else the fit (fasttrack.tracking.body_fit) run now and kept."""
    hit = cached_fit(cfg, take)
    if hit is not None:
        return hit
    from .runner import SEARCH_STREAM  # cycle: the runner imports this module
    fixed, lengths = _fixed(cfg)
    t = cfg.tracker
    fit = body_settings(t).fit
    progress(f"body: estimating the body from the first {t.search.frames} frames "
             f"({', '.join(fit.params)}; tracker.body.estimate: off or a height skips this)")
    obs = StoredObservations(observations_path(cfg), take.cameras, _fit_cameras(cfg, take))
    try:
        try:
            res = estimate_body(obs, start_body(fixed, lengths), lambda b: PoseLikelihood(b, cfg.likelihood).bind,
                                t.search, fit, t.particles, [int(cfg.seed), SEARCH_STREAM, BODY_STREAM],
                                t.diffusion.std(),
                                t.annealing.survival, t.annealing.shrink, fixed=fixed, lengths=lengths,
                                progress=progress)
        except InputError as e:              # nothing to fit on (no foreground): the body as given
            body = body_settings(t).build()
            progress(f"body: not estimated ({e}); tracking with a body of {body.height:.0f} mm "
                     f"(give tracker.body.height)")
            return body, {}
    finally:
        obs.close()
    path = fit_path(cfg, take)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        Path(tmp).write_text(json.dumps({"theta": res.theta, "lengths": lengths, "score": res.score,
                                         "first_score": res.first_score, "frames": list(res.frames),
                                         "evaluations": res.evaluations}, indent=1, sort_keys=True))
    progress(f"body: {res.describe()}")
    return res.body, _record(res.theta, res.body, res.score, res.first_score, res.frames)


def ensure_body(cfg, progress=log) -> None:
    """Fit and keep the estimated body once, before the jobs (fasttrack.experiment.artefacts.prepare), so
    that the workers of a sweep read it instead of each fitting it; nothing where it is not estimated."""
    from .takes import load_take, take_dir  # cycle: takes reads the reported body from here
    take = load_take(take_dir(cfg))
    if body_choice(cfg.tracker, take.body)[1]:
        estimated_body(cfg, take, progress)


def job_body(cfg, take, progress=log):
    """(body, record) a job tracks with (module docstring); record {} unless the body was estimated."""
    body, estimate = body_choice(cfg.tracker, take.body)
    if not estimate:
        return body, {}
    return estimated_body(cfg, take, progress)


def reported_body(cfg, take):
    """The body of the config's jobs without fitting: the kept estimate where the body is estimated
    (else the fit's first body), the chosen body otherwise."""
    body, estimate = body_choice(cfg.tracker, take.body)
    if not estimate:
        return body
    hit = cached_fit(cfg, take)
    if hit is not None:
        return hit[0]
    fixed, lengths = _fixed(cfg)
    return start_body(fixed, lengths)


__all__ = ["body_stamp_part", "cached_fit", "ensure_body", "estimated_body", "fit_key", "job_body", "reported_body"]
