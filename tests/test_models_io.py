"""model.h5 / checkpoint.h5 round trips, bad files, and the train / generate commands on synthetic data."""
import h5py
import numpy as np
import pytest

from fasttrack.cli import main as cli_main
from fasttrack.errors import InputError
from fasttrack.models import io as mio, train as tr
from fasttrack.models.io import load_checkpoint, load_model, save_checkpoint, save_model
from fasttrack.models.model import MotionModel
from fasttrack.models.params import NAMES, init_params
from fasttrack.models.settings import ModelSettings
from fasttrack.motion.representation import Normalizer, to_invariant


def small_model(D=40, K=2, H=6, N=2, seed=0):
    rng = np.random.default_rng(seed)
    p = init_params(K, D, H, N, rng, 0.1)
    norm = Normalizer(mean=rng.normal(size=40), std=1 + rng.random(40)) if D == 40 else None
    s = ModelSettings(components=K, hidden=H, order=N, epochs=3, labelled=K == 2)
    return MotionModel(p, settings=s, normalizer=norm, labels=("walk", "jog")[:K] if K == 2 else None,
                       config_text="name: test\n", recon=np.array([3.0, 2.0, 1.5]))


def test_model_round_trip(tmp_path):
    m = small_model()
    path = tmp_path / "model.h5"
    m.save(path)
    back = load_model(path)
    for n in NAMES:
        assert np.array_equal(getattr(m.params, n), getattr(back.params, n))
    assert back.labels == ("walk", "jog") and back.order == 2 and back.components == 2
    assert back.settings == m.settings and back.config_text == "name: test\n"
    assert back.normalizer == m.normalizer
    assert np.array_equal(back.recon, m.recon)
    assert set(back.versions) >= {"fasttrack_version", "numpy_version", "numba_version"}
    h = np.random.default_rng(1).normal(size=(9, 80))
    a, b = m.predict(h, 5, 1.0, np.random.default_rng(2)), back.predict(h, 5, 1.0, np.random.default_rng(2))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    with h5py.File(path) as f:
        assert f.attrs["format"] == mio.FORMAT and int(f.attrs["format_version"]) == mio.FORMAT_VERSION
    assert not [p for p in tmp_path.iterdir() if p.name != "model.h5"]      # no temporary left behind


def test_model_without_normalizer_round_trips(tmp_path):
    m = small_model(D=3, K=1, H=4, N=1)
    save_model(m, tmp_path / "m.h5")
    back = load_model(tmp_path / "m.h5")
    assert back.normalizer is None and back.labels == ("q0",)


