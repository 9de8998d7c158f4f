"""Per-pixel Gaussian background model and foreground masks (DESIGN §7, observation processing).

A background model is learned from a few plates (frames of the empty scene) and labels each pixel
of a new frame as background, foreground or cast shadow. Notation, per pixel p and channel k
(K = 1 for grey, K = 3 for colour in OpenCV's BGR order):

    μ_k(p), σ²_k(p) = max(sample variance of the plates, σ²_floor)
    d²(p) = Σ_k (I_k − μ_k)² / σ²_k                      Mahalanobis distance (diagonal covariance)
    candidate foreground  ⇔  d(p) > τ                       (τ = ``fg_threshold``, σ units)

Shadow test (Horprasert, Harwood & Davis 1999, brightness / chromaticity distortion, generalised to a
window W(p) of n pixels; sums run over the window and the channels):

    α_W   = Σ I μ/σ² / Σ μ²/σ²                 brightness ratio, least squares fit of I ≈ α μ on W
    D²_W  = (1/n) Σ (I − α_W μ)²/σ²            distortion left once the brightness is explained
    W passes  ⇔  lo ≤ α_W ≤ hi and D_W ≤ shadow_distortion
    shadow(p) ⇔  candidate(p) and lo ≤ α_p ≤ hi and p ∈ (P ∘ B) ⊕ B

where α_p is the ratio of the pixel alone, P the set of passing window centres, B the w×w square,
∘ opening and ⊕ dilation: p lies in a window that passes and belongs to a run of passing windows
at least a window wide. So a shadow pixel by the shadow's own border, whose centred window
straddles lit background, is still a shadow, while isolated chance passes inside an actor are not.

* colour, w = 1: D is Horprasert's chromaticity distortion (a shadow keeps the hue);
* grey, w ≥ 3: D is the normalised difference of the frame and the background scaled by α (a
  shadow keeps the background's texture, a uniformly coloured actor does not). On a texture-less
  background a grey actor with lo ≤ I/μ ≤ hi cannot be told from a shadow, and an actor's border
  touching its shadow may lose up to w//2 pixels.

Labels: 0 background, 1 foreground, 2 shadow. Cleanup of the foreground mask (:func:`clean_mask`):
opening (removes speckle), closing (fills cracks), both with elliptic kernels, then 8-connected
components with area ≥ ``min_area``, optionally only the ``max_components`` largest.

Tiers: :meth:`BackgroundModel.classify` validates and allocates; ``_classify_pixel_driver`` /
``_window_pass_driver`` / ``_classify_window_driver`` are the parallel drivers over rows, each
calling a serial ``*_row`` worker (:mod:`fasttrack.vision.foreground_kernels`). :func:`classify_reference` is the plain NumPy version.
Kernels take the uint8 frame as it comes from the video and float32 model planes.
"""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError
from ..io import atomic_path
from .foreground_kernels import (_classify_pixel_driver, _classify_window_driver, _products_driver,
                                 _window_pass_driver)

#: label values of :meth:`BackgroundModel.classify`
BACKGROUND, FOREGROUND, SHADOW = 0, 1, 2
#: format tag stored in saved models
_FORMAT = "fasttrack-background-1"


# --------------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------------

def _kernel_ellipse(size: int):
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (int(size), int(size)))


def check_settings(settings) -> None:
    """Cross-field checks of the observe settings (InputError naming the keys)."""
    if not settings.shadow_lo < settings.shadow_hi:
        raise InputError(f"observe.shadow_lo ({settings.shadow_lo}) must be below observe.shadow_hi "
                         f"({settings.shadow_hi}); fix the config")
    for key in ("shadow_window_grey", "shadow_window_colour"):
        if getattr(settings, key) % 2 != 1:
            raise InputError(f"observe.{key} must be odd, got {getattr(settings, key)}; fix the config")


