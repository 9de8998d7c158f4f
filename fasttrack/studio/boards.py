"""Calibration takes: a checkerboard moved in front of each camera and a board on the floor, as the rig records them.

So that ``fasttrack calibrate`` can be tested against known cameras, the studio renders what a
user records before a take (layout read by :mod:`fasttrack.vision.calibrate`)::

    <out>/intrinsics/<cam>.avi   the hand-held board (:data:`HAND_BOARD`) at ``views`` poses in front of
                                 camera <cam>: 1.4–3 m away, its centre on a grid over the image,
                                 tilted 20–40° about both board axes, the whole board in view
    <out>/floor/<cam>.avi        synchronised frames of every camera: frame 0 the floor board
                                 (:data:`FLOOR_BOARD`) lying at the world origin, x along world x
                                 (its board frame *is* the world frame), then ``extra_floor`` frames of it
                                 moved and turned on the floor (views that chain cameras)
    <out>/boards.json            the two board specs (calibrate's defaults) and the true cameras

Rendering: the studio's room (:class:`~fasttrack.studio.render.Studio` plates) seen through the
camera's own lens (:func:`~fasttrack.vision.camera.pixel_rays`, so the distortion is exactly the
camera's), the board where its plane is hit inside the printed area nearer than the room, each pixel
box-filtered exactly for its footprint's extent (:meth:`BoardCamera.image`); matte paper (albedo 0.85 white, 0.05 black) lit like the actor
(``ambient + diffuse·|n·l|``); then the tracking takes' sensor: blur, Gaussian noise from the
settings' seed (stream (BOARDS, camera, frame)), the same codec.
"""
from __future__ import annotations

import contextlib
import functools
import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError, RunError
from ..io import atomic_path
from ..vision.calibrate import Board
from ..vision.calibration import camera_mapping
from ..vision.camera import Camera, pixel_rays
from .render import Studio, sensor
from .streams import camera_key, stream
from .scene import to_sensor

#: the hand-held board of the intrinsics views and the board laid on the floor
HAND_BOARD = Board(9, 6, 60.0)
FLOOR_BOARD = Board(8, 5, 180.0)
WHITE, BLACK = 0.85, 0.05
BORDER_SQUARES = 1.0       # white margin around the squares, in squares
STREAM_BOARDS = 4          # the noise stream of board frames (beside the studio's scene / frame / plate streams)
BOARDS_FILE = "boards.json"
DEPTH_TIE_MM = 1.0        # a board within this of the room surface behind it is in front (the floor board lies on the floor)


@dataclass(frozen=True)
class BoardPose:
    """A board placed in the world: X_w = R · X_board + centre (R's columns: the board's x, y, z axes)."""
    R: np.ndarray
    centre: np.ndarray


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def board_corners_world(board: Board, pose: BoardPose) -> np.ndarray:
    """The printed board's four outer corners (4, 3) in the world."""
    ex, ey = board.extent(BORDER_SQUARES)
    loc = np.array([[-ex, -ey, 0], [ex, -ey, 0], [ex, ey, 0], [-ex, ey, 0]])
    return loc @ pose.R.T + pose.centre


