"""Tests of the capture conditions (fasttrack.studio.conditions): each degradation changes the video the
stated way, and level 0 of each is bit-identical to the clean render. Small images, a few frames."""
from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from fasttrack.errors import InputError
from fasttrack.studio import render as rd
from fasttrack.studio.actor import build_actor, demo_walk
from fasttrack.studio.solids import at_time, capsules, concat, inflated, translated
from fasttrack.studio.conditions import (PRESETS, Conditions, given_cameras, jpeg_round_trip, mp4v_round_trip,
                                         psnr, resolve, scaled_body)
from fasttrack.studio.rig import preset
from fasttrack.studio.settings import ClothingSettings, DegradeSettings, StudioSettings
from fasttrack.studio.take import distractor_solids, write_take
from fasttrack.take import Truth, read_take
from fasttrack.vision.camera import look_at, perturbed, rotation_vector

ROOT = Path(__file__).resolve().parents[1]
#: sha1 of the clean render below (6 frames and 2 plates of BW1 and C1 at 96x72), made by the studio before
#: conditions existed: level 0 must keep it
CLEAN_SHA1 = "de1d95632a35f95e62db3e5d5474d417a54e4e85"
#: every degradation explicitly at level 0
LEVEL_ZERO = DegradeSettings(calib_rotation_deg=0.0, calib_centre_mm=0.0, calib_focal_pct=0.0, time_offset_frames=0.0,
                             noise_sigma=2.0, flicker_pct=0.0, lighting_pct=0.0, shutter=0.0, video_codec="none",
                             grey=False, occluder="none", prop="none", clothing_margin_mm=0.0, body_scale_pct=0.0)


def small_rig(names=("BW1", "C1"), width=96, height=72):
    return preset("humaneva").select(list(names)).resized(width, height)


def walker(n, start=(-1000.0, 0.0), heading=0.0, clothing=None):
    sk, R, t = demo_walk(n, start=start, heading=heading)
    return sk, t, build_actor(sk, R, t, clothing or ClothingSettings())


def demo_truth(n, t, sk):
    from fasttrack.body.model import body_from_lengths
    rng = np.random.default_rng(3)
    return Truth(name="demo", fps=60.0, markers=rng.normal(size=(n, 15, 3)) * 200.0 + [0.0, 0.0, 1000.0],
                 poses=rng.normal(size=(n, 40)), body=body_from_lengths(1700.0), joint_names=tuple(sk.names),
                 joint_positions=t, source="demo", seed=4, label="walk")


def render_hash(st, n=6):
    rig = small_rig()
    studio = rd.Studio(rig.cameras, st)
    _, _, solids = walker(n)
    h = hashlib.sha1()
    for f in range(n):
        ims, mks = studio.frame(solids, f)
        for a in ims + mks:
            h.update(a.tobytes())
    for i in range(2):
        for a in studio.plate_frames(i, 2):
            h.update(a.tobytes())
    return h.hexdigest()


def test_level_zero_is_bit_identical_to_the_clean_render():
    assert render_hash(StudioSettings(seed=3)) == CLEAN_SHA1
    assert render_hash(StudioSettings(seed=3, degrade=LEVEL_ZERO)) == CLEAN_SHA1
    assert render_hash(StudioSettings(seed=3, conditions="clean")) == CLEAN_SHA1


def test_level_zero_take_and_stamps(tmp_path):
    from fasttrack.experiment.artefacts import stamp, stamped_dict
    n = 3
    sk, t, solids = walker(n)
    truth = demo_truth(n, t, sk)
    rig = small_rig()
    takes = []
    for k, st in enumerate((StudioSettings(seed=2, codec="FFV1"), StudioSettings(seed=2, codec="FFV1", degrade=LEVEL_ZERO))):
        takes.append(write_take(tmp_path / f"t{k}", rig, st, solids, truth))
    a, b = takes
    for cam in rig.names:
        assert np.array_equal(a.read_video(cam), b.read_video(cam))
        assert np.array_equal(a.read_plates(cam), b.read_plates(cam))
        for ext in ("cal", "json"):
            assert (a.path / f"calibration/{cam}.{ext}").read_bytes() == (b.path / f"calibration/{cam}.{ext}").read_bytes()
    assert "conditions" not in a.info and "conditions" not in b.info
    # stamps: the new settings are left out at their defaults, and change the stamp when set
    assert "conditions" not in stamped_dict(StudioSettings()) and "degrade" not in stamped_dict(StudioSettings())
    base = stamp(StudioSettings())
    assert stamp(StudioSettings(conditions="humaneva")) != base
    assert stamp(StudioSettings(degrade=DegradeSettings(noise_sigma=5.0))) != base


