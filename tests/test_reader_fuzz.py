"""Seeded fuzz of every reader: inputs cut at random points and with a random byte changed.

Each case must end in a one-line InputError naming the file, or in a complete, correct read:
the same data as the intact file. Two things no reader can tell, and what is accepted for them:

* an AMC cut exactly at a frame boundary is a shorter take (the format has no frame count): its
  read must equal the intact file's first frames;
* a YAML config cut at a line end, or with a letter of a free-text string (``name``, ``label``)
  changed, is a valid config: it must load with every value the YAML parser sees in it.

Changed bytes never become digits, signs, '.', 'e' or 'E' (those turn a number into another
valid number, which no text format can detect). Binary formats (.npy, HDF5) are only cut.
"""
import dataclasses
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from fasttrack.config import load_config
from fasttrack.schema import to_dict
from fasttrack.errors import InputError
from fasttrack.motion.asf_amc import read_amc, read_asf
from fasttrack.motion.bvh import read_bvh
from fasttrack.tracking.pose_files import read_pose_file
from fasttrack.vision.calibration import read_cal, write_cal
from fasttrack.vision.camera import look_at

ROOT = Path(__file__).resolve().parents[1]
CMU = ROOT / "data" / "mocap" / "cmu"
ASF = CMU / "amc" / "35" / "35.asf"
AMC = CMU / "amc" / "35" / "30fps" / "35_18.amc"
BVH = ROOT / "tests" / "data" / "game22_walk.bvh"
TINY = ROOT / "configs" / "tiny.yaml"
CASES = 40                  # per reader and mutation kind
FORBIDDEN = set(b"0123456789+-.eE")
TARGETS = bytes(b for b in range(256) if b not in FORBIDDEN)


def mutations(data: bytes, seed: int, binary: bool = False):
    """(kind, mutated bytes) cases: ``CASES`` cuts, and ``CASES`` changed bytes for text."""
    rng = np.random.default_rng(seed)
    for _ in range(CASES):
        yield "cut", data[:int(rng.integers(0, len(data)))]
    if binary:
        return
    for _ in range(CASES):
        i = int(rng.integers(0, len(data)))
        b = TARGETS[int(rng.integers(0, len(TARGETS)))]
        if b == data[i]:
            continue
        yield "flip", data[:i] + bytes([b]) + data[i + 1:]


def outcome(read, path):
    """The read's result, or None after a one-line InputError naming the file (anything else fails)."""
    try:
        return read(path)
    except InputError as e:
        msg = str(e)
        assert "\n" not in msg and Path(path).name in msg, msg
        return None


def same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and np.array_equal(a, b)


def clip_equal(c, ref, frames=None):
    n = ref.n_frames if frames is None else frames
    return (c.n_frames == n and same(c.rotations, ref.rotations[:n]) and same(c.root_translation, ref.root_translation[:n])
            and same(c.skeleton.offsets, ref.skeleton.offsets) and c.fps == ref.fps)


def test_fuzz_amc(tmp_path):
    asf = read_asf(ASF)
    ref = read_amc(AMC, asf, fps=30)
    path = tmp_path / AMC.name
    data = AMC.read_bytes()
    for kind, m in mutations(data, 1):
        path.write_bytes(m)
        c = outcome(lambda p: read_amc(p, asf, fps=30), path)
        if c is None or clip_equal(c, ref):
            continue
        assert kind == "cut" and clip_equal(c, ref, c.n_frames) and m.endswith(b"\n"), (kind, len(m))
        nxt = data[len(m):].lstrip()
        assert nxt.split(b"\n", 1)[0].strip().isdigit(), "accepted an AMC cut inside a frame"


def test_fuzz_asf(tmp_path):
    ref = read_asf(ASF)
    path = tmp_path / ASF.name
    for kind, m in mutations(ASF.read_bytes(), 2):
        path.write_bytes(m)
        a = outcome(read_asf, path)
        if a is None:
            continue
        assert a.skeleton.names == ref.skeleton.names and a.dof == ref.dof, kind
        assert same(a.skeleton.offsets, ref.skeleton.offsets) and same(a.conj, ref.conj), kind
        assert same(a.skeleton.end_sites, ref.skeleton.end_sites) and a.units_mm == ref.units_mm, kind


def test_fuzz_bvh(tmp_path):
    ref = read_bvh(BVH)
    path = tmp_path / BVH.name
    for kind, m in mutations(BVH.read_bytes(), 3):
        path.write_bytes(m)
        c = outcome(read_bvh, path)
        assert c is None or (clip_equal(c, ref) and c.skeleton.names == ref.skeleton.names), kind


