"""The ``fasttrack`` command line: one sub-command per module in :mod:`fasttrack.commands`.

Each command module defines ``HELP`` (one line), ``add_arguments(parser)`` and
``main(args) -> int``. Errors a user can fix are :class:`~fasttrack.errors.FasttrackError`
and are printed as one line (``fasttrack: error: ...``) with their exit code, never a traceback;
Ctrl-C at any point (the imports included) prints ``fasttrack: interrupted`` and exits 130.

Before a command that writes into a config's output folder runs (:data:`PREFLIGHT`), the config
is checked (:func:`preflight`): ``output`` and ``data.cache`` are folders, the output folder holds
no user file the run would overwrite, the tracker fits in memory, a ``data.take`` folder's videos
have their frames, and the temporaries a killed run left there are removed. ``evaluate`` also
refuses damaged job files and short videos before it writes anything.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from pathlib import Path

from . import __version__
from .errors import FasttrackError, InputError

#: commands checked by :func:`preflight` before they run
PREFLIGHT = ("run", "sweep", "track", "evaluate", "train", "render")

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
    "export": "export",
    "calibrate": "calibrate",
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


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or of ``only`` that one (its module alone is imported: the
    others' imports would delay the command's start)."""
    parser = argparse.ArgumentParser(
        prog="fasttrack",
        description="3D human pose tracking with CRBM / imCRBM motion priors (Taylor et al., CVPR 2010).")
    parser.add_argument("--version", action="version", version=f"fasttrack {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        if only is not None and name != only:
            continue
        mod = _load(name)
        if mod is None:
            continue
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_main=mod.main)
    return parser


def preflight(args) -> None:
    """Checks of a writing command's config before any work (see the module docstring)."""
    # start-up: `import fasttrack.cli` loads no stage; a command loads what it runs (fasttrack.commands)
    from .checks import (check_job_files, check_output, check_resources, check_take_videos,
                         clean_stale_temporaries)
    from .commands.common import overrides_from
    from .config import load_config
    if getattr(args, "seed", None) is not None and args.seed < 0:
        raise InputError(f"--seed: must be >= 0, got {args.seed}")
    cfg = load_config(args.config, overrides_from(args))
    if args.command in ("train", "render") and getattr(args, "out", None):
        out = Path(args.out)
        if args.command == "train" and out.is_dir():
            raise InputError(f"--out {out}: is a folder; give the model file's name, e.g. {out / 'model.h5'}")
        if args.command == "render" and out.exists() and not out.is_dir():
            raise InputError(f"--out {out}: is a file; give a folder for the take")
        return
    check_output(cfg, args.config)
    clean_stale_temporaries(cfg.output)
    take = getattr(cfg.data, "take", None)
    if args.command in ("run", "sweep", "track"):
        check_resources(cfg, args.config)
        if take:
            check_take_videos(take)
    if args.command == "evaluate":
        # start-up: as above
        from .experiment.plan import job_path, plan_jobs
        from .experiment.takes import take_dir
        check_job_files([job_path(cfg, j) for j in plan_jobs(cfg)])
        if not getattr(args, "no_overlay", False):
            check_take_videos(take_dir(cfg))


def main(argv=None) -> int:
    try:
        words = sys.argv[1:] if argv is None else list(argv)
        parser = build_parser(words[0] if words and words[0] in COMMANDS else None)
        args = parser.parse_args(argv)
        if not getattr(args, "_main", None):
            parser.print_help()
            return 2
        if args.command in PREFLIGHT and getattr(args, "config", None):
            preflight(args)
        return int(args._main(args) or 0)
    except FasttrackError as e:
        print(f"fasttrack: error: {e}", file=sys.stderr)
        return e.code
    except KeyboardInterrupt:
        print("fasttrack: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