def to_channels(image, channels: int, where: str = "image") -> np.ndarray:
    """``image`` as a C-contiguous uint8 (H,W,channels) array (BGR → grey when channels == 1)."""
    a = np.asarray(image)
    if a.dtype != np.uint8:
        raise InputError(f"{where}: expected an 8-bit image, got dtype {a.dtype}; convert it to uint8")
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[2] not in (1, 3):
        raise InputError(f"{where}: expected an (H,W), (H,W,1) or (H,W,3) image, got shape {a.shape}")
    if a.shape[2] == channels:
        return np.ascontiguousarray(a)
    if channels == 1:
        return np.ascontiguousarray(cv2.cvtColor(a, cv2.COLOR_BGR2GRAY)[:, :, None])
    raise InputError(f"{where}: a grey image was given to a colour background model; "
                     f"learn the model from grey plates or pass colour frames")


def clean_mask(mask, settings) -> np.ndarray:
    """Opening, closing, then connected components ≥ ``min_area`` (largest ``max_components``).

    ``mask`` (H,W) with nonzero = foreground; returns a new (H,W) uint8 mask of 0/1.
    """
    m = (np.asarray(mask) != 0).astype(np.uint8)
    if settings.open_size > 1:
        m = cv2.morphologyEx(m, cv2.MORPH_OPEN, _kernel_ellipse(settings.open_size))
    if settings.close_size > 1:
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, _kernel_ellipse(settings.close_size))
    if settings.min_area <= 1 and settings.max_components == 0:
        return m
    n, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    if n <= 1:
        return m
    area = stats[1:, cv2.CC_STAT_AREA]
    keep = area >= settings.min_area
    if settings.max_components > 0 and keep.sum() > settings.max_components:
        order = np.argsort(-area, kind="stable")
        keep = np.zeros_like(keep)
        keep[order[: settings.max_components]] = area[order[: settings.max_components]] >= settings.min_area
    lut = np.zeros(n, dtype=np.uint8)
    lut[1:] = keep
    return lut[labels]


# --------------------------------------------------------------------------------------------------
# the model
# --------------------------------------------------------------------------------------------------

