"""Content stamps: a short hash of the settings that produced a cached artefact.

A cached model, take or observation file is reused only when the stamp of the
settings that would produce it now equals the stamp stored beside it, so a
changed config never silently reuses stale work.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

from ..config import to_dict


def stamped_dict(part):
    """The stamped form of a settings object: its plain dict, less the fields its class lists in
    ``STAMP_OMIT_AT_DEFAULT`` while they hold their default (settings added after stamps were
    first written, so that artefacts made before them stay current). Other values pass through."""
    d = to_dict(part)
    if dataclasses.is_dataclass(part) and not isinstance(part, type):
        defaults = {f.name: f.default for f in dataclasses.fields(part)}
        for name in getattr(type(part), "STAMP_OMIT_AT_DEFAULT", ()):
            if getattr(part, name) == defaults[name]:
                d.pop(name)
    return d


def stamp(*parts) -> str:
    """sha1 (12 hex digits) of the canonical JSON of ``parts`` (settings objects or plain values,
    in the form of :func:`stamped_dict`)."""
    text = json.dumps([stamped_dict(p) for p in parts], sort_keys=True, default=str)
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
