"""fasttrack calibrate against the studio's calibration takes (known cameras), with and without the
bundle adjustment, and its one-line errors.

The calibration take: the quad rig's BW1 and BW2 at 640×480 (the preset's size; at 320×240 the
floor board's squares are ~6 px tall and centres come out 20–90 mm off), 12 hand-held views each
and 3 floor frames, the studio's default blur, noise and MJPG codec.
"""
import json

import cv2
import numpy as np
import pytest

from fasttrack.cli import main
from fasttrack.errors import InputError
from fasttrack.studio.boards import FLOOR_BOARD, HAND_BOARD, BoardCamera, floor_poses, render_boards, true_cameras
from fasttrack.studio.render import Studio
from fasttrack.studio.rig import preset
from fasttrack.studio.settings import StudioSettings
from fasttrack.take import read_rig_file
from fasttrack.vision.calibrate import (Board, calibrate_folder, camera_errors, camera_poses, detect_board,
                                        read_views, reprojection_rms)

SETTINGS = StudioSettings(rig="quad", seed=5)
VOLUME = np.stack(np.meshgrid(np.linspace(-2000, 2000, 9), np.linspace(-1500, 1500, 7),
                              np.linspace(0, 2000, 5)), -1).reshape(-1, 3)


@pytest.fixture(scope="module")
def boards(tmp_path_factory):
    out = tmp_path_factory.mktemp("boards")
    render_boards(out, preset("quad").select(["BW1", "BW2"]).cameras, SETTINGS, views=12)
    return out


def _check(cam, true, centre_mm=10.0, rot_deg=0.2, px=0.5):
    dc, da = camera_errors(cam, true)
    rms = reprojection_rms(cam, true, VOLUME[true.in_view(VOLUME)])
    assert dc < centre_mm and da < rot_deg and rms < px, (cam.name, dc, da, rms)
    return dc, da, rms


def test_calibrate_command_recovers_the_studio_cameras(boards, tmp_path, capsys):
    take = tmp_path / "take"
    assert main(["calibrate", str(boards), "--out", str(take), "--fps", "30"]) == 0
    out = capsys.readouterr().out
    assert "BW1: 640x480 grey, intrinsics RMS" in out and "over 12 of 12 views" in out
    assert "pose from the floor board" in out and "against the true camera" in out
    rig = read_rig_file(take / "rig.json")                  # .cal files, read the way a take is
    assert rig.fps == 30.0 and rig.names == ("BW1", "BW2")
    truth = {c.name: c for c in true_cameras(boards)}
    for cam in rig.cameras:
        assert cam.grey and (cam.width, cam.height) == (640, 480)
        _check(cam, truth[cam.name])
        assert (take / "calibration" / f"{cam.name}.json").is_file()
    # the intrinsics RMS it prints is small, as the targets need
    rms = [float(s.split("intrinsics RMS ")[1].split(" px")[0]) for s in out.splitlines() if "intrinsics RMS" in s]
    assert len(rms) == 2 and max(rms) < 0.5
    # the poses are bundle-adjusted over the floor frames (the RMS before and after printed); --bundle none
    # keeps each camera's one-view pose
    assert "floor board, bundle-adjusted" in out and "bundle adjustment: floor views RMS" in out
    assert main(["calibrate", str(boards), "--out", str(tmp_path / "plain"), "--bundle", "none"]) == 0
    out = capsys.readouterr().out
    assert "bundle" not in out and "pose from the floor board (RMS" in out
    plain = read_rig_file(tmp_path / "plain" / "rig.json")
    for cam in plain.cameras:
        _check(cam, truth[cam.name])


def test_chained_camera_without_the_floor_board(boards):
    """A camera that misses frame 0 gets its pose through a later floor frame it shares with a posed camera."""
    from fasttrack.vision.calibrate import calibrate_intrinsics
    intr, views, labels = {}, {}, {}
    for c in ("BW1", "BW2"):
        imgs, labs = read_views(boards / "intrinsics" / f"{c}.avi")
        intr[c] = calibrate_intrinsics(c, imgs, labs, HAND_BOARD)
        fimgs, labels[c] = read_views(boards / "floor" / f"{c}.avi")
        views[c] = [detect_board(im, FLOOR_BOARD) for im in fimgs]
    views["BW2"][0] = None
    poses = camera_poses(views, labels, FLOOR_BOARD, intr)
    assert poses["BW1"].how == "floor board" and poses["BW2"].how.startswith("chained via floor frame ")
    from fasttrack.vision.calibrate import to_camera
    truth = {c.name: c for c in true_cameras(boards)}
    _check(to_camera(intr["BW2"], poses["BW2"]), truth["BW2"], centre_mm=20.0, rot_deg=0.3, px=1.0)
    # no frame shared with a posed camera: a one-line error naming the camera
    views["BW2"] = [None, None, None]
    views["BW1"] = [views["BW1"][0], None, None]
    views["BW2"][2] = np.zeros((FLOOR_BOARD.n_corners, 2))
    with pytest.raises(InputError, match="camera BW2: shares no floor view"):
        camera_poses(views, labels, FLOOR_BOARD, intr)


