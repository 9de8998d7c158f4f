"""Settings of the ``tracker:`` and ``evaluation:`` sections (owned by fasttrack.tracking).

Units: root positions in mm, angles in radians, per frame of the tracked video.

``tracker:``
    particles, filter ("sir" | "annealed"), resampling scheme, ESS threshold,
    estimate ("mean" | "map"), the Gaussian diffusion of the Baseline
    (``diffusion``) and the small one added after a learned prior's sample
    (``prior_diffusion``, paper footnote 3), the prior's Gibbs steps G and
    test-time temperature τ, the annealing schedule, which methods and
    cameras (together, or each alone: ``monocular``), frames, threads; where a track starts
    (``init``: the ground truth, a file of poses, or an automatic ``search``) and the body
    height of a take without ground truth.
``evaluation:``
    runs R (seeds ``seed_base + r``), and the "lost track" rule.

Defaults and their source:

* ``resampling: systematic`` and ``ess_threshold: 1.0`` (resample every frame) —
  the SIR of the paper (Eq. 13).
* ``gibbs_steps: 100`` (paper §5), ``tau: 1.0`` (Taylor's released code).
* ``annealing``: 5 layers (paper Table 2 / §6.3, after Balan et al. 2005),
  survival rate 0.5 (Deutscher & Reid 2005), diffusion halved per layer.
* ``diffusion``: 15 mm / 0.05 rad per frame for the Baseline (a zero-order
  model must cover the motion between frames, ≈ 10–25 mm of root travel at
  60 Hz walking); ``prior_diffusion``: 2 mm / 0.01 rad (the "small amount of
  Gaussian noise" of footnote 3). Both are per-frame standard deviations and
  should be tuned with the frame rate.
* ``init: truth`` — the paper's start (§6 "Initialization"): the first two ground-truth frames.
  ``init: FILE`` reads initial 40-D poses (rows = frames: HDF5 dataset ``poses``, ``.npy`` or
  ``.csv``; the first two rows are used, or one); ``init: search`` places the rest pose on frame 0
  automatically (fasttrack.tracking.initial).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar, Literal, Optional, Union

import numpy as np

from ..body.model import DOF_AXIS
from ..body.settings import BodySettings
from ..schema import bounded

FILTERS = ("sir", "annealed")
RESAMPLING_SCHEMES = ("systematic", "stratified", "multinomial", "residual")
ESTIMATES = ("mean", "map")
INIT_MODES = ("truth", "search")


@dataclass(frozen=True)
class DiffusionSettings:
    """Per-DoF-group standard deviation of a Gaussian pose diffusion, per frame.

    ``position`` (mm) applies to the root translation DoF (root_x, root_y, root_z);
    ``angle`` (rad) to every rotational DoF (root yaw/pitch/roll and all joints).
    """
    position: float = bounded(15.0, ge=0, doc="mm per frame, root translation")
    angle: float = bounded(0.05, ge=0, doc="rad per frame, every rotation")

    def std(self) -> np.ndarray:
        """σ (40,) in the DOF layout of fasttrack.body.model: position where DOF_AXIS ≥ 3, else angle."""
        return np.where(DOF_AXIS >= 3, float(self.position), float(self.angle)).astype(np.float64)


@dataclass(frozen=True)
class PriorDiffusionSettings(DiffusionSettings):
    """The small diffusion after a learned prior's sample (paper footnote 3); same fields, smaller defaults."""
    position: float = bounded(2.0, ge=0, doc="mm per frame, root translation")
    angle: float = bounded(0.01, ge=0, doc="rad per frame, every rotation")


@dataclass(frozen=True)
class AnnealingSettings:
    """Annealed particle filter (Deutscher & Reid 2005): L layers per frame.

    Layer l weights with p(y|x)^β_l, β_l found by bisection so that ESS/P equals
    ``survival``; the diffusion of layer l > 0 is ``shrink**l`` times the dynamics'.
    ``beta_max`` caps β (None: unbounded, as in Deutscher & Reid).
    """
    layers: int = bounded(5, ge=1)
    survival: float = bounded(0.5, gt=0, lt=1)
    shrink: float = bounded(0.5, gt=0, le=1)
    beta_max: Optional[float] = bounded(None, gt=0)


