"""Invariant representation (paper §5.1) and z-scoring: hand cases, invariance, exact round trips."""
import dataclasses

import numpy as np
import pytest

from fasttrack.body.model import DOF_INDEX, N_DOF, ROOT_XY, ROOT_YAW, ROOT_Z, body_from_lengths
from fasttrack.body.kinematics import pose_markers
from fasttrack.motion.representation import (ABSOLUTE_DOF, STD_FLOOR, Normalizer, from_invariant,
                                             step_from_invariant, step_to_invariant, to_invariant, wrap_angle)

RX, RY = ROOT_XY


def turning_walk(rng, T=600, turn=0.12, speed=20.0):
    """Global poses with a wandering yaw that makes many full turns (|Δyaw| < π, unwrapped)."""
    p = np.zeros((T, N_DOF))
    rate = turn * np.sin(np.arange(T) / 37.0) + turn + 0.02 * rng.standard_normal(T)
    p[:, ROOT_YAW] = 2.5 + np.cumsum(rate)              # starts near +π, ends many turns later
    step_f = speed + 3 * rng.standard_normal(T)
    step_l = 2 * rng.standard_normal(T)
    for t in range(1, T):
        c, s = np.cos(p[t - 1, ROOT_YAW]), np.sin(p[t - 1, ROOT_YAW])
        p[t, RX] = p[t - 1, RX] + c * step_f[t] - s * step_l[t]
        p[t, RY] = p[t - 1, RY] + s * step_f[t] + c * step_l[t]
    p[:, RX] += 3000.0
    p[:, RY] -= 1500.0
    p[:, ROOT_Z] = 950 + 10 * np.sin(np.arange(T) / 5.0)
    others = np.setdiff1d(np.arange(N_DOF), [RX, RY, ROOT_Z, ROOT_YAW])
    p[:, others] = 0.3 * np.sin(np.arange(T)[:, None] / 9.0 + np.arange(others.size)[None, :])
    return p


def test_hand_computed_steps():
    p = np.zeros((3, N_DOF))
    p[0, [RX, RY, ROOT_YAW]] = (100.0, 200.0, np.pi / 2)          # facing world +y
    p[1, [RX, RY, ROOT_YAW]] = (100.0, 250.0, np.pi / 2 + 0.1)    # 50 mm straight ahead, turn left 0.1
    p[2, [RX, RY, ROOT_YAW]] = (70.0, 250.0 + 0.0, np.pi / 2 + 0.1)
    p[:, DOF_INDEX["l_knee_y"]] = (0.1, 0.2, 0.3)
    p[:, ROOT_Z] = (900, 910, 920)
    v = to_invariant(p)
    assert v.shape == (2, N_DOF)
    assert v[0, RX] == pytest.approx(50.0, abs=1e-12)      # forward
    assert v[0, RY] == pytest.approx(0.0, abs=1e-12)       # lateral
    assert v[0, ROOT_YAW] == pytest.approx(0.1, abs=1e-15)
    # second step: 30 mm along world −x while facing (cos(π/2+0.1), sin(π/2+0.1)); left is (−sin, cos)
    psi = np.pi / 2 + 0.1
    assert v[1, RX] == pytest.approx(-30.0 * np.cos(psi), abs=1e-12)
    assert v[1, RY] == pytest.approx(30.0 * np.sin(psi), abs=1e-12)   # mostly to the left
    assert v[1, ROOT_YAW] == 0.0
    # absolute dims are the current frame's values
    np.testing.assert_array_equal(v[:, ABSOLUTE_DOF], p[1:, ABSOLUTE_DOF])
    assert v[1, DOF_INDEX["l_knee_y"]] == 0.3 and v[1, ROOT_Z] == 920


def test_yaw_rate_wraps_across_pi():
    p = np.zeros((3, N_DOF))
    p[:, ROOT_YAW] = (np.pi - 0.05, -np.pi + 0.05, np.pi - 0.02)    # folded angles: +0.1 then −0.07
    v = to_invariant(p)
    np.testing.assert_allclose(v[:, ROOT_YAW], (0.1, -0.07), atol=1e-14)


