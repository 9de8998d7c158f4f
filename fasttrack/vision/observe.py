"""Observation processing: video frames → foreground masks and edge distance maps (DESIGN §7).

For each camera c and frame, once:

    F_c      = clean(labels(I_c) == foreground)        full resolution, :mod:`fasttrack.vision.background`
    F_c^s    = [area-resize(F_c, s) ≥ ½]                at the working scale s = ``observe.scale``
    E_c^s    = edges(resize(grey(I_c), s)) ∧ band       Canny (or |∇I| ≥ threshold) after a Gaussian blur,
               band = {p : dist(p, F_c^s) ≤ edge_band}  so background clutter far from the actor is ignored
    DT_c^s   = min(dist(p, E_c^s), d_max)               Euclidean (cv2.distanceTransform, exact mask)

Sizes at scale s follow :meth:`fasttrack.vision.camera.Camera.scaled`: (Ws, Hs) = round(s·(W, H)),
pixel centres map as u_s = (u + ½)s − ½ (the convention of cv2.resize). Edge-map lengths
(``edge_band``, ``edge_dmax``, ``edge_blur``) are pixels at the working scale; the result is a
:class:`fasttrack.vision.likelihood.FrameObservation` (fg (C,Hs,Ws) uint8, edge_dt (C,Hs,Ws) float32,
cameras scaled to (Ws, Hs)).

* :func:`observe_camera`, :func:`observe_frame` — one camera / all cameras of one frame;
* :func:`edge_map`, :func:`truncated_distance` — the edge steps on their own;
* :func:`background_models` — learn one model per camera from background-plate videos;
* :class:`ObservationSequence` — per-camera videos read frame by frame, yielding observations;
* :func:`write_observations`, :class:`StoredObservations` — the observations file of an experiment.

The observations file (``observations.h5``): datasets ``fg``
(T, C, Hs, Ws) uint8 and ``edge_dt`` (T, C, Hs, Ws) float32, chunked one frame at a time (gzip 1,
shuffle), attributes ``cameras`` (C names, rig order) and ``scale``. It is written to a temporary
name and renamed into place.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Callable, Sequence

import cv2
import h5py
import numpy as np

from ..errors import InputError
from ..io import atomic_path
from .background import BackgroundModel, check_settings
from .camera import Camera
from .likelihood import FrameObservation


def _frame_observation_class():
    """``fasttrack.vision.likelihood.FrameObservation``, imported lazily (the likelihood module
    compiles its kernels on import and may itself import this module)."""
    return FrameObservation


def _grey(img: np.ndarray) -> np.ndarray:
    if img.ndim == 3 and img.shape[2] == 3:
        return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    return np.ascontiguousarray(img.reshape(img.shape[0], img.shape[1]))


def _resize(a: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    if (a.shape[1], a.shape[0]) == size:
        return a
    return cv2.resize(a, size, interpolation=cv2.INTER_AREA)


def downscale_mask(mask: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Area-average a 0/1 mask to ``size`` = (Ws, Hs) and keep pixels at least half covered."""
    m = np.asarray(mask, dtype=np.uint8)
    if (m.shape[1], m.shape[0]) == size:
        return (m != 0).astype(np.uint8)
    small = cv2.resize((m != 0).astype(np.float32), size, interpolation=cv2.INTER_AREA)
    return (small >= 0.5).astype(np.uint8)


