"""Body model and forward kinematics: kernel vs NumPy reference, hand-computed poses, cones, validity."""
import numba
import numpy as np
import pytest

from fasttrack.body.kinematics import (_axis_distance, cones, collision_min_distance, fk_reference,
                                       forward_kinematics, markers, pose_cones, pose_markers, validity)
from fasttrack.body.model import (DOF, DOF_INDEX, DOF_LOWER, DOF_UPPER, FRAME_INDEX, MARKER_INDEX, N_DOF,
                                  N_FRAMES, N_MARKERS, N_SEGMENTS, ROOT_XY, ROOT_YAW, ROOT_Z, SEGMENT_INDEX,
                                  body_from_lengths, rest_pose)
from fasttrack.errors import InputError

BODY = body_from_lengths(1750.0)
M, S, F = MARKER_INDEX, SEGMENT_INDEX, FRAME_INDEX


def random_poses(rng, P, spread=1.0):
    """Poses with every angle drawn in its limits (widened by ``spread``) and a random root."""
    lo = np.where(np.isfinite(DOF_LOWER), DOF_LOWER, -4 * np.pi)
    hi = np.where(np.isfinite(DOF_UPPER), DOF_UPPER, 4 * np.pi)
    mid, half = (lo + hi) / 2, (hi - lo) / 2 * spread
    x = rng.uniform(mid - half, mid + half, size=(P, N_DOF))
    x[:, list(ROOT_XY)] = rng.uniform(-5000, 5000, size=(P, 2))
    x[:, ROOT_Z] = rng.uniform(500, 1500, size=P)
    return x


def pose(**dofs):
    x = rest_pose(1000.0)
    for k, v in dofs.items():
        x[DOF_INDEX[k]] = v
    return x


def mk(x, body=BODY):
    return pose_markers(x, body)[0]


# ------------------------------------------------------------------------------------------- kernel

@pytest.mark.parametrize("body", [BODY, body_from_lengths(1600.0, thigh=400.0, l_hip_offset=(10.0, 90.0, -70.0),
                                                          r_shoulder_offset=(-5.0, -180.0, -30.0))])
@pytest.mark.reference
def test_fk_kernel_matches_reference(body):
    rng = np.random.default_rng(0)
    x = random_poses(rng, 257, spread=1.3)
    R, t = forward_kinematics(x, body)
    Rr, tr = fk_reference(x, body)
    assert R.shape == (257, N_FRAMES, 3, 3) and t.shape == (257, N_FRAMES, 3)
    np.testing.assert_allclose(R, Rr, rtol=0, atol=1e-12)
    np.testing.assert_allclose(t, tr, rtol=0, atol=1e-9)
    # rotations stay orthonormal with det +1
    np.testing.assert_allclose(np.einsum("pfji,pfjk->pfik", R, R), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)


def test_fk_accepts_one_pose_and_rejects_bad_shapes():
    R, t = forward_kinematics(rest_pose(), BODY)
    assert R.shape == (1, N_FRAMES, 3, 3)
    with pytest.raises(InputError, match=r"expected shape \(P, 40\)"):
        forward_kinematics(np.zeros((3, 39)), BODY)


# ------------------------------------------------------------------------------------------- hand-computed poses

def test_rest_pose_markers_from_offsets():
    o, L = BODY.offsets, BODY.seg_length
    z0 = 1000.0
    m = mk(rest_pose(z0))
    neck = z0 + o[F["torso"], 2] + o[F["head"], 2]
    np.testing.assert_allclose(m[M["pelvis"]], (0, 0, z0))
    np.testing.assert_allclose(m[M["thorax"]], (0, 0, neck))
    np.testing.assert_allclose(m[M["head"]], (0, 0, neck + L[S["head"]]))
    for side, sgn in (("l", 1), ("r", -1)):
        sh = z0 + o[F["torso"], 2] + o[F[f"{side}_clavicle"], 2] + o[F[f"{side}_upper_arm"], 2]
        y_sh = o[F[f"{side}_upper_arm"], 1]
        assert sgn * y_sh > 0
        np.testing.assert_allclose(m[M[f"{side}_shoulder"]], (0, y_sh, sh))
        np.testing.assert_allclose(m[M[f"{side}_elbow"]], (0, y_sh, sh - L[S[f"{side}_upper_arm"]]))
        np.testing.assert_allclose(m[M[f"{side}_wrist"]], (0, y_sh, sh - L[S[f"{side}_upper_arm"]]
                                                          - L[S[f"{side}_lower_arm"]]))
        hip = o[F[f"{side}_thigh"]] + (0, 0, z0)
        assert sgn * hip[1] > 0
        np.testing.assert_allclose(m[M[f"{side}_hip"]], hip)
        np.testing.assert_allclose(m[M[f"{side}_knee"]], hip - (0, 0, L[S[f"{side}_thigh"]]))
        np.testing.assert_allclose(m[M[f"{side}_ankle"]], hip - (0, 0, L[S[f"{side}_thigh"]] + L[S[f"{side}_shin"]]))