class BackgroundModel:
    """Per-pixel Gaussian background: mean μ and variance σ² ≥ floor, (H,W,K) float32, K ∈ {1, 3}.

    Build with :meth:`fit` (a stack of plates), :meth:`from_video` or :meth:`load`.
    """

    def __init__(self, mean, var, var_floor: float, source: str = "", n_plates: int = 0):
        mean = np.asarray(mean, dtype=np.float32)
        var = np.asarray(var, dtype=np.float32)
        if mean.ndim == 2:
            mean, var = mean[:, :, None], var[:, :, None]
        if mean.ndim != 3 or mean.shape[2] not in (1, 3) or var.shape != mean.shape:
            raise ValueError(f"background model: mean/var must be (H,W,1|3) of one shape, got "
                             f"{mean.shape} and {var.shape}")
        if not var_floor > 0:
            raise ValueError(f"background model: var_floor must be > 0, got {var_floor}")
        self.mean = np.ascontiguousarray(mean)
        self.var = np.ascontiguousarray(np.maximum(var, np.float32(var_floor)))
        self.inv_std = np.ascontiguousarray((1.0 / np.sqrt(self.var)).astype(np.float32))
        self.var_floor = float(var_floor)
        self.source = str(source)
        self.n_plates = int(n_plates)
        self._bb = {}            # cache of Σ_k μ²/σ²: "p" per pixel, window → its box mean

    # ---------------------------------------------------------------- construction
    @classmethod
    def fit(cls, plates, var_floor: float = 9.0, grey: bool | None = None, source: str = "plates"):
        """μ = mean of the plates, σ² = max(unbiased variance, var_floor) (σ² = floor for one plate).

        ``plates``: an array (N,H,W) / (N,H,W,K) or an iterable of (H,W[,K]) uint8 frames.
        ``grey``: convert colour plates to grey (None: keep what is given).
        """
        acc = _Accumulator(grey, source)
        for i, plate in enumerate(plates):
            acc.add(plate, f"{source} plate {i}")
        return acc.model(var_floor)

    @classmethod
    def from_video(cls, path, grey: bool = False, var_floor: float = 9.0, max_frames: int | None = None,
                   frames: int | None = None):
        """Learn from every frame (or the first ``max_frames``) of a background-plate video.

        A video with fewer readable frames than ``frames`` (what its take says) or than an AVI
        header says is refused (InputError naming the file and both counts): a cut plate would
        change the background model without a word.
        """
        path = Path(path)
        cap = cv2.VideoCapture(str(path))
        if not cap.isOpened():
            raise InputError(f"{path}: cannot open the background video (check the path and that it is "
                             f"a readable video)")
        acc = _Accumulator(grey, str(path))
        header = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if path.suffix.lower() == ".avi" else 0
        try:
            while max_frames is None or acc.n < max_frames:
                ok, frame = cap.read()
                if not ok:
                    break
                acc.add(frame, f"{path} frame {acc.n}")
        finally:
            cap.release()
        if acc.n == 0:
            raise InputError(f"{path}: the background video has no readable frames; re-render the plates")
        want = min(header, max_frames) if max_frames is not None else header
        if frames is not None and acc.n < frames and (max_frames is None or acc.n < max_frames):
            raise InputError(f"{path}: the background video has {acc.n} readable frames but the take says {frames} "
                             f"(file truncated?); render or copy the plates again")
        if acc.n < want:
            raise InputError(f"{path}: the background video has {acc.n} readable frames but its header says "
                             f"{want} (file truncated?); render or copy the plates again")
        return acc.model(var_floor)

    # ---------------------------------------------------------------- properties
    @property
    def height(self) -> int:
        return self.mean.shape[0]

    @property
    def width(self) -> int:
        return self.mean.shape[1]

    @property
    def channels(self) -> int:
        return self.mean.shape[2]

    @property
    def grey(self) -> bool:
        return self.channels == 1

    def __repr__(self):
        return (f"BackgroundModel({self.width}x{self.height}, {'grey' if self.grey else 'colour'}, "
                f"{self.n_plates} plates, floor {self.var_floor:g}, source={self.source!r})")

    # ---------------------------------------------------------------- inference
    def prepare(self, image, where: str = "image") -> np.ndarray:
        """Validate a frame against the model: (H,W,K) uint8 C-contiguous with the model's K."""
        a = to_channels(image, self.channels, where)
        if a.shape[:2] != self.mean.shape[:2]:
            raise InputError(f"{where}: image is {a.shape[1]}x{a.shape[0]} but the background model "
                             f"({self.source}) is {self.width}x{self.height}; use plates of the same camera")
        return a

    def _p_bb(self) -> np.ndarray:
        """Per-pixel Σ_k μ²/σ² (float32, cached: it depends on the model only)."""
        if "p" not in self._bb:
            self._bb["p"] = np.ascontiguousarray(((self.mean * self.inv_std) ** 2).sum(axis=2, dtype=np.float32))
        return self._bb["p"]

    def _shadow_near(self, img, window: int, lo: float, hi: float, dist2: float):
        """Per-pixel Σ_k Iμ/σ², Σ_k μ²/σ² and the w×w dilation of the passing window centres."""
        h, w = img.shape[:2]
        p_ii = np.empty((h, w), dtype=np.float32)
        p_ib = np.empty((h, w), dtype=np.float32)
        _products_driver(img, self.mean, self.inv_std, p_ii, p_ib)
        ksize = (window, window)
        m_ii = cv2.boxFilter(p_ii, -1, ksize, borderType=cv2.BORDER_REFLECT)
        m_ib = cv2.boxFilter(p_ib, -1, ksize, borderType=cv2.BORDER_REFLECT)
        if window not in self._bb:
            self._bb[window] = cv2.boxFilter(self._p_bb(), -1, ksize, borderType=cv2.BORDER_REFLECT)
        ok = np.empty((h, w), dtype=np.uint8)
        _window_pass_driver(m_ii, m_ib, self._bb[window], lo, hi, dist2, ok)
        # (ok ∘ B) ⊕ B = dilate(erode(ok, B), B ⊕ B): the union of passing windows, keeping only
        # runs of passes at least a window wide (isolated chance passes inside an actor are dropped)
        near = cv2.dilate(cv2.erode(ok, np.ones(ksize, np.uint8)), np.ones((2 * window - 1,) * 2, np.uint8))
        return p_ib, self._p_bb(), near

    def classify(self, image, settings, where: str = "image") -> np.ndarray:
        """Labels (H,W) uint8: 0 background, 1 foreground, 2 shadow (see the module docstring)."""
        check_settings(settings)
        img = self.prepare(image, where)
        out = np.empty(img.shape[:2], dtype=np.uint8)
        tau2 = float(settings.fg_threshold) ** 2
        dist2 = float(settings.shadow_distortion) ** 2
        lo, hi = float(settings.shadow_lo), float(settings.shadow_hi)
        window = settings.shadow_window_grey if self.grey else settings.shadow_window_colour
        if settings.shadow and window > 1:
            p_ib, p_bb, near = self._shadow_near(img, window, lo, hi, dist2)
            _classify_window_driver(img, self.mean, self.inv_std, p_ib, p_bb, near, tau2, lo, hi, out)
        else:
            # grey with a 1-pixel window could not tell shadows from anything darker: no shadow test
            shadow = bool(settings.shadow) and not self.grey
            _classify_pixel_driver(img, self.mean, self.inv_std, tau2, lo, hi, dist2, shadow, out)
        return out

    def foreground(self, image, settings, where: str = "image") -> np.ndarray:
        """Cleaned foreground mask (H,W) uint8 0/1: labels == 1, then :func:`clean_mask`."""
        labels = self.classify(image, settings, where)
        return clean_mask(labels == FOREGROUND, settings)

    # ---------------------------------------------------------------- io
    def save(self, path) -> None:
        """Write an ``.npz`` (atomically): mean, var, var_floor, source, n_plates."""
        path = Path(path)
        if path.suffix != ".npz":
            raise InputError(f"{path}: background models are saved as .npz; use a .npz file name")
        with atomic_path(path) as tmp:
            np.savez(tmp, format=np.array(_FORMAT), mean=self.mean, var=self.var,
                     var_floor=np.float64(self.var_floor), source=np.array(self.source),
                     n_plates=np.int64(self.n_plates))

    @classmethod
    def load(cls, path) -> "BackgroundModel":
        path = Path(path)
        if not path.is_file():
            raise InputError(f"{path}: no such background model file (check the path)")
        try:
            with np.load(path, allow_pickle=False) as z:
                if "format" not in z.files or str(z["format"]) != _FORMAT:
                    raise InputError(f"{path}: not a fasttrack background model (no '{_FORMAT}' tag); "
                                     f"re-create it with BackgroundModel.fit(...).save()")
                return cls(z["mean"], z["var"], float(z["var_floor"]), str(z["source"]), int(z["n_plates"]))
        except InputError:
            raise
        except (OSError, ValueError, KeyError) as e:
            raise InputError(f"{path}: cannot read the background model ({e}); re-create the file")


