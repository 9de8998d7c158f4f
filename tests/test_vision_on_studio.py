"""The observation side on rendered studio video: background subtraction vs the true actor masks,
and the likelihood of the true pose against perturbed poses, on a tiny rendered take."""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from fasttrack.body.kinematics import cones, forward_kinematics, validity
from fasttrack.body.model import DOF_INDEX
from fasttrack.config import load_config
from fasttrack.studio.take import render_take
from fasttrack.take import read_take
from fasttrack.vision.likelihood import log_likelihood
from fasttrack.vision.observe import background_models, observe_frame

ROOT = Path(__file__).resolve().parents[1]
#: stated IoU of background subtraction against the rendered actor masks (full resolution)
MIN_IOU = 0.8


@pytest.fixture(scope="module")
def take(tmp_path_factory):
    out = tmp_path_factory.mktemp("studio_take")
    cfg = load_config(ROOT / "configs" / "tiny.yaml", {"output": str(out)})
    cfg = dataclasses.replace(cfg, studio=dataclasses.replace(cfg.studio, save_masks=True, frames=4,
                                                              image_size=(640, 480)))
    render_take(cfg.studio, cfg.data, out / "take", name=cfg.name)
    return cfg, read_take(out / "take", need_truth=True)


def frame_observation(cfg, tk, t, return_full=False):
    cams = list(tk.cameras)
    models = background_models([tk.plates[c.name] for c in cams], cams, cfg.observe)
    images = [tk.read_video(c.name)[t] for c in cams]
    return observe_frame(images, models, cams, cfg.observe, return_full=return_full)


def test_background_subtraction_recovers_the_rendered_actor(take):
    cfg, tk = take
    obs, full = frame_observation(cfg, tk, 2, return_full=True)
    for c, fg in zip(tk.cameras, full):
        truth = tk.read_masks(c.name)[2] > 0
        seen = fg > 0
        iou = (truth & seen).sum() / max((truth | seen).sum(), 1)
        assert truth.sum() > 500, "the actor must be visible in the test take"
        assert iou > MIN_IOU, f"camera {c.name}: IoU {iou:.3f}"


@pytest.mark.parametrize("dof, step", [("root_x", 60.0), ("root_y", 60.0), ("root_yaw", 0.3),
                                       ("l_hip_y", 0.5), ("r_knee_y", 0.6), ("l_shoulder_x", 0.3)])
def test_likelihood_is_highest_near_the_true_pose_on_rendered_frames(take, dof, step):
    cfg, tk = take
    t = 2
    obs = frame_observation(cfg, tk, t)
    x = tk.poses[t]
    k = DOF_INDEX[dof]
    deltas = np.array([-2, -1, 0, 1, 2]) * step
    poses = np.repeat(x[None], len(deltas), axis=0)
    poses[:, k] += deltas
    R, tt = forward_kinematics(poses, tk.body)
    c = cones(R, tt, tk.body)
    ll = log_likelihood(c, tk.body.radii, np.ones(len(poses), bool), obs, cfg.likelihood)
    assert np.argmax(ll) == 2, f"{dof}: {ll}"
    assert max(ll[0], ll[4]) < ll[2] and max(ll[1], ll[3]) < ll[2], f"{dof}: {ll}"
    assert ll[0] + ll[4] < ll[1] + ll[3], f"{dof}: likelihood does not fall with the perturbation: {ll}"
    assert validity(x[None], tk.body)[0]
