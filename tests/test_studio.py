"""Tests of the synthetic studio: ray/solid intersections, rays vs. projection, masks, z-buffer,
shadows, determinism, rigs, the actor adapter and the take folder round trip."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from fasttrack.errors import InputError
from fasttrack.studio import rays as ry, reference as rf, render as rd, scene as sc
from fasttrack.studio.actor import bone_kind, build_actor, demo_walk, skeleton_segments
from fasttrack.studio.solids import KIND_CAPSULE, capsules, ellipsoids
from fasttrack.studio.rig import humaneva_rig, load_rig, preset
from fasttrack.take.rig import Rig, read_rig_file, resize_camera
from fasttrack.studio.settings import StudioSettings
from fasttrack.studio.take import write_take
from fasttrack.take import Truth, read_take, read_video
from fasttrack.vision.camera import look_at

ROOT = Path(__file__).resolve().parents[1]


def small_rig(names=("BW1", "C1"), width=96, height=72) -> Rig:
    return preset("humaneva").select(list(names)).resized(width, height)


# ----------------------------------------------------------------------------------------------
# reference geometry: convex distance functions along a ray (exact first hits by bisection)
# ----------------------------------------------------------------------------------------------

def _ternary(fn, lo, hi, iters=200):
    for _ in range(iters):
        a, b = lo + (hi - lo) / 3, hi - (hi - lo) / 3
        if fn(a) < fn(b):
            hi = b
        else:
            lo = a
    return 0.5 * (lo + hi)


def capsule_closest(p, a, b, ra, rb):
    """(distance, nearest axis point): min over s in [0, 1] of |p − c(s)| − r(s), c, r linear from (a, ra) to (b, rb).

    The minimiser solves w / sqrt(w² + y²) = (ra − rb) / L for the axial offset w = x − sL
    (x, y: axial and radial coordinates of p); the function is convex in s and in p.
    """
    L = np.linalg.norm(b - a)
    u = (b - a) / L
    x = (p - a) @ u
    y = np.linalg.norm((p - a) - x * u)
    k = (ra - rb) / L
    w = k * y / np.sqrt(1.0 - k * k)
    s = min(max((x - w) / L, 0.0), 1.0)
    c = a + s * (b - a)
    return np.linalg.norm(p - c) - (ra + s * (rb - ra)), c


def capsule_distance(p, a, b, ra, rb):
    return capsule_closest(p, a, b, ra, rb)[0]


def first_hit(f, o, d, tmax=1e5):
    """First t > 0 with f(o + t d) <= 0 for a convex f, or None."""
    def h(t):
        return f(o + t * d)
    tm = _ternary(h, 0.0, tmax)
    if h(tm) > -1e-9:
        return None
    lo, hi = 0.0, tm
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if h(mid) > 0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def test_capsule_intersection_matches_convex_reference():
    rng = np.random.default_rng(1)
    hits = misses = 0
    for _ in range(400):
        a = rng.uniform(-200, 200, 3)
        b = a + rng.normal(0, 150, 3)
        ra, rb = rng.uniform(10, 80, 2)
        if np.linalg.norm(b - a) <= abs(ra - rb) + 1:
            continue
        o = rng.normal(0, 1, 3)
        o = 2000 * o / np.linalg.norm(o)
        aim = a + rng.uniform(-0.3, 1.3) * (b - a) + rng.normal(0, 90, 3)
        d = (aim - o) / np.linalg.norm(aim - o)
        prm = np.zeros(12)
        prm[:8] = [*a, *b, ra, rb]
        t, nx, ny, nz = ry._hit_capsule(prm, *o, *d)
        ref = first_hit(lambda p: capsule_distance(p, a, b, ra, rb), o, d, 5000.0)
        if ref is None:
            assert t < 0
            misses += 1
        else:
            assert t == pytest.approx(ref, abs=1e-4)
            hits += 1
            p = o + t * d
            assert abs(capsule_distance(p, a, b, ra, rb)) < 1e-6
            # the normal is the gradient of the distance function: away from the nearest axis point
            c = capsule_closest(p, a, b, ra, rb)[1]
            assert np.allclose([nx, ny, nz], (p - c) / np.linalg.norm(p - c), atol=1e-6)
    assert hits > 50 and misses > 20


def test_ellipsoid_intersection_matches_reference():
    rng = np.random.default_rng(2)
    n_hit = 0
    for _ in range(200):
        c = rng.uniform(-100, 100, 3)
        A = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        semi = rng.uniform(30, 150, 3)
        sol = ellipsoids(c[None, None], A[None, None], semi[None], [(1, 1, 1)])
        prm = sol.params[0, 0]
        M = prm[3:12].reshape(3, 3)
        o = rng.normal(0, 1, 3)
        o = 1500 * o / np.linalg.norm(o)
        aim = c + rng.normal(0, 120, 3)
        d = (aim - o) / np.linalg.norm(aim - o)
        t, *n = ry._hit_ellipsoid(prm, *o, *d)
        ref = first_hit(lambda p: np.linalg.norm(M @ (p - c)) - 1.0, o, d, 4000.0)
        if ref is None:
            assert t < 0
        else:
            n_hit += 1
            assert t == pytest.approx(ref, abs=1e-5)
            p = o + t * d
            g = M.T @ M @ (p - c)
            assert np.allclose(n, g / np.linalg.norm(g), atol=1e-9)
        # bounds hold the surface
        lo, hi = sol.bounds[0, 0]
        u = rng.normal(size=(50, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        surf = c + (u * semi) @ A.T
        assert np.all(surf >= lo - 1e-9) and np.all(surf <= hi + 1e-9)
    assert n_hit > 50


# ----------------------------------------------------------------------------------------------
# cameras: rays invert the projection
# ----------------------------------------------------------------------------------------------

def test_rays_invert_the_distorted_projection():
    for cam in small_rig(("BW3", "C2")).cameras:
        assert cam.kc[0] < -0.1
        view = ry.CameraView(cam)
        v, u = np.mgrid[0:cam.height, 0:cam.width]
        for s in (500.0, 4000.0):
            uv = cam.project(view.origin + s * view.rays)
            assert np.max(np.abs(uv[..., 0] - u)) < 1e-6
            assert np.max(np.abs(uv[..., 1] - v)) < 1e-6
        assert np.allclose(np.linalg.norm(view.rays, axis=-1), 1.0)


def test_too_strong_distortion_is_an_input_error():
    cam = dataclasses.replace(small_rig(("BW1",)).cameras[0], kc=np.array([-2.5, 0.0, 0, 0, 0]))
    with pytest.raises(InputError, match="distortion"):
        ry.CameraView(cam)


# ----------------------------------------------------------------------------------------------
# the actor kernel: masks, z-buffer, shadows
# ----------------------------------------------------------------------------------------------

def empty_plate(cam, depth=np.inf, floor=False):
    H, W = cam.height, cam.width
    colour = np.zeros((H, W, 3))
    return sc.Plate(colour, np.full((H, W), depth), np.full((H, W), int(floor), dtype=np.uint8),
                    sc.to_sensor(colour, cam.grey))


def stick_figure(n_frames=3):
    """Bones of the demo walker as capsules (the renderer's plain interface)."""
    sk, R, t = demo_walk(n_frames)
    segs = [s for s in skeleton_segments(sk) if s.child >= 0]
    ends = np.stack([np.stack([t[:, s.parent], t[:, s.child]], axis=1) for s in segs], axis=1)
    radii = np.tile([40.0, 30.0], (len(segs), 1))
    return capsules(ends, radii, np.tile([0.8, 0.3, 0.2], (len(segs), 1)))


def test_mask_is_where_the_solids_project():
    sol = stick_figure()
    cam = small_rig(("C1",), 160, 120).cameras[0]
    view = ry.CameraView(cam)
    light = sc.Light(np.array([0.0, 0.0, 1.0]))
    for f in range(sol.n_frames):
        _, mask = rd.render_actor(view, empty_plate(cam), sol, f, light, shadow=False)
        # every bone end (a sphere centre, radius >= 30 mm, i.e. several pixels) lands inside the mask
        ends = sol.params[f][:, 0:6].reshape(-1, 3)
        uv = np.rint(cam.project(ends)).astype(int)
        assert np.all(mask[uv[:, 1], uv[:, 0]] == 1)
        # and the mask is exactly the pixels whose ray meets a solid (plain NumPy z-buffer)
        idx, _ = rf.reference_mask(view, sol, f)
        assert np.array_equal(mask, (idx >= 0).astype(np.uint8))
        # nothing lies outside the projected bounding boxes of the solids
        uvb = cam.project(sol.corners(f).reshape(-1, 3))
        ys, xs = np.nonzero(mask)
        assert xs.min() >= np.floor(uvb[:, 0].min()) and xs.max() <= np.ceil(uvb[:, 0].max())


def test_bounded_rectangles_change_nothing():
    sk, R, t = demo_walk(2)
    sol = build_actor(sk, R, t, StudioSettings().clothing)
    plate_cam = small_rig(("BW2",), 128, 96).cameras[0]
    st = StudioSettings(background="cluttered", noise_sigma=0.0, blur_sigma=0.0)
    studio = rd.Studio([plate_cam], st)
    for f in range(2):
        a, ma = rd.render_actor(studio.views[0], studio.plates[0], sol, f, studio.light, True, bounded=True)
        b, mb = rd.render_actor(studio.views[0], studio.plates[0], sol, f, studio.light, True, bounded=False)
        assert ma.sum() > 50
        assert np.array_equal(ma, mb) and np.array_equal(a, b)
    # the background plate too: boxes culled by their screen rectangles == every box tested at every pixel
    view, scene, light, plate = studio.views[0], studio.scene, studio.light, studio.plates[0]
    H, W = plate_cam.height, plate_cam.width
    full = np.tile([0, 0, W, H], (len(scene.boxes), 1)).astype(np.int64)
    img, depth, floor = np.empty((H, W, 3)), np.empty((H, W)), np.empty((H, W), np.uint8)
    sc._plate_kernel(view.rays, view.origin, scene.boxes, scene.colours, scene.style, full, full, scene.floor,
                     scene.floor_style, scene.tiles, scene.grain, light.direction, light.ambient, light.diffuse,
                     light.shadow_factor, img, depth, floor)
    assert np.array_equal(img, plate.colour) and np.array_equal(depth, plate.depth)
    assert np.array_equal(floor, plate.floor) and 0.2 < floor.mean() < 0.9


def test_near_solid_occludes_far_one():
    cam = look_at("C", (0.0, -3000.0, 1000.0), (0.0, 0.0, 1000.0), width=64, height=48, focal=80.0)
    view = ry.CameraView(cam)
    centres = np.array([[[0.0, -1000.0, 1000.0], [0.0, 1000.0, 1000.0]]])      # near (small), far (large)
    A = np.broadcast_to(np.eye(3), (1, 2, 3, 3))
    sol = ellipsoids(centres, A, np.array([[300.0] * 3, [900.0] * 3]), np.array([[1.0, 0, 0], [0, 1.0, 0]]))
    light = sc.Light(np.array([0, -1.0, 0.0]), 0.0, 1.0)
    img, mask = rd.render_actor(view, empty_plate(cam), sol, 0, light, shadow=False)
    # the centre pixel sees the near, red sphere head-on: BGR = (0, 0, 255)
    assert np.allclose(img[24, 32], [0, 0, 255], atol=1.0)
    # a pixel beside the near sphere's disc but inside the far one's is green
    u = int(32 + 80 * 600 / 4000)
    assert img[24, u, 1] > 200 and img[24, u, 2] == 0
    idx, depth = rf.reference_mask(view, sol, 0)
    assert idx[24, 32] == 0 and depth[24, 32] == pytest.approx(2000.0 - 300.0, abs=1.0)
    # swapping the order of the solids does not change the picture (a z-buffer, not painter's order)
    swapped = ellipsoids(centres[:, ::-1], A, np.array([[900.0] * 3, [300.0] * 3]), np.array([[0, 1.0, 0], [1.0, 0, 0]]))
    img2, _ = rd.render_actor(view, empty_plate(cam), swapped, 0, light, shadow=False)
    assert np.array_equal(img, img2)


def test_scene_occludes_actor_behind_it():
    cam = look_at("C", (0.0, -3000.0, 1000.0), (0.0, 0.0, 1000.0), width=32, height=24, focal=40.0)
    view = ry.CameraView(cam)
    sol = ellipsoids(np.zeros((1, 1, 3)) + [0, 0, 1000.0], np.eye(3)[None, None], [[200.0] * 3], [[1.0, 1, 1]])
    _, mask = rd.render_actor(view, empty_plate(cam, depth=1000.0), sol, 0, sc.Light(np.array([0, 0, 1.0])), False)
    assert mask.sum() == 0
    _, mask = rd.render_actor(view, empty_plate(cam, depth=5000.0), sol, 0, sc.Light(np.array([0, 0, 1.0])), False)
    assert mask.sum() > 0


def test_floor_shadow_darkens_by_the_shadow_factor():
    cam = look_at("C", (0.0, -4000.0, 3000.0), (0.0, 0.0, 0.0), width=80, height=60, focal=70.0)
    scene = sc.Scene(np.zeros((0, 2, 3)), np.zeros((0, 2, 3)), np.zeros((0, 4)), np.array([[0.5, 0.5, 0.5]] * 2),
                     np.array([0.0, 0.0]), np.ones((4, 4)), np.zeros((8, 8)))
    light = sc.Light(np.array([0.0, 0.0, 1.0]), 0.4, 0.5, shadow_factor=0.6)
    view = ry.CameraView(cam)
    plate = sc.render_plate(view, scene, light)
    assert plate.floor.all() and np.allclose(plate.colour, 0.5 * 0.9)
    sol = ellipsoids(np.array([[[0.0, 0.0, 1500.0]]]), np.eye(3)[None, None], [[400.0] * 3], [[1.0, 1, 1]])
    img, mask = rd.render_actor(view, plate, sol, 0, light, shadow=True)
    floor_pts = view.origin + plate.depth[..., None] * view.rays
    under = (np.hypot(floor_pts[..., 0], floor_pts[..., 1]) < 395.0) & (mask == 0)
    away = np.hypot(floor_pts[..., 0], floor_pts[..., 1]) > 405.0
    assert under.sum() > 10
    assert np.allclose(img[under], plate.image[under] * 0.6, rtol=1e-6)
    assert np.array_equal(img[away & (mask == 0)], plate.image[away & (mask == 0)])


def test_sensor_noise_and_grey():
    rng = np.random.default_rng(0)
    img = np.full((200, 300, 1), 100.0, dtype=np.float32)
    out = rd.sensor(img, 0.0, 2.0, rng)
    assert out.shape == (200, 300) and out.dtype == np.uint8
    assert abs(out.mean() - 100.0) < 0.05
    assert out.std() == pytest.approx(np.sqrt(4.0 + 1.0 / 12.0), rel=0.03)
    assert np.array_equal(rd.sensor(img, 0.0, 0.0, rng), np.full((200, 300), 100, np.uint8))
    grey = sc.to_sensor(np.array([[0.2, 0.4, 0.6]]), True)
    assert grey.shape == (1, 1) and grey[0, 0] == pytest.approx(255 * (0.299 * 0.2 + 0.587 * 0.4 + 0.114 * 0.6), rel=1e-6)
    assert np.allclose(sc.to_sensor(np.array([0.2, 0.4, 0.6]), False), [153, 102, 51])


# ----------------------------------------------------------------------------------------------
# determinism
# ----------------------------------------------------------------------------------------------

def test_rendering_is_deterministic_for_a_seed():
    import numba
    sk, R, t = demo_walk(2)
    st = StudioSettings(seed=5)
    sol = build_actor(sk, R, t, st.clothing)
    rig = small_rig(("BW1", "C2"))
    a = rd.Studio(rig.cameras, st)
    imgs_a, masks_a = a.frame(sol, 1)
    b = rd.Studio(rig.cameras, st)
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        imgs_b, masks_b = b.frame(sol, 1)
    finally:
        numba.set_num_threads(before)
    for x, y in zip(imgs_a + masks_a, imgs_b + masks_b):
        assert x.tobytes() == y.tobytes()
    assert imgs_a[0].shape == (72, 96) and imgs_a[1].shape == (72, 96, 3)
    assert np.array_equal(a.plate_frames(0, 2)[1], b.plate_frames(0, 2)[1])
    c = rd.Studio(rig.cameras, dataclasses.replace(st, seed=6))
    imgs_c, masks_c = c.frame(sol, 1)
    assert not np.array_equal(imgs_a[0], imgs_c[0]) and not np.array_equal(imgs_a[1], imgs_c[1])
    assert not np.array_equal(a.plates[0].colour, c.plates[0].colour)        # another cluttered room
    assert np.array_equal(masks_a[0], masks_c[0])                              # the same actor
    # successive frames get fresh noise
    n0, n1 = a.plate_frames(0, 2)
    assert not np.array_equal(n0, n1)


# ----------------------------------------------------------------------------------------------
# rigs
# ----------------------------------------------------------------------------------------------

def test_humaneva_preset():
    rig = humaneva_rig()
    assert rig.names == ("BW1", "BW2", "BW3", "BW4", "C1", "C2", "C3") and rig.fps == 60.0
    assert [c.grey for c in rig.cameras] == [True] * 4 + [False] * 3
    person = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1700.0]])
    for c in rig.cameras:
        assert (c.width, c.height) == (640, 480)
        assert 2000 <= c.center[2] <= 2500 and 5000 < np.hypot(*c.center[:2]) < 6000
        assert -0.2 <= c.kc[0] <= -0.1 and np.all(np.abs(c.kc[2:4]) < 0.002)
        uv = c.project(np.array([0.0, 0.0, 1000.0]))
        assert np.all(np.abs(uv - [319.5, 239.5]) < 15)
        assert 250 <= np.linalg.norm(np.diff(c.project(person), axis=0)) <= 350
        assert np.allclose(c.R @ c.R.T, np.eye(3), atol=1e-12)
    assert preset("quad").names == rig.names[:4]
    with pytest.raises(InputError, match="unknown preset"):
        preset("humanova")
    small = resize_camera(rig.cameras[0], 320, 240)
    X = np.array([[300.0, -200.0, 900.0]])
    assert np.allclose((rig.cameras[0].project(X) + 0.5) * 0.5 - 0.5, small.project(X), atol=1e-9)


