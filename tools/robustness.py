"""Robustness curves: the 15-marker error of each method of a config against the level of one degradation.

Usage::

    python tools/robustness.py configs/robustness_walk.yaml calib_rotation_deg 0.5 1.5 [--runs 2] [--workers 2]
    python tools/robustness.py configs/robustness_walk.yaml video_quality 30 10      # MJPG implied
    python tools/robustness.py configs/robustness_walk.yaml distractor data/mocap/cmu/bvh/02_01.bvh
    python tools/robustness.py configs/robustness_walk.yaml occluder_width_mm 200 --with "occluder_cameras=[BW1, BW2]"
    python tools/robustness.py configs/robustness_walk.yaml studio.image_size "[320, 240]" "[160, 120]"
    python tools/robustness.py configs/robustness_walk.yaml studio.fps 30 --set data.fps=30 --set studio.frames=51
    python tools/robustness.py configs/robustness_walk.yaml --plot docs/results   # curves of every study run

For each level L the config's sweep runs with ``studio.degrade.<field>: L`` into
``<output>/<field>_<L>/`` (level 0 is the config itself, in ``<output>/clean/``); a level that is not a
number is a word or a path (``video_codec mp4v``, ``occluder box``, ``prop ball``, ``distractor FILE``:
the folder is named by the file's stem). Some fields imply another (:data:`IMPLIED`: a pillar width
sets ``occluder: pillar``, a JPEG quality ``video_codec: MJPG``, a prop field ``prop: ball``);
``--with KEY=VALUE`` (YAML value, repeatable) sets further degrade fields for every level of the
series, which is then recorded as ``<field>[KEY=VALUE,...]`` and its folders named
``<field>_<L>_<KEY>-<VALUE>``. A field with a dot is any key of the config instead of a degrade field
(``studio.image_size``, ``studio.fps``: settings that change the rig, not a degradation over the clean
take), its levels YAML values (``"[320, 240]"``); ``--set KEY=VALUE`` (dotted config key, YAML value,
repeatable) sets further config keys for every level, named in the series and folders like ``--with``
(``--set tracker.diffusion.position=30``). The trained priors whose stamps the level's config still
has are copied from the clean folder (the runner checks them again), so where the training settings
are unchanged only the take, the observations and the jobs are made again; a level that changes them
(``data.fps``) trains its own. Per level it records, per method: the mean ± std over runs of the
sequence error, the runs lost (error above 200 mm for 10 consecutive frames, as
docs/results/summarize.py), and the measured
effect in the take (calibration error in pixels, occluded share, PSNR; the camera size and rate, the
actor's rendered pixels per camera and the observed foreground per camera-frame at the observation
scale) into ``<output>/study.json``.
``--plot DIR`` writes one PNG per studied series (``robustness_<series>.png``, brackets and commas
replaced) from that file; a series whose levels are words is plotted against them as categories.
Pillar widths run in front of several camera counts (``occluder_cameras``) also get
``robustness_occluder_cameras.png``: the error against the number of cameras with a pillar.
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import sys
import typing
from pathlib import Path

import h5py
import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fasttrack.config import load_config  # noqa: E402
from fasttrack.evaluation.metrics import lost_frame  # noqa: E402
from fasttrack.experiment.artefacts import method_models  # noqa: E402
from fasttrack.experiment.sweep import run_sweep  # noqa: E402
from fasttrack.schema import merge  # noqa: E402
from fasttrack.studio.settings import DegradeSettings  # noqa: E402

LOST_MM, LOST_FRAMES = 200.0, 10
#: the type of each studio.degrade field (Optional[...])
DEGRADE_TYPES = typing.get_type_hints(DegradeSettings)
UNITS = {"calib_rotation_deg": "calibration rotation error (deg per camera)",
         "calib_centre_mm": "calibration centre error (mm per camera)",
         "noise_sigma": "sensor noise sigma (grey levels)", "occluder_width_mm": "pillar width (mm)",
         "flicker_pct": "gain flicker (% per frame)", "clothing_margin_mm": "clothing margin (mm)",
         "body_scale_pct": "body scale (%)", "time_offset_frames": "camera time offset (frames, max)",
         "calib_focal_pct": "focal length error (% per camera)", "lighting_pct": "take brighter than the plates (%)",
         "shutter": "open shutter (frames)", "video_quality": "MJPG (JPEG) quality (clean: no codec, at 100)",
         "video_codec": "lossy codec", "distractor": "distractor (mocap take)", "occluder": "occluder",
         "prop": "moving prop", "studio.image_size": "camera image size (width, height; px)",
         "studio.fps": "camera frame rate (Hz)"}
#: fields whose curve is plotted against a measured quantity of the take instead of the setting
MEASURED_X = {"occluder_width_mm": ("occluded_share_all", "share of the actor hidden (all cameras, all frames)")}
#: the x of the clean take where it is not 0 (a JPEG quality: the clean take has no codec)
CLEAN_X = {"video_quality": 100.0}
#: degrade fields a studied field implies (the rest of the degradation it measures)
IMPLIED = {"occluder_width_mm": {"occluder": "pillar"}, "video_quality": {"video_codec": "MJPG"},
           "prop_size_mm": {"prop": "ball"}, "prop_speed_mps": {"prop": "ball"}}


def level_value(text: str):
    """A level from the command line: a float when it reads as one, else the word or path itself
    (``02_01``, a mocap take's stem, is a word: Python's float() would read it as 201)."""
    if "_" in text:
        return text
    try:
        return float(text)
    except ValueError:
        return text


def is_config_key(field: str) -> bool:
    """A dotted field is a key of the config (``studio.fps``), not a studio.degrade field."""
    return "." in field


def nested(key: str, value) -> dict:
    """``{"a": {"b": value}}`` of the dotted key ``a.b``."""
    out = value
    for part in reversed(key.split(".")):
        out = {part: out}
    return out


def level_name(level) -> str:
    """The level as a study key and folder part: ``0.5``, ``mp4v``, the stem of a file, ``320,240``."""
    if isinstance(level, bool):
        return str(level).lower()
    if isinstance(level, (int, float)):
        return f"{level:g}"
    if isinstance(level, (list, tuple, dict)):
        return _text(level)
    p = Path(level)
    return p.stem if p.suffix else str(level)


def series_key(field: str, extra: dict) -> str:
    """The study key of a field's series with the fixed settings ``extra``: ``field`` or ``field[k=v,...]``."""
    if not extra:
        return field
    return field + "[" + ",".join(f"{k}={_text(v)}" for k, v in extra.items()) + "]"


