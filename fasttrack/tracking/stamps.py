"""Content stamps: a short hash of the settings that produced a cached artefact.

A cached model, take or observation file is reused only when the stamp of the
settings that would produce it now equals the stamp stored beside it, so a
changed config never silently reuses stale work.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

from ..config import to_dict


def stamp(*parts) -> str:
    """sha1 (12 hex digits) of the canonical JSON of ``parts`` (settings objects or plain values)."""
    text = json.dumps([to_dict(p) for p in parts], sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def read_stamp(path: Path) -> str | None:
    """The stamp stored in ``<path>.stamp``, or None."""
    p = Path(str(path) + ".stamp")
    return p.read_text().strip() if p.is_file() else None


def write_stamp(path: Path, value: str) -> None:
    from ..io import write_text
    write_text(Path(str(path) + ".stamp"), value + "\n")


def is_fresh(path: Path, value: str) -> bool:
    """True iff ``path`` exists and was made by settings with stamp ``value``."""
    return Path(path).exists() and read_stamp(path) == value