def test_rig_file_forms_and_errors(tmp_path):
    from fasttrack.vision.calibration import write_camera
    ref = humaneva_rig().cameras[1]
    write_camera(tmp_path / "cams" / "B.cal", ref)
    doc = {"name": "mine", "fps": 50, "cameras": [
        {"name": "A", "position": [4000, 0, 2200], "target": [0, 0, 1000], "focal": 700, "width": 320,
         "height": 240, "grey": True, "kc": [-0.1, 0.01]},
        {"name": "B", "calibration": "cams/B.cal", "grey": True},
        {"name": "C", "fc": [500, 501], "cc": [159.5, 119.5], "R": ref.R.tolist(), "T": ref.T.tolist(),
         "width": 320, "height": 240}]}
    (tmp_path / "rig.yaml").write_text(yaml.safe_dump(doc))
    rig = load_rig("rig.yaml", base=tmp_path)
    assert rig.name == "mine" and rig.fps == 50 and rig.names == ("A", "B", "C")
    a, b, c = rig.cameras
    assert a.grey and a.width == 320 and np.allclose(a.kc, [-0.1, 0.01, 0, 0, 0])
    assert np.allclose(a.project(np.array([0.0, 0.0, 1000.0])), [159.5, 119.5])
    for k in ("fc", "cc", "R", "T", "kc"):
        assert np.allclose(getattr(b, k), getattr(ref, k), atol=1e-9)
    assert b.grey and np.allclose(c.R, ref.R)
    assert load_rig("rig.yaml", base=tmp_path, fps=25).fps == 25
    (tmp_path / "list.json").write_text(json.dumps([{"name": "X", "position": [3000, 0, 2000]}]))
    assert read_rig_file(tmp_path / "list.json").names == ("X",)
    bad = {"cameras": [{"name": "A", "fc": [500, 500]}]}
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(bad))
    with pytest.raises(InputError, match=r"bad.yaml: cameras\[0\]: .*missing: cc, R, T"):
        read_rig_file(tmp_path / "bad.yaml")
    (tmp_path / "typo.yaml").write_text(yaml.safe_dump({"cameras": [{"name": "A", "postion": [1, 2, 3]}]}))
    with pytest.raises(InputError, match=r"typo.yaml: cameras\[0\].postion: unknown key \(did you mean 'position'"):
        read_rig_file(tmp_path / "typo.yaml")
    (tmp_path / "dup.yaml").write_text(yaml.safe_dump({"cameras": [{"name": "A", "position": [3000, 0, 2000]}] * 2}))
    with pytest.raises(InputError, match="duplicate camera name"):
        read_rig_file(tmp_path / "dup.yaml")
    with pytest.raises(InputError, match="no such rig file"):
        load_rig("nothere.yaml", base=tmp_path)


