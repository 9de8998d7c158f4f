"""Phase-matched joins (fasttrack.motion.join.phase_join_clips) on synthetic sinusoidal gaits.

The synthetic walker: a root and two rigid legs of length l (hip at the root, foot at the end of a
shin bone pointing down), hip pitch ``θ_L = asin(sin A · tri(2π t/T + φ0))`` (tri the triangle wave
in phase with the sine), ``θ_R = −θ_L``, so the feet move linearly relative to the root; the stance
foot stays still because the root moves at the constant ``ẋ = 4 l sin A / T`` and rises with
``z = l cos θ``; the swing foot is lifted by ``h sin²(π u)`` over its swing (u its swing phase) by
a knee turn of the shin. Two such gaits of different period,
amplitude and phase are joined.
"""
from __future__ import annotations

import numpy as np
import pytest

from fasttrack.errors import InputError
from fasttrack.motion.gait import analyse
from fasttrack.motion.join import phase_join_clips, smooth_weights, standing_clip
from fasttrack.motion.skeleton import Clip, Skeleton, rot_axis

FEET = (("lfoot",), ("rfoot",))
LEG = 900.0
FPS = 60.0


def _skeleton():
    names = ("root", "lhip", "lfoot", "rhip", "rfoot")
    parents = (-1, 0, 1, 0, 3)
    offsets = np.array([[0, 0, 0], [0, 100.0, 0], [0, 0, -LEG], [0, -100.0, 0], [0, 0, -LEG]])
    kw = dict(names=names, parents=parents, offsets=offsets)
    import dataclasses
    fields = {f.name for f in dataclasses.fields(Skeleton)}
    if "end_sites" in fields:
        kw["end_sites"] = np.zeros((5, 3))
    if "family" in fields:
        kw["family"] = ""
    return Skeleton(**{k: v for k, v in kw.items() if k in fields})


def gait_clip(period_s: float, amp: float, phase0: float, seconds: float, lift: float = 80.0) -> Clip:
    """The synthetic walker (module docstring) at FPS."""
    n = int(round(seconds * FPS))
    t = np.arange(n) / FPS
    w = 2 * np.pi / period_s
    tri = (2 / np.pi) * np.arcsin(np.sin(w * t + phase0))  # triangle wave in phase with the sine
    th = np.arcsin(np.sin(amp) * tri)                       # left hip pitch; right = −left
    dth = np.cos(w * t + phase0)                            # sign of dθ_L/dt
    x = 4 * LEG * np.sin(amp) / period_s * t                # = the stance foot's constant backward speed
    z = LEG * np.cos(th)
    # foot x relative to hip = −LEG sin(−pitch)...: rotation about y by β moves (0,0,−l) to (−l sin β, 0, −l cos β)
    # the left foot moves backwards (stance) when d/dt(−l sin θ_L) < 0, i.e. dθ_L > 0
    R = np.zeros((n, 5, 3, 3))
    R[:] = np.eye(3)
    R[:, 1] = rot_axis(1, th)
    R[:, 3] = rot_axis(1, -th)
    # swing lift as a function of the swing half-cycle's own phase u ∈ [0, 1): h sin²(π u)
    ph = ((w * t + phase0 - np.pi / 2) / np.pi) % 2.0     # left stance for ph in [0,1), swing in [1,2)
    u_l = np.where(ph >= 1.0, ph - 1.0, 0.0)
    u_r = np.where(ph < 1.0, ph, 0.0)
    for j, u in ((2, u_l), (4, u_r)):
        kappa = np.arccos(np.clip(1.0 - lift * np.sin(np.pi * u) ** 2 / LEG, -1, 1))
        R[:, j] = rot_axis(1, -kappa)
    root = np.column_stack([x, np.zeros(n), z])
    return Clip(skeleton=_skeleton(), fps=FPS, rotations=R, root_translation=root, source="synthetic")


@pytest.fixture(scope="module")
def gaits():
    walk = gait_clip(1.1, 0.35, 0.3, 4.0)                   # ~1.3 m/s
    jog = gait_clip(0.7, 0.45, 2.1, 3.0)                    # ~3.4 m/s, other phase
    return walk, jog


def test_synthetic_gait_is_what_it_claims(gaits):
    walk, jog = gaits
    for clip, T in ((walk, 1.1), (jog, 0.7)):
        g = analyse(clip, FEET)
        assert abs(g.period - T * FPS) <= 1.0
        assert 0.3 < g.contacts.mean() < 0.7
        # the stance foot does not slide in the source clip (< 1 mm/frame)
        p = clip.joint_positions()
        for s, j in ((0, 2), (1, 4)):
            step = np.linalg.norm(np.diff(p[:, j, :2], axis=0), axis=1)
            both = g.contacts[1:, s] & g.contacts[:-1, s]
            assert step[both].max() < 1.0


def _slide(clip, g, frames):
    """Per-frame ground motion (mm) of each foot over the frames where it is in contact in both."""
    p = clip.joint_positions()
    out = []
    for s, j in ((0, 2), (1, 4)):
        step = np.linalg.norm(np.diff(p[:, j, :2], axis=0), axis=1)
        c = g.contacts[1:, s] & g.contacts[:-1, s]
        k = np.arange(step.size)
        out.append(step[c & (k >= frames[0]) & (k < frames[1])])
    return np.concatenate(out)