def _text(v) -> str:
    if isinstance(v, dict):
        return ",".join(f"{k}:{_text(x)}" for k, x in v.items())
    return ",".join(map(str, v)) if isinstance(v, (list, tuple)) else str(v)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+-]+", "-", text).strip("-")


def folder_name(field: str, level, extra: dict) -> str:
    return _slug("_".join([f"{field}_{level_name(level)}"] + [f"{k}-{_text(v)}" for k, v in extra.items()]))


def base_field(key: str) -> str:
    """The studied field of a series key (``occluder_width_mm[occluder_cameras=BW1,BW2]`` → ``occluder_width_mm``)."""
    return key.split("[", 1)[0]




def summarise(folder: Path) -> dict:
    """Per method: errors of each run (sequence means), lost runs; the take's conditions record, with
    the rig (``camera_size``, ``fps``, ``frames``), the actor's rendered pixels per camera (``actor_px``,
    camera resolution) and the observed foreground per camera-frame (``foreground_px``, at
    ``observation_size``) where the folder has them."""
    out = {"methods": {}}
    with h5py.File(folder / "results.h5", "r") as f:
        for k in f.keys():
            if isinstance(f[k], h5py.Group):
                g = f[k]
                e = g["errors"][...]
                m = out["methods"].setdefault(str(g.attrs["method"]), {"errors": [], "lost": []})
                m["errors"].append(float(np.nanmean(e)))
                m["lost"].append(lost_frame(e, LOST_MM, LOST_FRAMES))
    info = json.loads((folder / "take" / "rig.json").read_text()).get("take", {})
    rec = info.get("conditions", {})
    out["take"] = {k: v for k, v in rec.items() if k not in ("true_cameras", "occluders")}
    rig = json.loads((folder / "take" / "rig.json").read_text())
    if "width" in rig and "fps" in rig:
        out["take"]["camera_size"] = [rig["width"], rig["height"]]
        out["take"]["fps"] = rig["fps"]
        out["take"]["frames"] = info.get("frames")
        share = info.get("actor_pixels_mean_fraction") or {}
        out["take"]["actor_px"] = {c: round(v * rig["width"] * rig["height"], 1) for c, v in share.items()}
    obs = folder / "observations.h5"
    if obs.is_file():
        with h5py.File(obs, "r") as f:
            if "fg" in f:
                fg = f["fg"]
                per = np.mean([np.count_nonzero(fg[t]) for t in range(fg.shape[0])]) / fg.shape[1]
                out["take"]["foreground_px"] = round(float(per), 1)
                out["take"]["observation_size"] = [int(fg.shape[3]), int(fg.shape[2])]
    return out


