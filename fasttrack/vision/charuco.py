"""ChArUco boards: a checkerboard whose white squares carry ArUco markers (OpenCV's aruco module).

Every marker names the corners around it, so a board seen only in part (cut by the image border,
held at a steep angle, partly hidden) still gives the corners it shows, each with its index;
a plain checkerboard is found only whole.

Board (:class:`CharucoBoard`, spec ``charuco:COLSxROWSxSQUARE[xMARKER][:DICT]``, e.g.
``charuco:7x5x80x60:4X4_50``): ``cols × rows`` *squares* (not inner corners) of ``square`` mm,
markers ``marker`` mm wide (default :data:`MARKER_SHARE` of the square), from the ArUco dictionary
``DICT`` (default: the smallest 4×4 dictionary holding the board's ``⌊cols·rows/2⌋`` markers,
:data:`DEFAULT_DICTS`). It is the board ``cv2.aruco.CharucoBoard((cols, rows), square, marker,
dictionary)`` draws (OpenCV ≥ 4.6 layout; print it with :meth:`CharucoBoard.image`).

Board frame (the checkerboard's, :class:`~fasttrack.vision.calibrate.Board`): the origin at the
centre of the squares, x along a row, y across rows *up* the printed image, z = x × y out of the
printed face. Inner corner ``k`` (OpenCV's id: ``i = k mod (cols−1)``, ``j = k div (cols−1)``,
counted from the image's top left) lies at ``((i + 1 − cols/2)·s, (rows/2 − j − 1)·s, 0)``.

Detection (:meth:`CharucoBoard.detect`): ``cv2.aruco.CharucoDetector`` (markers, refined marker
search, corners interpolated from the markers and refined by ``cornerSubPix``); a view needs at
least :data:`MIN_CORNERS` corners not all on one line.
"""
from __future__ import annotations

import functools
import re
from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import InputError

#: default marker width as a share of the square
MARKER_SHARE = 0.75
#: the default dictionaries, smallest first: the first that holds the board's markers is used
DEFAULT_DICTS = ("4X4_50", "4X4_100", "4X4_250", "4X4_1000")
#: a view with fewer corners (or all on one line) is not used
MIN_CORNERS = 6
SPEC_HELP = "charuco:COLSxROWSxSQUARE[xMARKER][:DICT] (squares, not inner corners; mm), e.g. charuco:7x5x80x60:4X4_50"


def dictionaries() -> dict[str, int]:
    """ArUco dictionary name (without ``DICT_``, e.g. ``4X4_50``) → its OpenCV id."""
    return {n[5:]: getattr(cv2.aruco, n) for n in dir(cv2.aruco) if n.startswith("DICT_")}


@functools.lru_cache(maxsize=None)
def _dict_size(name: str) -> int:
    """How many markers dictionary ``name`` holds."""
    return int(cv2.aruco.getPredefinedDictionary(dictionaries()[name]).bytesList.shape[0])