def test_fuzz_cal(tmp_path):
    cam = look_at("C1", (3000.0, 1000.0, 1500.0), (0.0, 0.0, 900.0), width=640, height=480, focal=800.0)
    src = tmp_path / "src.cal"
    write_cal(src, cam)
    ref = read_cal(src)
    path = tmp_path / "c.cal"
    for kind, m in mutations(src.read_bytes(), 4):
        path.write_bytes(m)
        c = outcome(read_cal, path)
        assert c is None or all(same(getattr(c, k), getattr(ref, k)) for k in ("fc", "cc", "kc", "R", "T", "alpha")), kind


def _poses():
    from fasttrack.body.model import rest_pose
    x = np.stack([rest_pose(), rest_pose()])
    x[1, 0] += 12.5
    return x


def test_fuzz_pose_csv(tmp_path):
    src = tmp_path / "p.csv"
    np.savetxt(src, _poses(), delimiter=",")
    ref = read_pose_file(src)
    path = tmp_path / "q.csv"
    for kind, m in mutations(src.read_bytes(), 5):
        path.write_bytes(m)
        x = outcome(read_pose_file, path)
        if x is None or same(x, ref):
            continue
        assert kind == "cut" and same(x, ref[:len(x)]) and m.endswith(b"\n"), kind   # whole rows only


@pytest.mark.parametrize("suffix", [".npy", ".h5"])
def test_fuzz_pose_binary(tmp_path, suffix):
    src = tmp_path / f"p{suffix}"
    if suffix == ".npy":
        np.save(src, _poses())
    else:
        with h5py.File(src, "w") as f:
            f["poses"] = _poses()
    ref = read_pose_file(src)
    path = tmp_path / f"q{suffix}"
    for kind, m in mutations(src.read_bytes(), 6, binary=True):
        path.write_bytes(m)
        x = outcome(read_pose_file, path)
        assert x is None or same(x, ref), kind


def _leaves(d, prefix=""):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _leaves(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(d, list) and d and all(isinstance(v, dict) for v in d):
        for i, v in enumerate(d):
            yield from _leaves(v, f"{prefix}[{i}]")
    else:
        yield prefix, d


def test_fuzz_config(tmp_path):
    text = TINY.read_text().replace("../data/", str(ROOT / "data") + "/")
    src = tmp_path / "c.yaml"
    src.write_text(text)
    ref = to_dict(load_config(src))
    path = tmp_path / "m.yaml"
    for kind, m in mutations(src.read_bytes(), 7):
        path.write_bytes(m)
        cfg = outcome(load_config, path)
        if cfg is None:
            continue
        got = to_dict(cfg)
        if got == ref:
            continue
        # a valid config other than the intact one: it must hold every value the YAML parser reads
        raw = yaml.safe_load(m.decode("utf-8")) or {}
        for key, value in _leaves(raw):
            node = got
            for part in key.replace("]", "").replace("[", ".").split("."):
                node = node[int(part)] if isinstance(node, list) else node[part]
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                assert node == value or (key != "output" and node == float(value)), (kind, key, value, node)
            elif isinstance(value, str) and key not in ("output",) and not key.endswith(("file", "skeleton")):
                assert node == value, (kind, key, value, node)
        if kind == "flip":
            diff = [k for (k, a), (_, b) in zip(_leaves(got), _leaves(ref)) if a != b]
            assert all(isinstance(dict(_leaves(ref)).get(k), str) for k in diff), (kind, diff)


def test_fuzz_model_h5(tmp_path):
    from fasttrack.models.io import load_model, save_model
    from fasttrack.models.model import MotionModel
    from fasttrack.models.params import init_params
    from fasttrack.models.settings import ModelSettings
    rng = np.random.default_rng(0)
    s = ModelSettings(hidden=4, order=1)
    model = MotionModel(init_params(1, 40, 4, 1, rng, 0.01, 0.0), settings=s)
    src = tmp_path / "m.h5"
    save_model(model, src)
    ref = load_model(src)
    path = tmp_path / "q.h5"
    for kind, m in mutations(src.read_bytes(), 8, binary=True):
        path.write_bytes(m)
        got = outcome(load_model, path)
        assert got is None or all(same(getattr(got.params, k), getattr(ref.params, k))
                                  for k in ("W", "A", "B", "C", "D")), kind
