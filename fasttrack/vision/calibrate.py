"""Calibrating a rig from images of a board: intrinsics and distortion per camera, then every
camera's pose in one world frame from a board laid on the floor, then a bundle adjustment.

Boards (:func:`parse_board`): a checkerboard (:class:`Board`, spec ``COLSxROWSxSQUARE``, e.g.
``9x6x70``) or a ChArUco board (:class:`~fasttrack.vision.charuco.CharucoBoard`, spec
``charuco:COLSxROWSxSQUARE[xMARKER][:DICT]``), which is found in part where the image border cuts
it. Both give a view as (corner ids, corners px) (``board.detect``) and their corners' board-frame
positions (``board.object_points(ids)``); a checkerboard view holds all its corners.

Checkerboard: ``cols × rows`` inner corners (one count odd, the other even, so that a half turn of
the board changes the colour of its corner square), squares of ``square`` mm, the square
diagonally outside corner 0 black. Board frame: corner (i, j) at ``((i − (cols−1)/2)·s,
(j − (rows−1)/2)·s, 0)`` — the origin is the centre of the corner grid, x along a row, y across
rows, z = x × y out of the printed face.

Detection (:func:`detect_board`): OpenCV's ``findChessboardCorners`` and ``cornerSubPix``
(``findChessboardCornersSB`` as the fallback), then the corner order is made the board's own: a
front-facing board has (c₁ − c₀) × (c_cols − c₀) < 0 in image coordinates (u right, v down; z of
the board towards the camera), so a mirrored order is flipped along its rows, and a half-turned
order (the image at c₀ + ½(c₀ − c_{cols+1}), the outer corner square, is light) is reversed. The
same corner then has the same index in every camera.

Intrinsics (:func:`calibrate_intrinsics`): ``cv2.calibrateCamera`` on the detected views (a
ChArUco view with the corners it shows) — K with fx, fy, cx, cy and no skew, distortion
(k1, k2, p1, p2) with k3 fixed at 0 unless asked for (:data:`FIX_K3`). RMS reprojection error in
pixels over all corners.

World frame (:func:`camera_poses`): the floor views are synchronised frames (frame k of every
camera at the same instant). Frame 0 holds the board lying on the floor; its board frame is the
world (Z up, mm, origin at the board's centre): a camera that sees it gets ``R, T`` from
``cv2.solvePnP`` directly (``X_c = R X_w + T``). A camera that does not is chained: the first
frame it shares with a posed camera gives the board's world pose B (from the posed camera's view),
and then its own PnP view of that board gives ``R = R_b,cam · R_Bᵀ``, ``T = t_b,cam − R T_B``.
A camera that shares no frame with any posed camera is a one-line error. Then
:func:`~fasttrack.vision.bundle.bundle_adjust` refines all poses (and the floor boards' poses of
frames k ≥ 1; ``bundle="full"`` also the intrinsics) jointly over every floor frame.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError
from .calib_views import (IMAGE_SUFFIXES, VIDEO_SUFFIXES, _files, _spaced, camera_sources, image_size,  # noqa: F401
                          is_grey, read_views)
from .camera import Camera
from .charuco import CharucoBoard

#: calibrateCamera flags: k3 fixed at 0 (mild lenses; a free k3 over-fits few views)
FIX_K3 = True
#: at most this many views per camera go into calibrateCamera (evenly spaced among the detections)
MAX_VIEWS = 40
#: a detection whose corners are closer than this (pixels, median over corners) to an earlier one is a repeat
REPEAT_PX = 2.0


@dataclass(frozen=True)
class Board:
    """A checkerboard: ``cols × rows`` inner corners, squares of ``square`` mm (module docstring)."""
    cols: int
    rows: int
    square: float

    def __post_init__(self):
        if self.cols < 3 or self.rows < 3 or self.square <= 0:
            raise ValueError("board: at least 3 x 3 inner corners and a positive square size")
        if (self.cols + self.rows) % 2 == 0:
            raise ValueError(f"board {self.cols}x{self.rows}: one count of inner corners must be odd and the "
                             f"other even (a half turn of the board must change its corner colour)")

    @classmethod
    def parse(cls, spec: str, where: str = "--board") -> "Board":
        """``"9x6x70"`` → Board(9, 6, 70.0) (one-line InputError otherwise)."""
        m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*[xX]\s*([0-9.]+)\s*(mm)?\s*", str(spec))
        if not m:
            raise InputError(f"{where} {spec!r}: expected COLSxROWSxSQUARE_MM (inner corners and the square "
                             f"size in mm), e.g. 9x6x70")
        try:
            return cls(int(m.group(1)), int(m.group(2)), float(m.group(3)))
        except ValueError as e:
            raise InputError(f"{where} {spec!r}: {e}") from None

    kind = "checkerboard"

    @property
    def spec(self) -> str:
        return f"{self.cols}x{self.rows}x{self.square:g}"

    @property
    def describe(self) -> str:
        return f"{self.cols}x{self.rows} checkerboard"

    def detect(self, img: np.ndarray):
        """(ids, corners (n, 2) px) of the whole board in ``img`` (ids 0..n−1), or None (:func:`detect_board`)."""
        c = detect_board(img, self)
        return None if c is None else (np.arange(self.n_corners), c)

    @property
    def n_corners(self) -> int:
        return self.cols * self.rows

    def object_points(self, ids=None) -> np.ndarray:
        """Corner positions (cols·rows, 3) in the board frame, mm, row by row (i fastest); or those of ``ids``."""
        i, j = np.meshgrid(np.arange(self.cols), np.arange(self.rows))
        x = (i.ravel() - (self.cols - 1) / 2.0) * self.square
        y = (j.ravel() - (self.rows - 1) / 2.0) * self.square
        pts = np.stack([x, y, np.zeros_like(x)], axis=1).astype(np.float64)
        return pts if ids is None else pts[np.asarray(ids, dtype=np.int64)]

    def is_black(self, x, y) -> np.ndarray:
        """True where board-frame point (x, y) mm lies on a black square (the square outside corner 0 is black)."""
        p = np.floor(np.asarray(x) / self.square + (self.cols + 1) / 2.0)
        q = np.floor(np.asarray(y) / self.square + (self.rows + 1) / 2.0)
        return (p + q) % 2 == 0

    def extent(self, margin: float = 1.0) -> tuple[float, float]:
        """Half widths (x, y) mm of the printed board: the squares plus ``margin`` squares of white border."""
        return ((self.cols + 1) / 2.0 + margin) * self.square, ((self.rows + 1) / 2.0 + margin) * self.square


def parse_board(spec: str, where: str = "--board"):
    """A board spec: ``COLSxROWSxSQUARE`` (a checkerboard, inner corners) or ``charuco:COLSxROWSxSQUARE…``."""
    if str(spec).strip().lower().startswith("charuco"):
        return CharucoBoard.parse(spec, where)
    return Board.parse(spec, where)


def as_view(view, board):
    """A view (ids, corners) from None, a whole board's corners (n, 2) or (ids, corners)."""
    if view is None:
        return None
    if isinstance(view, tuple):
        return np.asarray(view[0], dtype=np.int64), np.asarray(view[1], dtype=np.float64)
    return np.arange(board.n_corners), np.asarray(view, dtype=np.float64).reshape(-1, 2)


