"""File helpers: atomic output files (write to a temporary name in the same folder, then rename)
and the number test of the text readers."""
from __future__ import annotations

import contextlib
import os
import re
import socket
import tempfile
from pathlib import Path

from .errors import InputError


def host_tag() -> str:
    """This machine's name as it appears in temporary file names (letters, digits and '-')."""
    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname())[:40] or "host"


def temporary_prefix(stem: str) -> str:
    """The name start of an :func:`atomic_path` temporary, ``.<stem>.<host>.<pid>.``: a writer killed
    with SIGKILL leaves it behind, and the next run of the folder can tell that its writer is gone
    (:func:`fasttrack.checks.clean_stale_temporaries`)."""
    return f".{stem}.{host_tag()}.{os.getpid()}."


@contextlib.contextmanager
def atomic_path(path, suffix: str | None = None):
    """Yield a temporary path beside ``path``; on success rename it into place.

    The temporary keeps the target's suffix (so writers that look at the
    extension, e.g. cv2.imwrite / VideoWriter, still work). On an exception
    the temporary is removed and ``path`` is left untouched.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    suffix = path.suffix if suffix is None else suffix
    fd, tmp = tempfile.mkstemp(prefix=temporary_prefix(path.stem), suffix=".tmp" + suffix, dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)   # mkstemp makes 0600; give the file the usual permissions
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_text(path, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text)


def to_float(text: str) -> float:
    """``float(text)`` for a plain ASCII numeral (the text readers' number rule).

    Python's ``float`` also takes ``1_5`` (= 15) and non-ASCII digits; in a mocap or calibration
    file those are damage, not numbers, so they raise ValueError here.
    """
    if "_" in text or not text.isascii():
        raise ValueError(f"not a plain number: {text!r}")
    return float(text)


def is_number(text: str) -> bool:
    """True if :func:`to_float` parses ``text`` (the text readers' test for a numeric token)."""
    try:
        to_float(text)
        return True
    except ValueError:
        return False


def require_line_end(path, text: str) -> None:
    """Refuse text whose last line has no line end: a file cut mid-line (its last number may be cut
    short and still read as a number) cannot be told from a whole one otherwise."""
    tail = text.rstrip(" \t")
    if tail and tail[-1] not in "\r\n":
        raise InputError(f"{path}: line {len(text.splitlines())}: the last line has no line end (file cut "
                         f"mid-line?); if the file is whole, end it with a newline")
