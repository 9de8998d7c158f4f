"""``fasttrack config check FILE``: validate a config without running anything."""
from __future__ import annotations

from ..config import dump_config, load_config

HELP = "validate a config file (config check FILE) or print it resolved (config show FILE)"


def add_arguments(p):
    p.add_argument("action", choices=["check", "show"])
    p.add_argument("file", help="YAML config")


def main(args) -> int:
    cfg = load_config(args.file)
    if args.action == "show":
        print(dump_config(cfg), end="")
    else:
        print(f"{args.file}: ok ({cfg.name})")
    return 0
