"""tracker.body: the body from a height and lengths (round trip, one-line errors), the body-size estimate
(recovers a known scale), and the prior's root height relative to the standing height (round trip)."""
import math

import numpy as np
import pytest

from fasttrack.body.kinematics import pose_markers
from fasttrack.body.model import (DOF_INDEX, LENGTH_TABLE, ROOT_YAW, ROOT_Z, body_from_lengths, body_lengths,
                                  proportioned_body, rest_pose, standing_height, stature)
from fasttrack.body.settings import BodySettings, body_choice, estimates_body
from fasttrack.config import load_config
from fasttrack.errors import InputError
from fasttrack.experiment import artefacts
from fasttrack.experiment.body import body_stamp_part, job_body
from fasttrack.experiment.takes import load_take, take_dir
from fasttrack.tracking.body_fit import FIT_START, fit_body, fit_frames, fit_shape_body
from fasttrack.tracking.root_height import RootHeightShift, root_offset, shift_state, training_standing_height
from fasttrack.tracking.scoring import PoseLikelihood
from fasttrack.tracking.settings import TrackerSettings
from fasttrack.vision.camera import look_at
from fasttrack.vision.naive import make_synthetic_observation
from fasttrack.vision.settings import LikelihoodSettings

from conftest import TINY

CAMS = [look_at(f"C{i}", p, (0, 0, 950), focal=700.0)
        for i, p in enumerate([(3000, 0, 1800), (0, 3500, 1800), (-3000, 0, 1800), (0, -3500, 1800)])]

_ARRAYS = ("offsets", "seg_axis", "seg_u", "seg_v", "seg_length", "radii")


def _same_body(a, b):
    return a.height == b.height and all(np.array_equal(getattr(a, f), getattr(b, f)) for f in _ARRAYS)


# ------------------------------------------------------------------------------------------------
# the body from a height and lengths
# ------------------------------------------------------------------------------------------------

def test_body_lengths_round_trip():
    for body in (body_from_lengths(1720.0, thigh=430.0, shin=415.0, upper_arm=300.0),
                 proportioned_body(1600.0, leg=1.1, trunk=0.6, arm=0.9),
                 fit_shape_body({"stature": 1800.0, "leg": 0.95})):
        L = body_lengths(body)
        assert set(L) == set(LENGTH_TABLE)
        rebuilt = body_from_lengths(body.height, **L)
        if not np.any(body.offsets[[11, 14], 0]):          # hip joints not moved forward: lengths say it all
            assert _same_body(rebuilt, body)
        np.testing.assert_allclose(body_lengths(rebuilt)["thigh"], L["thigh"])
    b = body_from_lengths(1720.0, thigh=430.0)
    assert body_lengths(b)["thigh"] == 430.0 and body_lengths(b)["shin"] == pytest.approx(0.246 * 1720.0)
    p = proportioned_body(1500.0, leg=1.2)
    assert body_lengths(p)["thigh"] == pytest.approx(1.2 * 0.245 * 1500.0)
    assert body_lengths(p)["torso"] == pytest.approx(0.2 * 1500.0)
    # the stature is the standing top of the head
    r = rest_pose(p)
    assert stature(p) == pytest.approx(r[ROOT_Z] + body_lengths(p)["pelvis"] + body_lengths(p)["torso"]
                                       + body_lengths(p)["head"])


def _cfg(tmp_path, tracker_yaml: str):
    p = tmp_path / "c.yaml"
    p.write_text(TINY.read_text().replace("tracker:\n", "tracker:\n" + tracker_yaml, 1))
    return p


def test_tracker_body_from_the_config(tmp_path):
    cfg = load_config(_cfg(tmp_path, "  body: {height: 1720, thigh: 430, shin: 420}\n"))
    b = cfg.tracker.body
    assert b.height == 1720.0 and b.lengths() == {"thigh": 430.0, "shin": 420.0} and b.estimate == "auto"
    body, est = body_choice(cfg.tracker, None)
    assert not est and _same_body(body, body_from_lengths(1720.0, thigh=430.0, shin=420.0))
    own = body_from_lengths(1500.0)
    assert _same_body(body_choice(cfg.tracker, own)[0], body)        # given: replaces a take's own body
    # the stamp of a config without tracker.body / root_height is that of before they existed
    d = artefacts.tracker_stamp_part(TrackerSettings())
    assert "body" not in d and "body_height" not in d and "root_height" not in d
    assert "body" in artefacts.tracker_stamp_part(cfg.tracker)
    # YAML reads a bare off / on as false / true
    for word, value in (("off", "off"), ("on", "on"), ("auto", "auto"), ("'off'", "off")):
        c = load_config(_cfg(tmp_path, f"  body: {{estimate: {word}}}\n"))
        assert c.tracker.body.estimate == value


