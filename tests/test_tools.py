"""The study scripts of tools/: every name they use resolves, and the robustness summary reads a run."""
from __future__ import annotations

import ast
import builtins
import importlib.util
import json
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

TOOLS = sorted((Path(__file__).resolve().parents[1] / "tools").glob("*.py"))


def _free_names(tree: ast.Module) -> set[str]:
    """Names loaded somewhere in the module that no import, def, class, assignment or argument binds."""
    bound = set(dir(builtins))
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            bound |= {(a.asname or a.name).split(".")[0] for a in node.names}
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            bound.add(node.name)
        elif isinstance(node, ast.arg):
            bound.add(node.arg)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, (ast.Store, ast.Del)):
            bound.add(node.id)
        elif isinstance(node, ast.ExceptHandler) and node.name:
            bound.add(node.name)
        elif isinstance(node, ast.alias):
            pass
    used = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load)}
    return used - bound - {"__file__", "__name__", "__doc__"}


def load_tool(name: str):
    """The module of ``tools/<name>.py`` (tools are scripts, not a package), registered as ``<name>_tool``."""
    spec = importlib.util.spec_from_file_location(f"{name}_tool", TOOLS[0].parent / f"{name}.py")
    tool = importlib.util.module_from_spec(spec)
    sys.modules[f"{name}_tool"] = tool
    spec.loader.exec_module(tool)
    return tool


@pytest.mark.parametrize("path", TOOLS, ids=[p.name for p in TOOLS])
def test_every_name_a_tool_uses_is_bound(path):
    assert _free_names(ast.parse(path.read_text(), str(path))) == set()


def test_the_free_name_check_catches_a_missing_import():
    assert _free_names(ast.parse("import numpy as np\ndef f(e):\n    return lost_frame(np.asarray(e))\n")) == \
        {"lost_frame"}


def test_robustness_summary_counts_errors_and_lost_runs(tmp_path):
    tool = load_tool("robustness")
    good = np.full(30, 20.0)
    bad = np.concatenate([np.full(5, 20.0), np.full(25, 400.0)])       # above 200 mm from frame 5
    with h5py.File(tmp_path / "results.h5", "w") as f:
        for i, (m, e) in enumerate((("crbm", good), ("crbm", bad), ("baseline", good))):
            g = f.create_group(f"job{i}")
            g.attrs["method"] = m
            g["errors"] = e
    (tmp_path / "take").mkdir()
    (tmp_path / "take" / "rig.json").write_text(json.dumps({"take": {"conditions": {"psnr": 36.0}}}))
    out = tool.summarise(tmp_path)
    assert out["methods"]["crbm"]["errors"] == [20.0, pytest.approx((5 * 20 + 25 * 400) / 30)]
    assert out["methods"]["crbm"]["lost"][0] is None and out["methods"]["crbm"]["lost"][1] == 5
    assert out["methods"]["baseline"]["lost"] == [None]
    assert out["take"] == {"psnr": 36.0}


def test_wrong_start_moves_and_turns_the_start_and_finds_the_recovery():
    tool = load_tool("wrong_start")
    from fasttrack.body.kinematics import pose_markers
    from fasttrack.body.model import body_from_lengths, rest_pose
    body = body_from_lengths(1750.0)
    poses = np.tile(rest_pose(body), (30, 1))
    poses[:, 0] += 20.0 * np.arange(30)                                # walking along +x
    x = tool.wrong_poses(poses, 400.0, 180.0)
    assert x.shape == (2, 40)
    np.testing.assert_allclose(x[:, :2] - poses[:2, :2], [[0.0, 400.0], [0.0, 400.0]], atol=1e-9)   # to the left
    m, m0 = pose_markers(x[:1], body)[0], pose_markers(poses[:1], body)[0]
    c = m0[0]                                                          # the pelvis marker: the root
    turned = 2.0 * c - m0                                              # 180° about the vertical through the root
    turned[:, 2] = m0[:, 2]
    turned[:, 1] += 400.0
    np.testing.assert_allclose(m, turned, atol=1e-6)
    e = np.array([300.0, 200.0, 70.0, 90.0, 60.0, 50.0, 40.0])
    assert tool.recovery(e, 80.0) == 4 and tool.recovery(e, 80.0, hold=3) == 4
    assert tool.recovery(e, 80.0, hold=4) is None and tool.recovery(e, 30.0) is None
    assert tool.recovery(np.full(5, 10.0), 80.0, hold=5) == 0


