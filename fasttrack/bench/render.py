"""``fasttrack bench render``: studio rendering speed per camera at 640×480.

Set-up: the HumanEva-like rig (4 grey + 3 colour cameras, 640×480, real lens distortion), the
cluttered studio, and the actor of CMU 07_01 (the shipped BVH; the procedural demo walker if the
file is missing), frames drawn from a 2 s walk. Figures (medians over ``--repeats`` frames):

* set-up per camera: ray table (distortion inversion) and background plate;
* per camera-frame: the actor z-buffer + shading + floor shadow kernel, the sensor (blur, noise,
  rounding), MJPG encoding, and the whole frame of all 7 cameras → camera-frames per second;
* references in the same process: a plain NumPy z-buffer of the same solids over the whole
  image (vectorised per solid, no screen rectangles) and NumPy sensor noise
  (``standard_normal`` + ``rint`` + ``clip``).
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

import cv2
import numpy as np


def _actor(n_frames: int, fps: float, clothing):
    from ..studio.actor import actor_from_clip, build_actor, demo_walk, translated
    from ..studio.take import centre_offset
    path = Path(__file__).resolve().parents[2] / "data" / "mocap" / "cmu" / "bvh" / "07_01.bvh"
    if path.is_file():
        from ..motion.skeleton import read_mocap, resample
        clip = resample(read_mocap(path), fps)
        clip = clip.frames(0, min(n_frames, clip.n_frames))
        sol = actor_from_clip(clip, clothing)
        root = clip.joint_positions()[:, 0, :2]
        return translated(sol, centre_offset(root)), "CMU 07_01"
    sk, R, t = demo_walk(n_frames, fps)
    return build_actor(sk, R, t, clothing), "demo walker"


def _median_ms(fn, n):
    ts = []
    for i in range(n):
        t0 = time.perf_counter()
        fn(i)
        ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts))


def run(args) -> None:
    from ..studio import render as rd
    from ..studio.rig import preset
    from ..studio.settings import StudioSettings
    quick = getattr(args, "quick", False)
    reps = max(3, int(getattr(args, "repeats", 5)))
    st = StudioSettings()
    rig = preset("humaneva")
    if quick:
        rig = rig.select(["BW1", "C1"])
    sol, what = _actor(120, st.fps, st.clothing)
    F = sol.n_frames
    print(f"rig {rig.name}: {len(rig.cameras)} cameras {rig.cameras[0].width}x{rig.cameras[0].height}, "
          f"actor: {what}, {sol.n_solids} solids, {F} frames; medians over {reps} repeats")

    rd.render_plate(rd.CameraView(rig.cameras[0].scaled(0.1)), rd.make_scene(rd.stream(0, 1)),
                    rd.Light.from_settings(st))                      # compile
    t0 = time.perf_counter()
    studio = rd.Studio(rig.cameras, st)
    t_setup = (time.perf_counter() - t0) / len(rig.cameras) * 1e3
    views, plates, light, scene = studio.views, studio.plates, studio.light, studio.scene
    t_rays = _median_ms(lambda k: rd.CameraView(rig.cameras[0]), 3)
    t_plate = _median_ms(lambda k: rd.render_plate(views[0], scene, light), 3)
    print(f"{'set-up per camera':<44} {'ms':>9}")
    print(f"{'  rays (distortion inversion)':<44} {t_rays:>9.1f}")
    print(f"{'  background plate (' + str(len(scene.boxes)) + ' boxes)':<44} {t_plate:>9.1f}")
    print(f"{'  total (Studio set-up / cameras)':<44} {t_setup:>9.1f}")

    idx = {"grey": [i for i, c in enumerate(rig.cameras) if c.grey][:1],
           "colour": [i for i, c in enumerate(rig.cameras) if not c.grey][:1]}
    rd.render_actor(views[0], plates[0], sol, 0, light)              # compile
    rd.sensor(plates[0].image, st.blur_sigma, st.noise_sigma, rd.stream(0, 9))
    print(f"{'per camera-frame':<44} {'ms':>9} {'ref ms':>9} {'speed-up':>9}")
    for kind, sel in idx.items():
        if not sel:
            continue
        i = sel[0]
        v, p = views[i], plates[i]
        frames = np.linspace(0, F - 1, reps).astype(int)
        t_k = _median_ms(lambda k: rd.render_actor(v, p, sol, frames[k], light, st.shadow), reps)
        t_ref = _median_ms(lambda k: rd.reference_mask(v, sol, frames[k], p.depth), reps)
        print(f"{'  actor z-buffer + shade + shadow (' + kind + ')':<44} {t_k:>9.2f} {t_ref:>9.1f} "
              f"{t_ref / t_k:>8.1f}x")
        img, _ = rd.render_actor(v, p, sol, frames[0], light)
        t_s = _median_ms(lambda k: rd.sensor(img, st.blur_sigma, st.noise_sigma, rd.stream(0, 2, i, k)), reps)
        g = np.random.default_rng(0)

        def np_sensor(k):
            x = cv2.GaussianBlur(img, (0, 0), st.blur_sigma)
            return np.clip(np.rint(x + st.noise_sigma * g.standard_normal(x.shape)), 0, 255).astype(np.uint8)

        t_sref = _median_ms(np_sensor, reps)
        print(f"{'  sensor: blur, noise, round (' + kind + ')':<44} {t_s:>9.2f} {t_sref:>9.1f} "
              f"{t_sref / t_s:>8.1f}x")
        out8 = rd.sensor(img, st.blur_sigma, st.noise_sigma, rd.stream(0, 2, i, 0))
        with tempfile.TemporaryDirectory() as tmp:
            w = cv2.VideoWriter(str(Path(tmp) / "b.avi"), cv2.VideoWriter_fourcc(*st.codec), st.fps,
                                (out8.shape[1], out8.shape[0]), out8.ndim == 3)
            t_w = _median_ms(lambda k: w.write(out8), reps)
            w.release()
        print(f"{'  ' + st.codec + ' encode (' + kind + ')':<44} {t_w:>9.2f}")

    t_frame = _median_ms(lambda k: studio.frame(sol, (k * 7) % F), reps)
    n = len(rig.cameras)
    print(f"{'all ' + str(n) + ' cameras, one frame (no encoding)':<44} {t_frame:>9.1f}")
    print(f"{'camera-frames per second':<44} {n / t_frame * 1e3:>9.1f}")
