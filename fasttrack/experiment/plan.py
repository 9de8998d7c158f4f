"""Planning an experiment: its methods, camera sets and jobs (method × seed × cameras).

A :class:`Job` is the unit of work of ``run``, ``track`` and ``sweep``: one method of the config,
one seed, one camera set; its file is ``cfg.output/jobs/<key>.h5``. :func:`plan_jobs` lists them in
a fixed order: camera sets, then methods in config order, then seeds ``seed_base + r``.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from ..tracking.methods import MethodSpec
from .takes import rig_camera_names


@dataclass(frozen=True)
class Job:
    """One tracked run: a method of the config, a seed, and the cameras it sees."""
    method: str
    seed: int
    cameras: tuple[str, ...]

    @property
    def key(self) -> str:
        return f"{self.method}__{'-'.join(self.cameras)}__s{self.seed}"


def methods_of(cfg) -> list[MethodSpec]:
    """The config's methods, restricted to ``tracker.methods`` when that lists names."""
    by_name = {m.name: m for m in cfg.methods}
    if len(by_name) != len(cfg.methods):
        raise InputError(f"{cfg.name}: methods: two methods share a name; give each a unique name")
    wanted = cfg.tracker.methods or tuple(by_name)
    for n in wanted:
        if n not in by_name:
            raise InputError(f"{cfg.name}: tracker.methods: {n!r} is not a method of the config "
                             f"(methods: {', '.join(by_name)})")
    return [by_name[n] for n in wanted]


def method_by_name(cfg, name: str) -> MethodSpec:
    """The method called ``name`` (one-line InputError naming the config's methods if none)."""
    for m in cfg.methods:
        if m.name == name:
            return m
    raise InputError(f"{cfg.name}: no method named {name!r} (methods: {', '.join(m.name for m in cfg.methods)})")


def camera_sets(cfg, rig_cameras: tuple[str, ...]) -> list[tuple[str, ...]]:
    """The camera sets to track with: ``tracker.cameras`` (default: all), or each alone if monocular."""
    cams = tuple(cfg.tracker.cameras) or tuple(rig_cameras)
    for c in cams:
        if c not in rig_cameras:
            raise InputError(f"{cfg.name}: tracker.cameras: {c!r} is not a camera of the take "
                             f"({', '.join(rig_cameras)})")
    return [(c,) for c in cams] if cfg.tracker.monocular else [cams]


def plan_jobs(cfg, rig_cameras: tuple[str, ...] | None = None) -> list[Job]:
    """methods × runs (seeds seed_base + r) × camera sets, in a fixed order."""
    if rig_cameras is None:
        rig_cameras = rig_camera_names(cfg)
    seeds = [cfg.evaluation.seed_base + r for r in range(cfg.evaluation.runs)]
    return [Job(m.name, s, cams) for cams in camera_sets(cfg, rig_cameras) for m in methods_of(cfg) for s in seeds]


def job_path(cfg, job: Job) -> Path:
    """The job's file: ``cfg.output/jobs/<key>.h5``."""
    return Path(cfg.output) / "jobs" / f"{job.key}.h5"
