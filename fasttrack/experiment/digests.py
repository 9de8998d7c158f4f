"""Content digests of input files, cached by size and modification time.

A cached artefact is keyed not only on the settings that make it (its stamp) but on the content of
every file it was made from: mocap, skeletons, label files, skeleton maps, video, plates,
calibration, init poses and upstream artefacts (observations.h5, truth.h5, model.h5). The digest
of a file is the sha1 of its bytes (16 hex digits); it is computed again only when the file's size
or modification time differs from the ones cached beside the run (``<output>/.digests.json``), so
a rerun that changes nothing reads no input file twice. Replacing a file in place with other
content (same path, same name) changes its digest, and the artefacts made from it are made again.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

from ..io import write_text

CACHE_FILE = ".digests.json"

#: bytes read at a time while hashing
CHUNK = 1 << 22


def file_sha1(path: Path) -> str:
    """sha1 of the file's bytes, 16 hex digits."""
    h = hashlib.sha1()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(CHUNK), b""):
            h.update(block)
    return h.hexdigest()[:16]


class Digests:
    """Digests of files, cached in ``folder/.digests.json`` by (size, mtime_ns).

    ``of(paths)`` gives ``{str(path): digest}`` ("missing" for a file that is not there).
    """

    def __init__(self, folder):
        self.path = Path(folder) / CACHE_FILE
        try:
            self.cache = json.loads(self.path.read_text())
            if not isinstance(self.cache, dict):
                self.cache = {}
        except (OSError, ValueError):
            self.cache = {}
        self.changed = False

    def digest(self, path) -> str:
        """The file's digest (cached while its size and mtime are those cached)."""
        key = str(Path(path).resolve())
        try:
            st = Path(path).stat()
        except OSError:
            return "missing"
        hit = self.cache.get(key)
        if isinstance(hit, list) and len(hit) == 3 and hit[0] == st.st_size and hit[1] == st.st_mtime_ns:
            return hit[2]
        try:
            d = file_sha1(Path(path))
        except OSError:
            return "missing"
        self.cache[key] = [st.st_size, st.st_mtime_ns, d]
        self.changed = True
        return d

    def of(self, paths) -> dict[str, str]:
        """``{path: digest}`` of ``paths`` (sorted by path), saving the cache if it grew."""
        out = {str(Path(p)): self.digest(p) for p in sorted({str(Path(p)) for p in paths})}
        self.save()
        return out

    def save(self) -> None:
        if self.changed and self.path.parent.is_dir():
            try:
                write_text(self.path, json.dumps(self.cache, sort_keys=True))
            except OSError:
                pass                      # a cache only: the next run hashes again
            self.changed = False


def files_in(*parts) -> list[Path]:
    """Every ``Path`` value held, at any depth, by settings objects, lists and dicts ``parts``.

    E.g. ``files_in(cfg.data.train)``: each entry's mocap file, skeleton, labels and skeleton map.
    Names that are no file (a shipped map's name) are left out.
    """
    out: list[Path] = []

    def walk(v):
        if isinstance(v, Path):
            if v.is_file():
                out.append(v)
        elif dataclasses.is_dataclass(v) and not isinstance(v, type):
            for f in dataclasses.fields(v):
                walk(getattr(v, f.name))
        elif isinstance(v, (list, tuple)):
            for x in v:
                walk(x)
        elif isinstance(v, dict):
            for x in v.values():
                walk(x)

    for p in parts:
        walk(p)
    return out


def take_files(folder) -> list[Path]:
    """The files a take folder gives a tracker: rig.json, video/, background/, calibration/ (and truth.h5)."""
    folder = Path(folder)
    files = [folder / "rig.json", folder / "truth.h5"]
    for sub in ("video", "background", "calibration"):
        d = folder / sub
        if d.is_dir():
            files += sorted(p for p in d.iterdir() if p.is_file() and not p.name.startswith("."))
    return [p for p in files if p.is_file()]
