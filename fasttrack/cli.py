"""The ``fasttrack`` command line: one sub-command per module in :mod:`fasttrack.commands`.

Each command module defines ``HELP`` (one line), ``add_arguments(parser)`` and
``main(args) -> int``. Errors a user can fix are :class:`~fasttrack.errors.FasttrackError`
and are printed as one line (``fasttrack: error: ...``) with their exit code, never a traceback.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from . import __version__
from .errors import FasttrackError

#: sub-command name → module under fasttrack.commands
COMMANDS = {
    "run": "run",
    "train": "train",
    "generate": "generate",
    "render": "render",
    "track": "track",
    "evaluate": "evaluate",
    "sweep": "sweep",
    "retarget": "retarget",
    "bench": "bench",
    "config": "config_cmd",
}


def _load(name):
    try:
        return importlib.import_module(f"fasttrack.commands.{COMMANDS[name]}")
    except ModuleNotFoundError as e:
        if e.name == f"fasttrack.commands.{COMMANDS[name]}":
            return None
        raise


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fasttrack",
        description="3D human pose tracking with CRBM / imCRBM motion priors (Taylor et al., CVPR 2010).")
    parser.add_argument("--version", action="version", version=f"fasttrack {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        mod = _load(name)
        if mod is None:
            continue
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_main=mod.main)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_main", None):
        parser.print_help()
        return 2
    try:
        return int(args._main(args) or 0)
    except FasttrackError as e:
        print(f"fasttrack: error: {e}", file=sys.stderr)
        return e.code
    except KeyboardInterrupt:
        print("fasttrack: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
