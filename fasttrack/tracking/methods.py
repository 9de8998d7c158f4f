"""Methods of an experiment: a named dynamics (baseline or a learned model) and its model settings.

A config lists the methods to compare under ``methods:``::

    methods:
      - {name: baseline, dynamics: baseline}
      - {name: crbm, dynamics: model, model: {components: 1, order: 1}}
      - {name: imcrbm2l, dynamics: model, model: {components: 2, labelled: true}}

``tau`` and ``gibbs_steps`` override the tracker's test-time temperature and Gibbs steps for
this method's prior (e.g. an imCRBM tracked at its learning temperature); ``tau_share`` chooses τ on
the training data instead (a departure: τ = median free-energy gap between the two best components
/ ln(1 / tau_share), fasttrack.models.energy.share_temperature); ``fallback`` its share of
Baseline moves in the proposal and ``tempered`` its share predicted at ``tempered_tau``
(both departures from the paper, fasttrack.tracking.prior_dynamics). ``model`` holds overrides of the config's ``model:`` section for this method's
prior; ``model_file`` points to an already trained ``model.h5`` instead. Both kinds of override are
resolved once, when the config is loaded, into the method's ``model_settings`` and ``tracker``.
The same observations, particles and likelihood are used for every method.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Literal, Optional

from ..models.settings import ModelSettings
from .settings import TrackerSettings


@dataclass(frozen=True)
class MethodSpec:
    name: str
    dynamics: Literal["baseline", "model"] = "model"
    model: dict[str, Any] = field(default_factory=dict)
    model_file: Optional[Path] = None
    filter: Optional[Literal["sir", "annealed"]] = None   # None: tracker.filter
    tau: Optional[float] = None          # test-time component temperature; None: tracker.tau
    #: τ chosen on the training data instead (mixtures; departure): the temperature at which the
    #: runner-up component is drawn with this probability at the median training history
    #: (fasttrack.models.energy.share_temperature); exclusive with ``tau``
    tau_share: Optional[float] = None
    gibbs_steps: Optional[int] = None    # G; None: tracker.gibbs_steps
    fallback: Optional[float] = None     # Baseline share of the prior's proposal; None: tracker.prior_fallback
    tempered: float = 0.0                # share of particles predicted at tempered_tau (mixtures; departure)
    tempered_tau: float = 100.0          # their temperature (the learning temperature)
    #: resolved when the config is loaded (fasttrack.config.Config), never given in YAML: the prior's
    #: ModelSettings (the config's ``model:`` with this method's ``model`` overrides; None for the
    #: baseline) and the TrackerSettings it is tracked with (``tracker:`` with ``filter``, ``tau``,
    #: ``gibbs_steps`` and ``fallback`` applied)
    model_settings: Optional[ModelSettings] = field(default=None, init=False, compare=False, repr=False,
                                                    metadata={"derived": True})
    tracker: Optional[TrackerSettings] = field(default=None, init=False, compare=False, repr=False,
                                               metadata={"derived": True})

    #: later additions, left out of artefact stamps at their defaults (fasttrack.experiment.artefacts)
    STAMP_OMIT_AT_DEFAULT: ClassVar[tuple[str, ...]] = ("fallback", "tempered", "tempered_tau", "tau_share")

    def __post_init__(self):
        if not self.name.replace("_", "").replace("-", "").isalnum():
            raise ValueError(f"method name {self.name!r} must be letters, digits, '-' or '_'")
        if self.tau is not None and not self.tau > 0:
            raise ValueError(f"method {self.name!r}: tau must be > 0, got {self.tau}")
        if self.tau_share is not None:
            if not 0.0 < self.tau_share < 1.0:
                raise ValueError(f"method {self.name!r}: tau_share must lie in (0, 1), got {self.tau_share}")
            if self.tau is not None:
                raise ValueError(f"method {self.name!r}: give tau or tau_share, not both")
            if self.dynamics != "model":
                raise ValueError(f"method {self.name!r}: tau_share needs a learned prior (dynamics: model)")
        if self.gibbs_steps is not None and self.gibbs_steps < 1:
            raise ValueError(f"method {self.name!r}: gibbs_steps must be >= 1, got {self.gibbs_steps}")
        if self.fallback is not None and not 0.0 <= self.fallback <= 1.0:
            raise ValueError(f"method {self.name!r}: fallback must lie in [0, 1], got {self.fallback}")
        if not 0.0 <= self.tempered <= 1.0:
            raise ValueError(f"method {self.name!r}: tempered must lie in [0, 1], got {self.tempered}")
        if not self.tempered_tau > 0:
            raise ValueError(f"method {self.name!r}: tempered_tau must be > 0, got {self.tempered_tau}")
        if self.dynamics == "baseline" and (self.model or self.model_file):
            raise ValueError(f"method {self.name!r}: a baseline method takes no model or model_file")


DEFAULT_METHODS = (MethodSpec("baseline", "baseline"), MethodSpec("crbm", "model"))