# ----------------------------------------------------------------------------------------------
# detection
# ----------------------------------------------------------------------------------------------

def _grey(img: np.ndarray) -> np.ndarray:
    return img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)


def detect_board(img: np.ndarray, board: Board) -> np.ndarray | None:
    """The board's corners (cols·rows, 2) in pixels, in the board's own order (module docstring), or None.

    ``findChessboardCorners`` refined by ``cornerSubPix`` (a window of half the smallest corner spacing,
    2–7 px: measured on studio boards 0.04 px RMS against the true corners, where
    ``findChessboardCornersSB`` gives 0.1 px), ``findChessboardCornersSB`` where it finds nothing.
    """
    g = _grey(img)
    size = (board.cols, board.rows)
    ok, c = cv2.findChessboardCorners(g, size, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if ok:
        grid = c.reshape(board.rows, board.cols, 2)
        gap = min(np.linalg.norm(np.diff(grid, axis=0), axis=-1).min(),
                  np.linalg.norm(np.diff(grid, axis=1), axis=-1).min())
        win = int(np.clip(gap / 2.0 - 1.0, 2, 7))
        c = cv2.cornerSubPix(g, c, (win, win), (-1, -1),
                             (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4))
    else:
        ok, c = cv2.findChessboardCornersSB(g, size, flags=cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_ACCURACY)
        if not ok:
            return None
    c = c.reshape(board.rows, board.cols, 2).astype(np.float64)
    return _canonical(g, c, board).reshape(-1, 2)


def _cross(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _canonical(g: np.ndarray, c: np.ndarray, board: Board) -> np.ndarray:
    """Corners (rows, cols, 2) reordered to the board's own order (front-facing, black outer corner square)."""
    if _cross(c[0, 1] - c[0, 0], c[1, 0] - c[0, 0]) > 0:        # mirrored: flip along the rows
        c = c[:, ::-1]
    p = c[0, 0] + 0.5 * (c[0, 0] - c[1, 1])                   # the outer corner square's centre
    q = c[-1, -1] + 0.5 * (c[-1, -1] - c[-2, -2])             # the opposite one
    if _sample(g, p) > _sample(g, q):                          # corner 0's square is the light one: half turn
        c = c[::-1, ::-1]
    return c


def _sample(g: np.ndarray, p) -> float:
    """Mean grey level in a 3×3 window at p (clipped to the image)."""
    h, w = g.shape
    u = int(np.clip(round(p[0]), 1, w - 2))
    v = int(np.clip(round(p[1]), 1, h - 2))
    return float(g[v - 1:v + 2, u - 1:u + 2].mean())


# ----------------------------------------------------------------------------------------------
# intrinsics
# ----------------------------------------------------------------------------------------------

@dataclass
class Intrinsics:
    """One camera's intrinsic calibration: K (3,3), distortion (5,), RMS px, views used / offered.

    ``views`` holds the (ids, corners) of the views used and ``rvecs``/``tvecs`` their board poses
    (board → camera), which the bundle adjustment starts from.
    """
    name: str
    width: int
    height: int
    K: np.ndarray
    dist: np.ndarray
    rms: float
    used: int
    offered: int
    grey: bool = False
    labels: list = field(default_factory=list)
    views: list = field(default_factory=list)
    rvecs: list = field(default_factory=list)
    tvecs: list = field(default_factory=list)
    partial: int = 0


def _repeat(view, found) -> bool:
    """True when ``view`` shows its corners within REPEAT_PX (median) of where an earlier view had them."""
    ids, uv = view
    for fids, fuv in found:
        common, a, b = np.intersect1d(ids, fids, return_indices=True)
        if len(common) >= 0.5 * max(len(ids), len(fids)) and \
                float(np.median(np.linalg.norm(uv[a] - fuv[b], axis=1))) < REPEAT_PX:
            return True
    return False


def calibrate_intrinsics(name: str, images, labels, board, fix_k3: bool = FIX_K3,
                         max_views: int = MAX_VIEWS) -> Intrinsics:
    """K and distortion of camera ``name`` from its board views (module docstring)."""
    W, H = image_size(name, images, labels)
    found, used_labels = [], []
    for img, lab in zip(images, labels):
        v = board.detect(img)
        if v is None or _repeat(v, found):
            continue
        found.append(v)
        used_labels.append(lab)
    if not found:
        raise InputError(f"camera {name}: the {board.describe} board is found in none of its "
                         f"{len(images)} views ({_files(labels)}); check the board spec ({board.spec}) or the "
                         f"images")
    if len(found) < 3:
        raise InputError(f"camera {name}: the board is found in only {len(found)} of {len(images)} views "
                         f"({_files(labels)}); calibration needs at least 3 views, tilted and spread over the image")
    keep = _spaced(list(range(len(found))), max_views)
    obj = [board.object_points(found[k][0]).astype(np.float32) for k in keep]
    img_pts = [found[k][1].astype(np.float32).reshape(-1, 1, 2) for k in keep]
    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(
        obj, img_pts, (W, H), None, None, flags=flags,
        criteria=(cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 200, 1e-12))
    d = np.zeros(5)
    d[:min(5, dist.size)] = dist.ravel()[:5]
    partial = sum(len(found[k][0]) < board.n_corners for k in keep)
    return Intrinsics(name, W, H, K, d, float(rms), len(keep), len(images), is_grey(images),
                      [used_labels[k] for k in keep], [found[k] for k in keep],
                      [np.ravel(r) for r in rvecs], [np.ravel(t) for t in tvecs], partial)


# ----------------------------------------------------------------------------------------------
# poses in the world frame
# ----------------------------------------------------------------------------------------------

@dataclass
class Pose:
    """A camera's pose X_c = R X_w + T, how it was found, and the RMS reprojection of its board view."""
    R: np.ndarray
    T: np.ndarray
    how: str
    rms: float


def board_pose(corners, board, intr: Intrinsics, ids=None) -> tuple[np.ndarray, np.ndarray, float]:
    """(R, t, rms px) of the board in the camera: X_c = R X_board + t (cv2.solvePnP, iterative).

    ``corners`` (n, 2) are the board's corners ``ids`` (default: all of them, in order).
    """
    obj = board.object_points(ids)
    corners = np.asarray(corners, dtype=np.float64).reshape(-1, 2)
    ok, rvec, tvec = cv2.solvePnP(obj, corners, intr.K, intr.dist, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        ok, rvec, tvec = cv2.solvePnP(obj, corners, intr.K, intr.dist, flags=cv2.SOLVEPNP_IPPE)
    rvec, tvec = cv2.solvePnPRefineLM(obj, corners, intr.K, intr.dist, rvec, tvec)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, intr.K, intr.dist)
    rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - corners) ** 2, axis=1))))
    return cv2.Rodrigues(rvec)[0], tvec.ravel(), rms