def prior_names(cfg) -> set[str]:
    """File names (``<training stamp>.h5`` and its ``.stamp``) of the priors ``cfg``'s methods train."""
    names = set()
    for m in cfg.methods:
        if m.dynamics == "model" and m.model_file is None:
            for p in method_models(cfg, m):
                if p is not None:
                    names |= {p.name, p.name + ".stamp"}
    return names


def copy_priors(src: Path, dst: Path, names: set[str] | None = None) -> list[str]:
    """The clean folder's trained priors (and stamps) into ``dst``/models: those named in ``names`` (the
    priors of the level's config, :func:`prior_names`: a prior whose training settings changed is not
    copied), all when None. Returns the names copied."""
    copied = []
    if not (src / "models").is_dir():
        return copied
    for p in sorted((src / "models").iterdir()):
        if p.is_file() and (names is None or p.name in names) and not (dst / "models" / p.name).exists():
            (dst / "models").mkdir(parents=True, exist_ok=True)
            shutil.copy2(p, dst / "models" / p.name)
            copied.append(p.name)
    return copied


def level_overrides(field: str, level, extra: dict, sets: dict) -> dict:
    """The config overrides of one level: the studio.degrade fields (the studied one, what it implies,
    ``--with``), or the dotted config key, and the ``--set`` keys."""
    over: dict = {}
    if is_config_key(field):
        over = merge(over, nested(field, level))
        if extra:
            over = merge(over, {"studio": {"degrade": dict(extra)}})
    else:
        value = str(Path(level).resolve()) if field == "distractor" else level
        if isinstance(value, float) and value.is_integer() and int in typing.get_args(DEGRADE_TYPES.get(field)):
            value = int(value)                         # an integer field (video_quality)
        over = {"studio": {"degrade": {**IMPLIED.get(field, {}), **extra, field: value}}}
    for k, v in sets.items():
        over = merge(over, nested(k, v))
    return over


def config_value(cfg, key: str):
    """The value of the dotted key in a loaded config (lists for tuples), None where it has none."""
    v = cfg
    for part in key.split("."):
        v = getattr(v, part, None)
        if v is None:
            return None
    return list(v) if isinstance(v, tuple) else v