def hand_poses(camera: Camera, board, n: int, rng: np.random.Generator, coverage=(0.45, 0.8),
               tilt=(20.0, 50.0), margin_px: float = 4.0, partial_every: int = 0) -> list[BoardPose]:
    """``n`` poses of ``board`` in front of ``camera``: centres over a 3×3 grid of the image, the board
    ``coverage`` of the image width wide (as if untilted), tilted ``tilt`` degrees about a random in-plane
    axis, turned up to 20° about its normal, the whole printed board in view. With ``partial_every``
    = k, every k-th view (the k-th, 2k-th, …) is centred near an image edge instead, so that the board
    is cut by the border: 40–85 % of its inner corners in view (a ChArUco board's partial views)."""
    W, H = camera.width, camera.height
    ex, _ = board.extent(BORDER_SQUARES)
    cells = [(gx, gy) for gy in (0.3, 0.5, 0.7) for gx in (0.3, 0.5, 0.7)]
    edges = [(0.02, 0.5), (0.98, 0.5), (0.5, 0.03), (0.5, 0.97)]
    order = rng.permutation(len(cells))
    out = []
    for k in range(n):
        partial = partial_every > 0 and (k + 1) % partial_every == 0
        gx, gy = edges[(k // max(partial_every, 1)) % len(edges)] if partial else cells[order[k % len(cells)]]
        for attempt in range(400):
            u = (gx + rng.uniform(-0.1, 0.1)) * W
            v = (gy + rng.uniform(-0.1, 0.1)) * H
            o, d = pixel_rays(camera, np.array([u]), np.array([v]))
            d = d[0]
            dist = camera.fc[0] * 2 * ex / (rng.uniform(*coverage) * W) * (1.0 + 0.01 * attempt)
            centre = o + dist * d
            z = -d                                             # the printed face towards the camera
            x = camera.R[0] - (camera.R[0] @ z) * z
            x /= np.linalg.norm(x)
            R = np.stack([x, np.cross(z, x), z], axis=1)
            phi = rng.uniform(0, 2 * np.pi)
            R = R @ _rot(np.array([np.cos(phi), np.sin(phi), 0.0]), np.radians(rng.uniform(*tilt))) \
                @ _rot(np.array([0, 0, 1.0]), np.radians(rng.uniform(-20, 20)))
            pose = BoardPose(R, centre)
            if partial:
                inner = camera.in_view(board.object_points() @ pose.R.T + pose.centre, margin=-margin_px)
                if 0.4 <= inner.mean() <= 0.85:
                    out.append(pose)
                    break
            elif np.all(camera.in_view(board_corners_world(board, pose), margin=-margin_px)):
                out.append(pose)
                break
        else:
            raise RunError(f"camera {camera.name}: cannot place the {board.spec} board in view; use a smaller board")
    return out


def floor_poses(extra: int, rng: np.random.Generator) -> list[BoardPose]:
    """Frame 0: the floor board at the world origin, axes along world x, y; then ``extra`` moved, turned copies."""
    out = [BoardPose(np.eye(3), np.zeros(3))]
    for _ in range(extra):
        yaw = np.radians(rng.uniform(-40, 40))
        c = np.array([rng.uniform(-700, 700), rng.uniform(-500, 500), 0.0])
        out.append(BoardPose(_rot(np.array([0, 0, 1.0]), yaw), c))
    return out


class BoardCamera:
    """A camera's pixel rays (H, W, 3) and its room plate, for rendering boards."""

    def __init__(self, camera: Camera, plate, light):
        self.camera = camera
        H, W = camera.height, camera.width
        v, u = np.mgrid[0:H, 0:W].astype(np.float64)
        self.origin, self.rays = pixel_rays(camera, u, v)
        self.plate = plate
        self.light = light

    def image(self, boards) -> np.ndarray:
        """Noise-free sensor image (H, W, C) float32 of the room with ``boards`` [(Board, BoardPose), ...].

        Each pixel is box-filtered analytically. With (x, y) the board point its centre ray hits and
        w_x = |∂x/∂u| + |∂x/∂v| (w_y alike) the pixel's extent on the board, the black share of the
        pattern m(x)m(y)(1 + s(x)s(y))/2 (m: inside the squares, s: the ±1 square wave) is separable,
        so its box filter is (B[m_x]B[m_y] + B[m_x s_x]B[m_y s_y])/2 with B[f](x) = (F(x + w/2) −
        F(x − w/2))/w from the exact integrals F (a clipped ramp, a triangle wave); the printed
        outline covers the room by B[1_x]B[1_y] likewise.
        """
        colour = self.plate.colour.copy()                      # (H, W, 3) RGB
        depth = self.plate.depth.copy()
        for board, pose in boards:
            n = pose.R[:, 2]
            with np.errstate(divide="ignore", invalid="ignore"):
                s = ((pose.centre - self.origin) @ n) / (self.rays @ n)
            hit = self.origin + s[..., None] * self.rays - pose.centre
            bx, by = hit @ pose.R[:, 0], hit @ pose.R[:, 1]
            wx = np.abs(np.gradient(bx, axis=0)) + np.abs(np.gradient(bx, axis=1))
            wy = np.abs(np.gradient(by, axis=0)) + np.abs(np.gradient(by, axis=1))
            wx = np.where(np.isfinite(wx), np.maximum(wx, 1e-9), 1.0)
            wy = np.where(np.isfinite(wy), np.maximum(wy, 1e-9), 1.0)
            if getattr(board, "kind", "checkerboard") == "charuco":
                black = _filtered_texture(board, bx, by, wx, wy)
            else:
                mx, sx = _filtered_wave(bx, wx, board.cols + 1, board.square)
                my, sy = _filtered_wave(by, wy, board.rows + 1, board.square)
                black = 0.5 * (mx * my + sx * sy)
            ex, ey = board.extent(BORDER_SQUARES)
            cover = _filtered_box(bx, wx, ex) * _filtered_box(by, wy, ey)
            cover = np.where((s > 0) & (s < depth + DEPTH_TIE_MM) & np.isfinite(s), cover, 0.0)
            lit = self.light.ambient + self.light.diffuse * abs(float(n @ self.light.direction))
            alb = (WHITE + (BLACK - WHITE) * black) * lit
            colour = colour * (1.0 - cover[..., None]) + (alb * cover)[..., None]
            depth = np.where(cover > 0, np.minimum(s, depth), depth)
        return to_sensor(colour, self.camera.grey)


#: texels per square of a ChArUco board's texture (its markers' cells span several texels)
CHARUCO_TEXELS = 64


@functools.lru_cache(maxsize=8)
def _charuco_sat(board) -> np.ndarray:
    """Summed-area table (rows·n + 1, cols·n + 1) of the black share of a ChArUco board's texels."""
    black = 1.0 - board.image(CHARUCO_TEXELS).astype(np.float64) / 255.0
    sat = np.zeros((black.shape[0] + 1, black.shape[1] + 1))
    sat[1:, 1:] = black.cumsum(0).cumsum(1)
    return sat


def _filtered_texture(board, bx, by, wx, wy):
    """Box filter (w_x × w_y mm) of a ChArUco board's black share at board points (bx, by).

    The texture is piecewise constant on texels, so its integral is bilinear within a texel: the
    summed-area table interpolated bilinearly at the footprint's four corners is the exact box
    filter (outside the squares: the white border, black share 0).
    """
    sat = _charuco_sat(board)
    n = CHARUCO_TEXELS / board.square                       # texels per mm
    tx = (bx + 0.5 * board.cols * board.square) * n         # texture column (left to right)
    ty = (0.5 * board.rows * board.square - by) * n         # texture row (top to bottom: y up the image)
    hx, hy = 0.5 * wx * n, 0.5 * wy * n
    H, W = sat.shape[0] - 1, sat.shape[1] - 1

    def S(x, y):
        x = np.clip(np.nan_to_num(x), 0.0, W)
        y = np.clip(np.nan_to_num(y), 0.0, H)
        x0 = np.minimum(np.floor(x).astype(np.int64), W - 1)
        y0 = np.minimum(np.floor(y).astype(np.int64), H - 1)
        fx, fy = x - x0, y - y0
        return ((1 - fy) * ((1 - fx) * sat[y0, x0] + fx * sat[y0, x0 + 1])
                + fy * ((1 - fx) * sat[y0 + 1, x0] + fx * sat[y0 + 1, x0 + 1]))
    area = (2 * hx) * (2 * hy)
    with np.errstate(invalid="ignore"):
        out = (S(tx + hx, ty + hy) - S(tx - hx, ty + hy) - S(tx + hx, ty - hy) + S(tx - hx, ty - hy)) / area
    return np.where(np.isfinite(out), np.clip(out, 0.0, 1.0), 0.0)


def _filtered_box(t, w, half):
    """Box filter (width w) of the indicator of |t| ≤ half: (clip(t + w/2) − clip(t − w/2)) / w."""
    return (np.clip(t + 0.5 * w, -half, half) - np.clip(t - 0.5 * w, -half, half)) / w


def _filtered_wave(t, w, n: int, square: float):
    """Box filters (width w, mm) of m (inside n squares centred on 0) and m·s (the ±1 square wave, + on square 0)."""
    e = t / square + 0.5 * n
    we = w / square
    lo, hi = np.clip(e - 0.5 * we, 0.0, n), np.clip(e + 0.5 * we, 0.0, n)

    def tri(x):                                   # ∫₀ˣ s = the triangle wave 0, 1, 0, 1 at integers
        return 1.0 - np.abs(np.mod(x, 2.0) - 1.0)
    return (hi - lo) / we, (tri(hi) - tri(lo)) / we


def _write_video(path: Path, frames, camera: Camera, fps: float, codec: str) -> None:
    with contextlib.ExitStack() as stack:
        tmp = stack.enter_context(atomic_path(path))
        w = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*codec), float(fps), (camera.width, camera.height),
                            not camera.grey)
        if not w.isOpened():
            raise RunError(f"{path}: OpenCV cannot write {codec} video here; choose another studio.codec")
        try:
            for img in frames:
                w.write(img)
        finally:
            w.release()


