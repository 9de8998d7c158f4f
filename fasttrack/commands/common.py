"""Command-line options shared by the commands that take a config."""
from __future__ import annotations

import shutil
from pathlib import Path


def add_map_argument(p):
    p.add_argument("--map", metavar="MAP", help="skeleton map (a YAML file, or a shipped name: cmu, game22) for "
                                                 "every mocap entry of the config that names none (skeleton_map)")


def add_override_arguments(p):
    add_map_argument(p)
    p.add_argument("--output", help="run folder (overrides the config's output)")
    p.add_argument("--frames", type=int, help="track at most this many frames (tracker.frames)")
    p.add_argument("--runs", type=int, help="runs per method (evaluation.runs)")
    p.add_argument("--particles", type=int, help="particles (tracker.particles)")
    p.add_argument("--conditions", metavar="PRESET",
                   help="capture conditions of the studio take (studio.conditions), e.g. humaneva; the run "
                        "folder becomes <output>_<PRESET> unless --output is given, seeded with the priors "
                        "already trained in the config's own folder (their stamps do not depend on the capture)")
    p.add_argument("--init", help="where the track starts (tracker.init): truth, search, or a file of initial poses "
                                  "(.h5 dataset 'poses', .npy, .csv; relative to the current folder)")


def overrides_from(args) -> dict:
    """A partial config mapping from the override options that were given."""
    o: dict = {}
    if getattr(args, "output", None):
        o["output"] = str(Path(args.output).resolve())
    if getattr(args, "frames", None) is not None:
        o.setdefault("tracker", {})["frames"] = args.frames
    if getattr(args, "particles", None) is not None:
        o.setdefault("tracker", {})["particles"] = args.particles
    if getattr(args, "init", None):
        v = args.init
        o.setdefault("tracker", {})["init"] = v if v in ("truth", "search") else str(Path(v).resolve())
    if getattr(args, "runs", None) is not None:
        o.setdefault("evaluation", {})["runs"] = args.runs
    if getattr(args, "map", None):
        o["data"] = data_with_map(args.config, args.map)
    if getattr(args, "conditions", None):
        o.setdefault("studio", {})["conditions"] = args.conditions
        if not getattr(args, "output", None):
            o["output"] = str(conditions_output(args.config, args.conditions))
    return o


def conditions_output(config, preset: str) -> Path:
    """``<output>_<preset>`` of ``config`` (its ``output`` relative to the config's folder), with the
    trained priors of ``<output>/models`` copied in where the new folder has none of that name: a
    prior's stamp covers its data and settings, not the capture, so they are current there; the
    runner checks every stamp again before it reuses one."""
    # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
    from ..errors import InputError
    from ..io import atomic_path
    from ..schema import read_yaml
    from ..studio.conditions import PRESETS
    if preset not in PRESETS:
        raise InputError(f"--conditions {preset!r}: not a capture-conditions preset; use one of {', '.join(PRESETS)}")
    raw = read_yaml(Path(config)).get("output")
    if not isinstance(raw, str) or not raw:
        raise InputError(f"{config}: output: no run folder named; give one in the config or --output")
    clean = (Path(config).resolve().parent / raw).resolve()
    out = clean.with_name(f"{clean.name}_{preset}")
    src = clean / "models"
    if src.is_dir():
        (out / "models").mkdir(parents=True, exist_ok=True)
        for f in sorted(src.iterdir()):
            dst = out / "models" / f.name
            # a name starting with "." is an atomic_path temporary (fasttrack.io.temporary_prefix)
            if f.is_file() and not dst.exists() and not f.name.startswith("."):
                with atomic_path(dst) as tmp:
                    shutil.copyfile(f, tmp)
    return out


def data_with_map(config, skeleton_map: str) -> dict:
    """The config's mocap lists (``data.train``, ``data.test``, the parts of ``data.join``) with
    ``skeleton_map`` set on every entry that names none: an override that replaces those lists.
    A map that is a file is given by its absolute path (it was named relative to the current
    folder); any other value is a shipped map's name."""
    # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
    from ..schema import read_yaml
    m = str(Path(skeleton_map).resolve()) if Path(skeleton_map).is_file() else str(skeleton_map)
    data = read_yaml(Path(config)).get("data") or {}
    if not isinstance(data, dict):
        return {}

    def mapped(entries):
        if not isinstance(entries, list):
            return entries
        return [dict(e, skeleton_map=e.get("skeleton_map", m)) if isinstance(e, dict) else e for e in entries]

    out = {}
    for key in ("train", "test"):
        if key in data:
            out[key] = mapped(data[key])
    if isinstance(data.get("join"), list):
        out["join"] = [dict(j, parts=mapped(j.get("parts"))) if isinstance(j, dict) else j for j in data["join"]]
    return out