# ----------------------------------------------------------------------------------------------
# calibration error and time offsets
# ----------------------------------------------------------------------------------------------

def test_a_known_calibration_perturbation_moves_a_point_by_the_expected_pixels():
    cam = look_at("A", (5000.0, 0.0, 1500.0), (0.0, 0.0, 1000.0), width=640, height=480, focal=900.0)
    Z = np.linalg.norm(cam.center - np.array([0.0, 0.0, 1000.0]))
    X = np.array([0.0, 0.0, 1000.0])                    # on the optical axis: projects to the principal point
    assert np.allclose(cam.project(X), cam.cc, atol=1e-9)
    theta = np.deg2rad(0.5)
    rot = perturbed(cam, [0.0, theta, 0.0], np.zeros(3))
    du = rot.project(X) - cam.project(X)
    assert abs(abs(du[0]) - 900.0 * np.tan(theta)) < 1e-6 and abs(du[1]) < 1e-9          # 7.85 px
    d = 20.0
    shift = perturbed(cam, np.zeros(3), d * cam.R[0])   # centre moved along the camera's x axis
    du = shift.project(X) - cam.project(X)
    assert abs(du[0] + 900.0 * d / Z) < 1e-6 and abs(du[1]) < 1e-9                     # -3.6 px
    Y = np.array([0.0, 800.0, 1300.0])
    foc = perturbed(cam, np.zeros(3), np.zeros(3), 1.02)
    assert np.allclose(foc.project(Y) - cam.cc, 1.02 * (cam.project(Y) - cam.cc), atol=1e-9)


def test_given_cameras_carry_the_drawn_errors_and_the_render_keeps_the_true_ones(tmp_path):
    rig = small_rig()
    c = Conditions(calib_rotation_deg=0.4, calib_centre_mm=15.0, calib_focal_pct=1.5)
    given = given_cameras(rig.cameras, c, seed=5)
    assert given_cameras(rig.cameras, Conditions(), seed=5) == rig.cameras
    for a, g in zip(rig.cameras, given):
        assert abs(np.rad2deg(np.linalg.norm(rotation_vector(g.R @ a.R.T))) - 0.4) < 1e-9
        assert abs(np.linalg.norm(g.center - a.center) - 15.0) < 1e-6
        assert np.allclose(np.abs(g.fc / a.fc - 1.0), 0.015)
    assert not np.allclose(given[0].R, given[1].R @ rig.cameras[1].R.T @ rig.cameras[0].R)   # drawn per camera
    n = 3
    sk, t, solids = walker(n)
    truth = demo_truth(n, t, sk)
    clean = write_take(tmp_path / "clean", rig, StudioSettings(seed=1, codec="FFV1"), solids, truth)
    st = StudioSettings(seed=1, codec="FFV1", degrade=DegradeSettings(calib_rotation_deg=0.4, calib_centre_mm=15.0,
                                                                      calib_focal_pct=1.5))
    take = write_take(tmp_path / "cal", rig, st, solids, truth)
    for cam in rig.names:
        assert np.array_equal(take.read_video(cam), clean.read_video(cam))      # rendered with the true cameras
    g5 = given_cameras(rig.cameras, resolve(st), seed=1)
    for back, g in zip(take.cameras, g5):                                       # the tracker is given these
        assert np.allclose(back.R, g.R, atol=1e-9) and np.allclose(back.T, g.T, atol=1e-6)
    rec = take.info["conditions"]
    assert rec["calibration_error"]["BW1"]["rotation_deg"] == pytest.approx(0.4)
    assert rec["calibration_error"]["BW1"]["px"] > 0.5
    assert np.allclose(rec["true_cameras"]["BW1"]["T"], rig.cameras[0].T)


def test_time_offset_renders_each_camera_at_its_own_time():
    rig = small_rig()
    _, _, solids = walker(8)
    st = StudioSettings(seed=3, degrade=DegradeSettings(time_offset_frames=2.0))
    studio = rd.Studio(rig.cameras, st)
    assert studio.offsets[0] == 0.0 and 0.0 < abs(studio.offsets[1]) <= 2.0
    clean = rd.Studio(rig.cameras, StudioSettings(seed=3))
    f = 4
    ims, _ = studio.frame(solids, f)
    ref, _ = clean.frame(at_time(solids, f + studio.offsets[1]), 0, frame_number=f)
    ref0, _ = clean.frame(solids, f)
    assert np.array_equal(ims[0], ref0[0]) and np.array_equal(ims[1], ref[1])
    assert not np.array_equal(ims[1], ref0[1])
    # integer times give the frame itself
    one = at_time(solids, 3.0)
    assert np.array_equal(one.params[0], solids.params[3])


