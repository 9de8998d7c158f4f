"""The small-cone size rule (LikelihoodSettings.small_cone_px): fewer points per ellipse for cones
that are small in pixels, in the outline kernel, the likelihood kernel and the NumPy reference."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from fasttrack.body import DOF_INDEX, body_from_lengths, pose_cones, rest_pose
from fasttrack.errors import InputError
from fasttrack.vision import naive
from fasttrack.vision.camera import look_at
from fasttrack.vision.likelihood import likelihood_energies, log_likelihood
from fasttrack.vision.outline import cone_outlines
from fasttrack.vision.settings import LikelihoodSettings

BODY = body_from_lengths()
TRUE = rest_pose()
TRUE[DOF_INDEX["l_shoulder_x"]] = 0.5
TRUE[DOF_INDEX["r_knee_y"]] = 0.5
CAMERAS = tuple(look_at(f"C{i + 1}", (x, y, 2000.0), (0.0, 0.0, 900.0))
                for i, (x, y) in enumerate([(3500, 2800), (-3500, 2800), (-3500, -2800), (3500, -2800)]))
SMALL = replace(LikelihoodSettings(), small_cone_px=3.0, small_cone_samples=4)


@pytest.fixture(scope="module")
def obs():
    return naive.make_synthetic_observation(TRUE, BODY, CAMERAS, scale=0.25)


def perturbed(seed, P, scale=1.0):
    rng = np.random.default_rng(seed)
    poses = np.tile(TRUE, (P, 1))
    poses[:, :3] += rng.normal(0, 60 * scale, (P, 3))
    poses[:, 3:] += rng.normal(0, 0.15 * scale, (P, 37))
    return poses


def shoelace(poly) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


@pytest.mark.reference
def test_size_rule_matches_numpy_including_the_boundary(obs):
    cones = pose_cones(perturbed(0, 12), BODY)
    cam = obs.cameras[1]
    rho = naive.cone_pixel_radius(cones, BODY.radii, cam)
    assert np.isfinite(rho).all() and rho.min() > 0
    # thresholds between the radii, and exactly at some radii (a cone with ρ = threshold is not small)
    for thr in [float(np.median(rho)), float(rho[3, 4]), float(rho[0, 9]), float(rho.max()) * 2]:
        o = cone_outlines(cones, BODY.radii, cam, 8, thr, 4)
        want = naive.cone_samples(cones, BODY.radii, cam, 8, thr, 4)
        np.testing.assert_array_equal(o.samples, want)
        assert o.samples[3, 4] == (4 if rho[3, 4] < thr else 8)
    assert (cone_outlines(cones, BODY.radii, cam, 8).samples == 8).all()     # rule off


@pytest.mark.reference
def test_small_cone_outlines_are_hulls_of_their_samples(obs):
    cones = pose_cones(perturbed(1, 6), BODY)
    distorted = replace(obs.cameras[2], kc=np.array([-0.1, 0.02, 0.001, 0.0, 0.0]))
    for cam in (obs.cameras[0], distorted):
        o = cone_outlines(cones, BODY.radii, cam, 8, 3.0, 4)
        assert 0 < (o.samples == 4).sum() < o.samples.size              # a mix of small and large cones
        pts = {m: naive.cone_points(cones, BODY.radii, cam, m)[0] for m in (4, 8)}
        for p in range(cones.shape[0]):
            for s in range(15):
                m = int(o.samples[p, s])
                poly = o.polygon(p, s)
                ref = ConvexHull(pts[m][p, s])
                np.testing.assert_allclose(shoelace(poly), ref.volume, rtol=1e-9)
                ends = o.ends[p, s, :o.nverts[p, s]]
                assert set(ends.tolist()) == {0, 1}                      # hidx ≥ m ⇔ distal end
                assert np.isnan(o.hulls[p, s, o.nverts[p, s]:]).all()


@pytest.mark.parametrize("thr,m", [(3.0, 4), (2.2, 6), (100.0, 4)])
def test_likelihood_with_small_cones_equals_the_reference(obs, thr, m):
    poses = perturbed(2, 16)
    poses[1] = TRUE
    cones = pose_cones(poses, BODY)
    valid = np.ones(16, dtype=bool)
    valid[4] = False
    st = replace(LikelihoodSettings(), small_cone_px=thr, small_cone_samples=m)
    logp, E = likelihood_energies(cones, BODY.radii, valid, obs, st)
    ref_logp, ref_E = naive.likelihood_reference(cones, BODY.radii, valid, obs, st)
    np.testing.assert_array_equal(E, ref_E)
    np.testing.assert_array_equal(logp, ref_logp)
    np.testing.assert_array_equal(log_likelihood(cones, BODY.radii, valid, obs, st), logp)
    # independent outlines (NumPy projection + cv2.convexHull, cv2 fill) with the same rule
    _, cv = naive.likelihood_reference(cones, BODY.radii, valid, obs, st, rasterizer="cv2", outlines="cv2")
    assert np.nanmax(np.abs(E - cv)[..., :2]) < 0.1
    assert np.nanmax(np.abs(E - cv)[..., 2]) < 0.02


def test_rule_off_or_never_met_gives_the_default_bit_for_bit(obs):
    cones = pose_cones(perturbed(3, 10), BODY)
    base = likelihood_energies(cones, BODY.radii, None, obs, LikelihoodSettings())
    for st in (replace(LikelihoodSettings(), small_cone_samples=5),                 # off: samples ignored
               replace(LikelihoodSettings(), small_cone_px=1e-6)):                 # no cone is that small
        got = likelihood_energies(cones, BODY.radii, None, obs, st)
        np.testing.assert_array_equal(got[0], base[0])
        np.testing.assert_array_equal(got[1], base[1])


def test_small_cones_change_the_likelihood_little(obs):
    cones = pose_cones(perturbed(4, 40), BODY)
    l0, E0 = likelihood_energies(cones, BODY.radii, None, obs, LikelihoodSettings())
    l1, E1 = likelihood_energies(cones, BODY.radii, None, obs, SMALL)
    assert not np.array_equal(E0, E1)                      # the rule did something
    assert np.abs(E1 - E0).max() < 0.05
    assert np.abs(l1 - l0).max() < 0.1 * (l0.max() - l0.min())
    # the maximum along a joint sweep stays at the true pose
    k = DOF_INDEX["r_knee_y"]
    poses = np.tile(TRUE, (7, 1))
    poses[:, k] += 0.3 * np.arange(-3, 4)
    lp = log_likelihood(pose_cones(poses, BODY), BODY.radii, None, obs, SMALL)
    assert np.argmax(lp) == 3


def test_small_cone_setting_errors(obs):
    cones = pose_cones(TRUE[None], BODY)
    with pytest.raises(InputError, match="small_cone_samples"):
        log_likelihood(cones, BODY.radii, None, obs, replace(SMALL, small_cone_samples=12))
    with pytest.raises(InputError, match="small_cone_px"):
        log_likelihood(cones, BODY.radii, None, obs, replace(SMALL, small_cone_px=-1.0))
    with pytest.raises(InputError, match="small_cone_samples"):
        cone_outlines(cones, BODY.radii, CAMERAS[0], 6, 3.0, 8)
