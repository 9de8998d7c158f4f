"""``model.h5`` and ``checkpoint.h5``: the HDF5 files of trained and half-trained motion models.

Layout (format ``fasttrack-motion-model``, version :data:`FORMAT_VERSION`)::

    /                 attrs: format, format_version, kind ("model" | "checkpoint"), components K,
                             dim D, hidden H, order N (informative; the shapes rule), labels (JSON),
                             settings (JSON of ModelSettings), config (resolved YAML text),
                             fasttrack_version, numpy_version, numba_version, h5py_version, created
    /params/{W,A,B,C,Dh}      float64 (shapes in fasttrack.models.params)
    /normalizer/{mean,std}    (D,) z-scoring of the invariant frames (absent for array-trained models)
    /training/recon           (epochs,) mean reconstruction error per epoch
    /state/velocity/{W,...}   checkpoints only: momentum buffers; attrs epoch, seconds, rng_state (JSON)

Files are written to a temporary name and renamed (fasttrack.io.atomic_path). Reading checks the
format and version and turns any foreign, truncated or incomplete file into an InputError naming it.
"""
from __future__ import annotations

import datetime
import json
from pathlib import Path

import h5py
import numba
import numpy as np

from .. import __version__
from ..schema import from_dict, to_dict
from ..errors import FasttrackError, InputError
from ..io import atomic_path
from ..motion.representation import Normalizer
from .params import NAMES, Params, TrainState
from .settings import ModelSettings

FORMAT = "fasttrack-motion-model"
FORMAT_VERSION = 1


def _versions() -> dict:
    return {"fasttrack_version": __version__, "numpy_version": np.__version__,
            "numba_version": numba.__version__, "h5py_version": h5py.__version__}


def _write(path, model, kind: str, state=None) -> None:
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = FORMAT
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["kind"] = kind
            for name, value in (("components", model.components), ("dim", model.dim), ("hidden", model.hidden),
                                ("order", model.order)):
                f.attrs[name] = int(value)
            f.attrs["labels"] = json.dumps(list(model.labels))
            f.attrs["settings"] = json.dumps(to_dict(model.settings))
            f.attrs["config"] = model.config_text or ""
            f.attrs["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
            for k, v in _versions().items():
                f.attrs[k] = v
            g = f.create_group("params")
            for n, a in model.params.arrays().items():
                g.create_dataset(n, data=a)
            if model.normalizer is not None:
                g = f.create_group("normalizer")
                g.create_dataset("mean", data=np.asarray(model.normalizer.mean, dtype=np.float64))
                g.create_dataset("std", data=np.asarray(model.normalizer.std, dtype=np.float64))
            f.create_group("training").create_dataset("recon", data=np.asarray(model.recon, dtype=np.float64))
            if state is not None:
                g = f.create_group("state")
                g.attrs["epoch"] = int(state.epoch)
                g.attrs["seconds"] = float(state.seconds)
                g.attrs["rng_state"] = json.dumps(state.rng_state)
                v = g.create_group("velocity")
                for n, a in state.velocity.arrays().items():
                    v.create_dataset(n, data=a)


def save_model(model, path) -> None:
    """Write ``model`` to ``path`` (HDF5, atomically)."""
    _write(path, model, "model")


def save_checkpoint(path, model, state) -> None:
    """Write a resumable checkpoint: the model of ``state`` plus momentum, epoch and generator state."""
    _write(path, model, "checkpoint", state)


def _read(path, want_state: bool):
    # start-up: the model classes load with the first model read
    from .model import MotionModel
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such model file (train one with `fasttrack train CONFIG`)")
    try:
        f = h5py.File(path, "r")
    except OSError:
        raise InputError(f"{path}: not a readable HDF5 file (truncated or not a fasttrack model); "
                         f"retrain it or give the model.h5 written by `fasttrack train`") from None
    try:
        with f:
            fmt = f.attrs.get("format")
            if isinstance(fmt, bytes):
                fmt = fmt.decode()
            if fmt != FORMAT:
                raise InputError(f"{path}: not a fasttrack motion model (format attribute {fmt!r}, expected "
                                 f"{FORMAT!r}); give the model.h5 written by `fasttrack train`")
            ver = int(f.attrs.get("format_version", -1))
            if ver != FORMAT_VERSION:
                raise InputError(f"{path}: model format version {ver}, but this fasttrack reads version "
                                 f"{FORMAT_VERSION}; retrain the model with this version")
            where = "/params"
            params = Params(**{n: np.array(f["params"][n]) for n in NAMES})
            where = "attribute settings"
            settings = from_dict(ModelSettings, json.loads(f.attrs["settings"]), file=str(path),
                                 keypath="settings")
            where = "attribute labels"
            labels = tuple(json.loads(f.attrs["labels"]))
            normalizer = None
            if "normalizer" in f:
                where = "/normalizer"
                normalizer = Normalizer(mean=np.array(f["normalizer"]["mean"]), std=np.array(f["normalizer"]["std"]))
            where = "/training/recon"
            recon = np.array(f["training"]["recon"])
            versions = {k: str(f.attrs[k]) for k in _versions() if k in f.attrs}
            config_text = str(f.attrs.get("config", ""))
            model = MotionModel(params, settings=settings, normalizer=normalizer, labels=labels,
                                config_text=config_text, recon=recon, versions=versions)
            state = None
            if want_state:
                where = "/state"
                g = f["state"]
                velocity = Params(**{n: np.array(g["velocity"][n]) for n in NAMES})
                state = TrainState(params=params.copy(), velocity=velocity, epoch=int(g.attrs["epoch"]),
                                   recon=list(recon), rng_state=json.loads(g.attrs["rng_state"]),
                                   seconds=float(g.attrs["seconds"]))
            return model, state
    except FasttrackError:
        raise
    except (KeyError, ValueError, TypeError, OSError, json.JSONDecodeError) as e:
        raise InputError(f"{path}: {where}: unreadable or missing ({type(e).__name__}: "
                         f"{str(e).splitlines()[0] if str(e) else ''}); the file is incomplete or foreign, "
                         f"retrain the model") from None


def load_model(path):
    """Read a :class:`~fasttrack.models.model.MotionModel` (model.h5 or a checkpoint)."""
    return _read(path, False)[0]


def load_checkpoint(path):
    """(model, TrainState) of a checkpoint written by :func:`save_checkpoint`."""
    return _read(path, True)