# ----------------------------------------------------------------------------------------------
# sensor: noise, gain, blur
# ----------------------------------------------------------------------------------------------

def test_noise_sigma_is_the_measured_sigma():
    rig = small_rig(("BW1",), 160, 120)
    quiet = rd.Studio(rig.cameras, StudioSettings(seed=3, noise_sigma=0.0, blur_sigma=0.0))
    noisy = rd.Studio(rig.cameras, StudioSettings(seed=3, noise_sigma=0.0, blur_sigma=0.0,
                                                  degrade=DegradeSettings(noise_sigma=6.0)))
    a = np.stack(quiet.plate_frames(0, 3)).astype(float)
    b = np.stack(noisy.plate_frames(0, 3)).astype(float)
    inside = (a > 30) & (a < 225)                      # no clipping
    d = (b - a)[inside]
    # rounding of the noisy value adds its own variance (about 1/12); the noiseless image is rounded too
    assert abs(d.std() - 6.0) < 0.15 and abs(d.mean()) < 0.1


def test_lighting_change_and_flicker_scale_the_image():
    rig = small_rig(("BW1",), 96, 72)
    st0 = StudioSettings(seed=3, noise_sigma=0.0)
    lit = StudioSettings(seed=3, noise_sigma=0.0, degrade=DegradeSettings(lighting_pct=-10.0))
    _, _, solids = walker(2)
    a = rd.Studio(rig.cameras, st0).frame(solids, 1)[0][0].astype(float)
    b = rd.Studio(rig.cameras, lit).frame(solids, 1)[0][0].astype(float)
    assert abs(b.mean() / a.mean() - 0.9) < 0.005
    # the plates keep the plate session's light: lighting acts on the take only
    assert np.array_equal(rd.Studio(rig.cameras, lit).plate_frames(0, 1)[0], rd.Studio(rig.cameras, st0).plate_frames(0, 1)[0])
    fl = rd.Studio(rig.cameras, StudioSettings(seed=3, noise_sigma=0.0, degrade=DegradeSettings(flicker_pct=5.0)))
    ref = rd.Studio(rig.cameras, st0).plate_frames(0, 1)[0].astype(float).mean()
    ratios = np.array([p.astype(float).mean() / ref for p in fl.plate_frames(0, 60)])
    assert abs(ratios.std(ddof=1) - 0.05) < 0.012 and abs(ratios.mean() - 1.0) < 0.02