def test_corner_order_is_the_boards_own(boards):
    """A half-turned image gives the same physical corner at each index (the black outer square rule)."""
    img = read_views(boards / "intrinsics" / "BW1.avi")[0][3]
    c = detect_board(img, HAND_BOARD)
    r = detect_board(img[::-1, ::-1].copy(), HAND_BOARD)
    H, W = img.shape[:2]
    np.testing.assert_allclose(r, np.array([W - 1, H - 1]) - c, atol=0.15)


def test_floor_board_lies_on_the_world_axes():
    cam = preset("quad").cameras[0]
    st = StudioSettings(rig="quad", seed=1, noise_sigma=0.0)
    studio = Studio([cam], st)
    bc = BoardCamera(cam, studio.plates[0], studio.light)
    img = np.clip(np.round(bc.image([(FLOOR_BOARD, floor_poses(0, np.random.default_rng(0))[0])])), 0, 255)
    det = detect_board(img.astype(np.uint8)[..., 0], FLOOR_BOARD)
    # the noise-free render's corners are where the true camera projects the board's world corners
    assert np.abs(det - cam.project(FLOOR_BOARD.object_points())).max() < 0.3


def _one_line(capsys, argv, *needles):
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("fasttrack: error")]
    assert len(lines) == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in lines[0], lines[0]


def test_bad_input_one_line_errors(boards, tmp_path, capsys):
    # a board never found: names the camera and its files
    blank = tmp_path / "blank"
    (blank / "intrinsics" / "A").mkdir(parents=True)
    (blank / "floor").mkdir()
    for k in range(3):
        cv2.imwrite(str(blank / "intrinsics" / "A" / f"{k}.png"), np.full((48, 64), 200, np.uint8))
    cv2.imwrite(str(blank / "floor" / "A.png"), np.full((48, 64), 200, np.uint8))
    _one_line(capsys, ["calibrate", str(blank), "--board", "9x6x60", "--out", str(tmp_path / "t")],
              "camera A", "found in none of its 3 views", "intrinsics/A")
    # inconsistent image sizes within one camera's folder
    f = tmp_path / "sizes"
    (f / "intrinsics" / "A").mkdir(parents=True)
    (f / "floor").mkdir()
    cv2.imwrite(str(f / "intrinsics" / "A" / "0.png"), np.full((48, 64), 200, np.uint8))
    cv2.imwrite(str(f / "intrinsics" / "A" / "1.png"), np.full((40, 64), 200, np.uint8))
    cv2.imwrite(str(f / "floor" / "A.png"), np.full((48, 64), 200, np.uint8))
    _one_line(capsys, ["calibrate", str(f), "--board", "9x6x60"], "1.png", "camera A", "64x40", "same size")
    # a camera with board views but no floor view
    (f / "intrinsics" / "B").mkdir()
    _one_line(capsys, ["calibrate", str(f), "--board", "9x6x60"], "no floor view of camera B")
    # malformed board specs
    _one_line(capsys, ["calibrate", str(f), "--board", "9x6"], "--board '9x6'", "COLSxROWSxSQUARE_MM")
    _one_line(capsys, ["calibrate", str(f), "--board", "8x6x60"], "one count of inner corners must be odd")
    _one_line(capsys, ["calibrate", str(tmp_path / "none"), "--board", "9x6x60"], "no such calibration folder")
    _one_line(capsys, ["calibrate", str(f), "--board", "9x6x60", "--floor-frames", "0"], "--floor-frames: at least 1")
    with pytest.raises(InputError, match="at least 3 views"):
        imgs, labs = read_views(boards / "intrinsics" / "BW1.avi")
        from fasttrack.vision.calibrate import calibrate_intrinsics
        calibrate_intrinsics("BW1", imgs[:2], labs[:2], HAND_BOARD)
    assert Board.parse("9x6x60") == Board(9, 6, 60.0)
    assert json.loads((boards / "boards.json").read_text())["board"] == HAND_BOARD.spec
    assert calibrate_folder                       # the folder entry point the command uses