def run_level(config: str, output: Path, field: str | None, level, runs: int | None, workers: int,
              extra: dict | None = None, sets: dict | None = None) -> dict:
    extra, sets = dict(extra or {}), dict(sets or {})
    name = "clean" if field is None else folder_name(field, level, {**extra, **sets})
    folder = output / name
    over: dict = {"output": str(folder)}
    if field is not None:
        over = merge(over, level_overrides(field, level, extra, sets))
        copy_priors(output / "clean", folder, prior_names(load_config(config, over)))
    if runs is not None:
        over["evaluation"] = {"runs": runs}
    result = run_sweep(config, workers=workers, overrides=over)
    if result.failed:
        raise SystemExit(f"{config}: {len(result.failed)} jobs failed at {name}; rerun to retry them")
    out = summarise(folder)
    if field is not None and is_config_key(field):
        out["setting"] = {field: level, **sets}
        out["clean_setting"] = config_value(load_config(config), field)
    return out


def plot(study: dict, out_dir: Path) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    written = []
    clean = study.get("clean")
    for key, levels in study.get("fields", {}).items():
        field = base_field(key)
        words = not all(isinstance(level_value(k), float) for k in levels)
        if words:       # categories: clean, then the levels in the order they were run
            rows = [(float(i + 1), v) for i, v in enumerate(levels.values())]
            ticks = ["clean"] + list(levels)
            c0 = next((r.get("clean_setting") for r in levels.values() if "clean_setting" in r), None)
            if c0 is not None:
                ticks[0] = f"clean ({level_name(c0)})"
        else:
            rows = sorted(((float(k), v) for k, v in levels.items()), key=lambda r: r[0])
        x0 = next((r["clean_setting"] for r in levels.values() if isinstance(r.get("clean_setting"), (int, float))),
                  CLEAN_X.get(field, 0.0))
        if clean is not None:
            rows = sorted([(x0, clean)] + [r for r in rows if r[0] != x0], key=lambda r: r[0])
        xkey, xlabel = MEASURED_X.get(field, (None, UNITS.get(field, field)))
        fig, ax = plt.subplots(figsize=(5.2, 3.6))
        methods = sorted({m for _, r in rows for m in r["methods"]})
        for m in methods:
            xs, ys, ss, lost = [], [], [], []
            for lv, r in rows:
                if m not in r["methods"]:
                    continue
                x = lv if xkey is None else (0.0 if lv == x0 else r["take"].get(xkey, np.nan))
                e = np.array(r["methods"][m]["errors"])
                xs.append(x)
                ys.append(e.mean())
                ss.append(e.std(ddof=1) if len(e) > 1 else 0.0)
                lost.append(sum(x is not None for x in r["methods"][m]["lost"]))
            line = ax.errorbar(xs, ys, yerr=ss, marker="o", capsize=3, label=m, linestyle="none" if words else "-")
            for x, y, n in zip(xs, ys, lost):
                if n:
                    ax.annotate(f"{n} lost", (x, y), textcoords="offset points", xytext=(4, 6), fontsize=8,
                                color=line[0].get_color())
        if words:
            ax.set_xticks(range(len(ticks)), ticks)
            ax.set_xlim(-0.5, len(ticks) - 0.5)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("15-marker error (mm)")
        ax.set_title(f"quickstart walk 07_01, 4 cameras: {field}" + ("" if key == field else f"\n{key[len(field) + 1:-1]}"))
        ax.grid(alpha=0.3)
        ax.legend()
        fig.tight_layout()
        p = out_dir / f"robustness_{_slug(key)}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)
    p = plot_blocked_views(study, out_dir, plt)
    if p is not None:
        written.append(p)
    return written


