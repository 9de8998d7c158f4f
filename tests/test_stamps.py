"""Artefact stamps: what changes a stamp and what must not."""
import dataclasses
import hashlib
import json
from pathlib import Path

from fasttrack.config import load_config
from fasttrack.schema import to_dict
from fasttrack.experiment.artefacts import job_stamp, method_models, stamp, stamped_dict
from fasttrack.experiment.plan import Job, method_by_name
from fasttrack.experiment.runner import make_dynamics
from fasttrack.vision.settings import LikelihoodSettings

TINY = Path(__file__).resolve().parent.parent / "configs" / "tiny.yaml"


def test_later_settings_are_left_out_at_their_defaults():
    st = LikelihoodSettings()
    old = {k: v for k, v in to_dict(st).items() if k not in ("small_cone_px", "small_cone_samples")}
    want = hashlib.sha1(json.dumps([old], sort_keys=True, default=str).encode()).hexdigest()[:12]
    assert stamp(st) == want                                   # the stamp of the settings before the fields existed
    assert "small_cone_px" not in stamped_dict(st)
    on = dataclasses.replace(st, small_cone_px=3.0)
    assert stamped_dict(on)["small_cone_px"] == 3.0
    assert stamp(on) != want
    assert stamp(dataclasses.replace(st, small_cone_samples=5)) != want
    assert stamp(dataclasses.replace(st, sigma=0.3)) != want


def test_selecting_methods_does_not_change_job_stamps():
    full = load_config(TINY)
    part = load_config(TINY, {"tracker": {"methods": ["crbm"]}})
    job = Job("crbm", 0, ("BW1",))
    assert job_stamp(part, job) == job_stamp(full, job)
    other = load_config(TINY, {"tracker": {"particles": 17}})
    assert job_stamp(other, job) != job_stamp(full, job)
    assert job_stamp(full, Job("crbm", 1, ("BW1",))) != job_stamp(full, job)


def test_prediction_precision_shares_the_prior_but_not_the_jobs(tmp_path):
    import numpy as np
    from fasttrack.models.io import save_model
    from fasttrack.models.model import MotionModel
    from fasttrack.models.params import init_params
    from fasttrack.models.settings import ModelSettings
    from fasttrack.motion.representation import Normalizer
    f32 = load_config(TINY, {"model": {"precision": "float32"}})
    f64 = load_config(TINY, {"model": {"precision": "float64"}})
    method = method_by_name(f32, "crbm")
    assert method_models(f32, method)[0] == method_models(f64, method)[0]       # one trained prior
    job = Job("crbm", 0, ("BW1",))
    assert job_stamp(f32, job) != job_stamp(f64, job)                           # different tracks
    # the stored prior's own precision does not decide: the config's does
    params = init_params(1, 40, 8, 1, np.random.default_rng(0))
    path = tmp_path / "prior.h5"
    save_model(MotionModel(params, settings=ModelSettings(hidden=8, precision="float64"),
                           normalizer=Normalizer(np.zeros(40), np.ones(40))), path)
    for cfg, want in ((f32, "float32"), (f64, "float64")):
        dyn = make_dynamics(cfg, method, (path, None))
        assert dyn.model.settings.precision == want