def test_phase_aligned_speed_monotone_no_slide(gaits):
    walk, jog = gaits
    clip, segs, (info,) = phase_join_clips([walk, jog], 1.0, ["walk", "jog"], feet=FEET)
    g = analyse(clip, FEET)
    # phase at the cut: b enters where its phase matches a's (within 0.02 cycles)
    ga, gb = analyse(walk, FEET), analyse(jog, FEET)
    err = ((gb.phase(info.cut_b) - ga.phase(info.cut_a)) + 0.5) % 1.0 - 0.5
    assert abs(err) < 0.02
    # the joined gait keeps alternating feet: every touch-down half a cycle after the last
    assert np.all(np.diff(g.touchdown_phase) == 0.5)
    # the blend lasts at least 1 s and a whole blended cycle
    L = info.stop - info.start
    assert L >= FPS
    assert np.sum((1 - smooth_weights(L)) / ga.period + smooth_weights(L) / gb.period) >= 1.0
    # root ground speed over the blend: monotone from a's mean speed to b's
    v = np.linalg.norm(np.diff(clip.root_translation[:, :2], axis=0), axis=1)
    vb = v[info.start:info.stop]
    assert np.all(np.diff(vb) >= -1e-9)
    va_mean = np.linalg.norm(walk.root_translation[-1, :2] - walk.root_translation[0, :2]) / (walk.n_frames - 1)
    vj_mean = np.linalg.norm(jog.root_translation[-1, :2] - jog.root_translation[0, :2]) / (jog.n_frames - 1)
    assert vb[0] < va_mean * 1.15 and vb[-1] > vj_mean * 0.85
    # foot slide during contacts over the blend: at most 4 mm/frame, mean under 1.5 mm/frame (the
    # source gaits: 0), where the stance foot would move 22-39 mm/frame if it went with the root
    slide = _slide(clip, g, (info.start, info.stop))
    assert slide.size > 10
    assert slide.max() < 4.0 and slide.mean() < 1.5
    # the splice over as many frames (no phase match, no time warp) slides at least twice as much
    from fasttrack.motion.join import join_clips
    sp, _ = join_clips([walk.frames(0, info.start), jog], info.stop - info.start, ["walk", "jog"])
    spl = _slide(sp, analyse(sp, FEET), (info.start, info.stop))
    assert spl.mean() > 2 * slide.mean()
    # segments split where the blend weight reaches one half
    half = info.start + int(np.searchsorted(smooth_weights(L), 0.5))
    assert segs == (("walk", 0, half), ("jog", half, clip.n_frames))


def test_any_cut_of_b_is_realigned(gaits):
    """b starting a third of a cycle later: the builder cuts it elsewhere and the blend is as good."""
    walk, jog = gaits
    clip, _, (info,) = phase_join_clips([walk, jog], 1.0, ["walk", "jog"], feet=FEET)
    good = _slide(clip, analyse(clip, FEET), (info.start, info.stop))
    late = jog.frames(14)
    clip2, _, (i2,) = phase_join_clips([walk, late], 1.0, ["walk", "jog"], feet=FEET)
    ga, gb = analyse(walk, FEET), analyse(late, FEET)
    assert abs(((gb.phase(i2.cut_b) - ga.phase(i2.cut_a)) + 0.5) % 1.0 - 0.5) < 0.02
    again = _slide(clip2, analyse(clip2, FEET), (i2.start, i2.stop))
    assert again.mean() < 1.5 and good.mean() < 1.5


def test_stand_walk_ramp_from_zero(gaits):
    walk, _ = gaits
    stand = standing_clip(walk, 2.0, 3.0, np.random.default_rng(0), feet=FEET, frame=0)
    assert analyse(stand, FEET).static
    sway = stand.root_translation[:, :2] - walk.root_translation[0, :2]
    assert np.abs(sway).max() <= 3.0 + 1e-9 and np.abs(sway).max() > 1.0
    # seeded: the same seed gives the same clip, another a different sway
    again = standing_clip(walk, 2.0, 3.0, np.random.default_rng(0), feet=FEET, frame=0)
    other = standing_clip(walk, 2.0, 3.0, np.random.default_rng(1), feet=FEET, frame=0)
    np.testing.assert_array_equal(again.root_translation, stand.root_translation)
    assert not np.allclose(other.root_translation, stand.root_translation)
    clip, segs, (info,) = phase_join_clips([stand, walk], 1.0, ["stand", "walk"], feet=FEET)
    v = np.linalg.norm(np.diff(clip.root_translation[:, :2], axis=0), axis=1)
    vb = v[info.start:info.stop]
    assert vb[0] < 0.5 and np.all(np.diff(vb) >= -1e-9)
    assert info.stop - info.start >= 1.1 * FPS - 1          # one period of the walk at least
    assert segs[0][0] == "stand" and segs[1][0] == "walk"


def test_too_short_parts_are_one_line_errors(gaits):
    walk, jog = gaits
    with pytest.raises(InputError, match="too short"):
        phase_join_clips([walk, jog.frames(0, 30)], 1.0, ["walk", "jog"], feet=FEET)
    with pytest.raises(InputError, match="blend_seconds"):
        phase_join_clips([walk, jog], 0.0, ["walk", "jog"], feet=FEET)
