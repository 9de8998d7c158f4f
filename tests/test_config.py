"""The strict config loader: every error class gives one line naming file, key path and fix; exit code 2."""
import subprocess
import sys
from pathlib import Path

import pytest

from fasttrack.cli import main
from fasttrack.config import dump_config, load_config
from fasttrack.errors import InputError


def write(tmp_path, text, name="x.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, expected", [
    ("tracker:\n  particels: 3\n", "tracker.particels: unknown key (did you mean 'particles'?)"),
    ("tracker:\n  particles: many\n", "tracker.particles: expected an integer, got 'many'"),
    ("tracker:\n  particles: 0\n", "tracker.particles: 0 is out of range; must be >= 1"),
    ("tracker:\n  filter: anealed\n", "tracker.filter: 'anealed' is not allowed; expected one of 'sir', 'annealed' "
                                      "(did you mean 'annealed'?)"),
    ("model:\n  hidden: 1.5\n", "model.hidden: expected an integer, got 1.5"),
    ("model:\n  component_draw: each\n", "model.component_draw: 'each' is not allowed; expected one of 'step', 'once'"),
    ("tracker: 3\n", "tracker: expected a mapping, got 3"),
    ("data:\n  train: [{label: walk}]\n", "data.train[0].file: required key is missing (a path)"),
    ("bogus: 1\n", "bogus: unknown key"),
    ("tracker:\n  init: 5\n", "tracker.init: expected one of 'truth', 'search' or a path, got 5"),
    ("tracker:\n  particles: [1\n", "invalid YAML"),
    ("- 1\n- 2\n", "(top level): expected a mapping of sections"),
])
def test_error_messages_name_file_and_key(tmp_path, text, expected, capsys):
    p = write(tmp_path, text)
    with pytest.raises(InputError) as e:
        load_config(p)
    msg = str(e.value)
    assert msg.startswith(str(p) + ": ")
    assert expected in msg
    assert "\n" not in msg
    assert main(["config", "check", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fasttrack: error: ") and err.count("\n") == 1


def test_missing_file_exit_code(tmp_path, capsys):
    assert main(["config", "check", str(tmp_path / "nope.yaml")]) == 2
    assert "no such config file" in capsys.readouterr().err


def test_paths_resolve_relative_to_config(tmp_path):
    sub = tmp_path / "configs"
    sub.mkdir()
    p = write(sub, "data:\n  train: [{file: ../data/a.bvh, label: walk}]\n")
    cfg = load_config(p)
    assert cfg.data.train[0].file == tmp_path / "data" / "a.bvh"
    assert cfg.data.train[0].label == "walk"


def test_dump_round_trip(tmp_path):
    p = write(tmp_path, "name: t\ntracker:\n  particles: 7\nmodel:\n  hidden: 12\n")
    cfg = load_config(p)
    q = write(tmp_path, dump_config(cfg), "y.yaml")
    cfg2 = load_config(q)
    assert cfg2 == cfg
    assert cfg2.tracker.particles == 7 and cfg2.model.hidden == 12


def test_shipped_configs_validate():
    root = Path(__file__).resolve().parents[1]
    files = sorted((root / "configs").glob("*.yaml"))
    assert files, "configs/ has no YAML files"
    for f in files:
        load_config(f)


def test_console_help_runs():
    r = subprocess.run([sys.executable, "-m", "fasttrack", "--help"], capture_output=True, text=True)
    assert r.returncode == 0
    for cmd in ("run", "train", "render", "track", "evaluate", "bench", "config"):
        assert cmd in r.stdout


def test_init_option_overrides_the_config(tmp_path):
    import argparse
    from fasttrack.commands.common import add_override_arguments, overrides_from
    p = argparse.ArgumentParser()
    add_override_arguments(p)
    assert overrides_from(p.parse_args(["--init", "search"])) == {"tracker": {"init": "search"}}
    o = overrides_from(p.parse_args(["--init", str(tmp_path / "start.npy")]))
    assert o == {"tracker": {"init": str((tmp_path / "start.npy").resolve())}}
    assert overrides_from(p.parse_args([])) == {}


def test_conditions_option_runs_the_config_under_a_preset_in_its_own_folder(tmp_path):
    """``--conditions humaneva``: studio.conditions set, the run folder <output>_humaneva beside the
    config's own, seeded with the priors trained there (never overwriting one it already has)."""
    import argparse
    from fasttrack.commands.common import add_override_arguments, overrides_from
    from fasttrack.config import load_config
    from fasttrack.errors import InputError
    cfg = tmp_path / "cfgs" / "c.yaml"
    cfg.parent.mkdir()
    cfg.write_text("name: c\noutput: ../runs/c\n")
    models = tmp_path / "runs" / "c" / "models"
    models.mkdir(parents=True)
    (models / "abc.h5").write_bytes(b"prior")
    (models / "abc.h5.stamp").write_text("s1")
    (models / "def.h5").write_bytes(b"clean")
    (models / ".abc.host.1.xyz.tmp.h5").write_bytes(b"half")           # a killed writer's temporary
    seeded = tmp_path / "runs" / "c_humaneva" / "models"
    seeded.mkdir(parents=True)
    (seeded / "def.h5").write_bytes(b"kept")
    p = argparse.ArgumentParser()
    p.add_argument("config")
    add_override_arguments(p)
    o = overrides_from(p.parse_args([str(cfg), "--conditions", "humaneva"]))
    assert o == {"studio": {"conditions": "humaneva"}, "output": str((tmp_path / "runs" / "c_humaneva").resolve())}
    assert (seeded / "abc.h5").read_bytes() == b"prior" and (seeded / "abc.h5.stamp").read_text() == "s1"
    assert (seeded / "def.h5").read_bytes() == b"kept"
    assert not (seeded / ".abc.host.1.xyz.tmp.h5").exists()
    c = load_config(cfg, o)
    assert c.studio.conditions == "humaneva" and c.output == (tmp_path / "runs" / "c_humaneva").resolve()
    # --output wins; nothing is copied there
    o2 = overrides_from(p.parse_args([str(cfg), "--conditions", "humaneva", "--output", str(tmp_path / "elsewhere")]))
    assert o2["output"] == str((tmp_path / "elsewhere").resolve()) and not (tmp_path / "elsewhere").exists()
    with pytest.raises(InputError, match=r"--conditions 'foggy': not a capture-conditions preset; use one of clean, humaneva"):
        overrides_from(p.parse_args([str(cfg), "--conditions", "foggy"]))
