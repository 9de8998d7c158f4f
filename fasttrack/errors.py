"""User-facing errors.

Every error a user can cause (bad config, missing file, malformed mocap, NaN
in data, a camera that sees nothing) is raised as :class:`FasttrackError`
with a one-line message naming the file, the place and the fix. The command
line prints it as ``fasttrack: error: <message>`` and exits with ``code``
(2 for bad input, 1 for a run that failed, e.g. a diverged training).
"""
from __future__ import annotations


class FasttrackError(Exception):
    """An error with a one-line, user-facing message and an exit code."""

    def __init__(self, message: str, code: int = 2):
        super().__init__(" ".join(str(message).split("\n")))
        self.code = code


class InputError(FasttrackError):
    """Bad input: a file, a value or a key the user can fix (exit code 2)."""

    def __init__(self, message: str):
        super().__init__(message, code=2)


class RunError(FasttrackError):
    """A run that could not complete (exit code 1), e.g. diverged training."""

    def __init__(self, message: str):
        super().__init__(message, code=1)
