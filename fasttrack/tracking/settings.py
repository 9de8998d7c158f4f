"""Settings of the ``tracker:`` and ``evaluation:`` sections (owned by fasttrack.tracking)."""
from __future__ import annotations

from dataclasses import dataclass

from ..config import bounded


@dataclass(frozen=True)
class TrackerSettings:
    particles: int = bounded(1000, ge=1)


@dataclass(frozen=True)
class EvaluationSettings:
    runs: int = bounded(5, ge=1)
