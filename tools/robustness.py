"""Robustness curves: the 15-marker error of each method of a config against the level of one degradation.

Usage::

    python tools/robustness.py configs/robustness_walk.yaml calib_rotation_deg 0.5 1.5 [--runs 2] [--workers 2]
    python tools/robustness.py configs/robustness_walk.yaml --plot docs/results   # curves of every study run

For each level L the config's sweep runs with ``studio.degrade.<field>: L`` into
``<output>/<field>_<L>/`` (level 0 is the config itself, in ``<output>/clean/``); the trained priors are
copied from the clean folder (same stamps), so only the take, the observations and the jobs are made
again. Per level it records, per method: the mean ± std over runs of the sequence error, the runs lost
(error above 200 mm for 10 consecutive frames, as docs/results/summarize.py), and the measured
effect in the take (calibration error in pixels, occluded share, PSNR) into ``<output>/study.json``.
``--plot DIR`` writes one PNG per studied field (``robustness_<field>.png``) from that file.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

import h5py
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fasttrack.config import load_config  # noqa: E402
from fasttrack.evaluation.metrics import lost_frame  # noqa: E402
from fasttrack.experiment.sweep import run_sweep  # noqa: E402

LOST_MM, LOST_FRAMES = 200.0, 10
UNITS = {"calib_rotation_deg": "calibration rotation error (deg per camera)",
         "calib_centre_mm": "calibration centre error (mm per camera)",
         "noise_sigma": "sensor noise sigma (grey levels)", "occluder_width_mm": "pillar width (mm)",
         "flicker_pct": "gain flicker (% per frame)", "clothing_margin_mm": "clothing margin (mm)",
         "body_scale_pct": "body scale (%)", "time_offset_frames": "camera time offset (frames, max)"}
#: fields whose curve is plotted against a measured quantity of the take instead of the setting
MEASURED_X = {"occluder_width_mm": ("occluded_share_all", "share of the actor hidden (all cameras, all frames)")}




def summarise(folder: Path) -> dict:
    """Per method: errors of each run (sequence means), lost runs; the take's conditions record."""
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
    return out


def copy_priors(src: Path, dst: Path) -> None:
    """The clean folder's trained priors (and stamps) into ``dst``/models (same settings, same stamps)."""
    if not (src / "models").is_dir():
        return
    (dst / "models").mkdir(parents=True, exist_ok=True)
    for p in (src / "models").iterdir():
        if p.is_file() and not (dst / "models" / p.name).exists():
            shutil.copy2(p, dst / "models" / p.name)


def run_level(config: str, output: Path, field: str | None, level: float, runs: int | None, workers: int) -> dict:
    name = "clean" if field is None else f"{field}_{level:g}"
    folder = output / name
    over: dict = {"output": str(folder)}
    if field is not None:
        over["studio"] = {"degrade": {field: (level if field != "occluder_width_mm" else level)}}
        if field == "occluder_width_mm":
            over["studio"]["degrade"]["occluder"] = "pillar"
        copy_priors(output / "clean", folder)
    if runs is not None:
        over["evaluation"] = {"runs": runs}
    result = run_sweep(config, workers=workers, overrides=over)
    if result.failed:
        raise SystemExit(f"{config}: {len(result.failed)} jobs failed at {name}; rerun to retry them")
    return summarise(folder)


def plot(study: dict, out_dir: Path) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    written = []
    clean = study.get("clean")
    for field, levels in study.get("fields", {}).items():
        rows = sorted(((float(k), v) for k, v in levels.items()), key=lambda r: r[0])
        if clean is not None:
            rows = [(0.0, clean)] + [r for r in rows if r[0] != 0.0]
        xkey, xlabel = MEASURED_X.get(field, (None, UNITS.get(field, field)))
        fig, ax = plt.subplots(figsize=(5.2, 3.6))
        methods = sorted({m for _, r in rows for m in r["methods"]})
        for m in methods:
            xs, ys, ss, lost = [], [], [], []
            for lv, r in rows:
                if m not in r["methods"]:
                    continue
                x = lv if xkey is None else (0.0 if lv == 0.0 else r["take"].get(xkey, np.nan))
                e = np.array(r["methods"][m]["errors"])
                xs.append(x)
                ys.append(e.mean())
                ss.append(e.std(ddof=1) if len(e) > 1 else 0.0)
                lost.append(sum(x is not None for x in r["methods"][m]["lost"]))
            line = ax.errorbar(xs, ys, yerr=ss, marker="o", capsize=3, label=m)
            for x, y, n in zip(xs, ys, lost):
                if n:
                    ax.annotate(f"{n} lost", (x, y), textcoords="offset points", xytext=(4, 6), fontsize=8,
                                color=line[0].get_color())
        ax.set_xlabel(xlabel)
        ax.set_ylabel("15-marker error (mm)")
        ax.set_title(f"quickstart walk 07_01, 4 cameras: {field}")
        ax.grid(alpha=0.3)
        ax.legend()
        fig.tight_layout()
        p = out_dir / f"robustness_{field}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)
    return written


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config")
    ap.add_argument("field", nargs="?")
    ap.add_argument("levels", nargs="*", type=float)
    ap.add_argument("--runs", type=int, default=None)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--plot", default=None, metavar="DIR")
    a = ap.parse_args(argv)
    cfg = load_config(a.config)
    output = Path(cfg.output)
    path = output / "study.json"
    study = json.loads(path.read_text()) if path.is_file() else {"config": a.config, "fields": {}}
    if a.field:
        if "clean" not in study or a.runs is not None:
            study["clean"] = run_level(a.config, output, None, 0.0, a.runs, a.workers)
            path.write_text(json.dumps(study, indent=1))
        for lv in a.levels:
            study["fields"].setdefault(a.field, {})[f"{lv:g}"] = run_level(a.config, output, a.field, lv, a.runs,
                                                                           a.workers)
            path.write_text(json.dumps(study, indent=1))
            print(f"{a.field} {lv:g}: " + ", ".join(
                f"{m} {np.mean(v['errors']):.1f} mm (lost {sum(x is not None for x in v['lost'])})"
                for m, v in study["fields"][a.field][f"{lv:g}"]["methods"].items()), flush=True)
    if a.plot:
        for p in plot(study, Path(a.plot)):
            print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