def camera_poses(views: dict[str, list], labels: dict[str, list], board,
                 intrinsics: dict[str, Intrinsics], board_world: dict | None = None) -> dict[str, Pose]:
    """Every camera's world pose from synchronised floor views (module docstring).

    ``views[cam][k]``: None, the board's corners (n, 2) or (ids, corners). ``board_world`` (optional,
    filled in): floor frame → the board's world pose (R, T) used to chain.
    """
    names = list(views)
    n = max(len(v) for v in views.values())
    det = {c: [as_view(v, board) for v in views[c]] + [None] * (n - len(views[c])) for c in names}
    poses: dict[str, Pose] = {}
    if board_world is None:
        board_world = {}
    board_world[0] = (np.eye(3), np.zeros(3))
    for c in names:
        if det[c][0] is not None:
            R, t, rms = board_pose(det[c][0][1], board, intrinsics[c], det[c][0][0])
            poses[c] = Pose(R, t, "floor board", rms)
    if not poses:
        raise InputError(f"the floor board (frame 0 of the floor views) is found in no camera "
                         f"({', '.join(_files(labels[c][:1]) for c in names)}); lay the {board.describe} "
                         f"board ({board.spec}) flat where the cameras see it")
    changed = True
    while changed and len(poses) < len(names):
        changed = False
        for c in names:
            if c in poses:
                continue
            for k in range(1, n):
                if det[c][k] is None:
                    continue
                if k not in board_world:
                    ref = next((r for r in poses if det[r][k] is not None), None)
                    if ref is None:
                        continue
                    _board_world(board_world, k, det[ref][k], board, intrinsics[ref], poses[ref])
                    chain = ref
                else:
                    chain = "the board"
                RB, TB = board_world[k]
                Rc, tc, rms = board_pose(det[c][k][1], board, intrinsics[c], det[c][k][0])
                R = Rc @ RB.T
                poses[c] = Pose(R, tc - R @ TB, f"chained via floor frame {k} ({chain})", rms)
                changed = True
                break
    missing = [c for c in names if c not in poses]
    if missing:
        c = missing[0]
        seen = [k for k in range(n) if det[c][k] is not None]
        raise InputError(f"camera {c}: shares no floor view with a camera of known pose (it sees the board in "
                         f"frames {seen or 'none'} of {_files(labels[c])}); record a frame where it and a camera "
                         f"that sees the floor board both see the board")
    for k in range(1, n):                         # every later frame a posed camera sees: the bundle's start
        if k not in board_world:
            ref = next((r for r in names if det[r][k] is not None), None)
            if ref is not None:
                _board_world(board_world, k, det[ref][k], board, intrinsics[ref], poses[ref])
    return poses


