"""The likelihood kernel vs the full-frame NumPy reference, its shape around the true pose, edge cases."""
from __future__ import annotations

from dataclasses import replace

import numba
import numpy as np
import pytest

from fasttrack.body import DOF_INDEX, body_from_lengths, pose_cones, rest_pose
from fasttrack.errors import InputError
from fasttrack.vision import naive
from fasttrack.vision.camera import look_at
from fasttrack.vision.likelihood import FrameObservation, likelihood_energies, log_likelihood
from fasttrack.vision.settings import LikelihoodSettings

BODY = body_from_lengths()
TRUE = rest_pose()
TRUE[DOF_INDEX["l_shoulder_x"]] = 0.5           # arms away from the torso, one knee bent
TRUE[DOF_INDEX["r_shoulder_x"]] = -0.4
TRUE[DOF_INDEX["l_knee_y"]] = 0.6
TRUE[DOF_INDEX["l_hip_y"]] = -0.3
# four cameras around a 3 × 4 m capture volume, looking at its centre
CAMERAS = tuple(look_at(f"C{i + 1}", (x, y, 2000.0), (0.0, 0.0, 900.0))
                for i, (x, y) in enumerate([(3500, 2800), (-3500, 2800), (-3500, -2800), (3500, -2800)]))
SETTINGS = LikelihoodSettings()


@pytest.fixture(scope="module")
def obs():
    return naive.make_synthetic_observation(TRUE, BODY, CAMERAS, scale=0.25)


def perturbed(rng, P, scale=1.0):
    poses = np.tile(TRUE, (P, 1))
    poses[:, :3] += rng.normal(0, 60 * scale, (P, 3))
    poses[:, 3:] += rng.normal(0, 0.15 * scale, (P, 37))
    return poses


def test_synthetic_observation_shapes(obs):
    assert obs.fg.shape == (4, 120, 160) and obs.fg.dtype == np.uint8
    assert obs.edge_dt.dtype == np.float32
    assert all(c.width == 160 and c.height == 120 for c in obs.cameras)
    assert (obs.fg.sum(axis=(1, 2)) > 200).all()
    assert (obs.edge_dt.min(axis=(1, 2)) == 0).all()        # edges exist in every view


@pytest.mark.parametrize("weights", [(0.0, 1.0, 1.0), (1.0, 0.0, 0.5)])
def test_kernel_equals_full_frame_reference_exactly(obs, weights):
    rng = np.random.default_rng(0)
    poses = perturbed(rng, 24)
    poses[1] = TRUE
    poses[2, 2] += 30000.0                                  # far above every image: early-out path
    cones = pose_cones(poses, BODY)
    valid = np.ones(24, dtype=bool)
    valid[5] = False
    st = replace(SETTINGS, silhouette=weights[0], bidirectional=weights[1], edge=weights[2])
    logp, E = likelihood_energies(cones, BODY.radii, valid, obs, st)
    ref_logp, ref_E = naive.likelihood_reference(cones, BODY.radii, valid, obs, st)
    np.testing.assert_array_equal(E, ref_E)
    np.testing.assert_array_equal(logp, ref_logp)
    np.testing.assert_array_equal(log_likelihood(cones, BODY.radii, valid, obs, st), logp)
    assert logp[5] == -np.inf and np.isnan(E[5]).all()
    np.testing.assert_array_equal(E[2, :, :2], 1.0)        # nothing of S overlaps F


def test_kernel_equals_reference_with_distorted_cameras(obs):
    # Bouguet distortion and skew (the distorted projection loop, the checked hull path)
    kc = np.array([-0.25, 0.08, 0.002, -0.001, 0.01])
    cams = tuple(replace(c, kc=kc, alpha=0.004) for c in obs.cameras)
    o2 = FrameObservation(fg=obs.fg, edge_dt=obs.edge_dt, cameras=cams)
    cones = pose_cones(perturbed(np.random.default_rng(3), 12), BODY)
    logp, E = likelihood_energies(cones, BODY.radii, None, o2, SETTINGS)
    ref_logp, ref_E = naive.likelihood_reference(cones, BODY.radii, np.ones(12, bool), o2, SETTINGS)
    np.testing.assert_array_equal(E, ref_E)
    np.testing.assert_array_equal(logp, ref_logp)


def test_cv2_reference_is_close(obs):
    rng = np.random.default_rng(1)
    cones = pose_cones(perturbed(rng, 6), BODY)
    _, E = likelihood_energies(cones, BODY.radii, None, obs, SETTINGS)
    _, E2 = naive.likelihood_reference(cones, BODY.radii, np.ones(6, bool), obs, SETTINGS,
                                       rasterizer="cv2", outlines="cv2")
    assert np.abs(E - E2)[..., :2].max() < 0.08              # boundary pixels only
    assert np.abs(E - E2)[..., 2].max() < 0.02


@pytest.mark.parametrize("dof,step", [("root_x", 40.0), ("root_y", 40.0), ("root_z", 40.0), ("root_yaw", 0.12),
                                      ("l_shoulder_x", 0.25), ("r_knee_y", 0.35), ("abdomen_z", 0.25)])
def test_likelihood_peaks_at_the_true_pose(dof, step):
    obs = naive.make_synthetic_observation(TRUE, BODY, CAMERAS, scale=0.5)
    k = DOF_INDEX[dof]
    deltas = step * np.array([-3, -2, -1, 0, 1, 2, 3], dtype=float)
    poses = np.tile(TRUE, (len(deltas), 1))
    poses[:, k] += deltas
    logp = log_likelihood(pose_cones(poses, BODY), BODY.radii, None, obs, SETTINGS)
    assert np.argmax(logp) == 3
    assert logp[0] < logp[1] < logp[3] and logp[6] < logp[5] < logp[3]