def test_wrong_start_swaps_the_legs_mirrored_and_offsets_the_joints_only():
    tool = load_tool("wrong_start")
    from fasttrack.body.kinematics import pose_markers
    from fasttrack.body.model import DOF, DOF_INDEX, MARKER_INDEX, body_from_lengths, rest_pose
    body = body_from_lengths(1750.0)
    x = np.tile(rest_pose(body), (2, 1))
    x[:, :3] = [[100.0, -50.0, 950.0], [110.0, -50.0, 950.0]]        # yaw 0: the body's x-z plane is y = -50
    for name, v in (("l_hip_y", -0.6), ("l_hip_x", 0.2), ("l_hip_z", 0.1), ("l_knee_y", 0.9), ("l_knee_z", 0.05),
                    ("l_ankle_y", 0.2), ("r_hip_y", 0.3), ("r_knee_y", 0.1), ("l_shoulder_y", 0.4),
                    ("abdomen_x", 0.1)):
        x[:, DOF_INDEX[name]] = v
    s = tool.swap_limbs(x, "legs")
    np.testing.assert_array_equal(s[:, :6], x[:, :6])                 # the root kept
    assert s[0, DOF_INDEX["r_hip_y"]] == -0.6 and s[0, DOF_INDEX["r_hip_x"]] == -0.2
    assert s[0, DOF_INDEX["l_hip_y"]] == 0.3 and s[0, DOF_INDEX["l_shoulder_y"]] == 0.4   # the arms kept
    np.testing.assert_allclose(tool.swap_limbs(s, "legs"), x)
    m, ms = pose_markers(x, body), pose_markers(s, body)
    mirror = np.array([1.0, -1.0, 1.0])
    for side, other in (("l", "r"), ("r", "l")):
        for joint in ("knee", "ankle"):
            a, b = MARKER_INDEX[f"{side}_{joint}"], MARKER_INDEX[f"{other}_{joint}"]
            np.testing.assert_allclose((ms[:, a] - [0.0, -50.0, 0.0]) * mirror, m[:, b] - [0.0, -50.0, 0.0],
                                       atol=1e-6)
    np.testing.assert_allclose(ms[:, MARKER_INDEX["l_wrist"]], m[:, MARKER_INDEX["l_wrist"]], atol=1e-9)
    a = tool.swap_limbs(x, "limbs")
    assert a[0, DOF_INDEX["r_shoulder_y"]] == 0.4 and a[0, DOF_INDEX["r_hip_y"]] == -0.6
    assert a[0, DOF_INDEX["abdomen_x"]] == 0.1                        # the trunk kept
    o = tool.offset_joints(x, 10.0, seed=3)
    np.testing.assert_array_equal(o[:, :6], x[:, :6])
    d = o[:, 6:] - x[:, 6:]
    np.testing.assert_allclose(d[0], d[1])                             # one offset for both rows
    lo, hi = np.array([q.lower for q in DOF[6:]]), np.array([q.upper for q in DOF[6:]])
    assert np.all(o[:, 6:] >= lo) and np.all(o[:, 6:] <= hi)
    free = (x[0, 6:] - np.radians(10) > lo) & (x[0, 6:] + np.radians(10) < hi)
    np.testing.assert_allclose(np.abs(d[0, free]), np.radians(10.0))
    np.testing.assert_array_equal(tool.offset_joints(x, 10.0, seed=3), o)
    assert not np.array_equal(tool.offset_joints(x, 10.0, seed=4), o)


def _robustness_tool():
    tool = load_tool("robustness")
    return tool


def test_robustness_sets_config_keys_and_copies_only_priors_of_the_same_stamp(tmp_path):
    tool = _robustness_tool()
    sets = {"data.fps": 30, "tracker.diffusion.position": 30.0}
    assert tool.level_overrides("studio.fps", 30, {}, sets) == \
        {"studio": {"fps": 30}, "data": {"fps": 30}, "tracker": {"diffusion": {"position": 30.0}}}
    assert tool.level_overrides("studio.image_size", [320, 240], {"grey": True}, {}) == \
        {"studio": {"image_size": [320, 240], "degrade": {"grey": True}}}
    assert tool.level_overrides("noise_sigma", 10.0, {}, {"observe.scale": 1.0}) == \
        {"studio": {"degrade": {"noise_sigma": 10.0}}, "observe": {"scale": 1.0}}
    assert tool.folder_name("studio.image_size", [320, 240], {}) == "studio.image_size_320-240"
    assert tool.series_key("studio.fps", sets) == "studio.fps[data.fps=30,tracker.diffusion.position=30.0]"
    assert tool.level_name(30) == "30" and tool.level_name([160, 120]) == "160,120"
    # the priors a level's config trains: the clean config's, another set once data.fps changes
    from fasttrack.config import load_config
    cfg = Path(__file__).resolve().parents[1] / "configs" / "robustness_walk.yaml"
    clean = tool.prior_names(load_config(cfg))
    assert len(clean) == 2 and tool.prior_names(load_config(cfg, {"studio": {"image_size": [320, 240]}})) == clean
    assert tool.prior_names(load_config(cfg, {"data": {"fps": 30}})).isdisjoint(clean)
    src, dst = tmp_path / "clean", tmp_path / "level"
    (src / "models").mkdir(parents=True)
    for n in ("a.h5", "a.h5.stamp", "b.h5", "b.h5.stamp"):
        (src / "models" / n).write_text(n)
    assert tool.copy_priors(src, dst, {"a.h5", "a.h5.stamp"}) == ["a.h5", "a.h5.stamp"]
    assert sorted(p.name for p in (dst / "models").iterdir()) == ["a.h5", "a.h5.stamp"]
    assert tool.copy_priors(src, tmp_path / "none", set()) == [] and not (tmp_path / "none").exists()


def test_robustness_summary_records_the_rig_and_the_foreground(tmp_path):
    tool = _robustness_tool()
    with h5py.File(tmp_path / "results.h5", "w") as f:
        g = f.create_group("job0")
        g.attrs["method"] = "crbm"
        g["errors"] = np.full(4, 20.0)
    fg = np.zeros((2, 2, 6, 8), np.uint8)
    fg[0, 0, :2, :3] = 1                       # 6 px, then 2 + 4 px: 12 px over 2 frames x 2 cameras
    fg[1, 0, 0, :2] = 1
    fg[1, 1, 1, :4] = 1
    with h5py.File(tmp_path / "observations.h5", "w") as f:
        f["fg"] = fg
    (tmp_path / "take").mkdir()
    (tmp_path / "take" / "rig.json").write_text(json.dumps(
        {"fps": 30.0, "width": 16, "height": 12,
         "take": {"frames": 2, "actor_pixels_mean_fraction": {"BW1": 0.25}}}))
    t = tool.summarise(tmp_path)["take"]
    assert t["camera_size"] == [16, 12] and t["fps"] == 30.0 and t["frames"] == 2
    assert t["actor_px"] == {"BW1": 48.0}
    assert t["foreground_px"] == 3.0 and t["observation_size"] == [8, 6]
