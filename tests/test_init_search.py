"""init: search on the first frames: the direction of travel settles front from back, the start lands near the body."""
import math

import numpy as np
import pytest

from fasttrack.body.kinematics import pose_markers
from fasttrack.body.model import DOF_INDEX, ROOT_YAW, body_from_lengths, rest_pose
from fasttrack.config import load_config
from fasttrack.experiment import artefacts
from fasttrack.experiment.runner import initial_poses
from fasttrack.experiment.takes import load_take, take_body, take_dir
from fasttrack.tracking.initial import decisive_travel, search_start, smooth_start, travel_velocity
from fasttrack.tracking.scoring import PoseLikelihood
from fasttrack.tracking.settings import DiffusionSettings, SearchSettings
from fasttrack.vision.camera import look_at
from fasttrack.vision.naive import make_synthetic_observation
from fasttrack.vision.observe import StoredObservations
from fasttrack.vision.settings import LikelihoodSettings

from conftest import TINY

BODY = body_from_lengths(1750.0)
CAMS = [look_at(f"C{i}", p, (0, 0, 950), focal=700.0)
        for i, p in enumerate([(3000, 0, 1800), (0, 3500, 1800), (-3000, 0, 1800), (0, -3500, 1800)])]
FRAMES = 6
SPEED = 25.0          # mm per frame


def _walk(yaw: float, frames: int = FRAMES) -> np.ndarray:
    """A walker (frames, 40) heading yaw at SPEED, legs swinging in opposite phase."""
    x = np.tile(rest_pose(BODY), (frames, 1))
    t = np.arange(frames)
    x[:, 0] = 300.0 * math.cos(yaw + 1.0) + SPEED * t * math.cos(yaw)
    x[:, 1] = 300.0 * math.sin(yaw + 1.0) + SPEED * t * math.sin(yaw)
    x[:, ROOT_YAW] = yaw
    swing = 0.35 * np.sin(0.5 * t + 0.6)
    x[:, DOF_INDEX["l_hip_y"]] = -swing
    x[:, DOF_INDEX["r_hip_y"]] = swing
    x[:, DOF_INDEX["l_knee_y"]] = 0.3 + 0.2 * np.clip(swing, 0, None)
    x[:, DOF_INDEX["r_knee_y"]] = 0.3 + 0.2 * np.clip(-swing, 0, None)
    return x