def test_behind_camera_gets_worst_energies(obs):
    inside = replace(CAMERAS[0], T=-CAMERAS[0].R @ np.array([0.0, 0.0, 900.0])).scaled(0.25)
    o2 = FrameObservation(fg=obs.fg[:1], edge_dt=obs.edge_dt[:1], cameras=(inside,))
    cones = pose_cones(TRUE[None], BODY)
    logp, E = likelihood_energies(cones, BODY.radii, None, o2, SETTINGS)
    np.testing.assert_array_equal(E, 1.0)
    assert logp[0] == pytest.approx(-(1.0 + 1.0) / SETTINGS.sigma ** 2)


def test_empty_foreground_conventions(obs):
    o2 = FrameObservation(fg=np.zeros_like(obs.fg), edge_dt=obs.edge_dt, cameras=obs.cameras)
    cones = pose_cones(TRUE[None], BODY)
    _, E = likelihood_energies(cones, BODY.radii, None, o2, SETTINGS)
    np.testing.assert_array_equal(E[0, :, 0], 1.0)          # all of S is unexplained
    np.testing.assert_array_equal(E[0, :, 1], 0.5)          # no F to miss


def test_same_results_at_one_and_two_threads(obs):
    rng = np.random.default_rng(2)
    cones = pose_cones(perturbed(rng, 37), BODY)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a = likelihood_energies(cones, BODY.radii, None, obs, SETTINGS)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        b = likelihood_energies(cones, BODY.radii, None, obs, SETTINGS)
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_observation_and_input_errors(obs):
    with pytest.raises(InputError, match="camera C1 is 640x480 but the images are 160x120"):
        FrameObservation(fg=obs.fg, edge_dt=obs.edge_dt, cameras=CAMERAS)
    with pytest.raises(InputError, match="4 image"):
        FrameObservation(fg=obs.fg, edge_dt=obs.edge_dt, cameras=obs.cameras[:2])
    with pytest.raises(InputError, match="edge_dt"):
        FrameObservation(fg=obs.fg, edge_dt=obs.edge_dt[:, :5], cameras=obs.cameras)
    cones = pose_cones(TRUE[None], BODY)
    with pytest.raises(InputError, match="cones"):
        log_likelihood(cones[:, :, :3], BODY.radii, None, obs, SETTINGS)
    with pytest.raises(InputError, match="valid"):
        log_likelihood(cones, BODY.radii, np.ones(3, bool), obs, SETTINGS)
    with pytest.raises(InputError, match="radii"):
        log_likelihood(cones, BODY.radii[:3], None, obs, SETTINGS)
    bad = np.concatenate([cones, cones])
    bad[1, 4, 0, 2] = np.nan                                 # a NaN pose not flagged invalid
    logp = log_likelihood(bad, BODY.radii, None, obs, SETTINGS)
    assert np.isfinite(logp[0]) and logp[1] == -np.inf


def test_kernels_take_their_inputs_as_named_tuples_and_match_the_reference(obs):
    # the two likelihood kernels called directly with their NamedTuple inputs, against the NumPy reference
    import fasttrack.kernels as kernels
    from fasttrack.body.kinematics import pose_cones_validity
    from fasttrack.tracking.scoring import BodyTables, body_tables, pose_likelihood_kernel
    from fasttrack.vision.likelihood import KernelInputs, kernel_inputs, likelihood_kernel
    assert kernels.likelihood_kernel is likelihood_kernel and kernels.pose_likelihood_kernel is pose_likelihood_kernel
    rng = np.random.default_rng(11)
    poses = perturbed(rng, 20, scale=2.0)
    poses[3, 0] = np.nan
    cones, valid = pose_cones_validity(poses, BODY)
    assert valid.any() and not valid.all()
    st = replace(SETTINGS, silhouette=0.3, bidirectional=1.0, edge=0.7)
    inp = kernel_inputs(obs, st, need_sil=True, need_edge=True)
    assert isinstance(inp, KernelInputs) and inp.need_sil and inp.need_edge and inp.cams.shape[0] == 4
    ref_logp, ref_E = naive.likelihood_reference(cones, BODY.radii, valid, obs, st)
    E = np.empty((20, 4, 3))
    logp = np.empty(20)
    likelihood_kernel(cones, np.ascontiguousarray(BODY.radii), valid, inp, E, logp)
    np.testing.assert_array_equal(E, ref_E)
    np.testing.assert_array_equal(logp, ref_logp)
    tables = body_tables(BODY)
    assert isinstance(tables, BodyTables) and np.array_equal(tables.radii, BODY.radii)
    v2, E2, logp2 = np.empty(20, dtype=bool), np.empty((20, 4, 3)), np.empty(20)
    pose_likelihood_kernel(np.ascontiguousarray(poses), tables, inp, v2, E2, logp2)
    np.testing.assert_array_equal(v2, valid)
    np.testing.assert_array_equal(E2, ref_E)
    np.testing.assert_array_equal(logp2, ref_logp)
    # need_edge off: E_edge is not computed (1), the silhouette terms are unchanged
    off = inp._replace(need_edge=False)
    likelihood_kernel(cones, np.ascontiguousarray(BODY.radii), valid, off, E, logp)
    np.testing.assert_array_equal(E[valid, :, :2], ref_E[valid, :, :2])
    assert (E[valid, :, 2] == 1.0).all() and not (ref_E[valid, :, 2] == 1.0).all()