def test_knee_flexion_moves_the_ankle_back_and_hip_flexion_the_knee_forward():
    shin, thigh = BODY.seg_length[S["l_shin"]], BODY.seg_length[S["l_thigh"]]
    m = mk(pose(l_knee_y=np.pi / 2))
    np.testing.assert_allclose(m[M["l_ankle"]] - m[M["l_knee"]], (-shin, 0, 0), atol=1e-9)   # flexed knee: foot back
    m0 = mk(pose())
    np.testing.assert_allclose(m[M["r_ankle"]], m0[M["r_ankle"]])
    m = mk(pose(r_hip_y=-np.pi / 2))
    np.testing.assert_allclose(m[M["r_knee"]] - m[M["r_hip"]], (thigh, 0, 0), atol=1e-9)      # flexed hip: knee forward


def test_yaw_turns_forward_to_plus_y_and_pitch_leans_forward():
    shin = BODY.seg_length[S["l_shin"]]
    x = pose(root_yaw=np.pi / 2, l_knee_y=np.pi / 2)
    x[list(ROOT_XY)] = (300.0, -200.0)
    R, t = forward_kinematics(x, BODY)
    np.testing.assert_allclose(R[0, 0] @ (1, 0, 0), (0, 1, 0), atol=1e-15)        # body forward = world +y
    m = markers(R, t, BODY)[0]
    np.testing.assert_allclose(m[M["l_ankle"]] - m[M["l_knee"]], (0, -shin, 0), atol=1e-9)
    hw = BODY.offsets[F["l_thigh"], 1]
    np.testing.assert_allclose(m[M["l_hip"]][:2], (300.0 - hw, -200.0), atol=1e-9)   # the left side is world −x
    m = mk(pose(root_pitch=0.3))
    h = m[M["thorax"]] - m[M["pelvis"]]
    np.testing.assert_allclose(h, np.linalg.norm(h) * np.array([np.sin(0.3), 0, np.cos(0.3)]), atol=1e-9)


def test_elbow_cases():
    L = BODY.seg_length
    m = mk(pose(l_elbow_y=-np.pi / 2))
    np.testing.assert_allclose(m[M["l_wrist"]] - m[M["l_elbow"]], (L[S["l_lower_arm"]], 0, 0), atol=1e-9)
    # elbow_z twists the forearm about its own axis: the wrist stays, the hand's hinge axis turns
    c = pose_cones(np.stack([pose(l_wrist_y=-np.pi / 2), pose(l_elbow_z=np.pi / 2, l_wrist_y=-np.pi / 2)]), BODY)
    np.testing.assert_allclose(c[0, S["l_hand"], 0], c[1, S["l_hand"], 0], atol=1e-9)
    np.testing.assert_allclose(c[0, S["l_hand"], 1] - c[0, S["l_hand"], 0], (L[S["l_hand"]], 0, 0), atol=1e-9)
    np.testing.assert_allclose(c[1, S["l_hand"], 1] - c[1, S["l_hand"], 0], (0, L[S["l_hand"]], 0), atol=1e-9)