def _heading_error(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def test_travel_velocity_follows_the_foreground():
    x = _walk(0.7)
    obs = make_synthetic_observation(x, BODY, CAMS, scale=0.25)
    v = travel_velocity(obs, range(FRAMES), float(x[0, 2]))
    assert np.linalg.norm(v - SPEED * np.array([math.cos(0.7), math.sin(0.7)])) < 0.3 * SPEED, v
    assert decisive_travel(v, FRAMES, 100.0) and not decisive_travel(v, FRAMES, 10 * SPEED * FRAMES)
    assert not decisive_travel(v, 1, 1.0)
    still = make_synthetic_observation(np.tile(x[0], (FRAMES, 1)), BODY, CAMS, scale=0.25)
    assert np.linalg.norm(travel_velocity(still, range(FRAMES), float(x[0, 2]))) < 1.0


@pytest.mark.parametrize("k", range(8))
def test_heading_is_the_direction_of_travel_in_eight_directions(k):
    """Walking in 8 directions: the start faces where the walker goes (front/back never flipped)."""
    yaw = 2 * math.pi * k / 8 + 0.2
    x = _walk(yaw)
    obs = make_synthetic_observation(x, BODY, CAMS, scale=0.25)
    lik = PoseLikelihood(BODY, LikelihoodSettings())
    s = SearchSettings(headings=8, layers=3, rounds=1, frames=FRAMES, travel=60.0)
    res = search_start(obs, BODY, lik.bind, s, 60, np.random.default_rng(k), DiffusionSettings().std())
    assert res.decided_by == "travel"
    assert _heading_error(res.heading, yaw) < 0.6, (k, res.heading, yaw)
    assert res.poses.shape == (2, 40) and np.linalg.norm(res.poses[0, :2] - x[0, :2]) < 150.0
    step = res.poses[1, :2] - res.poses[0, :2]                 # the two rows carry the walker's velocity
    assert step @ np.array([math.cos(yaw), math.sin(yaw)]) > 0.3 * SPEED


def test_smooth_start_fits_root_and_yaw_by_a_line():
    E = np.tile(rest_pose(BODY), (5, 1))
    E[:, 0] = [0.0, 30.0, 20.0, 60.0, 80.0]                    # noisy walk along x
    E[:, ROOT_YAW] = 0.1
    E[:, 10] = np.arange(5)                                    # a joint angle is kept as estimated
    out = smooth_start(E)
    slope, icpt = np.polyfit(np.arange(5), E[:, 0], 1)
    np.testing.assert_allclose(out[:, 0], [icpt, icpt + slope])
    np.testing.assert_allclose(out[:, ROOT_YAW], 0.1)
    np.testing.assert_array_equal(out[:, 10], [0.0, 1.0])
    given = smooth_start(E, velocity=(20.0, 5.0))               # the travel's slope, through the mean
    np.testing.assert_allclose(given[:, 0], [E[:, 0].mean() - 40.0, E[:, 0].mean() - 20.0])
    np.testing.assert_allclose(given[1, :2] - given[0, :2], [20.0, 5.0])


def test_search_start_on_a_small_studio_take(tmp_path):
    """Four cameras (160×120), the take's own body, 150 particles: the start faces the right way, near the truth.

    The joint-angle pull (search.joint_prior 0.5 rad) keeps the arms at this resolution: without it
    they wander (150 mm at 150 particles, measured)."""
    over = {"output": str(tmp_path / "out"), "studio": {"frames": 14, "cameras": []},
            "tracker": {"particles": 150, "init": "search", "methods": ["baseline"],
                        "search": {"frames": 12, "rounds": 2, "joint_prior": 0.5}}}
    cfg = load_config(TINY, over)
    artefacts.prepare(cfg)
    take = load_take(take_dir(cfg))
    body = take_body(cfg, take)
    obs = StoredObservations(artefacts.observations_path(cfg), take.cameras, take.names)
    try:
        poses, text, start = initial_poses(cfg, obs, None, body)
    finally:
        obs.close()
    assert "automatic search on frames 0-11" in text and start["decided_by"] == "travel"
    err = np.linalg.norm(pose_markers(poses, body) - take.markers[:2], axis=-1).mean(axis=1)
    rest = rest_pose(body)
    rest[:2] = poses[0, :2]
    rest[ROOT_YAW] = take.poses[0, ROOT_YAW] + math.pi            # the rest pose facing the other way
    err_flip = np.linalg.norm(pose_markers(rest[None], body) - take.markers[:1], axis=-1).mean()
    assert _heading_error(start["heading"], take.poses[0, ROOT_YAW]) < 0.5, start
    assert np.linalg.norm(poses[0, :2] - take.poses[0, :2]) < 100.0
    assert err.max() < 100.0 and err.max() < 0.45 * err_flip, (err, err_flip)


def test_smooth_start_two_way_cancels_the_lag_of_both_passes():
    """search.two_way: the backward pass lags ahead of a walker, the forward one behind: the (x, y) line
    through their mean is the walker's, where the backward estimates alone are off by the lag."""
    F = 8
    walk = np.tile(rest_pose(BODY), (F, 1))
    walk[:, 0] = 20.0 * np.arange(F)
    back = walk.copy()
    back[:, 0] += 30.0
    fwd = walk.copy()
    fwd[:, 0] -= 30.0
    fwd[0] = np.nan                                            # the forward pass starts on frame 0
    one = smooth_start(back, velocity=(20.0, 0.0))
    both = smooth_start(back, velocity=(20.0, 0.0), forward=fwd)
    np.testing.assert_allclose(one[:, 0], walk[:2, 0] + 30.0)
    np.testing.assert_allclose(both[:, 0], walk[:2, 0], atol=1e-9)
    np.testing.assert_array_equal(both[:, 3:], back[:2, 3:])     # yaw and joint angles as before


def test_polish_start_refits_each_row_and_keeps_the_step():
    """search.polish: start rows 40 mm off the walker are re-fitted closer, never to a lower likelihood,
    and the root's (x, y) step between the rows is the one given."""
    from fasttrack.tracking.initial import polish_start
    x = _walk(0.3, frames=2)
    obs = make_synthetic_observation(x, BODY, CAMS, scale=0.25)
    lik = PoseLikelihood(BODY, LikelihoodSettings())
    off = x.copy()
    off[:, 0] += 40.0
    off[1, :2] += (3.0, -2.0)                                   # a step that is not the walker's
    out = polish_start(off, obs, [0, 1], lik.bind, BODY, rounds=2, layers=3, particles=80,
                       rng=np.random.default_rng(3))
    np.testing.assert_allclose(out[1, :2] - out[0, :2], off[1, :2] - off[0, :2])
    assert lik.score(out[:1], obs[0])[0] >= lik.score(off[:1], obs[0])[0]
    assert abs(out[0, 0] - x[0, 0]) < 30.0, (out[0, 0], x[0, 0])


def test_refine_over_frames_with_the_travel_does_not_lag_a_walker():
    """search.velocity: the window filter's particles carried by the travel each frame; a Baseline filter
    without it trails a walker at 25 mm/frame (its diffusion must catch up every frame), with it the
    root's (x, y) estimates sit closer to the walker's along the walk."""
    from fasttrack.tracking.initial import refine_over_frames
    F = 8
    x = _walk(0.0, frames=F)
    obs = make_synthetic_observation(x, BODY, CAMS, scale=0.25)
    lik = PoseLikelihood(BODY, LikelihoodSettings())
    std = DiffusionSettings(position=8.0, angle=0.02).std()
    v = np.array([SPEED, 0.0])
    lag = {}
    for name, vel in (("still", None), ("moving", v)):
        est, fwd = refine_over_frames(x[0], obs, lik.bind, range(F), std, 3, 120, np.random.default_rng(5),
                                      forward=True, velocity=vel)
        lag[name] = (np.abs(fwd[1:, 0] - x[1:, 0]).mean(), np.abs(est[:, 0] - x[:, 0]).mean())
    assert lag["moving"][0] < lag["still"][0] and lag["moving"][1] < lag["still"][1], lag
    assert lag["moving"][0] < 0.6 * SPEED, lag


@pytest.mark.parametrize("key,value,expected", [
    ("velocity", "yes", "tracker.search.velocity"),
    ("anchor", 1, "tracker.search.anchor"),
])
def test_search_options_refuse_bad_values_in_one_line(key, value, expected):
    from fasttrack.errors import InputError
    with pytest.raises(InputError) as e:
        load_config(TINY, {"tracker": {"search": {key: value}}})
    assert expected in str(e.value) and "\n" not in str(e.value)


def test_smooth_start_anchored_at_the_first_row():
    """search.anchor: the root lines keep their slopes (the travel's for x, y) but pass through row 0's
    own (x, y) and yaw; the joint angles stay as estimated."""
    E = np.tile(rest_pose(BODY), (5, 1))
    E[:, 0] = [10.0, 30.0, 20.0, 60.0, 80.0]
    E[:, 1] = [-5.0, 0.0, 5.0, 0.0, 5.0]
    E[:, ROOT_YAW] = [0.3, 0.1, 0.0, 0.1, 0.2]
    E[:, 10] = np.arange(5)
    out = smooth_start(E, velocity=(20.0, 1.0), anchor=True)
    np.testing.assert_allclose(out[0, [0, 1, ROOT_YAW]], E[0, [0, 1, ROOT_YAW]])
    np.testing.assert_allclose(out[1, :2] - out[0, :2], [20.0, 1.0])
    slope = np.polyfit(np.arange(5), E[:, ROOT_YAW], 1)[0]
    np.testing.assert_allclose(out[1, ROOT_YAW] - out[0, ROOT_YAW], slope)
    np.testing.assert_array_equal(out[:, 10], [0.0, 1.0])
    free = smooth_start(E, anchor=True)                          # no travel: the fitted slope
    np.testing.assert_allclose(free[1, 0] - free[0, 0], np.polyfit(np.arange(5), E[:, 0], 1)[0])


def test_the_body_fit_leaves_the_start_only_options_out():
    """The body fit's first search runs without search.velocity and search.anchor (their defaults), so a
    config setting them tracks with the body it had without them: every name is a search option."""
    from dataclasses import fields, replace
    from fasttrack.tracking.body_fit import START_ONLY
    names = {f.name for f in fields(SearchSettings)}
    assert set(START_ONLY) <= names
    on = SearchSettings(velocity=True, anchor=True)
    assert replace(on, **START_ONLY) == SearchSettings()
