"""``fasttrack evaluate CONFIG``: collect the finished runs of a config into results.h5, report.md and plots."""
from __future__ import annotations

from ..config import load_config
from ..experiment.artefacts import finished_jobs
from ..experiment.collect import collect
from ..experiment.plan import plan_jobs
from .common import add_override_arguments, overrides_from

HELP = "collect finished tracking runs into results.h5, report.md, plots and overlay videos"


def add_arguments(p):
    p.add_argument("config")
    p.add_argument("--no-overlay", action="store_true", help="skip the overlay videos")
    add_override_arguments(p)


def main(args) -> int:
    cfg = load_config(args.config, overrides_from(args))
    print(collect(cfg, finished_jobs(cfg, plan_jobs(cfg)), overlay=not args.no_overlay))
    return 0