# ----------------------------------------------------------------------------------------------
# the actor adapter
# ----------------------------------------------------------------------------------------------

def test_bone_kinds_and_segments():
    assert bone_kind("LeftUpLeg") == "thigh" and bone_kind("lfemur") == "thigh"
    assert bone_kind("RightForeArm") == "forearm" and bone_kind("rradius") == "forearm"
    assert bone_kind("mixamorig:LeftToeBase", "game22") == "toes"
    assert bone_kind("Spine2", "game22") == "mid_spine" and bone_kind("Foo", "game22") is None
    sk, R, t = demo_walk(3)
    segs = skeleton_segments(sk)
    kinds = [s.kind for s in segs]
    for k in ("thigh", "shin", "foot", "toes", "clavicle", "upper_arm", "forearm", "hand", "neck", "head"):
        assert k in kinds
    assert all(np.linalg.norm(t[:, s.child] - t[:, s.parent], axis=1).min() > 1 for s in segs if s.child >= 0)
    sol = build_actor(sk, R, t, StudioSettings().clothing)
    assert {"pelvis", "chest", "abdomen", "head", "hair"} <= set(sol.names)
    assert sol.n_frames == 3 and np.all(sol.bounds[:, :, 0] <= sol.bounds[:, :, 1])
    cl = StudioSettings().clothing
    i = sol.names.index("LeftUpLeg:thigh")
    assert sol.parts[i] == "trousers" and np.allclose(sol.albedo[i], cl.trousers)
    assert sol.parts[sol.names.index("LeftForeArm:forearm")] == "skin"      # short sleeves
    with pytest.raises(ValueError):
        build_actor(sk, R[:, :3], t, cl)
    bad = t.copy()
    bad[1, 3, 0] = np.nan
    with pytest.raises(InputError, match="NaN"):
        build_actor(sk, R, bad, cl)


