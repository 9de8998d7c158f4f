"""Tests of fasttrack.vision.background and fasttrack.vision.observe on synthetic images."""
from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest

from fasttrack.schema import from_dict
from fasttrack.errors import InputError
from fasttrack.vision.background import (SHADOW, BackgroundModel, classify_reference,
                                         clean_mask)
from fasttrack.vision.camera import look_at
from fasttrack.vision.observe import (ObservationSequence, background_models, edge_map, observe_frame,
                                      truncated_distance)
from fasttrack.vision.settings import ObserveSettings

S = ObserveSettings()


# ------------------------------------------------------------------------------------------ scenes

def _texture(rng, h, w, grey, sigma=0.8, lo=60.0, hi=220.0):
    base = cv2.GaussianBlur(rng.random((h, w)).astype(np.float32), (0, 0), sigma)
    base = (base - base.min()) / (base.max() - base.min())
    g = (lo + (hi - lo) * base)[:, :, None]
    return g if grey else g * np.array([0.85, 1.0, 1.1])     # brownish grey: channels correlated


def _noisy(rng, img, sd=2.0):
    return np.clip(np.rint(img + rng.normal(0.0, sd, img.shape)), 0, 255).astype(np.uint8)


def _scene(rng, grey, h=180, w=240, n_plates=8):
    """Plates, a frame with an actor polygon (own colour) and a 0.6× shadow beside it, both masks."""
    bg = _texture(rng, h, w, grey)
    plates = [_noisy(rng, bg) for _ in range(n_plates)]
    actor = np.zeros((h, w), np.uint8)
    cv2.fillPoly(actor, [np.array([[100, 30], [140, 35], [150, 100], [135, 150], [105, 150], [95, 100]],
                                  np.int32)], 1)
    shadow = np.zeros((h, w), np.uint8)
    cv2.fillPoly(shadow, [np.array([[135, 150], [215, 135], [230, 178], [100, 178]], np.int32)], 1)
    shadow &= 1 - actor
    frame = bg.copy()
    frame[shadow == 1] *= 0.6
    # grey: a uniform actor whose brightness ratio to the background lies inside [lo, hi]
    frame[actor == 1] = 100.0 if grey else (40.0, 160.0, 210.0)
    return plates, _noisy(rng, frame), actor, shadow


def _iou(a, b):
    return (a.astype(bool) & b.astype(bool)).sum() / (a.astype(bool) | b.astype(bool)).sum()


# ------------------------------------------------------------------------------------------ model

def test_fit_mean_variance_and_floor():
    rng = np.random.default_rng(0)
    plates = rng.integers(0, 256, size=(6, 5, 7, 3), dtype=np.uint8)
    plates[:, 0, 0] = 77                                   # constant pixel: variance 0 → floor
    m = BackgroundModel.fit(plates, var_floor=4.0)
    np.testing.assert_allclose(m.mean, plates.mean(axis=0), rtol=1e-6)
    np.testing.assert_allclose(m.var, np.maximum(plates.astype(float).var(axis=0, ddof=1), 4.0), rtol=1e-5)
    assert np.all(m.var[0, 0] == 4.0) and m.channels == 3 and m.n_plates == 6
    one = BackgroundModel.fit(plates[:1], var_floor=9.0)
    assert np.all(one.var == 9.0)
    grey = BackgroundModel.fit(list(plates), grey=True)
    assert grey.grey and grey.mean.shape == (5, 7, 1)
    np.testing.assert_allclose(grey.mean[:, :, 0],
                               np.mean([cv2.cvtColor(p, cv2.COLOR_BGR2GRAY) for p in plates], axis=0), rtol=1e-6)


def test_fit_rejects_bad_plates():
    with pytest.raises(InputError, match="no background plates"):
        BackgroundModel.fit([])
    with pytest.raises(InputError, match="differs from the first plate"):
        BackgroundModel.fit([np.zeros((4, 5), np.uint8), np.zeros((4, 6), np.uint8)])
    with pytest.raises(InputError, match="NaN"):
        BackgroundModel.fit([np.full((4, 5), np.nan)])


@pytest.mark.parametrize("grey,window", [(False, 1), (False, 3), (True, 3), (True, 5)])
def test_classify_kernel_matches_numpy_reference(grey, window):
    rng = np.random.default_rng(1)
    plates, frame, _, _ = _scene(rng, grey)
    m = BackgroundModel.fit(plates)
    st = replace(S, shadow_window_grey=max(window, 3), shadow_window_colour=window)
    lab = m.classify(frame, st)
    ref = classify_reference(m, frame, st)
    assert lab.dtype == np.uint8 and lab.shape == (180, 240)
    # float32 planes vs float64 reference: only pixels sitting on a threshold may differ
    assert (lab != ref).mean() < 1e-3
    assert {0, 1, 2} <= set(np.unique(ref))