@dataclass(frozen=True)
class CharucoBoard:
    """A ChArUco board: ``cols × rows`` squares of ``square`` mm, markers ``marker`` mm (module docstring)."""
    cols: int
    rows: int
    square: float
    marker: float
    dictionary: str

    kind = "charuco"

    def __post_init__(self):
        if self.cols < 3 or self.rows < 3 or self.square <= 0:
            raise ValueError("ChArUco board: at least 3 x 3 squares and a positive square size")
        if not 0 < self.marker < self.square:
            raise ValueError(f"ChArUco board: the marker ({self.marker:g} mm) must be smaller than the square "
                             f"({self.square:g} mm)")
        known = dictionaries()
        if self.dictionary not in known:
            raise ValueError(f"unknown ArUco dictionary {self.dictionary!r} (e.g. 4X4_50, 5X5_100, 6X6_250, "
                             f"ARUCO_ORIGINAL)")
        if _dict_size(self.dictionary) < self.n_markers:
            raise ValueError(f"dictionary {self.dictionary} holds {_dict_size(self.dictionary)} markers but the "
                             f"board needs {self.n_markers}; choose a larger one (e.g. 4X4_{_fit(self.n_markers)})")

    @classmethod
    def parse(cls, spec: str, where: str = "--board") -> "CharucoBoard":
        """``"charuco:7x5x80x60:4X4_50"`` → CharucoBoard (one-line InputError otherwise)."""
        m = re.fullmatch(r"\s*charuco\s*:\s*(\d+)\s*[xX]\s*(\d+)\s*[xX]\s*([0-9.]+)(?:\s*[xX]\s*([0-9.]+))?"
                         r"\s*(?::\s*(?:DICT_)?([A-Za-z0-9_]+))?\s*", str(spec), flags=re.IGNORECASE)
        if not m:
            raise InputError(f"{where} {spec!r}: expected {SPEC_HELP}")
        try:
            cols, rows, square = int(m.group(1)), int(m.group(2)), float(m.group(3))
            marker = float(m.group(4)) if m.group(4) else round(MARKER_SHARE * square, 3)
            n = (cols * rows) // 2
            name = m.group(5).upper() if m.group(5) else "4X4_" + str(_fit(n))
            return cls(cols, rows, square, marker, name)
        except ValueError as e:
            raise InputError(f"{where} {spec!r}: {e}") from None

    @property
    def spec(self) -> str:
        return f"charuco:{self.cols}x{self.rows}x{self.square:g}x{self.marker:g}:{self.dictionary}"

    @property
    def describe(self) -> str:
        return f"ChArUco {self.cols}x{self.rows} ({self.dictionary})"

    @property
    def n_markers(self) -> int:
        return (self.cols * self.rows) // 2

    @property
    def n_corners(self) -> int:
        return (self.cols - 1) * (self.rows - 1)

    def object_points(self, ids=None) -> np.ndarray:
        """Inner-corner positions (n, 3) in the board frame, mm, for corner ids (default: all, in id order)."""
        k = np.arange(self.n_corners) if ids is None else np.asarray(ids, dtype=np.int64).ravel()
        i, j = k % (self.cols - 1), k // (self.cols - 1)
        x = (i + 1 - self.cols / 2.0) * self.square
        y = (self.rows / 2.0 - j - 1) * self.square
        return np.stack([x, y, np.zeros_like(x, dtype=np.float64)], axis=1).astype(np.float64)

    def extent(self, margin: float = 1.0) -> tuple[float, float]:
        """Half widths (x, y) mm of the printed board: the squares plus ``margin`` squares of white border."""
        return (self.cols / 2.0 + margin) * self.square, (self.rows / 2.0 + margin) * self.square

    def cv_board(self):
        return _cv_board(self.cols, self.rows, self.square, self.marker, self.dictionary)

    def image(self, px_per_square: int) -> np.ndarray:
        """The printed squares as an 8-bit image (rows·n, cols·n), top row first (OpenCV's drawing, no margin)."""
        n = int(px_per_square)
        return self.cv_board().generateImage((self.cols * n, self.rows * n), marginSize=0, borderBits=1)

    def _marker_quads(self, ids, uv, markers, marker_ids) -> list:
        """Image quads (4, 2) of the detected markers and, predicted by a homography fitted to the
        corners and markers found within two squares of it, of each marker that was missed."""
        b = self.cv_board()
        obj_c = b.getChessboardCorners()[ids, :2]                          # OpenCV's board frame
        quads = [q.reshape(4, 2).astype(np.float64) for q in markers]
        found = set() if marker_ids is None else {int(m) for m in np.ravel(marker_ids)}
        all_obj = b.getObjPoints()
        index = {int(m): k for k, m in enumerate(np.ravel(b.getIds()))}
        src = [obj_c] + [np.asarray(all_obj[index[int(m)]])[:, :2] for m in np.ravel(marker_ids)] \
            if marker_ids is not None else [obj_c]
        dst = [uv] + quads
        src, dst = np.concatenate(src), np.concatenate(dst)
        for m, k in index.items():
            if m in found:
                continue
            q = np.asarray(all_obj[k])[:, :2]
            near = np.linalg.norm(src - q.mean(axis=0), axis=1) < 2.0 * self.square
            if near.sum() < 6:
                continue
            H, _ = cv2.findHomography(src[near], dst[near], 0)
            if H is None:
                continue
            quads.append(cv2.perspectiveTransform(q.reshape(-1, 1, 2), H).reshape(4, 2))
        return quads

    def detect(self, img: np.ndarray):
        """(ids (n,), corners (n, 2) px) of the board's corners found in ``img``, or None (module docstring)."""
        g = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        corners, ids, markers, marker_ids = _detector(self).detectBoard(g)
        if ids is None or len(ids) < MIN_CORNERS:
            return None
        ids = ids.ravel().astype(np.int64)
        order = np.argsort(ids)
        ids, uv = ids[order], corners.reshape(-1, 2)[order].astype(np.float64)
        uv = _refine(g, uv, self._marker_quads(ids, uv, markers, marker_ids))
        i, j = ids % (self.cols - 1), ids // (self.cols - 1)
        if len(np.unique(i)) < 2 or len(np.unique(j)) < 2 or _collinear(uv):
            return None
        return ids, uv


