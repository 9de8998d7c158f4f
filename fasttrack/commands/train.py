"""``fasttrack train CONFIG``: train the config's motion model (CRBM / imCRBM) on ``data.train``.

Writes ``<output>/model.h5`` (atomically) with the parameters, the normaliser, the order, the
component labels, the resolved config and the versions; checkpoints every
``model.checkpoint_every`` epochs to ``<output>/checkpoint.h5``, from which ``--resume``
continues an interrupted run exactly (same random numbers). ``--resume`` refuses a checkpoint of
another training (learning settings, training takes or their content changed since,
:func:`fasttrack.checks.resume_problems`); the checkpoint is kept after the model is written (a
resume from it reproduces the model).
Progress goes to stderr.
"""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from ..errors import InputError
from .common import add_map_argument, overrides_from

HELP = "train the config's CRBM / imCRBM motion model on data.train (writes <output>/model.h5)"


def add_arguments(p):
    p.add_argument("config", help="YAML config")
    p.add_argument("--resume", action="store_true", help="continue from <output>/checkpoint.h5")
    add_map_argument(p)
    p.add_argument("--epochs", type=int, default=None, help="override model.epochs")
    p.add_argument("--out", default=None, help="model file (default <output>/model.h5)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def main(args) -> int:
    # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
    from .._jit import set_threads
    from ..config import load_config, model_config_text
    from ..models.train import train_from_data

    cfg = load_config(args.config, overrides_from(args))
    set_threads(cfg.threads)
    ms = cfg.model
    if args.epochs is not None:
        if args.epochs < 1:
            raise InputError(f"--epochs: must be >= 1, got {args.epochs}")
        ms = dataclasses.replace(ms, epochs=args.epochs)
    if not cfg.data.train:
        raise InputError(f"{args.config}: data.train: no training takes; list at least one under data.train")
    out = Path(args.out) if args.out else Path(cfg.output) / "model.h5"
    if not args.quiet:
        kind = "CRBM" if ms.components == 1 else f"imCRBM-{ms.components}{'L' if ms.labelled else 'U'}"
        _log(f"train: {kind}, H={ms.hidden}, order {ms.order}, CD-{ms.cd_steps}, {ms.epochs} epochs "
             f"-> {out}" + (" (resuming)" if args.resume else ""))
    # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
    from ..models.train import checkpoint_path
    ck = checkpoint_path(out)
    if args.resume and ck.is_file():
        # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
        from ..checks import resume_problems
        changed = resume_problems(cfg, ms, ck)
        if changed:
            raise InputError(f"{ck}: --resume: the checkpoint is of another training ({', '.join(changed)} "
                             f"changed since); restore those settings, or start afresh without --resume")
    model = train_from_data(ms, cfg.data, out, seed=cfg.seed, config_text=model_config_text(cfg, ms),
                            progress=None if args.quiet else _log, resume=args.resume)
    last = f"{model.recon[-1]:.4g}" if model.recon.size else "n/a"
    print(f"{out}: {model!r}, final reconstruction error {last}")
    return 0
