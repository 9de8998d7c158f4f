"""Settings of the ``studio:`` section (owned by fasttrack.studio)."""
from __future__ import annotations

from dataclasses import dataclass

from ..config import bounded


@dataclass(frozen=True)
class StudioSettings:
    rig: str = "humaneva"
    seed: int = 0
