"""--map on the commands that read mocap: every entry of the config without a skeleton_map gets it."""
from pathlib import Path
from types import SimpleNamespace

import yaml

from fasttrack.commands.common import data_with_map, overrides_from
from fasttrack.config import load_config

ROOT = Path(__file__).resolve().parents[1]


def write_config(tmp_path, own_map):
    amc = str(ROOT / "data/mocap/cmu/amc/35/30fps")
    asf = str(ROOT / "data/mocap/cmu/amc/35/35.asf")
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({
        "name": "c", "output": str(tmp_path / "out"),
        "data": {"fps": 30,
                 "train": [{"file": f"{amc}/35_01.amc", "skeleton": asf},
                           {"file": f"{amc}/35_02.amc", "skeleton": asf, "skeleton_map": str(own_map)}],
                 "test": [{"file": f"{amc}/35_29.amc", "skeleton": asf}],
                 "join": [{"name": "j", "parts": [{"file": f"{amc}/35_29.amc", "skeleton": asf},
                                                  {"file": f"{amc}/35_18.amc", "skeleton": asf}]}]}}))
    return cfg


def test_map_is_set_on_every_entry_that_names_none(tmp_path):
    own = tmp_path / "own.yaml"
    own.write_text((ROOT / "fasttrack/motion/maps/cmu.yaml").read_text())
    user = tmp_path / "user.yaml"
    user.write_text((ROOT / "fasttrack/motion/maps/cmu.yaml").read_text())
    cfg_path = write_config(tmp_path, own)
    o = overrides_from(SimpleNamespace(config=str(cfg_path), map=str(user)))
    cfg = load_config(cfg_path, o)
    train = cfg.data.train
    assert Path(train[0].skeleton_map) == user.resolve()
    assert Path(train[1].skeleton_map) == own.resolve()           # an entry's own map is kept
    assert Path(cfg.data.test[0].skeleton_map) == user.resolve()
    assert all(Path(p.skeleton_map) == user.resolve() for p in cfg.data.join[0].parts)
    assert load_config(cfg_path).data.train[0].skeleton_map is None    # without --map: as written


def test_data_with_map_leaves_other_keys_alone(tmp_path):
    cfg_path = write_config(tmp_path, tmp_path / "own.yaml")
    d = data_with_map(cfg_path, "game22")
    assert set(d) == {"train", "test", "join"}
    assert d["train"][0]["skeleton_map"] == "game22" and d["join"][0]["name"] == "j"
    assert "fps" not in d                                          # merged into the config's data section


def test_config_check_opens_the_skeleton_maps(tmp_path, capsys):
    from fasttrack import cli
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: broken\npoints:\n  pelvis: nosuchjoint\n")
    cfg_path = write_config(tmp_path, bad)
    assert cli.main(["config", "check", str(cfg_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.yaml" in err[0] and "Traceback" not in err[0]
    (tmp_path / "c2.yaml").write_text(cfg_path.read_text().replace(str(bad), str(tmp_path / "none.yaml")))
    assert cli.main(["config", "check", str(tmp_path / "c2.yaml")]) == 2
    assert "no such skeleton map" in capsys.readouterr().err
