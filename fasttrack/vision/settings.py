"""Settings of the ``observe:`` and ``likelihood:`` sections (owned by fasttrack.vision), and the
numeric constants of the vision kernels.

``observe:``
    ``scale`` — the resolution at which observations (foreground, edge distance transform) are
    made and scored, as a fraction of the camera images (0.5 = half, the DESIGN default).
    The rest of the section belongs to the observation-processing code (fasttrack.vision.observe).

``likelihood:`` (paper §5.2, DESIGN §7; Balan et al. 2005 for the terms)
    log p(y|x) = −(1/σ²) Σ_c [ w_sil E_sil + w_bi E_bi + w_edge E_edge ]

    * E_sil  = |S∧¬F| / |S|                                  (silhouette)
    * E_bi   = ½ |S∧¬F| / |S| + ½ |F∧¬S| / |F|                (bidirectional silhouette)
    * E_edge = mean_k min(dt_k, d_max)² / d_max²              (chamfer on the edge distance transform)

    Defaults: bidirectional silhouette + edge, each with weight 1 (the terms of the paper's
    multi-view experiments), σ = 0.2. ``d_max`` is in pixels of the observation images (i.e. at
    ``observe.scale``); the observation's distance transform should be truncated at ≥ d_max.
    ``ellipse_samples`` M is the number of points per end ellipse of a cone (its outline is the
    convex hull of 2M projected points); ``edge_samples`` the number of chamfer points per long
    side of each outline. Size rule (off by default): a cone whose pixel radius ρ = max over its
    ends of f·max(a_e, b_e)/z_e (f = max(f_x, f_y), z_e the depth of the end centre) is below
    ``small_cone_px`` is outlined with ``small_cone_samples`` points per ellipse instead of M
    (the κ area correction follows the count; a 4-gon is within about a quarter of ρ of its ellipse).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

from ..schema import bounded


@dataclass(frozen=True)
class ObserveSettings:
    """The ``observe:`` section: how video frames become :class:`~fasttrack.vision.likelihood.FrameObservation`."""
    scale: float = bounded(0.5, gt=0, le=1, doc="observation resolution as a fraction of the camera image")
    # ------------------------------------------------------------------------------------------
    # observation-processing fields (owned by the observation task, fasttrack/vision/observe*.py):
    # background model, shadow cleanup, connected components, edge detector, dt truncation ...
    # ------------------------------------------------------------------------------------------
    # --- observation processing --- (owner: observation task; fasttrack.vision.background / observe)
    # Foreground lengths are full-resolution pixels; edge-map lengths are pixels at `scale`.
    var_floor: float = bounded(9.0, gt=0, doc="floor of the per-pixel background variance, grey levels²")
    fg_threshold: float = bounded(4.0, gt=0, doc="Mahalanobis distance (σ units) above which a pixel is foreground")
    shadow: bool = True
    shadow_lo: float = bounded(0.55, gt=0, lt=1, doc="shadow brightness ratio I/μ, lower bound (below: dark clothing, not shadow)")
    shadow_hi: float = bounded(0.95, gt=0, le=1, doc="shadow brightness ratio I/μ, upper bound")
    shadow_distortion: float = bounded(3.0, gt=0, doc="largest colour/texture distortion of a shadow, σ units")
    shadow_window_grey: int = bounded(5, ge=3, doc="odd window (pixels) of the grey shadow test")
    shadow_window_colour: int = bounded(1, ge=1, doc="odd window (pixels) of the colour shadow test")
    open_size: int = bounded(3, ge=0, doc="morphological opening, elliptic kernel diameter (0: off)")
    close_size: int = bounded(7, ge=0, doc="morphological closing, elliptic kernel diameter (0: off)")
    min_area: int = bounded(150, ge=0, doc="connected components smaller than this (pixels) are dropped")
    max_components: int = bounded(0, ge=0, doc="keep only the largest N components (0: all)")
    edge_method: Literal["canny", "gradient"] = "canny"
    edge_blur: float = bounded(1.0, ge=0, doc="Gaussian σ before edge detection (0: none)")
    canny_low: float = bounded(30.0, ge=0, doc="Canny hysteresis low threshold (L2 gradient)")
    canny_high: float = bounded(80.0, ge=0, doc="Canny hysteresis high threshold (L2 gradient)")
    gradient_threshold: float = bounded(60.0, ge=0, doc="Sobel gradient magnitude threshold (edge_method gradient)")
    edge_band: float = bounded(12.0, ge=0, doc="keep edges within this distance of the foreground (0: keep all)")
    edge_dmax: float = bounded(10.0, gt=0, doc="truncation of the edge distance transform (>= likelihood.d_max)")
    # --- end observation processing ---


@dataclass(frozen=True)
class LikelihoodSettings:
    """The ``likelihood:`` section (see the module docstring for the equation)."""
    sigma: float = bounded(0.2, gt=0, doc="σ of log p = −(1/σ²) Σ_c Σ_terms w E")
    silhouette: float = bounded(0.0, ge=0, doc="weight of E_sil = |S∧¬F|/|S|")
    bidirectional: float = bounded(1.0, ge=0, doc="weight of E_bi = ½|S∧¬F|/|S| + ½|F∧¬S|/|F|")
    edge: float = bounded(1.0, ge=0, doc="weight of the chamfer edge term")
    d_max: float = bounded(6.0, gt=0, doc="chamfer truncation, pixels at the observation scale")
    ellipse_samples: int = bounded(8, ge=4, le=32, doc="points per end ellipse of a cone (M)")
    edge_samples: int = bounded(5, ge=1, le=64, doc="chamfer points per long side of an outline")
    small_cone_px: float = bounded(0.0, ge=0, doc="a cone whose end ellipses are both smaller than this radius "
                                                   "in pixels uses small_cone_samples points per ellipse (0: off)")
    small_cone_samples: int = bounded(4, ge=3, le=32, doc="points per end ellipse of a small cone (<= ellipse_samples)")

    #: later additions, left out of artefact stamps at their defaults (fasttrack.experiment.artefacts)
    STAMP_OMIT_AT_DEFAULT: ClassVar[tuple[str, ...]] = ("small_cone_px", "small_cone_samples")

    @property
    def weights(self) -> tuple[float, float, float]:
        """(w_sil, w_bi, w_edge)."""
        return (float(self.silhouette), float(self.bidirectional), float(self.edge))


# ----------------------------------------------------------------------------------------------
# numeric constants of the vision kernels (one place)
# ----------------------------------------------------------------------------------------------

#: a cone sample point with camera depth z_c ≤ NEAR_PLANE_MM is "behind the camera"; a particle with
#: such a cone gets the worst energies (E = 1 for every term) in that camera
NEAR_PLANE_MM = 1.0
#: projected coordinates are clamped to ±COORD_LIMIT pixels before integer conversion (far-off or
#: badly distorted points must not overflow the scanline arithmetic)
COORD_LIMIT = 1.0e6
#: a hull bridge must leave every sample point on its left within this distance (pixels)
HULL_TOL = 1.0e-7
#: particles per scratch chunk of the parallel likelihood driver (results do not depend on it)
CHUNK = 8
#: prange iterations (chunks of CHUNK particles) handed to a thread at a time (dynamic scheduling)
SCHEDULE_CHUNKS = 2