@pytest.mark.parametrize("grey", [False, True])
def test_actor_mask_recovered_and_shadow_rejected(grey):
    rng = np.random.default_rng(2)
    plates, frame, actor, shadow = _scene(rng, grey)
    m = BackgroundModel.fit(plates, var_floor=S.var_floor)
    fg = m.foreground(frame, S)
    labels = m.classify(frame, S)
    assert fg.dtype == np.uint8 and set(np.unique(fg)) <= {0, 1}
    assert _iou(fg, actor) > 0.9
    assert (fg[shadow == 1]).mean() < 0.01
    assert (labels[shadow == 1] == SHADOW).mean() > 0.95
    assert (labels[actor == 1] == SHADOW).mean() < 0.02
    # the shadow test is what removes it: without it the shadow is foreground
    no_shadow = m.foreground(frame, replace(S, shadow=False))
    assert (no_shadow[shadow == 1]).mean() > 0.9


def test_clean_mask_removes_speckle_and_small_components():
    rng = np.random.default_rng(3)
    h, w = 120, 160
    truth = np.zeros((h, w), np.uint8)
    cv2.rectangle(truth, (40, 20), (90, 100), 1, -1)
    other = np.zeros((h, w), np.uint8)
    cv2.circle(other, (130, 40), 12, 1, -1)                  # second big component (area ≈ 450)
    small = np.zeros((h, w), np.uint8)
    cv2.rectangle(small, (130, 95), (136, 101), 1, -1)       # 49 px: below min_area
    speckle = (rng.random((h, w)) < 0.02).astype(np.uint8)
    holes = (rng.random((h, w)) < 0.02).astype(np.uint8)
    noisy = ((truth | other | small | speckle) & ~(holes & truth)).astype(np.uint8)
    st = replace(S, open_size=3, close_size=5, min_area=100)
    out = clean_mask(noisy, st)
    assert out.dtype == np.uint8
    assert _iou(out, truth | other) > 0.97
    assert out[small == 1].sum() == 0
    n, _ = cv2.connectedComponents(out, connectivity=8)
    assert n - 1 == 2
    largest = clean_mask(noisy, replace(st, max_components=1))
    assert _iou(largest, truth) > 0.97 and largest[other == 1].sum() == 0


def test_save_load_roundtrip(tmp_path):
    rng = np.random.default_rng(4)
    m = BackgroundModel.fit(rng.integers(0, 256, size=(3, 6, 8), dtype=np.uint8), var_floor=5.0)
    path = tmp_path / "c1.npz"
    m.save(path)
    back = BackgroundModel.load(path)
    np.testing.assert_array_equal(back.mean, m.mean)
    np.testing.assert_array_equal(back.var, m.var)
    assert back.var_floor == 5.0 and back.n_plates == 3 and back.grey
    assert [p.name for p in tmp_path.iterdir()] == ["c1.npz"]          # no temporary left behind
    bad = tmp_path / "bad.npz"
    np.savez(bad, x=np.zeros(3))
    with pytest.raises(InputError, match="bad.npz.*not a fasttrack background model"):
        BackgroundModel.load(bad)
    with pytest.raises(InputError, match="missing.npz"):
        BackgroundModel.load(tmp_path / "missing.npz")
    with pytest.raises(InputError, match=r"\.npz"):
        m.save(tmp_path / "c1.bin")


def test_classify_input_errors():
    m = BackgroundModel.fit([np.zeros((10, 12), np.uint8)])
    with pytest.raises(InputError, match="cam7 frame 3: image is 13x10"):
        m.classify(np.zeros((10, 13), np.uint8), S, where="cam7 frame 3")
    with pytest.raises(InputError, match="8-bit"):
        m.classify(np.zeros((10, 12)), S)
    colour = BackgroundModel.fit([np.zeros((10, 12, 3), np.uint8)])
    with pytest.raises(InputError, match="grey image was given to a colour"):
        colour.classify(np.zeros((10, 12), np.uint8), S)
    with pytest.raises(InputError, match="shadow_lo"):
        m.classify(np.zeros((10, 12), np.uint8), replace(S, shadow_lo=0.9, shadow_hi=0.5))


