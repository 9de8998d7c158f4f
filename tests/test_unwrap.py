"""Angle continuity (fasttrack.motion.unwrap.continuous_into_limits): no 360° drift after arm circles.

Euler angles near the shoulder's gimbal lock (arm sideways, horizontal) wind by 2π per small arm
circle; plain unwrapping keeps the winding for the rest of the take, so the same later posture reads
360° off and out of its limits. The fix must keep every step within ±180°, bring the angles back
into their limits, and leave series that stay in their limits bit for bit.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fasttrack.body.model import DOF_INDEX, DOF_LOWER, DOF_UPPER, N_DOF
from fasttrack.motion.intake import TakeOptions
from fasttrack.motion.limits import limit_report
from fasttrack.motion.retarget import load_take
from fasttrack.motion.unwrap import continuous_into_limits

from test_user_mapping import GAME_MAP, Take, _euler, _write_bvh, GEN

ROOT = Path(__file__).resolve().parents[1]
SHOULDERS = [DOF_INDEX[f"{s}_shoulder_{a}"] for s in "lr" for a in "yxz"]
ASF = ROOT / "data" / "mocap" / "cmu" / "amc" / "35" / "35.asf"


def _mocap6(name):
    for base in (ROOT / "data" / "mocap" / "cmu" / "mocap6", ROOT.parent / "shared" / "data" / "mocap" / "cmu" / "mocap6"):
        if (base / name).is_file():
            return base / name
    pytest.skip(f"mocap6 take {name} not available")


def _steps_within_pi(poses):
    d = np.abs(np.diff(poses[:, SHOULDERS], axis=0))
    assert d.max() <= np.pi + 1e-9, np.degrees(d.max())


# --------------------------------------------------------------------------------------------------
# the function
# --------------------------------------------------------------------------------------------------

def test_series_inside_their_limits_are_kept_bit_for_bit():
    rng = np.random.default_rng(0)
    lo, hi = np.where(np.isfinite(DOF_LOWER), DOF_LOWER, -3.0), np.where(np.isfinite(DOF_UPPER), DOF_UPPER, 3.0)
    x = lo + (hi - lo) * (0.3 + 0.4 * rng.random((50, N_DOF)))
    out = continuous_into_limits(x, {})
    assert np.array_equal(out, x)


def test_a_late_two_pi_offset_is_undone_where_the_step_allows_it():
    """A 1-DoF series leaves its limit by 2π after a fast passage (|step| near π): shifted back there."""
    k = DOF_INDEX["l_elbow_z"]                  # limits ±150°
    t = np.arange(200)
    true = 0.5 * np.sin(t / 15.0)
    x = np.zeros((200, N_DOF))
    x[:, :] = np.clip(0.0, DOF_LOWER, DOF_UPPER)
    s = true.copy()
    s[100:] += 2 * np.pi                        # a winding a plain unwrap would keep
    s[100] -= 0.5 * np.pi                       # the passage: a step of 1.5π - 0.02 ... resolved by π jumps
    x[:, k] = s
    out = continuous_into_limits(x, {})
    assert np.all(np.abs(np.diff(out[:, k])) <= np.pi + 1e-9)
    inside = (out[:, k] >= DOF_LOWER[k]) & (out[:, k] <= DOF_UPPER[k])
    assert inside[110:].all() and inside[:95].all()
    np.testing.assert_allclose(out[110:, k], true[110:], atol=1e-12)


# --------------------------------------------------------------------------------------------------
# a synthetic arm-circle take
# --------------------------------------------------------------------------------------------------

def _arm_circle_take(fps=120.0):
    """Walk 2 s, circle both arms (sideways, 10° below horizontal, 25° cones, 1 Hz) for 4 s, walk 2 s."""
    names = [j[0] for j in GEN.JOINTS]
    orders = [j[3] for j in GEN.JOINTS]
    n = int(8 * fps)
    R, T = [], []
    for k in range(n):
        t = k / fps
        a = GEN.angles(t)
        w = np.clip(min(t - 2.0, 6.0 - t) / 0.25, 0.0, 1.0)     # 0 walking, 1 circling (0.25 s blends)
        for side, sx in (("Left", 1), ("Right", -1)):
            ph = 2 * np.pi * (t - 2.0)
            circ = {"Z": -sx * (10 + 25 * np.cos(ph)), "X": 0.0, "Y": 25 * np.sin(ph)}
            walk = a[f"{side}Arm"]
            a[f"{side}Arm"] = {c: (1 - w) * walk[c] + w * circ[c] for c in "ZXY"}
        R.append(np.stack([_euler(orders[j], a[nm]) for j, nm in enumerate(names)]))
        ph = 2 * np.pi * t / GEN.GAIT_S
        T.append((2 * np.sin(ph), 93 + 1.5 * np.cos(2 * ph), 130.0 * t))
    return Take(names, [names.index(j[1]) if j[1] else -1 for j in GEN.JOINTS], [j[2] for j in GEN.JOINTS],
                [j[4] or (0, 0, 0) for j in GEN.JOINTS], orders, np.stack(R), np.array(T), fps)


@pytest.fixture(scope="module")
def arm_circles(tmp_path_factory):
    d = tmp_path_factory.mktemp("circles")
    f = d / "circles.bvh"
    _write_bvh(f, _arm_circle_take())
    m = d / "map.yaml"
    m.write_text(GAME_MAP)
    return f, TakeOptions(skeleton_map=str(m))


@pytest.mark.parametrize("fps", [None, 30.0])
def test_arm_circles_leave_no_drift(arm_circles, fps):
    f, opts = arm_circles
    ret = load_take(f, fps, options=opts)
    rate = ret.fps
    _steps_within_pi(ret.poses)
    rep = limit_report(ret.poses, ret.body)
    v = rep.valid
    before, after = v[: int(1.9 * rate)].mean(), v[int(6.1 * rate):].mean()
    assert before >= 0.99 and after >= before, (before, after, rep.describe())
    # the same walking posture, a whole number of gait cycles apart, reads the same shoulder angles
    # (no 2π left over from the circles, the same Euler branch): frames at t and t + 6 gait cycles (6.6 s)
    i = np.arange(int(0.2 * rate), int(1.2 * rate), max(1, int(rate // 30)))
    j = i + int(round(6 * GEN.GAIT_S * rate))
    np.testing.assert_allclose(ret.poses[j][:, SHOULDERS], ret.poses[i][:, SHOULDERS], atol=np.radians(5))


# --------------------------------------------------------------------------------------------------
# the CMU mocap6 takes (subject 13, with subject 35's skeleton: no ASF of subject 13 exists)
# --------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("fps", [None, 30.0])
def test_mocap6_13_31_arm_circles(fps):
    ret = load_take(_mocap6("13_31.amc"), fps, skeleton=ASF)
    _steps_within_pi(ret.poses)
    rate = ret.fps
    # ArmCircle is labelled on AMC frames 2052..2723 (120 fps), JumpJack after it; no T-pose is dropped here
    after = limit_report(ret.poses[int(2724 * rate / 120):], ret.body).share
    whole = limit_report(ret.poses, ret.body).share
    assert after >= 0.95 and whole >= 0.95, (after, whole)
    for k in SHOULDERS:                       # no angle a turn away: within 60° of its limits (was 290° off)
        assert np.all(ret.poses[:, k] >= DOF_LOWER[k] - np.radians(60))
        assert np.all(ret.poses[:, k] <= DOF_UPPER[k] + np.radians(60))


@pytest.mark.parametrize("fps", [None, 30.0])
def test_mocap6_13_30(fps):
    ret = load_take(_mocap6("13_30.amc"), fps, skeleton=ASF)
    _steps_within_pi(ret.poses)
    assert limit_report(ret.poses, ret.body).share >= 0.99
