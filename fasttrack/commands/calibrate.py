"""``fasttrack calibrate FOLDER [--board B] [--floor-board B] [--out TAKE] [--fps F] [--bundle M] [--studio CONFIG]``.

``FOLDER`` holds, per camera, ``intrinsics/<cam>`` (a video, or a folder of images, of a board
moved in front of the camera) and ``floor/<cam>`` (an image, video or image folder: synchronised
frames, frame 0 the board lying on the floor; later frames, the board moved on the floor, chain
cameras that do not see frame 0 and tie the cameras together). The method is
:mod:`fasttrack.vision.calibrate`: OpenCV intrinsics and distortion per camera, every camera's pose
in the floor board's frame (world Z up, mm, origin at the board's centre), then a bundle adjustment
over all floor frames (:mod:`fasttrack.vision.bundle`; ``--bundle poses`` the default, ``full`` also
refines the intrinsics with the hand-held views, ``none`` keeps the one-view poses).

Boards (``--board``, ``--floor-board``): a checkerboard ``COLSxROWSxMM`` (inner corners) or a ChArUco
board ``charuco:COLSxROWSxSQUARE[xMARKER][:DICT]`` (squares; :mod:`fasttrack.vision.charuco`), which is
also found where the image border cuts it.

Writes the take folder ``--out`` (default ``FOLDER/take``): ``calibration/<cam>.cal`` and
``.json`` and ``rig.json`` (fps ``--fps``, else the rig.json already there, else 60), so that
putting ``video/<cam>.avi`` and ``background/<cam>.avi`` beside them makes a take to track
(``data.take``). Prints per camera the RMS reprojection error and the views used.

Boards default to ``FOLDER/boards.json`` (``{"board": "9x6x60", "floor_board": "8x5x180"}``).
``--studio CONFIG`` first renders the studio's calibration take of the config's rig into
``FOLDER`` (:mod:`fasttrack.studio.boards`; the boards given, else 9x6x60 and 8x5x180; ``--views``
hand-held views per camera and ``--floor-frames`` floor frames) and then also prints each
recovered camera's error against the true one.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from ..errors import InputError

HELP = "calibrate cameras from checkerboard or ChArUco videos or images: intrinsics, distortion and poses on a floor board"
BUNDLE = ("poses", "full", "none")


def add_arguments(p):
    p.add_argument("folder", metavar="FOLDER", help="calibration folder: intrinsics/<camera>, floor/<camera>")
    p.add_argument("--board", help="the hand-held board: a checkerboard's inner corners and square size, COLSxROWSxMM "
                                   "(e.g. 9x6x60), or a ChArUco board charuco:COLSxROWSxSQUARE[xMARKER][:DICT] "
                                   "(squares, mm; e.g. charuco:10x7x60x45:4X4_50)")
    p.add_argument("--floor-board", help="the board on the floor, the same forms (default: --board)")
    p.add_argument("--bundle", choices=BUNDLE, default="poses",
                   help="bundle adjustment over the floor frames: poses (default: camera and board poses), full "
                        "(also the intrinsics, with the hand-held views), none")
    p.add_argument("--out", metavar="TAKE", help="take folder to write calibration/ and rig.json into "
                                                 "(default FOLDER/take)")
    p.add_argument("--fps", type=float, help="the rig's frame rate for rig.json (default: the existing rig.json's, "
                                             "else 60)")
    p.add_argument("--max-views", type=int, default=40, help="at most this many board views per camera (default 40)")
    p.add_argument("--studio", metavar="CONFIG", help="first render the studio's calibration take of CONFIG's rig "
                                                      "into FOLDER (then errors against the true cameras are printed)")
    p.add_argument("--views", type=int, default=12, help="with --studio: board views rendered per camera (default 12)")
    p.add_argument("--floor-frames", type=int, default=8,
                   help="with --studio: floor frames rendered, the board at the origin then moved (default 8)")


def _boards(args, folder: Path):
    # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
    from ..vision.calibrate import parse_board
    doc = {}
    f = folder / "boards.json"
    if f.is_file():
        try:
            doc = json.loads(f.read_text())
        except ValueError as e:
            raise InputError(f"{f}: not valid JSON ({e}); fix it or give --board") from None
    spec = args.board or doc.get("board")
    if not spec:
        raise InputError(f"--board: give the board's inner corners and square size, e.g. --board 9x6x60 "
                         f"(or write {f} with a 'board' entry)")
    board = parse_board(spec, "--board" if args.board else f"{f}: board")
    fspec = args.floor_board or doc.get("floor_board")
    floor = parse_board(fspec, "--floor-board" if args.floor_board else f"{f}: floor_board") if fspec else board
    return board, floor


def write_rig(out: Path, cameras, fps: float | None) -> Path:
    """Write ``out/calibration/<cam>.cal|.json`` and ``out/rig.json`` (keeping an existing take block)."""
    # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
    from ..io import write_text
    from ..take import calibration_paths, rig_document
    from ..vision.calibration import write_camera
    rig_file = out / "rig.json"
    old = {}
    if rig_file.is_file():
        try:
            old = json.loads(rig_file.read_text())
        except ValueError:
            old = {}
    for c in cameras:
        for p in calibration_paths(out, c.name):
            write_camera(p, c)
    rate = fps if fps is not None else float(old.get("fps", 60.0)) if isinstance(old, dict) else 60.0
    doc = rig_document(old.get("name", out.name) if isinstance(old, dict) else out.name, rate, cameras,
                       old.get("take") if isinstance(old, dict) else None)
    write_text(rig_file, json.dumps(doc, indent=2) + "\n")
    return rig_file


def main(args) -> int:
    # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
    import numpy as np
    from ..vision.calibrate import calibrate_folder, camera_errors, reprojection_rms

    folder = Path(args.folder)
    if args.fps is not None and not args.fps > 0:
        raise InputError(f"--fps: must be positive, got {args.fps}")
    if args.max_views < 3:
        raise InputError(f"--max-views: at least 3, got {args.max_views}")
    if args.floor_frames < 1:
        raise InputError(f"--floor-frames: at least 1, got {args.floor_frames}")

    def progress(line):
        print(line, file=sys.stderr, flush=True)

    truth = None
    if args.studio:
        # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
        from ..config import load_config
        from ..studio.boards import FLOOR_BOARD, HAND_BOARD, render_boards, true_cameras
        from ..studio.take import studio_rig
        from ..vision.calibrate import parse_board
        hand = parse_board(args.board, "--board") if args.board else HAND_BOARD
        floor = parse_board(args.floor_board, "--floor-board") if args.floor_board else FLOOR_BOARD
        args.board, args.floor_board = hand.spec, floor.spec
        cfg = load_config(args.studio)
        rig = studio_rig(cfg.studio)
        render_boards(folder, rig.cameras, cfg.studio, views=args.views, extra_floor=args.floor_frames - 1,
                      hand=hand, floor=floor, progress=progress)
        truth = {c.name: c for c in true_cameras(folder)}
        if args.fps is None:
            args.fps = float(rig.fps)
    elif (folder / "boards.json").is_file():
        # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
        from ..studio.boards import true_cameras
        try:
            truth = {c.name: c for c in true_cameras(folder)}
        except (KeyError, ValueError, TypeError):
            truth = None
    board, floor = _boards(args, folder)
    report = {}
    results = calibrate_folder(folder, board, floor, max_views=args.max_views, progress=progress,
                               bundle=args.bundle, report=report)
    out = Path(args.out) if args.out else folder / "take"
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: is a file; give a folder for the take")
    rig_file = write_rig(out, [r.camera for r in results], args.fps)
    vol = _volume_points()
    for r in results:
        c = r.camera
        line = (f"{c.name}: {c.width}x{c.height}{' grey' if c.grey else ''}, intrinsics RMS {r.intrinsics.rms:.3f} px "
                f"over {r.intrinsics.used} of {r.intrinsics.offered} views"
                + (f" ({r.intrinsics.partial} partial)" if r.intrinsics.partial else "")
                + f"; pose from the {r.pose.how} "
                f"(RMS {r.pose.rms:.3f} px); centre ({', '.join(f'{v:.0f}' for v in c.center)}) mm")
        if truth and c.name in truth:
            dc, da = camera_errors(c, truth[c.name])
            seen = truth[c.name].in_view(vol)
            rms = reprojection_rms(c, truth[c.name], vol[seen]) if np.any(seen) else float("nan")
            line += f"; against the true camera: centre {dc:.1f} mm, rotation {da:.3f} deg, volume RMS {rms:.2f} px"
        print(line)
    if "bundle" in report:
        print(f"bundle adjustment: {report['bundle'].summary()}")
    print(f"{rig_file}: {len(results)} cameras; calibration in {out / 'calibration'}")
    return 0


def _volume_points():
    """A grid over the capture volume (4 × 3 × 2 m above the floor centre), mm."""
    # start-up: the command's stack loads when it runs (the CLI and --help stay fast)
    import numpy as np
    x, y, z = np.meshgrid(np.linspace(-2000, 2000, 9), np.linspace(-1500, 1500, 7), np.linspace(0, 2000, 5))
    return np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