def test_settings_load_and_reject():
    st = from_dict(ObserveSettings, {"edge_method": "gradient", "min_area": 10})
    assert st.edge_method == "gradient" and st.min_area == 10 and st.scale == 0.5
    with pytest.raises(InputError, match="edge_method"):
        from_dict(ObserveSettings, {"edge_method": "sobel"})
    with pytest.raises(InputError, match="fg_threshold"):
        from_dict(ObserveSettings, {"fg_threshold": -1})


# ------------------------------------------------------------------------------------------ edges

def _brute_force_dt(edges, d_max):
    ey, ex = np.nonzero(edges)
    yy, xx = np.mgrid[: edges.shape[0], : edges.shape[1]]
    d = np.sqrt((yy[..., None] - ey) ** 2 + (xx[..., None] - ex) ** 2).min(axis=-1)
    return np.minimum(d, d_max)


@pytest.mark.parametrize("d_max", [3.0, 7.5, 100.0])
def test_truncated_distance_equals_brute_force(d_max):
    rng = np.random.default_rng(5)
    edges = (rng.random((23, 31)) < 0.03).astype(np.uint8)
    edges[5, 5:20] = 1
    dt = truncated_distance(edges, d_max)
    assert dt.dtype == np.float32 and dt.shape == edges.shape
    np.testing.assert_allclose(dt, _brute_force_dt(edges, d_max), atol=1e-4)
    assert np.all(truncated_distance(np.zeros((4, 5), np.uint8), d_max) == np.float32(d_max))


@pytest.mark.parametrize("method", ["canny", "gradient"])
def test_edge_map_finds_step_and_band_removes_clutter(method):
    g = np.full((60, 80), 50, np.uint8)
    g[:, 40:] = 200                                # a step edge at x = 39.5 ...
    g[5:10, 5:10] = 200                            # ... and clutter far from the foreground
    fg = np.zeros_like(g)
    fg[20:40, 35:45] = 1
    st = replace(S, edge_method=method, edge_band=6.0)
    free = edge_map(g, None, st)
    assert free[:, 38:42].any(axis=1)[5:55].all() and free[3:12, 3:12].any()
    band = edge_map(g, fg, st)
    assert band[3:12, 3:12].sum() == 0                 # clutter gone
    assert band[25, 37:43].any()                       # step kept beside the foreground
    assert band[:12].sum() == 0 and band[50:].sum() == 0
    assert edge_map(g, np.zeros_like(fg), st).sum() == 0


# ------------------------------------------------------------------------------------------ observe

def _camera_scene(rng, X_world, radius=20.0, w=160, h=120):
    cam = look_at("c1", (3000.0, 800.0, 1500.0), (0.0, 0.0, 900.0), width=w, height=h, focal=200.0)
    bg = _texture(rng, h, w, grey=False)
    plates = [_noisy(rng, bg) for _ in range(5)]
    uv = cam.project(X_world)
    big = np.zeros((h * 16, w * 16), np.float32)     # anti-aliased disk centred at uv (pixel centres)
    cv2.circle(big, tuple(int(round(c)) for c in (uv + 0.5) * 16 - 0.5), int(radius * 16), 1.0, -1)
    cover = cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA)[:, :, None]
    frame = _noisy(rng, bg * (1 - cover) + cover * np.array([30.0, 60.0, 40.0]))
    return cam, BackgroundModel.fit(plates), frame, plates


@pytest.mark.parametrize("scale", [1.0, 0.5, 0.25])
def test_scaled_observation_consistent_with_camera_scaled(scale):
    rng = np.random.default_rng(6)
    X = np.array([200.0, -300.0, 1100.0])
    cam, model, frame, _ = _camera_scene(rng, X)
    st = replace(S, scale=scale, min_area=20)
    obs, full = observe_frame([frame], [model], [cam], st, return_full=True)
    cs = cam.scaled(scale)
    assert obs.fg.shape == (1, cs.height, cs.width) and obs.fg.dtype == np.uint8
    assert obs.edge_dt.shape == obs.fg.shape and obs.edge_dt.dtype == np.float32
    assert obs.cameras[0].width == cs.width and obs.cameras[0].height == cs.height
    np.testing.assert_allclose(obs.cameras[0].fc, cs.fc)
    np.testing.assert_allclose(obs.cameras[0].cc, cs.cc)
    assert full[0].shape == (120, 160)
    # the disk's centroid at this scale is where the scaled camera projects its centre
    ys, xs = np.nonzero(obs.fg[0])
    np.testing.assert_allclose([xs.mean(), ys.mean()], cs.project(X), atol=0.25)
    # its boundary is an edge: dt at the centre ≈ radius·s (truncated at d_max)
    u, v = np.rint(cs.project(X)).astype(int)
    assert abs(obs.edge_dt[0, v, u] - min(20.0 * scale, st.edge_dmax)) < 1.5
    assert obs.edge_dt.max() <= st.edge_dmax