def test_wrap_angle_leaves_inside_values_untouched():
    d = np.array([-np.pi, -3.0, 0.0, 1e-300, 3.14159, np.pi, 4.0, -4.0, 7 * np.pi])
    w = wrap_angle(d)
    np.testing.assert_array_equal(w[:5], d[:5])
    assert np.all((w >= -np.pi) & (w < np.pi))
    np.testing.assert_allclose(np.cos(w), np.cos(d), atol=1e-14)
    np.testing.assert_allclose(np.sin(w), np.sin(d), atol=1e-14)


def test_round_trip_over_many_turns():
    rng = np.random.default_rng(0)
    p = turning_walk(rng)
    assert p[:, ROOT_YAW].max() - p[:, ROOT_YAW].min() > 8 * np.pi          # several full turns
    assert np.any(p[:, ROOT_YAW] > np.pi)
    q = from_invariant(to_invariant(p), p[0])
    assert q.shape == p.shape
    np.testing.assert_array_equal(q[0], p[0])
    np.testing.assert_array_equal(q[:, ABSOLUTE_DOF], p[:, ABSOLUTE_DOF])
    np.testing.assert_allclose(q[:, ROOT_YAW], p[:, ROOT_YAW], rtol=0, atol=1e-12)
    np.testing.assert_allclose(q[:, [RX, RY]], p[:, [RX, RY]], rtol=0, atol=1e-8)   # mm, over 600 frames


def test_round_trip_with_folded_yaw_is_the_same_pose():
    rng = np.random.default_rng(1)
    p = turning_walk(rng, T=300)
    folded = p.copy()
    folded[:, ROOT_YAW] = np.mod(p[:, ROOT_YAW] + np.pi, 2 * np.pi) - np.pi    # jumps of 2π mid-sequence
    assert np.any(np.abs(np.diff(folded[:, ROOT_YAW])) > np.pi)
    v = to_invariant(folded)
    np.testing.assert_allclose(v, to_invariant(p), rtol=0, atol=1e-9)
    q = from_invariant(v, folded[0])
    # continuous yaw, equal modulo 2π, hence the same body in the world
    np.testing.assert_allclose(np.exp(1j * q[:, ROOT_YAW]), np.exp(1j * folded[:, ROOT_YAW]), atol=1e-12)
    assert np.all(np.abs(np.diff(q[:, ROOT_YAW])) < np.pi)
    body = body_from_lengths(1700.0)
    np.testing.assert_allclose(pose_markers(q[::7], body), pose_markers(folded[::7], body), rtol=0, atol=1e-7)


def test_invariant_to_ground_plane_rigid_motion():
    rng = np.random.default_rng(2)
    p = turning_walk(rng, T=120)
    a, tx, ty = 2.1, -4000.0, 777.0
    q = p.copy()
    q[:, RX] = np.cos(a) * p[:, RX] - np.sin(a) * p[:, RY] + tx
    q[:, RY] = np.sin(a) * p[:, RX] + np.cos(a) * p[:, RY] + ty
    q[:, ROOT_YAW] = p[:, ROOT_YAW] + a
    np.testing.assert_allclose(to_invariant(q), to_invariant(p), rtol=0, atol=1e-9)


def test_step_decoder_equals_sequence_decoder_bit_for_bit():
    rng = np.random.default_rng(3)
    p = turning_walk(rng, T=80)
    v = to_invariant(p)
    seq = from_invariant(v, p[0])
    cur = p[0]
    for t in range(v.shape[0]):
        cur = step_from_invariant(v[t], cur)
        np.testing.assert_array_equal(cur, seq[t + 1])