def test_motion_blur_widens_edges():
    rig = small_rig(("BW1",), 160, 120)
    cam = rig.cameras[0]
    # a vertical capsule sweeping 240 mm per frame along the camera's x axis
    n = 3
    ex = cam.R[0]
    base = np.array([0.0, 0.0, 0.0])
    ends = np.stack([np.stack([base + k * 240.0 * ex + [0, 0, 400.0], base + k * 240.0 * ex + [0, 0, 1600.0]])
                     for k in range(n)])[:, None]
    sol = capsules(ends, [[120.0, 120.0]], [[0.9, 0.9, 0.9]])
    st = StudioSettings(seed=3, noise_sigma=0.0, blur_sigma=0.0, background="plain", shadow=False)
    sharp_img, sharp_mask = rd.Studio(rig.cameras, st).frame(sol, 1)
    blur = StudioSettings(seed=3, noise_sigma=0.0, blur_sigma=0.0, background="plain", shadow=False,
                          degrade=DegradeSettings(shutter=1.0, shutter_samples=9))
    blur_img, blur_mask = rd.Studio(rig.cameras, blur).frame(sol, 1)
    plate = rd.Studio(rig.cameras, st).plate_frames(0, 1)[0].astype(float)
    sharp, soft = sharp_img[0].astype(float), blur_img[0].astype(float)
    rows = np.flatnonzero(sharp_mask[0].any(1))
    row = rows[len(rows) // 2]
    def footprint(img):    # pixels of the row that differ from the empty studio
        return int(np.sum(np.abs(img[row] - plate[row]) > 3))

    px_per_frame = cam.fc[0] * 240.0 / np.linalg.norm(cam.center - [0, 0, 1000.0])     # about 10 px
    # an open shutter of one frame smears each edge over half a frame's motion on either side
    assert footprint(soft) - footprint(sharp) >= px_per_frame - 3
    assert np.abs(np.diff(soft[row])).max() < 0.6 * np.abs(np.diff(sharp[row])).max()
    # the blurred mask is the majority mask: close to the sharp one
    assert abs(int(blur_mask[0].sum()) - int(sharp_mask[0].sum())) < 0.15 * sharp_mask[0].sum()


# ----------------------------------------------------------------------------------------------
# lossy video
# ----------------------------------------------------------------------------------------------

def test_codec_round_trip_lowers_psnr(tmp_path):
    rig = small_rig(("BW1",), 160, 120)
    _, _, solids = walker(6)
    studio = rd.Studio(rig.cameras, StudioSettings(seed=3))
    frames = [studio.frame(solids, f)[0][0] for f in range(6)]
    q90, q30 = psnr(frames[2], jpeg_round_trip(frames[2], 90)), psnr(frames[2], jpeg_round_trip(frames[2], 30))
    assert np.isinf(psnr(frames[2], frames[2]))
    assert 25.0 < q30 < q90 < 60.0
    dec = mp4v_round_trip(frames, 60.0)
    assert len(dec) == 6 and dec[0].shape == frames[0].shape
    assert 20.0 < psnr(frames[2], dec[2]) < 60.0
    # a take with MJPG: the stored video is exactly the JPEG round trip (stored losslessly), PSNR recorded
    n = 3
    sk, t, solids = walker(n)
    truth = demo_truth(n, t, sk)
    st = StudioSettings(seed=3, degrade=DegradeSettings(video_codec="MJPG", video_quality=30))
    take = write_take(tmp_path / "mjpg", rig, st, solids, truth)
    ref = rd.Studio(rig.cameras, StudioSettings(seed=3)).frame(solids, 1)[0][0]
    assert np.array_equal(take.read_video("BW1")[1], jpeg_round_trip(ref, 30))
    rec = take.info["conditions"]
    assert take.info["codec"] == "FFV1" and rec["video_codec"] == "MJPG" and rec["video_quality"] == 30
    assert rec["video_psnr_db"]["BW1"] == pytest.approx(psnr(ref, jpeg_round_trip(ref, 30)))
    with pytest.raises(InputError, match="mp4v"):
        resolve(StudioSettings(degrade=DegradeSettings(video_codec="mp4v", video_quality=50)))


# ----------------------------------------------------------------------------------------------
# distractor, occluders, clothing, body shape
# ----------------------------------------------------------------------------------------------

def test_occluder_share_is_measured_on_the_rendered_masks(tmp_path):
    rig = small_rig(("BW1", "BW2"), 120, 90)
    n = 4
    sk, t, solids = walker(n, start=(-40.0, 0.0))
    truth = demo_truth(n, t, sk)
    deg = DegradeSettings(occluder="pillar", occluder_width_mm=110.0, occluder_distance_mm=2500.0,
                          occluder_cameras=("BW1",))
    st = StudioSettings(seed=3, save_masks=True, degrade=deg)
    take = write_take(tmp_path / "occ", rig, st, solids, truth)
    clean = rd.Studio(rig.cameras, StudioSettings(seed=3))
    open_px = np.zeros(2)
    for f in range(n):
        open_px += [m.sum() for m in clean.frame(solids, f)[1]]
    seen = np.array([take.read_masks(c).sum() for c in rig.names], dtype=float)
    share = 1.0 - seen / open_px
    rec = take.info["conditions"]
    assert rec["occluded_share"]["BW1"] == pytest.approx(share[0]) and 0.1 < share[0] < 0.95
    assert rec["occluded_share"]["BW2"] == pytest.approx(0.0) and share[1] == pytest.approx(0.0)
    for f in range(n):                                   # hidden pixels are a subset of the open ones
        m_open = clean.frame(solids, f)[1][0]
        assert not np.any(take.read_masks("BW1")[f] & ~m_open.astype(bool))
    # the pillar is part of the empty studio too (the plates see it)
    assert np.mean(take.read_plates("BW1")[0] != clean.plate_frames(0, 1)[0]) > 0.02
    # an occluder in the actor's way is refused
    with pytest.raises(InputError, match="occluder_distance_mm"):
        write_take(tmp_path / "bad", rig, dataclasses.replace(st, degrade=dataclasses.replace(deg, occluder_distance_mm=0.0)),
                   solids, truth)


def test_a_distractor_appears_in_the_foreground_but_not_in_the_truth(tmp_path):
    from fasttrack.vision.background import BackgroundModel
    from fasttrack.vision.settings import ObserveSettings
    rig = small_rig(("BW1",), 160, 120)
    n = 3
    sk, t, solids = walker(n, start=(-600.0, -300.0))
    _, _, other = walker(n, start=(-300.0, 1400.0), heading=180.0,
                         clothing=ClothingSettings(shirt=(0.9, 0.2, 0.1), trousers=(0.8, 0.8, 0.7)))
    truth = demo_truth(n, t, sk)
    st = StudioSettings(seed=3, save_masks=True, codec="FFV1")
    take = write_take(tmp_path / "dis", rig, st, solids, truth, distractor=other)
    alone = rd.Studio(rig.cameras, StudioSettings(seed=3)).frame(other, 1)[1][0].astype(bool)
    actor = rd.Studio(rig.cameras, StudioSettings(seed=3)).frame(solids, 1)[1][0].astype(bool)
    only = alone & ~actor
    assert only.sum() > 50
    masks = take.read_masks("BW1")
    assert not np.any(masks[1].astype(bool) & only)               # the truth holds the actor only
    assert np.all(masks[1].astype(bool) <= actor)
    model = BackgroundModel.fit(take.read_plates("BW1"), grey=True)
    fg = model.foreground(take.read_video("BW1")[1], ObserveSettings(min_area=10)).astype(bool)
    assert fg[only].mean() > 0.6                                  # the distractor is foreground
    assert fg[actor].mean() > 0.6


def test_distractor_from_a_mocap_take():
    c = Conditions(distractor=ROOT / "data/mocap/cmu/bvh/07_02.bvh", distractor_start=10,
                   distractor_offset_mm=(500.0, 2500.0))
    sol = distractor_solids(c, 60.0, 8)
    assert sol.n_frames == 8
    lo, hi = sol.bounds[..., 0, :2].min((0, 1)), sol.bounds[..., 1, :2].max((0, 1))
    assert np.linalg.norm(0.5 * (lo + hi) - [500.0, 2500.0]) < 400.0
    assert distractor_solids(Conditions(), 60.0, 8) is None


def test_loose_clothing_widens_the_silhouette_by_the_margin():
    rig = small_rig(("BW1",), 320, 240)
    cam = rig.cameras[0]
    ends = np.array([[[[0.0, 0.0, 300.0], [0.0, 0.0, 1500.0]]]])
    sol = capsules(ends, [[100.0, 100.0]], [[0.9, 0.9, 0.9]])
    st = StudioSettings(seed=3)
    m0 = rd.Studio(rig.cameras, st).frame(sol, 0)[1][0]
    m1 = rd.Studio(rig.cameras, st).frame(inflated(sol, 40.0), 0)[1][0]
    row = int(np.mean(np.flatnonzero(m0.any(1))))
    Z = cam.to_camera(np.array([0.0, 0.0, 900.0]))[2]
    expect = 2 * 40.0 * cam.fc[0] / Z
    assert abs((m1[row].sum() - m0[row].sum()) - expect) < 2.5
    # ellipsoids: semi-axes grow by the margin
    _, _, actor = walker(1)
    big = inflated(actor, 25.0)
    ell = np.flatnonzero(actor.kind == 1)[0]
    s0 = 1.0 / np.linalg.svd(actor.params[0, ell, 3:12].reshape(3, 3), compute_uv=False)
    s1 = 1.0 / np.linalg.svd(big.params[0, ell, 3:12].reshape(3, 3), compute_uv=False)
    assert np.allclose(s1, s0 + 25.0)
    assert inflated(actor, 0.0) is actor


def test_body_scale_is_what_the_tracker_is_given(tmp_path):
    n = 2
    sk, t, solids = walker(n)
    truth = demo_truth(n, t, sk)
    st = StudioSettings(seed=3, codec="FFV1", degrade=DegradeSettings(body_scale_pct=-8.0))
    take = write_take(tmp_path / "b", small_rig(), st, solids, truth)
    assert take.body.height == pytest.approx(0.92 * truth.body.height)
    assert np.allclose(take.body.seg_length, 0.92 * truth.body.seg_length)
    assert np.allclose(take.body.marker_offsets, 0.92 * truth.body.marker_offsets)
    assert np.array_equal(take.markers, truth.markers)            # the ground truth is the actor's
    assert scaled_body(truth.body, 0.0) is truth.body


# ----------------------------------------------------------------------------------------------
# the preset, the config and the contact sheet
# ----------------------------------------------------------------------------------------------

def test_humaneva_preset_values_and_overrides():
    c = resolve(StudioSettings(conditions="humaneva"))
    for k, v in PRESETS["humaneva"].items():
        assert getattr(c, k) == v
    assert c.grey and c.video_codec == "MJPG" and c.noise_sigma == 4.0
    c2 = resolve(StudioSettings(conditions="humaneva", degrade=DegradeSettings(calib_rotation_deg=1.0, video_codec="mp4v")))
    assert c2.calib_rotation_deg == 1.0 and c2.calib_centre_mm == 5.0 and c2.video_quality is None
    assert resolve(StudioSettings(noise_sigma=3.0)).noise_sigma == 3.0
    with pytest.raises(InputError, match="studio.conditions"):
        resolve(StudioSettings(conditions="lab"))


def test_humaneva_preset_take_records_its_conditions(tmp_path):
    import cv2
    from fasttrack.studio.take import studio_rig
    st = StudioSettings(seed=3, conditions="humaneva", rig="humaneva", cameras=("BW1", "C1"), image_size=(96, 72))
    rig = studio_rig(st)
    assert all(c.grey for c in rig.cameras)                       # grey sensors, the colour camera too
    n = 3
    sk, t, solids = walker(n)
    take = write_take(tmp_path / "he", rig, st, solids, demo_truth(n, t, sk))
    rec = take.info["conditions"]
    assert rec["preset"] == "humaneva" and rec["video_quality"] == 75 and rec["shutter"] == 0.5
    assert set(rec["calibration_error"]) == {"BW1", "C1"} and all(np.isfinite(list(rec["video_psnr_db"].values())))
    doc = json.loads((take.path / "rig.json").read_text())
    assert all(c["grey"] for c in doc["cameras"])
    sheet = cv2.imread(str(take.path / "contact_sheet.png"))
    assert sheet is not None and sheet.shape[1] == 3 * 48


def test_config_section_and_errors(tmp_path):
    from fasttrack.config import load_config
    text = (ROOT / "configs/quickstart.yaml").read_text().replace(
        "  seed: 0\n\nobserve:", "  seed: 0\n  conditions: humaneva\n  degrade: {occluder: pillar, occluder_width_mm: 250}\n\nobserve:")
    p = tmp_path / "c.yaml"
    p.write_text(text.replace("../", str(ROOT) + "/"))
    cfg = load_config(p)
    assert cfg.studio.conditions == "humaneva" and cfg.studio.degrade.occluder == "pillar"
    p.write_text(text.replace("../", str(ROOT) + "/").replace("occluder: pillar", "occluder: wall"))
    with pytest.raises(InputError, match="occluder"):
        load_config(p)
    p.write_text(text.replace("../", str(ROOT) + "/").replace("occluder_width_mm: 250", "noise_sigma: -1"))
    with pytest.raises(InputError, match="noise_sigma"):
        load_config(p)


def test_render_command_with_conditions(tmp_path, capsys):
    import yaml
    from fasttrack.cli import main
    amc = {"file": str(ROOT / "data/mocap/cmu/amc/35/30fps/35_29.amc"), "skeleton": str(ROOT / "data/mocap/cmu/amc/35/35.asf"),
           "label": "walk", "start": 5}
    cfg = {"name": "t", "output": str(tmp_path / "run"), "data": {"fps": 30, "test": [amc]},
           "studio": {"rig": "quad", "fps": 30, "cameras": ["BW2"], "image_size": [64, 48], "background_frames": 2,
                      "conditions": "humaneva",
                      "degrade": {"distractor": str(ROOT / "data/mocap/cmu/bvh/07_02.bvh"), "clothing_margin_mm": 30.0,
                                  "body_scale_pct": 5.0}}}
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(cfg))
    assert main(["render", str(path), "--frames", "2"]) == 0
    take = read_take(tmp_path / "run" / "take", need_truth=True)
    rec = take.info["conditions"]
    assert rec["preset"] == "humaneva" and rec["distractor"].endswith("07_02.bvh") and rec["clothing_margin_mm"] == 30.0
    assert rec["body_scale_pct"] == 5.0 and take.read_video("BW2").shape == (2, 48, 64)
    # a bad preset or a distractor in the actor's way: one line, exit 2
    cfg["studio"]["degrade"]["distractor_offset_mm"] = [0.0, 0.0]
    path.write_text(yaml.safe_dump(cfg))
    assert main(["render", str(path), "--frames", "2"]) == 2
    assert "distractor_offset_mm" in capsys.readouterr().err
    cfg["studio"]["conditions"] = "lab"
    path.write_text(yaml.safe_dump(cfg))
    assert main(["render", str(path), "--frames", "2"]) == 2
    err = capsys.readouterr().err
    assert "studio.conditions" in err and "Traceback" not in err


