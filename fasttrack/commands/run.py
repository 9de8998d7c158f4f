"""``fasttrack run CONFIG``: the main job — model, video, tracking over R runs, report."""
from __future__ import annotations

from .._jit import set_threads
from ..config import load_config
from ..experiment.runner import run_all
from .common import add_override_arguments, overrides_from

HELP = "train or reuse the priors, render or load the video, track every method over R runs, write the report"


def add_arguments(p):
    p.add_argument("config", help="YAML config (e.g. configs/quickstart.yaml)")
    add_override_arguments(p)


def main(args) -> int:
    cfg = load_config(args.config, overrides_from(args))
    set_threads(cfg.threads)
    report = run_all(cfg)
    print(report)
    return 0
