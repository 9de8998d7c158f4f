"""ChArUco boards: the studio's ChArUco calibration take recovered against known cameras, partial
views (the image border cuts the board: a checkerboard is not found, ChArUco is), the bundle
adjustment's RMS before and after, and the one-line errors of bad board specs.

The take: the quad rig's BW1 and BW2 at 640×480, a 10×7-square ChArUco board of 60 mm squares
held in 12 views per camera (every 4th cut by the image border), a 6×4-square board of 270 mm
squares on the floor in 5 frames; the studio's default blur, noise and MJPG codec.
"""
import cv2
import numpy as np
import pytest

from fasttrack.cli import main
from fasttrack.errors import InputError
from fasttrack.studio.boards import BoardCamera, hand_poses, render_boards, true_cameras
from fasttrack.studio.render import Studio, sensor
from fasttrack.studio.rig import preset
from fasttrack.studio.settings import StudioSettings
from fasttrack.take import read_rig_file
from fasttrack.vision.calibrate import Board, detect_board, parse_board
from fasttrack.vision.charuco import CharucoBoard

from test_calibrate import _check, _one_line

HAND = CharucoBoard.parse("charuco:10x7x60")
FLOOR = CharucoBoard.parse("charuco:6x4x270")
SETTINGS = StudioSettings(rig="quad", seed=5)


@pytest.fixture(scope="module")
def charuco_boards(tmp_path_factory):
    out = tmp_path_factory.mktemp("charuco")
    render_boards(out, preset("quad").select(["BW1", "BW2"]).cameras, SETTINGS, views=12, extra_floor=4,
                  hand=HAND, floor=FLOOR)
    return out


def test_spec_parse():
    b = parse_board("charuco:10x7x60")
    assert b == CharucoBoard(10, 7, 60.0, 45.0, "4X4_50") and b.n_corners == 54
    assert parse_board(b.spec) == b and parse_board("CHARUCO:10x7x60x40:dict_5x5_100").dictionary == "5X5_100"
    assert parse_board("9x6x60") == Board(9, 6, 60.0)
    assert parse_board("charuco:12x11x40").dictionary == "4X4_100"          # 66 markers
    # the board frame: centred, x along a row, y up the printed image (corner 0 at the top left)
    p = b.object_points([0, 8, 45])
    np.testing.assert_allclose(p, [[-240, 150, 0], [240, 150, 0], [-240, -150, 0]])


@pytest.mark.parametrize("spec, needle", [
    ("charuco:10x7", "COLSxROWSxSQUARE[xMARKER][:DICT]"),
    ("charuco:10x7x60x60", "must be smaller than the square"),
    ("charuco:10x7x60:7X7_9", "unknown ArUco dictionary '7X7_9'"),
    ("charuco:20x20x30:4X4_50", "holds 50 markers but the board needs 200"),
    ("charuco:2x7x60", "at least 3 x 3 squares"),
])
def test_bad_spec(spec, needle):
    with pytest.raises(InputError, match=None) as e:
        parse_board(spec, "--board")
    msg = str(e.value)
    assert needle in msg and f"--board {spec!r}" in msg and "\n" not in msg


def test_partial_view_charuco_found_checkerboard_not():
    """A view the image border cuts: the ChArUco corners in view come back accurately; a checkerboard
    of the same inner-corner grid and size at the same pose is not found at all."""
    cam = preset("quad").cameras[0]
    studio = Studio([cam], StudioSettings(rig="quad", seed=1))
    bc = BoardCamera(cam, studio.plates[0], studio.light)
    pose = hand_poses(cam, HAND, 4, np.random.default_rng(2), partial_every=4)[3]
    rng = np.random.default_rng(0)
    img = sensor(bc.image([(HAND, pose)]), 0.5, 2.0, rng)
    ids, uv = HAND.detect(img)
    true = cam.project(HAND.object_points(ids) @ pose.R.T + pose.centre)
    inside = cam.in_view(HAND.object_points() @ pose.R.T + pose.centre)
    assert 0.3 * HAND.n_corners < len(ids) < HAND.n_corners and not inside.all()
    assert np.sqrt(np.mean(np.sum((uv - true) ** 2, axis=1))) < 0.2
    checker = Board(9, 6, 60.0)                         # the same corner grid and printed size
    assert checker.extent(1.0) == HAND.extent(1.0)
    cimg = sensor(bc.image([(checker, pose)]), 0.5, 2.0, rng)
    assert detect_board(cimg, checker) is None


def test_charuco_calibration_recovers_the_studio_cameras(charuco_boards, tmp_path, capsys):
    take = tmp_path / "take"
    assert main(["calibrate", str(charuco_boards), "--out", str(take), "--fps", "30"]) == 0
    out = capsys.readouterr().out
    assert "over 12 of 12 views (3 partial)" in out and "against the true camera" in out
    bundle = [ln for ln in out.splitlines() if ln.startswith("bundle adjustment: floor views RMS")][0]
    before, after = (float(v) for v in bundle.split("RMS ")[1].split(" px")[0].split(" -> "))
    assert after < before and after < 0.2, bundle
    rig = read_rig_file(take / "rig.json")
    truth = {c.name: c for c in true_cameras(charuco_boards)}
    for cam in rig.cameras:
        _check(cam, truth[cam.name])                    # 10 mm, 0.2 deg, 0.5 px over the volume


def test_charuco_bad_input_one_line_errors(charuco_boards, tmp_path, capsys):
    # the wrong dictionary finds nothing: one line naming the camera and its files
    _one_line(capsys, ["calibrate", str(charuco_boards), "--board", "charuco:10x7x60:5X5_50",
                       "--out", str(tmp_path / "t")],
              "camera BW1", "ChArUco 10x7 (5X5_50) board is found in none of its 12 views", "intrinsics/BW1.avi")
    blank = tmp_path / "blank"
    (blank / "intrinsics" / "A").mkdir(parents=True)
    (blank / "floor").mkdir()
    for k in range(3):
        cv2.imwrite(str(blank / "intrinsics" / "A" / f"{k}.png"), np.full((48, 64), 200, np.uint8))
    cv2.imwrite(str(blank / "floor" / "A.png"), np.full((48, 64), 200, np.uint8))
    _one_line(capsys, ["calibrate", str(blank), "--board", "charuco:10x7x60", "--out", str(tmp_path / "t2")],
              "camera A", "found in none of its 3 views")
    _one_line(capsys, ["calibrate", str(blank), "--board", "charuco:10x7x60x70"], "--board", "smaller than the square")
    _one_line(capsys, ["calibrate", str(blank), "--board", "9x6x60", "--floor-board", "charuco:6x4"],
              "--floor-board 'charuco:6x4'")
