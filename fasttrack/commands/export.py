"""``fasttrack export RUN --method M [--run R] --format bvh|csv|npz|video|grid``: a tracked motion for other tools.

``RUN`` is a run folder (a config's ``output``: ``jobs/<method>__<cameras>__s<seed>.h5``). The job
is the method's run ``R`` (0-based, in seed order; default 0) on its camera set (``--cameras``
when a monocular experiment has several). The body is the one the job was tracked with (the
studio take's own, else ``tracker.body_height`` of the job's config), the frame rate the take's.

Formats (:mod:`fasttrack.evaluation.export`): ``bvh`` the 40-DoF motion as a BVH of the body
model; ``csv`` the 15 markers and 40 joint angles per frame; ``npz`` both as arrays (and the true
markers where the take has them); ``video`` an mp4 of the skeleton from a slowly orbiting
viewpoint (:mod:`fasttrack.evaluation.view3d`; the truth beside it where known), ``grid`` an mp4 of
every camera side by side with the estimate's overlay (and the true markers where known;
:mod:`fasttrack.evaluation.grid`), both linked from the run's report.md. Output: ``--out FILE``,
default ``RUN/export/<method>_s<seed>.<ext>`` (the grid ``<method>_s<seed>_grid.mp4``).
"""
from __future__ import annotations

from pathlib import Path

from ..errors import InputError

HELP = "export a tracked motion as BVH, CSV (markers and joint angles), NPZ, a 3D-view video or a camera grid video"

FORMATS = ("bvh", "csv", "npz", "video", "grid")


def add_arguments(p):
    p.add_argument("run", metavar="RUN", help="run folder (a config's output, holding jobs/)")
    p.add_argument("--method", required=True, help="a method name of the run")
    p.add_argument("--run", dest="run_index", type=int, default=0, metavar="R",
                   help="which run of the method, 0-based in seed order (default 0)")
    p.add_argument("--cameras", nargs="+", help="the job's camera set, when the run has several (monocular)")
    p.add_argument("--format", required=True, choices=FORMATS)
    p.add_argument("--out", metavar="FILE", help="output file (default RUN/export/<method>_s<seed>.<ext>)")
    p.add_argument("--seconds-per-turn", type=float, default=20.0,
                   help="video: seconds per orbit of the viewpoint (default 20)")


def find_job(run: Path, method: str, index: int, cameras=None) -> Path:
    """The job file of ``method``'s run ``index`` (seed order) in ``run/jobs`` (one-line errors otherwise)."""
    if not run.is_dir():
        raise InputError(f"{run}: no such run folder; give the output folder of a fasttrack run (it holds jobs/)")
    jobs_dir = run / "jobs"
    files = sorted(jobs_dir.glob("*__*__s*.h5")) if jobs_dir.is_dir() else []
    if not files:
        raise InputError(f"{jobs_dir}: no job files; track first (fasttrack run CONFIG or fasttrack track ...)")
    parsed = []
    for f in files:
        m, cams, s = f.stem.rsplit("__", 2)
        if s[1:].isdigit():
            parsed.append((m, tuple(cams.split("-")), int(s[1:]), f))
    methods = sorted({m for m, _, _, _ in parsed})
    if method not in methods:
        raise InputError(f"--method {method!r}: no jobs of that method in {jobs_dir} (methods: {', '.join(methods)})")
    mine = [p for p in parsed if p[0] == method]
    sets = sorted({c for _, c, _, _ in mine})
    if cameras:
        want = tuple(cameras)
        if want not in sets:
            raise InputError(f"--cameras {' '.join(want)}: method {method} has no job on that camera set "
                             f"(sets: {'; '.join(' '.join(s) for s in sets)})")
    elif len(sets) > 1:
        raise InputError(f"--cameras: method {method} was tracked on {len(sets)} camera sets "
                         f"({'; '.join(' '.join(s) for s in sets)}); name one with --cameras")
    else:
        want = sets[0]
    runs = sorted((s, f) for m, c, s, f in mine if c == want)
    if not 0 <= index < len(runs):
        raise InputError(f"--run {index}: method {method} has {len(runs)} run(s) in {jobs_dir} "
                         f"(seeds {', '.join(str(s) for s, _ in runs)}); give --run 0..{len(runs) - 1}")
    return runs[index][1]


