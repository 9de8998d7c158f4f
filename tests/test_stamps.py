"""Artefact stamps: what changes a stamp and what must not."""
import dataclasses
import hashlib
import json
from pathlib import Path

from fasttrack.config import load_config, to_dict
from fasttrack.tracking.runner import Job, job_stamp
from fasttrack.tracking.stamps import stamp, stamped_dict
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