@pytest.mark.parametrize("side", ["l", "r"])
def test_clavicle_cases(side):
    o = BODY.offsets[F[f"{side}_upper_arm"]]                     # shoulder point in the clavicle frame
    neck = mk(pose())[M["thorax"]]                                 # the clavicle frames start at the neck base
    a = 0.3
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    np.testing.assert_allclose(mk(pose(**{f"{side}_clavicle_x": a}))[M[f"{side}_shoulder"]], neck + rx @ o, atol=1e-9)
    m = mk(pose(**{f"{side}_clavicle_z": a}))
    np.testing.assert_allclose(m[M[f"{side}_shoulder"]], neck + rz @ o, atol=1e-9)
    # the whole arm follows the clavicle
    np.testing.assert_allclose(m[M[f"{side}_elbow"]] - m[M[f"{side}_shoulder"]],
                               (0, 0, -BODY.seg_length[S[f"{side}_upper_arm"]]), atol=1e-9)


# ------------------------------------------------------------------------------------------- markers and cones

@pytest.mark.reference
def test_markers_and_cones_consistent():
    rng = np.random.default_rng(1)
    x = random_poses(rng, 33)
    R, t = forward_kinematics(x, BODY)
    m = markers(R, t, BODY)
    c = cones(R, t, BODY)
    assert m.shape == (33, N_MARKERS, 3) and c.shape == (33, N_SEGMENTS, 4, 3)
    np.testing.assert_array_equal(m, pose_markers(x, BODY))
    np.testing.assert_array_equal(c, pose_cones(x, BODY))
    for seg, marker in (("l_thigh", "l_knee"), ("r_thigh", "r_knee"), ("l_shin", "l_ankle"), ("r_shin", "r_ankle"),
                        ("l_upper_arm", "l_elbow"), ("r_lower_arm", "r_wrist"), ("torso", "thorax"),
                        ("head", "head")):
        np.testing.assert_allclose(c[:, S[seg], 1], m[:, M[marker]], atol=1e-9)
    for seg, marker in (("pelvis", "pelvis"), ("l_thigh", "l_hip"), ("r_upper_arm", "r_shoulder")):
        np.testing.assert_allclose(c[:, S[seg], 0], m[:, M[marker]], atol=1e-9)
    axis = c[:, :, 1] - c[:, :, 0]
    np.testing.assert_allclose(np.linalg.norm(axis, axis=-1), np.broadcast_to(BODY.seg_length, (33, N_SEGMENTS)))
    u, v = c[:, :, 2], c[:, :, 3]
    np.testing.assert_allclose(np.linalg.norm(u, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(v, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("psi,psi->ps", u, v), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("psi,psi->ps", u, axis), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.einsum("psi,psi->ps", v, axis), 0.0, atol=1e-9)


# ------------------------------------------------------------------------------------------- validity

@pytest.mark.reference
def test_segment_distance_matches_brute_force():
    rng = np.random.default_rng(2)
    g = np.linspace(0, 1, 401)
    cases = [rng.normal(size=(4, 3)) for _ in range(40)]
    base = rng.normal(size=(2, 3))
    cases.append(np.array([base[0], base[1], base[0] + 0.3, base[1] + 0.3]))                 # parallel
    cases.append(np.array([base[0], base[0], base[1], base[1] + 1.0]))                       # a point
    cases.append(np.array([base[0], base[0], base[1], base[1]]))                             # two points
    for p0, p1, q0, q1 in cases:
        d = _axis_distance(np.array([[p0, p1], [q0, q1]]), 0, 1)
        P = p0 + g[:, None] * (p1 - p0)
        Q = q0 + g[:, None] * (q1 - q0)
        brute = np.sqrt(((P[:, None] - Q[None]) ** 2).sum(-1)).min()
        assert d <= brute + 1e-12
        assert brute - d < 5e-3


@pytest.mark.reference
def test_validity_limits_nan_and_rest():
    assert validity(rest_pose(), BODY).tolist() == [True]
    bad = []
    for k, dof in enumerate(DOF):
        for lim, eps in ((dof.upper, 1e-6), (dof.lower, -1e-6)):
            if np.isfinite(lim):
                x = rest_pose()
                x[k] = lim + eps
                bad.append(x)
    for k in (0, ROOT_YAW, DOF_INDEX["l_knee_y"], N_DOF - 1):
        x = rest_pose()
        x[k] = np.nan
        bad.append(x)
    assert len(bad) == 2 * (N_DOF - 4) + 4
    assert not validity(np.array(bad), BODY).any()
    x = rest_pose()
    x[DOF_INDEX["l_knee_y"]] = DOF_UPPER[DOF_INDEX["l_knee_y"]]                              # on the limit: allowed
    x[ROOT_YAW] = 40.0                                                                        # yaw is unbounded
    assert validity(x, BODY).tolist() == [True]


def test_validity_rejects_crossed_legs_and_arms():
    hw = BODY.offsets[F["l_thigh"], 1]
    leg = BODY.seg_length[S["l_thigh"]] + BODY.seg_length[S["l_shin"]]
    cross = -np.arcsin(2 * hw / leg)                       # left ankle onto the right ankle
    m = mk(pose(l_hip_x=cross))
    np.testing.assert_allclose(m[M["l_ankle"]][1], m[M["r_ankle"]][1], atol=1e-9)
    sh = BODY.offsets[F["l_upper_arm"], 1]
    arm = BODY.seg_length[S["l_upper_arm"]] + BODY.seg_length[S["l_lower_arm"]]
    arm_cross = -np.arcsin(2 * sh / arm)                    # left wrist onto the right wrist
    x = np.stack([pose(l_hip_x=cross), pose(l_hip_x=0.1 * cross), pose(l_shoulder_x=arm_cross),
                  pose(l_shoulder_x=0.2 * arm_cross)])
    assert validity(x, BODY).tolist() == [False, True, False, True]
    # an explicit cone array gives the same answer
    assert validity(x, BODY, pose_cones(x, BODY)).tolist() == [False, True, False, True]
    assert np.all(collision_min_distance(BODY) > 0)


def test_same_results_with_one_and_two_threads():
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 numba threads")
    rng = np.random.default_rng(3)
    x = np.concatenate([random_poses(rng, 151, spread=1.2), random_poses(rng, 150, spread=0.2)])
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        R1, t1 = forward_kinematics(x, BODY)
        v1 = validity(x, BODY)
        numba.set_num_threads(2)
        R2, t2 = forward_kinematics(x, BODY)
        v2 = validity(x, BODY)
    finally:
        numba.set_num_threads(old)
    np.testing.assert_array_equal(R1, R2)
    np.testing.assert_array_equal(t1, t2)
    np.testing.assert_array_equal(v1, v2)
    assert 0 < v1.sum() < len(v1)


@pytest.mark.reference
def test_cones_kernel_matches_numpy_reference():
    from fasttrack.body.kinematics import cones, cones_reference, forward_kinematics
    from fasttrack.body.model import body_from_lengths
    b = body_from_lengths(1700.0)
    x = np.random.default_rng(11).normal(0, 0.6, (33, 40))
    R, t = forward_kinematics(x, b)
    np.testing.assert_allclose(cones(R, t, b), cones_reference(R, t, b), rtol=0, atol=1e-9)


@pytest.mark.reference
def test_fused_kinematics_equals_fk_cones_validity():
    from fasttrack.body.kinematics import cones, forward_kinematics, pose_cones_validity, validity
    from fasttrack.body.model import DOF_INDEX, body_from_lengths, rest_pose
    body = body_from_lengths(1700.0)
    rng = np.random.default_rng(4)
    x = np.tile(rest_pose(body), (300, 1))
    x[:, 3:] += rng.normal(0, 0.4, (300, 37))                  # many out of limits or colliding
    x[:, :3] += rng.normal(0, 100, (300, 3))
    x[0] = rest_pose(body)                                      # exact zeros
    x[1, 5] = np.nan
    x[2, 0] = np.inf                                            # root x is unbounded: inf passes the limits
    x[3, DOF_INDEX["root_yaw"]] = -np.inf
    R, t = forward_kinematics(x, body)
    c0 = cones(R, t, body)
    v0 = validity(x, body, c0) & np.isfinite(c0).all(axis=(1, 2, 3))
    c1, v1 = pose_cones_validity(x, body)
    assert 0.1 < v1.mean() < 0.9
    np.testing.assert_array_equal(v1, v0)
    np.testing.assert_array_equal(c1[v1].view(np.int64), c0[v1].view(np.int64))     # bit for bit
    c2, v2 = pose_cones_validity(x, body, c1, v1)               # buffers are reused
    assert c2 is c1 and v2 is v1
    c3, v3 = pose_cones_validity(x, body, parallel=True)        # the parallel driver: the same numbers
    np.testing.assert_array_equal(v3, v0)
    np.testing.assert_array_equal(c3[v3].view(np.int64), c0[v3].view(np.int64))