def test_actor_from_cmu_mocap():
    from fasttrack.motion.skeleton import read_mocap
    from fasttrack.studio.actor import actor_from_clip
    clip = read_mocap(ROOT / "data/mocap/cmu/amc/35/30fps/35_29.amc", ROOT / "data/mocap/cmu/amc/35/35.asf")
    segs = skeleton_segments(clip.skeleton)
    pairs = {(s.parent, s.child) for s in segs}
    assert len(pairs) == len(segs)                            # end sites spanned by a child are not repeated
    sub = clip.frames(0, 2)
    sol = actor_from_clip(sub, StudioSettings().clothing)
    assert sol.n_solids == len([s for s in segs if s.kind != "head"]) + 5
    assert sol.kind[:-5].tolist() == [KIND_CAPSULE] * (sol.n_solids - 5)
    # another family: a 22-joint game skeleton, kinds from keywords
    game = read_mocap(ROOT / "tests/data/game22_walk.bvh").frames(0, 2)
    kinds = {(game.skeleton.names[s.parent], s.kind) for s in skeleton_segments(game.skeleton)}
    assert {("Hips", "hip"), ("LeftUpLeg", "thigh"), ("LeftForeArm", "forearm"), ("Head", "head")} <= kinds
    gsol = actor_from_clip(game, StudioSettings().clothing)
    assert {"pelvis", "chest", "head", "hair"} <= set(gsol.names)


