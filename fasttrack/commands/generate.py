"""``fasttrack generate MODEL --frames T``: synthesise motion by rolling a trained model forward.

The seed history is the first N+1 poses (from ``--start``) of a take: a test take of a config
(``--seed-from CONFIG [--take NAME|INDEX]``; default: the config stored in the model, its first
test take, else its first training take) or a file (``.h5`` with a ``poses`` (F,40) dataset such
as a studio ``truth.h5`` or an earlier ``generate`` output, or ``.npy`` (F,40)). The N+1 poses
give N invariant frames z (newest first); :func:`fasttrack.models.predict.generate` draws T more,
which are decoded to global poses with the model's normaliser and ``from_invariant``.

Output (HDF5, written atomically): ``poses`` (N+1+T, 40) — the seed poses then the generated
ones —, ``components`` (T,), ``invariant_z`` (T, D), and attributes ``seed_frames`` (N+1), ``fps``,
``model``, ``seed_source``, ``gibbs_steps``, ``tau``, ``seed``, ``labels``.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import InputError

HELP = "synthesise T frames of motion from a trained model (writes poses to an HDF5 file)"


def add_arguments(p):
    p.add_argument("model", help="model.h5 written by `fasttrack train`")
    p.add_argument("--frames", type=int, required=True, help="T frames to generate")
    p.add_argument("--seed-from", default=None,
                   help="config (YAML) whose test take seeds the history, or a poses file (.h5 / .npy)")
    p.add_argument("--take", default="0", help="with a config: test take name or index (default 0)")
    p.add_argument("--start", type=int, default=0, help="first seed frame of the take (default 0)")
    p.add_argument("--gibbs", type=int, default=None, help="G Gibbs steps per frame (default: the model's)")
    p.add_argument("--tau", type=float, default=None, help="test-time temperature (default: the model's)")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--out", required=True, help="output HDF5 file")


def _pick(seqs, take: str, where: str):
    if not seqs:
        raise InputError(f"{where}: no takes to seed from; list one under data.test or data.train")
    names = [s.name for s in seqs]
    if take in names:
        return seqs[names.index(take)]
    try:
        i = int(take)
    except ValueError:
        raise InputError(f"{where}: --take {take!r} is not a take name ({', '.join(names)}) or an index") from None
    if not 0 <= i < len(seqs):
        raise InputError(f"{where}: --take {i} is out of range; the config has {len(seqs)} takes")
    return seqs[i]


def _poses_from_config(cfg, take: str, where: str):
    # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
    from ..motion import datasets
    seqs = datasets.test_sequences(cfg.data) if (cfg.data.test or cfg.data.join) else datasets.train_sequences(cfg.data)
    seq = _pick(seqs, take, where)
    return seq.poses, f"{where}:{seq.name}", float(seq.fps)


def seed_poses(model, seed_from, take: str = "0"):
    """(poses (F,40), a description of the source, fps or None) for ``--seed-from`` (see the module docstring)."""
    # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
    import h5py
    from ..config import config_class, load_config
    from ..schema import from_dict
    if seed_from is None:
        if not model.config_text:
            raise InputError("generate: the model holds no config to seed from; pass --seed-from CONFIG or FILE")
        # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
        import yaml
        cfg = from_dict(config_class(), yaml.safe_load(model.config_text), file="<model config>")
        return _poses_from_config(cfg, take, "model config")
    path = Path(seed_from)
    if not path.is_file():
        raise InputError(f"{path}: --seed-from: no such file (give a config, a .h5 with 'poses' or a .npy)")
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        return _poses_from_config(load_config(path), take, str(path))
    if suffix in (".h5", ".hdf5"):
        try:
            with h5py.File(path, "r") as f:
                if "poses" not in f:
                    raise InputError(f"{path}: --seed-from: no 'poses' dataset (expected (F, 40) global poses)")
                poses = np.array(f["poses"], dtype=np.float64)
                fps = float(f.attrs["fps"]) if "fps" in f.attrs else None
        except OSError:
            raise InputError(f"{path}: --seed-from: not a readable HDF5 file") from None
        return poses, str(path), fps
    if suffix == ".npy":
        return np.load(path).astype(np.float64), str(path), None
    raise InputError(f"{path}: --seed-from: unknown file type {suffix!r}; give a .yaml config, .h5 or .npy")


def seed_history(model, poses, start: int = 0, where: str = "seed"):
    """z-scored history (N·D,) newest first and the last seed pose, from poses[start:start+N+1]."""
    # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
    from ..motion.representation import to_invariant
    N = model.order
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 2 or poses.shape[1] != 40:
        raise InputError(f"{where}: seed poses must have shape (F, 40), got {poses.shape}")
    if start < 0 or start + N + 1 > poses.shape[0]:
        raise InputError(f"{where}: an order-{N} model needs {N + 1} seed frames from frame {start}, "
                         f"but there are {poses.shape[0]}; lower --start")
    seed = poses[start:start + N + 1]
    if not np.all(np.isfinite(seed)):
        raise InputError(f"{where}: seed frames {start}..{start + N} hold NaN or inf")
    z = model.normalizer.encode(to_invariant(seed))          # (N, D), oldest first
    return np.ascontiguousarray(z[::-1].reshape(-1)), seed


def main(args) -> int:
    # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
    import h5py
    from ..io import atomic_path
    from ..models.io import load_model
    from ..models.predict import generate
    from ..motion.representation import from_invariant

    if Path(args.out).is_dir():
        raise InputError(f"--out {args.out}: is a folder; give the output file's name, e.g. "
                         f"{Path(args.out) / 'motion.h5'}")
    model = load_model(args.model)
    if model.normalizer is None:
        raise InputError(f"{args.model}: the model has no normaliser (trained on bare arrays); "
                         f"train it with `fasttrack train CONFIG`")
    if args.frames < 1:
        raise InputError(f"--frames: must be >= 1, got {args.frames}")
    if args.seed < 0:
        raise InputError(f"--seed: must be >= 0, got {args.seed}")
    G = model.settings.gibbs_steps if args.gibbs is None else args.gibbs
    tau = model.settings.tau_test if args.tau is None else args.tau
    if G < 1 or not tau > 0:
        raise InputError(f"--gibbs must be >= 1 and --tau > 0, got {G} and {tau}")
    poses, source, fps = seed_poses(model, args.seed_from, args.take)
    hist, seed = seed_history(model, poses, args.start, source)
    rng = np.random.default_rng(args.seed)
    z, comp = generate(model, hist, args.frames, G, tau, rng)
    gen = from_invariant(model.normalizer.decode(z), seed[-1])      # (T+1, 40), row 0 = last seed pose
    out_poses = np.concatenate([seed[:-1], gen])
    with atomic_path(args.out) as tmp:
        with h5py.File(tmp, "w") as f:
            f.create_dataset("poses", data=out_poses)
            f.create_dataset("components", data=comp)
            f.create_dataset("invariant_z", data=z)
            f.attrs["seed_frames"] = seed.shape[0]
            f.attrs["fps"] = float(fps) if fps else float("nan")
            f.attrs["model"] = str(args.model)
            f.attrs["seed_source"] = source
            f.attrs["gibbs_steps"] = int(G)
            f.attrs["tau"] = float(tau)
            f.attrs["seed"] = int(args.seed)
            f.attrs["labels"] = json.dumps(list(model.labels))
    counts = np.bincount(comp, minlength=model.components)
    share = ", ".join(f"{model.labels[k]} {c / max(len(comp), 1):.0%}" for k, c in enumerate(counts))
    print(f"{args.out}: {args.frames} frames generated from {source} (components: {share})")
    return 0