def test_bad_files_raise_input_error_naming_the_file(tmp_path):
    good = tmp_path / "good.h5"
    small_model().save(good)
    missing = tmp_path / "none.h5"
    with pytest.raises(InputError, match="none.h5: no such model file"):
        load_model(missing)
    text = tmp_path / "text.h5"
    text.write_text("not hdf5 at all\n")
    with pytest.raises(InputError, match="text.h5: not a readable HDF5 file"):
        load_model(text)
    trunc = tmp_path / "trunc.h5"
    trunc.write_bytes(good.read_bytes()[: good.stat().st_size // 3])
    with pytest.raises(InputError, match="trunc.h5"):
        load_model(trunc)
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f.create_dataset("poses", data=np.zeros((3, 40)))
    with pytest.raises(InputError, match="foreign.h5: not a fasttrack motion model"):
        load_model(foreign)
    old = tmp_path / "old.h5"
    old.write_bytes(good.read_bytes())
    with h5py.File(old, "a") as f:
        f.attrs["format_version"] = 99
    with pytest.raises(InputError, match="old.h5: model format version 99"):
        load_model(old)
    broken = tmp_path / "broken.h5"
    broken.write_bytes(good.read_bytes())
    with h5py.File(broken, "a") as f:
        del f["params"]["B"]
    with pytest.raises(InputError, match="broken.h5: /params"):
        load_model(broken)
    with pytest.raises(InputError, match="good.h5: /state"):
        load_checkpoint(good)                  # a model, not a checkpoint


def test_checkpoint_round_trip_resumes_exactly(tmp_path):
    rng = np.random.default_rng(0)
    H = rng.normal(size=(300, 3))
    X = 0.5 * H + rng.normal(size=(300, 3))
    s = ModelSettings(components=2, hidden=4, cd_steps=2, epochs=4, lr=1e-2, checkpoint_every=2, batch=50)
    ck = tmp_path / "checkpoint.h5"
    full = tr.train(s, X, H, rng=np.random.default_rng(3), checkpoint=lambda m, st: save_checkpoint(ck, m, st))
    model, state = load_checkpoint(ck)
    assert state.epoch == 2 and len(state.recon) == 2 and model.recon.size == 2
    resumed = tr.train(s, X, H, rng=np.random.default_rng(77), state=state)
    for n in NAMES:
        assert np.array_equal(getattr(full.params, n), getattr(resumed.params, n))


# ----------------------------------------------------------------------------------------------
# commands, with the training set replaced by synthetic 40-D data
# ----------------------------------------------------------------------------------------------

def _synthetic_poses(T, rng):
    t = np.arange(T)[:, None]
    poses = 0.05 * np.sin(0.3 * t + rng.random(40)) + 0.01 * rng.normal(size=(T, 40))
    poses[:, 0] = 20.0 * t[:, 0]          # walking forward
    poses[:, 2] = 900.0
    return poses


def _fake_training_data(data, settings):
    from fasttrack.motion.windows import windows
    rng = np.random.default_rng(0)
    inv = [to_invariant(_synthetic_poses(80, rng)) for _ in range(2)]
    norm = Normalizer.fit(inv)
    X, H, si, ti = windows([norm.encode(v) for v in inv], settings.order)
    labels = si.astype(np.int64)
    return X, H, labels, ("walk", "jog"), norm


def _config(tmp_path, **model):
    lines = ["name: t", f"output: {tmp_path / 'out'}", "seed: 4",
             "data:", "  fps: 30", "  train:", "    - {file: fake.amc, label: walk}", "model:"]
    lines += [f"  {k}: {v}" for k, v in model.items()]
    path = tmp_path / "c.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_train_command_writes_model_checkpoint_and_resumes(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(tr, "training_data", _fake_training_data)
    cfg = _config(tmp_path, components=2, labelled="true", hidden=5, cd_steps=2, epochs=4, checkpoint_every=2,
                  lr=0.01, order=2)
    assert cli_main(["train", str(cfg)]) == 0
    out = tmp_path / "out"
    model = load_model(out / "model.h5")
    assert model.labels == ("walk", "jog") and model.order == 2 and model.recon.size == 4
    assert "epochs: 4" in model.config_text and "components: 2" in model.config_text
    _, state = load_checkpoint(out / "checkpoint.h5")
    assert state.epoch == 2
    err = capsys.readouterr().err
    assert "epoch 4/4" in err and "left" in err
    # resume from the epoch-2 checkpoint: the same model as the uninterrupted run
    assert cli_main(["train", str(cfg), "--resume", "--quiet"]) == 0
    again = load_model(out / "model.h5")
    for n in NAMES:
        assert np.array_equal(getattr(again.params, n), getattr(model.params, n))


def test_train_command_reports_divergence(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(tr, "training_data", _fake_training_data)
    cfg = _config(tmp_path, hidden=5, cd_steps=2, epochs=30, lr=1000.0, lr_A=1000.0)
    assert cli_main(["train", str(cfg), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "fasttrack: error: training diverged at epoch" in err and "saved to the checkpoint" in err
    _, state = load_checkpoint(tmp_path / "out" / "checkpoint.h5")
    assert state.params.is_finite()
    assert not (tmp_path / "out" / "model.h5").exists()


def test_train_command_resume_without_checkpoint(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(tr, "training_data", _fake_training_data)
    cfg = _config(tmp_path, hidden=5, epochs=2)
    assert cli_main(["train", str(cfg), "--resume"]) == 2
    assert "no checkpoint to resume from" in capsys.readouterr().err


def test_generate_command(tmp_path, capsys):
    rng = np.random.default_rng(5)
    poses = _synthetic_poses(30, rng)
    inv = to_invariant(poses)
    m = small_model(D=40, K=2, H=6, N=2)
    m.normalizer = Normalizer.fit([inv])
    m.save(tmp_path / "model.h5")
    np.save(tmp_path / "seed.npy", poses)
    out = tmp_path / "gen.h5"
    argv = ["generate", str(tmp_path / "model.h5"), "--frames", "12", "--seed-from", str(tmp_path / "seed.npy"),
            "--start", "5", "--gibbs", "4", "--out", str(out)]
    assert cli_main(argv) == 0
    with h5py.File(out) as f:
        gp = np.array(f["poses"])
        assert gp.shape == (3 + 12, 40) and f["components"].shape == (12,) and int(f.attrs["seed_frames"]) == 3
        z = np.array(f["invariant_z"])
    np.testing.assert_array_equal(gp[:3], poses[5:8])
    np.testing.assert_allclose(to_invariant(gp[2:]), m.normalizer.decode(z), atol=1e-9)
    assert "12 frames generated" in capsys.readouterr().out
    assert cli_main(argv[:-1] + [str(tmp_path / "gen2.h5")]) == 0
    with h5py.File(tmp_path / "gen2.h5") as f:
        assert np.array_equal(np.array(f["poses"]), gp)          # same --seed, same motion
    assert cli_main(["generate", str(tmp_path / "model.h5"), "--frames", "3", "--seed-from",
                     str(tmp_path / "seed.npy"), "--start", "28", "--out", str(out)]) == 2
    assert "needs 3 seed frames" in capsys.readouterr().err


def test_train_and_generate_on_shipped_cmu_takes(tmp_path, capsys):
    """End to end on real mocap: fasttrack train (labelled imCRBM-2) then generate seeded from the stored config."""
    from pathlib import Path
    amc = Path(__file__).resolve().parents[1] / "data" / "mocap" / "cmu" / "amc" / "35"
    take = lambda n, lab, stop="": (f"    - {{file: {amc / '30fps' / (n + '.amc')}, skeleton: {amc / '35.asf'}, "
                                    f"label: {lab}{', stop: ' + stop if stop else ''}}}")
    cfg = tmp_path / "cmu.yaml"
    cfg.write_text("\n".join([
        "name: cmu", f"output: {tmp_path / 'run'}", "data:", "  fps: 30", "  train:",
        take("35_01", "walk", "40"), take("35_17", "jog"), "  test:", take("35_29", "walk", "20"),
        "model:", "  components: 2", "  labelled: true", "  hidden: 8", "  epochs: 2", "  cd_steps: 2",
        "  checkpoint_every: 0", "  gibbs_steps: 5"]) + "\n")
    assert cli_main(["train", str(cfg), "--quiet"]) == 0
    model = load_model(tmp_path / "run" / "model.h5")
    assert model.labels == ("walk", "jog") and model.normalizer is not None and model.dim == 40
    assert not (tmp_path / "run" / "checkpoint.h5").exists()
    out = tmp_path / "gen.h5"
    assert cli_main(["generate", str(tmp_path / "run" / "model.h5"), "--frames", "6", "--out", str(out)]) == 0
    with h5py.File(out) as f:
        poses = np.array(f["poses"])
        assert poses.shape == (2 + 6, 40) and np.all(np.isfinite(poses))
        assert "35_29" in f.attrs["seed_source"]