# ----------------------------------------------------------------------------------------------
# take folders
# ----------------------------------------------------------------------------------------------

def demo_truth(n):
    sk, R, t = demo_walk(n)
    rng = np.random.default_rng(3)
    from fasttrack.body.model import body_from_lengths
    return sk, R, t, Truth(name="demo", fps=30.0, markers=rng.normal(size=(n, 15, 3)), poses=rng.normal(size=(n, 40)),
                           body=body_from_lengths(1700.0), joint_names=tuple(sk.names), joint_positions=t,
                           source="demo", seed=4, frame_start=2, world_offset=np.array([1.0, 2.0, 0.0]),
                           residual_mm=1.5, label="walk")


def test_take_folder_round_trip(tmp_path):
    n = 4
    sk, R, t, truth = demo_truth(n)
    st = StudioSettings(seed=4, background_frames=3, save_masks=True, fps=30.0, codec="FFV1")
    sol = build_actor(sk, R, t, st.clothing)
    rig = dataclasses.replace(small_rig(("BW1", "C1"), 80, 60), fps=30.0)
    take = write_take(tmp_path / "take", rig, st, sol, truth)
    back = read_take(tmp_path / "take", need_truth=True)
    assert back.names == ("BW1", "C1") and back.fps == 30.0 and back.n_frames == n
    for c0, c1 in zip(rig.cameras, back.cameras):
        assert c0.name == c1.name and (c0.width, c0.height, c0.grey) == (c1.width, c1.height, c1.grey)
        for k in ("fc", "cc", "R", "T", "kc"):
            assert np.allclose(getattr(c0, k), getattr(c1, k), rtol=0, atol=1e-9)
        assert abs(c0.alpha - c1.alpha) < 1e-9
    tb = back.truth
    for k in ("markers", "poses", "joint_positions", "world_offset"):
        assert np.array_equal(getattr(tb, k), getattr(truth, k))
    for k in ("offsets", "seg_axis", "seg_u", "seg_v", "seg_length", "radii"):
        assert np.array_equal(getattr(tb.body, k), getattr(truth.body, k))
    assert tb.body.height == truth.body.height
    assert (tb.name, tb.fps, tb.source, tb.seed, tb.frame_start, tb.label, tb.joint_names) == \
        (truth.name, truth.fps, truth.source, truth.seed, truth.frame_start, truth.label, truth.joint_names)
    assert tb.residual_mm == truth.residual_mm
    for cam in rig.cameras:
        for path, count in ((back.videos[cam.name], n), (back.plates[cam.name], 3)):
            cap = cv2.VideoCapture(str(path))
            assert cap.isOpened()
            assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == count
            assert (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))) == (80, 60)
            cap.release()
        frames = back.read_video(cam.name)
        assert frames.shape == ((n, 60, 80) if cam.grey else (n, 60, 80, 3))
        masks = back.read_masks(cam.name)
        assert masks.shape == (n, 60, 80) and masks.sum() > 0
    # the (lossless) video holds exactly the rendered images, the plates the empty studio
    studio = rd.Studio(rig.cameras, st)
    imgs, masks = studio.frame(sol, 2)
    assert np.array_equal(back.read_video("BW1")[2], imgs[0]) and np.array_equal(back.read_video("C1")[2], imgs[1])
    assert np.array_equal(back.read_masks("C1")[2], masks[1])
    assert np.array_equal(back.read_plates("BW1")[1], studio.plate_frames(0, 2)[1])
    assert (tmp_path / "take" / "contact_sheet.png").is_file()
    assert cv2.imread(str(tmp_path / "take" / "contact_sheet.png")).shape[1] == 3 * 40
    info = json.loads((tmp_path / "take" / "rig.json").read_text())["take"]
    assert info["frames"] == n and info["frames_with_actor"]["BW1"] == n
    assert not list((tmp_path / "take").rglob("*.tmp*"))
    assert take.path == tmp_path / "take"
    with pytest.raises(InputError, match="rig.json: missing"):
        read_take(tmp_path)


