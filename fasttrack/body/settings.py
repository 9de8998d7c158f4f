"""Settings of ``tracker.body``: the tracked subject's body from a height and optional limb lengths,
or estimated from the first frames of the video (fasttrack.tracking.body_fit).

``tracker.body`` (a mapping; absent: the take's own body, else estimated, or ``tracker.body_height``)::

    tracker:
      body: {height: 1720, thigh: 430, shin: 420}   # mm; any key of LENGTH_TABLE
      body: {estimate: on, fit: {iterations: 8}}      # estimate even where the take has a body

``height`` is the stature the table of fasttrack.body.model scales (widths, every length not
given); the lengths given are kept as given. ``estimate``:

* ``auto`` (default): estimate the body where the take has none (no ``truth.h5``) and no height
  is given (neither ``tracker.body.height`` nor ``tracker.body_height``); lengths given stay fixed;
* ``on``: estimate wherever the track runs (a studio take's own body is replaced: for measuring
  the estimate against it); a given height or length stays fixed;
* ``off``: never; the body is the one given, else the take's own, else 1750 mm.

Which body a job tracks with: :func:`body_choice`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar, Literal, Optional, Union

from ..schema import bounded
from .model import LENGTH_TABLE, BodyShape, body_from_lengths

#: the body-size parameters the fit can estimate (fasttrack.tracking.body_fit)
FIT_PARAMETERS = ("stature", "leg", "trunk", "arm")
#: default body height (mm) where none is given and none is estimated
DEFAULT_HEIGHT = 1750.0
#: plausible stature (mm) of a given height
HEIGHT_RANGE = (500.0, 2600.0)


@dataclass(frozen=True)
class BodyFitSettings:
    """``tracker.body.fit``: the body-size estimate by the likelihood, jointly with the pose.

    After the search's start with the fit's first body, the estimates of ``frames`` frames spread
    over the search window are re-fitted (``rounds`` annealed steps of ``layers`` layers,
    ``particles`` particles) for each candidate body; a pattern search over ``params`` (relative
    steps starting at ``step``, halved when no move improves, ``iterations`` sweeps) keeps the body
    with the best summed log-likelihood (fasttrack.tracking.body_fit). The arm proportion is left
    out by default: thin limbs near the body hardly change the silhouettes, and on the take of
    docs/RESULTS.md §6 fitting it left the true poses 38-58 mm from the markers on the estimated
    body (5 fits), against 32-37 mm without it (2 fits).
    """
    params: tuple[str, ...] = ("stature", "leg", "trunk")
    frames: int = bounded(4, ge=1, doc="frames of the search window the body is scored on")
    iterations: int = bounded(8, ge=1, doc="sweeps of the pattern search over the parameters")
    particles: int = bounded(200, ge=1, doc="particles of each candidate's pose re-fit")
    layers: int = bounded(3, ge=1)
    rounds: int = bounded(2, ge=1)
    step: float = bounded(0.1, gt=0, lt=1, doc="first relative step of every parameter")

    def __post_init__(self):
        bad = [p for p in self.params if p not in FIT_PARAMETERS]
        if bad:
            raise ValueError(f"fit.params: unknown parameter {bad[0]!r}; allowed: {', '.join(FIT_PARAMETERS)}")
        if len(set(self.params)) != len(self.params):
            raise ValueError(f"fit.params lists a parameter twice: {list(self.params)}; list each once")


def _length_field():
    return bounded(None, gt=0, doc="mm")


@dataclass(frozen=True)
class BodySettings:
    """``tracker.body``: height (mm), optional lengths (mm, keys of LENGTH_TABLE), estimate, fit."""
    height: Optional[float] = bounded(None, gt=0, doc="stature, mm")
    pelvis: Optional[float] = _length_field()
    torso: Optional[float] = _length_field()
    head: Optional[float] = _length_field()
    clavicle: Optional[float] = _length_field()
    clavicle_drop: Optional[float] = bounded(None, doc="mm (negative: shoulders above the neck base)")
    upper_arm: Optional[float] = _length_field()
    lower_arm: Optional[float] = _length_field()
    hand: Optional[float] = _length_field()
    hip_width: Optional[float] = _length_field()
    hip_drop: Optional[float] = bounded(None, doc="mm")
    thigh: Optional[float] = _length_field()
    shin: Optional[float] = _length_field()
    foot: Optional[float] = _length_field()
    ankle_height: Optional[float] = _length_field()
    #: YAML reads a bare on / off as true / false: those mean "on" / "off"
    estimate: Union[Literal["auto", "on", "off"], bool] = "auto"
    fit: BodyFitSettings = field(default_factory=BodyFitSettings)

    LENGTH_KEYS: ClassVar[tuple[str, ...]] = tuple(LENGTH_TABLE)

    def __post_init__(self):
        if isinstance(self.estimate, bool):
            object.__setattr__(self, "estimate", "on" if self.estimate else "off")
        h = self.height
        if h is not None and not HEIGHT_RANGE[0] <= h <= HEIGHT_RANGE[1]:
            raise ValueError(f"height {h:g} mm is not a person's stature; give it in mm, "
                             f"between {HEIGHT_RANGE[0]:g} and {HEIGHT_RANGE[1]:g}")
        top = h if h is not None else HEIGHT_RANGE[1]
        for k, v in self.lengths().items():
            if abs(v) >= 0.8 * top:
                raise ValueError(f"{k} {v:g} mm is longer than a segment of a "
                                 f"{'person of ' + format(h, 'g') + ' mm' if h is not None else 'person'} can be; "
                                 f"give lengths in mm (joint to joint)")

    def lengths(self) -> dict:
        """The lengths given (mm), by LENGTH_TABLE key."""
        return {k: float(getattr(self, k)) for k in self.LENGTH_KEYS if getattr(self, k) is not None}

    def given(self) -> bool:
        """True when a height or any length is given."""
        return self.height is not None or bool(self.lengths())

    def build(self, default_height: float = DEFAULT_HEIGHT) -> BodyShape:
        """The body of the height (or ``default_height``) and the lengths given."""
        return body_from_lengths(self.height if self.height is not None else default_height, **self.lengths())


def body_settings(tracker) -> BodySettings:
    """``tracker.body``, or its defaults when absent; ``tracker.body_height`` fills a height not given."""
    b = getattr(tracker, "body", None) or BodySettings()
    h = getattr(tracker, "body_height", None)
    if b.height is None and h is not None:
        import dataclasses
        b = dataclasses.replace(b, height=float(h))
    return b


def estimates_body(tracker, has_own_body: bool) -> bool:
    """True when the job's body is estimated from the video (module docstring: ``estimate``)."""
    b = body_settings(tracker)
    if b.estimate == "off":
        return False
    if b.estimate == "on":
        return True
    return not has_own_body and b.height is None


def body_choice(tracker, own_body: BodyShape | None) -> tuple[BodyShape, bool]:
    """(body, estimate): the body a job tracks with, or the fit's fixed part when ``estimate`` is True.

    Not estimated: the body given in ``tracker.body`` (height and lengths), else the take's own,
    else one of ``tracker.body_height`` (default 1750 mm).
    """
    explicit = getattr(tracker, "body", None) or BodySettings()
    b = body_settings(tracker)
    est = estimates_body(tracker, own_body is not None)
    if est:
        return b.build(), True
    if explicit.given():
        return b.build(), False
    if own_body is not None:
        return own_body, False
    return b.build(), False
