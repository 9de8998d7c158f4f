"""Ray-cast renderer of the synthetic studio: the actor, its shadow, the sensor, all cameras.

The modules beside this one hold the parts it puts together: :mod:`fasttrack.studio.rays` (the
cameras' undistorted pixel rays, whose lens distortion is exactly the camera's, and the ray /
solid intersections), :mod:`fasttrack.studio.scene` (the light, the room and its background
plates) and :mod:`fasttrack.studio.reference` (a plain NumPy z-buffer for tests and benchmarks).

* Actor (per frame): a z-buffer over the actor's solids (:mod:`.actor`), each
  intersected only inside its screen rectangle — the distorted image of the
  pinhole bounding rectangle of its bounding box, padded — and kept where it is
  nearer than the plate's ray depth s_bg; Lambertian shading
  ``albedo · (ambient + diffuse · max(0, n·l))``. Floor shadow: a visible floor point
  p is darkened by ``1 − shadow_darkness`` when the ray p + s l hits a solid.
* Sensor: grey cameras take luma (0.299, 0.587, 0.114) (colour ones BGR, OpenCV's
  order), scaled to 0..255; then a Gaussian blur, then Gaussian noise of
  ``noise_sigma`` grey levels from a Generator per (camera, frame), then rounding
  to uint8.

Kernels: the public functions validate and allocate; ``_actor_kernel`` (and the plates'
``_plate_kernel``) are ``prange`` drivers over image rows; the per-row and
per-ray workers are serial. Geometry is float64; image buffers are float32
(sensor values 0..255), which halves the cost of the per-frame copies and blur. Every pixel is written by one row iteration only,
so results do not depend on the thread count. No randomness inside kernels.
"""
from __future__ import annotations


import cv2
import numpy as np
from numba import prange

from .._jit import njit, pjit
from .conditions import exposure_times, gain, occluder_boxes, resolve, time_offsets, with_occluders
from .rays import CameraView, _hit_solid
# reference_mask is re-exported for fasttrack.bench.render (``rd.reference_mask``)
from .reference import reference_mask  # noqa: F401
from .rig import VOLUME_TARGET
from .scene import (SHADOW_EPS_MM, Light, Plate, Scene, _arr, make_scene, render_plate, shadow_corners,
                    to_sensor)
from .solids import Solids, at_time
from .streams import STREAM_FRAME, STREAM_PLATE, STREAM_SCENE, camera_key, stream


# ----------------------------------------------------------------------------------------------
# the actor kernel
# ----------------------------------------------------------------------------------------------

@njit
def _actor_row(y, rays, origin, kind, prm, albedo, rects, c0, c1, bg_depth, light, ambient, diffuse,
               img, mask, zbuf, ibuf):
    ox, oy, oz = origin[0], origin[1], origin[2]
    for c in range(c0, c1):
        zbuf[y, c] = bg_depth[y, c]
        ibuf[y, c] = -1
    for s in range(kind.shape[0]):
        if y < rects[s, 1] or y >= rects[s, 3]:
            continue
        for c in range(rects[s, 0], rects[s, 2]):
            t, _, _, _ = _hit_solid(kind[s], prm[s], ox, oy, oz, rays[y, c, 0], rays[y, c, 1], rays[y, c, 2])
            if t > 0.0 and t < zbuf[y, c]:
                zbuf[y, c] = t
                ibuf[y, c] = s
    for c in range(c0, c1):
        s = ibuf[y, c]
        if s < 0:
            continue
        _, nx, ny, nz = _hit_solid(kind[s], prm[s], ox, oy, oz, rays[y, c, 0], rays[y, c, 1], rays[y, c, 2])
        lam = nx * light[0] + ny * light[1] + nz * light[2]
        shade = ambient + diffuse * (lam if lam > 0.0 else 0.0)
        for k in range(img.shape[2]):
            img[y, c, k] = albedo[s, k] * shade
        mask[y, c] = 1


@njit
def _shadow_row(y, rays, origin, kind, prm, srects, c0, c1, bg_depth, bg_floor, light, factor, img, mask):
    for c in range(c0, c1):
        if bg_floor[y, c] == 0 or mask[y, c] != 0:
            continue
        t = bg_depth[y, c]
        px = origin[0] + t * rays[y, c, 0] + SHADOW_EPS_MM * light[0]
        py = origin[1] + t * rays[y, c, 1] + SHADOW_EPS_MM * light[1]
        pz = origin[2] + t * rays[y, c, 2] + SHADOW_EPS_MM * light[2]
        for s in range(kind.shape[0]):
            if y < srects[s, 1] or y >= srects[s, 3] or c < srects[s, 0] or c >= srects[s, 2]:
                continue
            th, _, _, _ = _hit_solid(kind[s], prm[s], px, py, pz, light[0], light[1], light[2])
            if th > 0.0:
                for k in range(img.shape[2]):
                    img[y, c, k] *= factor
                break


