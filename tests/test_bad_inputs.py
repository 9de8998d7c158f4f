"""Bad inputs through the command line: each a one-line error (exit 2) naming the file or place, no traceback."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import h5py
import numpy as np
import pytest

from fasttrack import checks, cli
from fasttrack.cli import main
from fasttrack.io import host_tag

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "configs" / "tiny.yaml"
CMU = ROOT / "data" / "mocap" / "cmu"
ASF = CMU / "amc" / "35" / "35.asf"
AMC = CMU / "amc" / "35" / "30fps" / "35_01.amc"
BVH = CMU / "bvh" / "07_01.bvh"


def tiny_text(**replace) -> str:
    """configs/tiny.yaml with absolute data paths and the given (old → new) text replacements."""
    text = TINY.read_text().replace("../data/", str(ROOT / "data") + "/")
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    return text


def write_cfg(folder, text, name="c.yaml") -> Path:
    p = Path(folder) / name
    p.write_text(text)
    return p


def fails(argv, capsys, *needles):
    """Run the CLI; assert exit 2, one error line (last on stderr, after any progress lines) naming
    every needle, no traceback."""
    rc = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("fasttrack: error: ")]
    assert len(errors) == 1 and lines[-1] == errors[0], err
    assert "Traceback" not in err
    for n in needles:
        assert str(n) in errors[0], (n, errors[0])
    return errors[0]


# ----------------------------------------------------------------------------------------------
# mocap (a config's test take, through `fasttrack config check`)
# ----------------------------------------------------------------------------------------------

def mocap_fails(tmp_path, capsys, mocap, *needles, skeleton=ASF):
    test = "{file: " + str(mocap) + (", skeleton: " + str(skeleton) if skeleton else "") + ", label: walk}"
    text = tiny_text()
    old = next(ln for ln in text.splitlines() if "35_29.amc" in ln)
    p = write_cfg(tmp_path, text.replace(old, "    - " + test))
    return fails(["config", "check", p], capsys, *needles)


def _amc_lines():
    return AMC.read_text().splitlines(keepends=True)


@pytest.mark.parametrize("cut, needle", [
    ("mid_line", "no line end"),
    ("line_boundary", "has no line for bone"),
    ("after_frame_number", "frame 3 has no line for bone"),
    ("bone_deleted", "frame 2 has no line for bone(s) 'ltibia'"),
])
def test_truncated_amc_refused(tmp_path, capsys, cut, needle):
    lines = _amc_lines()
    start3 = lines.index("3\n")
    if cut == "mid_line":
        text = "".join(lines[:start3 + 5]) + lines[start3 + 5].rstrip("\n")[:-2]     # a number cut short
    elif cut == "line_boundary":
        text = "".join(lines[:start3 + 5])
    elif cut == "after_frame_number":
        text = "".join(lines[:start3 + 1])
    else:
        start2 = lines.index("2\n")
        text = "".join(lines[:start2 + 3] + lines[start2 + 4:])
    f = tmp_path / "35_01.amc"
    f.write_text(text)
    mocap_fails(tmp_path, capsys, f, "35_01.amc: line", needle)


def test_amc_out_of_range_and_out_of_sequence(tmp_path, capsys):
    lines = _amc_lines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith("ltibia"))
    f = tmp_path / "35_01.amc"
    f.write_text("".join(lines[:i] + ["ltibia 1e308\n"] + lines[i + 1:]))
    mocap_fails(tmp_path, capsys, f, f"line {i + 1}", "physical range")
    j = lines.index("3\n")
    f.write_text("".join(lines[:j] + ["4\n"] + lines[j + 1:]))
    mocap_fails(tmp_path, capsys, f, f"line {j + 1}", "frame number 4 out of sequence")


def test_asf_cut_before_hierarchy_end(tmp_path, capsys):
    text = ASF.read_text()
    cut = text.rstrip().rsplit("end", 1)[0]
    (tmp_path / "35.asf").write_text(cut)
    (tmp_path / "35_01.amc").write_text(AMC.read_text())
    mocap_fails(tmp_path, capsys, tmp_path / "35_01.amc", "35.asf", "'end'", skeleton=tmp_path / "35.asf")


def test_bvh_huge_value_and_short_rows(tmp_path, capsys):
    lines = BVH.read_text().splitlines(keepends=True)
    k = next(i for i, ln in enumerate(lines) if ln.startswith("Frame Time")) + 3
    vals = lines[k].split()
    f = tmp_path / "07_01.bvh"
    f.write_text("".join(lines[:k] + [" ".join(vals[:10] + ["1e308"] + vals[11:]) + "\n"] + lines[k + 1:]))
    mocap_fails(tmp_path, capsys, f, f"07_01.bvh: line {k + 1}", "physical range", skeleton=None)
    f.write_text("".join(lines[:k] + [" ".join(vals[:-1]) + "\n"] + lines[k + 1:]))
    mocap_fails(tmp_path, capsys, f, f"line {k + 1}", f"expected {len(vals)} channel values", skeleton=None)
    f.write_text("".join(lines[:-3]))
    mocap_fails(tmp_path, capsys, f, "07_01.bvh", "found", skeleton=None)


# ----------------------------------------------------------------------------------------------
# configs
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("replace, needles", [
    ({"seed: 0": "seed: -1"}, ["seed: -1 is out of range"]),
    ({"image_size: [320, 240]": "image_size: [-320, 240]"}, ["studio.image_size[0]", "-320"]),
    ({"image_size: [320, 240]": "image_size: [0, 0]"}, ["studio.image_size[0]: 0 is out of range"]),
    ({"gibbs_steps: 10": "gibbs_steps: 10\n  tau: .inf"}, ["tracker.tau: expected a finite number"]),
    ({"name: tiny": "name: tiny\nname: other"}, ["line 4: key 'name' given twice (first at line 3)"]),
    ({"particles: 64": "particles: 100000000000"}, ["tracker.particles", "available", "lower tracker.particles"]),
    ({"35_29.amc": "35_99.amc"}, ["35_99.amc", "no such mocap file"]),
])
@pytest.mark.parametrize("command", ["config", "run"])
def test_bad_config_values(tmp_path, capsys, replace, needles, command):
    p = write_cfg(tmp_path, tiny_text(**{"output: ../runs/tiny": f"output: {tmp_path / 'out'}", **replace}))
    argv = ["config", "check", p] if command == "config" else ["run", p]
    fails(argv, capsys, *needles)
    if "35_29.amc" not in replace:          # refused before anything is written
        assert not (tmp_path / "out" / "config.yaml").exists()


def test_track_negative_seed(tmp_path, capsys):
    p = write_cfg(tmp_path, tiny_text())
    fails(["track", p, "--method", "baseline", "--seed", "-3"], capsys, "--seed", "-3")


@pytest.mark.parametrize("command", [["config", "check"], ["run"]])
def test_binary_config(tmp_path, capsys, command):
    p = tmp_path / "b.yaml"
    p.write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff\xfe")
    fails(command + [p], capsys, str(p), "UTF-8")


@pytest.mark.parametrize("key", ["output", "data.cache"])
def test_output_or_cache_is_a_file(tmp_path, capsys, key):
    f = tmp_path / "afile"
    f.write_text("mine")
    text = tiny_text(**({"output: ../runs/tiny": f"output: {f}"} if key == "output" else
                        {"output: ../runs/tiny": f"output: {tmp_path / 'out'}", "  fps: 30\n  train:":
                         f"  fps: 30\n  cache: {f}\n  train:"}))
    p = write_cfg(tmp_path, text)
    for argv in (["config", "check", p], ["run", p], ["render", p]):
        fails(argv, capsys, key, "is a file")
    assert f.read_text() == "mine"


def test_output_dot_would_overwrite_the_config(tmp_path, capsys):
    p = write_cfg(tmp_path, tiny_text(**{"output: ../runs/tiny": "output: ."}), name="config.yaml")
    before = p.read_text()
    fails(["run", p], capsys, "this config itself", "choose another output folder")
    fails(["config", "check", p], capsys, "this config itself")
    assert p.read_text() == before


def test_output_folder_with_a_users_report(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.md").write_text("my notes")
    p = write_cfg(tmp_path, tiny_text(**{"output: ../runs/tiny": f"output: {out}"}))
    fails(["run", p], capsys, "report.md", "would overwrite")
    assert (out / "report.md").read_text() == "my notes"


def test_generate_out_directory(tmp_path, capsys):
    fails(["generate", tmp_path / "model.h5", "--frames", "3", "--out", tmp_path], capsys, "--out", "is a folder")


def test_ctrl_c_during_imports_is_one_line(monkeypatch, capsys):
    def interrupted(name):
        raise KeyboardInterrupt
    monkeypatch.setattr(cli, "_load", interrupted)
    assert main(["run", "x.yaml"]) == 130
    err = capsys.readouterr().err
    assert err == "fasttrack: interrupted\n"


def test_stale_temporaries_removed_on_next_run(tmp_path, capsys):
    out = tmp_path / "out"
    (out / "take" / "video").mkdir(parents=True)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = out / "take" / "video" / f".BW1.{host_tag()}.{dead.pid}.abcd1234.tmp.avi"
    live = out / f".report.{host_tag()}.{os.getpid()}.efgh5678.tmp.md"
    for f in (stale, live):
        f.write_bytes(b"partial")
    p = write_cfg(tmp_path, tiny_text(**{"output: ../runs/tiny": f"output: {out}"}))
    fails(["track", p, "--method", "nosuch"], capsys, "nosuch")
    assert not stale.exists() and live.exists()


def test_divergence_under_run_does_not_advise_resume(tmp_path, monkeypatch):
    from fasttrack.config import load_config
    from fasttrack.models import train as train_mod
    from fasttrack.models.train import DivergenceError
    cfg = load_config(write_cfg(tmp_path, tiny_text()))
    path = tmp_path / "models" / "m.h5"

    def diverge(ms, data, path, **kw):
        ck = train_mod.checkpoint_path(path)
        raise DivergenceError(f"training diverged at epoch 3: the reconstruction error is not finite; lower "
                              f"model.lr: {ck} (continue from it with --resume after lowering the rates)", 3, None)
    monkeypatch.setattr(train_mod, "train_from_data", diverge)
    with pytest.raises(DivergenceError) as e:
        checks.train_for_run(cfg, cfg.model, path)
    assert "--resume" not in str(e.value) and "rerun" in str(e.value)


# ----------------------------------------------------------------------------------------------
# training checkpoints
# ----------------------------------------------------------------------------------------------

def test_train_resume_refuses_changed_settings_and_uses_its_own(tmp_path, capsys):
    from fasttrack.config import load_config, model_config_text
    from fasttrack.models.train import checkpoint_path, train_from_data
    import dataclasses
    out = tmp_path / "out"
    text = tiny_text(**{"output: ../runs/tiny": f"output: {out}", "epochs: 20": "epochs: 3\n  checkpoint_every: 1"})
    p = write_cfg(tmp_path, text)
    cfg = load_config(p)
    model_file = out / "model.h5"
    ms = dataclasses.replace(cfg.model, epochs=2)
    # leaves checkpoint.h5 at epoch 1
    train_from_data(ms, cfg.data, model_file, seed=cfg.seed, config_text=model_config_text(cfg, ms))
    ck = checkpoint_path(model_file)
    assert ck.is_file()
    changed = write_cfg(tmp_path, text.replace("cd_steps: 2", "cd_steps: 3"), name="changed.yaml")
    fails(["train", changed, "--resume", "--quiet"], capsys, str(ck), "model.cd_steps")
    other = write_cfg(tmp_path, text.replace("35_02.amc", "35_03.amc"), name="data.yaml")
    fails(["train", other, "--resume", "--quiet"], capsys, "data.train")
    assert main(["train", str(p), "--resume", "--quiet"]) == 0
    assert model_file.is_file()


def test_run_resumes_or_removes_an_interrupted_training(tmp_path, monkeypatch):
    """train_for_run continues a checkpoint of the same training, removes one of another, and removes
    it once the model is written."""
    import dataclasses
    from fasttrack.config import load_config, model_config_text
    from fasttrack.models import train as train_mod
    cfg = load_config(write_cfg(tmp_path, tiny_text(**{"epochs: 20": "epochs: 3\n  checkpoint_every: 1"})))
    path = tmp_path / "models" / "m.h5"
    ck = train_mod.checkpoint_path(path)
    seen = []
    real = train_mod.train_from_data

    def spy(ms, data, path, **kw):
        seen.append(kw.get("resume"))
        return real(ms, data, path, **kw)

    def interrupted(ms):
        return real(ms, cfg.data, path, seed=cfg.seed, config_text=model_config_text(cfg, ms))
    monkeypatch.setattr(train_mod, "train_from_data", spy)
    interrupted(dataclasses.replace(cfg.model, epochs=2))            # an "interrupted" run: epoch-1 checkpoint
    assert ck.is_file()
    checks.train_for_run(cfg, cfg.model, path)
    assert seen == [True] and not ck.exists()
    interrupted(dataclasses.replace(cfg.model, epochs=2))
    other = dataclasses.replace(cfg.model, cd_steps=3)
    checks.train_for_run(cfg, other, path)
    assert seen == [True, False] and not ck.exists()


# ----------------------------------------------------------------------------------------------
# videos, plates and job files of a finished run
# ----------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def baseline_run(tmp_path_factory):
    """A finished one-method run of tiny (Baseline only, 6 frames, 1 run): no training."""
    folder = tmp_path_factory.mktemp("bad_run")
    text = tiny_text(**{"output: ../runs/tiny": f"output: {folder / 'out'}", "  frames: 8\n": "  frames: 6\n",
                        "runs: 2": "runs: 1", "  - {name: crbm, dynamics: model}\n": ""})
    p = write_cfg(folder, text)
    assert main(["run", str(p)]) == 0
    return p, folder / "out"


def _copy_run(baseline_run, dst):
    p, out = baseline_run
    shutil.copytree(out, dst)
    text = p.read_text().replace(f"output: {out}", f"output: {dst}")
    return write_cfg(dst.parent, text, name=f"{dst.name}.yaml")


def _rewrite_video(path, keep):
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f)
    cap.release()
    h, w = frames[0].shape[:2]
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (w, h), True)
    for f in frames[:keep]:
        vw.write(f)
    vw.release()
    return len(frames)


def test_evaluate_refuses_short_video_before_writing(baseline_run, tmp_path, capsys):
    dst = tmp_path / "ev"
    p = _copy_run(baseline_run, dst)
    for f in ("report.md", "results.h5"):
        (dst / f).unlink()
    n = _rewrite_video(dst / "take" / "video" / "BW2.avi", 3)
    fails(["evaluate", p], capsys, "BW2.avi", "3 readable frames", f"says {n}")
    assert not (dst / "report.md").exists() and not (dst / "results.h5").exists()


def test_evaluate_refuses_corrupt_job_file(baseline_run, tmp_path, capsys):
    dst = tmp_path / "job"
    p = _copy_run(baseline_run, dst)
    job = sorted((dst / "jobs").glob("*.h5"))[0]
    job.write_bytes(job.read_bytes()[:2000])
    (dst / "report.md").unlink()
    fails(["evaluate", p], capsys, job.name, "not a readable job file")
    assert not (dst / "report.md").exists()


def test_short_background_plate_of_a_users_take(baseline_run, tmp_path, capsys):
    p, out = baseline_run
    take = tmp_path / "mytake"
    shutil.copytree(out / "take", take)
    n = _rewrite_video(take / "background" / "BW1.avi", 5)
    text = p.read_text().replace("data:\n", f"data:\n  take: {take}\n", 1).replace(f"output: {out}",
                                                                                   f"output: {tmp_path / 'o'}")
    q = write_cfg(tmp_path, text)
    for argv in (["run", q], ["config", "check", q]):
        fails(argv, capsys, "BW1.avi", "5 readable frames", f"says {n}")
    # the plate reader itself refuses a plate shorter than the take says
    from fasttrack.errors import InputError
    from fasttrack.vision.background import BackgroundModel
    with pytest.raises(InputError, match="5 readable frames but the take says 10"):
        BackgroundModel.from_video(take / "background" / "BW1.avi", frames=10)


def test_config_check_runs_the_resource_and_output_checks_run_makes(baseline_run, capsys):
    p, out = baseline_run
    assert main(["config", "check", str(p)]) == 0
    assert "ok" in capsys.readouterr().out