# ----------------------------------------------------------------------------------------------
# moving prop
# ----------------------------------------------------------------------------------------------

def _blob_centroid(mask: np.ndarray) -> np.ndarray:
    ys, xs = np.nonzero(mask)
    return np.array([xs.mean(), ys.mean()])


def _prop_scene(n: int = 5):
    """(rig, its camera, n, root track, solids, truth) of the prop tests: one 160x120 camera, an actor walking n frames."""
    rig = small_rig(("BW1",), 160, 120)
    sk, t, solids = walker(n, start=(-600.0, -300.0))
    return rig, rig.cameras[0], n, t, solids, demo_truth(n, t, sk)


def test_a_moving_prop_is_foreground_moves_along_its_path_and_is_not_in_the_plates(tmp_path):
    import cv2
    from fasttrack.studio.conditions import prop_path, prop_solids
    from fasttrack.vision.background import BackgroundModel
    from fasttrack.vision.settings import ObserveSettings
    rig, cam, n, t, solids, truth = _prop_scene()
    # a ball 400 mm across rolling at 6 m/s (100 mm per frame at 60 fps) along -x, 1.2 m from the actor
    deg = DegradeSettings(prop="ball", prop_size_mm=400.0, prop_start_mm=(800.0, -1500.0), prop_speed_mps=6.0,
                          prop_heading_deg=180.0)
    st = StudioSettings(seed=3, save_masks=True, codec="FFV1", shadow=False, degrade=deg)
    take = write_take(tmp_path / "prop", rig, st, solids, truth)
    clean = write_take(tmp_path / "clean", rig, StudioSettings(seed=3, save_masks=True, codec="FFV1", shadow=False),
                       solids, truth)
    # absent from the plates (the empty studio of the plate session), never in the truth
    assert np.array_equal(take.read_plates("BW1"), clean.read_plates("BW1"))
    assert np.array_equal(take.read_masks("BW1"), clean.read_masks("BW1"))
    prop = prop_solids(resolve(st), st.fps, n)
    xy = prop_path(resolve(st), st.fps, n)
    assert np.allclose(xy[-1] - xy[0], [-400.0, 0.0])                 # 6 m/s for 4 frames at 60 fps
    alone = rd.Studio(rig.cameras, StudioSettings(seed=3, shadow=False))
    model = BackgroundModel.fit(take.read_plates("BW1"), grey=True)
    video = take.read_video("BW1")
    centroids, projected = [], []
    for f in range(n):
        only = alone.frame(prop, f)[1][0].astype(bool) & ~clean.read_masks("BW1")[f].astype(bool)
        assert only.sum() > 80                                         # in view: about 20 px across
        fg = model.foreground(video[f], ObserveSettings(min_area=10)).astype(bool)
        assert fg[only].mean() > 0.6                                   # background subtraction sees it
        actor = cv2.dilate(clean.read_masks("BW1")[f], np.ones((5, 5), np.uint8)).astype(bool)
        centroids.append(_blob_centroid(fg & ~actor))                  # the foreground that is not the actor
        projected.append(cam.project(np.array([xy[f, 0], xy[f, 1], 200.0])))
    shift, expect = centroids[-1] - centroids[0], projected[-1] - projected[0]
    assert np.linalg.norm(expect) > 10.0                               # it moves (about 14 px)
    assert np.linalg.norm(shift - expect) < 1.0 + 0.1 * np.linalg.norm(expect)
    steps = np.diff(np.array(centroids), axis=0)                       # frame by frame along the path
    assert np.all(steps @ expect > 0)
    rec = take.info["conditions"]
    assert rec["prop"] == "ball" and rec["prop_size_mm"] == 400.0 and rec["prop_speed_mps"] == 6.0
    assert rec["prop_start_mm"] == [800.0, -1500.0] and rec["prop_end_mm"] == pytest.approx([400.0, -1500.0])
    assert rec["prop_frames_in_view"] == {"BW1": n} and "prop_height_mm" not in rec
    assert rec["prop_hidden_share"]["BW1"] == pytest.approx(0.0)        # it passes beside the actor
    # none (any size or path) is the clean take, bit for bit
    off = write_take(tmp_path / "off", rig, dataclasses.replace(st, degrade=dataclasses.replace(deg, prop="none")),
                     solids, truth)
    assert np.array_equal(off.read_video("BW1"), clean.read_video("BW1")) and "conditions" not in off.info