class _Accumulator:
    """Streaming sums Σx and Σx² (float64) over plates of one size."""

    def __init__(self, grey, source):
        self.grey = grey
        self.source = source
        self.n = 0
        self.s1 = None
        self.s2 = None

    def add(self, plate, where):
        a = np.asarray(plate)
        if a.dtype != np.uint8:
            a = np.asarray(a, dtype=np.float64)
            if not np.all(np.isfinite(a)):
                raise InputError(f"{where}: the plate contains NaN or inf; give finite pixel values")
        if a.ndim == 2:
            a = a[:, :, None]
        if a.ndim != 3 or a.shape[2] not in (1, 3):
            raise InputError(f"{where}: expected an (H,W) or (H,W,1|3) plate, got shape {a.shape}")
        if self.grey and a.shape[2] == 3:
            a = cv2.cvtColor(np.ascontiguousarray(a if a.dtype == np.uint8 else a.astype(np.float32)),
                             cv2.COLOR_BGR2GRAY)[:, :, None]
        a = a.astype(np.float64)
        if self.s1 is None:
            self.s1 = np.zeros_like(a)
            self.s2 = np.zeros_like(a)
        elif a.shape != self.s1.shape:
            raise InputError(f"{where}: plate shape {a.shape} differs from the first plate's {self.s1.shape}; "
                             f"all plates must come from one camera")
        self.s1 += a
        self.s2 += a * a
        self.n += 1

    def model(self, var_floor):
        if self.n == 0:
            raise InputError(f"{self.source}: no background plates given; pass at least one frame")
        mean = self.s1 / self.n
        if self.n > 1:
            var = np.maximum(self.s2 - self.n * mean * mean, 0.0) / (self.n - 1)
        else:
            var = np.zeros_like(mean)
        return BackgroundModel(mean, var, var_floor, source=self.source, n_plates=self.n)