def truncated_distance(edges: np.ndarray, d_max: float) -> np.ndarray:
    """``min(dist(p, nearest edge pixel), d_max)`` (float32, Euclidean, pixels); no edges → d_max."""
    e = np.asarray(edges)
    src = (e == 0).astype(np.uint8)              # distanceTransform measures to the nearest zero
    if not src.all():
        dt = cv2.distanceTransform(src, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        np.minimum(dt, np.float32(d_max), out=dt)
        return dt
    return np.full(e.shape, np.float32(d_max), dtype=np.float32)


def edge_map(grey: np.ndarray, fg: np.ndarray | None, settings) -> np.ndarray:
    """Edges (H,W) uint8 0/1 of a grey uint8 image, kept within ``edge_band`` of ``fg`` (if > 0)."""
    g = np.ascontiguousarray(grey)
    if settings.edge_blur > 0:
        g = cv2.GaussianBlur(g, (0, 0), settings.edge_blur)
    if settings.edge_method == "canny":
        edges = cv2.Canny(g, settings.canny_low, settings.canny_high, L2gradient=True) != 0
    else:
        gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3)
        gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)
        edges = cv2.magnitude(gx, gy) >= settings.gradient_threshold
    if fg is not None and settings.edge_band > 0:
        not_fg = (np.asarray(fg) == 0).astype(np.uint8)
        if not_fg.all():
            return np.zeros(g.shape, dtype=np.uint8)        # nothing seen: no edges near the actor
        dist_fg = cv2.distanceTransform(not_fg, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        edges &= dist_fg <= settings.edge_band
    return edges.astype(np.uint8)


def observe_camera(image, model: BackgroundModel, camera: Camera, settings, where: str = "image"):
    """One camera: returns (fg_s (Hs,Ws) uint8, edge_dt_s (Hs,Ws) float32, fg_full (H,W) uint8, camera_s)."""
    if (camera.width, camera.height) != (model.width, model.height):
        raise InputError(f"{where}: camera {camera.name} is calibrated for {camera.width}x{camera.height} "
                         f"but its background model is {model.width}x{model.height}; use matching plates")
    img = model.prepare(image, where)
    fg_full = model.foreground(img, settings, where)
    cam_s = camera.scaled(settings.scale) if settings.scale != 1.0 else camera
    size = (cam_s.width, cam_s.height)
    fg_s = downscale_mask(fg_full, size)
    grey_s = _resize(_grey(img), size)
    edges = edge_map(grey_s, fg_s, settings)
    dt = truncated_distance(edges, settings.edge_dmax)
    return fg_s, dt, fg_full, cam_s


def _check_lists(images, models, cameras):
    if not (len(images) == len(models) == len(cameras)):
        raise InputError(f"observe: got {len(images)} images, {len(models)} background models and "
                         f"{len(cameras)} cameras; give one of each per camera")
    if len(cameras) == 0:
        raise InputError("observe: no cameras given; give at least one image, model and camera")


def observe_frame(images: Sequence, models: Sequence[BackgroundModel], cameras: Sequence[Camera], settings,
                  return_full: bool = False, where: Sequence[str] | None = None):
    """All cameras of one frame → FrameObservation at ``settings.scale``.

    ``images[c]`` is camera c's frame (H,W[,3]) uint8, BGR; ``models[c]`` its background model.
    With ``return_full`` also returns the full-resolution masks: ``(obs, [fg_full_c (H_c,W_c) uint8])``
    (a list, since cameras may differ in size).
    """
    _check_lists(images, models, cameras)
    check_settings(settings)
    where = where or [f"camera {cam.name}" for cam in cameras]
    fgs, dts, fulls, cams = [], [], [], []
    for img, model, cam, w in zip(images, models, cameras, where):
        fg_s, dt, fg_full, cam_s = observe_camera(img, model, cam, settings, w)
        fgs.append(fg_s)
        dts.append(dt)
        fulls.append(fg_full)
        cams.append(cam_s)
    shapes = {a.shape for a in fgs}
    if len(shapes) != 1:
        raise InputError(f"observe: cameras give different image sizes at scale {settings.scale} "
                         f"({sorted(shapes)}); FrameObservation needs one size for all cameras")
    obs = _frame_observation_class()(fg=np.stack(fgs), edge_dt=np.stack(dts), cameras=tuple(cams))
    return (obs, fulls) if return_full else obs


def background_models(plate_videos: Sequence, cameras: Sequence[Camera], settings,
                      max_frames: int | None = None) -> list[BackgroundModel]:
    """One :class:`BackgroundModel` per camera from its background-plate video (grey for grey cameras)."""
    if len(plate_videos) != len(cameras):
        raise InputError(f"observe: {len(plate_videos)} background videos for {len(cameras)} cameras; "
                         f"give one per camera")
    return [BackgroundModel.from_video(p, grey=cam.grey, var_floor=settings.var_floor, max_frames=max_frames)
            for p, cam in zip(plate_videos, cameras)]


class ObservationSequence:
    """Per-camera videos read frame by frame, yielding one FrameObservation per frame.

    ``videos[c]`` is camera c's video file; frames ``start … start+count−1`` are used (``count`` None:
    as many as the shortest video has). ``progress(done, total)`` is called after each frame.
    Iterating yields ``FrameObservation`` (or ``(obs, fg_full list)`` with ``return_full``).
    """

    def __init__(self, videos: Sequence, models: Sequence[BackgroundModel], cameras: Sequence[Camera],
                 settings, start: int = 0, count: int | None = None,
                 progress: Callable[[int, int], None] | None = None, return_full: bool = False):
        _check_lists(videos, models, cameras)
        check_settings(settings)
        if start < 0:
            raise InputError(f"observe: start frame must be >= 0, got {start}")
        if count is not None and count < 1:
            raise InputError(f"observe: frame count must be >= 1, got {count}")
        self.videos = [Path(v) for v in videos]
        self.models = list(models)
        self.cameras = list(cameras)
        self.settings = settings
        self.start = int(start)
        self.progress = progress
        self.return_full = return_full
        lengths = []
        for path in self.videos:
            cap = self._open(path)
            n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
            w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
            cap.release()
            lengths.append(n)
            cam = self.cameras[len(lengths) - 1]
            if (w, h) != (cam.width, cam.height):
                raise InputError(f"{path}: video is {w}x{h} but camera {cam.name} is calibrated for "
                                 f"{cam.width}x{cam.height}; use the camera's own video and calibration")
        available = min(lengths) - self.start
        need = available if count is None else int(count)
        for path, n in zip(self.videos, lengths):
            if self.start + need > n or need < 1:
                raise InputError(f"{path}: has {n} frames but frames {self.start}..{self.start + need - 1} "
                                 f"were asked for; lower the frame count or start")
        self.count = need
        self.lengths = lengths

    @staticmethod
    def _open(path: Path):
        cap = cv2.VideoCapture(str(path))
        if not path.is_file() or not cap.isOpened():
            cap.release()
            raise InputError(f"{path}: cannot open the video (check the path and that it is a readable "
                             f"video file)")
        return cap

    def __len__(self) -> int:
        return self.count

    def __iter__(self):
        caps = [self._open(p) for p in self.videos]
        try:
            for cap, path in zip(caps, self.videos):
                for t in range(self.start):
                    if not cap.grab():
                        raise InputError(f"{path}: frame {t}: cannot be read; the video is shorter than "
                                         f"its header says, re-encode it or lower the start")
            for i in range(self.count):
                t = self.start + i
                frames = []
                for cap, path in zip(caps, self.videos):
                    ok, frame = cap.read()
                    if not ok:
                        raise InputError(f"{path}: frame {t}: cannot be read; the video is shorter than its "
                                         f"header says, re-encode it or lower the frame count")
                    frames.append(frame)
                where = [f"{p} frame {t}" for p in self.videos]
                out = observe_frame(frames, self.models, self.cameras, self.settings,
                                    return_full=self.return_full, where=where)
                if self.progress is not None:
                    self.progress(i + 1, self.count)
                yield out
        finally:
            for cap in caps:
                cap.release()


# ----------------------------------------------------------------------------------------------
# the observations file
# ----------------------------------------------------------------------------------------------

def write_observations(path, cameras: Sequence[Camera], videos: Sequence, plates: Sequence, settings,
                       progress: Callable[[str], None] | None = None) -> Path:
    """Background models from the ``plates``, then every frame of the ``videos`` observed into ``path``.

    One video and one plate video per camera, in the order of ``cameras``; ``progress(text)``
    gets a line every 20 frames. Returns ``path``.
    """
    path = Path(path)
    cams = list(cameras)
    models = background_models(list(plates), cams, settings)
    seq = ObservationSequence(list(videos), models, cams, settings)
    n = len(seq)
    t0 = time.time()
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        fg = dt = None
        for t, obs in enumerate(seq):
            if fg is None:
                C, Hs, Ws = obs.fg.shape
                kw = dict(chunks=(1, C, Hs, Ws), compression="gzip", compression_opts=1, shuffle=True)
                fg = f.create_dataset("fg", (n, C, Hs, Ws), dtype=np.uint8, **kw)
                dt = f.create_dataset("edge_dt", (n, C, Hs, Ws), dtype=np.float32, **kw)
                f.attrs["cameras"] = [c.name for c in cams]
                f.attrs["scale"] = float(settings.scale)
            fg[t] = obs.fg
            dt[t] = obs.edge_dt
            if progress is not None and (t % 20 == 0 or t == n - 1):
                progress(f"observations: frame {t + 1}/{n} ({(time.time() - t0) / (t + 1) * 1e3:.0f} ms/frame)")
    return path


class StoredObservations:
    """FrameObservation per frame for a subset of cameras, read from an observations file.

    ``cameras``: the take's cameras (full resolution); ``camera_names``: the subset, in the order
    the tracker sees them. ``obs[t]`` is frame t; ``n_frames`` the frame count. Close it (or use
    it as a context manager).
    """

    def __init__(self, path, cameras, camera_names: tuple[str, ...]):
        self._cls = _frame_observation_class()
        self.f = h5py.File(path, "r")
        names = [str(n) for n in self.f.attrs["cameras"]]
        missing = [c for c in camera_names if c not in names]
        if missing:
            self.f.close()
            raise InputError(f"{path}: no observations for cameras {missing}; delete the file to recompute")
        self.index = [names.index(c) for c in camera_names]
        scale = float(self.f.attrs["scale"])
        by_name = {c.name: c for c in cameras}
        self.cameras = tuple(by_name[c].scaled(scale) if scale != 1.0 else by_name[c] for c in camera_names)
        self.n_frames = self.f["fg"].shape[0]

    def __getitem__(self, t: int):
        idx = self.index
        fg = np.ascontiguousarray(self.f["fg"][t][idx])
        dt = np.ascontiguousarray(self.f["edge_dt"][t][idx])
        return self._cls(fg=fg, edge_dt=dt, cameras=self.cameras)

    def close(self):
        self.f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