def job_context(run: Path, job_file: Path):
    """(job dict, config, take, body) of a job file of run folder ``run`` (the config from the job itself)."""
    # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
    import yaml
    from ..config import config_class
    from ..schema import from_dict
    from ..experiment.collect import read_job
    from ..experiment.takes import load_take, take_body, take_dir
    try:
        job = read_job(job_file)
    except OSError as e:
        raise InputError(f"{job_file}: not a readable job file ({str(e).splitlines()[0]}); "
                         f"delete it and track again") from None
    data = yaml.safe_load(job.get("config", "")) or {}
    data["output"] = str(run.resolve())
    cfg = from_dict(config_class(), data, file=str(job_file), base=run.resolve())
    take = load_take(take_dir(cfg))
    return job, cfg, take, take_body(cfg, take)


def _add_report_link(run: Path, video: Path, caption: str) -> None:
    """Add (once) a link to ``video`` under '## 3D views' at the end of ``run/report.md``."""
    # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
    from ..io import write_text
    report = run / "report.md"
    if not report.is_file():
        return
    text = report.read_text()
    try:
        rel = video.resolve().relative_to(run.resolve())
    except ValueError:
        rel = video.resolve()
    line = f"- [{caption}]({rel.as_posix()})"
    if line in text:
        return
    head = "" if "\n## 3D views\n" in text else "\n## 3D views\n\n"
    write_text(report, text.rstrip("\n") + "\n" + head + line + "\n")


def main(args) -> int:
    # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
    import numpy as np
    from ..evaluation import export as ex
    run = Path(args.run)
    job_file = find_job(run, args.method, args.run_index, args.cameras)
    job, cfg, take, body = job_context(run, job_file)
    poses = np.asarray(job["estimates"], dtype=np.float64)
    frames = np.asarray(job["frames"], dtype=np.int64)
    fps = float(take.fps)
    truth = None
    if getattr(take, "markers", None) is not None:
        truth = np.asarray(take.markers)[frames]
    ext = {"video": "mp4", "grid": "mp4"}.get(args.format, args.format)
    stem = f"{args.method}_s{int(job['seed'])}" + ("_grid" if args.format == "grid" else "")
    out = Path(args.out) if args.out else run / "export" / f"{stem}.{ext}"
    if out.is_dir():
        raise InputError(f"--out {out}: is a folder; give a file name, e.g. {out / ('motion.' + ext)}")
    if args.format == "bvh":
        ex.write_motion_bvh(out, poses, body, fps)
    elif args.format == "csv":
        ex.write_motion_csv(out, poses, body, frames, fps)
    elif args.format == "npz":
        ex.write_motion_npz(out, poses, body, frames, fps, truth_markers=truth, ess=np.asarray(job["ess"]))
    elif args.format == "grid":
        # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
        from ..evaluation.grid import write_grid_video
        tracked = job_file.stem.rsplit("__", 2)[1].split("-")
        out = write_grid_video(out, take.cameras, take.videos, poses, body, fps, frames, truth=truth,
                               tracked=tracked, title=f"{cfg.name}: {args.method} (seed {int(job['seed'])})")
        _add_report_link(run, out, f"{args.method}, seed {int(job['seed'])}: all cameras with the overlay"
                         + (" and the true markers" if truth is not None else ""))
    else:
        # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
        from ..evaluation.view3d import write_view_video
        if args.seconds_per_turn <= 0:
            raise InputError(f"--seconds-per-turn: must be positive, got {args.seconds_per_turn}")
        out = write_view_video(out, poses, body, fps, truth=truth, frames=frames,
                               seconds_per_turn=args.seconds_per_turn,
                               title=f"{cfg.name}: {args.method} (seed {int(job['seed'])})")
        _add_report_link(run, out, f"{args.method}, seed {int(job['seed'])}: 3D view"
                         + (" with the truth" if truth is not None else ""))
    print(f"{out}: {len(poses)} frames ({int(frames[0])}..{int(frames[-1])}) of {args.method} seed "
          f"{int(job['seed'])} at {fps:g} fps")
    return 0