@dataclass(frozen=True)
class SearchSettings:
    """``tracker.search``: the automatic start of ``init: search`` on frame 0.

    The rest pose stands on the ground-plane point under the foreground centroids triangulated
    from the cameras; ``headings`` equally spaced yaws are scored by the likelihood; the best one
    and its opposite (silhouettes hardly tell front from back) — and the direction of travel of
    the foreground over the first ``frames`` frames and its opposite, when it moved at least
    ``travel`` mm — are each refined by ``rounds`` annealed steps of ``layers`` layers (the
    tracker's particles, survival and shrink) with a Baseline diffusion of ``position`` mm /
    ``angle`` rad (yaw: at least half the heading spacing). The start faces along the travel
    when it is decisive (else the better fit), and its joint angles are refined by an annealed
    Baseline filter forward over the ``frames`` frames and back (fasttrack.tracking.initial);
    ``two_way``: the start's root (x, y) from the mean of both passes (each lags the walker);
    ``polish``: each start row re-fitted on its frame by that many annealed steps;
    ``velocity``: the filter over the frames moves its particles by the travel each frame (when the
    travel is decisive), so it does not lag a walker; ``anchor``: the start's root (x, y) and yaw
    lines pass through the first frame's estimate instead of the window's mean.
    """
    headings: int = bounded(12, ge=1, le=64)
    layers: int = bounded(5, ge=1)
    rounds: int = bounded(3, ge=1)
    position: float = bounded(100.0, ge=0, doc="mm, root translation σ of the refinement")
    angle: float = bounded(0.15, ge=0, doc="rad, σ of every rotation in the refinement")
    frames: int = bounded(20, ge=1, doc="first frames for the travel and the refinement (1: frame 0 alone)")
    travel: float = bounded(100.0, ge=0, doc="mm over the frames that make the travel decide front/back (0: never)")
    joint_prior: float = bounded(0.0, ge=0, doc="rad, σ of the pull of every joint angle toward the rest pose (0: none)")
    two_way: bool = False
    polish: int = bounded(0, ge=0, doc="annealed steps re-fitting each start row on its frame (0: none)")
    velocity: bool = False
    anchor: bool = False

    #: later additions, left out of artefact stamps at their defaults (fasttrack.experiment.artefacts)
    STAMP_OMIT_AT_DEFAULT: ClassVar[tuple[str, ...]] = ("two_way", "polish", "velocity", "anchor")


@dataclass(frozen=True)
class LostSettings:
    """``tracker.lost``: when a track without ground truth is called lost (fasttrack.tracking.lost).

    A frame is off when the estimated body covers less than ``coverage`` of the foreground, or less
    than ``overlap`` of its silhouette lies on it, or every weight was zero; ``frames`` consecutive
    off frames are a lost track; a frame is also off when the estimate faces against the
    foreground's travel, where that travel is decisive and at least ``facing_speed`` m/s (a walking
    person faces where they go; a boxer stepping back at 0.2-0.3 m/s does not); and when the mean
    coverage over the last ``coverage_window`` frames falls below ``coverage_ratio`` times its best
    on the track (a slow drift off the person; 0: never). ``reinit``: re-start there by the
    one-frame search, at most ``max_reinit`` times a job.
    """
    coverage: float = bounded(0.3, ge=0, le=1, doc="least share of the foreground the estimate covers")
    overlap: float = bounded(0.3, ge=0, le=1, doc="least share of the estimate's silhouette on the foreground")
    frames: int = bounded(5, ge=1, doc="consecutive off frames that make a lost track")
    reinit: bool = False
    max_reinit: int = bounded(3, ge=0)
    facing_speed: float = bounded(0.5, ge=0, doc="least foreground speed (m/s) for the facing test")
    coverage_ratio: float = bounded(0.8, ge=0, le=1,
                                    doc="least ratio of the windowed coverage to its best on the track (0: off)")
    coverage_window: int = bounded(10, ge=1, doc="frames of the coverage mean for coverage_ratio")

    #: later additions, left out of artefact stamps at their defaults (fasttrack.experiment.artefacts)
    STAMP_OMIT_AT_DEFAULT: ClassVar[tuple[str, ...]] = ("facing_speed", "coverage_ratio", "coverage_window")