# --------------------------------------------------------------------------------------------------
# plain NumPy reference (tests, benchmarks)
# --------------------------------------------------------------------------------------------------

def classify_reference(model: BackgroundModel, image, settings) -> np.ndarray:
    """Obviously correct NumPy version of :meth:`BackgroundModel.classify` (same formulas, float64)."""
    img = model.prepare(image).astype(np.float64)
    mu = model.mean.astype(np.float64)
    w = model.inv_std.astype(np.float64)
    d2 = (((img - mu) * w) ** 2).sum(axis=2)
    cand = d2 > settings.fg_threshold ** 2
    window = settings.shadow_window_grey if model.grey else settings.shadow_window_colour
    p_ii = ((img * w) ** 2).sum(axis=2)
    p_ib = (img * mu * w * w).sum(axis=2)
    p_bb = ((mu * w) ** 2).sum(axis=2)
    with np.errstate(divide="ignore", invalid="ignore"):
        alpha_p = p_ib / p_bb
    ratio_ok = (p_bb > 0) & (alpha_p >= settings.shadow_lo) & (alpha_p <= settings.shadow_hi)
    if window > 1:
        r = window // 2
        h, wd = d2.shape

        def box(a):
            ap = np.pad(a, r, mode="symmetric")          # cv2.BORDER_REFLECT
            return sum(ap[dy:dy + h, dx:dx + wd] for dy in range(window) for dx in range(window)) / window ** 2
        m_ii, m_ib, m_bb = box(p_ii), box(p_ib), box(p_bb)
        with np.errstate(divide="ignore", invalid="ignore"):
            alpha_w = m_ib / m_bb
            passes = ((m_bb > 0) & (alpha_w >= settings.shadow_lo) & (alpha_w <= settings.shadow_hi)
                      & (m_ii - m_ib * alpha_w <= settings.shadow_distortion ** 2))
        pe = np.pad(passes, r, mode="constant", constant_values=True)      # cv2.erode border: no effect
        core = np.ones_like(passes)
        for dy in range(window):
            for dx in range(window):
                core &= pe[dy:dy + h, dx:dx + wd]
        r2 = 2 * r
        pd = np.pad(core, r2, mode="constant", constant_values=False)   # cv2.dilate border: no effect
        near = np.zeros_like(passes)
        for dy in range(2 * r2 + 1):
            for dx in range(2 * r2 + 1):
                near |= pd[dy:dy + h, dx:dx + wd]
        shadow = cand & ratio_ok & near
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            dd = p_ii - p_ib * alpha_p
        shadow = cand & ratio_ok & (dd <= settings.shadow_distortion ** 2) & (not model.grey)
    if not settings.shadow:
        shadow[:] = False
    out = cand.astype(np.uint8)
    out[shadow] = SHADOW
    return out