def render_boards(out, cameras, settings, views: int = 9, extra_floor: int = 2, hand=HAND_BOARD,
                  floor=FLOOR_BOARD, fps: float = 10.0, progress=None, partial_every: int | None = None) -> Path:
    """Render the calibration take of ``cameras`` into ``out`` (layout: module docstring); returns ``out``.

    ``settings`` is the StudioSettings of the tracking take (room, light, blur, noise, seed, codec).
    ``hand`` and ``floor`` are checkerboards or ChArUco boards; ``partial_every`` (default: 4 for a
    ChArUco hand-held board, else 0) makes every k-th hand-held view one the image border cuts.
    """
    if partial_every is None:
        partial_every = 4 if getattr(hand, "kind", "") == "charuco" else 0
    out = Path(out)
    cameras = tuple(cameras)
    if views < 3:
        raise InputError(f"views: calibration needs at least 3 board views per camera, got {views}")
    studio = Studio(cameras, settings)
    rng = np.random.default_rng(np.random.SeedSequence(int(settings.seed), spawn_key=(STREAM_BOARDS,)))
    fl = floor_poses(extra_floor, rng)
    for i, cam in enumerate(cameras):
        bc = BoardCamera(cam, studio.plates[i], studio.light)
        key = camera_key(cam.name)

        def shot(k, boards):
            return sensor(bc.image(boards), settings.blur_sigma, settings.noise_sigma,
                          stream(settings.seed, STREAM_BOARDS, key, k))
        hp = hand_poses(cam, hand, views, np.random.default_rng(np.random.SeedSequence(int(settings.seed),
                                                                                    spawn_key=(STREAM_BOARDS, key))),
                        partial_every=partial_every)
        _write_video(out / "intrinsics" / f"{cam.name}.avi", [shot(k, [(hand, p)]) for k, p in enumerate(hp)],
                     cam, fps, settings.codec)
        _write_video(out / "floor" / f"{cam.name}.avi", [shot(1000 + k, [(floor, p)]) for k, p in enumerate(fl)],
                     cam, fps, settings.codec)
        if progress is not None:
            progress(f"boards: camera {cam.name} ({i + 1}/{len(cameras)})")
    doc = {"board": hand.spec, "floor_board": floor.spec, "views": int(views), "floor_frames": len(fl),
           "partial_every": int(partial_every),
           "seed": int(settings.seed), "true_cameras": [camera_mapping(c) for c in cameras]}
    with atomic_path(out / BOARDS_FILE) as tmp:
        Path(tmp).write_text(json.dumps(doc, indent=2) + "\n")
    return out


def true_cameras(folder) -> list[Camera]:
    """The true cameras a studio calibration take records in ``boards.json`` (for tests)."""
    doc = json.loads((Path(folder) / BOARDS_FILE).read_text())
    out = []
    for m in doc["true_cameras"]:
        out.append(Camera.from_opencv(m["name"], m["width"], m["height"], m["camera_matrix"], m["dist_coeffs"],
                                      m["R"], m["T"], grey=m["grey"]))
    return out