@pytest.mark.parametrize("text, words", [
    ("  body: {height: 17.2}\n", ["tracker.body", "height 17.2 mm", "in mm"]),
    ("  body: {height: 1720, thigh: 1500}\n", ["tracker.body", "thigh 1500 mm", "in mm"]),
    ("  body: {thigh: -4}\n", ["tracker.body.thigh", "out of range"]),
    ("  body: {thigh: 430, knee: 3}\n", ["tracker.body.knee", "unknown key"]),
    ("  body: {height: tall}\n", ["tracker.body.height", "expected a number"]),
    ("  body: {estimate: maybe}\n", ["tracker.body.estimate", "'auto', 'on', 'off'"]),
    ("  body: {fit: {params: [stature, neck]}}\n", ["tracker.body", "unknown parameter 'neck'"]),
    ("  body_height: 1700\n  body: {height: 1720}\n", ["tracker", "give the height once"]),
])
def test_bad_body_values_are_one_line_errors(tmp_path, text, words):
    with pytest.raises(InputError) as e:
        load_config(_cfg(tmp_path, text))
    msg = str(e.value)
    assert "\n" not in msg and "c.yaml" in msg and all(w in msg for w in words), msg


def test_which_body_is_estimated():
    own = body_from_lengths(1500.0)
    none = TrackerSettings()
    assert estimates_body(none, False) and not estimates_body(none, True)
    assert not estimates_body(TrackerSettings(body_height=1600.0), False)          # a height given
    assert estimates_body(TrackerSettings(body=BodySettings(thigh=430.0)), False)  # lengths only: estimated
    assert not estimates_body(TrackerSettings(body=BodySettings(estimate="off")), False)
    assert estimates_body(TrackerSettings(body=BodySettings(estimate="on")), True)
    body, est = body_choice(TrackerSettings(body=BodySettings(estimate="off")), None)
    assert not est and body.height == 1750.0
    assert body_choice(TrackerSettings(body_height=1600.0), None)[0].height == 1600.0
    assert body_choice(TrackerSettings(body_height=1600.0), own)[0] is own       # body_height: no-truth takes only


# ------------------------------------------------------------------------------------------------
# the estimate
# ------------------------------------------------------------------------------------------------

def _walk(body, frames=6, yaw=0.4):
    x = np.tile(rest_pose(body), (frames, 1))
    t = np.arange(frames)
    x[:, 0] = 200.0 + 25.0 * t * math.cos(yaw)
    x[:, 1] = -100.0 + 25.0 * t * math.sin(yaw)
    x[:, ROOT_YAW] = yaw
    swing = 0.4 * np.sin(0.6 * t + 0.5)
    x[:, DOF_INDEX["l_hip_y"]] = -swing
    x[:, DOF_INDEX["r_hip_y"]] = swing
    x[:, DOF_INDEX["l_knee_y"]] = 0.3 + 0.3 * np.clip(swing, 0, None)
    x[:, DOF_INDEX["r_knee_y"]] = 0.3 + 0.3 * np.clip(-swing, 0, None)
    x[:, DOF_INDEX["l_shoulder_y"]] = 0.3 * swing
    x[:, DOF_INDEX["r_shoulder_y"]] = -0.3 * swing
    return x


def test_fit_recovers_a_known_scale_on_synthetic_frames():
    """Frames of a body 9 % taller with 8 % longer legs than the fit's start: the fit finds both
    within 2.5 %, and its body scores better than the start's."""
    true = {"stature": 1850.0, "leg": 1.08}
    truth_body = fit_shape_body(true)
    x = _walk(truth_body)
    obs = make_synthetic_observation(x, truth_body, CAMS, scale=0.25)
    start = fit_shape_body({})
    frames = fit_frames(range(len(x)), 3)
    poses = x[frames].copy()
    poses[:, ROOT_Z] += standing_height(start) - standing_height(truth_body)       # as a search would place them
    poses[:, DOF_INDEX["l_knee_y"]] += 0.1                                           # and not quite right
    from fasttrack.body.settings import BodyFitSettings
    fit = BodyFitSettings(params=("stature", "leg"), frames=3, iterations=6, particles=60, layers=2, rounds=1,
                          step=0.1)
    res = fit_body(obs, frames, poses, start, lambda b: PoseLikelihood(b, LikelihoodSettings()).bind, fit, [7])
    assert abs(res.theta["stature"] / true["stature"] - 1) < 0.025, res.theta
    assert abs(res.theta["leg"] / true["leg"] - 1) < 0.025, res.theta
    assert res.theta["trunk"] == FIT_START["trunk"] and res.score > res.first_score
    assert "estimated body: stature" in res.describe()


