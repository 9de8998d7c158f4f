"""Settings of the ``data:`` section (owned by fasttrack.motion)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from ..config import bounded


@dataclass(frozen=True)
class SequenceSpec:
    """One mocap take: a file, its activity label and an optional frame range (after resampling)."""
    file: Path
    label: str = "walk"
    start: int = bounded(0, ge=0)
    stop: Optional[int] = None
    skeleton: Optional[Path] = None   # ASF for AMC files; BVH carries its own


@dataclass(frozen=True)
class DataSettings:
    fps: float = bounded(60.0, gt=0)
    train: tuple[SequenceSpec, ...] = ()
    test: tuple[SequenceSpec, ...] = ()