def test_camera_that_sees_nothing_is_an_input_error(tmp_path):
    sk, R, t, truth = demo_truth(2)
    st = StudioSettings()
    sol = build_actor(sk, R, t, st.clothing)
    away = look_at("Away", (0.0, -5000.0, 2000.0), (0.0, -9000.0, 2000.0), width=40, height=30, focal=40.0)
    rig = Rig("r", (small_rig(("BW1",), 40, 30).cameras[0], away))
    with pytest.raises(InputError, match="Away see no part of the actor"):
        write_take(tmp_path / "t", rig, st, sol, truth)
    assert not (tmp_path / "t" / "video").exists() or not list((tmp_path / "t" / "video").iterdir())


def test_render_command_on_cmu_mocap(tmp_path, capsys):
    from fasttrack.cli import main
    cfg = {"name": "t", "output": str(tmp_path / "run"),
           "data": {"fps": 30, "test": [{"file": str(ROOT / "data/mocap/cmu/amc/35/30fps/35_29.amc"),
                                         "skeleton": str(ROOT / "data/mocap/cmu/amc/35/35.asf"),
                                         "label": "walk", "start": 5}]},
           "studio": {"rig": "quad", "fps": 30, "cameras": ["BW2"], "image_size": [64, 48], "background_frames": 2}}
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(cfg))
    assert main(["render", str(path), "--frames", "3"]) == 0
    take = read_take(tmp_path / "run" / "take", need_truth=True)
    assert take.n_frames == 3 and take.names == ("BW2",) and take.truth.frame_start == 5
    assert take.poses.shape == (3, 40) and take.markers.shape == (3, 15, 3)
    # centred in the capture volume: markers and the root DoF moved together
    assert np.allclose(take.poses[:, 0:2].mean(0), take.markers[:, 0, 0:2].mean(0), atol=50)
    assert np.abs(take.truth.joint_positions[:, 0, 0:2]).max() < 300
    assert read_video(take.videos["BW2"], grey=True).shape == (3, 48, 64)
    err = capsys.readouterr().err
    assert "render: frame 3/3" in err
    cfg["data"]["test"][0]["start"] = 10_000
    path.write_text(yaml.safe_dump(cfg))
    assert main(["render", str(path)]) == 2
    assert "data.test[0].start" in capsys.readouterr().err
