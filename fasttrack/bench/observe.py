"""Benchmark of observation processing: one 640×480 colour (and grey) camera-frame → FrameObservation.

Prints medians (ms) over ``args.repeats`` repeats of each stage and of the whole
:func:`fasttrack.vision.observe.observe_frame` at half and quarter scale, with the Numba
classification compared with the plain NumPy reference (:func:`classify_reference`) in the same
process. The scene is synthetic: a textured background, a coloured actor-like polygon and a shadow.
"""
from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from . import median_seconds
from ..vision.background import BackgroundModel, classify_reference, clean_mask
from ..vision.camera import look_at
from ..vision.observe import downscale_mask, edge_map, observe_frame, truncated_distance
from ..vision.settings import ObserveSettings


def _median_ms(fn, repeats: int) -> float:
    return 1e3 * median_seconds(fn, repeats)


def synthetic_scene(rng: np.random.Generator, width: int = 640, height: int = 480, grey: bool = False,
                    n_plates: int = 10):
    """Plates (list of uint8 frames), one frame with an actor polygon and a shadow, the actor mask."""
    base = cv2.GaussianBlur(rng.random((height, width)).astype(np.float32), (0, 0), 1.0)
    base = (base - base.min()) / (base.max() - base.min())
    bg = (60.0 + 160.0 * base)[:, :, None] * (np.ones(1) if grey else np.array([0.85, 1.0, 1.1]))
    noisy = lambda img: np.clip(np.rint(img + rng.normal(0.0, 2.0, img.shape)), 0, 255).astype(np.uint8)
    plates = [noisy(bg) for _ in range(n_plates)]
    sx, sy = width / 640.0, height / 480.0
    poly = (np.array([[280, 60], [360, 70], [380, 250], [350, 420], [290, 420], [265, 250]]) * [sx, sy])
    actor = np.zeros((height, width), np.uint8)
    cv2.fillPoly(actor, [poly.astype(np.int32)], 1)
    shadow = np.zeros((height, width), np.uint8)
    cv2.fillPoly(shadow, [(np.array([[350, 420], [520, 400], [560, 460], [290, 460]]) * [sx, sy]).astype(np.int32)], 1)
    shadow &= 1 - actor
    frame = bg.copy()
    frame[shadow == 1] *= 0.6
    frame[actor == 1] = 100.0 if grey else (40.0, 160.0, 210.0)
    return plates, noisy(frame), actor


def run(args) -> None:
    repeats = max(1, int(getattr(args, "repeats", 5) or 5))
    if getattr(args, "quick", False):
        repeats = min(repeats, 3)
    rng = np.random.default_rng(0)
    settings = ObserveSettings()
    cam = look_at("bench", (4000.0, 0.0, 1500.0), (0.0, 0.0, 900.0), width=640, height=480)
    rows = []
    for grey in (False, True):
        kind = "grey" if grey else "colour"
        plates, frame, _ = synthetic_scene(rng, grey=grey)
        model = BackgroundModel.fit(plates, var_floor=settings.var_floor)
        img = model.prepare(frame)
        t_nb = _median_ms(lambda: model.classify(img, settings), repeats)
        t_np = _median_ms(lambda: classify_reference(model, img, settings), repeats)
        rows.append((f"{kind} classify 640x480 (numba)", t_nb, f"numpy ref {t_np:.2f} ms, x{t_np / t_nb:.1f}"))
        labels = model.classify(img, settings)
        rows.append((f"{kind} clean_mask (open/close/components)",
                     _median_ms(lambda: clean_mask(labels == 1, settings), repeats), ""))
        fg_full = model.foreground(img, settings)
        g = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if not grey else img[:, :, 0]
        for scale in (0.5, 0.25):
            st = replace(settings, scale=scale)
            cs = cam.scaled(scale)
            size = (cs.width, cs.height)
            fg_s = downscale_mask(fg_full, size)
            g_s = cv2.resize(g, size, interpolation=cv2.INTER_AREA)
            t_edge = _median_ms(lambda: truncated_distance(edge_map(g_s, fg_s, st), st.edge_dmax), repeats)
            rows.append((f"{kind} edges + band + dt at {scale:g}", t_edge, f"{size[0]}x{size[1]}"))
            t_all = _median_ms(lambda: observe_frame([frame], [model], [cam], st), repeats)
            rows.append((f"{kind} observe_frame total at {scale:g}", t_all, "per camera-frame"))
    width = max(len(r[0]) for r in rows)
    print(f"{'stage':<{width}}  {'median ms':>10}  notes   (repeats={repeats})")
    for name, ms, note in rows:
        print(f"{name:<{width}}  {ms:>10.2f}  {note}")