@pjit
def _actor_kernel(rays, origin, kind, prm, albedo, rects, srects, box, sbox, lo, hi, bg_depth, bg_floor, light,
                  ambient, diffuse, factor, img, mask, zbuf, ibuf):
    """Rows box[1]..box[3] get the actor, rows sbox[1]..sbox[3] its floor shadow (one row per iteration)."""
    for y in prange(lo, hi):
        if y >= box[1] and y < box[3]:
            _actor_row(y, rays, origin, kind, prm, albedo, rects, box[0], box[2], bg_depth, light, ambient,
                       diffuse, img, mask, zbuf, ibuf)
        if y >= sbox[1] and y < sbox[3]:
            _shadow_row(y, rays, origin, kind, prm, srects, sbox[0], sbox[2], bg_depth, bg_floor, light, factor,
                        img, mask)


# ----------------------------------------------------------------------------------------------
# the actor over a plate
# ----------------------------------------------------------------------------------------------

def _union(rects):
    live = rects[rects[:, 2] > rects[:, 0]]
    if len(live) == 0:
        return np.zeros(4, dtype=np.int64)
    return np.array([live[:, 0].min(), live[:, 1].min(), live[:, 2].max(), live[:, 3].max()], dtype=np.int64)


def render_actor(view: CameraView, plate: Plate, solids: Solids, f: int, light: Light, shadow: bool = True,
                 bounded: bool = True, tracked: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Frame ``f`` of ``solids`` over ``plate``: (sensor image (H, W, C) float32, actor mask (H, W) uint8).

    ``bounded=False`` intersects every solid over the whole image (a reference for the rectangles);
    ``tracked``: the mask holds only pixels whose nearest solid is one of the first ``tracked``
    (the tracked actor, not a distractor concatenated after it).
    """
    cam = view.camera
    H, W = cam.height, cam.width
    prm = np.ascontiguousarray(solids.params[f])
    corners = solids.corners(f)
    full = np.array([[0, 0, W, H]] * len(prm), dtype=np.int64)
    rects = view.rects(corners) if bounded else full
    do_shadow = shadow and light.direction[2] > 0
    srects = (view.rects(shadow_corners(corners, light)) if bounded else full) if do_shadow else \
        np.zeros_like(rects)
    img = plate.image.copy()
    albedo = np.ascontiguousarray(to_sensor(solids.albedo, cam.grey), dtype=np.float64)
    mask = np.zeros((H, W), dtype=np.uint8)
    zbuf = np.empty((H, W))
    ibuf = np.empty((H, W), dtype=np.int64)
    box, sbox = _union(rects), _union(srects)
    spans = [(b[1], b[3]) for b in (box, sbox) if b[3] > b[1] and b[2] > b[0]]
    lo = min(s[0] for s in spans) if spans else 0
    hi = max(s[1] for s in spans) if spans else 0
    _actor_kernel(view.rays, view.origin, solids.kind, prm, albedo, rects, srects, box, sbox,
                  int(lo), int(hi), plate.depth, plate.floor, _arr(light.direction), float(light.ambient),
                  float(light.diffuse), float(light.shadow_factor), img, mask, zbuf, ibuf)
    if tracked is not None and tracked < len(prm):
        hit = mask > 0
        mask = (hit & (np.where(hit, ibuf, 0) < tracked)).astype(np.uint8)
    return img, mask


#: inverse normal CDF at the centres of 2¹⁶ equal-probability bins: noise = NORMAL_TABLE[16-bit uniform]
NORMAL_TABLE = None


def _normal_table() -> np.ndarray:
    global NORMAL_TABLE
    if NORMAL_TABLE is None:
        # heavy: scipy.special adds ~0.2 s to every start-up that loads the studio; only the sensor needs it
        from scipy.special import ndtri
        NORMAL_TABLE = np.ascontiguousarray(ndtri((np.arange(65536) + 0.5) / 65536.0), dtype=np.float32)
    return NORMAL_TABLE


@njit
def _quantise_row(y, x, u, table, sigma, out):
    W, C = x.shape[1], x.shape[2]
    for c in range(W):
        for k in range(C):
            v = np.floor(x[y, c, k] + sigma * table[u[y, c, k]] + np.float32(0.5))
            out[y, c, k] = 0 if v < 0 else (255 if v > 255 else np.uint8(v))


@njit
def _quantise_kernel(x, u, table, sigma, out):
    """out = clip(round(x + σ Φ⁻¹(u)), 0, 255) with u 16-bit uniforms drawn outside.

    Serial on purpose: it is memory-bound (about 2 ms per 640×480×3 image on one core), and a
    parallel loop measured 1.2× faster on idle cores but 3× slower on busy ones.
    """
    for y in range(x.shape[0]):
        _quantise_row(y, x, u, table, sigma, out)


def sensor(img: np.ndarray, blur_sigma: float, noise_sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Sensor image (H, W, C) float32 → uint8 (H, W) if C = 1 else (H, W, 3): blur, Gaussian noise, round.

    Noise is N(0, noise_sigma²) per pixel and channel, sampled by inverting the normal CDF at
    16-bit uniforms from ``rng`` (so its tails stop at ±4.3σ).
    """
    x = img
    if blur_sigma > 0:
        x = cv2.GaussianBlur(img, (0, 0), blur_sigma, borderType=cv2.BORDER_REFLECT)
        x = x.reshape(img.shape)
    x = np.ascontiguousarray(x, dtype=np.float32)
    u = rng.integers(0, 65536, size=x.shape, dtype=np.uint16)
    out = np.empty(x.shape, dtype=np.uint8)
    _quantise_kernel(x, u, _normal_table(), np.float32(noise_sigma), out)
    return out[..., 0] if out.shape[2] == 1 else out


# ----------------------------------------------------------------------------------------------
# the studio renderer (all cameras)
# ----------------------------------------------------------------------------------------------


class Studio:
    """Render a rig's views of an actor: plates once per camera, then frames.

    ``settings`` is a :class:`~fasttrack.studio.settings.StudioSettings`; everything random derives
    from ``settings.seed``: the room's clutter from stream (SCENE,), frame f of camera c from
    (FRAME, camera_key(c), f), plate frame k from (PLATE, camera_key(c), k) — so a frame's noise is
    the same whatever other frames or cameras are rendered with it (the room holds a tripod for each
    camera of the rig, so the background does depend on the rig).
    """

    def __init__(self, cameras, settings, scene: Scene | None = None, conditions=None):
        self.settings = settings
        self.conditions = conditions if conditions is not None else resolve(settings)
        self.cameras = tuple(cameras)
        self.views = [CameraView(c) for c in self.cameras]
        self.light = Light.from_settings(settings)
        self.scene = scene if scene is not None else make_scene(stream(settings.seed, STREAM_SCENE),
                                                                settings.background, self.cameras)
        self.occluders = occluder_boxes(self.cameras, self.conditions, VOLUME_TARGET)
        #: the plates without the occluders (only with occluders): the actor's unoccluded masks
        self.open_plates = None
        if self.occluders:
            self.open_plates = [render_plate(v, self.scene, self.light) for v in self.views]
            self.scene = with_occluders(self.scene, self.occluders, self.conditions)
        self.plates = [render_plate(v, self.scene, self.light) for v in self.views]
        self.offsets = time_offsets(self.cameras, self.conditions, settings.seed)

    def frame(self, solids: Solids, f: int, frame_number: int | None = None, index=None, tracked: int | None = None
              ) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Images (uint8) and actor masks of solids frame ``f`` for every camera (or ``index``)."""
        images, masks, _ = self.frame_layers(solids, f, frame_number, index, tracked)
        return images, masks

    def frame_layers(self, solids: Solids, f: int, frame_number: int | None = None, index=None,
                     tracked: int | None = None):
        """(images uint8, masks of the tracked actor, its unoccluded masks or None) of frame ``f``.

        The conditions act here: each camera's exposure times (time offset, open shutter; one render
        per time, averaged), its gain (lighting, flicker), its noise σ. Masks: pixels the tracked
        actor (the first ``tracked`` solids; all when None) covers at least half the exposure; the
        unoccluded masks (occluders only) render it over the plates without the occluders, at the
        exposure's middle time.
        """
        st, cond = self.settings, self.conditions
        n = f if frame_number is None else frame_number
        images, masks, opened = [], [], ([] if self.open_plates is not None else None)
        for i in (range(len(self.views)) if index is None else index):
            view, plate, name = self.views[i], self.plates[i], self.cameras[i].name
            times = exposure_times(f, float(self.offsets[i]), cond)
            if len(times) == 1 and times[0] == f:
                img, mask = render_actor(view, plate, solids, f, self.light, st.shadow, tracked=tracked)
                middle = solids.frames(slice(f, f + 1))
            else:
                acc, votes = None, None
                for t in times:
                    one = at_time(solids, t)
                    im, mk = render_actor(view, plate, one, 0, self.light, st.shadow, tracked=tracked)
                    acc = im if acc is None else acc + im
                    votes = mk.astype(np.int32) if votes is None else votes + mk
                img = acc if len(times) == 1 else acc * np.float32(1.0 / len(times))
                mask = (2 * votes >= len(times)).astype(np.uint8)
                middle = at_time(solids, float(np.mean(times)))
            g = gain(cond, st.seed, name, n)
            if g != 1.0:
                img = img * np.float32(g)
            images.append(sensor(img, st.blur_sigma, cond.noise_sigma, stream(st.seed, STREAM_FRAME, camera_key(name), n)))
            masks.append(mask)
            if opened is not None:
                opened.append(render_actor(view, self.open_plates[i], middle, 0, self.light, False,
                                           tracked=tracked)[1])
        return images, masks, opened

    def plate_frames(self, i: int, count: int) -> list[np.ndarray]:
        """``count`` noisy frames of camera ``i``'s empty studio (with the conditions' flicker and noise)."""
        st, cond = self.settings, self.conditions
        name = self.cameras[i].name
        key = camera_key(name)
        out = []
        for k in range(count):
            g = gain(cond, st.seed, name, k, plate=True)
            img = self.plates[i].image if g == 1.0 else self.plates[i].image * np.float32(g)
            out.append(sensor(img, st.blur_sigma, cond.noise_sigma, stream(st.seed, STREAM_PLATE, key, k)))
        return out