@dataclass(frozen=True)
class TrackerSettings:
    """The ``tracker:`` section. ``particles`` is the count in every layer of an annealed filter
    (for the likelihood cost of SIR with P particles use P / layers)."""
    particles: int = bounded(1000, ge=1)
    filter: Literal["sir", "annealed"] = "sir"
    resampling: Literal["systematic", "stratified", "multinomial", "residual"] = "systematic"
    #: resample when ESS < ess_threshold · P; 1.0 (default) resamples every frame, 0 never
    ess_threshold: float = bounded(1.0, ge=0, le=1)
    estimate: Literal["mean", "map"] = "mean"
    #: Baseline dynamics x_t = x_{t-1} + N(0, diag σ²)
    diffusion: DiffusionSettings = field(default_factory=DiffusionSettings)
    #: diffusion added after a learned prior's sample (paper footnote 3)
    prior_diffusion: PriorDiffusionSettings = field(default_factory=PriorDiffusionSettings)
    gibbs_steps: int = bounded(100, ge=1)
    tau: float = bounded(1.0, gt=0)
    #: share of a learned prior's particles moved by the Baseline diffusion instead (an option beyond
    #: the paper, 0 = off; fasttrack.tracking.prior_dynamics, docs/RESULTS.md)
    prior_fallback: float = bounded(0.0, ge=0, le=1)
    annealing: AnnealingSettings = field(default_factory=AnnealingSettings)
    #: names of the config's methods to run, in order; empty: all of them
    methods: tuple[str, ...] = ()
    #: cameras of the take to track with (empty: all of them)
    cameras: tuple[str, ...] = ()
    #: track with each camera of ``cameras`` alone (paper §6.3) instead of all together
    monocular: bool = False
    #: track at most this many frames of each sequence (None: all)
    frames: Optional[int] = bounded(None, ge=2)
    #: Numba threads for tracking (0: the top-level ``threads``, or Numba's default)
    threads: int = bounded(0, ge=0)
    #: where a track starts: "truth" (first two ground-truth frames), "search" (automatic, on
    #: frame 0), or a file of initial poses (path relative to the config file)
    init: Union[Literal["truth", "search"], Path] = "truth"
    #: the automatic start of ``init: search``
    search: SearchSettings = field(default_factory=SearchSettings)
    #: body height (mm) of a take without ground truth (a studio take carries its own body); not
    #: given (null): estimated from the video (``body.estimate: auto``), else 1750 mm
    body_height: Optional[float] = bounded(None, gt=0)
    #: the body from a height and limb lengths, or estimated from the video (fasttrack.body.settings)
    body: BodySettings = BodySettings()
    #: a learned prior's root height: "absolute" (mm, the paper's) or "relative" to the body's
    #: standing height (fasttrack.tracking.root_height)
    root_height: Literal["absolute", "relative"] = "absolute"
    #: stop a job after this many consecutive frames where every weight was zero (the person is
    #: lost; fasttrack.experiment.runner); 0: never stop
    stop_lost: int = bounded(0, ge=0)
    #: the lost rule without ground truth and re-initialisation by search (fasttrack.tracking.lost)
    lost: LostSettings = field(default_factory=LostSettings)

    #: later additions, left out of artefact stamps at their defaults (fasttrack.experiment.artefacts)
    STAMP_OMIT_AT_DEFAULT: ClassVar[tuple[str, ...]] = ("init", "body_height", "prior_fallback", "stop_lost",
                                                          "lost", "body", "root_height")

    def __post_init__(self):
        for key in ("methods", "cameras"):
            names = getattr(self, key)
            if len(set(names)) != len(names):
                raise ValueError(f"{key} lists a name twice: {list(names)}; list each once")
        if self.body is not None and self.body.height is not None and self.body_height is not None:
            raise ValueError("body_height and body.height are both given; give the height once (body.height)")


@dataclass(frozen=True)
class EvaluationSettings:
    """The ``evaluation:`` section: R runs with seeds ``seed_base + r`` (r = 0..R-1); a run is
    *lost* from the first frame of ``lost_frames`` consecutive frames with error > ``lost_mm``."""
    runs: int = bounded(5, ge=1)
    seed_base: int = bounded(0, ge=0)
    lost_mm: float = bounded(200.0, gt=0)
    lost_frames: int = bounded(10, ge=1)
