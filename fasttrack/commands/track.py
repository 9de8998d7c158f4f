"""``fasttrack track CONFIG --method M --seed S``: one tracked run (after preparing models and video)."""
from __future__ import annotations

from ..config import load_config
from ..errors import InputError
from ..experiment.artefacts import prepare
from ..experiment.plan import Job, method_by_name, plan_jobs
from ..experiment.runner import run_job
from ..experiment.takes import rig_camera_names
from .common import add_override_arguments, overrides_from

HELP = "track one method with one seed (and a camera subset) on the config's video; writes jobs/<key>.h5"


def add_arguments(p):
    p.add_argument("config")
    p.add_argument("--method", required=True, help="a method name of the config")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--cameras", nargs="+", help="camera names (default: the config's camera set)")
    add_override_arguments(p)


def main(args) -> int:
    cfg = load_config(args.config, overrides_from(args))
    method_by_name(cfg, args.method)
    prepare(cfg)
    cams = tuple(args.cameras) if args.cameras else plan_jobs(cfg)[0].cameras
    rig = rig_camera_names(cfg)
    for c in cams:
        if c not in rig:
            raise InputError(f"--cameras: {c!r} is not a camera of the take ({', '.join(rig)})")
    print(run_job(cfg, Job(args.method, args.seed, cams)))
    return 0