def test_estimate_on_a_small_studio_take(tmp_path):
    """Four cameras at 160x120, the body estimated (estimate: on) instead of the take's own: its
    stature within 5 % of the truth's, kept under <output>/body/ and reused; the job records it."""
    over = {"output": str(tmp_path / "out"), "studio": {"frames": 10, "cameras": []},
            "tracker": {"particles": 120, "init": "search", "methods": ["baseline"], "frames": 4,
                        "search": {"frames": 8, "rounds": 1, "joint_prior": 0.5},
                        "body": {"estimate": "on", "fit": {"iterations": 3, "particles": 80, "frames": 3}}},
            "evaluation": {"runs": 1}}
    cfg = load_config(TINY, over)
    artefacts.prepare(cfg)
    take = load_take(take_dir(cfg))
    body, rec = job_body(cfg, take, progress=lambda s: None)
    assert rec["estimated"] and abs(stature(body) / stature(take.body) - 1) < 0.05, (stature(body), stature(take.body))
    kept = list((tmp_path / "out" / "body").glob("*.json"))
    assert len(kept) == 1
    again, rec2 = job_body(cfg, take, progress=lambda s: (_ for _ in ()).throw(AssertionError(s)))
    assert _same_body(again, body) and rec2["stature"] == rec["stature"]
    # a studio take with estimate at its default: the take's own body, nothing added to the stamps
    cfg0 = load_config(TINY, {"output": str(tmp_path / "out")})
    assert job_body(cfg0, take)[0] is take.body and body_stamp_part(cfg0) is None


# ------------------------------------------------------------------------------------------------
# the root height relative to the standing height
# ------------------------------------------------------------------------------------------------

class _Hold:
    """A dynamics that records the root heights it is given and predicts the same pose."""
    components = 1

    def __init__(self):
        self.seen = []

    def init(self, poses0, P, rng):
        x = np.atleast_2d(poses0)
        self.seen.append(x[-1, ROOT_Z])
        return {"poses": np.repeat(x[-1:], P, axis=0), "past": np.repeat(x[None, :1], P, axis=0)}

    def propagate(self, state, rng):
        self.seen.append(float(state["poses"][0, ROOT_Z]))
        return {"poses": np.array(state["poses"]), "past": np.array(state["poses"])[:, None]}

    def diffuse(self, state, scale, rng):
        return dict(state)


def test_relative_root_height_round_trip():
    tall, short = body_from_lengths(1850.0), body_from_lengths(1600.0)

    class _Seq:
        def __init__(self, body, n):
            self.body, self.poses = body, np.zeros((n, 40))
    h = training_standing_height([_Seq(short, 30), _Seq(short, 10)])
    assert h == pytest.approx(standing_height(short))
    assert training_standing_height([_Seq(short, 10), _Seq(tall, 30)]) == pytest.approx(
        0.25 * standing_height(short) + 0.75 * standing_height(tall))
    dz = root_offset(tall, h)
    assert dz == pytest.approx(standing_height(tall) - standing_height(short)) and dz > 0
    x0 = np.tile(rest_pose(tall), (2, 1))
    inner = _Hold()
    dyn = RootHeightShift(inner, dz)
    st = dyn.init(x0, 5, None)
    np.testing.assert_allclose(st["poses"], np.tile(x0[-1], (5, 1)))       # the tracker sees its own heights
    assert inner.seen[0] == pytest.approx(standing_height(short))           # the prior sees the training subject's
    st2 = dyn.propagate(st, None)
    assert inner.seen[1] == pytest.approx(standing_height(short))
    np.testing.assert_allclose(st2["poses"], st["poses"]) and np.testing.assert_allclose(st2["past"][:, 0], st["poses"])
    back = shift_state(shift_state(st, -dz), dz)
    np.testing.assert_allclose(back["poses"], st["poses"], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(back["poses"][:, :ROOT_Z], st["poses"][:, :ROOT_Z])   # only the height moves


def test_relative_root_height_needs_training_data(tmp_path):
    from fasttrack.experiment.runner import relative_root_dynamics
    from fasttrack.tracking.methods import MethodSpec
    cfg = load_config(TINY, {"data": {"train": []}, "tracker": {"root_height": "relative"}})
    with pytest.raises(InputError, match="root_height: relative needs"):
        relative_root_dynamics(cfg, MethodSpec("crbm", dynamics="model"), _Hold(), body_from_lengths())
    pose = pose_markers(rest_pose()[None], body_from_lengths())
    assert pose.shape == (1, 15, 3)