def test_grey_camera_observation_from_bgr_frames():
    rng = np.random.default_rng(10)
    X = np.array([0.0, 300.0, 1000.0])
    cam, _, frame, plates = _camera_scene(rng, X)
    grey_cam = replace(cam, grey=True)
    model = BackgroundModel.fit(plates, grey=True)       # plates arrive as BGR video frames
    obs = observe_frame([frame], [model], [grey_cam], replace(S, min_area=20))
    ys, xs = np.nonzero(obs.fg[0])
    np.testing.assert_allclose([xs.mean(), ys.mean()], grey_cam.scaled(0.5).project(X), atol=0.3)


def test_observe_frame_errors():
    rng = np.random.default_rng(7)
    cam, model, frame, _ = _camera_scene(rng, np.zeros(3))
    with pytest.raises(InputError, match="2 images, 1 background models and 1 cameras"):
        observe_frame([frame, frame], [model], [cam], S)
    small = look_at("c2", (3000.0, 0.0, 1500.0), (0.0, 0.0, 900.0), width=80, height=60)
    with pytest.raises(InputError, match="camera c2 is calibrated for 80x60"):
        observe_frame([frame], [model], [small], S)


# ------------------------------------------------------------------------------------------ video

def _write_avi(path, frames, fps=30.0):
    h, w = frames[0].shape[:2]
    wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
    assert wr.isOpened()
    for f in frames:
        wr.write(f)
    wr.release()


def test_observation_sequence_reads_videos(tmp_path):
    rng = np.random.default_rng(8)
    cam, _, _, plates = _camera_scene(rng, np.zeros(3))
    _write_avi(tmp_path / "bg.avi", plates)
    centres = [np.array([0.0, y, 1000.0]) for y in (-400.0, -200.0, 0.0, 200.0)]
    frames = [_camera_scene(np.random.default_rng(8), X)[2] for X in centres]
    _write_avi(tmp_path / "c1.avi", frames)
    models = background_models([tmp_path / "bg.avi"], [cam], S)
    assert models[0].n_plates == 5
    calls = []
    st = replace(S, scale=0.5, min_area=20)
    seq = ObservationSequence([tmp_path / "c1.avi"], models, [cam], st, start=1, count=3,
                              progress=lambda i, n: calls.append((i, n)))
    assert len(seq) == 3
    out = list(seq)
    assert calls == [(1, 3), (2, 3), (3, 3)]
    cs = cam.scaled(0.5)
    for obs, X in zip(out, centres[1:]):
        assert obs.fg.shape == (1, 60, 80)
        ys, xs = np.nonzero(obs.fg[0])
        np.testing.assert_allclose([xs.mean(), ys.mean()], cs.project(X), atol=0.6)   # MJPG is lossy
    full = list(ObservationSequence([tmp_path / "c1.avi"], models, [cam], st, count=1, return_full=True))
    assert full[0][1][0].shape == (120, 160)


def test_observation_sequence_errors(tmp_path):
    rng = np.random.default_rng(9)
    cam, model, frame, _ = _camera_scene(rng, np.zeros(3))
    missing = tmp_path / "nope.avi"
    with pytest.raises(InputError, match="nope.avi: cannot open the video"):
        ObservationSequence([missing], [model], [cam], S)
    junk = tmp_path / "junk.avi"
    junk.write_bytes(b"not a video")
    with pytest.raises(InputError, match="junk.avi: cannot open the video"):
        ObservationSequence([junk], [model], [cam], S)
    _write_avi(tmp_path / "short.avi", [frame, frame])
    with pytest.raises(InputError, match=r"short.avi: has 2 frames but frames 1\.\.4 were asked"):
        ObservationSequence([tmp_path / "short.avi"], [model], [cam], S, start=1, count=4)
    with pytest.raises(InputError, match="nope.avi: cannot open the background video"):
        background_models([missing], [cam], S)
    small = look_at("c2", (3000.0, 0.0, 1500.0), (0.0, 0.0, 900.0), width=80, height=60)
    with pytest.raises(InputError, match="short.avi: video is 160x120 but camera c2"):
        ObservationSequence([tmp_path / "short.avi"], [model], [small], S)