def test_a_prop_passes_between_the_camera_and_the_actor(tmp_path):
    from fasttrack.studio.take import describe_lines
    rig, cam, n, t, solids, truth = _prop_scene()
    # a barrel 300 mm across, 1.8 m tall, crossing the line from BW1 to the actor 900 mm in front of it at frame 2
    u = (cam.center[:2] - t[2, 0, :2]) / np.linalg.norm(cam.center[:2] - t[2, 0, :2])
    cross, side = t[2, 0, :2] + 900.0 * u, np.array([-u[1], u[0]])
    speed = 3.0                                                        # 50 mm per frame
    deg = DegradeSettings(prop="barrel", prop_size_mm=300.0, prop_height_mm=1800.0,
                          prop_start_mm=tuple(cross - 2 * 50.0 * side), prop_speed_mps=speed,
                          prop_heading_deg=float(np.rad2deg(np.arctan2(side[1], side[0]))))
    st = StudioSettings(seed=3, save_masks=True, codec="FFV1", degrade=deg)
    take = write_take(tmp_path / "barrel", rig, st, solids, truth)
    open_mask = rd.Studio(rig.cameras, StudioSettings(seed=3)).frame(solids, 2)[1][0].astype(bool)
    seen = take.read_masks("BW1")[2].astype(bool)
    assert np.all(seen <= open_mask)                                   # the truth: the actor's visible pixels
    assert seen.sum() < 0.5 * open_mask.sum()                          # the barrel hides most of it
    rec = take.info["conditions"]
    assert rec["prop"] == "barrel" and rec["prop_height_mm"] == 1800.0
    open_px = sum(rd.Studio(rig.cameras, StudioSettings(seed=3)).frame(solids, f)[1][0].sum() for f in range(n))
    share = 1.0 - take.read_masks("BW1").sum() / open_px                # measured on the rendered masks
    assert rec["prop_hidden_share"]["BW1"] == pytest.approx(share) and rec["prop_hidden_share_all"] == pytest.approx(share)
    assert 0.2 < share < 1.0
    lines = describe_lines(resolve(st), st, rec)
    assert any("prop barrel 300 mm 3 m/s" in x for x in lines)
    assert lines[-1] == f"prop in view 5-5 frames, hides {100 * share:.0f} %"
    # a path through the actor or an occluder, or a barrel shorter than it is wide: one line naming the key
    for bad, key in ((dataclasses.replace(deg, prop_start_mm=tuple(t[0, 0, :2]), prop_speed_mps=0.0), "prop_start_mm"),
                     (dataclasses.replace(deg, occluder="pillar", occluder_distance_mm=263.0, occluder_width_mm=400.0),
                      "prop_start_mm: the prop runs into the occluder"),
                     (dataclasses.replace(deg, prop_height_mm=200.0), "prop_height_mm")):
        with pytest.raises(InputError, match=key) as e:
            write_take(tmp_path / "bad", rig, dataclasses.replace(st, degrade=bad), solids, truth)
        assert "\n" not in str(e.value)


def test_prop_settings_errors(tmp_path):
    from fasttrack.config import load_config
    text = (ROOT / "configs/quickstart.yaml").read_text().replace("../", str(ROOT) + "/")
    good = "  seed: 0\n  degrade: {prop: ball, prop_size_mm: 400, prop_start_mm: [1500, 1000], prop_speed_mps: 1.2}\n\nobserve:"
    p = tmp_path / "c.yaml"
    p.write_text(text.replace("  seed: 0\n\nobserve:", good))
    cfg = load_config(p)
    assert cfg.studio.degrade.prop == "ball" and cfg.studio.degrade.prop_start_mm == (1500.0, 1000.0)
    for old, new, key in (("prop: ball", "prop: chair", "prop"), ("prop_size_mm: 400", "prop_size_mm: 0", "prop_size_mm"),
                          ("prop_speed_mps: 1.2", "prop_speed_mps: 50", "prop_speed_mps"),
                          ("prop_start_mm: [1500, 1000]", "prop_start_mm: [1500]", "prop_start_mm")):
        p.write_text(text.replace("  seed: 0\n\nobserve:", good.replace(old, new)))
        with pytest.raises(InputError, match=key) as e:
            load_config(p)
        assert "\n" not in str(e.value)