def _refine(g: np.ndarray, uv: np.ndarray, quads) -> np.ndarray:
    """Corners refined by ``cornerSubPix`` on the image with its markers painted over in the paper's white.

    Inside the white squares the markers come within ``(square − marker)/2`` of a corner, so OpenCV
    keeps its refinement window that small (a pixel or two on a far, foreshortened board) or lets
    the markers' edges pull the corner. With the markers painted over, the corner sees a plain
    checkerboard and the window is the checkerboard's: half the spacing to the nearest corner, less
    one pixel, 2–7 px (:func:`fasttrack.vision.calibrate.detect_board`).
    """
    img = g.astype(np.float32)
    for q in quads:
        c = q.mean(axis=0)
        size = np.linalg.norm(q - c, axis=1).mean()
        grown = c + (q - c) * (1.0 + 2.0 / max(size, 1.0))            # ~1.5 px beyond the blurred edge
        ring = c + (q - c) * (1.0 + 4.5 / max(size, 1.0))
        inner = np.zeros(g.shape, np.uint8)
        outer = np.zeros(g.shape, np.uint8)
        cv2.fillConvexPoly(inner, np.round(grown * 16).astype(np.int32), 1, cv2.LINE_8, 4)
        cv2.fillConvexPoly(outer, np.round(ring * 16).astype(np.int32), 1, cv2.LINE_8, 4)
        band = (outer > 0) & (inner == 0)
        if not np.any(band):
            continue
        img[inner > 0] = np.percentile(img[band], 75)
    d = np.linalg.norm(uv[:, None] - uv[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    win = np.clip(d.min(axis=1) / 2.0 - 1.0, 2, 7).astype(int)
    out = uv.copy()
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
    for w in np.unique(win):
        sel = win == w
        pts = uv[sel].astype(np.float32).reshape(-1, 1, 2)
        out[sel] = cv2.cornerSubPix(img, pts, (int(w), int(w)), (-1, -1), crit).reshape(-1, 2)
    return out


def _fit(n: int) -> int:
    return next((_dict_size(d) for d in DEFAULT_DICTS if _dict_size(d) >= n), 1000)


def _collinear(uv: np.ndarray) -> bool:
    """True when the points lie (within 1 px) on one line."""
    c = uv - uv.mean(axis=0)
    s = np.linalg.svd(c, compute_uv=False)
    return bool(s[-1] / np.sqrt(len(uv)) < 1.0)


@functools.lru_cache(maxsize=16)
def _cv_board(cols, rows, square, marker, dictionary):
    d = cv2.aruco.getPredefinedDictionary(dictionaries()[dictionary])
    return cv2.aruco.CharucoBoard((cols, rows), float(square), float(marker), d)


@functools.lru_cache(maxsize=16)
def _detector_cached(board: CharucoBoard):
    dp = cv2.aruco.DetectorParameters()
    dp.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_NONE      # markers only name the corners
    dp.minMarkerPerimeterRate = 0.02                              # small markers of a far floor board
    dp.cornerRefinementMaxIterations = 100                        # the corners' cornerSubPix: to 1e-3 px
    dp.cornerRefinementMinAccuracy = 1e-3
    cp = cv2.aruco.CharucoParameters()
    cp.tryRefineMarkers = True
    cp.minMarkers = 1
    return cv2.aruco.CharucoDetector(board.cv_board(), cp, dp, cv2.aruco.RefineParameters())


def _detector(board: CharucoBoard):
    return _detector_cached(board)
