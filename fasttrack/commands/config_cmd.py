"""``fasttrack config check FILE``: validate a config without running anything.

``check`` makes every check that ``run`` makes before it trains (:func:`fasttrack.checks.validate_config`:
the mocap files read, the rig, methods, model files, init file, take folder, output folder and
memory), so a config it calls ok is not rejected by ``run`` for a reason it could have seen.
"""
from __future__ import annotations

import yaml

from ..config import dump_config, load_config, model_settings, to_dict, tracker_settings

HELP = "validate a config file (config check FILE) or print it resolved (config show FILE)"


def add_arguments(p):
    p.add_argument("action", choices=["check", "show"])
    p.add_argument("file", help="YAML config")


def resolved_models(cfg) -> str:
    """Every model method's ModelSettings after its overrides and its ``recipe``, and how the tracker
    samples it (G, τ_test, Baseline share, tempered share and its τ: the method's values or the tracker's), as YAML text."""
    out = {}
    for m in cfg.methods:
        if m.dynamics != "model" or m.model_file is not None:
            continue
        d = to_dict(model_settings(cfg, m))
        t = tracker_settings(cfg, m)
        d["tracking"] = {"gibbs_steps": t.gibbs_steps, "tau": t.tau, "fallback": t.prior_fallback,
                         "tempered": m.tempered, "tempered_tau": m.tempered_tau}
        out[m.name] = d
    if not out:
        return ""
    return "# each model method's settings, resolved (recipe and overrides applied):\nresolved_models:\n" + \
        "".join("  " + line + "\n" for line in yaml.safe_dump(out, sort_keys=False).splitlines())


def main(args) -> int:
    cfg = load_config(args.file)
    if args.action == "show":
        print(dump_config(cfg), end="")
        print(resolved_models(cfg), end="")
    else:
        # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
        from ..checks import validate_config
        notes = validate_config(cfg, args.file)
        print(f"{args.file}: ok ({cfg.name}; {'; '.join(notes)})" if notes else f"{args.file}: ok ({cfg.name})")
    return 0
