"""Settings of the ``observe:`` and ``likelihood:`` sections (owned by fasttrack.vision)."""
from __future__ import annotations

from dataclasses import dataclass

from ..config import bounded


@dataclass(frozen=True)
class ObserveSettings:
    scale: float = bounded(0.5, gt=0, le=1)


@dataclass(frozen=True)
class LikelihoodSettings:
    sigma: float = bounded(0.2, gt=0)
