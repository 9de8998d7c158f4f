"""Joined mocap clips (fasttrack.motion.join) and joined studio takes."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fasttrack.errors import InputError
from fasttrack.motion.join import blend_weights, heading, join_clips
from fasttrack.motion.skeleton import matrix_to_quat, read_mocap, resample, rot_axis, slerp

ROOT = Path(__file__).resolve().parents[1]
AMC = ROOT / "data/mocap/cmu/amc/35"
ASF = AMC / "35.asf"


@pytest.fixture(scope="module")
def walk_jog():
    walk = read_mocap(AMC / "30fps/35_29.amc", ASF).frames(0, 40)
    jog = read_mocap(AMC / "30fps/35_18.amc", ASF).frames(0, 30)
    return walk, jog


def _quat_close(q, r, atol=1e-9):
    """Equal as rotations (q ~ -q)."""
    return np.allclose(np.abs(np.sum(q * r, axis=-1)), 1.0, atol=atol)


def test_segments_and_frames(walk_jog):
    walk, jog = walk_jog
    clip, segs = join_clips([walk, jog], 6, ["walk", "jog"])
    assert clip.n_frames == 70
    assert segs == (("walk", 0, 40), ("jog", 40, 70))
    assert clip.skeleton is walk.skeleton and clip.fps == walk.fps
    # the first part is untouched
    np.testing.assert_array_equal(clip.rotations[:40], walk.rotations)
    np.testing.assert_array_equal(clip.root_translation[:40], walk.root_translation)


def test_seam_continuity(walk_jog):
    walk, jog = walk_jog
    # turn the jog by 90° so that heading alignment matters
    turned = jog.__class__(jog.skeleton, jog.fps, jog.rotations.copy(), jog.root_translation @ rot_axis(2, 1.3).T,
                           jog.source)
    turned.rotations[:, 0] = rot_axis(2, 1.3) @ turned.rotations[:, 0]
    clip, _ = join_clips([walk, turned], 5, ["walk", "jog"])
    p = clip.root_translation
    step = np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1)
    walk_step = np.linalg.norm(np.diff(walk.root_translation[:, :2], axis=0), axis=1)
    jog_step = np.linalg.norm(np.diff(jog.root_translation[:, :2], axis=0), axis=1)
    # the step across the seam equals the walk's last step (u = 1/(L+1) mixes in the jog's)
    assert step[39] < 1.5 * max(walk_step[-1], jog_step[0])
    # after the blend the jog's own speeds, and its own path shape (turned)
    np.testing.assert_allclose(step[46:], jog_step[6:], rtol=1e-9)
    psi = np.unwrap(heading(clip.rotations[:, 0]))
    assert abs(psi[40] - psi[39]) < 0.15
    # after the blend the heading change equals the jog's own heading change
    psi_j = np.unwrap(heading(jog.rotations[:, 0]))
    np.testing.assert_allclose(np.diff(psi[46:]), np.diff(psi_j[6:]), atol=1e-9)
    # root height: continuous at the seam (lerp from the walk's last height)
    u = blend_weights(5)
    np.testing.assert_allclose(p[40:45, 2], (1 - u) * walk.root_translation[-1, 2] + u * jog.root_translation[:5, 2])


def test_blend_frames_are_slerps(walk_jog):
    walk, jog = walk_jog
    L = 4
    clip, _ = join_clips([walk, jog], L, ["walk", "jog"])
    q = matrix_to_quat(clip.rotations)
    qa = matrix_to_quat(walk.rotations[-1])
    qb = matrix_to_quat(jog.rotations)
    dpsi = heading(walk.rotations[-1, 0]) - heading(jog.rotations[0, 0])
    qb[:, 0] = matrix_to_quat(rot_axis(2, dpsi) @ jog.rotations[:, 0])
    for k in range(L):
        u = (k + 1) / (L + 1)
        ref = slerp(qa, qb[k], np.full(qa.shape[0], u))
        assert _quat_close(q[40 + k], ref), k
    # non-root joints after the blend: the jog's own rotations
    assert _quat_close(q[40 + L:, 1:], qb[L:, 1:])
    assert _quat_close(q[40 + L:, 0], qb[L:, 0])


def test_blend_zero_and_errors(walk_jog):
    walk, jog = walk_jog
    clip, _ = join_clips([walk, jog], 0, ["walk", "jog"])
    np.testing.assert_allclose(clip.rotations[40:, 1:], jog.rotations[:, 1:])
    with pytest.raises(InputError, match="labels"):
        join_clips([walk, jog], 3, ["walk"])
    with pytest.raises(InputError, match="fps"):
        join_clips([walk, resample(jog, 60.0)], 3, ["walk", "jog"])


def test_three_parts(walk_jog):
    walk, jog = walk_jog
    clip, segs = join_clips([walk, jog, walk], 3, ["walk", "jog", "walk"])
    assert segs == (("walk", 0, 40), ("jog", 40, 70), ("walk", 70, 110))
    assert np.linalg.norm(np.diff(clip.root_translation[:, :2], axis=0), axis=1).max() < 200.0


def test_joined_take_renders(tmp_path):
    from fasttrack.config import load_config
    from fasttrack.studio.take import render_take
    from fasttrack.take import read_take
    text = f"""
