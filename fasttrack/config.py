"""The root config: :class:`Config`, a statically declared tree of frozen, typed dataclasses.

Each section is a dataclass owned by the stage that uses it (``fasttrack.motion.settings.DataSettings``,
``fasttrack.models.settings.ModelSettings`` and so on); the strict loader that reads them (unknown
keys, types, bounds, finite numbers, duplicate keys, paths relative to the config file) is
:mod:`fasttrack.schema`, which imports no stage, so that the settings modules and this module
import it without a cycle. Every error is a one-line :class:`~fasttrack.errors.InputError`, e.g.
``configs/x.yaml: tracker.particels: unknown key (did you mean 'particles'?)``.

A method's overrides are resolved once, when a Config is made: each method of ``methods`` gets its
``model_settings`` (the ``model:`` section with the method's ``model`` overrides, its recipe
resolved again after the merge) and its ``tracker`` (``tracker:`` with the method's ``filter``,
``tau``, ``gibbs_steps`` and ``fallback``); neither is part of the YAML (:func:`dump_config`).
"""
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import yaml

from .models.settings import ModelSettings
from .motion.settings import DataSettings
# from_dict and to_dict are also read from here by the commands and fasttrack.bench.track
from .schema import bounded, from_dict, merge, read_yaml, to_dict  # noqa: F401
from .studio.settings import StudioSettings
from .tracking.methods import DEFAULT_METHODS, MethodSpec
from .tracking.settings import EvaluationSettings, TrackerSettings
from .vision.settings import LikelihoodSettings, ObserveSettings


@dataclass(frozen=True)
class Config:
    """A config file: its name, output folder, seed and threads, one section per stage, the methods."""
    name: str = "run"
    output: Optional[Path] = None
    seed: int = bounded(0, ge=0)
    threads: int = bounded(0, ge=0)
    data: DataSettings = field(default_factory=DataSettings)
    model: ModelSettings = field(default_factory=ModelSettings)
    studio: StudioSettings = field(default_factory=StudioSettings)
    observe: ObserveSettings = field(default_factory=ObserveSettings)
    likelihood: LikelihoodSettings = field(default_factory=LikelihoodSettings)
    tracker: TrackerSettings = field(default_factory=TrackerSettings)
    evaluation: EvaluationSettings = field(default_factory=EvaluationSettings)
    methods: tuple[MethodSpec, ...] = DEFAULT_METHODS

    def __post_init__(self):
        object.__setattr__(self, "methods", tuple(resolve_method(self, m) for m in self.methods))


def config_class() -> type:
    """:class:`Config` (for callers that build a config from a mapping with ``from_dict``)."""
    return Config


#: the method overrides of the tracker's settings: MethodSpec field → TrackerSettings field
TRACKER_OVERRIDES = (("filter", "filter"), ("tau", "tau"), ("gibbs_steps", "gibbs_steps"),
                     ("fallback", "prior_fallback"))


def resolve_method(cfg, method):
    """A copy of MethodSpec ``method`` with its ``model_settings`` and ``tracker`` resolved against ``cfg``."""
    out = dataclasses.replace(method)
    ms = None
    if method.dynamics == "model":
        data = merge(cfg.model.given(), dict(method.model))        # recipe resolved again after the merge
        ms = from_dict(ModelSettings, data, file=str(cfg.name), keypath=f"methods[{method.name}].model")
    changes = {t: getattr(method, m) for m, t in TRACKER_OVERRIDES if getattr(method, m) is not None}
    object.__setattr__(out, "model_settings", ms)
    object.__setattr__(out, "tracker", dataclasses.replace(cfg.tracker, **changes) if changes else cfg.tracker)
    return out


def model_settings(cfg, method) -> ModelSettings | None:
    """The method's ModelSettings: the config's ``model:`` section with the method's overrides, as
    resolved when the config was loaded (:func:`resolve_method`; None for the baseline)."""
    if method.model_settings is not None and _resolved_for(cfg, method):
        return method.model_settings
    return resolve_method(cfg, method).model_settings        # a method of another config, or made apart


def tracker_settings(cfg, method):
    """The TrackerSettings the method is tracked with: ``tracker:`` with the method's ``filter``, ``tau``,
    ``gibbs_steps`` and ``fallback``, as resolved when the config was loaded."""
    if method.tracker is not None and _resolved_for(cfg, method):
        return method.tracker
    return resolve_method(cfg, method).tracker


def _resolved_for(cfg, method) -> bool:
    """True iff ``method`` is one of ``cfg``'s own methods (so resolved against it when it was loaded)."""
    return any(m is method for m in cfg.methods)


def load_config(path, overrides: dict | None = None):
    """Load and validate a YAML config; ``output`` defaults to ``runs/<name>`` beside the config."""
    path = Path(path)
    data = read_yaml(path)
    if overrides:
        data = merge(data, overrides)
    cfg = from_dict(config_class(), data, str(path), base=path.resolve().parent)
    if cfg.output is None:
        cfg = dataclasses.replace(cfg, output=Path.cwd() / "runs" / cfg.name)
    return cfg


def dump_config(cfg) -> str:
    """The resolved config as YAML text (written beside every result)."""
    return yaml.safe_dump(to_dict(cfg), sort_keys=False)


def model_config_text(cfg, settings) -> str:
    """The config kept in a model trained with ModelSettings ``settings`` for ``cfg``: ``cfg`` with them as its
    ``model:`` section, as YAML text."""
    return dump_config(dataclasses.replace(cfg, model=settings))