def plot_blocked_views(study: dict, out_dir: Path, plt) -> Path | None:
    """``robustness_occluder_cameras.png``: the error against the number of cameras with a pillar in front,
    one curve per method and pillar width run with at least two counts (the series of ``occluder_width_mm``
    with and without ``occluder_cameras``; 0 is the clean take). None when no width has two counts."""
    by_width: dict[float, dict[int, dict]] = {}
    for key, levels in study.get("fields", {}).items():
        if base_field(key) != "occluder_width_mm":
            continue
        for k, r in levels.items():
            cams = r["take"].get("occluder_cameras") or list(r["take"].get("occluded_share", {}))
            by_width.setdefault(float(k), {})[len(cams)] = r
    by_width = {w: v for w, v in by_width.items() if len(v) >= 2}
    if not by_width:
        return None
    clean = study.get("clean")
    fig, ax = plt.subplots(figsize=(5.2, 3.6))
    methods = sorted({m for v in by_width.values() for r in v.values() for m in r["methods"]})
    for w in sorted(by_width):
        rows = sorted(by_width[w].items())
        if clean is not None:
            rows = [(0, clean)] + rows
        for m in methods:
            pts = [(n, np.array(r["methods"][m]["errors"]), sum(x is not None for x in r["methods"][m]["lost"]))
                   for n, r in rows if m in r["methods"]]
            line = ax.errorbar([n for n, _, _ in pts], [e.mean() for _, e, _ in pts],
                               yerr=[e.std(ddof=1) if len(e) > 1 else 0.0 for _, e, _ in pts], marker="o", capsize=3,
                               label=f"{m}, {w:g} mm")
            for n, e, lost in pts:
                if lost:
                    ax.annotate(f"{lost} lost", (n, e.mean()), textcoords="offset points", xytext=(4, 6), fontsize=8,
                                color=line[0].get_color())
    ax.set_xlabel("cameras with a pillar in front (occluder_cameras)")
    ax.set_ylabel("15-marker error (mm)")
    ax.set_title("quickstart walk 07_01, 4 cameras: pillars")
    ax.set_xticks(range(0, 1 + max(n for v in by_width.values() for n in v)))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    p = out_dir / "robustness_occluder_cameras.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config")
    ap.add_argument("field", nargs="?")
    ap.add_argument("levels", nargs="*")
    ap.add_argument("--with", dest="extra", action="append", default=[], metavar="KEY=VALUE",
                    help="a further studio.degrade field for every level (YAML value; repeatable)")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="a further config key (dotted, e.g. data.fps) for every level (YAML value; repeatable)")
    ap.add_argument("--runs", type=int, default=None)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--plot", default=None, metavar="DIR")
    a = ap.parse_args(argv)
    cfg = load_config(a.config)
    output = Path(cfg.output)
    path = output / "study.json"
    study = json.loads(path.read_text()) if path.is_file() else {"config": a.config, "fields": {}}
    extra, sets = {}, {}
    for opt, items, into in (("--with", a.extra, extra), ("--set", a.sets, sets)):
        for item in items:
            k, sep, v = item.partition("=")
            if not sep:
                ap.error(f"{opt} {item!r}: give KEY=VALUE")
            into[k.strip()] = yaml.safe_load(v)
    if any(not is_config_key(k) for k in sets):
        ap.error("--set takes dotted config keys (data.fps=30); a studio.degrade field goes in --with")
    if a.field:
        levels = [yaml.safe_load(t) if is_config_key(a.field) else level_value(t) for t in a.levels]
        key = series_key(a.field, {**extra, **sets})
        if "clean" not in study or a.runs is not None:
            study["clean"] = run_level(a.config, output, None, 0.0, a.runs, a.workers)
            path.write_text(json.dumps(study, indent=1))
        for lv in levels:
            name = level_name(lv)
            study["fields"].setdefault(key, {})[name] = run_level(a.config, output, a.field, lv, a.runs,
                                                                  a.workers, extra, sets)
            path.write_text(json.dumps(study, indent=1))
            print(f"{key} {name}: " + ", ".join(
                f"{m} {np.mean(v['errors']):.1f} mm (lost {sum(x is not None for x in v['lost'])})"
                for m, v in study["fields"][key][name]["methods"].items()), flush=True)
    if a.plot:
        for p in plot(study, Path(a.plot)):
            print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
