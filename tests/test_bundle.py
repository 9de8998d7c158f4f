"""Bundle adjustment on synthetic floor views (no rendering): the quad rig's true cameras see the
floor board in 8 frames with 0.3 px corner noise; the one-view poses are refined jointly."""
import numpy as np
import pytest

from fasttrack.studio.boards import FLOOR_BOARD, floor_poses
from fasttrack.studio.rig import preset
from fasttrack.vision.bundle import bundle_adjust, project, rodrigues
from fasttrack.vision.calibrate import Intrinsics, camera_errors, camera_poses, to_camera
from fasttrack.vision.charuco import CharucoBoard

import cv2


def _intrinsics(cam, noise_f=0.0):
    K = cam.K.copy()
    K[0, 0] *= 1 + noise_f
    K[1, 1] *= 1 + noise_f
    return Intrinsics(cam.name, cam.width, cam.height, K, np.asarray(cam.kc, dtype=np.float64), 0.0, 0, 0)


def _views(cams, board, n_frames, noise_px, rng, drop=None):
    poses = floor_poses(n_frames - 1, rng)
    views, labels = {}, {}
    for cam in cams:
        vs = []
        for k, p in enumerate(poses):
            ids = np.arange(board.n_corners)
            if drop is not None and drop(cam.name, k):
                vs.append(None)
                continue
            uv = cam.project(board.object_points(ids) @ p.R.T + p.centre)
            ok = np.all((uv > 0) & (uv < [cam.width - 1, cam.height - 1]), axis=1)
            vs.append((ids[ok], uv[ok] + rng.normal(0, noise_px, uv[ok].shape)) if ok.sum() >= 6 else None)
        views[cam.name] = vs
        labels[cam.name] = [f"{cam.name} frame {k}" for k in range(n_frames)]
    return views, labels


def test_projection_matches_opencv():
    rng = np.random.default_rng(0)
    r = rng.normal(0, 0.5, (5, 3))
    for k in range(5):
        np.testing.assert_allclose(rodrigues(r[k:k + 1])[0], cv2.Rodrigues(r[k])[0], atol=1e-12)
    cam = preset("quad").cameras[1]
    X = rng.uniform([-1000, -1000, 0], [1000, 1000, 2000], (50, 3))
    Xc = cam.to_camera(X)
    m = np.array([cam.K[0, 0], cam.K[1, 1], cam.K[0, 2], cam.K[1, 2], *cam.kc[:4]])
    uv = project(Xc, np.repeat(m[None], 50, 0), np.full(50, cam.kc[4]))
    ref, _ = cv2.projectPoints(Xc, np.zeros(3), np.zeros(3), cam.K, np.asarray(cam.kc))
    np.testing.assert_allclose(uv, ref.reshape(-1, 2), atol=1e-6)


@pytest.mark.parametrize("board", [FLOOR_BOARD, CharucoBoard.parse("charuco:6x4x270")])
def test_bundle_brings_the_cameras_closer(board):
    cams = preset("quad").cameras
    rng = np.random.default_rng(3)
    views, labels = _views(cams, board, 8, 0.3, rng)
    intr = {c.name: _intrinsics(c) for c in cams}
    bw = {}
    poses = camera_poses(views, labels, board, intr, bw)
    res = bundle_adjust(intr, poses, views, bw, board, refine_intrinsics=False)
    before = [camera_errors(to_camera(intr[c.name], poses[c.name]), c)[0] for c in cams]
    after = [camera_errors(to_camera(res.intrinsics[c.name], res.poses[c.name]), c)[0] for c in cams]
    assert res.floor_after < res.floor_before and res.floor_frames == 8
    assert 0.38 < res.floor_after < 0.43                      # the corner noise (0.3 px a side: 0.42 px): no more
    assert np.mean(after) < 0.8 * np.mean(before), (before, after)
    # what the floor frames tie together best: the cameras' relative placement (the rig's shape)
    def pair_errors(estimated):
        c = np.array([e.center for e in estimated])
        t = np.array([cam.center for cam in cams])
        i, j = np.triu_indices(len(cams), 1)
        return np.abs(np.linalg.norm(c[i] - c[j], axis=1) - np.linalg.norm(t[i] - t[j], axis=1))
    pb = pair_errors([to_camera(intr[c.name], poses[c.name]) for c in cams])
    pa = pair_errors([to_camera(res.intrinsics[c.name], res.poses[c.name]) for c in cams])
    print(board.spec, "centres", np.round(before, 1), "->", np.round(after, 1), "pairs", pb.mean().round(1), "->",
          pa.mean().round(1))
    assert pa.mean() < 0.8 * pb.mean(), (pb, pa)
    assert all(p.how.endswith("bundle-adjusted") for p in res.poses.values())
    assert "floor views RMS" in res.summary() and "poses and floor boards refined" in res.summary()


def test_bundle_full_refines_a_wrong_focal_length_with_a_chained_camera():
    """Intrinsics 0.5 % off in one camera, which also misses frame 0 (chained): the full bundle
    (its hand-held views too) brings the focal length and the centre back."""
    cams = preset("quad").cameras
    rng = np.random.default_rng(5)
    views, labels = _views(cams, FLOOR_BOARD, 6, 0.2, rng, drop=lambda c, k: c == "BW3" and k == 0)
    intr = {c.name: _intrinsics(c, 0.005 if c.name == "BW3" else 0.0) for c in cams}
    # hand-held views of a small board for every camera (as calibrate_intrinsics keeps them)
    hb = CharucoBoard.parse("charuco:10x7x60")
    for c in cams:
        it = intr[c.name]
        for k in range(6):
            rvec = rng.normal(0, 0.4, 3) + np.array([np.pi, 0, 0])
            tvec = np.array([rng.uniform(-300, 300), rng.uniform(-200, 200), rng.uniform(1500, 2500)])
            uv, _ = cv2.projectPoints(hb.object_points(), rvec, tvec, c.K, np.asarray(c.kc))
            it.views.append((np.arange(hb.n_corners), uv.reshape(-1, 2) + rng.normal(0, 0.1, (hb.n_corners, 2))))
            ok, r0, t0 = cv2.solvePnP(hb.object_points(), it.views[-1][1], it.K, it.dist)
            it.rvecs.append(r0.ravel())
            it.tvecs.append(t0.ravel())
    bw = {}
    poses = camera_poses(views, labels, FLOOR_BOARD, intr, bw)
    assert poses["BW3"].how.startswith("chained via floor frame")
    res = bundle_adjust(intr, poses, views, bw, FLOOR_BOARD, hb, refine_intrinsics=True)
    bw3 = next(c for c in cams if c.name == "BW3")
    f = res.intrinsics["BW3"].K[0, 0]
    assert abs(f / bw3.K[0, 0] - 1) < 0.002 < 0.004 < abs(intr["BW3"].K[0, 0] / bw3.K[0, 0] - 1)
    before = camera_errors(to_camera(intr["BW3"], poses["BW3"]), bw3)[0]
    after = camera_errors(to_camera(res.intrinsics["BW3"], res.poses["BW3"]), bw3)[0]
    print("BW3 focal", intr["BW3"].K[0, 0], "->", f, "of", bw3.K[0, 0], "centre", before, "->", after)
    assert after < 10.0 and after < 0.5 * before
    assert res.hand_views == 24 and res.hand_after < 0.15