name: join_tiny
output: {tmp_path / 'run'}
data:
  fps: 30
  blend: 3
  test:
    - {{file: {AMC / '30fps/35_29.amc'}, skeleton: {ASF}, label: walk}}
  join:
    - name: walk_to_jog
      parts:
        - {{file: {AMC / '30fps/35_29.amc'}, skeleton: {ASF}, label: walk, start: 60, stop: 65}}
        - {{file: {AMC / '30fps/35_18.amc'}, skeleton: {ASF}, label: jog, start: 5, stop: 9}}
studio:
  rig: quad
  fps: 30
  cameras: [BW1, BW2]
  image_size: [320, 240]
  background_frames: 2
"""
    cfg_path = tmp_path / "join.yaml"
    cfg_path.write_text(text)
    cfg = load_config(cfg_path)
    take = render_take(cfg.studio, cfg.data, tmp_path / "take", name=cfg.name)
    assert take.n_frames == 9
    back = read_take(tmp_path / "take", need_truth=True)
    assert back.synthetic is True
    assert back.segments == (("walk", 0, 5), ("jog", 5, 9))
    assert back.info["synthetic"] is True and back.info["segments"] == [["walk", 0, 5], ["jog", 5, 9]]
    assert back.read_video("BW1").shape[0] == 9
    # a plain take: one segment, not synthetic
    plain = render_take(cfg.studio, cfg.data.__class__(**{**cfg.data.__dict__, "join": ()}), tmp_path / "plain",
                        frames=3, name=cfg.name)
    assert plain.synthetic is False and plain.segments == (("walk", 0, 3),)


def test_splice_unchanged_against_stored_expectation():
    """transition_35's splice (35_29 60:105 + 35_18 8:36, blend 4): values as before the phase builder."""
    import hashlib
    walk = read_mocap(AMC / "30fps/35_29.amc", ASF).frames(60, 105)
    jog = read_mocap(AMC / "30fps/35_18.amc", ASF).frames(8, 36)
    clip, segs = join_clips([walk, jog], 4, ["walk", "jog"])
    h = lambda a: hashlib.sha1(np.round(a, 6).tobytes()).hexdigest()[:16]
    assert segs == (("walk", 0, 45), ("jog", 45, 73))
    assert h(clip.rotations) == "b23f625969654f78"
    assert h(clip.root_translation) == "3c9fd3be7d52b3b0"


def test_join_spec_default_is_the_splice(walk_jog):
    from fasttrack.motion.join import join_spec_clips
    from fasttrack.motion.settings import JoinSpec, SequenceSpec
    walk, jog = walk_jog
    spec = JoinSpec(name="j", parts=(SequenceSpec(file=Path("a.amc"), label="walk"),
                                     SequenceSpec(file=Path("b.amc"), label="jog")))
    assert spec.method == "splice"
    got, segs = join_spec_clips([walk, jog], spec, 4)
    ref, rsegs = join_clips([walk, jog], 4, ["walk", "jog"])
    np.testing.assert_array_equal(got.rotations, ref.rotations)
    np.testing.assert_array_equal(got.root_translation, ref.root_translation)
    assert segs == rsegs


def test_new_join_settings_leave_stamps_alone():
    """The phase / label / hold settings are left out of stamps at their defaults (and in when set)."""
    import dataclasses
    from fasttrack.experiment.artefacts import stamp, stamped_dict
    from fasttrack.motion.settings import JoinSpec, SequenceSpec
    seq = SequenceSpec(file=Path("a.amc"), label="walk")
    d = stamped_dict((seq,))[0]
    assert not {"labels", "label_names", "label_rate", "hold", "sway", "seed"} & set(d)
    js = JoinSpec(name="j", parts=(seq, seq))
    assert not {"method", "blend_seconds"} & set(stamped_dict(js))
    assert stamp(dataclasses.replace(js, method="phase")) != stamp(js)
    assert stamp((dataclasses.replace(seq, hold=2.0),)) != stamp((seq,))


def test_phase_join_of_shipped_walk_and_jog(walk_jog):
    """35_29 → 35_18 phase-joined over ~1 s: alternating touch-downs, speed ramp walk → jog."""
    from fasttrack.motion.gait import analyse
    from fasttrack.motion.join import phase_join_clips
    walk = read_mocap(AMC / "30fps/35_29.amc", ASF).frames(45, 125)
    jog = read_mocap(AMC / "30fps/35_18.amc", ASF)
    clip, segs, (info,) = phase_join_clips([walk, jog], 1.0, ["walk", "jog"])
    assert info.stop - info.start >= 30 and info.phase_error < 0.02
    assert np.all(np.diff(analyse(clip).touchdown_phase) == 0.5)
    v = info.speeds * clip.fps / 1000.0
    assert np.all(np.diff(v) >= -1e-9) and v[0] < 1.4 and v[-1] > 2.8
    assert segs[0] == ("walk", 0, segs[1][1]) and segs[1][2] == clip.n_frames