def _board_world(board_world, k, view, board, intr, pose) -> None:
    """The board's world pose in floor frame k from a posed camera's view: X_w = Rᵀ (R_b X + t_b − T)."""
    Rb, tb, _ = board_pose(view[1], board, intr, view[0])
    board_world[k] = (pose.R.T @ Rb, pose.R.T @ (tb - pose.T))


def to_camera(intr: Intrinsics, pose: Pose) -> Camera:
    """The project's :class:`Camera` of an intrinsic calibration and a pose (0-based pixels, mm)."""
    return Camera.from_opencv(intr.name, intr.width, intr.height, intr.K, intr.dist, pose.R, pose.T, grey=intr.grey)


# ----------------------------------------------------------------------------------------------
# a calibration folder
# ----------------------------------------------------------------------------------------------

INTRINSICS_DIR = "intrinsics"
FLOOR_DIR = "floor"


@dataclass
class CameraResult:
    """One calibrated camera with its figures (intrinsics RMS and views, pose source and RMS)."""
    camera: Camera
    intrinsics: Intrinsics
    pose: Pose


def calibrate_folder(folder, board, floor_board=None, max_views: int = MAX_VIEWS, progress=None,
                     bundle: str = "full", report=None) -> list[CameraResult]:
    """Calibrate every camera of a calibration folder (``intrinsics/<cam>``, ``floor/<cam>``; module docstring).

    ``bundle``: ``full`` (poses, floor boards and intrinsics refined jointly with the hand-held views),
    ``poses`` (the intrinsics kept) or ``none`` (:mod:`fasttrack.vision.bundle`). ``report`` (a dict,
    optional) receives the bundle adjustment's figures.
    """
    # the bundle adjustment loads scipy (only when calibrating)
    from .bundle import bundle_adjust
    folder = Path(folder)
    floor_board = floor_board or board
    if not folder.is_dir():
        raise InputError(f"{folder}: no such calibration folder; it needs {INTRINSICS_DIR}/<camera> and "
                         f"{FLOOR_DIR}/<camera> (a video, an image or a folder of images per camera)")
    intr_src = camera_sources(folder / INTRINSICS_DIR)
    floor_src = camera_sources(folder / FLOOR_DIR)
    if not intr_src:
        raise InputError(f"{folder / INTRINSICS_DIR}: no camera videos or image folders; record the board moved in "
                         f"front of each camera as {INTRINSICS_DIR}/<camera>.avi or {INTRINSICS_DIR}/<camera>/*.png")
    for c in intr_src:
        if c not in floor_src:
            raise InputError(f"{folder / FLOOR_DIR}: no floor view of camera {c} (have: "
                             f"{', '.join(floor_src) or 'none'}); record {FLOOR_DIR}/{c}.png (or .avi, or a folder) "
                             f"of the board lying on the floor")
    extra = [c for c in floor_src if c not in intr_src]
    if extra:
        raise InputError(f"{folder / INTRINSICS_DIR}: no board views of camera {extra[0]} (its floor view is "
                         f"{floor_src[extra[0]]}); record {INTRINSICS_DIR}/{extra[0]}.avi or a folder of images")
    intr: dict[str, Intrinsics] = {}
    views: dict[str, list] = {}
    labels: dict[str, list] = {}
    for c, src in intr_src.items():
        imgs, labs = read_views(src)
        intr[c] = calibrate_intrinsics(c, imgs, labs, board, max_views=max_views)
        fimgs, flabs = read_views(floor_src[c])
        w, h = image_size(c, fimgs, flabs)
        if (w, h) != (intr[c].width, intr[c].height):
            raise InputError(f"{floor_src[c]}: camera {c}: floor view is {w}x{h} but its board views "
                             f"({src}) are {intr[c].width}x{intr[c].height}; record both at the camera's size")
        views[c] = [floor_board.detect(im) for im in fimgs]
        labels[c] = flabs
        if progress is not None:
            part = f", {intr[c].partial} partial" if intr[c].partial else ""
            progress(f"calibrate: {c}: intrinsics RMS {intr[c].rms:.3f} px ({intr[c].used} of "
                     f"{intr[c].offered} views{part}); floor board in {sum(v is not None for v in views[c])} of "
                     f"{len(fimgs)} floor frames")
    board_world: dict = {}
    poses = camera_poses(views, labels, floor_board, intr, board_world)
    if bundle != "none":
        result = bundle_adjust(intr, poses, views, board_world, floor_board, board,
                               refine_intrinsics=bundle == "full")
        intr, poses = result.intrinsics, result.poses
        if report is not None:
            report["bundle"] = result
    return [CameraResult(to_camera(intr[c], poses[c]), intr[c], poses[c]) for c in intr_src]


def camera_errors(estimated: Camera, true: Camera) -> tuple[float, float]:
    """(optical-centre distance mm, rotation angle degrees) between two cameras."""
    dR = estimated.R @ true.R.T
    ang = float(np.degrees(np.arccos(np.clip((np.trace(dR) - 1.0) / 2.0, -1.0, 1.0))))
    return float(np.linalg.norm(estimated.center - true.center)), ang


def reprojection_rms(camera: Camera, true: Camera, points) -> float:
    """RMS distance (px) between the projections of world ``points`` (N, 3) by two cameras."""
    d = camera.project(points) - true.project(points)
    return float(np.sqrt(np.mean(np.sum(d * d, axis=-1))))