def test_step_decoder_batch_matches_rows_and_keeps_inputs():
    rng = np.random.default_rng(4)
    prev = rng.normal(size=(9, N_DOF)) * 100
    inv = rng.normal(size=(9, N_DOF))
    prev0, inv0 = prev.copy(), inv.copy()
    out = step_from_invariant(inv, prev)
    assert out.shape == (9, N_DOF)
    np.testing.assert_array_equal(prev, prev0)
    np.testing.assert_array_equal(inv, inv0)
    for i in range(9):
        two = np.stack([prev[i], step_from_invariant(inv[i], prev[i])])
        np.testing.assert_allclose(to_invariant(two)[0, [RX, RY]], inv[i, [RX, RY]], atol=1e-10)
        np.testing.assert_array_equal(out[i], step_from_invariant(inv[i], prev[i]))
    with pytest.raises(ValueError, match="last axis"):
        step_from_invariant(inv[:, :39], prev)
    # the batched encoder inverts the batched decoder, for any leading shape
    np.testing.assert_allclose(step_to_invariant(out, prev), inv, rtol=0, atol=1e-9)
    p = turning_walk(np.random.default_rng(6), T=12)
    chains = np.stack([p, p[::-1]])                                   # (2, 12, 40)
    v = step_to_invariant(chains[:, 1:], chains[:, :-1])
    np.testing.assert_array_equal(v[0], to_invariant(p))
    np.testing.assert_array_equal(v[1], to_invariant(p[::-1]))


def test_shapes_and_short_sequences():
    p = np.zeros((1, N_DOF))
    v = to_invariant(p)
    assert v.shape == (0, N_DOF)
    np.testing.assert_array_equal(from_invariant(v, p[0]), p)
    with pytest.raises(ValueError, match=r"\(T, 40\)"):
        to_invariant(np.zeros((5, 39)))
    with pytest.raises(ValueError, match="first_pose"):
        from_invariant(np.zeros((5, 40)), np.zeros((2, 40)))


def test_normalizer_fit_encode_decode_and_dict():
    rng = np.random.default_rng(5)
    arrays = [rng.normal(3.0, 2.0, size=(n, N_DOF)) for n in (7, 30, 1)]
    for a in arrays:
        a[:, 10] = 0.25                                # never moves: σ would be 0
        a[:, 11] = 0.25 + 1e-9 * rng.standard_normal(len(a))
    nz = Normalizer.fit(arrays)
    allx = np.concatenate(arrays)
    np.testing.assert_allclose(nz.mean, allx.mean(axis=0), rtol=1e-14)
    moving = np.setdiff1d(np.arange(N_DOF), [10, 11])
    np.testing.assert_allclose(nz.std[moving], allx.std(axis=0)[moving], rtol=1e-14)
    assert nz.std[10] == STD_FLOOR[10] and nz.std[11] == STD_FLOOR[11]
    assert STD_FLOOR[ROOT_Z] == 1.0 and STD_FLOOR[DOF_INDEX["l_knee_y"]] == pytest.approx(np.pi / 180)
    z = nz.encode(allx)
    np.testing.assert_allclose(z[:, moving].mean(axis=0), 0.0, atol=1e-12)
    np.testing.assert_allclose(z[:, moving].std(axis=0), 1.0, atol=1e-12)
    np.testing.assert_allclose(nz.decode(z), allx, rtol=0, atol=1e-12)
    assert nz.encode(allx[0]).shape == (N_DOF,)
    back = Normalizer.from_dict(nz.to_dict())
    assert back == nz
    np.testing.assert_array_equal(back.std, nz.std)
    assert Normalizer.fit(arrays, floor=0.5).std[10] == 0.5
    with pytest.raises(dataclasses.FrozenInstanceError):
        nz.mean = np.zeros(N_DOF)
    with pytest.raises(ValueError):
        nz.mean[0] = 1.0                               # read-only arrays
    with pytest.raises(ValueError, match="std"):
        Normalizer(mean=np.zeros(N_DOF), std=np.zeros(N_DOF))
    with pytest.raises(ValueError, match="NaN"):
        Normalizer.fit([np.full((3, N_DOF), np.nan)])
    with pytest.raises(ValueError, match="non-empty"):
        Normalizer.fit([])
