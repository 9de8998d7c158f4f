"""model.recipe: the paper's defaults pinned, Taylor's preset resolved, explicit keys and method overrides."""
from pathlib import Path

import numpy as np
import pytest

from fasttrack.schema import from_dict
from fasttrack.errors import InputError
from fasttrack.models.params import init_params
from fasttrack.models.settings import RECIPES, ModelSettings

#: the paper's values (CVPR 2010 §6, Appendix) — the defaults
PAPER = dict(hidden=100, order=1, cd_steps=10, epochs=5000, batch=100, lr=1e-3, lr_A=1e-5, momentum=0.9,
             tau=100.0, weight_decay=0.0, warmup_epochs=0, history_noise=0.0, init_scale=0.01,
             bias_init_scale=0.0, tau_test=1.0, gibbs_steps=100, start_noise=0.0, final_mean_field=False)
#: Taylor's released code (mixgaussiancrbm*.m, genmix.m)
TAYLOR = dict(PAPER, history_noise=1.0, weight_decay=2e-4, warmup_epochs=5, bias_init_scale=0.01,
              gibbs_steps=30, start_noise=0.01, final_mean_field=True)


def test_defaults_are_the_paper():
    s = ModelSettings()
    assert s.recipe == "paper"
    for k, v in PAPER.items():
        assert getattr(s, k) == v, k


def test_taylor_recipe_resolves_to_taylors_code():
    s = from_dict(ModelSettings, {"recipe": "taylor"})
    for k, v in TAYLOR.items():
        assert getattr(s, k) == v, k
    assert ModelSettings.from_recipe("taylor") == s


def test_explicit_keys_override_the_recipe():
    s = from_dict(ModelSettings, {"recipe": "taylor", "history_noise": 0, "epochs": 500})
    assert s.history_noise == 0 and s.epochs == 500 and s.weight_decay == 2e-4
    assert s.given() == {"recipe": "taylor", "history_noise": 0, "epochs": 500}


def test_method_override_keeps_recipe_semantics():
    """A method's overrides merged into the root's *given* keys, then resolved again."""
    root = from_dict(ModelSettings, {"recipe": "taylor", "epochs": 500})
    m = from_dict(ModelSettings, {**root.given(), "components": 2})
    assert m.components == 2 and m.epochs == 500 and m.warmup_epochs == 5
    paper_root = from_dict(ModelSettings, {"epochs": 500})
    m2 = from_dict(ModelSettings, {**paper_root.given(), "recipe": "taylor"})
    assert m2.weight_decay == 2e-4 and m2.epochs == 500
    back = from_dict(ModelSettings, {**root.given(), "recipe": "paper"})
    assert back.weight_decay == 0.0 and back.epochs == 500


def test_given_of_a_plain_object_is_its_difference_from_the_recipe():
    s = ModelSettings(epochs=200, weight_decay=1e-4)
    assert s.given() == {"recipe": "paper", "epochs": 200, "weight_decay": 1e-4}


def test_unknown_recipe_is_refused():
    with pytest.raises(InputError, match="recipe"):
        from_dict(ModelSettings, {"recipe": "tayler"}, file="c.yaml", keypath="model")
    with pytest.raises(ValueError, match="unknown recipe"):
        ModelSettings.from_recipe("nope")


def test_recipe_table_keys_are_settings():
    fields = set(ModelSettings.__dataclass_fields__)
    for name, preset in RECIPES.items():
        assert set(preset) <= fields, name


def test_bias_init():
    """bias_scale 0 leaves W, A, B as before (same draws) and the biases 0; > 0 draws them after."""
    a = init_params(2, 5, 4, 1, np.random.default_rng(3), 0.01)
    b = init_params(2, 5, 4, 1, np.random.default_rng(3), 0.01, 0.0)
    c = init_params(2, 5, 4, 1, np.random.default_rng(3), 0.01, 0.01)
    for name in ("W", "A", "B"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        np.testing.assert_array_equal(getattr(a, name), getattr(c, name))
    assert not a.C.any() and not a.Dh.any()
    assert c.C.shape == (2, 5) and c.Dh.shape == (2, 4)
    assert 0.003 < c.C.std() < 0.03 and 0.003 < c.Dh.std() < 0.03


def test_config_show_prints_every_model_methods_resolved_recipe(tmp_path, capsys):
    import yaml
    from fasttrack import cli
    root = Path(__file__).resolve().parents[1]
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({
        "name": "c", "output": str(tmp_path / "out"),
        "data": {"fps": 30, "train": [{"file": str(root / "data/mocap/cmu/amc/35/30fps/35_01.amc"),
                                       "skeleton": str(root / "data/mocap/cmu/amc/35/35.asf")}]},
        "model": {"epochs": 500},
        "methods": [{"name": "b", "dynamics": "baseline"},
                    {"name": "t", "dynamics": "model", "model": {"recipe": "taylor"}, "tau": 100.0,
                     "tempered": 0.1}]}))
    assert cli.main(["config", "show", str(cfg)]) == 0
    text = capsys.readouterr().out
    shown = yaml.safe_load(text.split("resolved_models:", 1)[1].replace("\n  ", "\n"))
    t = shown["t"]
    assert "b" not in shown
    for k, v in TAYLOR.items():
        assert t[k] == (500 if k == "epochs" else v), k          # the config's own epochs win
    assert t["tracking"] == {"gibbs_steps": 100, "tau": 100.0, "fallback": 0.0, "tempered": 0.1,
                             "tempered_tau": 100.0}


def test_a_bad_tempered_share_is_a_one_line_error(tmp_path):
    import yaml
    from fasttrack.config import load_config
    from fasttrack.errors import InputError
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({"name": "c", "output": str(tmp_path / "out"),
                                   "methods": [{"name": "t", "dynamics": "model", "tempered": 1.5}]}))
    with pytest.raises(InputError, match=r"c\.yaml: methods.*tempered must lie in \[0, 1\]"):
        load_config(cfg)
