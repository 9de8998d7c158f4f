"""Settings of the ``model:`` section (owned by fasttrack.models)."""
from __future__ import annotations

from dataclasses import dataclass

from ..config import bounded


@dataclass(frozen=True)
class ModelSettings:
    components: int = bounded(1, ge=1)
    hidden: int = bounded(100, ge=1)
    order: int = bounded(1, ge=1)
