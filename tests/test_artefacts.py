"""Cached artefacts are keyed on the content of their inputs, and a damaged one is made again."""
import shutil
from pathlib import Path

import pytest

from fasttrack.config import load_config
from fasttrack.experiment import artefacts, plan, runner

ROOT = Path(__file__).resolve().parents[1]
AMC = ROOT / "data" / "mocap" / "cmu" / "amc" / "35"

CONFIG = """name: cache
output: out
seed: 0
data:
  fps: 30
  train:
    - {file: mocap/35_01.amc, skeleton: mocap/35.asf, label: walk}
  test:
    - {file: mocap/35_29.amc, skeleton: mocap/35.asf, label: walk}
model: {hidden: 8, epochs: 3, cd_steps: 1}
studio: {rig: quad, fps: 30, frames: 5, cameras: [BW1], image_size: [160, 120]}
observe: {scale: 0.5}
tracker: {particles: 16, gibbs_steps: 2, frames: 4}
evaluation: {runs: 1}
methods:
  - {name: crbm, dynamics: model}
"""


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("cache")
    (d / "mocap").mkdir()
    for name in ("35.asf", "30fps/35_01.amc", "30fps/35_02.amc", "30fps/35_29.amc"):
        shutil.copy(AMC / name, d / "mocap" / Path(name).name)
    (d / "cache.yaml").write_text(CONFIG)
    return d


def _prepare(folder) -> list[str]:
    cfg = load_config(folder / "cache.yaml")
    lines = []
    artefacts.prepare(cfg, progress=lines.append)
    return lines


def _has(lines, *words) -> bool:
    return any(all(w in ln for w in words) for ln in lines)


def test_replacing_files_in_place_remakes_what_was_made_from_them(run_folder):
    d = run_folder
    first = _prepare(d)
    assert _has(first, "training") and _has(first, "rendering")
    cfg = load_config(d / "cache.yaml")
    job = plan.plan_jobs(cfg)[0]
    runner.run_job(cfg, job, progress=lambda text: None)
    assert artefacts.job_is_current(cfg, job)
    again = _prepare(d)
    assert not _has(again, "training") and not _has(again, "rendering") and _has(again, "observations", "reusing")
    # the same content written again (a new mtime): the digest is taken again and matches
    (d / "mocap" / "35_01.amc").write_bytes((d / "mocap" / "35_01.amc").read_bytes())
    assert not _has(_prepare(d), "training")
    # training mocap replaced in place: the prior is trained again, the take is kept
    shutil.copy(d / "mocap" / "35_02.amc", d / "mocap" / "35_01.amc")
    lines = _prepare(d)
    assert _has(lines, "model", "35_01.amc changed", "making it again") and _has(lines, "training")
    assert _has(lines, "take", "reusing")
    assert not artefacts.job_is_current(cfg, job)                   # its prior is another one now
    # test mocap replaced in place: the take is rendered again, and its observations computed again
    shutil.copy(d / "mocap" / "35_02.amc", d / "mocap" / "35_29.amc")
    lines = _prepare(d)
    assert _has(lines, "take", "35_29.amc changed") and _has(lines, "rendering")
    assert _has(lines, "observations", "changed since it was made") and not _has(lines, "observations", "reusing")


@pytest.mark.parametrize("victim", ["observations.h5", "take/truth.h5", "model"])
def test_a_truncated_artefact_is_made_again_with_a_one_line_notice(run_folder, victim):
    d = run_folder
    _prepare(d)
    out = d / "out"
    path = next((out / "models").glob("*.h5")) if victim == "model" else out / victim
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    lines = _prepare(d)
    notices = [ln for ln in lines if "cannot be read" in ln]
    assert len(notices) == 1 and path.name in notices[0] and "making it again" in notices[0], lines
    assert "\n" not in notices[0]
    assert not [ln for ln in _prepare(d) if "cannot be read" in ln]          # and it is whole again


def test_a_damaged_job_file_is_run_again(run_folder):
    d = run_folder
    _prepare(d)
    cfg = load_config(d / "cache.yaml")
    job = plan.plan_jobs(cfg)[0]
    path = runner.run_job(cfg, job, progress=lambda text: None)
    path.write_bytes(path.read_bytes()[:200])
    lines = []
    assert not artefacts.job_is_current(cfg, job, lines.append)
    assert len(lines) == 1 and "cannot be read" in lines[0] and "running it again" in lines[0]
    runner.run_job(cfg, job, progress=lines.append)
    assert artefacts.job_is_current(cfg, job)


def test_a_job_made_by_an_earlier_lost_rule_is_rerun_where_the_rule_decides(run_folder, monkeypatch):
    """The lost rule's version is stamped into jobs that re-start (their estimates follow it); a job
    without truth, whose lost frames are the only word on the track, is rerun when made by an
    earlier rule; one with truth keeps its estimates and errors."""
    import h5py
    from fasttrack.tracking import lost
    d = run_folder
    _prepare(d)
    cfg = load_config(d / "cache.yaml")
    job = plan.plan_jobs(cfg)[0]
    path = runner.run_job(cfg, job, progress=lambda text: None)
    with h5py.File(path, "r") as f:
        assert int(f.attrs["lost_rule"]) == lost.LOST_RULE and bool(f.attrs["has_truth"])
    stamp_off = artefacts.job_stamp(cfg, job)
    monkeypatch.setattr(artefacts, "LOST_RULE", lost.LOST_RULE + 1)
    assert artefacts.job_stamp(cfg, job) == stamp_off                 # re-start off: not stamped
    assert artefacts.job_is_current(cfg, job)                         # truth: the errors decide
    on = load_config(d / "cache.yaml", {"tracker": {"lost": {"reinit": True}}})
    s_new = artefacts.job_stamp(on, job)
    monkeypatch.setattr(artefacts, "LOST_RULE", lost.LOST_RULE)
    assert artefacts.job_stamp(on, job) != s_new != stamp_off
    with h5py.File(path, "r+") as f:                                  # as if made without truth by rule 1
        f.attrs["has_truth"] = False
        f.attrs["lost_rule"] = 1
    lines = []
    assert not artefacts.job_is_current(cfg, job, lines.append)
    assert len(lines) == 1 and "earlier rule" in lines[0]
